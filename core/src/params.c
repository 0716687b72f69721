/* The machinery behind the parameter tables (params.h): defaults, reading a
 * JSON object against a section, presets and the docs' field tables. */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "params.h"
#include "tvsim/json.h"

#define ROW_AT(base, p) ((char *)(base) + (p)->offset)

const tvsim__param *tvsim__param_find(const tvsim__section *s, const char *key)
{
    for (int i = 0; i < s->n_rows; i++)
        if (strcmp(s->rows[i].key, key) == 0) return &s->rows[i];
    return NULL;
}

int tvsim__param_used(const tvsim__param *p, int variant)
{
    return variant < 0 || p->used_by == 0 || (p->used_by >> variant) & 1u;
}

static int is_scalar(const tvsim__param *p)
{
    return !(p->flags & TVSIM__P_BYCODE) && p->type != TVSIM__P_OBJECT &&
           p->type != TVSIM__P_SPECIAL && p->type != TVSIM__P_TABLE;
}

static double default_for(const tvsim__param *p, int variant)
{
    for (int k = 0; k < TVSIM__MAX_PVARIANTS && p->variant_def[k].variants; k++)
        if (variant >= 0 && (p->variant_def[k].variants >> variant) & 1u)
            return p->variant_def[k].value;
    return p->def;
}

void tvsim__params_defaults(const tvsim__section *s, int variant, void *base)
{
    for (int i = 0; i < s->n_rows; i++) {
        const tvsim__param *p = &s->rows[i];
        if (!is_scalar(p)) continue;
        double v = default_for(p, variant);
        switch (p->type) {
        case TVSIM__P_NUMBER:
            *(double *)ROW_AT(base, p) = v;
            break;
        case TVSIM__P_LONG:
            *(long *)ROW_AT(base, p) = (long)v;
            break;
        case TVSIM__P_BOOL:
        case TVSIM__P_ENUM:
            *(int *)ROW_AT(base, p) = (int)v;
            break;
        case TVSIM__P_STRING:
            if (p->def_text) snprintf(ROW_AT(base, p), p->size, "%s", p->def_text);
            break;
        default:
            break;
        }
    }
}

int tvsim__params_keys(const tvsim__section *s, int variant, const char **keys, int max)
{
    int n = 0;
    for (int i = 0; i < s->n_rows && n < max - 1; i++)
        if (tvsim__param_used(&s->rows[i], variant)) keys[n++] = s->rows[i].key;
    keys[n] = NULL;
    return n;
}

/* "ntu" or "ayc, magna and zf": the variants that read a row. */
static void variant_list(const tvsim__section *s, const tvsim__param *p, char *out, size_t size)
{
    size_t n = 0;
    out[0] = '\0';
    for (int v = 0; s->variant_names && s->variant_names[v]; v++)
        if (tvsim__param_used(p, v) && n + 1 < size)
            n += (size_t)snprintf(out + n, size - n, "%s%s", n ? ", " : "", s->variant_names[v]);
}

