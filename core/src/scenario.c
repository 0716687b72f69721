/* The scenario document (docs/scenario.md): the public calls, the defaults
 * and the inputs. A document goes through parse (scenario_parse.c), the
 * cross-field checks and assembly (scenario_check.c, scenario_assemble.c) and
 * the network check, in tvsim_scenario_parse below. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <cjson/cJSON.h>

#include "scenario.h"

/* The built-in inputs, in TVSIM__SIG_* order, from the rows of the sections
 * that set their tables (docs/scenario.md "Inputs"). */
static void builtin_inputs(tvsim_scenario *sc)
{
    static const tvsim__section *const sections[] = {&tvsim__section_driver, &tvsim__section_rig,
                                                     &tvsim__section_actuators};
    for (size_t k = 0; k < sizeof sections / sizeof sections[0]; k++)
        for (int i = 0; i < sections[k]->n_rows; i++) {
            const tvsim__param *p = &sections[k]->rows[i];
            if (p->type != TVSIM__P_TABLE || p->offset >= TVSIM__SIG_BUILTIN_COUNT) continue;
            tvsim__signal_def *s = &sc->signals[p->offset];
            snprintf(s->name, sizeof s->name, "%s", p->key);
            s->unit = p->unit;
            s->min = p->min;
            s->max = p->max;
            s->value = p->def; /* has_default stays 0: the scenario did not set it */
        }
}

void tvsim__scenario_defaults(tvsim_scenario *sc)
{
    memset(sc, 0, sizeof *sc);
    tvsim__params_defaults(&tvsim__section_root, -1, sc);
    tvsim__params_defaults(&tvsim__section_output, -1, sc);
    tvsim__params_defaults(&tvsim__section_solver, -1, &sc->solver);
    tvsim__vehicle_preset("generic_sedan", &sc->vehicle);
    for (int i = 0; i < 4; i++)
        sc->road_mu[i] = 1.0;
    tvsim__params_defaults(&tvsim__section_driver, -1, sc);
    tvsim__params_defaults(&tvsim__section_rig, -1, sc);
    tvsim__params_defaults(&tvsim__section_driveline, -1, sc);
    tvsim__params_defaults(&tvsim__section_centre, -1, sc);
    sc->mechanism = TVSIM__MECH_OPEN;
    sc->driven_axle = TVSIM__AXLE_REAR;
    tvsim__mechanism_defaults(sc->mechanism, &sc->mech);
    sc->n_signals = TVSIM__SIG_BUILTIN_COUNT;
    /* Controller defaults: typical for a 1 to 2 t car (the rows, docs/scenario.md). */
    tvsim__params_defaults(&tvsim__section_controller, -1, &sc->controller);
    tvsim__params_defaults(&tvsim__section_speed, -1, &sc->controller);
    sc->controller.mode = TVSIM__CTRL_OFF;
    for (int i = 0; i < TVSIM__CTRL_INPUTS; i++)
        sc->ctrl_signals[i] = -1;
    for (int a = 0; a < 2; a++)
        for (int k = 0; k < 4; k++)
            sc->axle_signals[a][k] = -1;
    builtin_inputs(sc);
}

void tvsim__scenario_release(tvsim_scenario *sc)
{
    for (int i = 0; i < sc->n_signals; i++)
        tvsim__table_free(&sc->signals[i].table);
}

int tvsim__scenario_copy(tvsim_scenario *dst, const tvsim_scenario *src)
{
    /* Everything before the sharing fields: another thread may be setting
     * src->shared (tvsim__scenario_share) while this copies. */
    memcpy(dst, src, offsetof(tvsim_scenario, shared));
    dst->shared = NULL;
    dst->refs = 0;
    for (int i = 0; i < src->n_signals; i++)
        dst->signals[i].table.n = 0, dst->signals[i].table.t = dst->signals[i].table.v = NULL;
    for (int i = 0; i < src->n_signals; i++)
        if (tvsim__table_copy(&dst->signals[i].table, &src->signals[i].table) != TVSIM_OK) {
            tvsim__scenario_release(dst);
            return TVSIM_ENOMEM;
        }
    return TVSIM_OK;
}

