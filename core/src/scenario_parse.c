/* Parsing: the scenario document (docs/scenario.md) into its definitions. Each
 * object is read against its parameter table (param_rows.c), which gives the
 * known members, the range checks and the defaults; what a table cannot say
 * (presets applied first, shapes such as "number or array", a custom
 * mechanism's lists) is read here by code. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <cjson/cJSON.h>

#include "scenario.h"
#include "tvsim/tir.h"

/* A .tir tyre by content ("tir") or, from tvsim_scenario_load only, by path
 * ("tir_file", relative to the scenario file): docs/tyres.md. */
static int parse_tir(tvsim__jv *jv, const cJSON *o, const char *path, const char *dir,
                     tvsim_tire_params *t, int *has_tir)
{
    const cJSON *text = cJSON_GetObjectItemCaseSensitive(o, "tir");
    const cJSON *file = cJSON_GetObjectItemCaseSensitive(o, "tir_file");
    if (!text && !file) return 0;
    char p[300];
    const char *key = text ? "tir" : "tir_file";
    snprintf(p, sizeof p, "%s/%s", path, key);
    if (text && file) return tvsim__jv_fail(jv, p, "give \"tir\" or \"tir_file\", not both");
    const cJSON *v = text ? text : file;
    if (!cJSON_IsString(v)) return tvsim__jv_fail(jv, p, "must be a string");
    if (t->model != TVSIM_TIRE_MF_TIR) return tvsim__jv_fail(jv, p, "needs \"model\": \"mf_tir\"");
    tvsim_error e;
    int rc;
    if (text) {
        rc = tvsim_tir_parse(v->valuestring, strlen(v->valuestring), "tir", &t->mf, &e);
    } else {
        if (!dir)
            return tvsim__jv_fail(jv, p,
                                  "a file path is read only by the command line (tvsim run, "
                                  "validate); send the file's text in \"tir\"");
        if (!v->valuestring[0] || strlen(v->valuestring) > 1024)
            return tvsim__jv_fail(jv, p, "must be a path of 1 to 1024 characters");
        char full[2200];
        if (v->valuestring[0] == '/' || !dir[0])
            snprintf(full, sizeof full, "%s", v->valuestring);
        else
            snprintf(full, sizeof full, "%s/%s", dir, v->valuestring);
        rc = tvsim_tir_load(full, &t->mf, &e);
    }
    if (rc != TVSIM_OK) return tvsim__jv_fail(jv, p, "%s", e.message);
    *has_tir = 1;
    return 0;
}

static int parse_tire(tvsim__jv *jv, const cJSON *o, const char *path, const char *dir,
                      tvsim_tire_params *t, int *has_tir)
{
    if (tvsim__params_read(jv, o, path, &tvsim__section_tire, -1, t, NULL)) return -1;
    return parse_tir(jv, o, path, dir, t, has_tir);
}

/* A .tir tyre sets the radius and, for the linear reference, the normalised
 * stiffnesses at FNOMIN (K_xkappa / F_z, |K_yalpha| / F_z). */
static void mf_derived(tvsim_tire_params *t)
{
    double kxk, kya;
    tvsim_mf_slip_stiffness(&t->mf, t->mf.fnomin, 0.0, &kxk, &kya);
    t->radius = t->mf.unloaded_radius;
    t->longitudinal_stiffness = kxk / t->mf.fnomin;
    t->cornering_stiffness = fabs(kya) / t->mf.fnomin;
}

static int parse_losses(tvsim__jv *jv, const cJSON *o, const char *path, tvsim__motor_def *m)
{
    char p[256], q[300];
    const cJSON *pm = cJSON_GetObjectItemCaseSensitive(o, "pmsm");
    if (pm) {
        tvsim__jv_join(p, sizeof p, path, "pmsm");
        if (tvsim__params_read(jv, pm, p, &tvsim__section_pmsm, -1, &m->pmsm, NULL)) return -1;
    }
    const cJSON *mp = cJSON_GetObjectItemCaseSensitive(o, "efficiency_map");
    if (mp) {
        static const char *const k[] = {"speed", "torque", "efficiency", NULL};
        tvsim__jv_join(p, sizeof p, path, "efficiency_map");
        if (tvsim__jv_object(jv, mp, p, k)) return -1;
        const char *axes[2] = {"speed", "torque"};
        double *dst[2] = {m->map.speed, m->map.torque};
        size_t *cnt[2] = {&m->map.n_speed, &m->map.n_torque};
        for (int a = 0; a < 2; a++) {
            const cJSON *arr = cJSON_GetObjectItemCaseSensitive(mp, axes[a]);
            snprintf(q, sizeof q, "%s/%s", p, axes[a]);
            int n = cJSON_IsArray(arr) ? cJSON_GetArraySize(arr) : -1;
            if (n < 1 || n > TVSIM__MAP_MAX)
                return tvsim__jv_fail(jv, q, "must be an array of 1 to %d increasing numbers",
                                      TVSIM__MAP_MAX);
            int i = 0;
            for (const cJSON *c = arr->child; c; c = c->next, i++) {
                if (!cJSON_IsNumber(c) || !isfinite(c->valuedouble) || c->valuedouble < 0 ||
                    (i && c->valuedouble <= dst[a][i - 1]))
                    return tvsim__jv_fail(jv, q,
                                          "entry %d must be a finite number >= 0 above the "
                                          "one before it",
                                          i);
                dst[a][i] = c->valuedouble;
            }
            *cnt[a] = (size_t)n;
        }
        const cJSON *eff = cJSON_GetObjectItemCaseSensitive(mp, "efficiency");
        snprintf(q, sizeof q, "%s/efficiency", p);
        if (!cJSON_IsArray(eff) || (size_t)cJSON_GetArraySize(eff) != m->map.n_speed)
            return tvsim__jv_fail(jv, q, "must have one row per speed (%zu rows)", m->map.n_speed);
        int i = 0;
        for (const cJSON *row = eff->child; row; row = row->next, i++) {
            if (!cJSON_IsArray(row) || (size_t)cJSON_GetArraySize(row) != m->map.n_torque)
                return tvsim__jv_fail(jv, q, "row %d must have one value per torque (%zu)", i,
                                      m->map.n_torque);
            int j = 0;
            for (const cJSON *c = row->child; c; c = c->next, j++) {
                if (!cJSON_IsNumber(c) || !(c->valuedouble > 0) || c->valuedouble > 1)
                    return tvsim__jv_fail(jv, q, "efficiency [%d][%d] must be in (0, 1]", i, j);
                m->map.efficiency[(size_t)i * m->map.n_torque + (size_t)j] = c->valuedouble;
            }
        }
    }
    if (m->loss_model == TVSIM__LOSS_MAP && m->map.n_speed == 0) {
        tvsim__jv_join(p, sizeof p, path, "efficiency_map");
        return tvsim__jv_fail(jv, p, "is required with \"loss_model\": \"map\"");
    }
    return 0;
}

