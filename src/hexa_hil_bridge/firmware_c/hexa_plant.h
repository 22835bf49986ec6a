/* Plant: the six ring drives (motor, gear, carriage, friction, brake, current limit, encoder),
 * the same model and arithmetic as hexa_hil_bridge/plant.py (see README.md). */
#ifndef HEXA_PLANT_H
#define HEXA_PLANT_H

#include <stdint.h>

#include "hexa_mechanism.h"

#define HEXA_NUM_AXES 6

typedef struct {
    double torque_constant;     /* Kt [N m/A] (= Ke [V s/rad]) */
    double gear_ratio;          /* N, motor / drive angle */
    double rotor_inertia;       /* [kg m^2], motor side */
    double load_inertia;        /* [kg m^2], joint side */
    double viscous_friction;    /* b [N m s/rad] */
    double coulomb_friction;    /* Fc [N m] */
    double static_friction;     /* Fs [N m] >= Fc */
    double current_limit;       /* [A] */
    double current_loop_tau;    /* [s], 0: ideal current source */
    double winding_resistance;  /* R [ohm] */
    double supply_voltage;      /* [V], used if has_supply_voltage */
    double brake_torque;        /* [N m] */
    double velocity_filter_tau; /* [s] */
    int32_t counts_per_rev;     /* encoder counts per revolution */
    int32_t substeps;           /* 1..100 */
    int32_t has_supply_voltage; /* 0: no back-EMF voltage limit */
    int32_t mechanism;          /* 1: the drives move the closed chain (model); 0: six
                                 * independent drives, each with load_inertia */
    hexa_dyn_model_t model;     /* the mechanism, when mechanism = 1 (load_inertia unused) */
} hexa_plant_params_t;

/* Exact sub-step map of the linear part (plant.py _Discrete). */
typedef struct {
    double ii, iu, vi, vv, vu, vf, qi, qv, qu, qf;
} hexa_discrete_t;

typedef struct {
    hexa_plant_params_t p;
    hexa_discrete_t d;
    double dt, h, time;
    double q[HEXA_NUM_AXES];       /* drive angle [rad] */
    double v[HEXA_NUM_AXES];       /* [rad/s] */
    double current[HEXA_NUM_AXES]; /* [A] */
    int stuck[HEXA_NUM_AXES];
    int saturated[HEXA_NUM_AXES];
    double avg_current; /* mechanism: the lag's mean over a sub-step, (i - i_ref) weight */
    hexa_mech_t mech;   /* mechanism: platform pose and twist */
} hexa_plant_t;

typedef struct {
    double gain, scale;
    int has_last;
    int64_t last[HEXA_NUM_AXES];
    double velocity[HEXA_NUM_AXES];
} hexa_velocity_t;

void hexa_plant_defaults(hexa_plant_params_t *p);
/* 0 if the parameters are valid (plant.py PlantParams checks), else -1 and *what names one. */
int hexa_plant_check(const hexa_plant_params_t *p, const char **what);
double hexa_plant_inertia(const hexa_plant_params_t *p);
/* 0, or -1 when the mechanism has no assembly at q0. */
int hexa_plant_init(hexa_plant_t *pl, const hexa_plant_params_t *p, double dt,
                    const double q0[HEXA_NUM_AXES]);
void hexa_plant_step(hexa_plant_t *pl, const double torque[HEXA_NUM_AXES], int brake);
void hexa_plant_encoder_counts(const hexa_plant_t *pl, int64_t counts[HEXA_NUM_AXES]);
/* Joint-side motor torque N Kt i [N m]. */
double hexa_plant_torque(const hexa_plant_t *pl, int axis);

void hexa_velocity_init(hexa_velocity_t *ve, double dt, double tau, int32_t counts_per_rev);
void hexa_velocity_update(hexa_velocity_t *ve, const int64_t counts[HEXA_NUM_AXES]);

#endif
