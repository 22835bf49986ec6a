#include "hexa_plant.h"

#include <math.h>
#include <stddef.h>
#include <string.h>

#define TWO_PI (2.0 * 3.14159265358979323846)
#define EXPM_MAX 5

/* Python's min(a, b) / max(a, b) for two floats: the first unless the second is smaller/larger. */
static double py_min(double a, double b)
{
    return b < a ? b : a;
}

static double py_max(double a, double b)
{
    return b > a ? b : a;
}

void hexa_plant_defaults(hexa_plant_params_t *p)
{
    p->torque_constant = 0.05;
    p->gear_ratio = 20.0;
    p->rotor_inertia = 1.2e-5;
    p->load_inertia = 0.040;
    p->viscous_friction = 0.05;
    p->coulomb_friction = 0.06;
    p->static_friction = 0.08;
    p->current_limit = 10.0;
    p->current_loop_tau = 3.0e-4;
    p->winding_resistance = 0.8;
    p->supply_voltage = 24.0;
    p->has_supply_voltage = 1;
    p->brake_torque = 20.0;
    p->counts_per_rev = 1L << 20;
    p->velocity_filter_tau = 1.0e-3;
    p->substeps = 2;
    p->mechanism = 0;
    memset(&p->model, 0, sizeof p->model);
    p->model.singular_pivot = 1e-9;
}

double hexa_plant_inertia(const hexa_plant_params_t *p)
{
    return p->load_inertia + p->gear_ratio * p->gear_ratio * p->rotor_inertia;
}

int hexa_plant_check(const hexa_plant_params_t *p, const char **what)
{
    const double all[] = {p->torque_constant, p->gear_ratio, p->rotor_inertia, p->load_inertia,
                          p->viscous_friction, p->coulomb_friction, p->static_friction,
                          p->current_limit, p->current_loop_tau, p->winding_resistance,
                          p->supply_voltage, p->brake_torque, p->velocity_filter_tau};
    size_t i;

    *what = "plant: every parameter must be finite";
    for (i = 0; i < sizeof all / sizeof all[0]; i++) {
        if (!isfinite(all[i])) {
            return -1;
        }
    }
    *what = "plant: torque_constant, gear_ratio, current_limit, winding_resistance must be > 0";
    if (!(p->torque_constant > 0.0 && p->gear_ratio > 0.0 && p->current_limit > 0.0
          && p->winding_resistance > 0.0)) {
        return -1;
    }
    *what = "plant: inertias, frictions, current_loop_tau, brake_torque, velocity_filter_tau "
            "must be >= 0";
    if (p->rotor_inertia < 0.0 || p->load_inertia < 0.0 || p->viscous_friction < 0.0
        || p->coulomb_friction < 0.0 || p->static_friction < 0.0 || p->current_loop_tau < 0.0
        || p->brake_torque < 0.0 || p->velocity_filter_tau < 0.0) {
        return -1;
    }
    *what = "plant: load_inertia + gear_ratio^2 rotor_inertia must be > 0";
    if (!(hexa_plant_inertia(p) > 0.0)) {
        return -1;
    }
    *what = "plant.static_friction must be >= coulomb_friction";
    if (p->static_friction < p->coulomb_friction) {
        return -1;
    }
    *what = "plant.supply_voltage: must be > 0 or null";
    if (p->has_supply_voltage && !(p->supply_voltage > 0.0)) {
        return -1;
    }
    *what = "plant.counts_per_rev: must be an integer in 2..2^30";
    if (p->counts_per_rev < 2 || p->counts_per_rev > (1L << 30)) {
        return -1;
    }
    *what = "plant.substeps: must be an integer in 1..100";
    if (p->substeps < 1 || p->substeps > 100) {
        return -1;
    }
    if (p->mechanism) {
        const hexa_dyn_model_t *m = &p->model;
        const double *all_m = (const double *)(const void *)m;
        size_t n = sizeof *m / sizeof(double);
        *what = "mechanism: every value must be finite";
        for (i = 0; i < n; i++) {
            if (!isfinite(all_m[i])) {
                return -1;
            }
        }
        *what = "mechanism: ring_radius, rod_length, mass, drive_inertia must be > 0";
        if (!(m->ring_radius > 0.0 && m->rod_length > 0.0 && m->mass > 0.0
              && m->drive_inertia > 0.0 && m->singular_pivot > 0.0)) {
            return -1;
        }
    }
    *what = "";
    return 0;
}

