/* Validating reads from cJSON trees. */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "jsonv.h"
#include "tvsim/json.h"

int tvsim__jv_fail(tvsim__jv *jv, const char *path, const char *fmt, ...)
{
    if (jv->failed) return -1;
    jv->failed = 1;
    char text[400];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(text, sizeof text, fmt, ap);
    va_end(ap);
    tvsim__fail(jv->err, TVSIM_ESCENARIO, path, "%s", text);
    return -1;
}

int tvsim__jv_soft(tvsim__jv *jv, const char *path, const char *fmt, ...)
{
    if (jv->failed) return -1;
    char text[400];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(text, sizeof text, fmt, ap);
    va_end(ap);
    tvsim__jv_sink *sink = jv->sink;
    if (!sink) return tvsim__jv_fail(jv, path, "%s", text);
    if (sink->n < sink->max) tvsim__fail(&sink->errors[sink->n], TVSIM_ESCENARIO, path, "%s", text);
    sink->n++;
    if (sink->n >= sink->max) jv->failed = 1; /* enough: stop reading */
    return jv->failed ? -1 : 0;
}

void tvsim__jv_join(char *out, size_t size, const char *path, const char *key)
{
    /* JSON pointer escaping (RFC 6901): ~ -> ~0, / -> ~1. */
    size_t n = (size_t)snprintf(out, size, "%s/", path);
    for (const char *k = key; *k && n + 3 < size; k++) {
        if (*k == '~' || *k == '/') {
            out[n++] = '~';
            out[n++] = *k == '~' ? '0' : '1';
        } else {
            out[n++] = *k;
        }
    }
    out[n < size ? n : size - 1] = '\0';
}

int tvsim__edit_distance(const char *a, const char *b)
{
    size_t la = strlen(a), lb = strlen(b);
    if (la > 64 || lb > 64) return 99;
    int prev[65], cur[65];
    for (size_t j = 0; j <= lb; j++)
        prev[j] = (int)j;
    for (size_t i = 1; i <= la; i++) {
        cur[0] = (int)i;
        for (size_t j = 1; j <= lb; j++) {
            int sub = prev[j - 1] + (a[i - 1] != b[j - 1]);
            int del = prev[j] + 1, ins = cur[j - 1] + 1;
            cur[j] = sub < del ? (sub < ins ? sub : ins) : (del < ins ? del : ins);
        }
        memcpy(prev, cur, sizeof(int) * (lb + 1));
    }
    return prev[lb];
}

/* The shortest text that reads back as x (0.99, not 0.98999999999999999). */
static const char *num(double x, char *buf, size_t size)
{
    snprintf(buf, size, "%.15g", x);
    if (strtod(buf, NULL) != x) snprintf(buf, size, "%.17g", x);
    return buf;
}

static const char *type_name(const cJSON *v)
{
    if (cJSON_IsNumber(v)) return "a number";
    if (cJSON_IsString(v)) return "a string";
    if (cJSON_IsBool(v)) return "a boolean";
    if (cJSON_IsNull(v)) return "null";
    if (cJSON_IsArray(v)) return "an array";
    if (cJSON_IsObject(v)) return "an object";
    return "invalid";
}

/* A short printable form of a value for messages. */
static void describe(const cJSON *v, char *out, size_t size)
{
    if (cJSON_IsNumber(v))
        num(v->valuedouble, out, size);
    else if (cJSON_IsString(v))
        snprintf(out, size, "\"%.60s\"", v->valuestring);
    else
        snprintf(out, size, "%s", type_name(v));
}

int tvsim__jv_object(tvsim__jv *jv, const cJSON *obj, const char *path, const char *const *known)
{
    if (!cJSON_IsObject(obj)) {
        char d[96];
        describe(obj, d, sizeof d);
        if (!path[0]) return tvsim__jv_fail(jv, "", "the document must be an object, got %s", d);
        return tvsim__jv_fail(jv, path, "must be an object, got %s", d);
    }
    for (const cJSON *c = obj->child; c; c = c->next) {
        char p[256];
        size_t key_len = c->string ? strlen(c->string) : 0;
        if (key_len > 128)
            return tvsim__jv_fail(jv, path,
                                  "a field name is %zu characters long, too long (at "
                                  "most 128): \"%.40s...\"",
                                  key_len, c->string);
        tvsim__jv_join(p, sizeof p, path, c->string ? c->string : "");
        int found = 0;
        for (const char *const *k = known; *k; k++)
            if (strcmp(*k, c->string) == 0) found = 1;
        if (!found) {
            const char *best = tvsim_json_suggest(c->string, known);
            if (best ? tvsim__jv_soft(jv, p, "unknown field '%.60s' (did you mean '%s'?)",
                                      c->string, best)
                     : tvsim__jv_soft(jv, p, "unknown field '%.60s'", c->string))
                return -1;
            continue;
        }
        for (const cJSON *d = obj->child; d != c; d = d->next)
            if (strcmp(d->string, c->string) == 0) {
                if (tvsim__jv_soft(jv, p, "duplicate field '%.60s'", c->string)) return -1;
                break;
            }
    }
    return 0;
}

