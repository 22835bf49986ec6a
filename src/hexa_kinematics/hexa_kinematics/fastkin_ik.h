/*
 * hexa_kinematics._fastkin's closed-form IK, inline and free of Python: the constants' layout,
 * a branch-free atan2 and the per-leg solution. _fastkin.c includes it; inverse() and
 * inverse_batch() run the same code, so their results agree bit for bit.
 */
#ifndef HEXA_FASTKIN_IK_H
#define HEXA_FASTKIN_IK_H

#include <math.h>

/* Layout of the constants tuple built by inverse._c_constants(). */
enum {
    K_R, K_ROD, K_GAP, K_CONE_MIN, K_A2,
    K_V1X, K_V1Y, K_V2X, K_V2Y, K_V3X, K_V3Y,
    K_LIM0, /* 12 values: lo0, hi0, lo1, hi1, ... (+-inf without limits) */
    K_COUNT = K_LIM0 + 12
};

/* Inlined into the batch loop even where the compiler would not: only then does it vectorise. */
#if defined(__GNUC__)
#define HK_INLINE static inline __attribute__((always_inline))
#else
#define HK_INLINE static inline
#endif

static const double TAU = 6.283185307179586476925286766559;
static const double PI_ = 3.1415926535897932384626433832795;

/* atan(u) for 0 <= u <= tan(pi/12): u + u z p(z), z = u^2, p of degree 8 fitted on Chebyshev
 * nodes (at most 0.55 ulp from the exact value in double arithmetic). */
HK_INLINE double atan_small(double u)
{
    const double z = u * u;
    double p = -0.03958876837491404;
    p = p * z + 0.05716612551480259;
    p = p * z - 0.06654978069181003;
    p = p * z + 0.07691821646625781;
    p = p * z - 0.09090897149292951;
    p = p * z + 0.11111110945756576;
    p = p * z - 0.14285714284564965;
    p = p * z + 0.1999999999999692;
    p = p * z - 0.3333333333333333;
    return u + u * z * p;
}

/* atan2(y, x) within a few ulps, without branches or calls, so that a loop over it vectorises.
 * inverse() and inverse_batch() both use it: they agree bit for bit. x = y = 0 gives NaN (the
 * IK never asks: its rows have x^2 + y^2 >= 1e-24). */
HK_INLINE double hk_atan2(double y, double x)
{
    static const double TAN_PI_12 = 0.26794919243112270647, SQRT3 = 1.7320508075688772935;
    static const double PI_6 = 0.52359877559829887308, PI_2 = 1.5707963267948966192;
    const double ax = fabs(x), ay = fabs(y);
    const int steep = ay > ax;
    const double lo = steep ? ax : ay, hi = steep ? ay : ax; /* lo / hi: tan in [0, pi/4] */
    const int far = lo > TAN_PI_12 * hi;
    /* one division: lo / hi, or tan(angle - pi/6) = (sqrt3 lo - hi) / (lo + sqrt3 hi) */
    const double u = (far ? SQRT3 * lo - hi : lo) / (far ? lo + SQRT3 * hi : hi);
    double a = atan_small(u) + (far ? PI_6 : 0.0);
    a = steep ? PI_2 - a : a;
    a = x < 0.0 ? PI_ - a : a;
    return copysign(a, y); /* the sign of y, -0.0 included, as libm's atan2 */
}

/* The rotation of a unit quaternion: its first two columns r and its third, the normal n. */
#define HK_ROTATION(qx, qy, qz, qw)                                                        \
    const double r00 = 1.0 - 2.0 * ((qy) * (qy) + (qz) * (qz));                            \
    const double r10 = 2.0 * ((qx) * (qy) + (qw) * (qz));                                  \
    const double r20 = 2.0 * ((qx) * (qz) - (qw) * (qy));                                  \
    const double r01 = 2.0 * ((qx) * (qy) - (qw) * (qz));                                  \
    const double r11 = 1.0 - 2.0 * ((qx) * (qx) + (qz) * (qz));                            \
    const double r21 = 2.0 * ((qy) * (qz) + (qw) * (qx));                                  \
    const double n0 = 2.0 * ((qx) * (qz) + (qw) * (qy));                                   \
    const double n1 = 2.0 * ((qy) * (qz) - (qw) * (qx));                                   \
    const double n2 = 1.0 - 2.0 * ((qx) * (qx) + (qy) * (qy))

/* Leg i (vertex C_i) of a pose: its two angles before unwrapping (in (-pi, pi]) into *qa, *qb;
 * 1 if its rod, height and cone checks hold. Branch-free: the batch loops over it vectorise. */
HK_INLINE long ik_leg(const double *k, int i, double px, double py, double pz, double r00,
                      double r10, double r20, double r01, double r11, double r21, double n0,
                      double n1, double n2, double *qa, double *qb)
{
    const double R = k[K_R], rod = k[K_ROD], cone_min = k[K_CONE_MIN];
    const double cx = k[K_V1X + 2 * i], cy = k[K_V1Y + 2 * i];
    const double x = px + r00 * cx + r01 * cy;
    const double y = py + r10 * cx + r11 * cy;
    const double z = pz + r20 * cx + r21 * cy;
    const double d2 = x * x + y * y;
    const double inv_d = 1.0 / sqrt(d2);
    const double cg = (R * R + d2 - rod * rod + z * z) * (0.5 / R) * inv_d;
    const double sg = sqrt(1.0 - cg * cg); /* NaN where |cg| >= 1: the row is invalid */
    const double ca = x * cg - y * sg, sa = y * cg + x * sg;
    const double cb = x * cg + y * sg, sb = y * cg - x * sg;
    const double kk = R * inv_d;
    const double base_dot = x * n0 + y * n1 + z * n2;
    long ok = (long)(z > 0.0) & (long)(z < rod) & (long)(d2 >= 1e-24);
    ok &= (long)(cg > -1.0) & (long)(cg < 1.0);
    ok &= (long)(z >= cone_min) & (long)(base_dot - kk * (ca * n0 + sa * n1) >= cone_min) &
          (long)(base_dot - kk * (cb * n0 + sb * n1) >= cone_min);
    *qa = hk_atan2(sa, ca);
    *qb = hk_atan2(sb, cb);
    return ok;
}

/* The six angles of one pose, before unwrapping, for a unit quaternion; 1 if every leg's
 * checks hold (the batch runs the same ik_leg per leg over a block of rows: the same bits). */
HK_INLINE long ik_raw(const double *k, double px, double py, double pz, double qx,
                      double qy, double qz, double qw, double *raw)
{
    HK_ROTATION(qx, qy, qz, qw);
    long ok = 1;
    for (int i = 0; i < 3; i++) {
        ok &= ik_leg(k, i, px, py, pz, r00, r10, r20, r01, r11, r21, n0, n1, n2, &raw[2 * i],
                     &raw[2 * i + 1]);
    }
    return ok;
}

#endif
