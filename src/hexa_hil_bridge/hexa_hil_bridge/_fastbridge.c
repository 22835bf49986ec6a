/*
 * hexa_hil_bridge._fastbridge: the bridge's feedback path in C (FeedbackAxes).
 *
 * The Python class hexa_hil_bridge.feedback.FeedbackAxes is the reference: this file computes
 * the same thing, frame by frame, with the same floating-point operations in the same order,
 * so the results agree bit for bit (a test holds both to that over genuine, lost and forged
 * frames). It exists because the bridge takes six feedback frames every 2 ms cycle in the
 * control process, and in Python each cost 5-14 us of the cycle's time under the GIL.
 *
 * Units: positions rad (multi-turn), velocities rad/s, stamps s; the wire position is the
 * 20-bit angle within the turn (counts, 2^20 per revolution).
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stdint.h>
#include <string.h>

/* Result codes (hexa_hil_bridge.feedback). */
enum { TAKEN = 0, COMPLETE = 1, CRC = 2, HELD = 3, COUNTER = 4, IMPLAUSIBLE = 5 };

#define AXES 6
#define STALE_CYCLES 8.0
#define V_LSB (1.0 / 128.0)
#define V_WIRE 15.99
#define CPR 1048576.0 /* counts per revolution, 2^20 */
#define POS_MASK 0xFFFFF
#define POS_HALF 0x80000
#define CRC_POLY 0x2F
#define CRC_INIT 0xFF
#define CRC_XOROUT 0xFF
#define FB_BASE 0x200

static uint8_t crc_table[256];
static uint8_t crc_after_id[AXES]; /* the CRC register after the two id bytes of 0x200 + a */
static uint8_t crc_after_cmd[2];   /* the same, of 0x100 + group (HOST_CMD_A/B) */
static double two_pi;
static double q_lsb;

typedef struct {
    PyObject_HEAD
    double dt, stale, two_dt, speed, acc;
    int has_counter[AXES], counter[AXES];
    int has_last_t[AXES];
    double last_t[AXES];
    int has_held[AXES], held_counter[AXES];
    int64_t held_wire[AXES];
    double held_velocity[AXES];
    int has_wire[AXES];
    int64_t wire[AXES], counts[AXES];
    double positions[AXES], velocities[AXES];
    int flag_bits[AXES];
    int fresh;
} Axes;

static void init_tables(void)
{
    for (int i = 0; i < 256; i++) {
        unsigned c = (unsigned)i;
        for (int k = 0; k < 8; k++)
            c = (c & 0x80) ? ((c << 1) ^ CRC_POLY) & 0xFF : (c << 1) & 0xFF;
        crc_table[i] = (uint8_t)c;
    }
    for (int a = 0; a < AXES; a++) {
        unsigned id = FB_BASE + (unsigned)a, c = CRC_INIT;
        c = crc_table[c ^ (id & 0xFF)];
        c = crc_table[c ^ ((id >> 8) & 0xFF)];
        crc_after_id[a] = (uint8_t)c;
    }
    for (int g = 0; g < 2; g++) {
        unsigned id = 0x100 + (unsigned)g, c = CRC_INIT;
        c = crc_table[c ^ (id & 0xFF)];
        c = crc_table[c ^ ((id >> 8) & 0xFF)];
        crc_after_cmd[g] = (uint8_t)c;
    }
    two_pi = 2.0 * M_PI;
    q_lsb = two_pi / CPR;
}

/* The shortest signed step modulo one turn, -2^19 .. 2^19-1 counts. */
static int64_t signed_step(int64_t delta)
{
    return ((delta + POS_HALF) & POS_MASK) - POS_HALF;
}

