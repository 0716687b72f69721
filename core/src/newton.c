/* The linear algebra of CVODE's Newton iteration. M = I - gamma J of the
 * whole state vector is block lower triangular once the states no other
 * state's equation reads are ordered last (positions X, Y and the heading,
 * the three energy accumulators, link speeds the constraints fix): their
 * columns of J are exactly zero outside their own and the other peeled
 * states' rows. Peeling them off leaves a coupled core of about half the
 * states; only that is LU-factored, and the peeled states follow by
 * substitution: the same solution as a dense LU up to round-off. The
 * Jacobian is CVODE's own difference-quotient rule, without the columns of
 * the passive states: those only passive states read (docs/scenario.md
 * "Newton matrix"). */
#include "newton.h"

#include <float.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include <nvector/nvector_serial.h>
#include <sunmatrix/sunmatrix_dense.h>

int tvsim__block_lu_init(tvsim__block_lu *f, int n)
{
    memset(f, 0, sizeof *f);
    if (n < 1) return -1;
    size_t un = (size_t)n;
    f->n = n;
    f->core = malloc(sizeof(int) * un);
    f->leaf = malloc(sizeof(int) * un);
    f->piv = malloc(sizeof(int) * un);
    f->src = malloc(sizeof(int) * un);
    f->jcc = malloc(sizeof(double) * un * un);
    f->lu = malloc(sizeof(double) * un * un);
    f->luc = malloc(sizeof(double) * un * un);
    f->leaf_jjj = malloc(sizeof(double) * un);
    f->leaf_diag = malloc(sizeof(double) * un);
    f->inv_pivot = malloc(sizeof(double) * un);
    f->row_start = malloc(sizeof(int) * (un + 1));
    f->row_col = malloc(sizeof(int) * un * un);
    f->row_val = malloc(sizeof(double) * un * un);
    f->work = malloc(sizeof(double) * un);
    f->active = malloc(un);
    if (!f->core || !f->leaf || !f->piv || !f->src || !f->jcc || !f->lu || !f->luc ||
        !f->leaf_jjj || !f->leaf_diag || !f->inv_pivot || !f->row_start || !f->row_col ||
        !f->row_val || !f->work || !f->active) {
        tvsim__block_lu_release(f);
        return -1;
    }
    /* Until a matrix is analysed: everything is core, J = 0. */
    f->n_core = n;
    for (int i = 0; i < n; i++)
        f->core[i] = i;
    memset(f->jcc, 0, sizeof(double) * un * un);
    f->row_start[0] = 0;
    return 0;
}

void tvsim__block_lu_release(tvsim__block_lu *f)
{
    free(f->core);
    free(f->leaf);
    free(f->piv);
    free(f->src);
    free(f->jcc);
    free(f->lu);
    free(f->luc);
    free(f->leaf_jjj);
    free(f->leaf_diag);
    free(f->inv_pivot);
    free(f->row_start);
    free(f->row_col);
    free(f->row_val);
    free(f->work);
    free(f->active);
    memset(f, 0, sizeof *f);
}

/* j(i, k), column-major as SUNDIALS' dense matrix. */
#define J_AT(j, n, i, k) ((j)[(size_t)(k) * (size_t)(n) + (size_t)(i)])

