/*
 * hexa_kinematics._fastkin: compiled fast path of inverse() and forward().
 *
 * The pure-Python implementations in inverse.py and forward.py are the reference: this file
 * computes the same thing in C for single poses, so that one call costs well under a
 * microsecond instead of several. It never raises for bad input or an unreachable pose: it
 * returns None, and the Python caller re-runs the pure-Python code, which raises the detailed
 * error (vertex, constraint, numbers). Tests check both paths agree to the last few ulps.
 *
 * Conventions as in the Python modules: metres, radians, quaternions (x, y, z, w), drive order
 * A1 B1 A2 B2 A3 B3, cyclic order on the ring B1 A3 B2 A1 B3 A2.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <string.h>

#include "fastkin_ik.h"

static int read_doubles(PyObject *seq, double *out, Py_ssize_t n)
{
    /* 0 on success; -1 (with the Python error cleared) on anything else. */
    if (PyTuple_CheckExact(seq) && PyTuple_GET_SIZE(seq) == n) {
        for (Py_ssize_t i = 0; i < n; i++) {
            PyObject *o = PyTuple_GET_ITEM(seq, i);
            out[i] = PyFloat_CheckExact(o) ? PyFloat_AS_DOUBLE(o) : PyFloat_AsDouble(o);
            if (out[i] == -1.0 && PyErr_Occurred()) {
                PyErr_Clear();
                return -1;
            }
        }
        return 0;
    }
    PyObject *fast = PySequence_Fast(seq, "");
    if (fast == NULL) {
        PyErr_Clear();
        return -1;
    }
    if (PySequence_Fast_GET_SIZE(fast) != n) {
        Py_DECREF(fast);
        return -1;
    }
    PyObject **items = PySequence_Fast_ITEMS(fast);
    for (Py_ssize_t i = 0; i < n; i++) {
        out[i] = PyFloat_AsDouble(items[i]);
        if (out[i] == -1.0 && PyErr_Occurred()) {
            PyErr_Clear();
            Py_DECREF(fast);
            return -1;
        }
    }
    Py_DECREF(fast);
    return 0;
}

static int read_constants(PyObject *o, double *k)
{
    if (!PyTuple_CheckExact(o) || PyTuple_GET_SIZE(o) != K_COUNT) {
        PyErr_SetString(PyExc_TypeError, "_fastkin: bad constants tuple");
        return -1;
    }
    for (Py_ssize_t i = 0; i < K_COUNT; i++) {
        k[i] = PyFloat_AsDouble(PyTuple_GET_ITEM(o, i));
        if (k[i] == -1.0 && PyErr_Occurred()) {
            return -1;
        }
    }
    return 0;
}

static PyObject *float_tuple(const double *v, Py_ssize_t n)
{
    PyObject *t = PyTuple_New(n);
    if (t == NULL) {
        return NULL;
    }
    for (Py_ssize_t i = 0; i < n; i++) {
        PyObject *f = PyFloat_FromDouble(v[i]);
        if (f == NULL) {
            Py_DECREF(t);
            return NULL;
        }
        PyTuple_SET_ITEM(t, i, f);
    }
    return t;
}

/* Gap, order and drive limits on six unwrapped angles; 1 if all hold. */
static int angles_ok(const double *k, const double *q)
{
    static const int order[6] = {1, 4, 3, 0, 5, 2};
    double total = 0.0;
    for (int i = 0; i < 6; i++) {
        double d = q[order[(i + 1) % 6]] - q[order[i]];
        if (!(fabs(d) < TAU)) { /* fmod is exact and the identity below TAU: skip its cost */
            d = fmod(d, TAU);
        }
        if (d < 0.0) {
            d += TAU;
        }
        if (d < k[K_GAP]) {
            return 0;
        }
        total += d;
    }
    if (fabs(total - TAU) > 1e-6) {
        return 0;
    }
    for (int i = 0; i < 6; i++) {
        if (!(q[i] >= k[K_LIM0 + 2 * i] && q[i] <= k[K_LIM0 + 2 * i + 1])) {
            return 0;
        }
    }
    return 1;
}

/* Unwrap six raw angles next to ref into out; 1 if the gap, order and limit checks hold. */
static int ik_finish(const double *k, const double *raw, long stride, const double *ref,
                     double *out)
{
    for (int i = 0; i < 6; i++) {
        double a = raw[i * stride];
        const double dq = ref[i] - a;
        if (!(dq >= -PI_ && dq < PI_)) {
            a += TAU * nearbyint(dq / TAU);
        }
        out[i] = a;
    }
    return angles_ok(k, out);
}

