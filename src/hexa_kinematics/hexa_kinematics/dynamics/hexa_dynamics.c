#include "hexa_dynamics.h"

#include <math.h>

/* a x = b by Gaussian elimination with partial pivoting (virtual_work.py _solve6). */
int hexa_dyn_solve6(double a[6][6], double b[6], double pivot_rel, double x[6])
{
    double scale = 0.0, inv_piv[6];
    int r, c, j;

    for (r = 0; r < 6; r++) {
        for (c = 0; c < 6; c++) {
            double v = fabs(a[r][c]);
            if (v > scale) {
                scale = v;
            }
        }
    }
    for (c = 0; c < 6; c++) {
        int piv = c;
        double best = fabs(a[c][c]), inv, bc;

        for (r = c + 1; r < 6; r++) {
            double v = fabs(a[r][c]);
            if (v > best) {
                best = v;
                piv = r;
            }
        }
        if (!(best > pivot_rel * scale)) {
            return 1;
        }
        if (piv != c) {
            double t;
            for (j = 0; j < 6; j++) {
                t = a[c][j];
                a[c][j] = a[piv][j];
                a[piv][j] = t;
            }
            t = b[c];
            b[c] = b[piv];
            b[piv] = t;
        }
        inv = 1.0 / a[c][c];
        inv_piv[c] = inv;
        bc = b[c];
        for (r = c + 1; r < 6; r++) {
            double f = a[r][c] * inv;
            if (f != 0.0) {
                for (j = c + 1; j < 6; j++) {
                    a[r][j] -= f * a[c][j];
                }
                b[r] -= f * bc;
            }
        }
    }
    for (r = 5; r >= 0; r--) {
        double s = b[r];
        for (j = r + 1; j < 6; j++) {
            s -= a[r][j] * x[j];
        }
        x[r] = s * inv_piv[r];
    }
    return 0;
}

