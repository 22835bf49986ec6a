/* The mechanism in the plant: carriages, rods, platform and payload as one closed chain, so the
 * six drives load each other (position-dependent inertia, gravity, coupling). The dynamics are
 * hexa_kinematics' (hexa_dynamics.h, the same C as the Python package's compiled path).
 *
 * State: the platform's pose and twist (minimal coordinates); the drive angles follow from the
 * pose by the closed-form IK, so the chain is closed exactly at every step (no constraint drift).
 * A step of h: classic RK4 of  A(x) xi' = tau - b v - bias(x, xi)  (A = d tau / d xi', from the
 * inverse dynamics), then dry friction and holding as a velocity-level projection in the drives'
 * kinetic-energy metric (docs/dynamics.md, "The plant"). Without dry friction the step is RK4. */
#ifndef HEXA_MECHANISM_H
#define HEXA_MECHANISM_H

#include "hexa_dynamics.h"

typedef struct {
    double p[3];     /* platform origin in hexa_base [m] */
    double quat[4];  /* its orientation, unit quaternion x, y, z, w */
    double xi[6];    /* twist: v of the origin, omega, in hexa_base */
    double q[6];     /* drive angles [rad], continuous */
    double v[6];     /* drive rates [rad/s] */
    long limit_hits; /* steps that would have left the workspace (the platform was stopped) */
} hexa_mech_t;

/* At rest at drive angles q0: forward kinematics by Newton from home turned by the drives'
 * mean offset. 0, or -1 when q0 has no assembly near there. */
int hexa_mech_init(hexa_mech_t *s, const hexa_dyn_model_t *m, const double q0[6]);

/* One step of h [s]: tau[k] the motor torque at drive k [N m], viscous the drives' viscous
 * friction [N m s/rad], dry[k] the dry-friction limit of drive k this step [N m] (static or
 * Coulomb, brake included; INFINITY holds the drive). 0; -1 when the motion would leave the
 * workspace or reach a singularity (the platform is then stopped where it was). */
int hexa_mech_step(hexa_mech_t *s, const hexa_dyn_model_t *m, double h, const double tau[6],
                   double viscous, const double dry[6]);

/* Kinetic and potential energy of the whole mechanism [J] (potential 0 at z = 0). */
void hexa_mech_energy(const hexa_mech_t *s, const hexa_dyn_model_t *m, double *kinetic,
                      double *potential);

#endif
