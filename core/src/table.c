/* Piecewise-linear time tables for inputs (scenario "tables"). */
#include <stdlib.h>
#include <string.h>

#include "internal.h"

double tvsim__table_eval(const tvsim__table *table, double t)
{
    size_t n = table->n;
    if (n == 0) return 0.0;
    if (n == 1 || t < table->t[0]) return table->v[0];
    if (t >= table->t[n - 1]) return table->v[n - 1];
    /* Binary search for the last point with t_i <= t: right-continuous steps. */
    size_t lo = 0, hi = n - 1;
    while (hi - lo > 1) {
        size_t mid = (lo + hi) / 2;
        if (table->t[mid] <= t)
            lo = mid;
        else
            hi = mid;
    }
    double t0 = table->t[lo], t1 = table->t[hi];
    if (t1 <= t0) return table->v[hi];
    double w = (t - t0) / (t1 - t0);
    return table->v[lo] + w * (table->v[hi] - table->v[lo]);
}

int tvsim__table_constant(tvsim__table *table, double value)
{
    double *t = malloc(sizeof(double)), *v = malloc(sizeof(double));
    if (!t || !v) {
        free(t);
        free(v);
        return TVSIM_ENOMEM;
    }
    tvsim__table_free(table);
    t[0] = 0.0;
    v[0] = value;
    table->n = 1;
    table->t = t;
    table->v = v;
    return TVSIM_OK;
}

int tvsim__table_copy(tvsim__table *dst, const tvsim__table *src)
{
    dst->n = 0;
    dst->t = dst->v = NULL;
    if (src->n == 0) return TVSIM_OK;
    dst->t = malloc(sizeof(double) * src->n);
    dst->v = malloc(sizeof(double) * src->n);
    if (!dst->t || !dst->v) {
        tvsim__table_free(dst);
        return TVSIM_ENOMEM;
    }
    memcpy(dst->t, src->t, sizeof(double) * src->n);
    memcpy(dst->v, src->v, sizeof(double) * src->n);
    dst->n = src->n;
    return TVSIM_OK;
}

void tvsim__table_free(tvsim__table *table)
{
    free(table->t);
    free(table->v);
    table->t = table->v = NULL;
    table->n = 0;
}