/* IK of one pose with a unit quaternion, unwrapped next to ref; 1 if every check holds. */
static int ik_one(const double *k, const double *p, const double *qu, const double *ref,
                  double *out)
{
    double raw[6];
    if (!ik_raw(k, p[0], p[1], p[2], qu[0], qu[1], qu[2], qu[3], raw)) {
        return 0;
    }
    return ik_finish(k, raw, 1, ref, out);
}

/* inverse(constants, position, quaternion, reference) -> 6 angles, or None */
static PyObject *fk_inverse(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    double k[K_COUNT], p[3], qu[4], ref[6], out[6];
    if (nargs != 4) {
        PyErr_SetString(PyExc_TypeError, "inverse(constants, position, quaternion, reference)");
        return NULL;
    }
    if (read_constants(args[0], k) < 0) {
        return NULL;
    }
    if (read_doubles(args[1], p, 3) < 0 || read_doubles(args[2], qu, 4) < 0 ||
        read_doubles(args[3], ref, 6) < 0) {
        Py_RETURN_NONE;
    }
    for (int i = 0; i < 6; i++) {
        if (!isfinite(ref[i])) {
            Py_RETURN_NONE;
        }
    }
    if (!ik_one(k, p, qu, ref, out)) {
        Py_RETURN_NONE;
    }
    return float_tuple(out, 6);
}

/* Buffer of n * width doubles (C-contiguous, float64); writable if asked. 0 on success. */
static int get_doubles(PyObject *o, Py_buffer *b, Py_ssize_t n, Py_ssize_t width, int writable,
                       const char *name)
{
    if (PyObject_GetBuffer(o, b, PyBUF_C_CONTIGUOUS | PyBUF_FORMAT |
                                     (writable ? PyBUF_WRITABLE : 0)) < 0) {
        return -1;
    }
    if (b->itemsize != 8 || b->format == NULL || strcmp(b->format, "d") != 0 ||
        b->len != n * width * 8) {
        PyBuffer_Release(b);
        PyErr_Format(PyExc_ValueError, "_fastkin.inverse_batch: %s must be %zd x %zd float64",
                     name, n, width);
        return -1;
    }
    return 0;
}

#define BLOCK 32

#if defined(__x86_64__) && defined(__has_attribute)
#if __has_attribute(target_clones)
/* AVX2 where the CPU has it (4 poses per instruction), SSE2 elsewhere: the same operations in
 * the same order either way (no FMA: -ffp-contract=off), so the same bits. */
#define BATCH_CLONES __attribute__((target_clones("avx2", "default")))
#endif
#endif
#ifndef BATCH_CLONES
#define BATCH_CLONES
#endif

/* inverse() of m <= BLOCK rows of P (m,3) and Q (m,4) into out (m,6), unwrapped next to ref
 * (row j's at ref + j * ref_step), the quaternion normalised as Pose does (a norm further than
 * 1e-2 from 1, or a non-finite position, marks the row invalid); ok[j] = 1 for a valid row,
 * whose angles are in out, NaN otherwise. The same operations as ik_one() in the same order,
 * without branches; a row with two angles two turns or more apart (angles_ok's fmod) is left to
 * ik_one (ok[j] = -1), so every row gets the same bits as inverse(). */