int tvsim__params_read(tvsim__jv *jv, const cJSON *obj, const char *path, const tvsim__section *s,
                       int variant, void *base, struct tvsim_scenario *sc)
{
    if (jv->failed) return -1;
    if (!cJSON_IsObject(obj)) {
        const char *none[] = {NULL};
        return tvsim__jv_object(jv, obj, path, none);
    }
    /* A member the section has but this variant does not read is an unknown
     * field too; say who reads it. */
    const char *keys[128];
    tvsim__params_keys(s, variant, keys, 128);
    int n_keys = 0;
    while (n_keys < 127 && keys[n_keys])
        n_keys++;
    for (const cJSON *c = obj->child; c; c = c->next) {
        const tvsim__param *p = c->string ? tvsim__param_find(s, c->string) : NULL;
        if (!p || tvsim__param_used(p, variant)) continue;
        char q[300], who[200];
        tvsim__jv_join(q, sizeof q, path, c->string);
        variant_list(s, p, who, sizeof who);
        if (tvsim__jv_soft(jv, q, "unknown field '%.60s' (the %s '%s' has no such member; %s %s)",
                           c->string, s->variant_kind ? s->variant_kind : "variant",
                           s->variant_names ? s->variant_names[variant] : "?",
                           strchr(who, ',') ? "used by" : "used only by", who))
            return -1;
        if (n_keys < 127) { /* reported: tvsim__jv_object need not report it again */
            keys[n_keys++] = c->string;
            keys[n_keys] = NULL;
        }
    }
    if (tvsim__jv_object(jv, obj, path, keys)) return -1;
    for (int i = 0; i < s->n_rows && !jv->failed; i++) {
        const tvsim__param *p = &s->rows[i];
        if (!tvsim__param_used(p, variant) || (p->flags & TVSIM__P_BYCODE)) continue;
        int rule = p->flags & (TVSIM__JV_GT | TVSIM__JV_LT | TVSIM__JV_INT);
        switch (p->type) {
        case TVSIM__P_NUMBER:
            tvsim__jv_number(jv, obj, path, p->key, (double *)ROW_AT(base, p), p->min, p->max,
                             rule);
            break;
        case TVSIM__P_LONG: {
            double x = (double)*(long *)ROW_AT(base, p);
            if (tvsim__jv_number(jv, obj, path, p->key, &x, p->min, p->max, rule | TVSIM__JV_INT) ==
                0)
                *(long *)ROW_AT(base, p) = (long)x;
            break;
        }
        case TVSIM__P_BOOL:
            tvsim__jv_bool(jv, obj, path, p->key, (int *)ROW_AT(base, p));
            break;
        case TVSIM__P_ENUM:
            tvsim__jv_enum(jv, obj, path, p->key, p->choices, (int *)ROW_AT(base, p));
            break;
        case TVSIM__P_STRING:
            tvsim__jv_string(jv, obj, path, p->key, ROW_AT(base, p), p->size);
            break;
        case TVSIM__P_TABLE:
            if (sc) {
                tvsim__signal_def *sig = &sc->signals[p->offset];
                tvsim__jv_table(jv, obj, path, p->key, &sig->table, sig->min, sig->max);
            }
            break;
        default:
            break;
        }
    }
    return jv->failed ? -1 : 0;
}

/* ------------------------------------------------------------------------- */
/* tvsim presets                                                             */

void tvsim__params_json(cJSON *parent, const tvsim__section *s, int variant, const void *base,
                        const char *prefix)
{
    for (int i = 0; i < s->n_rows; i++) {
        const tvsim__param *p = &s->rows[i];
        if (!tvsim__param_used(p, variant) || (p->flags & TVSIM__P_NOPRESET)) continue;
        if (p->type != TVSIM__P_NUMBER && p->type != TVSIM__P_LONG && p->type != TVSIM__P_ENUM &&
            p->type != TVSIM__P_BOOL && !(p->type == TVSIM__P_TABLE && p->input))
            continue;
        char name[96];
        snprintf(name, sizeof name, "%s%s", prefix ? prefix : "", p->key);
        cJSON *o = cJSON_AddObjectToObject(parent, name);
        double v = default_for(p, variant);
        if (base && is_scalar(p)) {
            v = p->type == TVSIM__P_NUMBER ? *(const double *)((const char *)base + p->offset)
                : p->type == TVSIM__P_LONG ? (double)*(const long *)((const char *)base + p->offset)
                                           : *(const int *)((const char *)base + p->offset);
        }
        if (p->type == TVSIM__P_ENUM) {
            cJSON_AddStringToObject(o, "default", p->choices[(int)v]);
            cJSON *c = cJSON_AddArrayToObject(o, "choices");
            for (int k = 0; p->choices[k]; k++)
                cJSON_AddItemToArray(c, cJSON_CreateString(p->choices[k]));
        } else if (p->type == TVSIM__P_BOOL) {
            cJSON_AddBoolToObject(o, "default", v != 0.0);
        } else {
            cJSON_AddNumberToObject(o, "default", v);
            cJSON_AddStringToObject(o, "unit", p->unit ? p->unit : "1");
            cJSON_AddNumberToObject(o, "min", p->min);
            cJSON_AddNumberToObject(o, "max", p->max);
            if (p->flags & TVSIM__JV_GT) cJSON_AddBoolToObject(o, "min_exclusive", 1);
            if (p->flags & TVSIM__JV_LT) cJSON_AddBoolToObject(o, "max_exclusive", 1);
        }
        if (p->input) cJSON_AddStringToObject(o, "input", p->input);
        cJSON_AddStringToObject(o, "doc", p->doc);
    }
}