/* /vehicle/motor (variant TVSIM__MOTOR_MAIN) or /vehicle/control_motor (its
 * losses only: the limits are the mechanism's control_max_*). */
static int parse_motor(tvsim__jv *jv, const cJSON *o, const char *path, int variant,
                       tvsim__motor_def *m)
{
    if (tvsim__params_read(jv, o, path, &tvsim__section_motor, variant, m, NULL)) return -1;
    return parse_losses(jv, o, path, m);
}

/* /vehicle: a preset name, or an object that starts from a preset (applied
 * first, whatever the member order), then the members, then tire, tire_front,
 * tire_rear, motor and control_motor. */
static int parse_vehicle(tvsim__jv *jv, const cJSON *o, const char *dir, tvsim__vehicle_def *v)
{
    const char *path = "/vehicle";
    char preset[TVSIM__NAME_MAX] = "generic_sedan", p[256];
    if (cJSON_IsString(o)) {
        if (tvsim__vehicle_preset(o->valuestring, v) != 0)
            return tvsim__jv_fail(jv, path,
                                  "unknown vehicle preset \"%.40s\" (known: toyota_new_ev, "
                                  "toyota_conventional, awd_1700, generic_sedan)",
                                  o->valuestring);
        return 0;
    }
    const char *keys[64];
    tvsim__params_keys(&tvsim__section_vehicle, -1, keys, 64);
    if (tvsim__jv_object(jv, o, path, keys) ||
        tvsim__jv_string(jv, o, path, "preset", preset, sizeof preset))
        return -1;
    if (tvsim__vehicle_preset(preset, v) != 0) {
        tvsim__jv_join(p, sizeof p, path, "preset");
        return tvsim__jv_fail(jv, p,
                              "unknown vehicle preset \"%.40s\" (known: toyota_new_ev, "
                              "toyota_conventional, awd_1700, generic_sedan)",
                              preset);
    }
    if (tvsim__params_read(jv, o, path, &tvsim__section_vehicle, -1, v, NULL)) return -1;
    const cJSON *t = cJSON_GetObjectItemCaseSensitive(o, "tire");
    int has_tir[2] = {0, 0};
    const char *last[2] = {"/vehicle/tire", "/vehicle/tire"}; /* last set each axle's tyre */
    if (t) {
        tvsim__jv_join(p, sizeof p, path, "tire");
        if (parse_tire(jv, t, p, dir, &v->tire_front, &has_tir[0]) == 0) {
            /* One .tir read serves both axles. */
            tvsim_mf_tire mf = v->tire_front.mf;
            if (tvsim__params_read(jv, t, p, &tvsim__section_tire, -1, &v->tire_rear, NULL) == 0 &&
                has_tir[0]) {
                v->tire_rear.mf = mf;
                has_tir[1] = 1;
            }
        }
    }
    const char *axle_keys[2] = {"tire_front", "tire_rear"};
    tvsim_tire_params *axle[2] = {&v->tire_front, &v->tire_rear};
    for (int i = 0; i < 2 && !jv->failed; i++) {
        t = cJSON_GetObjectItemCaseSensitive(o, axle_keys[i]);
        if (t) {
            tvsim__jv_join(p, sizeof p, path, axle_keys[i]);
            parse_tire(jv, t, p, dir, axle[i], &has_tir[i]);
            last[i] = i ? "/vehicle/tire_rear" : "/vehicle/tire_front";
        }
    }
    for (int i = 0; i < 2 && !jv->failed; i++) {
        if (axle[i]->model != TVSIM_TIRE_MF_TIR) continue;
        if (!has_tir[i]) {
            tvsim__jv_join(p, sizeof p, last[i], "model");
            return tvsim__jv_fail(jv, p,
                                  "\"mf_tir\" needs \"tir\" (the file's text) or "
                                  "\"tir_file\"");
        }
        mf_derived(axle[i]);
    }
    t = cJSON_GetObjectItemCaseSensitive(o, "motor");
    if (t && !jv->failed) {
        tvsim__jv_join(p, sizeof p, path, "motor");
        parse_motor(jv, t, p, TVSIM__MOTOR_MAIN, &v->motor);
    }
    t = cJSON_GetObjectItemCaseSensitive(o, "control_motor");
    if (t && !jv->failed) {
        tvsim__jv_join(p, sizeof p, path, "control_motor");
        parse_motor(jv, t, p, TVSIM__MOTOR_CONTROL, &v->control_motor);
    }
    return jv->failed ? -1 : 0;
}