const tvsim_scenario *tvsim__scenario_share(const tvsim_scenario *sc)
{
    /* The sharing fields are not part of the scenario's value: the copy is made
     * once for the (const) scenario and remembered in it. */
    tvsim_scenario *holder = (tvsim_scenario *)sc;
    tvsim_scenario *sh = __atomic_load_n(&holder->shared, __ATOMIC_ACQUIRE);
    if (!sh) {
        tvsim_scenario *fresh = malloc(sizeof *fresh);
        if (!fresh || tvsim__scenario_copy(fresh, sc) != TVSIM_OK) {
            free(fresh);
            return NULL;
        }
        fresh->refs = 1; /* the scenario's own hold, let go in tvsim_scenario_free */
        tvsim_scenario *none = NULL;
        if (__atomic_compare_exchange_n(&holder->shared, &none, fresh, 0, __ATOMIC_ACQ_REL,
                                        __ATOMIC_ACQUIRE)) {
            sh = fresh;
        } else { /* another thread's copy came first */
            tvsim__scenario_release(fresh);
            free(fresh);
            sh = none;
        }
    }
    __atomic_add_fetch(&sh->refs, 1, __ATOMIC_RELAXED);
    return sh;
}

void tvsim__scenario_unshare(const tvsim_scenario *shared)
{
    if (!shared) return;
    tvsim_scenario *sh = (tvsim_scenario *)shared;
    if (__atomic_sub_fetch(&sh->refs, 1, __ATOMIC_ACQ_REL) != 0) return;
    tvsim__scenario_release(sh);
    free(sh);
}

void tvsim__scenario_changed(tvsim_scenario *sc)
{
    tvsim_scenario *sh = __atomic_exchange_n(&sc->shared, NULL, __ATOMIC_ACQ_REL);
    tvsim__scenario_unshare(sh);
}

/* ------------------------------------------------------------------------- */
/* Inputs                                                                    */

int tvsim__scenario_signal_index(const tvsim_scenario *sc, const char *name)
{
    for (int i = 0; i < sc->n_signals; i++)
        if (strcmp(sc->signals[i].name, name) == 0) return i;
    return -1;
}

int tvsim__scenario_add_input_default(tvsim_scenario *sc, const char *name, const char *unit,
                                      double min, double max, double value)
{
    int i = tvsim__scenario_signal_index(sc, name);
    if (i < 0 && sc->n_signals < TVSIM__MAX_SIGNALS) {
        i = sc->n_signals++;
        tvsim__signal_def *s = &sc->signals[i];
        memset(s, 0, sizeof *s);
        snprintf(s->name, sizeof s->name, "%s", name);
        s->unit = unit;
        s->min = min;
        s->max = max;
    }
    if (i >= 0) {
        sc->signals[i].value = value;
        sc->signals[i].has_default = 1;
    }
    return i;
}

int tvsim__scenario_add_input(tvsim_scenario *sc, const char *name, const char *unit, double min,
                              double max)
{
    int i = tvsim__scenario_signal_index(sc, name);
    if (i >= 0 || sc->n_signals >= TVSIM__MAX_SIGNALS) return i;
    tvsim__signal_def *s = &sc->signals[sc->n_signals];
    memset(s, 0, sizeof *s);
    snprintf(s->name, sizeof s->name, "%s", name);
    s->unit = unit;
    s->min = min;
    s->max = max;
    return sc->n_signals++;
}