static int consistent(const Axes *s, double dq, double v0, double v1)
{
    double acc = s->acc, dt = s->dt, dv;
    if (acc == 0.0 || !(fabs(v0) < V_WIRE))
        return 1; /* off, or the velocity before unknown (NaN) or clipped on the wire */
    dv = fabs(v1 - v0);
    if (dv > acc * dt + 2.0 * V_LSB)
        return 0;
    if (fabs(v1) >= V_WIRE)
        return 1;
    return fabs(dq - 0.5 * dt * (v0 + v1)) <= dt * (dv + 0.25 * acc * dt + V_LSB) + 2.0 * q_lsb;
}

static int take_fields(Axes *s, int a, int counter, int flag_bits, int64_t wire, double velocity,
                       double stamp)
{
    int has_last = s->has_counter[a];
    int last_counter = s->counter[a];
    double v0 = s->velocities[a], q;
    int64_t counts;
    if (s->has_last_t[a] && stamp - s->last_t[a] > s->stale)
        has_last = 0; /* the 4-bit counter may have wrapped since: start again */
    if (!has_last || ((counter - last_counter) & 0xF) != 1) {
        if (!s->has_held[a] || ((counter - s->held_counter[a]) & 0xF) != 1
            || !consistent(s, (double)signed_step(wire - s->held_wire[a]) * two_pi / CPR,
                           s->held_velocity[a], velocity)) {
            if (has_last && counter == last_counter) {
                s->has_held[a] = 0; /* a repeat never continues */
            } else {
                s->has_held[a] = 1;
                s->held_counter[a] = counter;
                s->held_wire[a] = wire;
                s->held_velocity[a] = velocity;
            }
            return has_last ? COUNTER : HELD;
        }
        v0 = NAN; /* a new start after the held frame: only the speed bound below */
    }
    s->has_held[a] = 0;
    counts = s->has_wire[a] ? s->counts[a] + signed_step(wire - s->wire[a]) : wire;
    q = (double)counts * two_pi / CPR;
    if (s->has_last_t[a]) {
        double dq = q - s->positions[a];
        double gap = stamp - s->last_t[a];
        double allowed = s->speed * (s->two_dt > gap ? s->two_dt : gap); /* as Python's max */
        if (fabs(dq) > allowed || !consistent(s, dq, v0, velocity))
            return IMPLAUSIBLE;
    }
    s->has_counter[a] = 1;
    s->counter[a] = counter;
    s->has_wire[a] = 1;
    s->wire[a] = wire;
    s->counts[a] = counts;
    s->has_last_t[a] = 1;
    s->last_t[a] = stamp;
    s->positions[a] = q;
    s->velocities[a] = velocity;
    s->flag_bits[a] = flag_bits;
    s->fresh |= 1 << a;
    if (s->fresh == 0x3F) {
        s->fresh = 0;
        return COMPLETE;
    }
    return TAKEN;
}

static int read_axis(PyObject *o, int *axis)
{
    long v = PyLong_AsLong(o);
    if (v == -1 && PyErr_Occurred())
        return -1;
    if (v < 0 || v >= AXES) {
        PyErr_Format(PyExc_ValueError, "axis must be 0..5, got %ld", v);
        return -1;
    }
    *axis = (int)v;
    return 0;
}