static int check_number(tvsim__jv *jv, const cJSON *v, const char *path, double min, double max,
                        int flags, double *out)
{
    char d[96];
    if (!cJSON_IsNumber(v)) {
        describe(v, d, sizeof d);
        return tvsim__jv_soft(jv, path, "must be a number, got %s", d);
    }
    double x = v->valuedouble;
    char g[40];
    if (!isfinite(x)) return tvsim__jv_soft(jv, path, "must be finite, got %g", x);
    if ((flags & TVSIM__JV_GT) ? !(x > min) : !(x >= min))
        return tvsim__jv_soft(jv, path, "must be %s %g, got %s",
                              (flags & TVSIM__JV_GT) ? ">" : ">=", min, num(x, g, sizeof g));
    if ((flags & TVSIM__JV_LT) ? !(x < max) : !(x <= max))
        return tvsim__jv_soft(jv, path, "must be %s %g, got %s",
                              (flags & TVSIM__JV_LT) ? "<" : "<=", max, num(x, g, sizeof g));
    if ((flags & TVSIM__JV_INT) && x != floor(x))
        return tvsim__jv_soft(jv, path, "must be a whole number, got %s", num(x, g, sizeof g));
    *out = x;
    return 0;
}

int tvsim__jv_number(tvsim__jv *jv, const cJSON *obj, const char *path, const char *key,
                     double *out, double min, double max, int flags)
{
    const cJSON *v = cJSON_GetObjectItemCaseSensitive(obj, key);
    if (!v || jv->failed) return jv->failed ? -1 : 0;
    char p[256];
    tvsim__jv_join(p, sizeof p, path, key);
    return check_number(jv, v, p, min, max, flags, out);
}

int tvsim__jv_value(tvsim__jv *jv, const cJSON *v, const char *path, double *out, double min,
                    double max, int flags)
{
    return jv->failed ? -1 : check_number(jv, v, path, min, max, flags, out);
}

int tvsim__jv_bool(tvsim__jv *jv, const cJSON *obj, const char *path, const char *key, int *out)
{
    const cJSON *v = cJSON_GetObjectItemCaseSensitive(obj, key);
    if (!v || jv->failed) return jv->failed ? -1 : 0;
    char p[256], d[96];
    tvsim__jv_join(p, sizeof p, path, key);
    if (!cJSON_IsBool(v)) {
        describe(v, d, sizeof d);
        return tvsim__jv_soft(jv, p, "must be true or false, got %s", d);
    }
    *out = cJSON_IsTrue(v);
    return 0;
}

int tvsim__jv_string(tvsim__jv *jv, const cJSON *obj, const char *path, const char *key, char *out,
                     size_t size)
{
    const cJSON *v = cJSON_GetObjectItemCaseSensitive(obj, key);
    if (!v || jv->failed) return jv->failed ? -1 : 0;
    char p[256], d[96];
    tvsim__jv_join(p, sizeof p, path, key);
    if (!cJSON_IsString(v)) {
        describe(v, d, sizeof d);
        return tvsim__jv_soft(jv, p, "must be a string, got %s", d);
    }
    if (strlen(v->valuestring) >= size)
        return tvsim__jv_soft(jv, p, "must be at most %zu characters, got %zu", size - 1,
                              strlen(v->valuestring));
    snprintf(out, size, "%s", v->valuestring);
    return 0;
}