/* ------------------------------------------------------------------------- */

static int parse_mechanism_params(tvsim__jv *jv, const cJSON *o, const char *path,
                                  tvsim__mechanism mech, tvsim__mechanism_params *m)
{
    /* A custom mechanism's links carry their own inertia. */
    for (const cJSON *f = cJSON_IsObject(o) ? o->child : NULL; mech == TVSIM__MECH_CUSTOM && f;
         f = f->next)
        if (strcmp(f->string, "final_drive_ratio") != 0) {
            char q[256];
            tvsim__jv_join(q, sizeof q, path, f->string);
            return tvsim__jv_fail(jv, q,
                                  "is not used by a custom mechanism: give the links their "
                                  "inertia in /driveline/links");
        }
    if (tvsim__params_read(jv, o, path, &tvsim__section_mechanism, (int)mech, m, NULL)) return -1;
    return tvsim__scenario_check_mechanism(jv, path, mech, m);
}

static int link_ref(tvsim__jv *jv, const cJSON *o, const char *path, const char *key,
                    const tvsim__driveline_def *dl, int allow_ground, int *out)
{
    char p[256], name[TVSIM__NAME_MAX] = "";
    tvsim__jv_join(p, sizeof p, path, key);
    if (!cJSON_GetObjectItemCaseSensitive(o, key)) return tvsim__jv_fail(jv, p, "is required");
    if (tvsim__jv_string(jv, o, path, key, name, sizeof name)) return -1;
    if (allow_ground && strcmp(name, "ground") == 0) {
        *out = TVSIM__GROUND;
        return 0;
    }
    *out = tvsim__dl_find_link(dl, name);
    if (*out < 0) return tvsim__jv_fail(jv, p, "no link named \"%s\"", name);
    return 0;
}