static PyObject *Axes_take(Axes *s, PyObject *const *args, Py_ssize_t nargs)
{
    int a;
    const uint8_t *d;
    Py_ssize_t n;
    double stamp;
    unsigned c;
    uint64_t v;
    int raw_velocity;
    if (nargs != 3) {
        PyErr_SetString(PyExc_TypeError, "take(axis, data, stamp)");
        return NULL;
    }
    if (read_axis(args[0], &a) < 0)
        return NULL;
    stamp = PyFloat_AsDouble(args[2]); /* first: it may run Python code */
    if (stamp == -1.0 && PyErr_Occurred())
        return NULL;
    if (PyBytes_CheckExact(args[1])) {
        d = (const uint8_t *)PyBytes_AS_STRING(args[1]);
        n = PyBytes_GET_SIZE(args[1]);
    } else if (PyByteArray_CheckExact(args[1])) {
        d = (const uint8_t *)PyByteArray_AS_STRING(args[1]);
        n = PyByteArray_GET_SIZE(args[1]);
    } else {
        PyErr_SetString(PyExc_TypeError, "take: data must be bytes or bytearray");
        return NULL;
    }
    if (n != 6) {
        PyErr_Format(PyExc_ValueError, "take: a feedback frame has 6 bytes, got %zd", n);
        return NULL;
    }
    c = crc_after_id[a];
    for (int i = 1; i < 6; i++)
        c = crc_table[c ^ d[i]];
    if ((c ^ CRC_XOROUT) != d[0])
        return PyLong_FromLong(CRC);
    v = (uint64_t)d[1] | (uint64_t)d[2] << 8 | (uint64_t)d[3] << 16 | (uint64_t)d[4] << 24
        | (uint64_t)d[5] << 32;
    raw_velocity = (int)(v >> 28);
    if (raw_velocity & 0x800)
        raw_velocity -= 4096;
    return PyLong_FromLong(take_fields(s, a, (int)(v & 0xF), (int)((v >> 4) & 0xF),
                                       (int64_t)((v >> 8) & POS_MASK), raw_velocity * V_LSB,
                                       stamp));
}

static PyObject *Axes_take_fields(Axes *s, PyObject *const *args, Py_ssize_t nargs)
{
    int a;
    long counter, flags;
    long long wire;
    double velocity, stamp;
    if (nargs != 6) {
        PyErr_SetString(PyExc_TypeError,
                        "take_fields(axis, counter, flag_bits, wire, velocity, stamp)");
        return NULL;
    }
    if (read_axis(args[0], &a) < 0)
        return NULL;
    /* each conversion checked at once: the next one must not run with an error set */
    if ((counter = PyLong_AsLong(args[1])) == -1 && PyErr_Occurred())
        return NULL;
    if ((flags = PyLong_AsLong(args[2])) == -1 && PyErr_Occurred())
        return NULL;
    if ((wire = PyLong_AsLongLong(args[3])) == -1 && PyErr_Occurred())
        return NULL;
    if ((velocity = PyFloat_AsDouble(args[4])) == -1.0 && PyErr_Occurred())
        return NULL;
    if ((stamp = PyFloat_AsDouble(args[5])) == -1.0 && PyErr_Occurred())
        return NULL;
    /* modulo their widths, as the Python class takes them */
    return PyLong_FromLong(take_fields(s, a, (int)(counter & 0xF), (int)(flags & 0xF),
                                       (int64_t)(wire & POS_MASK), velocity, stamp));
}

static PyObject *Axes_resync(Axes *s, PyObject *Py_UNUSED(ignored))
{
    for (int a = 0; a < AXES; a++) {
        s->has_wire[a] = 0;
        s->counts[a] = 0;
        s->positions[a] = NAN;
        s->has_last_t[a] = 0;
    }
    s->fresh = 0;
    Py_RETURN_NONE;
}

static PyObject *Axes_forget_counters(Axes *s, PyObject *Py_UNUSED(ignored))
{
    for (int a = 0; a < AXES; a++)
        s->has_counter[a] = 0;
    Py_RETURN_NONE;
}

static PyObject *double_tuple(const double *x)
{
    PyObject *t = PyTuple_New(AXES);
    if (t == NULL)
        return NULL;
    for (int a = 0; a < AXES; a++) {
        PyObject *f = PyFloat_FromDouble(x[a]);
        if (f == NULL) {
            Py_DECREF(t);
            return NULL;
        }
        PyTuple_SET_ITEM(t, a, f);
    }
    return t;
}

static PyObject *Axes_get_positions(Axes *s, void *Py_UNUSED(closure))
{
    return double_tuple(s->positions);
}

static PyObject *Axes_get_velocities(Axes *s, void *Py_UNUSED(closure))
{
    return double_tuple(s->velocities);
}

