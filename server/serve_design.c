/* Designed experiments and first-order sensitivities (serve_design.h,
 * docs/rest.md "Designed experiments"). */
#include "serve_design.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "tvsim/json.h"

/* --------------------------------------------------------------- sampling */

/* splitmix64 (Steele, Lea and Flood 2014): a seeded stream, the same on every
 * machine, so a design is a pure function of its seed. */
static uint64_t next_u64(uint64_t *state)
{
    uint64_t z = (*state += 0x9e3779b97f4a7c15ULL);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
}

static double next_unit(uint64_t *state)
{
    return (double)(next_u64(state) >> 11) * 0x1.0p-53; /* [0, 1) */
}

/* Sobol direction numbers: the primitive polynomial (its coefficients as bits,
 * x^s and 1 included) and the initial m_1..m_s, for dimensions 1..21, from S. Joe
 * and F. Y. Kuo, "Constructing Sobol sequences with better two-dimensional
 * projections", SIAM J. Sci. Comput. 30 (2008) 2635-2654, file
 * new-joe-kuo-6.21201. Dimension 1 is van der Corput's (all m = 1). */
static const struct {
    unsigned poly;
    unsigned m[8];
} sobol_directions[TVSIM__SOBOL_MAX_DIMS] = {
    {1, {1}},
    {3, {1}},
    {7, {1, 3}},
    {11, {1, 3, 1}},
    {13, {1, 1, 1}},
    {19, {1, 1, 3, 3}},
    {25, {1, 3, 5, 13}},
    {37, {1, 1, 5, 5, 17}},
    {41, {1, 1, 5, 5, 5}},
    {47, {1, 1, 7, 11, 19}},
    {55, {1, 1, 5, 1, 1}},
    {59, {1, 1, 1, 3, 11}},
    {61, {1, 3, 5, 5, 31}},
    {67, {1, 3, 3, 9, 7, 49}},
    {91, {1, 1, 1, 15, 21, 21}},
    {97, {1, 3, 1, 13, 27, 49}},
    {103, {1, 1, 1, 15, 7, 5}},
    {109, {1, 3, 1, 15, 13, 25}},
    {115, {1, 1, 5, 5, 19, 61}},
    {131, {1, 3, 7, 11, 23, 15, 103}},
    {137, {1, 3, 7, 13, 13, 15, 69}},
};

/* The 32 direction numbers V_1..V_32 of one dimension (Bratley and Fox 1988,
 * with Joe and Kuo's recurrence). */
static void sobol_v(int dim, uint32_t *v)
{
    if (dim == 0) {
        for (int k = 1; k <= 32; k++)
            v[k] = 1u << (32 - k);
        return;
    }
    unsigned poly = sobol_directions[dim].poly;
    int s = 0;
    while ((poly >> (s + 1)) != 0)
        s++;
    unsigned a = (poly >> 1) & ((1u << (s - 1)) - 1u); /* the inner coefficients */
    for (int k = 1; k <= s && k <= 32; k++)
        v[k] = sobol_directions[dim].m[k - 1] << (32 - k);
    for (int k = s + 1; k <= 32; k++) {
        v[k] = v[k - s] ^ (v[k - s] >> s);
        for (int l = 1; l <= s - 1; l++)
            if ((a >> (s - 1 - l)) & 1u) v[k] ^= v[k - l];
    }
}