void tvsim__block_lu_analyze(tvsim__block_lu *f, const double *j)
{
    int n = f->n;
    /* refs[k]: rows i != k still in the core whose equation reads variable k.
     * A variable no core row reads is peeled; its own row then stops counting. */
    int *refs = f->piv, *stack = f->core; /* scratch until the core is known */
    unsigned char *active = f->active;
    int top = 0, n_peeled = 0;
    for (int k = 0; k < n; k++) {
        active[k] = 1;
        int c = 0;
        const double *col = &j[(size_t)k * (size_t)n];
        for (int i = 0; i < n; i++)
            c += i != k && col[i] != 0.0;
        refs[k] = c;
        if (c == 0) stack[top++] = k;
    }
    while (top > 0) {
        int v = stack[--top];
        active[v] = 0;
        f->leaf[n_peeled++] = v; /* peel order; solved in reverse */
        for (int k = 0; k < n; k++)
            if (k != v && active[k] && J_AT(j, n, v, k) != 0.0 && --refs[k] == 0) stack[top++] = k;
    }
    /* Solve order: the last one peeled reads only the core (and itself). */
    for (int a = 0, b = n_peeled - 1; a < b; a++, b--) {
        int t = f->leaf[a];
        f->leaf[a] = f->leaf[b];
        f->leaf[b] = t;
    }
    int nc = 0;
    for (int k = 0; k < n; k++)
        if (active[k]) f->core[nc++] = k;
    f->n_core = nc;
    f->n_leaf = n_peeled;
    /* Each peeled row's off-diagonal entries, compactly, and the core block. */
    int e = 0;
    for (int r = 0; r < n_peeled; r++) {
        int v = f->leaf[r];
        f->row_start[r] = e;
        f->leaf_jjj[r] = J_AT(j, n, v, v);
        for (int k = 0; k < n; k++) {
            double val = J_AT(j, n, v, k);
            if (k != v && val != 0.0) {
                f->row_col[e] = k;
                f->row_val[e++] = val;
            }
        }
    }
    f->row_start[n_peeled] = e;
    for (int a = 0; a < nc; a++)
        for (int b = 0; b < nc; b++)
            f->jcc[a * nc + b] = J_AT(j, n, f->core[a], f->core[b]);
}

int tvsim__block_lu_factor(tvsim__block_lu *f, double gamma)
{
    int nc = f->n_core;
    f->gamma = gamma;
    for (int r = 0; r < f->n_leaf; r++) {
        f->leaf_diag[r] = 1.0 - gamma * f->leaf_jjj[r];
        if (f->leaf_diag[r] == 0.0) return 1 + f->leaf[r];
    }
    /* LU with partial pivoting of M's core, row-major. */
    double *lu = f->lu;
    for (int a = 0; a < nc * nc; a++)
        lu[a] = -gamma * f->jcc[a];
    for (int a = 0; a < nc; a++)
        lu[a * nc + a] += 1.0;
    for (int a = 0; a < nc; a++)
        f->src[a] = f->core[a];
    for (int k = 0; k < nc; k++) {
        int p = k;
        double best = fabs(lu[k * nc + k]);
        for (int i = k + 1; i < nc; i++)
            if (fabs(lu[i * nc + k]) > best) {
                best = fabs(lu[i * nc + k]);
                p = i;
            }
        f->piv[k] = p;
        if (best == 0.0) return 1 + f->core[k];
        if (p != k) {
            for (int b = 0; b < nc; b++) {
                double t = lu[k * nc + b];
                lu[k * nc + b] = lu[p * nc + b];
                lu[p * nc + b] = t;
            }
            int t = f->src[k]; /* the solve gathers b in the swapped order */
            f->src[k] = f->src[p];
            f->src[p] = t;
        }
        double inv = 1.0 / lu[k * nc + k];
        f->inv_pivot[k] = inv; /* the solve multiplies: no division in its chain */
        const double *rk = &lu[k * nc];
        for (int i = k + 1; i < nc; i++) {
            double *ri = &lu[i * nc];
            double l = ri[k] * inv;
            ri[k] = l;
            if (l != 0.0)
                for (int b = k + 1; b < nc; b++)
                    ri[b] -= l * rk[b];
        }
    }
    /* The solve runs down columns: it reads them contiguously. */
    for (int a = 0; a < nc; a++)
        for (int b = 0; b < nc; b++)
            f->luc[b * nc + a] = lu[a * nc + b];
    return 0;
}

/* The core's substitutions, z = U^-1 L^-1 z: L by columns (each z_i takes
 * l_ik z_k in increasing k, as by rows, but the rows' updates are
 * independent: no chain of dependent subtractions), then U by columns from
 * the last (z_k is final once its own column's updates are in). With nc a
 * constant the loops unroll and z lives in registers. */
