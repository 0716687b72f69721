/* The linear algebra of CVODE's Newton iteration (newton.c): the Jacobian by
 * difference quotients, skipping the columns of the passive states,
 * and a direct solver for M = I - gamma J that first peels off the states no
 * other state's equation reads (positions, heading, energy accumulators, link
 * speeds the constraints fix) and LU-factors only the coupled core
 * (docs/scenario.md "Newton matrix"). */
#ifndef TVSIM_NEWTON_H
#define TVSIM_NEWTON_H

#include <cvode/cvode.h>
#include <sundials/sundials_linearsolver.h>

/* M = I - gamma J, factored block-triangularly: J's core block LU-factored,
 * the peeled variables solved by substitution in order. */
typedef struct tvsim__block_lu {
    int n, n_core, n_leaf;
    int *core;         /* [n] core variables, increasing */
    int *leaf;         /* [n] peeled variables in the order they are solved */
    int *piv;          /* [n] row pivots of the core LU */
    int *src;          /* [n] the solve's z_a = b[src[a]]: core and pivots' order */
    double *jcc;       /* [n * n] J of the core, row-major n_core x n_core */
    double *lu;        /* [n * n] LU of M's core, row-major */
    double *luc;       /* [n * n] the same LU column-major, for the solve */
    double *leaf_jjj;  /* [n] J_jj of each peeled variable */
    double *leaf_diag; /* [n] 1 - gamma J_jj */
    double *inv_pivot; /* [n] 1 / the core LU's pivots */
    int *row_start;    /* [n + 1] each peeled row's off-diagonal entries of J in ... */
    int *row_col;      /* [n * n] ... row_col / row_val */
    double *row_val;   /* [n * n] */
    double gamma;
    double *work;          /* [n] */
    unsigned char *active; /* [n] */
} tvsim__block_lu;

int tvsim__block_lu_init(tvsim__block_lu *f, int n);
void tvsim__block_lu_release(tvsim__block_lu *f);
/* Find the core and the peel order from J's off-diagonal zeros (j column-major,
 * leading dimension n, as SUNDIALS stores it) and keep the entries needed.
 * j may be f->luc, which the next factorisation overwrites. */
void tvsim__block_lu_analyze(tvsim__block_lu *f, const double *j);
/* Factor M = I - gamma J for the J last analysed; 0, or 1 + the index of
 * the variable whose pivot is zero (M singular). */
int tvsim__block_lu_factor(tvsim__block_lu *f, double gamma);
/* x = M^-1 b; x and b may be the same array. */
void tvsim__block_lu_solve(tvsim__block_lu *f, const double *b, double *x);

/* A SUNLinearSolver of type DIRECT built on tvsim__block_lu; NULL when out
 * of memory. With tvsim__newton_linsys installed (CVodeSetLinSysFn) it keeps
 * its own Jacobian and ignores the SUNMatrix; without, its setup factors the
 * dense SUNMatrix it is given as M. */
SUNLinearSolver tvsim__newton_solver(int n, SUNContext ctx);
/* The right-hand side the difference quotients call. */
void tvsim__newton_set_rhs(SUNLinearSolver ls, CVRhsFn f, void *user_data);
/* State i is read by no equation but the passive states' own: its column of
 * J is taken as zero, not computed (docs/scenario.md "Newton matrix"). */
void tvsim__newton_set_passive(SUNLinearSolver ls, int i);
/* 1 if state i was set passive (tests). */
int tvsim__newton_is_passive(SUNLinearSolver ls, int i);
/* The body of a CVLsLinSysFn: J by CVODE's difference-quotient rule when
 * !jok (else the saved one), then M = I - gamma J factored. 0, > 0
 * recoverable (a right-hand side or pivot failure), < 0 unrecoverable. */
int tvsim__newton_linsys(SUNLinearSolver ls, void *cvode_mem, double t, N_Vector y, N_Vector fy,
                         int jok, int *jcur, double gamma, N_Vector tmp1, N_Vector tmp2);
/* Jacobians computed and right-hand sides they took since the last reset. */
void tvsim__newton_counts(SUNLinearSolver ls, long *jac_evals, long *rhs_evals);
void tvsim__newton_reset_counts(SUNLinearSolver ls);
/* Size of the core last factored (tests, the benchmark); -1 if none. */
int tvsim__newton_core_size(SUNLinearSolver ls);

/* Give a serial vector (and every clone CVODE makes of it) this project's
 * optimised copies of the serial operations CVODE uses, same arithmetic
 * (nvector.c). */
void tvsim__nvector_fast_ops(N_Vector v);
/* The same with the element-by-element operations compiled for instruction
 * set isa (TVSIM__ISA_*, session.h; < 0: the widest the CPU has), for tests:
 * every one gives the same bits. Returns the set, or -1 if the CPU lacks it. */
int tvsim__nvector_fast_ops_isa(N_Vector v, int isa);

#endif