static PyObject *Axes_get_flag_bits(Axes *s, void *Py_UNUSED(closure))
{
    return Py_BuildValue("(iiiiii)", s->flag_bits[0], s->flag_bits[1], s->flag_bits[2],
                         s->flag_bits[3], s->flag_bits[4], s->flag_bits[5]);
}

static PyObject *Axes_get_fresh(Axes *s, void *Py_UNUSED(closure))
{
    return PyLong_FromLong(s->fresh);
}

static int Axes_init(Axes *s, PyObject *args, PyObject *kwds)
{
    static char *names[] = {"cycle_hz", "max_drive_speed", "max_drive_acceleration", NULL};
    double hz, speed, acc;
    if (!PyArg_ParseTupleAndKeywords(args, kwds, "ddd", names, &hz, &speed, &acc))
        return -1;
    if (!(hz > 0.0) || !(speed > 0.0) || !(acc >= 0.0) || !isfinite(hz) || !isfinite(speed)
        || !isfinite(acc)) {
        PyErr_SetString(PyExc_ValueError,
                        "FeedbackAxes: cycle_hz and max_drive_speed must be > 0, "
                        "max_drive_acceleration >= 0, all finite");
        return -1;
    }
    memset((char *)s + sizeof(PyObject), 0, sizeof(Axes) - sizeof(PyObject));
    s->dt = 1.0 / hz;
    s->stale = STALE_CYCLES / hz;
    s->two_dt = 2.0 / hz;
    s->speed = speed;
    s->acc = acc;
    for (int a = 0; a < AXES; a++) {
        s->positions[a] = NAN;
        s->velocities[a] = NAN;
    }
    return 0;
}

static PyMethodDef Axes_methods[] = {
    {"take", (PyCFunction)(void (*)(void))Axes_take, METH_FASTCALL,
     "take(axis, data, stamp) -> code: one 6-byte TARGET_FB frame (CRC, decode, checks)"},
    {"take_fields", (PyCFunction)(void (*)(void))Axes_take_fields, METH_FASTCALL,
     "take_fields(axis, counter, flag_bits, wire, velocity, stamp) -> code"},
    {"resync", (PyCFunction)Axes_resync, METH_NOARGS,
     "Forget the multi-turn counts: the next frames start from the angles within the turn."},
    {"forget_counters", (PyCFunction)Axes_forget_counters, METH_NOARGS,
     "Frames were dropped: each axis starts again with two consecutive frames."},
    {NULL, NULL, 0, NULL},
};

static PyGetSetDef Axes_getset[] = {
    {"positions", (getter)Axes_get_positions, NULL, "rad, multi-turn, per axis", NULL},
    {"velocities", (getter)Axes_get_velocities, NULL, "rad/s, per axis", NULL},
    {"flag_bits", (getter)Axes_get_flag_bits, NULL, "the four AxisFlag bits, per axis", NULL},
    {"fresh", (getter)Axes_get_fresh, NULL, "bit mask of the axes taken since the last set",
     NULL},
    {NULL, NULL, NULL, NULL, NULL},
};

static PyTypeObject AxesType = {
    PyVarObject_HEAD_INIT(NULL, 0).tp_name = "hexa_hil_bridge._fastbridge.FeedbackAxes",
    .tp_basicsize = sizeof(Axes),
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_doc = "Per-axis feedback state of the six drives (hexa_hil_bridge.feedback).",
    .tp_new = PyType_GenericNew,
    .tp_init = (initproc)Axes_init,
    .tp_methods = Axes_methods,
    .tp_getset = Axes_getset,
};

/*
 * The hexa_ipc receive path (IpcBus._take_mmsg is the reference): every packet waiting on one
 * connection, read with recvmmsg, appended to a list as RawFrame tuples (stamp, arbitration id,
 * data, is_error, flags, dlc). The packet: "<dIBBB" (15 bytes) then the data. The buffers are
 * the call's own (on its stack, 10 KB): building the tuples can run the garbage collector, and a
 * finalizer can let another thread read another bus meanwhile.
 */
