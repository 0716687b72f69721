/* Driveline reduction through the null space of the constraint matrix, with
 * one cached reduction per set of stuck friction elements (physics.md §1). */
#include <assert.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "driveline.h"

int tvsim__driveline_init(tvsim__driveline *dl, const tvsim__driveline_def *def, tvsim_error *err)
{
    memset(dl, 0, sizeof *dl);
    dl->def = def;
    dl->n = def->n_links;
    for (int i = 0; i < dl->n; i++)
        dl->inertia[i] = def->links[i].inertia;
    for (int r = 0; r < def->n_rows; r++)
        if (def->rows[r].efficiency < 1.0) {
            dl->lossy_row[dl->n_lossy] = r;
            dl->branch[dl->n_lossy++] = 1;
        }
    for (int e = 0; e < def->n_elements; e++)
        if (def->elements[e].kind == TVSIM__ELEM_FRICTION) {
            if (dl->n_friction >= TVSIM__MAX_FRICTION)
                return tvsim__fail(err, TVSIM_ESCENARIO, "/driveline",
                                   "too many friction elements");
            dl->friction_element[dl->n_friction++] = e;
        }
    /* The ideal rows must be independent: a redundant mesh is a modelling error. */
    double a[TVSIM__MAX_ACTIVE_ROWS * TVSIM__MAX_LINKS] = {0};
    double nullspace[TVSIM__MAX_LINKS * TVSIM__MAX_LINKS];
    int indep[TVSIM__MAX_ACTIVE_ROWS];
    for (int r = 0; r < def->n_rows; r++)
        for (int k = 0; k < def->rows[r].n_terms; k++)
            a[r * dl->n + def->rows[r].link[k]] += def->rows[r].coef[k];
    if (dl->n > 0) tvsim__nullspace(a, def->n_rows, dl->n, nullspace, indep);
    for (int r = 0; r < def->n_rows; r++)
        if (!indep[r]) {
            /* Rows of a custom mechanism are its constraints, in order. */
            char path[64];
            snprintf(path, sizeof path, "/driveline/constraints/%d", r);
            return tvsim__fail(err, TVSIM_ESCENARIO, path,
                               "constraint '%s' is redundant: it follows from the others",
                               def->rows[r].name);
        }
    if (!tvsim__driveline_mode(dl, err)) return TVSIM_ESCENARIO;
    return TVSIM_OK;
}

void tvsim__driveline_release(tvsim__driveline *dl)
{
    for (int i = 0; i < dl->n_cached; i++) {
        free(dl->cache[i].accel);
        free(dl->cache[i].mult);
    }
    dl->n_cached = 0;
    dl->current = NULL;
}

uint32_t tvsim__driveline_branch_mask(const tvsim__driveline *dl)
{
    uint32_t mask = 0;
    for (int k = 0; k < dl->n_lossy; k++)
        if (dl->branch[k] < 0) mask |= (uint32_t)1 << k;
    return mask;
}

double tvsim__driveline_mesh_input_power(const tvsim__driveline *dl, int k, double lambda,
                                         const double *omega)
{
    const tvsim__row_def *r = &dl->def->rows[dl->lossy_row[k]];
    double rel =
        omega[r->link[r->input_term]] - (r->ref_term >= 0 ? omega[r->link[r->ref_term]] : 0.0);
    return -lambda * r->coef[r->input_term] * rel;
}

uint32_t tvsim__driveline_stuck_mask(const tvsim__driveline *dl)
{
    uint32_t mask = 0;
    for (int k = 0; k < dl->n_friction; k++)
        if (dl->state[k] == TVSIM__FRICTION_STICK) mask |= (uint32_t)1 << k;
    return mask;
}

/* Rows of A (speeds) and B (torques) for a stuck set and mesh branches: the
 * ideal rows, then c_a e_a - c_b e_b per stuck element. A lossy mesh's torque
 * row scales its output terms by eta or 1/eta (physics.md §1, §4.3). */
