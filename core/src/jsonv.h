/* Validating reads from cJSON trees: every failure names the JSON pointer,
 * the rule and the value (scenario.md "Errors"). The first failure wins,
 * unless a sink collects the errors after which reading can go on. */
#ifndef TVSIM_JSONV_H
#define TVSIM_JSONV_H

#include <cjson/cJSON.h>

#include "internal.h"

/* Collected errors (tvsim validate): up to max of them, n counts all found. */
typedef struct tvsim__jv_sink {
    tvsim_error *errors;
    int max;
    int n;
} tvsim__jv_sink;

typedef struct tvsim__jv {
    tvsim_error *err;
    int failed;
    tvsim__jv_sink *sink; /* NULL: stop at the first error */
} tvsim__jv;

/* Number rules. */
#define TVSIM__JV_GT  1 /* min is exclusive */
#define TVSIM__JV_INT 2 /* must be a whole number */
#define TVSIM__JV_LT  4 /* max is exclusive */

/* Fail with "path: message". Returns -1 so callers can `return` it. */
int tvsim__jv_fail(tvsim__jv *jv, const char *path, const char *fmt, ...)
    __attribute__((format(printf, 3, 4)));

/* An error after which the rest of the document means the same (a value out
 * of range or of the wrong type, an unknown or duplicate field): with a sink
 * it is collected, the default stays, and reading goes on (returns 0 until
 * the sink is full); without one it is tvsim__jv_fail(). */
int tvsim__jv_soft(tvsim__jv *jv, const char *path, const char *fmt, ...)
    __attribute__((format(printf, 3, 4)));

/* Join a path and a key ("/driveline" + "params" -> "/driveline/params"). */
void tvsim__jv_join(char *out, size_t size, const char *path, const char *key);

/* Check that obj is an object whose keys are all in known (NULL-terminated),
 * with no duplicates; unknown keys get a "did you mean" suggestion. */
int tvsim__jv_object(tvsim__jv *jv, const cJSON *obj, const char *path, const char *const *known);

/* Read obj[key] if present (else keep *out) with the rules min..max. */
int tvsim__jv_number(tvsim__jv *jv, const cJSON *obj, const char *path, const char *key,
                     double *out, double min, double max, int flags);
/* Check one array element v at path against the number rules. */
int tvsim__jv_value(tvsim__jv *jv, const cJSON *v, const char *path, double *out, double min,
                    double max, int flags);
int tvsim__jv_bool(tvsim__jv *jv, const cJSON *obj, const char *path, const char *key, int *out);
/* A string that must be one of choices (NULL-terminated); *out gets its index. */
int tvsim__jv_enum(tvsim__jv *jv, const cJSON *obj, const char *path, const char *key,
                   const char *const *choices, int *out);
int tvsim__jv_string(tvsim__jv *jv, const cJSON *obj, const char *path, const char *key, char *out,
                     size_t size);
/* A time table: a number (constant) or [[t, v], ...] with t >= 0 non-decreasing,
 * values in min..max, at most TVSIM__MAX_TABLE points. */
int tvsim__jv_table(tvsim__jv *jv, const cJSON *obj, const char *path, const char *key,
                    tvsim__table *out, double min, double max);

/* Levenshtein distance, for suggestions. */
int tvsim__edit_distance(const char *a, const char *b);

#endif
