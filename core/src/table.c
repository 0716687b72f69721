/* Piecewise-linear time tables for inputs (scenario "tables"). */
#include <stdlib.h>
#include <string.h>

#include "internal.h"

/* Interpolation on [t_lo, t_lo+1], t_lo <= t < t_lo+1 (a step when equal). */
static double interpolate(const tvsim__table *table, size_t lo, double t)
{
    size_t hi = lo + 1;
    double t0 = table->t[lo], t1 = table->t[hi];
    if (t1 <= t0) return table->v[hi];
    double w = (t - t0) / (t1 - t0);
    return table->v[lo] + w * (table->v[hi] - table->v[lo]);
}

/* The last point with t_i <= t (right-continuous steps), t inside the table. */
static size_t find_interval(const tvsim__table *table, double t)
{
    size_t lo = 0, hi = table->n - 1;
    while (hi - lo > 1) {
        size_t mid = (lo + hi) / 2;
        if (table->t[mid] <= t)
            lo = mid;
        else
            hi = mid;
    }
    return lo;
}

double tvsim__table_eval(const tvsim__table *table, double t)
{
    size_t n = table->n;
    if (n == 0) return 0.0;
    if (n == 1 || t < table->t[0]) return table->v[0];
    if (t >= table->t[n - 1]) return table->v[n - 1];
    return interpolate(table, find_interval(table, t), t);
}

double tvsim__table_eval_cursor(const tvsim__table *table, double t, size_t *cursor)
{
    size_t n = table->n;
    if (n == 0) return 0.0;
    if (n == 1 || t < table->t[0]) return table->v[0];
    if (t >= table->t[n - 1]) return table->v[n - 1];
    size_t lo = *cursor;
    /* The remembered interval, else the next one (time mostly moves forward),
     * else a binary search: the same interval tvsim__table_eval finds. */
    if (lo >= n - 1 || !(table->t[lo] <= t && t < table->t[lo + 1])) {
        if (lo < n - 2 && table->t[lo + 1] <= t && t < table->t[lo + 2])
            lo++;
        else
            lo = find_interval(table, t);
        *cursor = lo;
    }
    return interpolate(table, lo, t);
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
