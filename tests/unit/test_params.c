/* The parameter tables (core/src/params.h, param_rows.c) drive parsing, the
 * range checks, tvsim presets and the field tables of docs/scenario.md. This
 * test walks every row of every section and shows that each of those sees it:
 *
 * 1. Parsing: a document with the row's member set to a value inside its
 *    range is accepted; a value outside it (or of the wrong type) is refused
 *    with the member's JSON pointer and the rule ("must be <= 5, got 11").
 *    An unknown member next to it gets a "did you mean" for the row's key.
 * 2. Presets: every row that presets show is in `tvsim presets` (per vehicle,
 *    tyre, mechanism and controller), with the row's unit and range.
 * 3. Docs: docs/scenario.md holds each section's generated table between
 *    `<!-- fields:ID -->` and `<!-- /fields:ID -->`, exactly as generated.
 *    `test_params --write-docs` rewrites those blocks after a change of rows.
 *
 * Prints "N passed, M failed" last and exits nonzero if any failed. */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <cjson/cJSON.h>

#include "params.h"
#include "tvsim/tvsim.h"

#define DOCS TVSIM_SOURCE_DIR "/docs/scenario.md"

static int n_passed, n_failed;

static void check(int ok, const char *fmt, ...) __attribute__((format(printf, 2, 3)));
static void check(int ok, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    if (ok) {
        n_passed++;
    } else {
        n_failed++;
        printf("FAIL ");
        vprintf(fmt, ap);
        printf("\n");
    }
    va_end(ap);
}

/* ------------------------------------------------------------------------- */
/* 1. Parsing                                                                */

/* A document that reaches the section's object for variant v, and a pointer
 * to that object (the member goes into it) and its path. */
typedef struct context {
    cJSON *doc;
    cJSON *target;
    char path[128];
} context;

static cJSON *obj_at(cJSON *parent, const char *key)
{
    cJSON *o = cJSON_GetObjectItemCaseSensitive(parent, key);
    return o ? o : cJSON_AddObjectToObject(parent, key);
}

static int make_context(const tvsim__section *s, int variant, const tvsim__param *p, context *c)
{
    const char *id = s->id;
    c->doc = cJSON_CreateObject();
    c->target = c->doc;
    snprintf(c->path, sizeof c->path, "%s", s->path);
    if (!strcmp(id, "root")) {
        c->path[0] = '\0';
    } else if (!strcmp(id, "output") || !strcmp(id, "solver") || !strcmp(id, "vehicle") ||
               !strcmp(id, "road") || !strcmp(id, "driver") || !strcmp(id, "controller")) {
        c->target = obj_at(c->doc, s->path + 1);
        if (!strcmp(id, "controller")) {
            cJSON_AddStringToObject(obj_at(c->doc, "driveline"), "mechanism", "ayc");
        }
    } else if (!strcmp(id, "tire")) {
        c->target = obj_at(obj_at(c->doc, "vehicle"), "tire");
    } else if (!strcmp(id, "motor")) {
        const char *k = variant == TVSIM__MOTOR_CONTROL ? "control_motor" : "motor";
        c->target = obj_at(obj_at(c->doc, "vehicle"), k);
        snprintf(c->path, sizeof c->path, "/vehicle/%s", k);
    } else if (!strcmp(id, "pmsm")) {
        c->target = obj_at(obj_at(obj_at(c->doc, "vehicle"), "motor"), "pmsm");
    } else if (!strcmp(id, "centre")) {
        cJSON *d = obj_at(c->doc, "driveline");
        cJSON_AddStringToObject(obj_at(d, "front"), "mechanism", "open");
        cJSON_AddStringToObject(obj_at(d, "rear"), "mechanism", "open");
        c->target = obj_at(d, "centre");
        if (!strcmp(p->key, "primary")) cJSON_AddStringToObject(c->target, "type", "coupling");
    } else if (!strcmp(id, "mechanism")) {
        /* The case members are rig members in a car ("set /vehicle/motor/gear_ratio"). */
        int rig = variant != TVSIM__MECH_IN_WHEEL && variant != TVSIM__MECH_CUSTOM &&
                  !strcmp(p->key, "final_drive_ratio");
        cJSON *d = obj_at(c->doc, "driveline");
        if (rig) cJSON_AddStringToObject(c->doc, "mode", "rig");
        cJSON_AddStringToObject(d, "mechanism", tvsim__mechanism_names[variant]);
        if (variant == TVSIM__MECH_CUSTOM) { /* its own rule, tests/data/bad */
            cJSON_Delete(c->doc);
            return -1;
        }
        c->target = obj_at(d, "params");
    } else if (!strcmp(id, "rig")) {
        cJSON_AddStringToObject(c->doc, "mode", "rig");
        c->target = obj_at(c->doc, "rig");
    } else if (!strcmp(id, "actuators")) {
        if (!strcmp(p->key, "tv_brake"))
            cJSON_AddStringToObject(obj_at(c->doc, "driveline"), "mechanism", "ntu");
        else if (!strncmp(p->key, "k_", 2))
            cJSON_AddStringToObject(obj_at(c->doc, "driveline"), "mechanism", "in_wheel");
        else if (!strcmp(p->key, "yaw_moment"))
            cJSON_AddStringToObject(c->doc, "model", "single_track");
        c->target = obj_at(c->doc, "actuators");
    } else if (!strcmp(id, "speed")) {
        c->target = obj_at(obj_at(c->doc, "controller"), "speed");
    } else if (!strcmp(id, "manoeuvre")) {
        c->target = obj_at(obj_at(c->doc, "driver"), "manoeuvre");
        cJSON_AddStringToObject(c->target, "type", tvsim__manoeuvre_names[variant]);
    } else {
        cJSON_Delete(c->doc); /* driveline, axle: enums and objects read by code (tests/data/bad) */
        return -1;
    }
    return 0;
}