int tvsim__scenario_finalize(tvsim_scenario *sc, tvsim_error *err)
{
    /* Untouched signals take their defaults as constants. */
    for (int i = 0; i < sc->n_signals; i++) {
        if (sc->signals[i].table.n > 0) continue;
        double v = sc->signals[i].value; /* the scenario's, or the row's default */
        if (i == TVSIM__SIG_K_F)         /* in-wheel front share: the static load share (§5) */
            v = sc->vehicle.front_weight_fraction;
        if (tvsim__table_constant(&sc->signals[i].table, v) != TVSIM_OK)
            return tvsim__fail(err, TVSIM_ENOMEM, NULL, "out of memory");
    }
    if (sc->mode == TVSIM__MODE_VEHICLE && sc->body == TVSIM__BODY_SINGLE_TRACK &&
        !(sc->initial_speed > 0.5))
        return tvsim__fail(err, TVSIM_ESCENARIO, "/driver/initial_speed",
                           "must be > 0.5 for the single-track model, got %g", sc->initial_speed);
    return TVSIM_OK;
}

/* A singular inertia matrix in a custom mechanism: point at the first of its
 * own links without inertia, the usual cause. */
/* Parse with dir as the directory "tir_file" paths are relative to; NULL
 * refuses them (the server's tvsim_scenario_parse). */
static int parse_in(const char *json, size_t len, const char *dir, tvsim_scenario **out,
                    tvsim_error *err, tvsim__jv_sink *sink)
{
    if (err) memset(err, 0, sizeof *err);
    if (!out) return tvsim__fail(err, TVSIM_EINVAL, NULL, "out must not be NULL");
    *out = NULL;
    if (!json) return tvsim__fail(err, TVSIM_EINVAL, NULL, "json must not be NULL");
    if (len > TVSIM_MAX_DOCUMENT_BYTES)
        return tvsim__fail(err, TVSIM_ESCENARIO, "", "document is %zu bytes, at most %u", len,
                           TVSIM_MAX_DOCUMENT_BYTES);
    const char *end = NULL;
    cJSON *root = cJSON_ParseWithLengthOpts(json, len, &end, 0);
    if (!root) {
        /* Report line and column of the syntax error. */
        size_t off = end && end >= json ? (size_t)(end - json) : 0, line = 1, col = 1;
        for (size_t i = 0; i < off && i < len; i++)
            if (json[i] == '\n')
                line++, col = 1;
            else
                col++;
        return tvsim__fail(err, TVSIM_ESCENARIO, "", "invalid JSON at line %zu, column %zu", line,
                           col);
    }
    /* cJSON stops at the end of the first value: anything but white space after
     * it is an error too. */
    for (const char *p = end; p && p < json + len; p++)
        if (*p != ' ' && *p != '\t' && *p != '\n' && *p != '\r') {
            size_t line = 1, col = 1;
            for (const char *q = json; q < p; q++)
                if (*q == '\n')
                    line++, col = 1;
                else
                    col++;
            cJSON_Delete(root);
            return tvsim__fail(err, TVSIM_ESCENARIO, "",
                               "invalid JSON at line %zu, column %zu: text after the document",
                               line, col);
        }
    tvsim_scenario *sc = malloc(sizeof *sc);
    if (!sc) {
        cJSON_Delete(root);
        return tvsim__fail(err, TVSIM_ENOMEM, NULL, "out of memory");
    }
    tvsim__scenario_defaults(sc);
    sc->source_dir = dir;
    tvsim_error local;
    memset(&local, 0, sizeof local);
    tvsim__jv jv = {err ? err : &local, 0, sink};
    const cJSON *custom = NULL;
    int rc = tvsim__scenario_parse_document(&jv, root, sc, &custom);
    if (rc == 0) rc = tvsim__scenario_check_unused(&jv, root, sc);
    if (sink && sink->n > 0) {
        /* Collected errors: a hard one after them is the last; the first leads. */
        if (rc != 0 && jv.err->code != 0 && sink->n < sink->max) sink->errors[sink->n++] = *jv.err;
        *jv.err = sink->errors[0];
        rc = -1;
    } else if (sink && rc != 0 && jv.err->code != 0 && sink->max > 0) {
        sink->errors[sink->n++] = *jv.err;
    }
    if (rc == 0) rc = tvsim__scenario_assemble(sc, custom, &jv);
    cJSON_Delete(root);
    if (rc == 0) rc = tvsim__scenario_finalize(sc, jv.err) == TVSIM_OK ? 0 : -1;
    /* Network errors (singular inertia, redundant constraints) at validation
     * time, without building a session. */
    if (rc == 0) rc = tvsim__scenario_check_network(sc, jv.err) == TVSIM_OK ? 0 : -1;
    if (rc != 0) {
        tvsim__scenario_release(sc);
        free(sc);
        if (jv.err->code == 0) tvsim__fail(jv.err, TVSIM_ESCENARIO, "", "invalid scenario");
        if (sink && sink->n == 0 && sink->max > 0) sink->errors[sink->n++] = *jv.err;
        return jv.err->code;
    }
    sc->source_dir = NULL;
    *out = sc;
    return TVSIM_OK;
}