static inline __attribute__((always_inline)) void core_substitute(const double *restrict luc,
                                                                  const double *restrict inv_pivot,
                                                                  double *restrict z, int nc)
{
#pragma GCC unroll 18
    for (int k = 0; k < nc - 1; k++) {
        double zk = z[k];
        const double *lk = &luc[k * nc];
#pragma GCC unroll 18
        for (int i = k + 1; i < nc; i++)
            z[i] -= lk[i] * zk;
    }
#pragma GCC unroll 18
    for (int k = nc - 1; k >= 0; k--) {
        double zk = z[k] * inv_pivot[k];
        z[k] = zk;
        const double *uk = &luc[k * nc];
#pragma GCC unroll 18
        for (int i = 0; i < k; i++)
            z[i] -= uk[i] * zk;
    }
}

#define CORE_FIXED(NC)                                                                             \
    static void core_substitute_##NC(const double *luc, const double *inv_pivot, double *z)        \
    {                                                                                              \
        double r[NC];                                                                              \
        for (int i = 0; i < NC; i++)                                                               \
            r[i] = z[i];                                                                           \
        core_substitute(luc, inv_pivot, r, NC);                                                    \
        for (int i = 0; i < NC; i++)                                                               \
            z[i] = r[i];                                                                           \
    }
CORE_FIXED(4)
CORE_FIXED(5)
CORE_FIXED(6)
CORE_FIXED(7)
CORE_FIXED(8)
CORE_FIXED(9)
CORE_FIXED(10)
CORE_FIXED(11)
CORE_FIXED(12)
CORE_FIXED(13)
CORE_FIXED(14)
CORE_FIXED(15)
CORE_FIXED(16)
CORE_FIXED(17)
CORE_FIXED(18)

void tvsim__block_lu_solve(tvsim__block_lu *f, const double *b, double *x)
{
    int nc = f->n_core;
    double *restrict z = f->work;
    const double *restrict luc = f->luc;
    /* b's core entries in the pivots' order: the factor swapped whole rows.
     * x may alias b: the peeled rows read their own b after the core's x is
     * written, and no core entry is one of them. */
    for (int a = 0; a < nc; a++)
        z[a] = b[f->src[a]];
    switch (nc) { /* the bundled scenarios' cores have 5 to 18 states */
    case 4:
        core_substitute_4(luc, f->inv_pivot, z);
        break;
    case 5:
        core_substitute_5(luc, f->inv_pivot, z);
        break;
    case 6:
        core_substitute_6(luc, f->inv_pivot, z);
        break;
    case 7:
        core_substitute_7(luc, f->inv_pivot, z);
        break;
    case 8:
        core_substitute_8(luc, f->inv_pivot, z);
        break;
    case 9:
        core_substitute_9(luc, f->inv_pivot, z);
        break;
    case 10:
        core_substitute_10(luc, f->inv_pivot, z);
        break;
    case 11:
        core_substitute_11(luc, f->inv_pivot, z);
        break;
    case 12:
        core_substitute_12(luc, f->inv_pivot, z);
        break;
    case 13:
        core_substitute_13(luc, f->inv_pivot, z);
        break;
    case 14:
        core_substitute_14(luc, f->inv_pivot, z);
        break;
    case 15:
        core_substitute_15(luc, f->inv_pivot, z);
        break;
    case 16:
        core_substitute_16(luc, f->inv_pivot, z);
        break;
    case 17:
        core_substitute_17(luc, f->inv_pivot, z);
        break;
    case 18:
        core_substitute_18(luc, f->inv_pivot, z);
        break;
    default:
        core_substitute(luc, f->inv_pivot, z, nc);
        break;
    }
    for (int a = 0; a < nc; a++)
        x[f->core[a]] = z[a];
    /* M_vk = -gamma J_vk off the diagonal. */
    for (int r = 0; r < f->n_leaf; r++) {
        double acc = 0.0;
        for (int e = f->row_start[r]; e < f->row_start[r + 1]; e++)
            acc += f->row_val[e] * x[f->row_col[e]];
        int v = f->leaf[r];
        x[v] = (b[v] + f->gamma * acc) / f->leaf_diag[r];
    }
}

/* ------------------------------------------------------------------------- */
/* The SUNLinearSolver and the Jacobian.                                     */

/* CVODE's minimum increment factor of its difference quotients (cvode_ls.c). */
#define TVSIM__DQ_MIN_INC_MULT 1000.0

