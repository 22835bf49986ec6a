/*
 * hexa_controller._fastctl: the controller's steady ENABLED cycle in C.
 *
 * The reference is Python: Controller.update_values (supervisor.py) and AxisLoop.update
 * (control.py). This file takes only the common cycle, the one that changes no state of the
 * supervisor: ENABLED, fresh finite feedback, a fresh finite setpoint, no setpoint jump and no
 * following error beyond the limits. For it, it computes the same values with the same
 * floating-point operations in the same order (built with -ffp-contract=off), so the results
 * agree bit for bit; a test holds the two to that. Any other cycle (a transition, a fault, a
 * hold, an input it cannot read as six floats) it declines by returning None *before* changing
 * anything, and the Python reference runs that cycle whole.
 *
 * It exists because the cycle runs 500 times a second in the control process, and in Python it
 * cost 60-100 us of the 2 ms period under the GIL (docs/performance.md, "Session 13").
 *
 * Units: rad, rad/s, rad/s^2, N*m, s.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>

#include "axis_loop.h" /* the control law (AxisLoop.update) */

#define AXES 6

typedef struct {
    PyObject_HEAD
    LoopGains g[AXES]; /* gains per axis (AxisGains fields) */
    PyObject *gains[AXES]; /* the AxisGains objects read; a loop with another one: declined */
    int deriv_position;
    double feedback_max_age, setpoint_max_age, max_setpoint_step, max_following_error;
    int latency_comp, align, acc_from_vel;
    PyObject *commands_cls, *enabled, *none_cause, *zero;
    long taken, declined;
} Cycle;

static PyObject *s_state, *s_hold, *s_loops, *s_reason, *s_sp_prev, *s_sp_acc, *s_time;
static PyObject *s_cycles, *s_stale, *s_present, *s_last_q, *s_gains, *s_integral, *s_rate;
static PyObject *s_effort, *s_limited, *s_q_prev;

/* Six floats from a list or tuple; 0 and no exception set if it is not one. (Other sequences,
 * iterators among them, are declined: reading one could consume it before the reference.) */
static int read6(PyObject *obj, double out[AXES])
{
    if (!PyList_Check(obj) && !PyTuple_Check(obj))
        return 0;
    PyObject *seq = PySequence_Fast(obj, "");
    if (seq == NULL) {
        PyErr_Clear();
        return 0;
    }
    int ok = PySequence_Fast_GET_SIZE(seq) == AXES;
    PyObject **items = PySequence_Fast_ITEMS(seq);
    for (int i = 0; ok && i < AXES; i++) {
        out[i] = PyFloat_AsDouble(items[i]);
        if (out[i] == -1.0 && PyErr_Occurred()) {
            PyErr_Clear();
            ok = 0;
        }
    }
    Py_DECREF(seq);
    return ok;
}

static int finite6(const double v[AXES])
{
    for (int i = 0; i < AXES; i++)
        if (!isfinite(v[i]))
            return 0;
    return 1;
}

/* A double from a Python number; 0 and no exception set if it is not one. */
static int read_double(PyObject *obj, double *out)
{
    *out = PyFloat_AsDouble(obj);
    if (*out == -1.0 && PyErr_Occurred()) {
        PyErr_Clear();
        return 0;
    }
    return 1;
}

static PyObject *tuple6(const double v[AXES])
{
    PyObject *t = PyTuple_New(AXES);
    if (t == NULL)
        return NULL;
    for (int i = 0; i < AXES; i++) {
        PyObject *f = PyFloat_FromDouble(v[i]);
        if (f == NULL) {
            Py_DECREF(t);
            return NULL;
        }
        PyTuple_SET_ITEM(t, i, f);
    }
    return t;
}

/* obj.name = v, a new reference that this takes over; -1 if v is NULL or the set fails. */
static int set_new(PyObject *obj, PyObject *name, PyObject *v)
{
    if (v == NULL)
        return -1;
    int rc = PyObject_SetAttr(obj, name, v);
    Py_DECREF(v);
    return rc;
}