/* c = a b (n x n, row-major in EXPM_MAX x EXPM_MAX storage); sums in Python's order. */
static void mat_mul(int n, double a[EXPM_MAX][EXPM_MAX], double b[EXPM_MAX][EXPM_MAX],
                    double c[EXPM_MAX][EXPM_MAX])
{
    double out[EXPM_MAX][EXPM_MAX];
    int i, j, k;

    for (i = 0; i < n; i++) {
        for (j = 0; j < n; j++) {
            double s = 0.0;
            for (k = 0; k < n; k++) {
                s += a[i][k] * b[k][j];
            }
            out[i][j] = s;
        }
    }
    for (i = 0; i < n; i++) {
        for (j = 0; j < n; j++) {
            c[i][j] = out[i][j];
        }
    }
}

/* plant.py _expm: scaling and squaring of a 24-term Taylor series, operation for operation. */
static void expm(int n, double a[EXPM_MAX][EXPM_MAX], double result[EXPM_MAX][EXPM_MAX])
{
    double m[EXPM_MAX][EXPM_MAX], term[EXPM_MAX][EXPM_MAX];
    double norm = 0.0, scale;
    int i, j, k, s = 0;

    for (i = 0; i < n; i++) {
        double row = 0.0;
        for (j = 0; j < n; j++) {
            row += fabs(a[i][j]);
        }
        if (i == 0 || row > norm) {
            norm = row;
        }
    }
    while (norm > 0.5) {
        norm /= 2.0;
        s++;
    }
    scale = ldexp(1.0, -s);
    for (i = 0; i < n; i++) {
        for (j = 0; j < n; j++) {
            m[i][j] = a[i][j] * scale;
            result[i][j] = (i == j) ? 1.0 : 0.0;
            term[i][j] = result[i][j];
        }
    }
    for (k = 1; k < 25; k++) {
        mat_mul(n, term, m, term);
        for (i = 0; i < n; i++) {
            for (j = 0; j < n; j++) {
                term[i][j] = term[i][j] / (double)k;
                result[i][j] = result[i][j] + term[i][j];
            }
        }
    }
    for (k = 0; k < s; k++) {
        mat_mul(n, result, result, result);
    }
}

static void discretise(const hexa_plant_params_t *p, double h, hexa_discrete_t *d)
{
    double J = hexa_plant_inertia(p), b = p->viscous_friction;
    double kt = p->gear_ratio * p->torque_constant;
    double aug[EXPM_MAX][EXPM_MAX] = {{0.0}}, e[EXPM_MAX][EXPM_MAX];
    int i, j;

    if (p->current_loop_tau > 0.0) {
        double lag = 1.0 / p->current_loop_tau;
        /* x = (i, v, q), u = (i_ref, tau_f): expm of [[A, B], [0, 0]] h */
        aug[0][0] = -lag;
        aug[0][3] = lag;
        aug[1][0] = kt / J;
        aug[1][1] = -b / J;
        aug[1][4] = 1.0 / J;
        aug[2][1] = 1.0;
        for (i = 0; i < 5; i++) {
            for (j = 0; j < 5; j++) {
                aug[i][j] = aug[i][j] * h;
            }
        }
        expm(5, aug, e);
        d->ii = e[0][0];
        d->iu = e[0][3];
        d->vi = e[1][0];
        d->vv = e[1][1];
        d->vu = e[1][3];
        d->vf = e[1][4];
        d->qi = e[2][0];
        d->qv = e[2][1];
        d->qu = e[2][3];
        d->qf = e[2][4];
        return;
    }
    /* ideal current source: x = (v, q), u = (i_ref, tau_f) */
    aug[0][0] = -b / J;
    aug[0][2] = kt / J;
    aug[0][3] = 1.0 / J;
    aug[1][0] = 1.0;
    for (i = 0; i < 4; i++) {
        for (j = 0; j < 4; j++) {
            aug[i][j] = aug[i][j] * h;
        }
    }
    expm(4, aug, e);
    d->ii = 0.0;
    d->iu = 1.0;
    d->vi = 0.0;
    d->vv = e[0][0];
    d->vu = e[0][2];
    d->vf = e[0][3];
    d->qi = 0.0;
    d->qv = e[1][0];
    d->qu = e[1][2];
    d->qf = e[1][3];
}

