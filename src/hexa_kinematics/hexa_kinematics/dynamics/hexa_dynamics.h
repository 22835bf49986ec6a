/* Inverse dynamics of the hexa mechanism's closed chain, by virtual work (docs/dynamics.md).
 * Plain C99, no Python: the compiled path of hexa_kinematics.dynamics (bound with cffi) and the
 * code a C target can use. The same operations, in the same order, as the reference
 * inverse_dynamics() in virtual_work.py (a differential test holds them together).
 *
 * Units SI; the platform's twist (v, w) and acceleration (a, alpha) are of the hexa_platform
 * origin, in hexa_base; torques are about the ring axis at the drive side, drive order
 * drive_a1, drive_b1, ..., drive_b3. */
#ifndef HEXA_DYNAMICS_H
#define HEXA_DYNAMICS_H

#include <stddef.h>

typedef struct {
    double ring_radius;       /* R [m] */
    double rod_length;        /* l [m] */
    double vertices[6];       /* (x, y) of C1, C2, C3 in hexa_platform [m] */
    double gravity[3];        /* [m/s^2] in hexa_base */
    double mass;              /* platform + payload [kg] */
    double com[3];            /* their centre of mass in hexa_platform [m] */
    double inertia[9];        /* about it, row-major, hexa_platform [kg m^2] */
    double rod_mass[3];       /* the rod's endpoint mass matrix m_aa, m_ac, m_cc [kg] */
    double rod_weight[2];     /* the rod's mass carried at A and at C [kg] */
    double drive_inertia;     /* m_c R^2 + N^2 J_rotor [kg m^2] */
    double carriage_mass;     /* [kg] */
    double singular_pivot;    /* relative pivot below which the rods are singular */
} hexa_dyn_model_t;

/* Torques tau[6] for one point of a pose the IK accepts (the caller checks it); twist/accel may
 * be NULL (zero). The carriages' positions come from the pose by the closed-form IK (its one
 * branch: q_A = beta + gamma, q_B = beta - gamma).
 * Returns 0, 1 at a parallel singularity, 2 for a non-finite result (tau then undefined). */
int hexa_dyn_inverse(const hexa_dyn_model_t *m, const double p[3], const double quat[4],
                     const double twist[6], const double accel[6], double tau[6]);

/* a x = b (6x6; a and b overwritten) by Gaussian elimination with partial pivoting; 1 when a
 * pivot is below pivot_rel of a's largest entry (singular), else 0. */
int hexa_dyn_solve6(double a[6][6], double b[6], double pivot_rel, double x[6]);

/* n points, row-major (n x 3, n x 4, n x 6); twist/accel may be NULL. valid (in/out): rows
 * with 0 are skipped; on return 1 where the row's torques are finite (tau NaN elsewhere). */
void hexa_dyn_inverse_batch(const hexa_dyn_model_t *m, size_t n, const double *p,
                            const double *quat, const double *twist, const double *accel,
                            double *tau, unsigned char *valid);

#endif
