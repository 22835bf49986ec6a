#include "hexa_mechanism.h"

#include <math.h>
#include <string.h>

#define TWO_PI_M (2.0 * 3.14159265358979323846)
#define GS_SWEEPS 200

static void rotation(const double quat[4], double r[3][3])
{
    double x = quat[0], y = quat[1], z = quat[2], w = quat[3];
    double n = 1.0 / sqrt(x * x + y * y + z * z + w * w);

    x *= n;
    y *= n;
    z *= n;
    w *= n;
    r[0][0] = 1.0 - 2.0 * (y * y + z * z);
    r[0][1] = 2.0 * (x * y - w * z);
    r[0][2] = 2.0 * (x * z + w * y);
    r[1][0] = 2.0 * (x * y + w * z);
    r[1][1] = 1.0 - 2.0 * (x * x + z * z);
    r[1][2] = 2.0 * (y * z - w * x);
    r[2][0] = 2.0 * (x * z - w * y);
    r[2][1] = 2.0 * (y * z + w * x);
    r[2][2] = 1.0 - 2.0 * (x * x + y * y);
}

/* The closed-form IK of the pose (q unwrapped next to qref) and the Jacobian v = J xi. */
static int drives(const hexa_dyn_model_t *m, const double p[3], const double quat[4],
                  const double qref[6], double q[6], double J[6][6])
{
    double r[3][3], R = m->ring_radius, l = m->rod_length;
    int i, side;

    rotation(quat, r);
    for (i = 0; i < 3; i++) {
        double lx = m->vertices[2 * i], ly = m->vertices[2 * i + 1];
        double e[3], C[3], d2, inv_d, cg, sg;

        e[0] = r[0][0] * lx + r[0][1] * ly;
        e[1] = r[1][0] * lx + r[1][1] * ly;
        e[2] = r[2][0] * lx + r[2][1] * ly;
        C[0] = p[0] + e[0];
        C[1] = p[1] + e[1];
        C[2] = p[2] + e[2];
        d2 = C[0] * C[0] + C[1] * C[1];
        if (!(C[2] > 0.0 && C[2] < l && d2 > 1e-24)) {
            return -1;
        }
        inv_d = 1.0 / sqrt(d2);
        cg = (R * R + d2 - l * l + C[2] * C[2]) * (0.5 / R) * inv_d;
        if (!(cg > -1.0 && cg < 1.0)) {
            return -1;
        }
        sg = sqrt(1.0 - cg * cg);
        for (side = 0; side < 2; side++) {
            int k = 2 * i + side;
            double sgn = side == 0 ? 1.0 : -1.0; /* q_A = beta + gamma, q_B = beta - gamma */
            double c = (C[0] * cg - sgn * C[1] * sg) * inv_d;
            double s = (C[1] * cg + sgn * C[0] * sg) * inv_d;
            double u[3], den, raw = atan2(s, c);

            q[k] = raw + TWO_PI_M * floor((qref[k] - raw) / TWO_PI_M + 0.5);
            u[0] = C[0] - R * c;
            u[1] = C[1] - R * s;
            u[2] = C[2];
            den = R * (u[1] * c - u[0] * s);
            if (!(fabs(den) > 1e-12)) {
                return -1;
            }
            J[k][0] = u[0] / den;
            J[k][1] = u[1] / den;
            J[k][2] = u[2] / den;
            J[k][3] = (e[1] * u[2] - e[2] * u[1]) / den;
            J[k][4] = (e[2] * u[0] - e[0] * u[2]) / den;
            J[k][5] = (e[0] * u[1] - e[1] * u[0]) / den;
        }
    }
    return 0;
}

static void mat_vec(double a[6][6], const double x[6], double y[6])
{
    int i, j;

    for (i = 0; i < 6; i++) {
        double s = 0.0;
        for (j = 0; j < 6; j++) {
            s += a[i][j] * x[j];
        }
        y[i] = s;
    }
}

/* tau = A xi' + bias: bias = ID(x, xi, 0), column j of A = ID(x, 0, e_j) - ID(x, 0, 0). */
static int mass_bias(const hexa_dyn_model_t *m, const double p[3], const double quat[4],
                     const double xi[6], double A[6][6], double bias[6])
{
    double g[6], col[6], e[6] = {0.0, 0.0, 0.0, 0.0, 0.0, 0.0};
    int i, j;

    if (hexa_dyn_inverse(m, p, quat, xi, NULL, bias) != 0
        || hexa_dyn_inverse(m, p, quat, NULL, NULL, g) != 0) {
        return -1;
    }
    for (j = 0; j < 6; j++) {
        e[j] = 1.0;
        if (hexa_dyn_inverse(m, p, quat, NULL, e, col) != 0) {
            return -1;
        }
        e[j] = 0.0;
        for (i = 0; i < 6; i++) {
            A[i][j] = col[i] - g[i];
        }
    }
    return 0;
}