static int get_double(PyObject *obj, PyObject *name, double *out)
{
    PyObject *v = PyObject_GetAttr(obj, name);
    if (v == NULL) {
        PyErr_Clear();
        return 0;
    }
    int ok = read_double(v, out);
    Py_DECREF(v);
    return ok;
}

static void cycle_dealloc(Cycle *self)
{
    for (int i = 0; i < AXES; i++)
        Py_XDECREF(self->gains[i]);
    Py_XDECREF(self->commands_cls);
    Py_XDECREF(self->enabled);
    Py_XDECREF(self->none_cause);
    Py_XDECREF(self->zero);
    Py_TYPE(self)->tp_free((PyObject *)self);
}

static int gain(PyObject *g, const char *name, double *out)
{
    PyObject *v = PyObject_GetAttrString(g, name);
    if (v == NULL)
        return -1;
    *out = PyFloat_AsDouble(v);
    Py_DECREF(v);
    return (*out == -1.0 && PyErr_Occurred()) ? -1 : 0;
}

static int cycle_init(Cycle *self, PyObject *args, PyObject *kwds)
{
    PyObject *gains, *commands_cls, *enabled, *none_cause, *zero;
    int deriv_position, latency_comp, align, acc_from_vel;
    static char *kwlist[] = {"gains", "derivative_position", "feedback_max_age",
                             "setpoint_max_age", "max_setpoint_step", "max_following_error",
                             "latency_compensation", "align_setpoint",
                             "acceleration_from_velocity", "commands", "enabled", "no_cause",
                             "zero", NULL};
    if (!PyArg_ParseTupleAndKeywords(
            args, kwds, "OpddddpppOOOO", kwlist, &gains, &deriv_position,
            &self->feedback_max_age, &self->setpoint_max_age, &self->max_setpoint_step,
            &self->max_following_error, &latency_comp, &align, &acc_from_vel, &commands_cls,
            &enabled, &none_cause, &zero))
        return -1;
    PyObject *seq = PySequence_Fast(gains, "gains: a sequence of six AxisGains");
    if (seq == NULL)
        return -1;
    if (PySequence_Fast_GET_SIZE(seq) != AXES) {
        Py_DECREF(seq);
        PyErr_SetString(PyExc_ValueError, "gains: need six AxisGains");
        return -1;
    }
    for (int i = 0; i < AXES; i++) {
        PyObject *g = PySequence_Fast_GET_ITEM(seq, i);
        LoopGains *lg = &self->g[i];
        if (gain(g, "kp", &lg->kp) || gain(g, "ki", &lg->ki) || gain(g, "kd", &lg->kd) ||
            gain(g, "kv", &lg->kv) || gain(g, "ka", &lg->ka) ||
            gain(g, "friction_ff", &lg->fr) || gain(g, "friction_ff_band", &lg->band) ||
            gain(g, "derivative_tau", &lg->tau) || gain(g, "effort_limit", &lg->elim) ||
            gain(g, "slew_limit", &lg->slew) || gain(g, "integrator_limit", &lg->ilim) ||
            gain(g, "ff_inertia", &lg->fi)) {
            Py_DECREF(seq);
            return -1;
        }
        Py_INCREF(g);
        Py_XSETREF(self->gains[i], g);
    }
    Py_DECREF(seq);
    self->deriv_position = deriv_position;
    self->latency_comp = latency_comp;
    self->align = align;
    self->acc_from_vel = acc_from_vel;
    Py_INCREF(commands_cls);
    Py_XSETREF(self->commands_cls, commands_cls);
    Py_INCREF(enabled);
    Py_XSETREF(self->enabled, enabled);
    Py_INCREF(none_cause);
    Py_XSETREF(self->none_cause, none_cause);
    Py_INCREF(zero);
    Py_XSETREF(self->zero, zero);
    return 0;
}