/* Parse doc; returns the error code and fills err. */
static int parse(cJSON *doc, tvsim_error *err)
{
    char *text = cJSON_PrintUnformatted(doc);
    tvsim_scenario *sc = NULL;
    int rc = tvsim_scenario_parse(text, strlen(text), &sc, err);
    tvsim_scenario_free(sc);
    free(text);
    return rc;
}

/* The first variant that reads the row (-1 for sections without variants). */
static int first_variant(const tvsim__section *s, const tvsim__param *p)
{
    if (!s->variant_names) return -1;
    for (int v = 0; s->variant_names[v]; v++)
        if (tvsim__param_used(p, v) && !(!strcmp(s->id, "mechanism") && v == TVSIM__MECH_CUSTOM) &&
            !(!strcmp(s->id, "manoeuvre") && v == 0 && strcmp(p->key, "type")))
            return v;
    return -1;
}

static double inside(const tvsim__section *s, const tvsim__param *p)
{
    double x =
        s->defaults && p->def >= p->min && p->def <= p->max ? p->def : 0.5 * (p->min + p->max);
    if ((p->flags & TVSIM__JV_GT) && x <= p->min) x = p->min + 0.25 * (p->max - p->min);
    if ((p->flags & TVSIM__JV_INT) || p->type == TVSIM__P_LONG) x = ceil(x);
    return x;
}

/* One case: member = value (a cJSON item it takes over); want_ok or an error
 * at the member's path whose message contains want. */
static void parse_case(const tvsim__section *s, const tvsim__param *p, int variant, cJSON *value,
                       const char *want, const char *what)
{
    context c;
    if (make_context(s, variant, p, &c)) {
        cJSON_Delete(value);
        return;
    }
    cJSON_AddItemToObject(c.target, p->key, value);
    tvsim_error err;
    int rc = parse(c.doc, &err);
    char path[200];
    snprintf(path, sizeof path, "%s/%s", c.path, p->key);
    if (!want)
        check(rc == TVSIM_OK, "%s %s (%s): refused: %s", path, what, s->id, err.message);
    else
        check(rc == TVSIM_ESCENARIO && !strcmp(err.path, path) && strstr(err.message, want),
              "%s %s (%s): rc %d, path %s, message %s (want \"%s\")", path, what, s->id, rc,
              err.path, err.message, want);
    cJSON_Delete(c.doc);
}