/* xi' for the state (p, quat, xi) under motor torques tau and viscous friction. */
static int accel(const hexa_dyn_model_t *m, const double p[3], const double quat[4],
                 const double xi[6], const double qref[6], const double tau[6], double viscous,
                 double out[6])
{
    double q[6], J[6][6], A[6][6], bias[6], v[6], rhs[6];
    int k;

    if (drives(m, p, quat, qref, q, J) != 0 || mass_bias(m, p, quat, xi, A, bias) != 0) {
        return -1;
    }
    mat_vec(J, xi, v);
    for (k = 0; k < 6; k++) {
        rhs[k] = tau[k] - viscous * v[k] - bias[k];
    }
    return hexa_dyn_solve6(A, rhs, m->singular_pivot, out) == 0 ? 0 : -1;
}

/* quat' = 1/2 (0, w) (x) quat, w in the base frame. */
static void quat_rate(const double quat[4], const double w[3], double out[4])
{
    double x = quat[0], y = quat[1], z = quat[2], qw = quat[3];

    out[0] = 0.5 * (qw * w[0] + (w[1] * z - w[2] * y));
    out[1] = 0.5 * (qw * w[1] + (w[2] * x - w[0] * z));
    out[2] = 0.5 * (qw * w[2] + (w[0] * y - w[1] * x));
    out[3] = -0.5 * (w[0] * x + w[1] * y + w[2] * z);
}

static void normalise(double quat[4])
{
    double n = 1.0 / sqrt(quat[0] * quat[0] + quat[1] * quat[1] + quat[2] * quat[2]
                          + quat[3] * quat[3]);
    int i;

    for (i = 0; i < 4; i++) {
        quat[i] *= n;
    }
}

/* Move the pose by a twist held for h: p += h v, quat <- exp(h w) quat. */
static void advance(double p[3], double quat[4], const double xi[6], double h)
{
    double a[3] = {h * xi[3], h * xi[4], h * xi[5]}, ang, s, c, d[4], x, y, z, w;
    int i;

    for (i = 0; i < 3; i++) {
        p[i] += h * xi[i];
    }
    ang = sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]);
    if (ang < 1e-300) {
        return;
    }
    s = sin(0.5 * ang) / ang;
    c = cos(0.5 * ang);
    d[0] = s * a[0];
    d[1] = s * a[1];
    d[2] = s * a[2];
    d[3] = c;
    x = quat[0];
    y = quat[1];
    z = quat[2];
    w = quat[3];
    quat[0] = d[3] * x + w * d[0] + (d[1] * z - d[2] * y);
    quat[1] = d[3] * y + w * d[1] + (d[2] * x - d[0] * z);
    quat[2] = d[3] * z + w * d[2] + (d[0] * y - d[1] * x);
    quat[3] = d[3] * w - (d[0] * x + d[1] * y + d[2] * z);
    normalise(quat);
}

static int invert6(double a[6][6], double pivot, double out[6][6])
{
    int i, j;

    for (j = 0; j < 6; j++) {
        double tmp[6][6], e[6] = {0.0, 0.0, 0.0, 0.0, 0.0, 0.0}, x[6];
        memcpy(tmp, a, sizeof tmp);
        e[j] = 1.0;
        if (hexa_dyn_solve6(tmp, e, pivot, x) != 0) {
            return -1;
        }
        for (i = 0; i < 6; i++) {
            out[i][j] = x[i];
        }
    }
    return 0;
}