/* Read a loop's state; 0 if the loop is not one this object can run. */
static int read_loop(const Cycle *c, int k, PyObject *loop, LoopState *s)
{
    PyObject *g = PyObject_GetAttr(loop, s_gains);
    if (g == NULL) {
        PyErr_Clear();
        return 0;
    }
    int same = g == c->gains[k];
    Py_DECREF(g);
    if (!same || !get_double(loop, s_integral, &s->integral) ||
        !get_double(loop, s_rate, &s->rate) || !get_double(loop, s_effort, &s->effort))
        return 0;
    PyObject *qp = PyObject_GetAttr(loop, s_q_prev);
    if (qp == NULL) {
        PyErr_Clear();
        return 0;
    }
    s->has_q_prev = qp != Py_None;
    int ok = !s->has_q_prev || read_double(qp, &s->q_prev);
    Py_DECREF(qp);
    return ok;
}

static int write_loop(PyObject *loop, const LoopState *s)
{
    if (set_new(loop, s_integral, PyFloat_FromDouble(s->integral)) ||
        set_new(loop, s_rate, PyFloat_FromDouble(s->rate)) ||
        set_new(loop, s_effort, PyFloat_FromDouble(s->effort)) ||
        set_new(loop, s_q_prev, PyFloat_FromDouble(s->q_prev)))
        return -1;
    return PyObject_SetAttr(loop, s_limited, s->limited ? Py_True : Py_False);
}

/*
 * update(controller, sp_positions, sp_velocities, sp_accelerations, sp_age, sp_stamp,
 *        positions, velocities, age, stamp, dt[, sp_efforts]) -> Commands or None (declined,
 *        nothing changed); sp_efforts: None (zero) or six torques fed forward
 */
