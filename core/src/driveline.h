/* The driveline network at run time: constraint modes, reduction and
 * multipliers (physics.md §1). */
#ifndef TVSIM_DRIVELINE_H
#define TVSIM_DRIVELINE_H

#include <stdint.h>

#include "internal.h"

/* State of one friction element. */
typedef enum tvsim__friction_state {
    TVSIM__FRICTION_OPEN = 0, /* capacity 0: carries nothing */
    TVSIM__FRICTION_SLIP_POS, /* slipping with s > 0: T = +capacity */
    TVSIM__FRICTION_SLIP_NEG, /* slipping with s < 0: T = -capacity */
    TVSIM__FRICTION_STICK     /* stuck: a constraint row, T = -lambda */
} tvsim__friction_state;

/* What one set of stuck elements turns the network into, computed once. */
typedef struct tvsim__dl_mode {
    uint32_t stuck_mask;  /* bit k: friction element k (in friction order) stuck */
    uint32_t branch_mask; /* bit k: lossy mesh k carries 1/eta (power leaves by its input) */
    int n_active;         /* rows: ideal rows, then one per stuck element */
    int dof;              /* independent speeds d = n - rank */
    double *accel;        /* n x n: omega_dot = accel * tau = N (N^T J N)^-1 N^T tau */
    double *mult;         /* n_active x n: lambda = mult * (J omega_dot - tau) */
    unsigned long last_use;
} tvsim__dl_mode;

#define TVSIM__MODE_CACHE   16
#define TVSIM__MAX_FRICTION 32

typedef struct tvsim__driveline {
    const tvsim__driveline_def *def;
    int n;                            /* links */
    double inertia[TVSIM__MAX_LINKS]; /* J_i, kg*m^2 */
    int n_friction;
    int friction_element[TVSIM__MAX_FRICTION]; /* element index of friction k */
    tvsim__friction_state state[TVSIM__MAX_FRICTION];
    int n_lossy; /* meshes with efficiency < 1 */
    int lossy_row[TVSIM__MAX_ROWS];
    int branch[TVSIM__MAX_ROWS]; /* +1: power enters by the input term; -1: leaves */
    tvsim__dl_mode cache[TVSIM__MODE_CACHE];
    int n_cached;
    unsigned long use_clock;
    tvsim__dl_mode *current;
} tvsim__driveline;

int tvsim__driveline_init(tvsim__driveline *dl, const tvsim__driveline_def *def, tvsim_error *err);
void tvsim__driveline_release(tvsim__driveline *dl);

/* The mode with the stuck set given by dl->state, computed on first use.
 * Returns NULL (and fills err) when that mode's inertia matrix is singular. */
tvsim__dl_mode *tvsim__driveline_mode(tvsim__driveline *dl, tvsim_error *err);
/* The speeds the current mode's constraints allow: an n x d basis, row-major
 * (n links, d independent speeds); returns d (linalg.c tvsim__nullspace). */
int tvsim__driveline_null_space(const tvsim__driveline *dl, double *nullspace);

uint32_t tvsim__driveline_stuck_mask(const tvsim__driveline *dl);
uint32_t tvsim__driveline_branch_mask(const tvsim__driveline *dl);

/* Power entering lossy mesh k through its input term, W (physics.md §4.3:
 * P_A = -lambda c_A (w_A - w_ref)); lambda is the row's multiplier. */
double tvsim__driveline_mesh_input_power(const tvsim__driveline *dl, int k, double lambda,
                                         const double *omega);

/* omega_dot = accel * tau for the current mode. */
void tvsim__driveline_accel(const tvsim__dl_mode *mode, int n, const double *tau,
                            double *omega_dot);

/* Multipliers of the active rows (ideal rows first, then stuck elements in
 * friction order) from the accelerations and applied torques. */
void tvsim__driveline_multipliers(const tvsim__driveline *dl, const tvsim__dl_mode *mode,
                                  const double *omega_dot, const double *tau, double *lambda);

/* Project speeds onto the current mode's constraints, conserving momentum
 * (a perfectly plastic lock: omega <- N M^-1 N^T J omega). */
void tvsim__driveline_project(const tvsim__driveline *dl, const tvsim__dl_mode *mode,
                              double *omega);

/* Slip s = c_a w_a - c_b w_b of friction element k. */
double tvsim__driveline_slip(const tvsim__driveline *dl, int k, const double *omega);

#endif