/* ------------------------------------------------------------------------- */
/* docs/scenario.md field tables                                             */

typedef struct strbuf {
    char *s;
    size_t n, cap;
    int oom;
} strbuf;

static void sb_add(strbuf *b, const char *fmt, ...) __attribute__((format(printf, 2, 3)));
static void sb_add(strbuf *b, const char *fmt, ...)
{
    for (;;) {
        va_list ap;
        va_start(ap, fmt);
        int k =
            b->oom ? 0 : vsnprintf(b->s ? b->s + b->n : NULL, b->s ? b->cap - b->n : 0, fmt, ap);
        va_end(ap);
        if (b->oom || k < 0) return;
        if (b->s && b->n + (size_t)k < b->cap) {
            b->n += (size_t)k;
            return;
        }
        size_t cap = b->cap ? b->cap * 2 : 4096;
        while (cap < b->n + (size_t)k + 1)
            cap *= 2;
        char *grown = realloc(b->s, cap);
        if (!grown) {
            b->oom = 1;
            return;
        }
        b->s = grown;
        b->cap = cap;
    }
}

/* A number as the docs write it: 10⁵ for powers of ten from 10⁴, a minus sign
 * for negatives. */
static void doc_number(double x, char *out, size_t size)
{
    static const char *const sup[] = {"⁰", "¹", "²", "³", "⁴", "⁵", "⁶", "⁷", "⁸", "⁹"};
    const char *minus = x < 0 ? "−" : "";
    double a = fabs(x);
    if (a >= 1e4) {
        double e = round(log10(a));
        if (e < 10 && fabs(a - pow(10.0, e)) < 1e-9 * a) {
            snprintf(out, size, "%s10%s", minus, sup[(int)e]);
            return;
        }
    }
    snprintf(out, size, "%s%.10g", minus, a);
}

static const char *type_name(const tvsim__param *p)
{
    if (p->type_text) return p->type_text;
    switch (p->type) {
    case TVSIM__P_NUMBER:
        return "number";
    case TVSIM__P_LONG:
        return "integer";
    case TVSIM__P_BOOL:
        return "boolean";
    case TVSIM__P_ENUM:
    case TVSIM__P_STRING:
        return "string";
    case TVSIM__P_TABLE:
        return "table";
    case TVSIM__P_OBJECT:
        return "object";
    default:
        return "–";
    }
}

static void doc_range(const tvsim__param *p, char *out, size_t size)
{
    char lo[40], hi[40];
    size_t n = 0;
    out[0] = '\0';
    switch (p->type) {
    case TVSIM__P_ENUM:
        for (int k = 0; p->choices[k] && n + 1 < size; k++)
            n += (size_t)snprintf(out + n, size - n, "%s`%s`", k ? ", " : "", p->choices[k]);
        return;
    case TVSIM__P_STRING:
        snprintf(out, size, "≤ %zu characters", p->size - 1);
        return;
    case TVSIM__P_NUMBER:
    case TVSIM__P_LONG:
        doc_number(p->min, lo, sizeof lo);
        doc_number(p->max, hi, sizeof hi);
        snprintf(out, size, "%s%s, %s%s%s", (p->flags & TVSIM__JV_GT) ? "(" : "[", lo, hi,
                 (p->flags & TVSIM__JV_LT) ? ")" : "]",
                 (p->flags & TVSIM__JV_INT) || p->type == TVSIM__P_LONG ? ", whole" : "");
        return;
    case TVSIM__P_TABLE:
        doc_number(p->min, lo, sizeof lo);
        doc_number(p->max, hi, sizeof hi);
        snprintf(out, size, "%s … %s", lo, hi);
        return;
    default:
        snprintf(out, size, "–");
        return;
    }
}