static void parse_rows(const tvsim__section *s)
{
    for (int i = 0; i < s->n_rows; i++) {
        const tvsim__param *p = &s->rows[i];
        int v = first_variant(s, p);
        if (s->variant_names && v < 0) continue;
        if ((p->flags & TVSIM__P_BYCODE) && p->type != TVSIM__P_TABLE) continue;
        char msg[80];
        switch (p->type) {
        case TVSIM__P_NUMBER:
        case TVSIM__P_LONG:
        case TVSIM__P_TABLE:
            if (p->flags & TVSIM__P_BYCODE) break; /* the speed target: tests/data/bad */
            parse_case(s, p, v, cJSON_CreateNumber(inside(s, p)), NULL, "inside its range");
            snprintf(msg, sizeof msg, "must be %s", (p->flags & TVSIM__JV_LT) ? "<" : "<=");
            parse_case(s, p, v, cJSON_CreateNumber(p->max + 1.0 + fabs(p->max)), msg,
                       "above its range");
            snprintf(msg, sizeof msg, "must be %s", (p->flags & TVSIM__JV_GT) ? ">" : ">=");
            if (p->type != TVSIM__P_TABLE)
                parse_case(s, p, v, cJSON_CreateNumber(p->min - 1.0 - fabs(p->min)), msg,
                           "below its range");
            if ((p->flags & TVSIM__JV_INT) || p->type == TVSIM__P_LONG)
                parse_case(s, p, v, cJSON_CreateNumber(inside(s, p) + 0.5), "whole number",
                           "not whole");
            parse_case(s, p, v, cJSON_CreateString("3"), "must be a number", "as a string");
            break;
        case TVSIM__P_BOOL:
            parse_case(s, p, v, cJSON_CreateBool(1), NULL, "true");
            parse_case(s, p, v, cJSON_CreateNumber(1), "must be true or false", "as a number");
            break;
        case TVSIM__P_ENUM:
            for (int k = 0; p->choices[k]; k++) {
                snprintf(msg, sizeof msg, "= \"%s\"", p->choices[k]);
                if (!strcmp(s->id, "root") && !strcmp(p->key, "mode") && k == 1) continue;
                /* A .tir tyre needs its file too (tests/unit/test_tir.c runs it). */
                if (!strcmp(s->id, "tire") && !strcmp(p->choices[k], "mf_tir")) {
                    parse_case(s, p, v, cJSON_CreateString(p->choices[k]), "needs \"tir\"",
                               "without its file");
                    continue;
                }
                if (!strcmp(s->id, "tire") || !strcmp(s->id, "solver") ||
                    !strcmp(s->id, "controller") || k == (int)p->def)
                    parse_case(s, p, v, cJSON_CreateString(p->choices[k]), NULL, msg);
            }
            parse_case(s, p, v, cJSON_CreateString("zzz"), "must be one of", "an unknown name");
            break;
        case TVSIM__P_STRING: {
            char *big = malloc(p->size + 1);
            memset(big, 'a', p->size);
            big[p->size] = '\0';
            parse_case(s, p, v, cJSON_CreateString("ok"), NULL, "short");
            parse_case(s, p, v, cJSON_CreateString(big), "must be at most", "too long");
            free(big);
            break;
        }
        default:
            break;
        }
    }
}

/* A near miss of each key gets a suggestion of it (within two edits). */
static void suggestions(const tvsim__section *s)
{
    for (int i = 0; i < s->n_rows; i++) {
        const tvsim__param *p = &s->rows[i];
        int v = first_variant(s, p);
        if ((s->variant_names && v < 0) || strlen(p->key) < 4) continue;
        context c;
        if (make_context(s, v, p, &c)) continue;
        char typo[96];
        snprintf(typo, sizeof typo, "%sx", p->key); /* one insertion */
        cJSON_AddNumberToObject(c.target, typo, 1);
        tvsim_error err;
        int rc = parse(c.doc, &err);
        char want[160];
        snprintf(want, sizeof want, "(did you mean '%s'?)", p->key);
        check(rc == TVSIM_ESCENARIO && strstr(err.message, want), "%s/%s: got %s (want %s)", c.path,
              typo, err.message, want);
        cJSON_Delete(c.doc);
    }
}

/* ------------------------------------------------------------------------- */
/* 2. Presets                                                                */

static void preset_rows(cJSON *where, const tvsim__section *s, int variant, const char *prefix,
                        const char *label)
{
    for (int i = 0; i < s->n_rows; i++) {
        const tvsim__param *p = &s->rows[i];
        if (!tvsim__param_used(p, variant) || (p->flags & TVSIM__P_NOPRESET) ||
            p->type == TVSIM__P_OBJECT || p->type == TVSIM__P_SPECIAL ||
            p->type == TVSIM__P_STRING || (p->type == TVSIM__P_TABLE && !p->input))
            continue;
        char name[96];
        snprintf(name, sizeof name, "%s%s", prefix, p->key);
        cJSON *o = cJSON_GetObjectItemCaseSensitive(where, name);
        check(cJSON_IsObject(o) && cJSON_GetObjectItemCaseSensitive(o, "default"),
              "presets %s: no %s", label, name);
        if (!o || p->type == TVSIM__P_ENUM || p->type == TVSIM__P_BOOL) continue;
        cJSON *unit = cJSON_GetObjectItemCaseSensitive(o, "unit");
        cJSON *max = cJSON_GetObjectItemCaseSensitive(o, "max");
        check(cJSON_IsString(unit) && !strcmp(unit->valuestring, p->unit ? p->unit : "1") &&
                  cJSON_IsNumber(max) && max->valuedouble == p->max,
              "presets %s %s: unit or range differs from the row", label, name);
    }
}

