/* `tvsim presets`: the built-in vehicles, tyres, mechanisms, controllers and
 * manoeuvres with their parameters, as JSON (the default, for scripts: the
 * same document as GET /api/v1/presets) or, with --text, as tables to read. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <cjson/cJSON.h>

#include "cmd_common.h"
#include "tvsim/tvsim.h"

int tvsim__cmd_presets(int argc, char **argv);

static const char HELP_PRESETS[] =
    "usage: tvsim presets [--text]\n"
    "\n"
    "The built-in vehicles, tyres, mechanisms (their actuators and parameters),\n"
    "controllers and manoeuvres: each parameter's default, unit, range and meaning.\n"
    "JSON by default (the document GET /api/v1/presets serves), for scripts.\n"
    "\n"
    "  -t, --text   readable tables instead: one column per vehicle or tyre preset\n"
    "  -h, --help   this help\n"
    "\n"
    "examples:\n"
    "  tvsim presets --text | less -S\n"
    "  tvsim presets | python3 -c 'import json,sys; "
    "print(list(json.load(sys.stdin)[\"vehicles\"]))'\n";

/* A number or string value as text. */
static void value_text(const cJSON *v, char *out, size_t size)
{
    if (cJSON_IsNumber(v))
        snprintf(out, size, "%.6g", v->valuedouble);
    else if (cJSON_IsString(v))
        snprintf(out, size, "%s", v->valuestring);
    else if (cJSON_IsBool(v))
        snprintf(out, size, "%s", cJSON_IsTrue(v) ? "true" : "false");
    else if (cJSON_IsArray(v)) {
        size_t n = 0;
        out[0] = '\0';
        const cJSON *e;
        cJSON_ArrayForEach(e, v)
        {
            char one[64];
            value_text(e, one, sizeof one);
            n += (size_t)snprintf(out + n, n < size ? size - n : 0, "%s%s", n ? "|" : "", one);
            if (n >= size) break;
        }
    } else
        snprintf(out, size, "-");
}

/* "(0, 1e5]" from min, max and min_exclusive / max_exclusive; or the choices. */
static void range_text(const cJSON *p, char *out, size_t size)
{
    const cJSON *lo = cJSON_GetObjectItemCaseSensitive(p, "min");
    const cJSON *hi = cJSON_GetObjectItemCaseSensitive(p, "max");
    const cJSON *choices = cJSON_GetObjectItemCaseSensitive(p, "choices");
    if (cJSON_IsArray(choices)) {
        value_text(choices, out, size);
        return;
    }
    if (!cJSON_IsNumber(lo) && !cJSON_IsNumber(hi)) {
        snprintf(out, size, "-");
        return;
    }
    int lo_x = cJSON_IsTrue(cJSON_GetObjectItemCaseSensitive(p, "min_exclusive"));
    int hi_x = cJSON_IsTrue(cJSON_GetObjectItemCaseSensitive(p, "max_exclusive"));
    char a[32] = "-inf", b[32] = "inf";
    if (cJSON_IsNumber(lo)) snprintf(a, sizeof a, "%.6g", lo->valuedouble);
    if (cJSON_IsNumber(hi)) snprintf(b, sizeof b, "%.6g", hi->valuedouble);
    snprintf(out, size, "%c%s, %s%c", lo_x ? '(' : '[', a, b, hi_x ? ')' : ']');
}

static const char *str_of(const cJSON *o, const char *key)
{
    const cJSON *v = cJSON_GetObjectItemCaseSensitive(o, key);
    return cJSON_IsString(v) ? v->valuestring : "";
}

/* One table of parameters: name, default, unit, range, doc. */
static void param_table(const cJSON *params, const char *indent)
{
    int w = 9;
    const cJSON *p;
    cJSON_ArrayForEach(p, params) if ((int)strlen(p->string) > w) w = (int)strlen(p->string);
    printf("%s%-*s  %-14s %-12s %-22s %s\n", indent, w, "parameter", "default", "unit", "range",
           "meaning");
    cJSON_ArrayForEach(p, params)
    {
        char def[160], range[200];
        value_text(cJSON_GetObjectItemCaseSensitive(p, "default"), def, sizeof def);
        range_text(p, range, sizeof range);
        const char *input = str_of(p, "input");
        printf("%s%-*s  %-14s %-12s %-22s %s%s%s%s\n", indent, w, p->string, def,
               str_of(p, "unit")[0] ? str_of(p, "unit") : "-", range, str_of(p, "doc"),
               input[0] ? " [live input " : "", input, input[0] ? "]" : "");
    }
}