/* A user-described mechanism: links, constraints and elements (physics.md §1). */
int tvsim__scenario_parse_custom(tvsim__jv *jv, const cJSON *d, tvsim_scenario *sc)
{
    tvsim__driveline_def *dl = &sc->driveline;
    char p[256], q[300];
    const cJSON *links = cJSON_GetObjectItemCaseSensitive(d, "links");
    if (links && !cJSON_IsArray(links))
        return tvsim__jv_fail(jv, "/driveline/links", "must be an array of links");
    int i = 0;
    for (const cJSON *l = links ? links->child : NULL; l; l = l->next, i++) {
        static const char *const keys[] = {"name", "inertia", NULL};
        char name[TVSIM__NAME_MAX] = "";
        double inertia = 0.0;
        snprintf(p, sizeof p, "/driveline/links/%d", i);
        if (tvsim__jv_object(jv, l, p, keys) ||
            tvsim__jv_string(jv, l, p, "name", name, sizeof name) ||
            tvsim__jv_number(jv, l, p, "inertia", &inertia, 0, 1000, 0))
            return -1;
        snprintf(q, sizeof q, "%s/name", p);
        if (!name[0] || strcmp(name, "ground") == 0)
            return tvsim__jv_fail(jv, q, "must be a non-empty name other than \"ground\"");
        if (tvsim__dl_find_link(dl, name) >= 0)
            return tvsim__jv_fail(jv, q, "duplicate link name \"%s\"", name);
        if (tvsim__dl_add_link(dl, name, inertia) < 0)
            return tvsim__jv_fail(jv, p, "too many links (at most %d)", TVSIM__MAX_LINKS);
    }
    const cJSON *rows = cJSON_GetObjectItemCaseSensitive(d, "constraints");
    if (rows && !cJSON_IsArray(rows))
        return tvsim__jv_fail(jv, "/driveline/constraints", "must be an array of constraints");
    i = 0;
    for (const cJSON *r = rows ? rows->child : NULL; r; r = r->next, i++) {
        static const char *const types[] = {"ratio",         "bevel",           "willis",
                                            "superposition", "gear_on_carrier", NULL};
        static const char *const keys[] = {
            "type", "a",      "b",           "ratio",         "left", "right",
            "case", "sun",    "ring",        "carrier",       "k",    "motor",
            "gear", "planet", "gear_radius", "planet_radius", "sign", NULL};
        int type = -1, l[4] = {0};
        double c[4] = {0}, u = 1.0, k = 2.0, ra = 1.0, rp = 1.0, sign = 1.0;
        int n = 0;
        snprintf(p, sizeof p, "/driveline/constraints/%d", i);
        if (tvsim__jv_object(jv, r, p, keys) || tvsim__jv_enum(jv, r, p, "type", types, &type))
            return -1;
        snprintf(q, sizeof q, "%s/type", p);
        if (type < 0)
            return tvsim__jv_fail(jv, q,
                                  "is required: one of ratio, bevel, willis, superposition, "
                                  "gear_on_carrier");
        /* Each type takes only its own fields. */
        static const char *const used[5][7] = {
            {"type", "a", "b", "ratio", NULL},
            {"type", "left", "right", "case", NULL},
            {"type", "sun", "ring", "carrier", "k", NULL},
            {"type", "motor", "left", "right", "ratio", NULL},
            {"type", "gear", "carrier", "planet", "gear_radius", "planet_radius", "sign"}};
        for (const cJSON *f = r->child; f; f = f->next) {
            int ok = 0;
            for (int w = 0; w < 7 && used[type][w]; w++)
                ok |= strcmp(f->string, used[type][w]) == 0;
            if (!ok) {
                tvsim__jv_join(q, sizeof q, p, f->string);
                return tvsim__jv_fail(jv, q, "is not used by a '%s' constraint", types[type]);
            }
        }
        switch (type) {
        case 0: /* w_a - u w_b = 0 */
            if (link_ref(jv, r, p, "a", dl, 0, &l[0]) || link_ref(jv, r, p, "b", dl, 0, &l[1]) ||
                tvsim__jv_number(jv, r, p, "ratio", &u, -1e3, 1e3, 0))
                return -1;
            n = 2, c[0] = 1.0, c[1] = -u;
            break;
        case 1: /* w_L + w_R - 2 w_H = 0 */
            if (link_ref(jv, r, p, "left", dl, 0, &l[0]) ||
                link_ref(jv, r, p, "right", dl, 0, &l[1]) ||
                link_ref(jv, r, p, "case", dl, 0, &l[2]))
                return -1;
            n = 3, c[0] = 1.0, c[1] = 1.0, c[2] = -2.0;
            break;
        case 2: /* w_s + k w_r - (1 + k) w_c = 0 */
            if (link_ref(jv, r, p, "sun", dl, 0, &l[0]) ||
                link_ref(jv, r, p, "ring", dl, 0, &l[1]) ||
                link_ref(jv, r, p, "carrier", dl, 0, &l[2]) ||
                tvsim__jv_number(jv, r, p, "k", &k, 0, 1e3, TVSIM__JV_GT))
                return -1;
            n = 3, c[0] = 1.0, c[1] = k, c[2] = -(1.0 + k);
            break;
        case 3: /* w_M - (G/2)(w_L - w_R) = 0 */
            if (link_ref(jv, r, p, "motor", dl, 0, &l[0]) ||
                link_ref(jv, r, p, "left", dl, 0, &l[1]) ||
                link_ref(jv, r, p, "right", dl, 0, &l[2]) ||
                tvsim__jv_number(jv, r, p, "ratio", &u, 0, 1e3, TVSIM__JV_GT))
                return -1;
            n = 3, c[0] = 1.0, c[1] = -u / 2.0, c[2] = u / 2.0;
            break;
        case 4: /* r_a (w_a - w_c) + sign r_p w_p = 0 */
            if (link_ref(jv, r, p, "gear", dl, 0, &l[0]) ||
                link_ref(jv, r, p, "carrier", dl, 0, &l[1]) ||
                link_ref(jv, r, p, "planet", dl, 0, &l[2]) ||
                tvsim__jv_number(jv, r, p, "gear_radius", &ra, 0, 10, TVSIM__JV_GT) ||
                tvsim__jv_number(jv, r, p, "planet_radius", &rp, 0, 10, TVSIM__JV_GT) ||
                tvsim__jv_number(jv, r, p, "sign", &sign, -1, 1, TVSIM__JV_INT))
                return -1;
            if (sign == 0) {
                snprintf(q, sizeof q, "%s/sign", p);
                return tvsim__jv_fail(jv, q, "must be -1 or 1, got 0");
            }
            n = 3, c[0] = ra, c[1] = -ra, c[2] = sign * rp;
            break;
        }
        for (int a = 0; a < n; a++)
            for (int b = a + 1; b < n; b++)
                if (l[a] == l[b]) return tvsim__jv_fail(jv, p, "names the same link twice");
        snprintf(q, sizeof q, "%s%d", types[type], i);
        if (tvsim__dl_add_row(dl, q, n, l, c) < 0)
            return tvsim__jv_fail(jv, p, "too many constraints (at most %d)", TVSIM__MAX_ROWS);
        dl->rows[dl->n_rows - 1].force_row = type == 4;
    }
    const cJSON *els = cJSON_GetObjectItemCaseSensitive(d, "elements");
    if (els && !cJSON_IsArray(els))
        return tvsim__jv_fail(jv, "/driveline/elements", "must be an array of elements");
    i = 0;
    for (const cJSON *e = els ? els->child : NULL; e; e = e->next, i++) {
        static const char *const types[] = {"torque", "friction", "motor", NULL};
        static const char *const keys[] = {"type",       "name",      "link",      "a",    "b",
                                           "c_a",        "c_b",       "signal",    "gain", "ratio",
                                           "max_torque", "max_speed", "max_power", NULL};
        int type = -1;
        char name[TVSIM__NAME_MAX] = "", sig[TVSIM__NAME_MAX] = "";
        snprintf(p, sizeof p, "/driveline/elements/%d", i);
        if (tvsim__jv_object(jv, e, p, keys) || tvsim__jv_enum(jv, e, p, "type", types, &type) ||
            tvsim__jv_string(jv, e, p, "name", name, sizeof name) ||
            tvsim__jv_string(jv, e, p, "signal", sig, sizeof sig))
            return -1;
        if (type < 0) {
            snprintf(q, sizeof q, "%s/type", p);
            return tvsim__jv_fail(jv, q, "is required: one of torque, friction, motor");
        }
        static const char *const used[3][10] = {
            {"type", "name", "link", "signal", "gain", NULL},
            {"type", "name", "a", "b", "c_a", "c_b", "signal", "gain", NULL},
            {"type", "name", "link", "signal", "gain", "ratio", "max_torque", "max_speed",
             "max_power", NULL}};
        for (const cJSON *f = e->child; f; f = f->next) {
            int ok = 0;
            for (int w = 0; w < 10 && used[type][w]; w++)
                ok |= strcmp(f->string, used[type][w]) == 0;
            if (!ok) {
                tvsim__jv_join(q, sizeof q, p, f->string);
                return tvsim__jv_fail(jv, q, "is not used by a '%s' element", types[type]);
            }
        }
        if (!name[0]) snprintf(name, sizeof name, "%s%d", types[type], i);
        tvsim__element_def *el = tvsim__dl_add_element(dl, name,
                                                       type == 0   ? TVSIM__ELEM_TORQUE
                                                       : type == 1 ? TVSIM__ELEM_FRICTION
                                                                   : TVSIM__ELEM_MOTOR);
        if (!el)
            return tvsim__jv_fail(jv, p, "too many elements (at most %d)", TVSIM__MAX_ELEMENTS);
        if (type == 1) {
            if (link_ref(jv, e, p, "a", dl, 0, &el->link_a) ||
                link_ref(jv, e, p, "b", dl, 1, &el->link_b))
                return -1;
            tvsim__jv_number(jv, e, p, "c_a", &el->c_a, -1e3, 1e3, 0);
            tvsim__jv_number(jv, e, p, "c_b", &el->c_b, -1e3, 1e3, 0);
        } else if (link_ref(jv, e, p, "link", dl, 0, &el->link_a)) {
            return -1;
        }
        el->max_torque = 1e4, el->max_speed = 1e4, el->max_power = 1e6;
        tvsim__jv_number(jv, e, p, "gain", &el->gain, -1e4, 1e4, 0);
        tvsim__jv_number(jv, e, p, "ratio", &el->ratio, 0, 1e3, TVSIM__JV_GT);
        tvsim__jv_number(jv, e, p, "max_torque", &el->max_torque, 0, 1e5, TVSIM__JV_GT);
        tvsim__jv_number(jv, e, p, "max_speed", &el->max_speed, 0, 1e5, TVSIM__JV_GT);
        tvsim__jv_number(jv, e, p, "max_power", &el->max_power, 0, 1e7, TVSIM__JV_GT);
        if (jv->failed) return -1;
        snprintf(q, sizeof q, "%s/signal", p);
        if (!sig[0])
            return tvsim__jv_fail(jv, q, "is required: the input that commands this element");
        el->signal = tvsim__scenario_signal_index(sc, sig);
        if (el->signal < 0) return tvsim__jv_fail(jv, q, "no input named \"%s\"", sig);
    }
    return 0;
}