static void presets(void)
{
    char *text = tvsim_presets_json();
    cJSON *root = cJSON_Parse(text);
    free(text);
    check(root != NULL, "presets is not JSON");
    if (!root) return;
    cJSON *vehicles = cJSON_GetObjectItemCaseSensitive(root, "vehicles"), *v;
    cJSON_ArrayForEach(v, vehicles)
    {
        preset_rows(v, &tvsim__section_vehicle, -1, "", v->string);
        preset_rows(cJSON_GetObjectItemCaseSensitive(v, "motor"), &tvsim__section_motor,
                    TVSIM__MOTOR_MAIN, "", v->string);
        preset_rows(cJSON_GetObjectItemCaseSensitive(v, "tire_front"), &tvsim__section_tire, -1, "",
                    v->string);
    }
    cJSON *tires = cJSON_GetObjectItemCaseSensitive(root, "tires");
    preset_rows(cJSON_GetObjectItemCaseSensitive(tires, "magic_formula"), &tvsim__section_tire, -1,
                "", "magic_formula tyre");
    cJSON *mechs = cJSON_GetObjectItemCaseSensitive(root, "mechanisms");
    for (int k = 0; tvsim__mechanism_names[k]; k++) {
        cJSON *m = cJSON_GetObjectItemCaseSensitive(mechs, tvsim__mechanism_names[k]);
        check(m != NULL, "presets: no mechanism %s", tvsim__mechanism_names[k]);
        preset_rows(cJSON_GetObjectItemCaseSensitive(m, "params"), &tvsim__section_mechanism, k, "",
                    tvsim__mechanism_names[k]);
    }
    cJSON *ctrl = cJSON_GetObjectItemCaseSensitive(root, "controllers");
    cJSON *modes = cJSON_GetObjectItemCaseSensitive(ctrl, "modes");
    const tvsim__param *mode = tvsim__param_find(&tvsim__section_controller, "mode");
    int n_modes = 0;
    while (mode->choices[n_modes])
        n_modes++;
    check(cJSON_IsArray(modes) && cJSON_GetArraySize(modes) == n_modes &&
              !strcmp(cJSON_GetArrayItem(modes, 1)->valuestring, "yaw_rate"),
          "presets: controllers.modes is not the list of modes");
    cJSON *cp = cJSON_GetObjectItemCaseSensitive(ctrl, "params");
    cJSON *pmode = cJSON_GetObjectItemCaseSensitive(cp, "mode");
    check(pmode == NULL, "presets: controllers.params lists mode (it is controllers.modes)");
    if (pmode) cJSON_DeleteItemFromObject(cp, "mode");
    preset_rows(cp, &tvsim__section_speed, -1, "speed_", "controller");
    cJSON *ctrl_copy = cJSON_Duplicate(cp, 1);
    cJSON_AddItemToObject(ctrl_copy, "mode", cJSON_CreateObject());
    cJSON_AddItemToObject(cJSON_GetObjectItemCaseSensitive(ctrl_copy, "mode"), "default",
                          cJSON_CreateString("off"));
    preset_rows(ctrl_copy, &tvsim__section_controller, -1, "", "controller");
    cJSON_Delete(ctrl_copy);
    cJSON_Delete(root);
}

/* ------------------------------------------------------------------------- */
/* 3. Docs                                                                   */

static char *read_all(const char *path, size_t *len)
{
    FILE *f = fopen(path, "rb");
    if (!f) return NULL;
    fseek(f, 0, SEEK_END);
    long n = ftell(f);
    fseek(f, 0, SEEK_SET);
    char *buf = malloc((size_t)n + 1);
    if (buf && fread(buf, 1, (size_t)n, f) != (size_t)n) {
        free(buf);
        buf = NULL;
    }
    if (buf) buf[n] = '\0';
    fclose(f);
    if (len) *len = (size_t)n;
    return buf;
}