int hexa_plant_init(hexa_plant_t *pl, const hexa_plant_params_t *p, double dt,
                    const double q0[HEXA_NUM_AXES])
{
    int k;

    pl->p = *p;
    pl->dt = dt;
    pl->h = dt / (double)p->substeps;
    discretise(p, pl->h, &pl->d);
    for (k = 0; k < HEXA_NUM_AXES; k++) {
        pl->q[k] = q0[k];
        pl->v[k] = 0.0;
        pl->current[k] = 0.0;
        pl->stuck[k] = 0;
        pl->saturated[k] = 0;
    }
    pl->time = 0.0;
    /* mean of the current lag over a sub-step: i_ref + (i - i_ref) avg_current */
    pl->avg_current = p->current_loop_tau > 0.0 ? (1.0 - pl->d.ii) * p->current_loop_tau / pl->h
                                                : 0.0;
    memset(&pl->mech, 0, sizeof pl->mech);
    if (p->mechanism) {
        return hexa_mech_init(&pl->mech, &p->model, q0);
    }
    return 0;
}

double hexa_plant_torque(const hexa_plant_t *pl, int axis)
{
    return (pl->p.gear_ratio * pl->p.torque_constant) * pl->current[axis];
}

/* The closed chain: each sub-step, the currents as in the independent model (limit, back-EMF,
 * lag), their mean torque into one step of the mechanism with viscous and dry friction. */
static void step_mechanism(hexa_plant_t *pl, const double torque[HEXA_NUM_AXES], int brake)
{
    const hexa_plant_params_t *p = &pl->p;
    const hexa_discrete_t *d = &pl->d;
    double kt = p->gear_ratio * p->torque_constant, imax = p->current_limit;
    double res = p->winding_resistance, vbus = p->supply_voltage;
    double fb = brake ? p->brake_torque : 0.0;
    double req[HEXA_NUM_AXES], tau[HEXA_NUM_AXES], dry[HEXA_NUM_AXES];
    int k, n;

    for (k = 0; k < HEXA_NUM_AXES; k++) {
        req[k] = torque[k] / kt;
        if (!isfinite(req[k])) {
            req[k] = 0.0;
        }
        pl->saturated[k] = 0;
    }
    for (n = 0; n < p->substeps; n++) {
        for (k = 0; k < HEXA_NUM_AXES; k++) {
            double lo = -imax, hi = imax, iref, vk = pl->v[k];
            if (p->has_supply_voltage) {
                double emf = kt * vk;
                lo = py_min(imax, py_max(lo, (-vbus - emf) / res));
                hi = py_max(-imax, py_min(hi, (vbus - emf) / res));
            }
            if (req[k] > hi) {
                iref = hi;
                pl->saturated[k] = 1;
            } else if (req[k] < lo) {
                iref = lo;
                pl->saturated[k] = 1;
            } else {
                iref = req[k];
            }
            tau[k] = kt * (iref + (pl->current[k] - iref) * pl->avg_current);
            pl->current[k] = d->ii * pl->current[k] + d->iu * iref;
            dry[k] = pl->stuck[k] ? INFINITY
                                  : (vk == 0.0 ? p->static_friction : p->coulomb_friction) + fb;
        }
        (void)hexa_mech_step(&pl->mech, &p->model, pl->h, tau, p->viscous_friction, dry);
        for (k = 0; k < HEXA_NUM_AXES; k++) {
            pl->q[k] = pl->mech.q[k];
            pl->v[k] = pl->mech.v[k];
        }
    }
    pl->time += pl->dt;
}