static PyObject *cycle_update(Cycle *self, PyObject *const *args, Py_ssize_t nargs)
{
    if (nargs != 11 && nargs != 12) {
        PyErr_SetString(PyExc_TypeError, "update() takes 11 or 12 arguments");
        return NULL;
    }
    PyObject *ctrl = args[0];
    PyObject *o_sp = args[1], *o_spv = args[2], *o_spa = args[3], *o_sp_age = args[4];
    PyObject *o_sp_stamp = args[5], *o_q = args[6], *o_qd = args[7], *o_age = args[8];
    PyObject *o_stamp = args[9], *o_dt = args[10], *o_spe = nargs == 12 ? args[11] : Py_None;
    double dt, age, sp_age, q[AXES], qd[AXES], sp[AXES], spv[AXES], spa[AXES], hold[AXES];
    double spe[AXES] = {0.0, 0.0, 0.0, 0.0, 0.0, 0.0};
    double sp_stamp = 0.0, stamp = 0.0;
    int have_spv = o_spv != Py_None, have_spa = o_spa != Py_None;
    int have_sp_stamp = o_sp_stamp != Py_None, have_stamp = o_stamp != Py_None;
    PyObject *state = NULL, *loops = NULL, *hold_obj = NULL, *reason = NULL;
    PyObject *sp_prev = NULL, *sp_acc_obj = NULL, *result = NULL;
    PyObject *last_q = NULL, *target_obj = NULL, *err_obj = NULL, *eff_obj = NULL;
    PyObject *sat_obj = NULL, *new_prev = NULL, *new_acc = NULL, *loop_seq = NULL;
    LoopState ls[AXES];

    /* the inputs: six finite floats each, fresh */
    if (!read_double(o_dt, &dt) || !(isfinite(dt) && dt > 0.0))
        goto decline;
    if (o_q == Py_None || o_qd == Py_None || o_sp == Py_None)
        goto decline;
    if (!read6(o_q, q) || !read6(o_qd, qd) || !read6(o_sp, sp) || !read_double(o_age, &age) ||
        !read_double(o_sp_age, &sp_age))
        goto decline;
    if ((have_spv && !read6(o_spv, spv)) || (have_spa && !read6(o_spa, spa)))
        goto decline;
    if (o_spe != Py_None && (!read6(o_spe, spe) || !finite6(spe)))
        goto decline;
    if (!finite6(q) || !finite6(qd) || !isfinite(age) || !finite6(sp) ||
        (have_spv && !finite6(spv)) || (have_spa && !finite6(spa)) || isnan(sp_age))
        goto decline;
    if (!(age <= self->feedback_max_age) || !(sp_age <= self->setpoint_max_age))
        goto decline;
    /* stamps: floats only (the reference keeps the stamp object itself in _sp_prev) */
    if ((have_sp_stamp && !PyFloat_CheckExact(o_sp_stamp)) ||
        (have_stamp && !PyFloat_CheckExact(o_stamp)))
        goto decline;
    if ((have_sp_stamp && !read_double(o_sp_stamp, &sp_stamp)) ||
        (have_stamp && !read_double(o_stamp, &stamp)))
        goto decline;

    /* the controller: ENABLED, with a hold setpoint and loops this object can run */
    state = PyObject_GetAttr(ctrl, s_state);
    if (state == NULL || state != self->enabled)
        goto decline;
    hold_obj = PyObject_GetAttr(ctrl, s_hold);
    if (hold_obj == NULL || hold_obj == Py_None || !read6(hold_obj, hold))
        goto decline;
    loops = PyObject_GetAttr(ctrl, s_loops);
    if (loops == NULL)
        goto decline;
    loop_seq = PySequence_Fast(loops, "");
    if (loop_seq == NULL || PySequence_Fast_GET_SIZE(loop_seq) != AXES)
        goto decline;
    for (int k = 0; k < AXES; k++)
        if (!read_loop(self, k, PySequence_Fast_GET_ITEM(loop_seq, k), &ls[k]))
            goto decline;

    /* the ENABLED branch of update_values */
    double qc[AXES], target[AXES], vel[AXES], acc[AXES], aligned[AXES], err[AXES];
    double eff[AXES];
    for (int i = 0; i < AXES; i++)
        qc[i] = q[i];
    if (self->latency_comp && age > 0.0)
        for (int i = 0; i < AXES; i++)
            qc[i] = q[i] + qd[i] * age;
    for (int i = 0; i < AXES; i++) {
        target[i] = sp[i];
        vel[i] = have_spv ? spv[i] : 0.0;
    }
    if (self->latency_comp && sp_age > 0.0 && have_spv) {
        for (int i = 0; i < AXES; i++)
            target[i] = sp[i] + spv[i] * sp_age;
    }
    /* acceleration: given, or estimated (Controller._estimated_acceleration) */
    int acc_changed = 0; /* new (_sp_prev, _sp_acc) to commit */
    int acc_zero = 0;    /* _sp_acc becomes the zero tuple */
    if (have_spa) {
        for (int i = 0; i < AXES; i++)
            acc[i] = spa[i];
    } else if (!self->acc_from_vel || !have_sp_stamp) {
        for (int i = 0; i < AXES; i++)
            acc[i] = 0.0;
    } else {
        sp_prev = PyObject_GetAttr(ctrl, s_sp_prev);
        if (sp_prev == NULL)
            goto decline;
        int repeat = 0;
        if (sp_prev != Py_None) {
            double prev_stamp, prev_vel[AXES];
            if (!PyTuple_Check(sp_prev) || PyTuple_GET_SIZE(sp_prev) != 2 ||
                !read_double(PyTuple_GET_ITEM(sp_prev, 0), &prev_stamp) ||
                !read6(PyTuple_GET_ITEM(sp_prev, 1), prev_vel))
                goto decline;
            double gap = sp_stamp - prev_stamp;
            if (gap == 0.0) {
                repeat = 1;
                sp_acc_obj = PyObject_GetAttr(ctrl, s_sp_acc);
                if (sp_acc_obj == NULL || !read6(sp_acc_obj, acc))
                    goto decline;
            } else if (0.0 < gap && gap <= self->setpoint_max_age) {
                for (int i = 0; i < AXES; i++)
                    acc[i] = (vel[i] - prev_vel[i]) / gap;
            } else {
                acc_zero = 1;
            }
        } else {
            acc_zero = 1;
        }
        if (!repeat) {
            acc_changed = 1;
            if (acc_zero)
                for (int i = 0; i < AXES; i++)
                    acc[i] = 0.0;
        }
    }
    double shift = 0.0;
    if (self->align && !self->latency_comp && have_sp_stamp && have_stamp) {
        double lim = self->setpoint_max_age;
        double d = stamp - sp_stamp;
        double m = d < lim ? d : lim;
        shift = m > -lim ? m : -lim;
    }
    /* setpoint jump and following error: a fault is the reference's to raise */
    for (int i = 0; i < AXES; i++) {
        double jump = fabs(target[i] - hold[i]);
        if (isnan(jump) || jump > self->max_setpoint_step)
            goto decline;
    }
    for (int i = 0; i < AXES; i++)
        aligned[i] = target[i];
    if (shift != 0.0) {
        double half = 0.5 * shift * shift;
        for (int i = 0; i < AXES; i++)
            aligned[i] = target[i] + vel[i] * shift + acc[i] * half;
    }
    for (int i = 0; i < AXES; i++) {
        err[i] = aligned[i] - qc[i];
        double a = fabs(err[i]);
        if (isnan(a) || a > self->max_following_error)
            goto decline;
    }
    /* torque feedforward (Controller.update_values): the inertia ka holds comes out */
    if (o_spe != Py_None)
        for (int k = 0; k < AXES; k++)
            spe[k] = spe[k] - self->g[k].fi * acc[k];
    for (int k = 0; k < AXES; k++)
        eff[k] = loop_update(&self->g[k], self->deriv_position, &ls[k], aligned[k], vel[k],
                             acc[k], qc[k], qd[k], dt, spe[k]);

    /* build everything, then commit */
    double t_now;
    long cycles;
    if (!get_double(ctrl, s_time, &t_now))
        goto decline;
    {
        PyObject *cy = PyObject_GetAttr(ctrl, s_cycles);
        if (cy == NULL) {
            PyErr_Clear();
            goto decline;
        }
        cycles = PyLong_AsLong(cy);
        Py_DECREF(cy);
        if (cycles == -1 && PyErr_Occurred()) {
            PyErr_Clear();
            goto decline;
        }
    }
    reason = PyObject_GetAttr(ctrl, s_reason);
    if (reason == NULL)
        goto decline;
    last_q = tuple6(q);
    if (last_q == NULL)
        goto fail;
    target_obj = tuple6(target);
    err_obj = tuple6(err);
    eff_obj = tuple6(eff);
    sat_obj = PyTuple_New(AXES);
    if (target_obj == NULL || err_obj == NULL || eff_obj == NULL || sat_obj == NULL)
        goto fail;
    for (int k = 0; k < AXES; k++) {
        PyObject *b = ls[k].limited ? Py_True : Py_False;
        Py_INCREF(b);
        PyTuple_SET_ITEM(sat_obj, k, b);
    }
    if (acc_changed) {
        PyObject *vel_obj;
        if (have_spv)
            vel_obj = tuple6(vel);
        else {
            vel_obj = self->zero;
            Py_INCREF(vel_obj);
        }
        if (vel_obj == NULL)
            goto fail;
        new_prev = Py_BuildValue("(dN)", sp_stamp, vel_obj);
        if (acc_zero) {
            new_acc = self->zero;
            Py_INCREF(new_acc);
        } else {
            new_acc = tuple6(acc);
        }
        if (new_prev == NULL || new_acc == NULL)
            goto fail;
    }
    result = PyObject_CallFunctionObjArgs(self->commands_cls, eff_obj, state, err_obj,
                                          target_obj, Py_False, sat_obj, reason, NULL);
    if (result == NULL)
        goto fail;
    /* commit: nothing above changed the controller */
    if (set_new(ctrl, s_time, PyFloat_FromDouble(t_now + dt)) ||
        set_new(ctrl, s_cycles, PyLong_FromLong(cycles + 1)) ||
        set_new(ctrl, s_stale, PyLong_FromLong(0)))
        goto fail;
    if (PyObject_SetAttr(ctrl, s_present, self->none_cause) ||
        PyObject_SetAttr(ctrl, s_last_q, last_q) || PyObject_SetAttr(ctrl, s_hold, target_obj))
        goto fail;
    if (acc_changed && (PyObject_SetAttr(ctrl, s_sp_prev, new_prev) ||
                        PyObject_SetAttr(ctrl, s_sp_acc, new_acc)))
        goto fail;
    for (int k = 0; k < AXES; k++)
        if (write_loop(PySequence_Fast_GET_ITEM(loop_seq, k), &ls[k]))
            goto fail;
    self->taken++;
    goto done;

decline:
    PyErr_Clear();
    self->declined++;
    result = Py_None;
    Py_INCREF(result);
    goto done;
fail:
    Py_CLEAR(result);
done:
    Py_XDECREF(state);
    Py_XDECREF(hold_obj);
    Py_XDECREF(loops);
    Py_XDECREF(loop_seq);
    Py_XDECREF(reason);
    Py_XDECREF(sp_prev);
    Py_XDECREF(sp_acc_obj);
    Py_XDECREF(last_q);
    Py_XDECREF(target_obj);
    Py_XDECREF(err_obj);
    Py_XDECREF(eff_obj);
    Py_XDECREF(sat_obj);
    Py_XDECREF(new_prev);
    Py_XDECREF(new_acc);
    return result;
}