/* Replace or compare each section's block; returns the new text (write) or NULL. */
static char *docs(int write)
{
    char *text = read_all(DOCS, NULL);
    check(text != NULL, "cannot read %s", DOCS);
    if (!text) return NULL;
    for (const tvsim__section *const *s = tvsim__sections; *s; s++) {
        char open[96], close[96];
        snprintf(open, sizeof open, "<!-- fields:%s -->\n", (*s)->id);
        snprintf(close, sizeof close, "<!-- /fields:%s -->", (*s)->id);
        char *a = strstr(text, open), *b = a ? strstr(a, close) : NULL;
        check(a && b && !strstr(b + 1, open), "docs/scenario.md: no single block %s...%s", open,
              close);
        if (!a || !b) continue;
        a += strlen(open);
        char *table = tvsim__params_markdown(*s);
        size_t old = (size_t)(b - a);
        if (!write) {
            check(strlen(table) == old && !memcmp(a, table, old),
                  "docs/scenario.md: the %s table differs from the rows (run test_params "
                  "--write-docs)",
                  (*s)->id);
        } else {
            size_t head = (size_t)(a - text), n = strlen(text);
            char *grown = malloc(n - old + strlen(table) + 1);
            memcpy(grown, text, head);
            memcpy(grown + head, table, strlen(table));
            memcpy(grown + head + strlen(table), b, n - head - old + 1);
            free(text);
            text = grown;
        }
        free(table);
    }
    if (write) return text;
    free(text);
    return NULL;
}

/* ------------------------------------------------------------------------- */
/* 4. Presets as they were before the tables: every default and unit stays.  */

#define BEFORE TVSIM_SOURCE_DIR "/tests/data/presets/before_tables.json"

static void same_leaf(const cJSON *old, const cJSON *now, const char *path)
{
    if (cJSON_IsObject(old)) {
        const cJSON *c;
        cJSON_ArrayForEach(c, old)
        {
            char p[300];
            snprintf(p, sizeof p, "%s/%s", path, c->string);
            const cJSON *n = cJSON_GetObjectItemCaseSensitive(now, c->string);
            if (!strcmp(c->string, "doc")) continue; /* the rows' docs are fuller */
            check(n != NULL, "presets lost %s", p);
            if (n) same_leaf(c, n, p);
        }
        return;
    }
    /* An enum was a string before ("prescribed | friction (default prescribed)" or
     * "magic_formula"); it is now {default, choices}. */
    if (cJSON_IsString(old) && cJSON_IsObject(now)) {
        const cJSON *d = cJSON_GetObjectItemCaseSensitive(now, "default");
        check(cJSON_IsString(d) && strstr(old->valuestring, d->valuestring),
              "presets %s: default %s not in the old \"%s\"", path,
              cJSON_IsString(d) ? d->valuestring : "?", old->valuestring);
        return;
    }
    check(cJSON_Compare(old, now, 1), "presets %s changed", path);
}

static void presets_before(void)
{
    char *old_text = read_all(BEFORE, NULL), *text = tvsim_presets_json();
    cJSON *old = old_text ? cJSON_Parse(old_text) : NULL, *now = cJSON_Parse(text);
    check(old && now, "cannot read %s", BEFORE);
    if (old && now) same_leaf(old, now, "");
    cJSON_Delete(old);
    cJSON_Delete(now);
    free(old_text);
    free(text);
}

int main(int argc, char **argv)
{
    if (argc > 1 && !strcmp(argv[1], "--write-docs")) {
        char *text = docs(1);
        FILE *f = text ? fopen(DOCS, "wb") : NULL;
        if (f) {
            fputs(text, f);
            fclose(f);
        }
        free(text);
        printf("%s %s\n", f ? "wrote" : "could not write", DOCS);
        return f ? 0 : 1;
    }
    int sections = 0, rows = 0;
    for (const tvsim__section *const *s = tvsim__sections; *s; s++, sections++) {
        rows += (*s)->n_rows;
        for (int i = 0; i < (*s)->n_rows; i++)
            for (int j = 0; j < i; j++)
                check(strcmp((*s)->rows[i].key, (*s)->rows[j].key) != 0, "%s: key %s twice",
                      (*s)->id, (*s)->rows[i].key);
        parse_rows(*s);
        suggestions(*s);
    }
    presets();
    presets_before();
    docs(0);
    printf("%d sections, %d rows\n", sections, rows);
    printf("%d passed, %d failed\n", n_passed, n_failed);
    return n_failed ? 1 : 0;
}