/* An input by name: the existing one, or a new one with this unit and range. */
static void vehicle_case_default(const tvsim_scenario *sc, tvsim__mechanism_params *p)
{
    if (sc->mode == TVSIM__MODE_VEHICLE) p->case_inertia = 0.1;
}

static int parse_axle(tvsim__jv *jv, const cJSON *o, const char *path, tvsim_scenario *sc, int a)
{
    const char *keys[8];
    char p[256];
    int mech = (int)TVSIM__MECH_OPEN;
    tvsim__params_keys(&tvsim__section_axle, -1, keys, 8);
    if (tvsim__jv_object(jv, o, path, keys) ||
        tvsim__jv_enum(jv, o, path, "mechanism", tvsim__mechanism_names, &mech))
        return -1;
    if (mech == TVSIM__MECH_CUSTOM || mech == TVSIM__MECH_IN_WHEEL) {
        tvsim__jv_join(p, sizeof p, path, "mechanism");
        return tvsim__jv_fail(jv, p,
                              "\"%s\" describes the whole driveline: use "
                              "/driveline/mechanism instead",
                              tvsim__mechanism_names[mech]);
    }
    sc->axle_mech[a] = (tvsim__mechanism)mech;
    tvsim__mechanism_defaults(sc->axle_mech[a], &sc->axle_params[a]);
    vehicle_case_default(sc, &sc->axle_params[a]);
    const cJSON *params = cJSON_GetObjectItemCaseSensitive(o, "params");
    tvsim__jv_join(p, sizeof p, path, "params");
    if (params) return parse_mechanism_params(jv, params, p, sc->axle_mech[a], &sc->axle_params[a]);
    return 0;
}