BATCH_CLONES
static void ik_block(const double *restrict k, const double *restrict P,
                     const double *restrict Q, const double *restrict ref, long ref_step, int m,
                     double *restrict out, long *restrict ok)
{
    static const int order[6] = {1, 4, 3, 0, 5, 2};
    double px[BLOCK], py[BLOCK], pz[BLOCK], qx[BLOCK], qy[BLOCK], qz[BLOCK], qw[BLOCK];
    double rf[6][BLOCK], o[6][BLOCK];
    for (int j = 0; j < m; j++) { /* rows to columns, so that the loop below vectorises */
        px[j] = P[3 * j];
        py[j] = P[3 * j + 1];
        pz[j] = P[3 * j + 2];
        qx[j] = Q[4 * j];
        qy[j] = Q[4 * j + 1];
        qz[j] = Q[4 * j + 2];
        qw[j] = Q[4 * j + 3];
        for (int c = 0; c < 6; c++) {
            rf[c][j] = ref[j * ref_step + c];
        }
    }
    double rot[9][BLOCK], raw[6][BLOCK];
    long good_in[BLOCK];
    for (int j = 0; j < m; j++) { /* the normalised quaternion's rotation, and the input checks */
        const double x = qx[j], y = qy[j], z = qz[j], w = qw[j];
        const double nrm = sqrt(x * x + y * y + z * z + w * w);
        const double ux = x / nrm, uy = y / nrm, uz = z / nrm, uw = w / nrm;
        HK_ROTATION(ux, uy, uz, uw);
        rot[0][j] = r00, rot[1][j] = r10, rot[2][j] = r20, rot[3][j] = r01, rot[4][j] = r11;
        rot[5][j] = r21, rot[6][j] = n0, rot[7][j] = n1, rot[8][j] = n2;
        good_in[j] = (long)(fabs(px[j] + py[j] + pz[j]) < INFINITY) &
                     (long)(fabs(nrm - 1.0) <= 1e-2);
    }
    for (int i = 0; i < 3; i++) { /* one leg at a time over the block: a small loop body */
        for (int j = 0; j < m; j++) {
            good_in[j] &= ik_leg(k, i, px[j], py[j], pz[j], rot[0][j], rot[1][j], rot[2][j],
                                 rot[3][j], rot[4][j], rot[5][j], rot[6][j], rot[7][j],
                                 rot[8][j], &raw[2 * i][j], &raw[2 * i + 1][j]);
        }
    }
    for (int j = 0; j < m; j++) {
        double a[6], total = 0.0;
        long good = good_in[j];
        long turn = 0;
        for (int c = 0; c < 6; c++) {
            a[c] = raw[c][j];
        }
        const long before_angles = good; /* input and IK checks: only such a row may go scalar */
        for (int c = 0; c < 6; c++) { /* ik_finish's unwrapping */
            const double dq = rf[c][j] - a[c];
            const double moved = a[c] + TAU * nearbyint(dq / TAU);
            a[c] = (dq >= -PI_ && dq < PI_) ? a[c] : moved;
        }
        for (int i = 0; i < 6; i++) { /* angles_ok */
            double d = a[order[(i + 1) % 6]] - a[order[i]];
            /* fmod(d, TAU) where TAU <= |d| < 2 TAU is d -+ TAU, exactly (Sterbenz) */
            const double wrapped = d > 0.0 ? d - TAU : d + TAU;
            turn |= (long)!(fabs(d) < 2.0 * TAU);
            d = fabs(d) < TAU ? d : wrapped;
            d = d < 0.0 ? d + TAU : d;
            good &= (long)!(d < k[K_GAP]);
            total += d;
        }
        good &= (long)!(fabs(total - TAU) > 1e-6);
        for (int c = 0; c < 6; c++) {
            good &= (long)(a[c] >= k[K_LIM0 + 2 * c]) & (long)(a[c] <= k[K_LIM0 + 2 * c + 1]);
        }
        ok[j] = (turn & before_angles) ? -1 : good;
        for (int c = 0; c < 6; c++) {
            o[c][j] = good ? a[c] : NAN;
        }
    }
    for (int j = 0; j < m; j++) { /* columns back to rows */
        for (int c = 0; c < 6; c++) {
            out[6 * j + c] = o[c][j];
        }
    }
}

/* inverse_batch(constants, P (n,3), Q (n,4), ref (6,) or (n,6), out (n,6), valid (n,) uint8)
 * Row by row as inverse() on Pose(P[k], Q[k]): the quaternion is normalised as Pose does (and a
 * norm further than 1e-2 from 1, or a non-finite position, marks the row invalid). Invalid rows
 * get NaN angles. Returns the number of valid rows. */