int tvsim_scenario_parse(const char *json, size_t len, tvsim_scenario **out, tvsim_error *err)
{
    return parse_in(json, len, NULL, out, err, NULL);
}

static int load_in(const char *path, tvsim_scenario **out, tvsim_error *err, tvsim__jv_sink *sink)
{
    if (out) *out = NULL;
    FILE *f = path ? fopen(path, "rb") : NULL;
    if (!f) return tvsim__fail(err, TVSIM_EIO, NULL, "cannot open %s", path ? path : "(null)");
    char *buf = NULL;
    size_t len = 0, cap = 0;
    for (;;) {
        if (len == cap) {
            if (cap > TVSIM_MAX_DOCUMENT_BYTES) {
                free(buf);
                fclose(f);
                return tvsim__fail(err, TVSIM_ESCENARIO, "", "document is over %u bytes",
                                   TVSIM_MAX_DOCUMENT_BYTES);
            }
            cap = cap ? cap * 2 : 65536;
            char *nb = realloc(buf, cap);
            if (!nb) {
                free(buf);
                fclose(f);
                return tvsim__fail(err, TVSIM_ENOMEM, NULL, "out of memory");
            }
            buf = nb;
        }
        size_t got = fread(buf + len, 1, cap - len, f);
        len += got;
        if (got == 0) break;
    }
    int bad = ferror(f);
    fclose(f);
    if (bad) {
        free(buf);
        return tvsim__fail(err, TVSIM_EIO, NULL, "cannot read %s", path);
    }
    /* "tir_file" is relative to the scenario file's directory. */
    char dir[1024];
    const char *slash = strrchr(path, '/');
    if (!slash)
        snprintf(dir, sizeof dir, ".");
    else if (slash == path)
        snprintf(dir, sizeof dir, "/");
    else
        snprintf(dir, sizeof dir, "%.*s", (int)(slash - path < 1000 ? slash - path : 1000), path);
    int rc = parse_in(buf, len, dir, out, err, sink);
    free(buf);
    return rc;
}

int tvsim_scenario_load(const char *path, tvsim_scenario **out, tvsim_error *err)
{
    return load_in(path, out, err, NULL);
}

int tvsim_scenario_load_all(const char *path, tvsim_scenario **out, tvsim_error *errors, int max,
                            int *n_errors)
{
    tvsim_error first;
    tvsim__jv_sink sink = {errors, max > 0 && errors ? max : 0, 0};
    if (n_errors) *n_errors = 0;
    int rc = load_in(path, out, &first, sink.max ? &sink : NULL);
    if (rc != TVSIM_OK && sink.n == 0 && sink.max > 0) errors[sink.n++] = first; /* I/O */
    if (n_errors) *n_errors = rc == TVSIM_OK ? 0 : sink.n;
    return rc;
}

void tvsim_scenario_free(tvsim_scenario *sc)
{
    if (!sc) return;
    tvsim__scenario_changed(sc);
    tvsim__scenario_release(sc);
    free(sc);
}

