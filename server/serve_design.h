/* Designed experiments for sweeps (docs/rest.md "Designed experiments"): Latin
 * hypercube, Sobol and random designs over a scenario's parameters, and the
 * first-order sensitivity of a KPI to each parameter. Pure functions of their
 * arguments: no server state, so any thread may call them. */
#ifndef TVSIM_SERVE_DESIGN_H
#define TVSIM_SERVE_DESIGN_H

#include <stddef.h>
#include <stdint.h>

#include <cjson/cJSON.h>

enum { TVSIM__DESIGN_LHS = 0, TVSIM__DESIGN_SOBOL, TVSIM__DESIGN_RANDOM };

/* The most parameters a Sobol design takes: the dimensions of the direction
 * numbers in serve_design.c (Joe and Kuo, new-joe-kuo-6.21201, first 21). */
#define TVSIM__SOBOL_MAX_DIMS 21

/* n points of a design in the unit cube [0, 1)^d, row-major (n x d). lhs and
 * random use seed; sobol is deterministic (points 1..n, the first point, all
 * zeros, skipped). Returns 0, or -1 for bad arguments. */
int tvsim__design_unit_points(int type, size_t n, int d, uint64_t seed, double *out);

/* Expand a "sweep.design" object into the equivalent "sweep.list": an array of
 * n objects mapping each parameter's JSON pointer to its value. On failure
 * returns NULL with *status (400 or 413) and "path: rule, got value" in msg, the
 * path pointing into /sweep/design. max_runs is the batch limit. */
cJSON *tvsim__design_expand(const cJSON *design, size_t max_runs, int *status, char *path,
                            size_t path_size, char *msg, size_t msg_size);

/* The first-order sensitivity of the KPI named kpi to each varied parameter,
 * from n runs' parameter sets (JSON objects pointer -> value) and results
 * (JSON with a "kpis" object; NULL for a run without a result). The estimator
 * is the given-data one of Plischke, Borgonovo and Smith (2013): runs sorted by
 * the parameter and cut into ~sqrt(n) classes of equal size (or one class per
 * value of a discrete parameter), S_i = sum_m (n_m / n)(mean_m - mean)^2 / var.
 * Returns the JSON text (caller frees), or NULL with *status and msg. */
char *tvsim__sensitivity_json(size_t n, char *const *params, char *const *results, const char *kpi,
                              int *status, char *msg, size_t msg_size);

#endif /* TVSIM_SERVE_DESIGN_H */