static int parse_driveline(tvsim__jv *jv, const cJSON *d, tvsim_scenario *sc, const cJSON **custom)
{
    const char *keys[16];
    const char *path = "/driveline";
    int mech = (int)sc->mechanism, axle = (int)sc->driven_axle;
    tvsim__params_keys(&tvsim__section_driveline, -1, keys, 16);
    if (tvsim__jv_object(jv, d, path, keys)) return -1;
    const cJSON *front = cJSON_GetObjectItemCaseSensitive(d, "front");
    const cJSON *rear = cJSON_GetObjectItemCaseSensitive(d, "rear");
    const cJSON *centre = cJSON_GetObjectItemCaseSensitive(d, "centre");
    if (front || rear) {
        /* Per-axle form: a mechanism on each axle, a centre unit between them. */
        static const char *const single[] = {"mechanism",   "axle",     "params", "links",
                                             "constraints", "elements", "input"};
        for (size_t i = 0; i < sizeof single / sizeof single[0]; i++)
            if (cJSON_GetObjectItemCaseSensitive(d, single[i])) {
                char p[256];
                tvsim__jv_join(p, sizeof p, path, single[i]);
                return tvsim__jv_fail(jv, p,
                                      "cannot be combined with /driveline/front or "
                                      "/driveline/rear; give each axle its mechanism");
            }
        if (sc->mode == TVSIM__MODE_RIG)
            return tvsim__jv_fail(jv, front ? "/driveline/front" : "/driveline/rear",
                                  "is not used in rig mode: a rig has one axle");
        sc->two_axle = 1;
        sc->axle_mech[0] = sc->axle_mech[1] = TVSIM__MECH_NONE;
        if ((front && parse_axle(jv, front, "/driveline/front", sc, 0)) ||
            (rear && parse_axle(jv, rear, "/driveline/rear", sc, 1)))
            return -1;
        int both = sc->axle_mech[0] != TVSIM__MECH_NONE && sc->axle_mech[1] != TVSIM__MECH_NONE;
        sc->centre_front_share = sc->vehicle.front_weight_fraction;
        if (centre) {
            if (!both)
                return tvsim__jv_fail(jv, "/driveline/centre",
                                      "needs both /driveline/front and /driveline/rear driven");
            if (tvsim__params_read(jv, centre, "/driveline/centre", &tvsim__section_centre, -1, sc,
                                   NULL))
                return -1;
        }
        if (both && sc->centre_type == TVSIM__CENTRE_COUPLING &&
            tvsim__scenario_add_input(sc, "coupling", "N*m", 0, 1e4) < 0)
            return tvsim__jv_fail(jv, "/driveline", "too many inputs");
        return 0;
    }
    if (centre)
        return tvsim__jv_fail(jv, "/driveline/centre",
                              "needs /driveline/front and /driveline/rear");
    const tvsim__param *mech_row = tvsim__param_find(&tvsim__section_driveline, "mechanism");
    const tvsim__param *axle_row = tvsim__param_find(&tvsim__section_driveline, "axle");
    if (tvsim__jv_enum(jv, d, path, "mechanism", mech_row->choices, &mech) ||
        tvsim__jv_enum(jv, d, path, "axle", axle_row->choices, &axle))
        return -1;
    sc->mechanism = (tvsim__mechanism)mech;
    sc->driven_axle = (tvsim__axle)axle;
    tvsim__mechanism_defaults(sc->mechanism, &sc->mech);
    vehicle_case_default(sc, &sc->mech);
    if (cJSON_GetObjectItemCaseSensitive(d, "axle") &&
        (sc->mode == TVSIM__MODE_RIG || sc->mechanism == TVSIM__MECH_CUSTOM ||
         sc->mechanism == TVSIM__MECH_IN_WHEEL))
        return tvsim__jv_fail(jv, "/driveline/axle", "is not used %s",
                              sc->mode == TVSIM__MODE_RIG ? "in rig mode (a rig has one axle)"
                              : sc->mechanism == TVSIM__MECH_CUSTOM
                                  ? "by a custom mechanism (it names its own wheel links)"
                                  : "by in-wheel motors (they drive all four wheels)");
    if (sc->mechanism != TVSIM__MECH_CUSTOM) {
        static const char *const custom_only[] = {"links", "constraints", "elements", "input"};
        for (size_t i = 0; i < 4; i++)
            if (cJSON_GetObjectItemCaseSensitive(d, custom_only[i])) {
                char p[256];
                tvsim__jv_join(p, sizeof p, path, custom_only[i]);
                return tvsim__jv_fail(jv, p, "is only allowed with \"mechanism\": \"custom\"");
            }
    } else {
        *custom = d;
    }
    const cJSON *params = cJSON_GetObjectItemCaseSensitive(d, "params");
    if (params)
        return parse_mechanism_params(jv, params, "/driveline/params", sc->mechanism, &sc->mech);
    return 0;
}

/* Fields that parse but that this mode or mechanism would ignore are errors. */
/* The controller's live parameters as inputs (docs/scenario.md "Controller"),
 * each with its row's unit and range and the parsed value as its default. */
static int register_controller_inputs(tvsim__jv *jv, tvsim_scenario *sc)
{
    const tvsim__controller_def *c = &sc->controller;
    /* TVSIM__CTRL_* order; the rows name the inputs. */
    static const char *const keys[TVSIM__CTRL_INPUTS] = {
        "enabled", "yaw_gain", "kp", "ki", "beta_kp", "beta_ki", "feedforward", "target"};
    double values[TVSIM__CTRL_INPUTS] = {c->enabled,     c->yaw_gain,      c->kp,
                                         c->ki,          c->beta_kp,       c->beta_ki,
                                         c->feedforward, sc->initial_speed};
    for (int i = 0; i < TVSIM__CTRL_INPUTS; i++) {
        const tvsim__section *s =
            i == TVSIM__CTRL_SPEED_TARGET ? &tvsim__section_speed : &tvsim__section_controller;
        const tvsim__param *row = tvsim__param_find(s, keys[i]);
        sc->ctrl_signals[i] = tvsim__scenario_add_input_default(sc, row->input, row->unit, row->min,
                                                                row->max, values[i]);
        if (sc->ctrl_signals[i] < 0)
            return tvsim__jv_fail(jv, "/controller", "too many inputs (at most %d)",
                                  TVSIM__MAX_SIGNALS);
    }
    return 0;
}

/* The "controller" object (docs/scenario.md): yaw-rate or sideslip PI with an
 * optional feed-forward, an optional speed PI, continuous or ECU-sampled. Its
 * gains become live inputs. */