#if defined(__linux__) && defined(__BYTE_ORDER__) && __BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__
#include <errno.h>
#include <limits.h>
#include <sys/socket.h>
#define HAVE_TAKE_PACKETS 1
#define PK_HEAD 15
#define PK_SLOT (PK_HEAD + 64)
#define PK_VLEN 64
#define PK_ERROR_FLAG 4
static PyObject *struct_error;

static PyObject *raw_frame(const unsigned char *p, Py_ssize_t len)
{
    double stamp;
    uint32_t arb;
    memcpy(&stamp, p, 8);
    memcpy(&arb, p + 8, 4);
    unsigned flags = p[12], dlc = p[13];
    return Py_BuildValue("(dky#Oii)", stamp, (unsigned long)arb, (const char *)p + PK_HEAD, len,
                         (flags & PK_ERROR_FLAG) ? Py_True : Py_False, (int)flags, (int)dlc);
}

static PyObject *take_packets(PyObject *Py_UNUSED(mod), PyObject *const *args, Py_ssize_t nargs)
{
    if (nargs != 2 || !PyList_Check(args[1])) {
        PyErr_SetString(PyExc_TypeError, "take_packets(fd, batch: list)");
        return NULL;
    }
    long fd_long = PyLong_AsLong(args[0]);
    if (fd_long == -1 && PyErr_Occurred())
        return NULL;
    if (fd_long < 0 || fd_long > INT_MAX) {
        PyErr_SetString(PyExc_ValueError, "take_packets: fd out of range");
        return NULL;
    }
    int fd = (int)fd_long;
    PyObject *batch = args[1];
    unsigned char pk_buf[PK_VLEN * PK_SLOT];
    struct iovec pk_iov[PK_VLEN];
    struct mmsghdr pk_hdr[PK_VLEN];
    for (;;) {
        memset(pk_hdr, 0, sizeof(pk_hdr));
        for (int k = 0; k < PK_VLEN; k++) {
            pk_iov[k].iov_base = pk_buf + k * PK_SLOT;
            pk_iov[k].iov_len = PK_SLOT;
            pk_hdr[k].msg_hdr.msg_iov = &pk_iov[k];
            pk_hdr[k].msg_hdr.msg_iovlen = 1;
        }
        int got = recvmmsg(fd, pk_hdr, PK_VLEN, MSG_DONTWAIT, NULL);
        if (got < 0) /* EAGAIN: empty; else (reset, ...): as a closed peer */
            return PyBool_FromLong(errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR);
        for (int k = 0; k < got; k++) {
            unsigned size = pk_hdr[k].msg_len;
            const unsigned char *p = pk_buf + k * PK_SLOT;
            if (size == 0) /* the peer closed its end */
                Py_RETURN_FALSE;
            if (size < PK_HEAD) { /* what struct.unpack_from says of it */
                PyErr_Format(struct_error,
                             "unpack_from requires a buffer of at least %d bytes for unpacking "
                             "%d bytes at offset 0 (actual buffer size is %u)",
                             PK_HEAD, PK_HEAD, size);
                return NULL;
            }
            unsigned n = p[PK_HEAD - 1];
            Py_ssize_t len = size >= PK_HEAD + n ? (Py_ssize_t)n : (Py_ssize_t)(size - PK_HEAD);
            PyObject *frame = raw_frame(p, len);
            if (frame == NULL)
                return NULL;
            int rc = PyList_Append(batch, frame);
            Py_DECREF(frame);
            if (rc < 0)
                return NULL;
        }
        if (got < PK_VLEN) /* a short count: nothing more was waiting */
            Py_RETURN_TRUE;
    }
}
#endif

/*
 * The two effort commands of a cycle (codec.encode_command is the reference): HOST_CMD_A/B,
 * CRC byte then "<Bhhh" (counter, three efforts in mN*m, round half to even as Python's
 * round()). Anything the reference would refuse (a counter outside 0..15, not six numbers, NaN,
 * inf, out of the int16 range) gives None, and the caller runs the reference, which raises.
 */