static int build_rows(const tvsim__driveline *dl, uint32_t mask, uint32_t branches, double *a,
                      double *b, int *lossy)
{
    const tvsim__driveline_def *def = dl->def;
    int n = dl->n, m = 0, lk = 0;
    *lossy = 0;
    memset(a, 0, sizeof(double) * (size_t)(TVSIM__MAX_ACTIVE_ROWS * n));
    for (int r = 0; r < def->n_rows; r++, m++) {
        const tvsim__row_def *row = &def->rows[r];
        double tb[TVSIM__ROW_TERMS];
        for (int k = 0; k < row->n_terms; k++) {
            a[m * n + row->link[k]] += row->coef[k];
            tb[k] = row->coef[k];
        }
        if (row->efficiency < 1.0) {
            double f = (branches & ((uint32_t)1 << lk)) ? 1.0 / row->efficiency : row->efficiency;
            double sum = 0.0;
            for (int k = 0; k < row->n_terms; k++) {
                if (row->scale_mask & (1u << k)) tb[k] *= f;
                if (k != row->sum_term) sum += tb[k];
            }
            if (row->sum_term >= 0) tb[row->sum_term] = -sum;
            lk++;
            *lossy = 1;
        }
        for (int k = 0; k < row->n_terms; k++)
            b[m * n + row->link[k]] += tb[k];
    }
    for (int k = 0; k < dl->n_friction; k++) {
        if (!(mask & ((uint32_t)1 << k))) continue;
        const tvsim__element_def *e = &def->elements[dl->friction_element[k]];
        a[m * n + e->link_a] += e->c_a;
        b[m * n + e->link_a] += e->c_a;
        if (e->link_b != TVSIM__GROUND) {
            a[m * n + e->link_b] -= e->c_b;
            b[m * n + e->link_b] -= e->c_b;
        }
        m++;
    }
    return m;
}

/* Lossy meshes: omega_dot = G tau from the saddle-point system
 * [J -B_i^T; A_i 0][w'; lambda] = [tau; 0] over the independent rows (§1). */
static int saddle_point_accel(const tvsim__driveline *dl, const double *a, const double *b,
                              const int *idx, int r, double *accel)
{
    int n = dl->n, sz = n + r;
    double *k = calloc((size_t)(sz * sz), sizeof(double));
    double *rhs = calloc((size_t)(sz * n), sizeof(double));
    if (!k || !rhs) {
        free(k);
        free(rhs);
        return -1;
    }
    for (int i = 0; i < n; i++) {
        k[i * sz + i] = dl->inertia[i];
        rhs[i * n + i] = 1.0;
    }
    for (int q = 0; q < r; q++)
        for (int i = 0; i < n; i++) {
            k[i * sz + n + q] = -b[idx[q] * n + i];
            k[(n + q) * sz + i] = a[idx[q] * n + i];
        }
    int rc = tvsim__lu_solve(k, sz, rhs, n);
    if (rc == 0) memcpy(accel, rhs, sizeof(double) * (size_t)(n * n));
    free(k);
    free(rhs);
    return rc;
}