int hexa_mech_init(hexa_mech_t *s, const hexa_dyn_model_t *m, const double q0[6])
{
    double R = m->ring_radius, l = m->rod_length, rp2, h, J[6][6], qh[6], mean = 0.0;
    int k, it;

    memset(s, 0, sizeof *s);
    rp2 = m->vertices[0] * m->vertices[0] + m->vertices[1] * m->vertices[1];
    h = l * l - R * R - rp2;
    if (!(h > 0.0)) {
        return -1;
    }
    s->p[2] = sqrt(h);
    s->quat[3] = 1.0;
    if (drives(m, s->p, s->quat, q0, qh, J) != 0) {
        return -1;
    }
    for (k = 0; k < 6; k++) {
        mean += (q0[k] - qh[k]) / 6.0; /* unwrapped next to q0: a yaw of home */
    }
    s->quat[2] = sin(0.5 * mean);
    s->quat[3] = cos(0.5 * mean);
    for (it = 0; it < 50; it++) {
        double q[6], r[6], dxi[6], worst = 0.0;
        if (drives(m, s->p, s->quat, q0, q, J) != 0) {
            return -1;
        }
        for (k = 0; k < 6; k++) {
            r[k] = q0[k] - q[k];
            worst = fabs(r[k]) > worst ? fabs(r[k]) : worst;
        }
        if (worst < 1e-14) {
            memcpy(s->q, q0, sizeof s->q);
            return 0;
        }
        if (hexa_dyn_solve6(J, r, m->singular_pivot, dxi) != 0) {
            return -1;
        }
        advance(s->p, s->quat, dxi, 1.0);
    }
    return -1;
}

static int project_friction(const hexa_dyn_model_t *m, const double p[3], const double quat[4],
                            double J[6][6], double h, const double dry[6], double v[6])
{
    double A[6][6], bias[6], Ji[6][6], M[6][6], v0[6], zero[6] = {0, 0, 0, 0, 0, 0};
    int i, j, k, sweep;

    if (mass_bias(m, p, quat, zero, A, bias) != 0 || invert6(J, m->singular_pivot, Ji) != 0) {
        return -1;
    }
    /* the drives' mass matrix M = A J^-1 (symmetric in exact arithmetic) */
    for (i = 0; i < 6; i++) {
        for (j = 0; j < 6; j++) {
            double sum = 0.0;
            for (k = 0; k < 6; k++) {
                sum += A[i][k] * Ji[k][j];
            }
            M[i][j] = sum;
        }
    }
    for (i = 0; i < 6; i++) {
        for (j = 0; j < i; j++) {
            double avg = 0.5 * (M[i][j] + M[j][i]);
            M[i][j] = avg;
            M[j][i] = avg;
        }
    }
    /* min_v 1/2 (v - v0)' M (v - v0) + h sum_k dry_k |v_k|: Gauss-Seidel with soft thresholds */
    memcpy(v0, v, sizeof v0);
    for (sweep = 0; sweep < GS_SWEEPS; sweep++) {
        double change = 0.0;
        for (k = 0; k < 6; k++) {
            double y = 0.0, cut, old = v[k];
            for (j = 0; j < 6; j++) {
                if (j != k) {
                    y += M[k][j] * (v[j] - v0[j]);
                }
            }
            y = v0[k] - y / M[k][k];
            cut = isinf(dry[k]) ? INFINITY : h * dry[k] / M[k][k];
            v[k] = y > cut ? y - cut : (y < -cut ? y + cut : 0.0);
            change = fabs(v[k] - old) > change ? fabs(v[k] - old) : change;
        }
        if (change <= 1e-15) {
            break;
        }
    }
    return 0;
}

/* RK4 stage at x0 + fh (dp, dquat, dxi): its state (p, quat, xi) and slopes (kxi, kquat). */
static int stage(const hexa_mech_t *s, const hexa_dyn_model_t *m, double fh, const double dp[3],
                 const double dq[4], const double dxi[6], const double tau[6], double viscous,
                 double p[3], double quat[4], double xi[6], double kxi[6], double kq[4])
{
    int i;

    for (i = 0; i < 3; i++) {
        p[i] = s->p[i] + fh * dp[i];
    }
    for (i = 0; i < 4; i++) {
        quat[i] = s->quat[i] + fh * dq[i];
    }
    for (i = 0; i < 6; i++) {
        xi[i] = s->xi[i] + fh * dxi[i];
    }
    if (accel(m, p, quat, xi, s->q, tau, viscous, kxi) != 0) {
        return -1;
    }
    quat_rate(quat, xi + 3, kq);
    return 0;
}