const char *tvsim_scenario_name(const tvsim_scenario *sc)
{
    return sc ? sc->name : NULL;
}

const char *tvsim_scenario_mode(const tvsim_scenario *sc)
{
    return !sc ? NULL : sc->mode == TVSIM__MODE_RIG ? "rig" : "vehicle";
}

double tvsim_scenario_duration(const tvsim_scenario *sc)
{
    return sc ? sc->duration : 0.0;
}

const struct tvsim_mf_tire *tvsim_scenario_mf_tire(const tvsim_scenario *sc, int axle)
{
    if (!sc || axle < 0 || axle > 1 || sc->mode != TVSIM__MODE_VEHICLE) return NULL;
    const tvsim_tire_params *t = axle ? &sc->vehicle.tire_rear : &sc->vehicle.tire_front;
    return t->model == TVSIM_TIRE_MF_TIR ? &t->mf : NULL;
}

const struct tvsim_tire_params *tvsim_scenario_tire(const tvsim_scenario *sc, int axle)
{
    if (!sc || axle < 0 || axle > 1 || sc->mode != TVSIM__MODE_VEHICLE) return NULL;
    return axle ? &sc->vehicle.tire_rear : &sc->vehicle.tire_front;
}

double tvsim_scenario_static_wheel_load(const tvsim_scenario *sc, int axle)
{
    if (!sc || axle < 0 || axle > 1 || sc->mode != TVSIM__MODE_VEHICLE) return 0.0;
    const tvsim__vehicle_def *v = &sc->vehicle;
    double share = axle ? 1.0 - v->front_weight_fraction : v->front_weight_fraction;
    return 0.5 * v->mass * TVSIM__GRAVITY * share; /* body.c's loads at a_x = a_y = v = 0 */
}

int tvsim_scenario_set_sample_rate(tvsim_scenario *sc, double rate_hz)
{
    if (!sc || !isfinite(rate_hz) || !(rate_hz > 0.0) || rate_hz > 1e5) return TVSIM_ERANGE;
    if (sc->sample_rate != rate_hz) tvsim__scenario_changed(sc);
    sc->sample_rate = rate_hz;
    return TVSIM_OK;
}

const char *tvsim_scenario_axle_mechanism(const tvsim_scenario *sc, int axle)
{
    if (!sc || axle < 0 || axle > 1) return NULL;
    if (sc->mode == TVSIM__MODE_RIG) return tvsim__mechanism_name(sc->mechanism);
    return tvsim__mechanism_name(sc->axle_mech[axle]);
}

int tvsim_scenario_driveline_label(const tvsim_scenario *sc, char *buf, size_t size)
{
    static const char *const centre[] = {"centre differential", "locked centre", "coupling"};
    if (!sc) return snprintf(buf, size, "%s", "");
    if (sc->mode == TVSIM__MODE_RIG)
        return snprintf(buf, size, "%s (rig)", tvsim__mechanism_name(sc->mechanism));
    if (sc->body == TVSIM__BODY_SINGLE_TRACK) return snprintf(buf, size, "single-track model");
    const char *f = tvsim__mechanism_name(sc->axle_mech[0]);
    const char *r = tvsim__mechanism_name(sc->axle_mech[1]);
    if (sc->mechanism == TVSIM__MECH_IN_WHEEL) return snprintf(buf, size, "in_wheel (4 motors)");
    if (sc->axle_mech[0] == TVSIM__MECH_NONE) return snprintf(buf, size, "%s (rear)", r);
    if (sc->axle_mech[1] == TVSIM__MECH_NONE) return snprintf(buf, size, "%s (front)", f);
    int c = sc->centre_type >= 0 && sc->centre_type <= 2 ? sc->centre_type : 0;
    return snprintf(buf, size, "%s (front) + %s (rear), %s", f, r, centre[c]);
}