static int compute_mode(const tvsim__driveline *dl, tvsim__dl_mode *mode, tvsim_error *err)
{
    int n = dl->n;
    double a[TVSIM__MAX_ACTIVE_ROWS * TVSIM__MAX_LINKS];
    double bt[TVSIM__MAX_ACTIVE_ROWS * TVSIM__MAX_LINKS] = {0};
    double nsp[TVSIM__MAX_LINKS * TVSIM__MAX_LINKS];
    int indep[TVSIM__MAX_ACTIVE_ROWS], lossy = 0;
    int m = build_rows(dl, mode->stuck_mask, mode->branch_mask, a, bt, &lossy);
    int d = n > 0 ? tvsim__nullspace(a, m, n, nsp, indep) : 0;
#ifndef NDEBUG
    /* The independent rows and the null space split the speeds: rank + d = n,
     * and every row, dependent or not, annihilates the null space (A N = 0). */
    {
        int rank = 0;
        for (int i = 0; i < m; i++)
            rank += indep[i] != 0;
        assert(n == 0 || rank + d == n);
        for (int i = 0; i < m && n > 0; i++)
            for (int j = 0; j < d; j++) {
                double s = 0.0, scale = 1.0;
                for (int k = 0; k < n; k++) {
                    s += a[i * n + k] * nsp[k * d + j];
                    scale += fabs(a[i * n + k] * nsp[k * d + j]);
                }
                assert(fabs(s) <= 1e-8 * scale);
            }
    }
#endif
    mode->n_active = m;
    mode->dof = d;
    mode->accel = calloc((size_t)(n * n) + 1, sizeof(double));
    mode->mult = calloc((size_t)(m * n) + 1, sizeof(double));
    if (!mode->accel || !mode->mult) return tvsim__fail(err, TVSIM_ENOMEM, NULL, "out of memory");
    if (d > 0) {
        /* M = N^T J N must be positive definite (massless links fixed by rows). */
        double mm[TVSIM__MAX_LINKS * TVSIM__MAX_LINKS];
        for (int i = 0; i < d; i++)
            for (int j = 0; j < d; j++) {
                double s = 0.0;
                for (int k = 0; k < n; k++)
                    s += nsp[k * d + i] * dl->inertia[k] * nsp[k * d + j];
                mm[i * d + j] = s;
            }
        if (tvsim__spd_inverse(mm, d) != 0)
            return tvsim__fail(err, TVSIM_ESCENARIO, "/driveline",
                               "the reduced inertia matrix is singular: a link without inertia "
                               "is not fixed by the constraints");
        /* accel = N M^-1 N^T */
        double nm[TVSIM__MAX_LINKS * TVSIM__MAX_LINKS];
        for (int i = 0; i < n; i++)
            for (int j = 0; j < d; j++) {
                double s = 0.0;
                for (int k = 0; k < d; k++)
                    s += nsp[i * d + k] * mm[k * d + j];
                nm[i * d + j] = s;
            }
        for (int i = 0; i < n; i++)
            for (int j = 0; j < n; j++) {
                double s = 0.0;
                for (int k = 0; k < d; k++)
                    s += nm[i * d + k] * nsp[j * d + k];
                mode->accel[i * n + j] = s;
            }
    }
    /* mult = (A_i A_i^T)^-1 A_i over the independent rows; dependent rows
     * (two stuck elements holding the same motion) carry zero. */
    int idx[TVSIM__MAX_ACTIVE_ROWS], r = 0;
    for (int i = 0; i < m; i++)
        if (indep[i]) idx[r++] = i;
    if (lossy && saddle_point_accel(dl, a, bt, idx, r, mode->accel) != 0)
        return tvsim__fail(err, TVSIM_ESCENARIO, "/driveline", "the lossy mesh system is singular");
    /* The multipliers solve B^T lambda = J w' - tau (B = A for ideal meshes). */
    memcpy(a, bt, sizeof(double) * (size_t)(m * n));
    if (r > 0) {
        double g[TVSIM__MAX_ACTIVE_ROWS * TVSIM__MAX_ACTIVE_ROWS];
        double rhs[TVSIM__MAX_ACTIVE_ROWS * TVSIM__MAX_LINKS];
        for (int i = 0; i < r; i++) {
            for (int j = 0; j < r; j++) {
                double s = 0.0;
                for (int k = 0; k < n; k++)
                    s += a[idx[i] * n + k] * a[idx[j] * n + k];
                g[i * r + j] = s;
            }
            for (int k = 0; k < n; k++)
                rhs[i * n + k] = a[idx[i] * n + k];
        }
        if (tvsim__cholesky_solve(g, r, rhs, n) != 0)
            return tvsim__fail(err, TVSIM_ESCENARIO, "/driveline",
                               "constraint rows are degenerate");
        for (int i = 0; i < r; i++)
            memcpy(&mode->mult[idx[i] * n], &rhs[i * n], sizeof(double) * (size_t)n);
    }
    return TVSIM_OK;
}