static PyObject *fk_inverse_batch(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    double k[K_COUNT];
    if (nargs != 6) {
        PyErr_SetString(PyExc_TypeError, "inverse_batch(constants, P, Q, ref, out, valid)");
        return NULL;
    }
    if (read_constants(args[0], k) < 0) {
        return NULL;
    }
    Py_buffer bp, bq, br, bo, bv;
    if (PyObject_GetBuffer(args[1], &bp, PyBUF_C_CONTIGUOUS | PyBUF_FORMAT) < 0) {
        return NULL;
    }
    const Py_ssize_t n = bp.len / 24;
    PyBuffer_Release(&bp);
    if (get_doubles(args[1], &bp, n, 3, 0, "P") < 0) {
        return NULL;
    }
    if (get_doubles(args[2], &bq, n, 4, 0, "Q") < 0) {
        PyBuffer_Release(&bp);
        return NULL;
    }
    if (PyObject_GetBuffer(args[3], &br, PyBUF_C_CONTIGUOUS | PyBUF_FORMAT) < 0) {
        PyBuffer_Release(&bp);
        PyBuffer_Release(&bq);
        return NULL;
    }
    const Py_ssize_t ref_rows = (br.len == 48) ? 1 : n;
    PyBuffer_Release(&br);
    if (get_doubles(args[3], &br, ref_rows, 6, 0, "ref") < 0) {
        PyBuffer_Release(&bp);
        PyBuffer_Release(&bq);
        return NULL;
    }
    if (get_doubles(args[4], &bo, n, 6, 1, "out") < 0) {
        PyBuffer_Release(&bp);
        PyBuffer_Release(&bq);
        PyBuffer_Release(&br);
        return NULL;
    }
    int bad = PyObject_GetBuffer(args[5], &bv, PyBUF_C_CONTIGUOUS | PyBUF_WRITABLE) < 0;
    if (!bad && bv.len != n) {
        PyBuffer_Release(&bv);
        PyErr_SetString(PyExc_ValueError, "_fastkin.inverse_batch: valid must be n bytes");
        bad = 1;
    }
    if (bad) {
        PyBuffer_Release(&bp);
        PyBuffer_Release(&bq);
        PyBuffer_Release(&br);
        PyBuffer_Release(&bo);
        return NULL;
    }
    const double *P = bp.buf, *Q = bq.buf, *ref = br.buf;
    double *out = bo.buf;
    unsigned char *valid = bv.buf;
    Py_ssize_t count = 0;
    Py_BEGIN_ALLOW_THREADS
    for (Py_ssize_t r0 = 0; r0 < n; r0 += BLOCK) {
        const int m = (int)(n - r0 < BLOCK ? n - r0 : BLOCK);
        long ok[BLOCK];
        ik_block(k, P + 3 * r0, Q + 4 * r0, ref_rows == 1 ? ref : ref + 6 * r0,
                 ref_rows == 1 ? 0 : 6, m, out + 6 * r0, ok);
        for (int j = 0; j < m; j++) {
            const Py_ssize_t r = r0 + j;
            if (ok[j] < 0) { /* angles two turns apart: the scalar path, as inverse() */
                const double *q = Q + 4 * r;
                const double nrm = sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
                const double qn[4] = {q[0] / nrm, q[1] / nrm, q[2] / nrm, q[3] / nrm};
                double *o = out + 6 * r;
                ok[j] = ik_one(k, P + 3 * r, qn, ref_rows == 1 ? ref : ref + 6 * r, o);
                for (int c = 0; c < 6 && !ok[j]; c++) {
                    o[c] = NAN;
                }
            }
            valid[r] = (unsigned char)ok[j];
            count += ok[j];
        }
    }
    Py_END_ALLOW_THREADS
    PyBuffer_Release(&bp);
    PyBuffer_Release(&bq);
    PyBuffer_Release(&br);
    PyBuffer_Release(&bo);
    PyBuffer_Release(&bv);
    return PyLong_FromSsize_t(count);
}

/* Quaternion (x, y, z, w), w >= 0, of the rotation with columns (x, y, z axes). */
static void quat_from_axes(const double *ax, const double *ay, const double *az, double *q)
{
    const double m00 = ax[0], m10 = ax[1], m20 = ax[2];
    const double m01 = ay[0], m11 = ay[1], m21 = ay[2];
    const double m02 = az[0], m12 = az[1], m22 = az[2];
    const double tr = m00 + m11 + m22;
    double w, x, y, z, s;
    if (tr > 0.0) {
        s = 2.0 * sqrt(tr + 1.0);
        w = 0.25 * s; x = (m21 - m12) / s; y = (m02 - m20) / s; z = (m10 - m01) / s;
    } else if (m00 > m11 && m00 > m22) {
        s = 2.0 * sqrt(1.0 + m00 - m11 - m22);
        w = (m21 - m12) / s; x = 0.25 * s; y = (m01 + m10) / s; z = (m02 + m20) / s;
    } else if (m11 > m22) {
        s = 2.0 * sqrt(1.0 + m11 - m00 - m22);
        w = (m02 - m20) / s; x = (m01 + m10) / s; y = 0.25 * s; z = (m12 + m21) / s;
    } else {
        s = 2.0 * sqrt(1.0 + m22 - m00 - m11);
        w = (m10 - m01) / s; x = (m02 + m20) / s; y = (m12 + m21) / s; z = 0.25 * s;
    }
    if (w < 0.0) {
        x = -x; y = -y; z = -z; w = -w;
    }
    const double n = sqrt(x * x + y * y + z * z + w * w);
    q[0] = x / n; q[1] = y / n; q[2] = z / n; q[3] = w / n;
}