static void doc_default(const tvsim__section *s, const tvsim__param *p, char *out, size_t size)
{
    char num[40];
    size_t n = 0;
    if (p->def_text && p->type != TVSIM__P_STRING) {
        snprintf(out, size, "%s", p->def_text);
        return;
    }
    if (!s->defaults && is_scalar(p)) {
        snprintf(out, size, "preset");
        return;
    }
    switch (p->type) {
    case TVSIM__P_ENUM:
        n = (size_t)snprintf(out, size, "`\"%s\"`", p->choices[(int)p->def]);
        break;
    case TVSIM__P_BOOL:
        n = (size_t)snprintf(out, size, "%s", p->def != 0.0 ? "true" : "false");
        break;
    case TVSIM__P_STRING:
        n = (size_t)snprintf(out, size, "`\"%s\"`", p->def_text ? p->def_text : "");
        break;
    case TVSIM__P_NUMBER:
    case TVSIM__P_LONG:
    case TVSIM__P_TABLE:
        doc_number(p->def, num, sizeof num);
        n = (size_t)snprintf(out, size, "%s", num);
        break;
    default:
        n = (size_t)snprintf(out, size, "–");
        break;
    }
    /* Then the variants with their own default: "0.1; ntu: 2". */
    for (int k = 0; k < TVSIM__MAX_PVARIANTS && p->variant_def[k].variants && n + 1 < size; k++) {
        char who[160] = "";
        size_t w = 0;
        for (int v = 0; s->variant_names && s->variant_names[v]; v++)
            if ((p->variant_def[k].variants >> v) & 1u)
                w += (size_t)snprintf(who + w, sizeof who - w, "%s%s", w ? ", " : "",
                                      s->variant_names[v]);
        doc_number(p->variant_def[k].value, num, sizeof num);
        n += (size_t)snprintf(out + n, size - n, "; %s: %s", who, num);
    }
}

/* A unit as the docs write it: kg·m², N·m. */
static void doc_unit(const char *unit, char *out, size_t size)
{
    size_t n = 0;
    if (!unit) unit = "–";
    for (const char *u = unit; *u && n + 4 < size; u++) {
        if (*u == '*') {
            memcpy(out + n, "·", 2), n += 2;
        } else if (u[0] == '^' && (u[1] == '2' || u[1] == '3')) {
            memcpy(out + n, u[1] == '2' ? "²" : "³", 2), n += 2;
            u++;
        } else {
            out[n++] = *u;
        }
    }
    out[n] = '\0';
}

char *tvsim__params_markdown(const tvsim__section *s)
{
    strbuf b = {0};
    const char *first = s->member_column ? "member" : "path";
    if (s->variant_kind)
        sb_add(&b,
               "| %s | type | unit | default | range | %ss | meaning "
               "|\n|---|---|---|---|---|---|---|\n",
               first, s->variant_kind);
    else
        sb_add(&b, "| %s | type | unit | default | range | meaning |\n|---|---|---|---|---|---|\n",
               first);
    for (int i = 0; i < s->n_rows; i++) {
        const tvsim__param *p = &s->rows[i];
        char range[512], def[300], unit[64];
        doc_range(p, range, sizeof range);
        doc_unit(p->unit, unit, sizeof unit);
        doc_default(s, p, def, sizeof def);
        if (s->member_column)
            sb_add(&b, "| `%s` | %s | %s | %s | %s |", p->key, type_name(p), unit, def, range);
        else
            sb_add(&b, "| `%s/%s` | %s | %s | %s | %s |", s->path, p->key, type_name(p), unit, def,
                   range);
        if (s->variant_kind) {
            char who[300];
            if (p->used_by == 0)
                snprintf(who, sizeof who, "all");
            else
                variant_list(s, p, who, sizeof who);
            sb_add(&b, " %s |", who);
        }
        sb_add(&b, " %s |\n", p->doc);
    }
    if (b.oom) {
        free(b.s);
        return NULL;
    }
    return b.s;
}