int hexa_dyn_inverse(const hexa_dyn_model_t *m, const double p[3], const double quat[4],
                     const double twist[6], const double accel[6], double tau[6])
{
    static const double zero[6] = {0.0, 0.0, 0.0, 0.0, 0.0, 0.0};
    const double *tw = twist ? twist : zero, *ac = accel ? accel : zero;
    double vx = tw[0], vy = tw[1], vz = tw[2], wx = tw[3], wy = tw[4], wz = tw[5];
    double ax = ac[0], ay = ac[1], az = ac[2], bx = ac[3], by = ac[4], bz = ac[5];
    double qx = quat[0], qy = quat[1], qz = quat[2], qw = quat[3];
    double n = sqrt(qx * qx + qy * qy + qz * qz + qw * qw);
    double r00, r01, r02, r10, r11, r12, r20, r21, r22;
    double R = m->ring_radius, gx = m->gravity[0], gy = m->gravity[1], gz = m->gravity[2];
    double cx, cy, cz, ux, uy, uz, fx, fy, fz, lw[3], lb[3], hw[3], hb[3], iwx, iwy, iwz;
    double W[6], S[6][6], Q[6], dens[6], f[6];
    const double *I = m->inertia;
    int i, k = 0, j, side;

    n = 1.0 / n;
    qx *= n;
    qy *= n;
    qz *= n;
    qw *= n;
    r00 = 1.0 - 2.0 * (qy * qy + qz * qz);
    r01 = 2.0 * (qx * qy - qw * qz);
    r02 = 2.0 * (qx * qz + qw * qy);
    r10 = 2.0 * (qx * qy + qw * qz);
    r11 = 1.0 - 2.0 * (qx * qx + qz * qz);
    r12 = 2.0 * (qy * qz - qw * qx);
    r20 = 2.0 * (qx * qz - qw * qy);
    r21 = 2.0 * (qy * qz + qw * qx);
    r22 = 1.0 - 2.0 * (qx * qx + qy * qy);

    /* Platform + payload: F = m (a_G - g), M_G = I alpha + w x I w, moved to the origin. */
    cx = r00 * m->com[0] + r01 * m->com[1] + r02 * m->com[2];
    cy = r10 * m->com[0] + r11 * m->com[1] + r12 * m->com[2];
    cz = r20 * m->com[0] + r21 * m->com[1] + r22 * m->com[2];
    ux = wy * cz - wz * cy;
    uy = wz * cx - wx * cz;
    uz = wx * cy - wy * cx;
    fx = m->mass * (ax + (by * cz - bz * cy) + (wy * uz - wz * uy) - gx);
    fy = m->mass * (ay + (bz * cx - bx * cz) + (wz * ux - wx * uz) - gy);
    fz = m->mass * (az + (bx * cy - by * cx) + (wx * uy - wy * ux) - gz);
    lw[0] = r00 * wx + r10 * wy + r20 * wz;
    lw[1] = r01 * wx + r11 * wy + r21 * wz;
    lw[2] = r02 * wx + r12 * wy + r22 * wz;
    lb[0] = r00 * bx + r10 * by + r20 * bz;
    lb[1] = r01 * bx + r11 * by + r21 * bz;
    lb[2] = r02 * bx + r12 * by + r22 * bz;
    for (j = 0; j < 3; j++) {
        hw[j] = I[3 * j] * lw[0] + I[3 * j + 1] * lw[1] + I[3 * j + 2] * lw[2];
        hb[j] = I[3 * j] * lb[0] + I[3 * j + 1] * lb[1] + I[3 * j + 2] * lb[2];
    }
    iwx = r00 * hw[0] + r01 * hw[1] + r02 * hw[2];
    iwy = r10 * hw[0] + r11 * hw[1] + r12 * hw[2];
    iwz = r20 * hw[0] + r21 * hw[1] + r22 * hw[2];
    W[0] = fx;
    W[1] = fy;
    W[2] = fz;
    W[3] = r00 * hb[0] + r01 * hb[1] + r02 * hb[2] + (wy * iwz - wz * iwy) + (cy * fz - cz * fy);
    W[4] = r10 * hb[0] + r11 * hb[1] + r12 * hb[2] + (wz * iwx - wx * iwz) + (cz * fx - cx * fz);
    W[5] = r20 * hb[0] + r21 * hb[1] + r22 * hb[2] + (wx * iwy - wy * iwx) + (cx * fy - cy * fx);

    for (i = 0; i < 3; i++) {
        double lx = m->vertices[2 * i], ly = m->vertices[2 * i + 1];
        double ex = r00 * lx + r01 * ly, ey = r10 * lx + r11 * ly, ez = r20 * lx + r21 * ly;
        double Cx = p[0] + ex, Cy = p[1] + ey, Cz = p[2] + ez;
        double vcx = vx + wy * ez - wz * ey, vcy = vy + wz * ex - wx * ez;
        double vcz = vz + wx * ey - wy * ex;
        double ox = wy * ez - wz * ey, oy = wz * ex - wx * ez, oz = wx * ey - wy * ex;
        double acx = ax + (by * ez - bz * ey) + (wy * oz - wz * oy);
        double acy = ay + (bz * ex - bx * ez) + (wz * ox - wx * oz);
        double acz = az + (bx * ey - by * ex) + (wx * oy - wy * ox);
        double fcx = 0.0, fcy = 0.0, fcz = 0.0;
        /* The carriages' cos q, sin q from the closed-form IK (inverse.py), without trig:
         * q_A = beta + gamma, q_B = beta - gamma. q itself only says that the pose is valid. */
        double d2 = Cx * Cx + Cy * Cy, inv_d = 1.0 / sqrt(d2);
        double cg = (R * R + d2 - m->rod_length * m->rod_length + Cz * Cz) * (0.5 / R) * inv_d;
        double sg = sqrt(1.0 - cg * cg);
        double cs[4];

        cs[0] = (Cx * cg - Cy * sg) * inv_d;
        cs[1] = (Cy * cg + Cx * sg) * inv_d;
        cs[2] = (Cx * cg + Cy * sg) * inv_d;
        cs[3] = (Cy * cg - Cx * sg) * inv_d;
        for (side = 0; side < 2; side++, k++) {
            double c = cs[2 * side], s = cs[2 * side + 1];
            double rx = Cx - R * c, ry = Cy - R * s, rz = Cz;
            double den = R * (ry * c - rx * s), un = rx * c + ry * s, inv_den = 1.0 / den;
            double qd = (rx * vcx + ry * vcy + rz * vcz) * inv_den;
            double dx = vcx + R * qd * s, dy = vcy - R * qd * c, dz = vcz;
            double qdd = (rx * acx + ry * acy + rz * acz + R * qd * qd * un + dx * dx + dy * dy
                          + dz * dz) * inv_den;
            double aax = -R * (qdd * s + qd * qd * c), aay = R * (qdd * c - qd * qd * s);
            double fax = m->rod_mass[0] * aax + m->rod_mass[1] * acx - m->rod_weight[0] * gx;
            double fay = m->rod_mass[0] * aay + m->rod_mass[1] * acy - m->rod_weight[0] * gy;

            fcx += m->rod_mass[1] * aax + m->rod_mass[2] * acx - m->rod_weight[1] * gx;
            fcy += m->rod_mass[1] * aay + m->rod_mass[2] * acy - m->rod_weight[1] * gy;
            fcz += m->rod_mass[2] * acz - m->rod_weight[1] * gz;
            Q[k] = m->drive_inertia * qdd + R * (fay * c - fax * s)
                   - m->carriage_mass * R * (gy * c - gx * s);
            dens[k] = den;
            S[0][k] = rx;
            S[1][k] = ry;
            S[2][k] = rz;
            S[3][k] = ey * rz - ez * ry;
            S[4][k] = ez * rx - ex * rz;
            S[5][k] = ex * ry - ey * rx;
        }
        W[0] += fcx;
        W[1] += fcy;
        W[2] += fcz;
        W[3] += ey * fcz - ez * fcy;
        W[4] += ez * fcx - ex * fcz;
        W[5] += ex * fcy - ey * fcx;
    }
    if (hexa_dyn_solve6(S, W, m->singular_pivot, f) != 0) {
        return 1;
    }
    for (k = 0; k < 6; k++) {
        tau[k] = Q[k] + dens[k] * f[k];
        if (!isfinite(tau[k])) {
            return 2;
        }
    }
    return 0;
}

void hexa_dyn_inverse_batch(const hexa_dyn_model_t *m, size_t n, const double *p,
                            const double *quat, const double *twist, const double *accel,
                            double *tau, unsigned char *valid)
{
    size_t i;
    int k;

    for (i = 0; i < n; i++) {
        double *t = tau + 6 * i;
        int ok = valid[i] != 0;

        if (ok) {
            ok = hexa_dyn_inverse(m, p + 3 * i, quat + 4 * i, twist ? twist + 6 * i : NULL,
                                  accel ? accel + 6 * i : NULL, t) == 0;
        }
        if (!ok) {
            for (k = 0; k < 6; k++) {
                t[k] = NAN;
            }
        }
        valid[i] = (unsigned char)ok;
    }
}