/* forward(constants, angles, seed_position, seed_quaternion) -> (x, y, z, qx, qy, qz, qw) or None */
static PyObject *fk_forward(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    double k[K_COUNT], q[6], sp[3], sq[4];
    if (nargs != 4) {
        PyErr_SetString(PyExc_TypeError, "forward(constants, angles, seed_position, seed_quaternion)");
        return NULL;
    }
    if (read_constants(args[0], k) < 0) {
        return NULL;
    }
    if (read_doubles(args[1], q, 6) < 0 || read_doubles(args[2], sp, 3) < 0 ||
        read_doubles(args[3], sq, 4) < 0) {
        Py_RETURN_NONE;
    }
    for (int i = 0; i < 6; i++) {
        if (!isfinite(q[i])) {
            Py_RETURN_NONE;
        }
    }
    const double R = k[K_R], rod2 = k[K_ROD] * k[K_ROD], a2 = k[K_A2];
    double nx[3], ny[3], ex[3], ey[3], r[3], phi[3];
    /* Carriage pairs: N = R cos s (cos m, sin m), h = R |sin s|, e = sign(sin s) (cos m, sin m). */
    for (int i = 0; i < 3; i++) {
        const double m = 0.5 * (q[2 * i] + q[2 * i + 1]);
        const double s = 0.5 * (q[2 * i] - q[2 * i + 1]);
        double cm = cos(m), sm = sin(m), kk = R * cos(s);
        const double ss = sin(s);
        const double h2 = R * R * ss * ss;
        if (!(h2 < rod2) || h2 < 1e-24) {
            Py_RETURN_NONE;
        }
        if (ss < 0.0) {
            cm = -cm; sm = -sm; kk = -kk;
        }
        nx[i] = kk * cm; ny[i] = kk * sm; ex[i] = cm; ey[i] = sm;
        r[i] = sqrt(rod2 - h2);
    }
    /* Start angles from the seed pose's vertices. */
    {
        const double qx = sq[0], qy = sq[1], qz = sq[2], qw = sq[3];
        const double r00 = 1.0 - 2.0 * (qy * qy + qz * qz), r10 = 2.0 * (qx * qy + qw * qz);
        const double r20 = 2.0 * (qx * qz - qw * qy), r01 = 2.0 * (qx * qy - qw * qz);
        const double r11 = 1.0 - 2.0 * (qx * qx + qz * qz), r21 = 2.0 * (qy * qz + qw * qx);
        for (int i = 0; i < 3; i++) {
            const double cx = k[K_V1X + 2 * i], cy = k[K_V1Y + 2 * i];
            const double x = sp[0] + r00 * cx + r01 * cy - nx[i];
            const double y = sp[1] + r10 * cx + r11 * cy - ny[i];
            phi[i] = atan2(sp[2] + r20 * cx + r21 * cy, x * ex[i] + y * ey[i]);
        }
    }
    /* Newton on |Ci - Cj|^2 = a^2 (same iteration as forward._newton_vertices). */
    double C[3][3];
    int converged = 0;
    double prev = INFINITY;
    for (int it = 0; it < 40 && !converged; it++) {
        double t[3][3], f[3], A[3], B[3];
        for (int i = 0; i < 3; i++) {
            const double c = cos(phi[i]), s = sin(phi[i]);
            const double rc = r[i] * c, rs = r[i] * s;
            C[i][0] = nx[i] + rc * ex[i]; C[i][1] = ny[i] + rc * ey[i]; C[i][2] = rs;
            t[i][0] = -rs * ex[i]; t[i][1] = -rs * ey[i]; t[i][2] = rc;
        }
        for (int e = 0; e < 3; e++) {
            const int i = e, j = (e + 1) % 3;
            const double dx = C[i][0] - C[j][0], dy = C[i][1] - C[j][1], dz = C[i][2] - C[j][2];
            f[e] = dx * dx + dy * dy + dz * dz - a2;
            A[e] = dx * t[i][0] + dy * t[i][1] + dz * t[i][2];
            B[e] = -(dx * t[j][0] + dy * t[j][1] + dz * t[j][2]);
        }
        /* (J / 2) = [[A0, B0, 0], [0, A1, B1], [B2, 0, A2]]; J d = -f */
        const double det = 2.0 * (A[0] * A[1] * A[2] + B[0] * B[1] * B[2]);
        if (det == 0.0 || !isfinite(det)) {
            Py_RETURN_NONE;
        }
        double d1 = (B[0] * (f[1] * A[2] - B[1] * f[2]) - f[0] * A[1] * A[2]) / det;
        double d2 = (A[0] * (B[1] * f[2] - f[1] * A[2]) - f[0] * B[1] * B[2]) / det;
        double d3 = (f[0] * A[1] * B[2] - A[0] * A[1] * f[2] - B[0] * B[2] * f[1]) / det;
        double big = fmax(fabs(d1), fmax(fabs(d2), fabs(d3)));
        /* forward.STEP_TOLERANCE, or the rounding floor (forward.NOISE_FLOOR_STEP) */
        if (big < 1e-12 || (big < 1e-9 && big > 0.5 * prev)) {
            const double d[3] = {d1, d2, d3};
            for (int i = 0; i < 3; i++) {
                for (int c = 0; c < 3; c++) {
                    C[i][c] += d[i] * t[i][c];
                }
            }
            converged = 1;
            break;
        }
        prev = big;
        if (big > 0.5) {
            const double sc = 0.5 / big;
            d1 *= sc; d2 *= sc; d3 *= sc;
        }
        phi[0] += d1; phi[1] += d2; phi[2] += d3;
    }
    if (!converged || !(C[0][2] > 0.0 && C[1][2] > 0.0 && C[2][2] > 0.0)) {
        Py_RETURN_NONE;
    }
    /* Pose: centroid; +y towards C1; z along (C2 - C1) x (C3 - C1); x = y cross z. */
    double out[7], ax[3], ay[3], az[3], u[3], v[3];
    for (int c = 0; c < 3; c++) {
        out[c] = (C[0][c] + C[1][c] + C[2][c]) / 3.0;
        ay[c] = C[0][c] - out[c];
        u[c] = C[1][c] - C[0][c];
        v[c] = C[2][c] - C[0][c];
    }
    double n = sqrt(ay[0] * ay[0] + ay[1] * ay[1] + ay[2] * ay[2]);
    for (int c = 0; c < 3; c++) {
        ay[c] /= n;
    }
    az[0] = u[1] * v[2] - u[2] * v[1];
    az[1] = u[2] * v[0] - u[0] * v[2];
    az[2] = u[0] * v[1] - u[1] * v[0];
    n = sqrt(az[0] * az[0] + az[1] * az[1] + az[2] * az[2]);
    for (int c = 0; c < 3; c++) {
        az[c] /= n;
    }
    ax[0] = ay[1] * az[2] - ay[2] * az[1];
    ax[1] = ay[2] * az[0] - ay[0] * az[2];
    ax[2] = ay[0] * az[1] - ay[1] * az[0];
    quat_from_axes(ax, ay, az, out + 3);
    return float_tuple(out, 7);
}

static PyMethodDef methods[] = {
    {"inverse", (PyCFunction)(void (*)(void))fk_inverse, METH_FASTCALL,
     "inverse(constants, position, quaternion, reference) -> 6 angles, or None if any check fails"},
    {"inverse_batch", (PyCFunction)(void (*)(void))fk_inverse_batch, METH_FASTCALL,
     "inverse_batch(constants, P, Q, ref, out, valid) -> number of valid rows (fills out, valid)"},
    {"forward", (PyCFunction)(void (*)(void))fk_forward, METH_FASTCALL,
     "forward(constants, angles, seed_position, seed_quaternion) -> 7-tuple pose, or None"},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_fastkin",
    "Compiled fast path of hexa_kinematics.inverse and forward (None means: ask Python).",
    -1, methods, NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC PyInit__fastkin(void)
{
    return PyModule_Create(&module);
}
