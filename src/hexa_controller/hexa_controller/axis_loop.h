/*
 * axis_loop.h: one drive's position loop (hexa_controller.control.AxisLoop.update) in C99, with
 * no Python in it: the control law of _fastctl.c. The same floating-point operations in the
 * same order as the Python (compile with -ffp-contract=off), so the results agree bit for bit.
 * Units: rad, rad/s, rad/s^2, N*m, s.
 */
#ifndef HEXA_AXIS_LOOP_H
#define HEXA_AXIS_LOOP_H

#include <math.h>

/* The fields of AxisGains. */
typedef struct {
    double kp, ki, kd, kv, ka, fr, band, tau, elim, slew, ilim, fi;
} LoopGains;

/* AxisLoop's state: integral, rate (filtered), effort (the last output), _q_prev, limited. */
typedef struct {
    double integral, rate, effort, q_prev;
    int has_q_prev, limited;
} LoopState;

/* AxisLoop.update, operation for operation. deriv_position: derivative_source "position". */
static double loop_update(const LoopGains *g, int deriv_position, LoopState *s,
                          double sp_position, double sp_velocity, double sp_acceleration,
                          double position, double velocity, double dt, double sp_effort)
{
    double e = sp_position - position;
    double r;
    if (!deriv_position)
        r = velocity;
    else
        r = s->has_q_prev ? (position - s->q_prev) / dt : 0.0;
    s->q_prev = position;
    s->has_q_prev = 1;
    double tau = g->tau;
    double rate = s->rate;
    if (tau > 0.0)
        rate += (1.0 - exp(-dt / tau)) * (r - rate);
    else
        rate = r;
    s->rate = rate;
    double ff = g->kv * sp_velocity + g->ka * sp_acceleration + sp_effort;
    double fr = g->fr;
    if (fr > 0.0) {
        double x = sp_velocity / g->band;
        x = x < 1.0 ? x : 1.0;
        ff += fr * (x > -1.0 ? x : -1.0);
    }
    double base = g->kp * e - g->kd * rate + ff;
    double il = g->ilim;
    double step = g->ki * e * dt;
    double i = s->integral + step;
    i = i < il ? i : il;
    double integral = i > -il ? i : -il;
    double u = base + integral;
    double lim = g->elim;
    double prev = s->effort;
    double ds = g->slew * dt;
    double hi = prev + ds, lo = prev - ds;
    double out = u < lim ? u : lim;
    out = out > -lim ? out : -lim;
    out = out < hi ? out : hi;
    out = out > lo ? out : lo;
    s->limited = out != u;
    if (s->limited && (u - out) * step > 0.0) {
        /* clamping anti-windup: do not integrate further into the limit */
        i = s->integral;
        i = i < il ? i : il;
        integral = i > -il ? i : -il;
        u = base + integral;
        out = u < lim ? u : lim;
        out = out > -lim ? out : -lim;
        out = out < hi ? out : hi;
        out = out > lo ? out : lo;
    }
    s->integral = integral;
    s->effort = out;
    return out;
}

#endif