int tvsim__driveline_null_space(const tvsim__driveline *dl, double *nullspace)
{
    double a[TVSIM__MAX_ACTIVE_ROWS * TVSIM__MAX_LINKS];
    double bt[TVSIM__MAX_ACTIVE_ROWS * TVSIM__MAX_LINKS] = {0}; /* build_rows adds to it */
    int lossy = 0;
    if (!dl->current || dl->n == 0) return 0;
    int m = build_rows(dl, dl->current->stuck_mask, dl->current->branch_mask, a, bt, &lossy);
    return tvsim__nullspace(a, m, dl->n, nullspace, NULL);
}

tvsim__dl_mode *tvsim__driveline_mode(tvsim__driveline *dl, tvsim_error *err)
{
    uint32_t mask = tvsim__driveline_stuck_mask(dl), branches = tvsim__driveline_branch_mask(dl);
    assert(dl->n_cached >= 0 && dl->n_cached <= TVSIM__MODE_CACHE);
    dl->use_clock++;
    for (int i = 0; i < dl->n_cached; i++)
        if (dl->cache[i].stuck_mask == mask && dl->cache[i].branch_mask == branches) {
            dl->cache[i].last_use = dl->use_clock;
            return dl->current = &dl->cache[i];
        }
    tvsim__dl_mode *slot;
    if (dl->n_cached < TVSIM__MODE_CACHE) {
        slot = &dl->cache[dl->n_cached++];
    } else { /* evict the least recently used mode */
        slot = &dl->cache[0];
        for (int i = 1; i < dl->n_cached; i++)
            if (dl->cache[i].last_use < slot->last_use) slot = &dl->cache[i];
        free(slot->accel);
        free(slot->mult);
    }
    assert(slot >= dl->cache && slot < dl->cache + dl->n_cached);
    memset(slot, 0, sizeof *slot);
    slot->stuck_mask = mask;
    slot->branch_mask = branches;
    slot->last_use = dl->use_clock;
    if (compute_mode(dl, slot, err) != TVSIM_OK) {
        free(slot->accel);
        free(slot->mult);
        /* Drop the slot by moving the last entry into it. */
        assert(dl->n_cached > 0);
        *slot = dl->cache[--dl->n_cached];
        dl->current = NULL;
        return NULL;
    }
    return dl->current = slot;
}

void tvsim__driveline_accel(const tvsim__dl_mode *mode, int n, const double *tau, double *omega_dot)
{
    for (int i = 0; i < n; i++) {
        const double *row = &mode->accel[i * n];
        double s = 0.0;
        for (int j = 0; j < n; j++)
            s += row[j] * tau[j];
        omega_dot[i] = s;
    }
}

void tvsim__driveline_multipliers(const tvsim__driveline *dl, const tvsim__dl_mode *mode,
                                  const double *omega_dot, const double *tau, double *lambda)
{
    int n = dl->n;
    double resid[TVSIM__MAX_LINKS];
    for (int i = 0; i < n; i++)
        resid[i] = dl->inertia[i] * omega_dot[i] - tau[i];
    for (int r = 0; r < mode->n_active; r++) {
        double s = 0.0;
        for (int k = 0; k < n; k++)
            s += mode->mult[r * n + k] * resid[k];
        lambda[r] = s;
    }
}

void tvsim__driveline_project(const tvsim__driveline *dl, const tvsim__dl_mode *mode, double *omega)
{
    int n = dl->n;
    double p[TVSIM__MAX_LINKS];
    for (int i = 0; i < n; i++)
        p[i] = dl->inertia[i] * omega[i];
    tvsim__driveline_accel(mode, n, p, omega);
}

double tvsim__driveline_slip(const tvsim__driveline *dl, int k, const double *omega)
{
    const tvsim__element_def *e = &dl->def->elements[dl->friction_element[k]];
    double s = e->c_a * omega[e->link_a];
    if (e->link_b != TVSIM__GROUND) s -= e->c_b * omega[e->link_b];
    return s;
}