int tvsim__design_unit_points(int type, size_t n, int d, uint64_t seed, double *out)
{
    if (d < 1 || !out ||
        (type == TVSIM__DESIGN_SOBOL && (d > TVSIM__SOBOL_MAX_DIMS || n >= ((size_t)1 << 31))))
        return -1;
    uint64_t state = seed;
    if (type == TVSIM__DESIGN_RANDOM) {
        for (size_t i = 0; i < n * (size_t)d; i++)
            out[i] = next_unit(&state);
        return 0;
    }
    if (type == TVSIM__DESIGN_LHS) {
        /* McKay, Beckman and Conover (1979): each parameter's range cut into n
         * strata, one point in each, the strata shuffled per parameter. */
        size_t *perm = malloc(sizeof *perm * (n ? n : 1));
        if (!perm) return -1;
        for (int j = 0; j < d; j++) {
            for (size_t i = 0; i < n; i++)
                perm[i] = i;
            for (size_t i = n; i > 1; i--) { /* Fisher-Yates */
                size_t k = (size_t)(next_u64(&state) % i);
                size_t t = perm[i - 1];
                perm[i - 1] = perm[k];
                perm[k] = t;
            }
            for (size_t i = 0; i < n; i++)
                out[i * (size_t)d + (size_t)j] = ((double)perm[i] + next_unit(&state)) / (double)n;
        }
        free(perm);
        return 0;
    }
    if (type != TVSIM__DESIGN_SOBOL) return -1;
    /* Gray-code order (Antonov and Saleev 1979): point i = point i-1 xor V_c,
     * c the position of the lowest zero bit of i - 1. Point 0 is skipped. */
    uint32_t v[TVSIM__SOBOL_MAX_DIMS][33], x[TVSIM__SOBOL_MAX_DIMS] = {0};
    for (int j = 0; j < d; j++)
        sobol_v(j, v[j]);
    for (size_t i = 1; i <= n; i++) {
        size_t c = 1, m = i - 1;
        while (m & 1u) {
            m >>= 1;
            c++;
        }
        for (int j = 0; j < d; j++) {
            x[j] ^= v[j][c];
            out[(i - 1) * (size_t)d + (size_t)j] = (double)x[j] * 0x1.0p-32;
        }
    }
    return 0;
}

/* ---------------------------------------------------------------- designs */

static int fail(int *status, int code, char *path, size_t path_size, char *msg, size_t msg_size,
                const char *where, const char *fmt, ...) __attribute__((format(printf, 8, 9)));
static int fail(int *status, int code, char *path, size_t path_size, char *msg, size_t msg_size,
                const char *where, const char *fmt, ...)
{
    char text[400];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(text, sizeof text, fmt, ap);
    va_end(ap);
    *status = code;
    snprintf(path, path_size, "%s", where);
    snprintf(msg, msg_size, "%s: %s", where, text);
    return -1;
}

typedef struct param {
    const char *path;
    double min, max;
    int log_scale;
    const cJSON *values; /* a discrete parameter's values, or NULL */
} param;

#define MAX_PARAMS 64

static int read_param(const cJSON *o, int i, param *p, int *status, char *path, size_t ps,
                      char *msg, size_t ms)
{
    char at[96], q[128];
    snprintf(at, sizeof at, "/sweep/design/parameters/%d", i);
    static const char *const fields[] = {"path", "min", "max", "scale", "values", NULL};
    tvsim_error err;
    if (tvsim_json_check_fields(o, at, fields, &err) != 0)
        return fail(status, 400, path, ps, msg, ms, err.path, "%s",
                    err.message + strlen(err.path) + (err.message[strlen(err.path)] ? 2 : 0));
    const cJSON *ptr = cJSON_GetObjectItemCaseSensitive(o, "path");
    snprintf(q, sizeof q, "%s/path", at);
    if (!cJSON_IsString(ptr) || ptr->valuestring[0] != '/')
        return fail(status, 400, path, ps, msg, ms, q,
                    "must be a JSON pointer into the scenario, like \"/driver/initial_speed\"");
    p->path = ptr->valuestring;
    p->values = cJSON_GetObjectItemCaseSensitive(o, "values");
    const cJSON *lo = cJSON_GetObjectItemCaseSensitive(o, "min");
    const cJSON *hi = cJSON_GetObjectItemCaseSensitive(o, "max");
    const cJSON *scale = cJSON_GetObjectItemCaseSensitive(o, "scale");
    if (p->values) {
        snprintf(q, sizeof q, "%s/values", at);
        if (!cJSON_IsArray(p->values) || cJSON_GetArraySize(p->values) < 1 ||
            cJSON_GetArraySize(p->values) > 10000)
            return fail(status, 400, path, ps, msg, ms, q, "must be an array of 1 to 10000 values");
        if (lo || hi || scale) {
            snprintf(q, sizeof q, "%s/%s", at, lo ? "min" : hi ? "max" : "scale");
            return fail(status, 400, path, ps, msg, ms, q,
                        "is not used with \"values\" (a discrete parameter)");
        }
        return 0;
    }
    snprintf(q, sizeof q, "%s/min", at);
    if (!cJSON_IsNumber(lo) || !isfinite(lo->valuedouble))
        return fail(status, 400, path, ps, msg, ms, q,
                    "is required: a finite number (or give \"values\")");
    snprintf(q, sizeof q, "%s/max", at);
    if (!cJSON_IsNumber(hi) || !isfinite(hi->valuedouble))
        return fail(status, 400, path, ps, msg, ms, q, "is required: a finite number");
    p->min = lo->valuedouble;
    p->max = hi->valuedouble;
    if (!(p->max > p->min))
        return fail(status, 400, path, ps, msg, ms, q, "must be > min = %.17g, got %.17g", p->min,
                    p->max);
    p->log_scale = 0;
    if (scale) {
        snprintf(q, sizeof q, "%s/scale", at);
        if (!cJSON_IsString(scale) ||
            (strcmp(scale->valuestring, "linear") && strcmp(scale->valuestring, "log")))
            return fail(status, 400, path, ps, msg, ms, q, "must be \"linear\" or \"log\"");
        p->log_scale = !strcmp(scale->valuestring, "log");
        if (p->log_scale && !(p->min > 0)) {
            snprintf(q, sizeof q, "%s/min", at);
            return fail(status, 400, path, ps, msg, ms, q, "must be > 0 on a log scale, got %.17g",
                        p->min);
        }
    }
    return 0;
}