void hexa_plant_step(hexa_plant_t *pl, const double torque[HEXA_NUM_AXES], int brake)
{
    const hexa_plant_params_t *p = &pl->p;
    const hexa_discrete_t *d = &pl->d;
    double kt = p->gear_ratio * p->torque_constant, imax = p->current_limit;
    double ke_n = p->torque_constant * p->gear_ratio;
    double res = p->winding_resistance, vbus = p->supply_voltage;
    double fc0 = p->coulomb_friction, fs0 = p->static_friction, fb = p->brake_torque;
    double half_h = 0.5 * pl->h;
    int k, n;

    if (p->mechanism) {
        step_mechanism(pl, torque, brake);
        return;
    }
    for (k = 0; k < HEXA_NUM_AXES; k++) {
        double req = torque[k] / kt;
        double fc = fc0, fs = fs0;
        double qk = pl->q[k], vk = pl->v[k], ik = pl->current[k];
        int sat = 0;

        if (!isfinite(req)) {
            req = 0.0;
        }
        if (brake) {
            fc = fc0 + fb;
            fs = fs0 + fb;
        }
        for (n = 0; n < p->substeps; n++) {
            double lo = -imax, hi = imax, iref, v_free, limit;

            if (p->has_supply_voltage) {
                /* |R i + Ke N v| <= V within the current limit */
                double emf = ke_n * vk;
                lo = py_min(imax, py_max(lo, (-vbus - emf) / res));
                hi = py_max(-imax, py_min(hi, (vbus - emf) / res));
            }
            if (req > hi) {
                iref = hi;
                sat = 1;
            } else if (req < lo) {
                iref = lo;
                sat = 1;
            } else {
                iref = req;
            }
            if (pl->stuck[k]) {
                ik = d->ii * ik + d->iu * iref;
                vk = 0.0;
                continue;
            }
            v_free = d->vi * ik + d->vv * vk + d->vu * iref;
            limit = d->vf * (vk == 0.0 ? fs : fc);
            if (-limit <= v_free && v_free <= limit) {
                /* dry friction absorbs the motion within this sub-step: stick */
                qk += half_h * vk;
                vk = 0.0;
            } else {
                double tf = v_free > 0.0 ? -fc : fc;
                qk += d->qi * ik + d->qv * vk + d->qu * iref + d->qf * tf;
                vk = v_free + d->vf * tf;
            }
            ik = d->ii * ik + d->iu * iref;
        }
        pl->q[k] = qk;
        pl->v[k] = vk;
        pl->current[k] = ik;
        pl->saturated[k] = sat;
    }
    pl->time += pl->dt;
}

void hexa_plant_encoder_counts(const hexa_plant_t *pl, int64_t counts[HEXA_NUM_AXES])
{
    double scale = (double)pl->p.counts_per_rev / TWO_PI;
    int k;

    for (k = 0; k < HEXA_NUM_AXES; k++) {
        counts[k] = (int64_t)floor(pl->q[k] * scale);
    }
}

void hexa_velocity_init(hexa_velocity_t *ve, double dt, double tau, int32_t counts_per_rev)
{
    int k;

    ve->gain = tau <= 0.0 ? 1.0 : 1.0 - exp(-dt / tau);
    ve->scale = TWO_PI / ((double)counts_per_rev * dt);
    ve->has_last = 0;
    for (k = 0; k < HEXA_NUM_AXES; k++) {
        ve->last[k] = 0;
        ve->velocity[k] = 0.0;
    }
}

void hexa_velocity_update(hexa_velocity_t *ve, const int64_t counts[HEXA_NUM_AXES])
{
    int k;

    for (k = 0; k < HEXA_NUM_AXES; k++) {
        if (ve->has_last) {
            double ve_k = ve->velocity[k];
            ve->velocity[k] = ve_k + ve->gain * ((double)(counts[k] - ve->last[k]) * ve->scale - ve_k);
        }
        ve->last[k] = counts[k];
    }
    ve->has_last = 1;
}