static PyObject *cycle_counts(Cycle *self, PyObject *Py_UNUSED(ignored))
{
    return Py_BuildValue("(ll)", self->taken, self->declined);
}

static PyMethodDef cycle_methods[] = {
    {"update", (PyCFunction)(void (*)(void))cycle_update, METH_FASTCALL,
     "update(controller, sp_positions, sp_velocities, sp_accelerations, sp_age, sp_stamp, "
     "positions, velocities, age, stamp, dt[, sp_efforts]) -> Commands, or None: declined (nothing "
     "changed; the reference runs the cycle)"},
    {"counts", (PyCFunction)cycle_counts, METH_NOARGS,
     "counts() -> (cycles taken, cycles declined)"},
    {NULL, NULL, 0, NULL},
};

static PyTypeObject CycleType = {
    PyVarObject_HEAD_INIT(NULL, 0).tp_name = "hexa_controller._fastctl.Cycle",
    .tp_basicsize = sizeof(Cycle),
    .tp_dealloc = (destructor)cycle_dealloc,
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_doc = "The steady ENABLED cycle of Controller.update_values, in C.",
    .tp_methods = cycle_methods,
    .tp_init = (initproc)cycle_init,
    .tp_new = PyType_GenericNew,
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_fastctl", "The controller's steady ENABLED cycle in C.", -1,
    NULL, NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC PyInit__fastctl(void)
{
    struct {
        PyObject **slot;
        const char *name;
    } names[] = {
        {&s_state, "state"},     {&s_hold, "_hold"},         {&s_loops, "loops"},
        {&s_reason, "reason"},   {&s_sp_prev, "_sp_prev"},   {&s_sp_acc, "_sp_acc"},
        {&s_time, "time"},       {&s_cycles, "cycles"},      {&s_stale, "_stale"},
        {&s_present, "present"}, {&s_last_q, "_last_q"},     {&s_gains, "gains"},
        {&s_integral, "integral"}, {&s_rate, "rate"},        {&s_effort, "effort"},
        {&s_limited, "limited"}, {&s_q_prev, "_q_prev"},
    };
    for (size_t i = 0; i < sizeof(names) / sizeof(names[0]); i++) {
        *names[i].slot = PyUnicode_InternFromString(names[i].name);
        if (*names[i].slot == NULL)
            return NULL;
    }
    if (PyType_Ready(&CycleType) < 0)
        return NULL;
    PyObject *m = PyModule_Create(&module);
    if (m == NULL)
        return NULL;
    Py_INCREF(&CycleType);
    if (PyModule_AddObject(m, "Cycle", (PyObject *)&CycleType) < 0) {
        Py_DECREF(&CycleType);
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