int hexa_mech_step(hexa_mech_t *s, const hexa_dyn_model_t *m, double h, const double tau[6],
                   double viscous, const double dry[6])
{
    static const double none[6] = {0.0, 0.0, 0.0, 0.0, 0.0, 0.0};
    double k1[6], k2[6], k3[6], k4[6], r1[4], r2[4], r3[4], r4[4];
    double x1[6], x2[6], x3[6], x4[6], p[3], quat[4], pq[4], xi_new[6], q[6], J[6][6], v[6];
    double Ji[6][6], mid[6];
    int i, any_dry = 0;

    for (i = 0; i < 6; i++) {
        any_dry |= dry[i] != 0.0;
    }
    /* classic RK4 of (p, quat, xi); the position's slope is the twist */
    if (stage(s, m, 0.0, none, none, none, tau, viscous, p, pq, x1, k1, r1) != 0
        || stage(s, m, 0.5 * h, x1, r1, k1, tau, viscous, p, pq, x2, k2, r2) != 0
        || stage(s, m, 0.5 * h, x2, r2, k2, tau, viscous, p, pq, x3, k3, r3) != 0
        || stage(s, m, h, x3, r3, k3, tau, viscous, p, pq, x4, k4, r4) != 0) {
        goto stop;
    }
    for (i = 0; i < 3; i++) {
        p[i] = s->p[i] + h / 6.0 * (x1[i] + 2.0 * x2[i] + 2.0 * x3[i] + x4[i]);
    }
    for (i = 0; i < 4; i++) {
        quat[i] = s->quat[i] + h / 6.0 * (r1[i] + 2.0 * r2[i] + 2.0 * r3[i] + r4[i]);
    }
    normalise(quat);
    for (i = 0; i < 6; i++) {
        xi_new[i] = s->xi[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    }
    if (drives(m, p, quat, s->q, q, J) != 0) {
        goto stop;
    }
    mat_vec(J, xi_new, v);
    if (any_dry) {
        /* dry friction: project the drive rates, then move with the mean of the old and new
         * twists from the step's start (a drive held at rest stays exactly where it was) */
        if (project_friction(m, p, quat, J, h, dry, v) != 0
            || invert6(J, m->singular_pivot, Ji) != 0) {
            goto stop;
        }
        mat_vec(Ji, v, xi_new);
        memcpy(p, s->p, sizeof p);
        memcpy(quat, s->quat, sizeof quat);
        for (i = 0; i < 6; i++) {
            mid[i] = 0.5 * (s->xi[i] + xi_new[i]);
        }
        advance(p, quat, mid, h);
        if (drives(m, p, quat, s->q, q, J) != 0 || invert6(J, m->singular_pivot, Ji) != 0) {
            goto stop;
        }
        mat_vec(Ji, v, xi_new); /* the same drive rates at the new pose */
    }
    memcpy(s->p, p, sizeof s->p);
    memcpy(s->quat, quat, sizeof s->quat);
    memcpy(s->xi, xi_new, sizeof s->xi);
    memcpy(s->q, q, sizeof s->q);
    memcpy(s->v, v, sizeof s->v);
    return 0;
stop:
    memset(s->xi, 0, sizeof s->xi);
    memset(s->v, 0, sizeof s->v);
    s->limit_hits++;
    return -1;
}

void hexa_mech_energy(const hexa_mech_t *s, const hexa_dyn_model_t *m, double *kinetic,
                      double *potential)
{
    double A[6][6], bias[6], Axi[6], r[3][3], q[6], J[6][6], t = 0.0, v = 0.0, c[3];
    const double *g = m->gravity;
    double R = m->ring_radius;
    int i, k;

    *kinetic = NAN;
    *potential = NAN;
    if (mass_bias(m, s->p, s->quat, s->xi, A, bias) != 0
        || drives(m, s->p, s->quat, s->q, q, J) != 0) {
        return;
    }
    mat_vec(A, s->xi, Axi);
    for (k = 0; k < 6; k++) {
        double vk = 0.0;
        for (i = 0; i < 6; i++) {
            vk += J[k][i] * s->xi[i];
        }
        t += 0.5 * vk * Axi[k]; /* T = 1/2 v' A xi (the drives' power of the inertia terms) */
    }
    rotation(s->quat, r);
    for (i = 0; i < 3; i++) {
        c[i] = s->p[i] + r[i][0] * m->com[0] + r[i][1] * m->com[1] + r[i][2] * m->com[2];
        v -= m->mass * g[i] * c[i];
    }
    for (k = 0; k < 6; k++) {
        int vert = k / 2;
        double lx = m->vertices[2 * vert], ly = m->vertices[2 * vert + 1];
        double a[3] = {R * cos(q[k]), R * sin(q[k]), 0.0}, C[3];
        for (i = 0; i < 3; i++) {
            C[i] = s->p[i] + r[i][0] * lx + r[i][1] * ly;
            v -= g[i] * (m->carriage_mass * a[i] + m->rod_weight[0] * a[i]
                         + m->rod_weight[1] * C[i]);
        }
    }
    *kinetic = t;
    *potential = v;
}