int tvsim__jv_enum(tvsim__jv *jv, const cJSON *obj, const char *path, const char *key,
                   const char *const *choices, int *out)
{
    const cJSON *v = cJSON_GetObjectItemCaseSensitive(obj, key);
    if (!v || jv->failed) return jv->failed ? -1 : 0;
    char p[256], d[96], list[256] = "";
    tvsim__jv_join(p, sizeof p, path, key);
    for (int i = 0; choices[i]; i++) {
        if (cJSON_IsString(v) && strcmp(v->valuestring, choices[i]) == 0) {
            *out = i;
            return 0;
        }
        size_t n = strlen(list);
        snprintf(list + n, sizeof list - n, "%s'%s'", i ? ", " : "", choices[i]);
    }
    describe(v, d, sizeof d);
    return tvsim__jv_fail(jv, p, "must be one of %s, got %s", list, d);
}

int tvsim__jv_table(tvsim__jv *jv, const cJSON *obj, const char *path, const char *key,
                    tvsim__table *out, double min, double max)
{
    const cJSON *v = cJSON_GetObjectItemCaseSensitive(obj, key);
    if (!v || jv->failed) return jv->failed ? -1 : 0;
    char p[256], q[300], d[96];
    tvsim__jv_join(p, sizeof p, path, key);
    if (cJSON_IsNumber(v)) {
        double x;
        if (check_number(jv, v, p, min, max, 0, &x)) return -1;
        return tvsim__table_constant(out, x) == TVSIM_OK ? 0
                                                         : tvsim__jv_fail(jv, p, "out of memory");
    }
    if (!cJSON_IsArray(v)) {
        describe(v, d, sizeof d);
        return tvsim__jv_fail(jv, p, "must be a number or an array of [t, value] pairs, got %s", d);
    }
    size_t n = 0;
    for (const cJSON *c = v->child; c; c = c->next)
        if (++n > TVSIM__MAX_TABLE) {
            /* Count without walking a huge list twice. */
            while (c->next) {
                c = c->next;
                n++;
            }
            return tvsim__jv_fail(jv, p, "table has %zu points, at most %d", n, TVSIM__MAX_TABLE);
        }
    if (n == 0)
        return tvsim__jv_fail(jv, p, "table must have at least one [t, value] pair, got []");
    tvsim__table tb = {n, malloc(sizeof(double) * n), malloc(sizeof(double) * n)};
    if (!tb.t || !tb.v) {
        tvsim__table_free(&tb);
        return tvsim__jv_fail(jv, p, "out of memory");
    }
    size_t i = 0;
    for (const cJSON *c = v->child; c; c = c->next, i++) {
        snprintf(q, sizeof q, "%s/%zu", p, i);
        if (!cJSON_IsArray(c) || cJSON_GetArraySize(c) != 2) {
            describe(c, d, sizeof d);
            tvsim__table_free(&tb);
            return tvsim__jv_fail(jv, q, "must be a [t, value] pair, got %s", d);
        }
        char qt[320], qv[320];
        snprintf(qt, sizeof qt, "%s/0", q);
        snprintf(qv, sizeof qv, "%s/1", q);
        if (check_number(jv, c->child, qt, 0.0, 1e6, 0, &tb.t[i]) ||
            check_number(jv, c->child->next, qv, min, max, 0, &tb.v[i])) {
            tvsim__table_free(&tb);
            return -1;
        }
        if (i > 0 && tb.t[i] < tb.t[i - 1]) {
            tvsim__jv_fail(jv, qt, "times must not decrease, got %.15g after %.15g", tb.t[i],
                           tb.t[i - 1]);
            tvsim__table_free(&tb);
            return -1;
        }
        if (i > 1 && tb.t[i] == tb.t[i - 1] && tb.t[i] == tb.t[i - 2]) {
            tvsim__jv_fail(jv, qt,
                           "at most two points may share a time (a step), got three at %.15g",
                           tb.t[i]);
            tvsim__table_free(&tb);
            return -1;
        }
    }
    tvsim__table_free(out);
    *out = tb;
    return 0;
}

const char *tvsim_json_suggest(const char *name, const char *const *known)
{
    const char *best = NULL;
    int best_d = 3; /* suggest within two edits */
    for (const char *const *k = known; name && *k; k++) {
        int d = tvsim__edit_distance(name, *k);
        if (d < best_d) {
            best_d = d;
            best = *k;
        }
    }
    return best;
}

int tvsim_json_check_fields(const cJSON *obj, const char *path, const char *const *known,
                            tvsim_error *err)
{
    tvsim_error local;
    tvsim__jv jv = {err ? err : &local, 0, NULL};
    if (err) memset(err, 0, sizeof *err);
    return tvsim__jv_object(&jv, obj, path ? path : "", known) ? TVSIM_ESCENARIO : TVSIM_OK;
}
