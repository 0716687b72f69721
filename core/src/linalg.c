/* Small dense linear algebra for the driveline reduction (physics.md §1).
 * Matrices are row-major and tiny (n <= TVSIM__MAX_LINKS), so plain loops. */
#include <math.h>
#include <string.h>

#include "internal.h"

int tvsim__nullspace(const double *a, int m, int n, double *nullspace, int *row_independent)
{
    /* Gauss-Jordan with partial pivoting on a copy; rows that reduce to zero are
     * dependent. The free columns parameterise the null space. */
    double r[TVSIM__MAX_ACTIVE_ROWS * TVSIM__MAX_LINKS];
    int pivot_col[TVSIM__MAX_ACTIVE_ROWS];
    int is_pivot[TVSIM__MAX_LINKS] = {0};
    int rank = 0;
    double scale = 0.0;
    memcpy(r, a, sizeof(double) * (size_t)(m * n));
    for (int i = 0; i < m * n; i++)
        scale = fmax(scale, fabs(r[i]));
    double tol = 1e-10 * (scale > 0 ? scale : 1.0);
    /* Track which original rows survive: process rows in order, eliminating
     * each against the pivots found so far. */
    for (int i = 0; i < m; i++) {
        double *ri = &r[i * n];
        for (int k = 0; k < rank; k++) {
            const double *rk = &r[k * n];
            double f = ri[pivot_col[k]];
            if (f != 0.0)
                for (int j = 0; j < n; j++)
                    ri[j] -= f * rk[j];
        }
        int best = -1;
        double best_abs = tol;
        for (int j = 0; j < n; j++)
            if (!is_pivot[j] && fabs(ri[j]) > best_abs) {
                best_abs = fabs(ri[j]);
                best = j;
            }
        if (row_independent) row_independent[i] = best >= 0;
        if (best < 0) continue;
        double inv = 1.0 / ri[best];
        for (int j = 0; j < n; j++)
            ri[j] *= inv;
        ri[best] = 1.0;
        /* Clear this pivot column from the earlier pivot rows (Jordan step). */
        for (int k = 0; k < rank; k++) {
            double *rk = &r[k * n];
            double f = rk[best];
            if (f != 0.0)
                for (int j = 0; j < n; j++)
                    rk[j] -= f * ri[j];
        }
        if (rank != i) memcpy(&r[rank * n], ri, sizeof(double) * (size_t)n);
        pivot_col[rank] = best;
        is_pivot[best] = 1;
        rank++;
    }
    int d = n - rank;
    memset(nullspace, 0, sizeof(double) * (size_t)(n * d));
    int col = 0;
    for (int f = 0; f < n; f++) {
        if (is_pivot[f]) continue;
        nullspace[f * d + col] = 1.0;
        for (int k = 0; k < rank; k++)
            nullspace[pivot_col[k] * d + col] = -r[k * n + f];
        col++;
    }
    return d;
}

static int cholesky(double *a, int n)
{
    for (int j = 0; j < n; j++) {
        double s = a[j * n + j];
        for (int k = 0; k < j; k++)
            s -= a[j * n + k] * a[j * n + k];
        if (!(s > 0.0)) return -1;
        double ljj = sqrt(s);
        a[j * n + j] = ljj;
        for (int i = j + 1; i < n; i++) {
            double t = a[i * n + j];
            for (int k = 0; k < j; k++)
                t -= a[i * n + k] * a[j * n + k];
            a[i * n + j] = t / ljj;
        }
    }
    return 0;
}

int tvsim__cholesky_solve(double *a, int n, double *b, int nrhs)
{
    if (cholesky(a, n) != 0) return -1;
    for (int c = 0; c < nrhs; c++) {
        for (int i = 0; i < n; i++) { /* L y = b */
            double t = b[i * nrhs + c];
            for (int k = 0; k < i; k++)
                t -= a[i * n + k] * b[k * nrhs + c];
            b[i * nrhs + c] = t / a[i * n + i];
        }
        for (int i = n - 1; i >= 0; i--) { /* L^T x = y */
            double t = b[i * nrhs + c];
            for (int k = i + 1; k < n; k++)
                t -= a[k * n + i] * b[k * nrhs + c];
            b[i * nrhs + c] = t / a[i * n + i];
        }
    }
    return 0;
}

int tvsim__spd_inverse(double *a, int n)
{
    double id[TVSIM__MAX_LINKS * TVSIM__MAX_LINKS];
    if (n > TVSIM__MAX_LINKS) return -1;
    memset(id, 0, sizeof(double) * (size_t)(n * n));
    for (int i = 0; i < n; i++)
        id[i * n + i] = 1.0;
    if (tvsim__cholesky_solve(a, n, id, n) != 0) return -1;
    memcpy(a, id, sizeof(double) * (size_t)(n * n));
    return 0;
}

int tvsim__lu_solve(double *k, int n, double *rhs, int nrhs)
{
    for (int c = 0; c < n; c++) {
        int p = c;
        for (int r = c + 1; r < n; r++)
            if (fabs(k[r * n + c]) > fabs(k[p * n + c])) p = r;
        if (fabs(k[p * n + c]) < 1e-300) return -1;
        if (p != c) {
            for (int j = 0; j < n; j++) {
                double t = k[c * n + j];
                k[c * n + j] = k[p * n + j];
                k[p * n + j] = t;
            }
            for (int j = 0; j < nrhs; j++) {
                double t = rhs[c * nrhs + j];
                rhs[c * nrhs + j] = rhs[p * nrhs + j];
                rhs[p * nrhs + j] = t;
            }
        }
        for (int r = c + 1; r < n; r++) {
            double f = k[r * n + c] / k[c * n + c];
            if (f == 0.0) continue;
            for (int j = c; j < n; j++)
                k[r * n + j] -= f * k[c * n + j];
            for (int j = 0; j < nrhs; j++)
                rhs[r * nrhs + j] -= f * rhs[c * nrhs + j];
        }
    }
    for (int c = n - 1; c >= 0; c--)
        for (int j = 0; j < nrhs; j++) {
            double t = rhs[c * nrhs + j];
            for (int q = c + 1; q < n; q++)
                t -= k[c * n + q] * rhs[q * nrhs + j];
            rhs[c * nrhs + j] = t / k[c * n + c];
        }
    return 0;
}