static int parse_controller(tvsim__jv *jv, const cJSON *o, tvsim_scenario *sc)
{
    const char *path = "/controller";
    tvsim__controller_def *c = &sc->controller;
    if (sc->mode != TVSIM__MODE_VEHICLE || sc->body != TVSIM__BODY_TWO_TRACK)
        return tvsim__jv_fail(jv, path, "needs the two-track vehicle model");
    if (tvsim__params_read(jv, o, path, &tvsim__section_controller, -1, c, NULL)) return -1;
    const cJSON *sp = cJSON_GetObjectItemCaseSensitive(o, "speed");
    if (sp) {
        c->speed_control = 1;
        if (tvsim__params_read(jv, sp, "/controller/speed", &tvsim__section_speed, -1, c, NULL))
            return -1;
    }
    if (register_controller_inputs(jv, sc)) return -1;
    /* The speed target may be a table: /controller/speed/target. */
    if (sp) {
        tvsim__signal_def *st = &sc->signals[sc->ctrl_signals[TVSIM__CTRL_SPEED_TARGET]];
        if (tvsim__jv_table(jv, sp, "/controller/speed", "target", &st->table, st->min, st->max))
            return -1;
    }
    return 0;
}

/* /driver/manoeuvre: one of the standard manoeuvres with its parameters as
 * the standard defines them (docs/kpi.md). Zero amplitude means "from the
 * lateral acceleration" (step) or "from the steer at 0.3 g" (sine with dwell),
 * worked out on the linear single-track model at set-up. */
static int parse_manoeuvre(tvsim__jv *jv, const cJSON *o, tvsim_scenario *sc)
{
    const char *path = "/driver/manoeuvre";
    tvsim__manoeuvre_def *m = &sc->manoeuvre;
    const tvsim__param *type_row = tvsim__param_find(&tvsim__section_manoeuvre, "type");
    int type = 0;
    char q[256];
    if (!cJSON_IsObject(o)) {
        const char *none[] = {NULL};
        return tvsim__jv_object(jv, o, path, none);
    }
    if (tvsim__jv_enum(jv, o, path, "type", type_row->choices, &type)) return -1;
    if (!cJSON_GetObjectItemCaseSensitive(o, "type")) {
        snprintf(q, sizeof q, "%s/type", path);
        return tvsim__jv_fail(jv, q,
                              "is required: one of step_steer, sine_with_dwell, "
                              "double_lane_change, steady_state_circular, "
                              "split_mu_acceleration");
    }
    /* Defaults by the standards (the rows): ISO 7401 and FMVSS 126 at 80 km/h,
     * ISO 7401 a_y 4 m/s^2, FMVSS 0.7 Hz with a 500 ms dwell. */
    tvsim__params_defaults(&tvsim__section_manoeuvre, type, m);
    m->type = (tvsim__manoeuvre_type)type;
    m->vehicle_width = sc->vehicle.track_front + 0.25;
    if (tvsim__params_read(jv, o, path, &tvsim__section_manoeuvre, type, m, NULL)) return -1;
    m->direction = m->side ? -1.0 : 1.0;
    sc->initial_speed = m->speed;
    if (type == TVSIM__MANOEUVRE_DLC) sc->initial_x = -m->approach;
    if (type == TVSIM__MANOEUVRE_SPLIT_MU) {
        sc->road_mu[0] = sc->road_mu[2] = m->mu_left;
        sc->road_mu[1] = sc->road_mu[3] = m->mu_right;
    }
    /* The driver holds the speed with the speed PI (defaults unless given). */
    if (type != TVSIM__MANOEUVRE_SPLIT_MU) sc->controller.speed_control = 1;
    return 0;
}

static int parse_signal_tables(tvsim__jv *jv, const cJSON *o, const char *path,
                               const char *const *keys, const int *signals, tvsim_scenario *sc)
{
    for (int i = 0; keys[i] && !jv->failed; i++) {
        if (signals[i] < 0) continue;
        tvsim__signal_def *s = &sc->signals[signals[i]];
        tvsim__jv_table(jv, o, path, keys[i], &s->table, s->min, s->max);
    }
    return jv->failed ? -1 : 0;
}