typedef struct newton_content {
    tvsim__block_lu f;
    unsigned char *passive; /* [n] columns known zero */
    CVRhsFn rhs;
    void *rhs_data;
    int have_gamma; /* the linsys function ran: setup factors I - gamma J */
    int factored;   /* f.luc holds a factorisation, not J's columns */
    double gamma;
    long n_jac, n_rhs;
    sunindextype last_flag;
} newton_content;

static newton_content *content(SUNLinearSolver ls)
{
    return ls->content;
}

static SUNLinearSolver_Type ls_type(SUNLinearSolver ls)
{
    (void)ls;
    return SUNLINEARSOLVER_DIRECT;
}

static SUNLinearSolver_ID ls_id(SUNLinearSolver ls)
{
    (void)ls;
    return SUNLINEARSOLVER_CUSTOM;
}

static int ls_initialize(SUNLinearSolver ls)
{
    content(ls)->last_flag = 0;
    return SUNLS_SUCCESS;
}

static int ls_setup(SUNLinearSolver ls, SUNMatrix a)
{
    newton_content *c = content(ls);
    int n = c->f.n;
    double gamma = c->gamma;
    if (!c->have_gamma) {
        /* Used without the linsys function: a is M itself; J' = I - M, gamma 1. */
        if (!a || SUNMatGetID(a) != SUNMATRIX_DENSE || SUNDenseMatrix_Rows(a) != n ||
            SUNDenseMatrix_Columns(a) != n) {
            c->last_flag = SUNLS_ILL_INPUT;
            return SUNLS_ILL_INPUT;
        }
        const double *m = SUNDenseMatrix_Data(a);
        double *jac = c->f.luc; /* scratch until the factorisation */
        for (size_t i = 0; i < (size_t)n * (size_t)n; i++)
            jac[i] = -m[i];
        for (int i = 0; i < n; i++)
            jac[(size_t)i * (size_t)n + (size_t)i] += 1.0;
        tvsim__block_lu_analyze(&c->f, jac);
        gamma = 1.0;
    }
    c->have_gamma = 0;
    c->last_flag = tvsim__block_lu_factor(&c->f, gamma);
    c->factored = c->last_flag == 0;
    /* A zero pivot is recoverable: CVODE retries with a smaller step. */
    return c->last_flag ? SUNLS_LUFACT_FAIL : SUNLS_SUCCESS;
}

static int ls_solve(SUNLinearSolver ls, SUNMatrix a, N_Vector x, N_Vector b, sunrealtype tol)
{
    (void)a;
    (void)tol;
    newton_content *c = content(ls);
    if (!c->factored) { /* J's columns overwrote the LU, and no factor followed */
        c->last_flag = SUNLS_PACKAGE_FAIL_REC;
        return SUNLS_PACKAGE_FAIL_REC;
    }
    tvsim__block_lu_solve(&c->f, N_VGetArrayPointer(b), N_VGetArrayPointer(x));
    c->last_flag = SUNLS_SUCCESS;
    return SUNLS_SUCCESS;
}

static sunindextype ls_last_flag(SUNLinearSolver ls)
{
    return content(ls)->last_flag;
}

static int ls_space(SUNLinearSolver ls, long *lenrw, long *leniw)
{
    long n = content(ls)->f.n;
    *lenrw = 4 * n * n + 4 * n;
    *leniw = n * n + 5 * n + 1;
    return SUNLS_SUCCESS;
}

static int ls_free(SUNLinearSolver ls)
{
    if (!ls) return SUNLS_SUCCESS;
    newton_content *c = ls->content;
    if (c) {
        tvsim__block_lu_release(&c->f);
        free(c->passive);
        free(c);
        ls->content = NULL;
    }
    SUNLinSolFreeEmpty(ls);
    return SUNLS_SUCCESS;
}

