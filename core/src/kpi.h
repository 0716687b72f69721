/* Figures of a signal taken as linear between its samples (docs/kpi.md,
 * "Tracking and control effort"): the integrals are exact for that
 * interpolation, so a piecewise-linear signal gives its closed form. */
#ifndef TVSIM_KPI_H
#define TVSIM_KPI_H

/* Running integrals of one signal x(t), fed sample by sample. */
typedef struct tvsim__kpi_stat {
    long n;              /* samples seen */
    double t_first;      /* s */
    double t_last;       /* s */
    double x_last;       /* the last sample */
    double integral;     /* int x dt */
    double integral_abs; /* int |x| dt: the IAE of an error */
    double integral_sq3; /* 3 int x^2 dt (tvsim__kpi_stat_integral_sq divides once) */
    double peak;         /* max |x| (a linear segment peaks at a sample) */
} tvsim__kpi_stat;

/* Add the sample x at time t (t non-decreasing; a repeated t adds no area). */
void tvsim__kpi_stat_add(tvsim__kpi_stat *st, double t, double x);
/* int x^2 dt. */
double tvsim__kpi_stat_integral_sq(const tvsim__kpi_stat *st);
/* sqrt(int x^2 dt / duration); NAN before two distinct times. */
double tvsim__kpi_stat_rms(const tvsim__kpi_stat *st);
/* t_last - t_first, 0 before two samples. */
double tvsim__kpi_stat_duration(const tvsim__kpi_stat *st);

/* The time within [t0, t1] during which at least one of the n signals is at
 * or beyond its limit, |x_k(t)| >= limit_k, each x_k linear from a[k] at t0 to
 * b[k] at t1: the crossings between samples are located, not rounded to a
 * sample. */
double tvsim__kpi_limit_time(double t0, double t1, int n, const double *a, const double *b,
                             const double *limit);

/* The KPI object's entries (docs/kpi.md): {"value": x, "unit": u}, or, when x
 * is not finite, {"value": null, "unit": u, "not_evaluated": why}; put uses
 * "not reached in this run"; a verdict is a boolean, or a null KPI when why is
 * given. */
struct cJSON;
void tvsim__kpi_put_why(struct cJSON *o, const char *name, double value, const char *unit,
                        const char *why);
void tvsim__kpi_put(struct cJSON *o, const char *name, double value, const char *unit);
void tvsim__kpi_put_bool(struct cJSON *o, const char *name, int ok, const char *why);

#endif /* TVSIM_KPI_H */
