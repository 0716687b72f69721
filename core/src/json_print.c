/* cJSON documents as text with round-trip numbers (docs/outputs.md "Numbers"):
 * the layout of cJSON_Print / cJSON_PrintUnformatted, byte for byte, except that
 * numbers come from tvsim_format_double. cJSON 1.7.15 tries %1.15g and keeps it
 * when it reads back within one epsilon of the value, so 0.1 + 0.2 is written
 * 0.3 and a KPI or a tyre force read from it is not the double computed. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "tvsim/json.h"

typedef struct text {
    char *p;
    size_t n, cap;
    int failed;
} text;

static int reserve(text *t, size_t more)
{
    if (t->failed) return -1;
    if (t->n + more + 1 <= t->cap) return 0;
    size_t cap = t->cap ? t->cap : 256;
    while (cap < t->n + more + 1)
        cap *= 2;
    char *p = realloc(t->p, cap);
    if (!p) {
        t->failed = 1;
        return -1;
    }
    t->p = p;
    t->cap = cap;
    return 0;
}

static void put(text *t, const char *s, size_t len)
{
    if (reserve(t, len)) return;
    memcpy(t->p + t->n, s, len);
    t->n += len;
}

static void put_char(text *t, char c)
{
    if (reserve(t, 1)) return;
    t->p[t->n++] = c;
}

static void put_tabs(text *t, int n)
{
    for (int i = 0; i < n; i++)
        put_char(t, '\t');
}

/* As cJSON's print_string_ptr: the two-character escapes, other control
 * characters as \u00xx (lower-case hex), everything else (UTF-8) as it is. */
static void put_string(text *t, const char *s)
{
    static const char hex[] = "0123456789abcdef";
    put_char(t, '"');
    for (const unsigned char *c = (const unsigned char *)(s ? s : ""); *c; c++) {
        const char *esc = NULL;
        switch (*c) {
        case '"':
            esc = "\\\"";
            break;
        case '\\':
            esc = "\\\\";
            break;
        case '\b':
            esc = "\\b";
            break;
        case '\f':
            esc = "\\f";
            break;
        case '\n':
            esc = "\\n";
            break;
        case '\r':
            esc = "\\r";
            break;
        case '\t':
            esc = "\\t";
            break;
        default:
            break;
        }
        if (esc) {
            put(t, esc, 2);
        } else if (*c < 32) {
            char u[6] = {'\\', 'u', '0', '0', hex[*c >> 4], hex[*c & 15]};
            put(t, u, sizeof u);
        } else {
            put_char(t, (char)*c);
        }
    }
    put_char(t, '"');
}

static void put_value(text *t, const cJSON *v, int formatted, int depth)
{
    switch (v->type & 0xff) {
    case cJSON_NULL:
        put(t, "null", 4);
        break;
    case cJSON_False:
        put(t, "false", 5);
        break;
    case cJSON_True:
        put(t, "true", 4);
        break;
    case cJSON_Number:
        if (!isfinite(v->valuedouble)) {
            put(t, "null", 4); /* JSON has no NaN or infinity; cJSON writes null too */
        } else if (!reserve(t, 32)) {
            t->n += tvsim_format_double(t->p + t->n, 32, v->valuedouble);
        }
        break;
    case cJSON_String:
        put_string(t, v->valuestring);
        break;
    case cJSON_Raw:
        if (!v->valuestring) {
            t->failed = 1; /* as cJSON: a raw item without text cannot be printed */
            break;
        }
        put(t, v->valuestring, strlen(v->valuestring));
        break;
    case cJSON_Array:
        put_char(t, '[');
        for (const cJSON *c = v->child; c && !t->failed; c = c->next) {
            put_value(t, c, formatted, depth + 1);
            if (c->next) put(t, ", ", formatted ? 2 : 1);
        }
        put_char(t, ']');
        break;
    case cJSON_Object:
        put_char(t, '{');
        if (formatted) put_char(t, '\n');
        for (const cJSON *c = v->child; c && !t->failed; c = c->next) {
            if (formatted) put_tabs(t, depth + 1);
            put_string(t, c->string);
            put(t, ":\t", formatted ? 2 : 1);
            put_value(t, c, formatted, depth + 1);
            if (c->next) put_char(t, ',');
            if (formatted) put_char(t, '\n');
        }
        if (formatted) put_tabs(t, depth);
        put_char(t, '}');
        break;
    default:
        t->failed = 1; /* cJSON_Invalid */
        break;
    }
}

char *tvsim_json_print(const cJSON *item, int formatted)
{
    if (!item) return NULL;
    text t = {0};
    put_value(&t, item, formatted, 0);
    if (t.failed || reserve(&t, 0)) {
        free(t.p);
        return NULL;
    }
    t.p[t.n] = '\0';
    return t.p;
}