SUNLinearSolver tvsim__newton_solver(int n, SUNContext ctx)
{
    if (n < 1) return NULL;
    SUNLinearSolver ls = SUNLinSolNewEmpty(ctx);
    if (!ls) return NULL;
    newton_content *c = calloc(1, sizeof *c);
    if (c) {
        c->passive = calloc((size_t)n, 1);
    }
    if (!c || !c->passive || tvsim__block_lu_init(&c->f, n) != 0) {
        if (c) free(c->passive);
        free(c);
        SUNLinSolFreeEmpty(ls);
        return NULL;
    }
    ls->content = c;
    ls->ops->gettype = ls_type;
    ls->ops->getid = ls_id;
    ls->ops->initialize = ls_initialize;
    ls->ops->setup = ls_setup;
    ls->ops->solve = ls_solve;
    ls->ops->lastflag = ls_last_flag;
    ls->ops->space = ls_space;
    ls->ops->free = ls_free;
    return ls;
}

void tvsim__newton_set_rhs(SUNLinearSolver ls, CVRhsFn f, void *user_data)
{
    content(ls)->rhs = f;
    content(ls)->rhs_data = user_data;
}

void tvsim__newton_set_passive(SUNLinearSolver ls, int i)
{
    if (i >= 0 && i < content(ls)->f.n) content(ls)->passive[i] = 1;
}

int tvsim__newton_is_passive(SUNLinearSolver ls, int i)
{
    return i >= 0 && i < content(ls)->f.n && content(ls)->passive[i];
}

int tvsim__newton_linsys(SUNLinearSolver ls, void *cvode_mem, double t, N_Vector y, N_Vector fy,
                         int jok, int *jcur, double gamma, N_Vector tmp1, N_Vector tmp2)
{
    newton_content *c = content(ls);
    int n = c->f.n;
    if (!c->rhs) return -1;
    if (!jok) {
        /* CVODE's dense difference quotients (cvLsDenseDQJac): increment
         * max(sqrt(eps) |y_j|, min_inc / w_j), min_inc from |h| and ||f||. */
        double h = 0.0;
        if (CVodeGetErrWeights(cvode_mem, tmp1) != CV_SUCCESS ||
            CVodeGetCurrentStep(cvode_mem, &h) != CV_SUCCESS)
            return -1;
        const double *ewt = N_VGetArrayPointer(tmp1);
        double *yd = N_VGetArrayPointer(y);
        const double *f0 = N_VGetArrayPointer(fy), *f1 = N_VGetArrayPointer(tmp2);
        double srur = sqrt(DBL_EPSILON), fnorm = N_VWrmsNorm(fy, tmp1);
        double min_inc =
            fnorm != 0.0 ? TVSIM__DQ_MIN_INC_MULT * fabs(h) * DBL_EPSILON * n * fnorm : 1.0;
        c->n_jac++;
        c->factored = 0;
        for (int k = 0; k < n; k++) {
            double *col = &c->f.luc[(size_t)k * (size_t)n]; /* J: scratch until factored */
            if (c->passive[k]) {                            /* only passive states read this one */
                memset(col, 0, sizeof(double) * (size_t)n);
                continue;
            }
            double saved = yd[k];
            double inc = fmax(srur * fabs(saved), min_inc / ewt[k]);
            yd[k] += inc;
            int rc = c->rhs(t, y, tmp2, c->rhs_data);
            c->n_rhs++;
            yd[k] = saved;
            if (rc != 0) return rc; /* > 0: CVODE retries with a smaller step */
            double inv = 1.0 / inc;
            for (int i = 0; i < n; i++)
                col[i] = inv * (f1[i] - f0[i]); /* N_VLinearSum(a, x, -a, y) */
        }
        tvsim__block_lu_analyze(&c->f, c->f.luc);
    }
    *jcur = !jok;
    c->gamma = gamma;
    c->have_gamma = 1;
    return 0;
}

void tvsim__newton_counts(SUNLinearSolver ls, long *jac_evals, long *rhs_evals)
{
    *jac_evals = ls ? content(ls)->n_jac : 0;
    *rhs_evals = ls ? content(ls)->n_rhs : 0;
}

void tvsim__newton_reset_counts(SUNLinearSolver ls)
{
    if (!ls) return;
    content(ls)->n_jac = content(ls)->n_rhs = 0;
}

int tvsim__newton_core_size(SUNLinearSolver ls)
{
    return ls && ls->content ? content(ls)->f.n_core : -1;
}