cJSON *tvsim__design_expand(const cJSON *design, size_t max_runs, int *status, char *path,
                            size_t path_size, char *msg, size_t msg_size)
{
    static const char *const fields[] = {"type", "samples", "seed", "parameters", NULL};
    static const char *const types[] = {"lhs", "sobol", "random"};
    tvsim_error err;
    const char *at = "/sweep/design";
    if (tvsim_json_check_fields(design, at, fields, &err) != 0) {
        const char *m = err.message;
        size_t k = strlen(err.path);
        if (!strncmp(m, err.path, k) && m[k] == ':') m += k + 2;
        fail(status, 400, path, path_size, msg, msg_size, err.path, "%s", m);
        return NULL;
    }
    const cJSON *type = cJSON_GetObjectItemCaseSensitive(design, "type");
    int t = -1;
    for (int i = 0; i < 3 && cJSON_IsString(type); i++)
        if (!strcmp(type->valuestring, types[i])) t = i;
    if (t < 0) {
        fail(status, 400, path, path_size, msg, msg_size, "/sweep/design/type",
             "must be one of 'lhs', 'sobol', 'random'%s", type ? "" : " (it is required)");
        return NULL;
    }
    const cJSON *samples = cJSON_GetObjectItemCaseSensitive(design, "samples");
    if (!cJSON_IsNumber(samples) || samples->valuedouble != floor(samples->valuedouble) ||
        samples->valuedouble < 1) {
        fail(status, 400, path, path_size, msg, msg_size, "/sweep/design/samples",
             "is required: a whole number >= 1");
        return NULL;
    }
    if (samples->valuedouble > (double)max_runs) {
        fail(status, 413, path, path_size, msg, msg_size, "/sweep/design/samples",
             "%.0f runs exceed the batch limit of %zu", samples->valuedouble, max_runs);
        return NULL;
    }
    size_t n = (size_t)samples->valuedouble;
    uint64_t seed = 1;
    const cJSON *sj = cJSON_GetObjectItemCaseSensitive(design, "seed");
    if (sj) {
        if (!cJSON_IsNumber(sj) || sj->valuedouble != floor(sj->valuedouble) ||
            sj->valuedouble < 0 || sj->valuedouble > 9007199254740992.0) {
            fail(status, 400, path, path_size, msg, msg_size, "/sweep/design/seed",
                 "must be a whole number in [0, 2^53]");
            return NULL;
        }
        if (t == TVSIM__DESIGN_SOBOL) {
            fail(status, 400, path, path_size, msg, msg_size, "/sweep/design/seed",
                 "is not used by a sobol design (the sequence has no randomness)");
            return NULL;
        }
        seed = (uint64_t)sj->valuedouble;
    }
    const cJSON *plist = cJSON_GetObjectItemCaseSensitive(design, "parameters");
    int d = cJSON_IsArray(plist) ? cJSON_GetArraySize(plist) : 0;
    int dmax = t == TVSIM__DESIGN_SOBOL ? TVSIM__SOBOL_MAX_DIMS : MAX_PARAMS;
    if (d < 1 || d > dmax) {
        fail(status, 400, path, path_size, msg, msg_size, "/sweep/design/parameters",
             "must be an array of 1 to %d parameters%s", dmax,
             t == TVSIM__DESIGN_SOBOL ? " (the Sobol direction numbers kept)" : "");
        return NULL;
    }
    param p[MAX_PARAMS];
    int i = 0;
    const cJSON *it;
    cJSON_ArrayForEach(it, plist)
    {
        if (read_param(it, i, &p[i], status, path, path_size, msg, msg_size)) return NULL;
        for (int j = 0; j < i; j++)
            if (!strcmp(p[j].path, p[i].path)) {
                char q[96];
                snprintf(q, sizeof q, "/sweep/design/parameters/%d/path", i);
                fail(status, 400, path, path_size, msg, msg_size, q,
                     "\"%.100s\" is already parameter %d", p[i].path, j);
                return NULL;
            }
        i++;
    }
    double *u = malloc(sizeof *u * n * (size_t)d);
    cJSON *runs = cJSON_CreateArray();
    if (!u || !runs || tvsim__design_unit_points(t, n, d, seed, u)) {
        free(u);
        cJSON_Delete(runs);
        fail(status, 500, path, path_size, msg, msg_size, "", "out of memory");
        return NULL;
    }
    for (size_t r = 0; r < n; r++) {
        cJSON *set = cJSON_CreateObject();
        for (int j = 0; j < d; j++) {
            double x = u[r * (size_t)d + (size_t)j];
            if (p[j].values) {
                int k = cJSON_GetArraySize(p[j].values);
                int idx = (int)floor(x * k);
                cJSON_AddItemToObject(
                    set, p[j].path,
                    cJSON_Duplicate(cJSON_GetArrayItem(p[j].values, idx < k ? idx : k - 1), 1));
            } else {
                double v = p[j].log_scale ? exp(log(p[j].min) + x * (log(p[j].max) - log(p[j].min)))
                                          : p[j].min + x * (p[j].max - p[j].min);
                cJSON_AddNumberToObject(set, p[j].path, v);
            }
        }
        cJSON_AddItemToArray(runs, set);
    }
    free(u);
    return runs;
}