/* Presets side by side: a row per parameter, a column per preset. */
static void preset_matrix(const cJSON *presets)
{
    const cJSON *first = presets ? presets->child : NULL;
    if (!first) return;
    int w = 9, n = 0;
    const cJSON *p, *col;
    cJSON_ArrayForEach(p, first) if ((int)strlen(p->string) > w) w = (int)strlen(p->string);
    printf("  %-*s", w, "parameter");
    cJSON_ArrayForEach(col, presets)
    {
        int cw = (int)strlen(col->string) > 13 ? (int)strlen(col->string) : 13;
        printf("  %-*s", cw, col->string);
        n++;
    }
    printf("  %-12s %-22s %s\n", "unit", "range", "meaning");
    cJSON_ArrayForEach(p, first)
    {
        printf("  %-*s", w, p->string);
        cJSON_ArrayForEach(col, presets)
        {
            int cw = (int)strlen(col->string) > 13 ? (int)strlen(col->string) : 13;
            char def[160];
            const cJSON *q = cJSON_GetObjectItemCaseSensitive(col, p->string);
            value_text(cJSON_GetObjectItemCaseSensitive(q, "default"), def, sizeof def);
            printf("  %-*s", cw, def);
        }
        char range[200];
        range_text(p, range, sizeof range);
        printf("  %-12s %-22s %s\n", str_of(p, "unit")[0] ? str_of(p, "unit") : "-", range,
               str_of(p, "doc"));
    }
    (void)n;
}

static void print_text(const cJSON *doc)
{
    const cJSON *sec;
    cJSON_ArrayForEach(sec, doc)
    {
        printf("%s%s\n", sec == doc->child ? "" : "\n", sec->string);
        if (strcmp(sec->string, "vehicles") == 0 || strcmp(sec->string, "tires") == 0) {
            preset_matrix(sec);
        } else if (strcmp(sec->string, "mechanisms") == 0) {
            const cJSON *m;
            cJSON_ArrayForEach(m, sec)
            {
                printf("\n  %s: %s\n", m->string, str_of(m, "doc"));
                const cJSON *acts = cJSON_GetObjectItemCaseSensitive(m, "actuators");
                if (acts && acts->child) {
                    printf("    actuators (live inputs):\n");
                    param_table(acts, "      ");
                }
                const cJSON *params = cJSON_GetObjectItemCaseSensitive(m, "params");
                if (params && params->child) {
                    printf("    parameters:\n");
                    param_table(params, "      ");
                }
            }
        } else if (cJSON_IsObject(sec)) {
            const cJSON *e;
            cJSON_ArrayForEach(e, sec)
            {
                if (cJSON_IsString(e)) {
                    printf("  %-24s %s\n", e->string, e->valuestring);
                } else if (cJSON_IsArray(e)) {
                    char list[400];
                    value_text(e, list, sizeof list);
                    printf("  %-24s %s\n", e->string, list);
                } else if (cJSON_IsObject(e) && e->child && cJSON_IsObject(e->child)) {
                    printf("  %s:\n", e->string);
                    param_table(e, "    ");
                }
            }
        }
    }
}

int tvsim__cmd_presets(int argc, char **argv)
{
    static const struct option longopts[] = {
        {"text", no_argument, NULL, 't'}, {"help", no_argument, NULL, 'h'}, {NULL, 0, NULL, 0}};
    int text = 0, c;
    tvsim__cli_reset();
    while ((c = tvsim__cli_next("presets", argc, argv, "th", longopts)) != -1) {
        if (c == 't') {
            text = 1;
        } else if (c == 'h') {
            fputs(HELP_PRESETS, stdout);
            return 0;
        } else {
            return TVSIM__EXIT_INVALID;
        }
    }
    if (optind < argc) {
        fprintf(stderr, "tvsim presets: unexpected argument \"%s\" (see tvsim presets --help)\n",
                argv[optind]);
        return TVSIM__EXIT_INVALID;
    }
    char *p = tvsim_presets_json();
    if (!p) return TVSIM__EXIT_SIMFAIL;
    if (!text) {
        printf("%s\n", p);
        free(p);
        return 0;
    }
    cJSON *doc = cJSON_Parse(p);
    free(p);
    if (!doc) return TVSIM__EXIT_SIMFAIL;
    print_text(doc);
    cJSON_Delete(doc);
    return 0;
}