int tvsim__scenario_parse_document(tvsim__jv *jv, const cJSON *root, tvsim_scenario *sc,
                                   const cJSON **custom_out)
{
    *custom_out = NULL;
    if (tvsim__params_read(jv, root, "", &tvsim__section_root, -1, sc, NULL)) return -1;
    if (sc->mode == TVSIM__MODE_RIG) {
        if (cJSON_GetObjectItemCaseSensitive(root, "model") && sc->body != TVSIM__BODY_TWO_TRACK)
            return tvsim__jv_fail(jv, "/model", "must be \"two_track\" or absent in rig mode");
        tvsim__mechanism_defaults(sc->mechanism, &sc->mech);
    }
    const cJSON *o;
    if ((o = cJSON_GetObjectItemCaseSensitive(root, "output")) &&
        tvsim__params_read(jv, o, "/output", &tvsim__section_output, -1, sc, NULL))
        return -1;
    if ((o = cJSON_GetObjectItemCaseSensitive(root, "solver")) &&
        tvsim__params_read(jv, o, "/solver", &tvsim__section_solver, -1, &sc->solver, NULL))
        return -1;
    if ((o = cJSON_GetObjectItemCaseSensitive(root, "vehicle"))) {
        if (sc->mode == TVSIM__MODE_RIG)
            return tvsim__jv_fail(jv, "/vehicle", "is not used in rig mode; remove it");
        if (parse_vehicle(jv, o, sc->source_dir, &sc->vehicle)) return -1;
    }
    if ((o = cJSON_GetObjectItemCaseSensitive(root, "road"))) {
        const char *k[4];
        tvsim__params_keys(&tvsim__section_road, -1, k, 4);
        if (sc->mode == TVSIM__MODE_RIG)
            return tvsim__jv_fail(jv, "/road", "is not used in rig mode; remove it");
        if (tvsim__jv_object(jv, o, "/road", k)) return -1;
        const cJSON *mu = cJSON_GetObjectItemCaseSensitive(o, "mu");
        if (cJSON_IsArray(mu)) {
            if (cJSON_GetArraySize(mu) != 4)
                return tvsim__jv_fail(jv, "/road/mu",
                                      "must be a number or [fl, fr, rl, rr], got an array of %d",
                                      cJSON_GetArraySize(mu));
            int i = 0;
            for (const cJSON *m = mu->child; m; m = m->next, i++) {
                char p[32];
                snprintf(p, sizeof p, "/road/mu/%d", i);
                if (tvsim__jv_value(jv, m, p, &sc->road_mu[i], 0, 3, 0)) return -1;
            }
        } else if (mu) {
            double m = 1.0;
            if (tvsim__jv_number(jv, o, "/road", "mu", &m, 0, 3, 0)) return -1;
            for (int i = 0; i < 4; i++)
                sc->road_mu[i] = m;
        }
    }
    const cJSON *custom = NULL;
    if ((o = cJSON_GetObjectItemCaseSensitive(root, "driveline")) &&
        parse_driveline(jv, o, sc, &custom))
        return -1;
    if (!o && sc->mode == TVSIM__MODE_VEHICLE && strcmp(sc->vehicle.preset, "awd_1700") == 0) {
        /* [A] §5's car by default: AWD, AYC on the rear axle behind a 50:50 centre
         * differential (the project's reading, physics.md §2.4). */
        sc->two_axle = 1;
        sc->axle_mech[0] = TVSIM__MECH_OPEN;
        sc->axle_mech[1] = TVSIM__MECH_AYC;
        for (int a = 0; a < 2; a++) {
            tvsim__mechanism_defaults(sc->axle_mech[a], &sc->axle_params[a]);
            vehicle_case_default(sc, &sc->axle_params[a]);
        }
        sc->centre_type = TVSIM__CENTRE_DIFFERENTIAL;
        sc->centre_front_share = 0.5;
    }
    if (tvsim__scenario_axle_inputs(jv, sc)) return -1;
    if ((o = cJSON_GetObjectItemCaseSensitive(root, "driver"))) {
        if (sc->mode == TVSIM__MODE_RIG)
            return tvsim__jv_fail(jv, "/driver", "is not used in rig mode; use \"rig\"");
        if (tvsim__params_read(jv, o, "/driver", &tvsim__section_driver, -1, sc, sc)) return -1;
        const cJSON *man = cJSON_GetObjectItemCaseSensitive(o, "manoeuvre");
        if (man) {
            if (cJSON_GetObjectItemCaseSensitive(o, "steer"))
                return tvsim__jv_fail(jv, "/driver/steer",
                                      "cannot be combined with /driver/manoeuvre: the manoeuvre's "
                                      "driver steers");
            if (cJSON_GetObjectItemCaseSensitive(o, "initial_speed"))
                return tvsim__jv_fail(jv, "/driver/initial_speed",
                                      "is set by /driver/manoeuvre/speed");
            if (parse_manoeuvre(jv, man, sc)) return -1;
        }
    }
    if (sc->manoeuvre.type != TVSIM__MANOEUVRE_NONE && sc->body == TVSIM__BODY_SINGLE_TRACK &&
        sc->manoeuvre.type != TVSIM__MANOEUVRE_STEP && sc->manoeuvre.type != TVSIM__MANOEUVRE_SWD &&
        sc->manoeuvre.type != TVSIM__MANOEUVRE_CIRCLE) {
        return tvsim__jv_fail(jv, "/driver/manoeuvre/type",
                              "needs the two-track model (the single-track model has one speed)");
    }
    if ((o = cJSON_GetObjectItemCaseSensitive(root, "rig"))) {
        if (sc->mode != TVSIM__MODE_RIG)
            return tvsim__jv_fail(jv, "/rig", "is only used with \"mode\": \"rig\"");
        if (tvsim__params_read(jv, o, "/rig", &tvsim__section_rig, -1, sc, sc)) return -1;
    }
    if ((o = cJSON_GetObjectItemCaseSensitive(root, "controller")) && parse_controller(jv, o, sc))
        return -1;
    if (sc->body == TVSIM__BODY_SINGLE_TRACK)
        sc->controller.speed_control = 0; /* the linear model runs at one speed */
    if (sc->controller.speed_control && sc->ctrl_signals[0] < 0 &&
        register_controller_inputs(jv, sc))
        return -1;
    if ((o = cJSON_GetObjectItemCaseSensitive(root, "actuators"))) {
        /* The built-in actuator inputs (the rows) and those the mechanisms added. */
        const char *k[TVSIM__MAX_SIGNALS + 1];
        int sig[TVSIM__MAX_SIGNALS], n = 0;
        for (int i = 0; i < tvsim__section_actuators.n_rows; i++) {
            sig[n] = (int)tvsim__section_actuators.rows[i].offset;
            k[n++] = tvsim__section_actuators.rows[i].key;
        }
        for (int i = TVSIM__SIG_BUILTIN_COUNT; i < sc->n_signals; i++)
            sig[n] = i, k[n] = sc->signals[i].name, n++;
        k[n] = NULL;
        if (tvsim__jv_object(jv, o, "/actuators", k) ||
            parse_signal_tables(jv, o, "/actuators", k, sig, sc))
            return -1;
    }
    *custom_out = custom;
    return 0;
}