/* ------------------------------------------------------------ sensitivity */

/* A KPI's value: {"value": x, "unit": u} as the results store it, or a number. */
static const cJSON *kpi_value(const cJSON *k)
{
    return cJSON_IsObject(k) ? cJSON_GetObjectItemCaseSensitive(k, "value") : k;
}

typedef struct sample {
    double x, y;
    char key[64]; /* a discrete value as text */
} sample;

static int by_x(const void *a, const void *b)
{
    double d = ((const sample *)a)->x - ((const sample *)b)->x;
    return d < 0 ? -1 : d > 0;
}

static int by_key(const void *a, const void *b)
{
    return strcmp(((const sample *)a)->key, ((const sample *)b)->key);
}

char *tvsim__sensitivity_json(size_t n, char *const *params, char *const *results, const char *kpi,
                              int *status, char *msg, size_t msg_size)
{
    char path[8];
    double *y = malloc(sizeof *y * (n ? n : 1));
    cJSON **p = calloc(n ? n : 1, sizeof *p);
    sample *s = malloc(sizeof *s * (n ? n : 1));
    cJSON *out = NULL, *known = cJSON_CreateArray();
    size_t used = 0;
    if (!y || !p || !s || !known) {
        fail(status, 500, path, sizeof path, msg, msg_size, "", "out of memory");
        goto done;
    }
    /* The runs that have the KPI as a finite number. */
    for (size_t r = 0; r < n; r++) {
        cJSON *res = results[r] ? cJSON_Parse(results[r]) : NULL;
        const cJSON *kpis = cJSON_GetObjectItemCaseSensitive(res, "kpis");
        const cJSON *v = kpi_value(cJSON_GetObjectItemCaseSensitive(kpis, kpi));
        if (cJSON_GetArraySize(known) == 0 && cJSON_IsObject(kpis)) {
            const cJSON *k;
            cJSON_ArrayForEach(k, kpis)
            {
                if (cJSON_IsNumber(kpi_value(k)))
                    cJSON_AddItemToArray(known, cJSON_CreateString(k->string));
            }
        }
        if (cJSON_IsNumber(v) && isfinite(v->valuedouble) && params[r]) {
            p[used] = cJSON_Parse(params[r]);
            if (cJSON_IsObject(p[used])) y[used++] = v->valuedouble;
        }
        cJSON_Delete(res);
    }
    if (used < 4) {
        if (cJSON_GetArraySize(known) > 0 && used == 0) {
            char list[600] = "";
            const cJSON *k;
            const char *names[128];
            int nk = 0;
            cJSON_ArrayForEach(k, known)
            {
                if (nk < 127) names[nk++] = k->valuestring;
                size_t l = strlen(list);
                snprintf(list + l, sizeof list - l, "%s%s", l ? ", " : "", k->valuestring);
            }
            names[nk] = NULL;
            const char *best = tvsim_json_suggest(kpi, names);
            fail(status, 400, path, sizeof path, msg, msg_size, "kpi",
                 "no numeric KPI \"%.64s\" in this batch's results%s%s%s (known: %.400s)", kpi,
                 best ? " (did you mean '" : "", best ? best : "", best ? "'?)" : "", list);
        } else {
            fail(status, 409, path, sizeof path, msg, msg_size, "kpi",
                 "%zu runs have \"%.64s\" so far; a sensitivity needs at least 4", used, kpi);
        }
        goto done;
    }
    double mean = 0, var = 0;
    for (size_t r = 0; r < used; r++)
        mean += y[r];
    mean /= (double)used;
    for (size_t r = 0; r < used; r++)
        var += (y[r] - mean) * (y[r] - mean);
    var /= (double)used;
    out = cJSON_CreateObject();
    cJSON_AddStringToObject(out, "kpi", kpi);
    cJSON_AddNumberToObject(out, "runs", (double)used);
    cJSON_AddNumberToObject(out, "mean", mean);
    cJSON_AddNumberToObject(out, "variance", var);
    cJSON_AddStringToObject(out, "estimator",
                            "first-order index from given data: classes of the sorted "
                            "parameter, S_i = sum_m (n_m/n)(mean_m - mean)^2 / variance");
    cJSON_AddStringToObject(out, "reference",
                            "E. Plischke, E. Borgonovo, C. L. Smith, Global sensitivity "
                            "measures from given data, European Journal of Operational "
                            "Research 226 (2013) 536-550");
    cJSON *list = cJSON_AddArrayToObject(out, "parameters");
    size_t classes_max = (size_t)ceil(sqrt((double)used));
    const cJSON *name;
    cJSON_ArrayForEach(name, p[0])
    {
        int numeric = 1;
        for (size_t r = 0; r < used; r++) {
            const cJSON *v = cJSON_GetObjectItemCaseSensitive(p[r], name->string);
            s[r].y = y[r];
            s[r].x = cJSON_IsNumber(v) ? v->valuedouble : 0.0;
            numeric &= cJSON_IsNumber(v);
            char *t = v ? tvsim_json_print(v, 0) : NULL;
            snprintf(s[r].key, sizeof s[r].key, "%s", t ? t : "null");
            free(t);
        }
        /* A parameter with few values (discrete, or a grid axis) gets one class
         * per value; otherwise classes of equal size along the sorted values. */
        qsort(s, used, sizeof *s, by_key);
        size_t distinct = 1;
        for (size_t r = 1; r < used; r++)
            distinct += strcmp(s[r].key, s[r - 1].key) != 0;
        int per_value = distinct <= classes_max || !numeric;
        if (!per_value) qsort(s, used, sizeof *s, by_x);
        size_t classes = 0;
        double between = 0;
        for (size_t a = 0; a < used;) {
            size_t b = a + 1;
            if (per_value)
                while (b < used && !strcmp(s[b].key, s[a].key))
                    b++;
            else
                b = (size_t)llround((double)(classes + 1) * (double)used / (double)classes_max);
            if (b <= a) b = a + 1;
            if (b > used) b = used;
            double m = 0;
            for (size_t r = a; r < b; r++)
                m += s[r].y;
            m /= (double)(b - a);
            between += (double)(b - a) / (double)used * (m - mean) * (m - mean);
            classes++;
            a = b;
        }
        cJSON *e = cJSON_CreateObject();
        cJSON_AddStringToObject(e, "path", name->string);
        if (var > 0)
            cJSON_AddNumberToObject(e, "first_order", between / var);
        else
            cJSON_AddNullToObject(e, "first_order"); /* the KPI does not vary */
        cJSON_AddNumberToObject(e, "classes", (double)classes);
        cJSON_AddItemToArray(list, e);
    }
done:;
    char *text = out ? tvsim_json_print(out, 0) : NULL;
    cJSON_Delete(out);
    cJSON_Delete(known);
    for (size_t r = 0; p && r < used; r++)
        cJSON_Delete(p[r]);
    free(p);
    free(y);
    free(s);
    return text;
}