#define CMD_BASE 0x100
#define EFFORT_CMD_SCALE 0.001

static PyObject *encode_commands(PyObject *Py_UNUSED(mod), PyObject *const *args,
                                 Py_ssize_t nargs)
{
    if (nargs != 2) {
        PyErr_SetString(PyExc_TypeError, "encode_commands(counter, efforts)");
        return NULL;
    }
    long counter = PyLong_Check(args[0]) ? PyLong_AsLong(args[0]) : -1;
    if (counter == -1 && PyErr_Occurred())
        PyErr_Clear();
    if (counter < 0 || counter > 15 || !PyTuple_Check(args[1]) || PyTuple_GET_SIZE(args[1]) != 6)
        Py_RETURN_NONE;
    long raw[6];
    for (int i = 0; i < 6; i++) {
        double v = PyFloat_AsDouble(PyTuple_GET_ITEM(args[1], i));
        if (v == -1.0 && PyErr_Occurred()) {
            PyErr_Clear();
            Py_RETURN_NONE;
        }
        double q = v / EFFORT_CMD_SCALE;
        if (!isfinite(q))
            Py_RETURN_NONE;
        double r = nearbyint(q); /* the default rounding mode: to nearest, ties to even */
        if (!(r >= -32768.0 && r <= 32767.0))
            Py_RETURN_NONE;
        raw[i] = (long)r;
    }
    PyObject *out = PyTuple_New(2);
    if (out == NULL)
        return NULL;
    for (int g = 0; g < 2; g++) {
        unsigned char frame[8];
        frame[1] = (unsigned char)counter;
        for (int k = 0; k < 3; k++) {
            uint16_t u = (uint16_t)(int16_t)raw[3 * g + k];
            frame[2 + 2 * k] = (unsigned char)(u & 0xFF);
            frame[3 + 2 * k] = (unsigned char)(u >> 8);
        }
        unsigned c = crc_after_cmd[g];
        for (int k = 1; k < 8; k++)
            c = crc_table[c ^ frame[k]];
        frame[0] = (unsigned char)(c ^ CRC_XOROUT);
        PyObject *item = Py_BuildValue("(iy#)", CMD_BASE + g, (const char *)frame, (Py_ssize_t)8);
        if (item == NULL) {
            Py_DECREF(out);
            return NULL;
        }
        PyTuple_SET_ITEM(out, g, item);
    }
    return out;
}

static PyMethodDef module_methods[] = {
    {"encode_commands", (PyCFunction)(void (*)(void))encode_commands, METH_FASTCALL,
     "encode_commands(counter, efforts) -> ((0x100, frame), (0x101, frame)), or None: not the "
     "common case (codec.encode_command then raises)"},
#ifdef HAVE_TAKE_PACKETS
    {"take_packets", (PyCFunction)(void (*)(void))take_packets, METH_FASTCALL,
     "take_packets(fd, batch) -> bool: every hexa_ipc packet waiting on connection fd, appended "
     "to batch as RawFrame tuples; False once the peer has closed (IpcBus._take_mmsg)"},
#endif
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_fastbridge", "The bridge's feedback and receive paths in C.", -1,
    module_methods, NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC PyInit__fastbridge(void)
{
    PyObject *m;
    init_tables();
#ifdef HAVE_TAKE_PACKETS
    PyObject *st = PyImport_ImportModule("struct");
    if (st == NULL)
        return NULL;
    struct_error = PyObject_GetAttrString(st, "error");
    Py_DECREF(st);
    if (struct_error == NULL)
        return NULL;
#endif
    if (PyType_Ready(&AxesType) < 0)
        return NULL;
    m = PyModule_Create(&module);
    if (m == NULL)
        return NULL;
    Py_INCREF(&AxesType);
    if (PyModule_AddObject(m, "FeedbackAxes", (PyObject *)&AxesType) < 0) {
        Py_DECREF(&AxesType);
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
