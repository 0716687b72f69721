/* The scenario document (docs/scenario.md): parsing, validation, defaults,
 * and assembly of the driveline network it describes. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <cjson/cJSON.h>

#include "jsonv.h"

/* The inputs every scenario has, in TVSIM__SIG_* order: name, unit, default,
 * allowed range (for tables and live changes). */
static const struct {
    const char *name, *unit;
    double value, min, max;
} builtin_signals[TVSIM__SIG_BUILTIN_COUNT] = {
    {"steer", "rad", 0.0, -1.0, 1.0},
    {"drive_torque", "N*m", 0.0, -1e5, 1e5},
    {"throttle", "1", 0.0, 0.0, 1.0},
    {"brake", "N*m", 0.0, 0.0, 1e5},
    {"mu", "1", 1.0, 0.0, 2.0},
    {"tv_brake", "N*m", 0.0, 0.0, 1e4},
    {"k_f", "1", 0.5, 0.0, 1.0},
    {"k_fl", "1", 0.5, 0.0, 1.0},
    {"k_rl", "1", 0.5, 0.0, 1.0},
    {"yaw_moment", "N*m", 0.0, -1e5, 1e5},
    {"load_left", "N*m", 0.0, -1e5, 1e5},
    {"load_right", "N*m", 0.0, -1e5, 1e5},
    {"input_torque", "N*m", 0.0, -1e5, 1e5},
};

void tvsim__scenario_defaults(tvsim_scenario *sc)
{
    memset(sc, 0, sizeof *sc);
    snprintf(sc->name, sizeof sc->name, "unnamed");
    sc->mode = TVSIM__MODE_VEHICLE;
    sc->body = TVSIM__BODY_TWO_TRACK;
    sc->duration = 10.0;
    sc->sample_rate = 100.0;
    sc->solver.rtol = 1e-5;
    sc->solver.atol = 1e-6;
    sc->solver.max_step = 0.0;
    sc->solver.max_steps = 100000;
    tvsim__vehicle_preset("generic_sedan", &sc->vehicle);
    for (int i = 0; i < 4; i++)
        sc->road_mu[i] = 1.0;
    sc->initial_speed = 20.0;
    sc->rig_wheel_inertia[0] = sc->rig_wheel_inertia[1] = 0.1; /* [C] Table 2 I1 = I2 */
    sc->mechanism = TVSIM__MECH_OPEN;
    sc->driven_axle = TVSIM__AXLE_REAR;
    tvsim__mechanism_defaults(sc->mechanism, &sc->mech);
    sc->n_signals = TVSIM__SIG_BUILTIN_COUNT;
    /* Controller defaults: typical for a 1 to 2 t car (docs/scenario.md). */
    sc->controller.mode = TVSIM__CTRL_OFF;
    sc->controller.yaw_gain = 1.0;
    sc->controller.kp = 8000.0;
    sc->controller.ki = 40000.0;
    sc->controller.beta_kp = 60000.0;
    sc->controller.beta_ki = 300000.0;
    sc->controller.mz_max = 6000.0;
    sc->controller.reference_tau = 0.05;
    sc->controller.speed_kp = 200.0;
    sc->controller.speed_ki = 50.0;
    for (int i = 0; i < TVSIM__CTRL_INPUTS; i++)
        sc->ctrl_signals[i] = -1;
    for (int a = 0; a < 2; a++)
        for (int k = 0; k < 4; k++)
            sc->axle_signals[a][k] = -1;
    for (int i = 0; i < TVSIM__SIG_BUILTIN_COUNT; i++) {
        tvsim__signal_def *s = &sc->signals[i];
        snprintf(s->name, sizeof s->name, "%s", builtin_signals[i].name);
        s->unit = builtin_signals[i].unit;
        s->min = builtin_signals[i].min;
        s->max = builtin_signals[i].max;
    }
}

void tvsim__scenario_release(tvsim_scenario *sc)
{
    for (int i = 0; i < sc->n_signals; i++)
        tvsim__table_free(&sc->signals[i].table);
}

int tvsim__scenario_copy(tvsim_scenario *dst, const tvsim_scenario *src)
{
    *dst = *src;
    for (int i = 0; i < src->n_signals; i++)
        dst->signals[i].table.n = 0, dst->signals[i].table.t = dst->signals[i].table.v = NULL;
    for (int i = 0; i < src->n_signals; i++)
        if (tvsim__table_copy(&dst->signals[i].table, &src->signals[i].table) != TVSIM_OK) {
            tvsim__scenario_release(dst);
            return TVSIM_ENOMEM;
        }
    return TVSIM_OK;
}

/* ------------------------------------------------------------------------- */

static const char *const tire_keys[] = {"model",
                                        "cornering_stiffness",
                                        "longitudinal_stiffness",
                                        "mu",
                                        "shape_lat",
                                        "curvature_lat",
                                        "shape_long",
                                        "curvature_long",
                                        "relaxation_lat",
                                        "relaxation_long",
                                        "radius",
                                        "rolling_resistance",
                                        NULL};

static int parse_tire(tvsim__jv *jv, const cJSON *o, const char *path, tvsim_tire_params *t)
{
    static const char *const models[] = {"magic_formula", "linear", NULL};
    int model = (int)t->model;
    if (tvsim__jv_object(jv, o, path, tire_keys) ||
        tvsim__jv_enum(jv, o, path, "model", models, &model))
        return -1;
    t->model = (tvsim_tire_model)model;
    tvsim__jv_number(jv, o, path, "cornering_stiffness", &t->cornering_stiffness, 0, 100,
                     TVSIM__JV_GT);
    tvsim__jv_number(jv, o, path, "longitudinal_stiffness", &t->longitudinal_stiffness, 0, 200,
                     TVSIM__JV_GT);
    tvsim__jv_number(jv, o, path, "mu", &t->mu, 0, 3, TVSIM__JV_GT);
    tvsim__jv_number(jv, o, path, "shape_lat", &t->shape_lat, 1, 2, TVSIM__JV_GT);
    tvsim__jv_number(jv, o, path, "curvature_lat", &t->curvature_lat, -10, 0.99, 0);
    tvsim__jv_number(jv, o, path, "shape_long", &t->shape_long, 1, 2, TVSIM__JV_GT);
    tvsim__jv_number(jv, o, path, "curvature_long", &t->curvature_long, -10, 0.99, 0);
    tvsim__jv_number(jv, o, path, "relaxation_lat", &t->relaxation_lat, 0, 5, 0);
    tvsim__jv_number(jv, o, path, "relaxation_long", &t->relaxation_long, 0, 5, 0);
    tvsim__jv_number(jv, o, path, "radius", &t->radius, 0.05, 2, 0);
    tvsim__jv_number(jv, o, path, "rolling_resistance", &t->rolling_resistance, 0, 0.1, 0);
    return jv->failed ? -1 : 0;
}

static const char *const motor_keys[] = {"max_torque",    "max_speed",      "max_power",
                                         "rotor_inertia", "gear_ratio",     "loss_model",
                                         "pmsm",          "efficiency_map", NULL};

static int parse_losses(tvsim__jv *jv, const cJSON *o, const char *path, tvsim__motor_def *m)
{
    static const char *const models[] = {"none", "pmsm", "map", NULL};
    char p[256], q[300];
    if (tvsim__jv_enum(jv, o, path, "loss_model", models, &m->loss_model)) return -1;
    const cJSON *pm = cJSON_GetObjectItemCaseSensitive(o, "pmsm");
    if (pm) {
        static const char *const k[] = {
            "pole_pairs",      "flux",          "resistance", "inductance_q",
            "iron_resistance", "inverter_drop", NULL};
        tvsim__jv_join(p, sizeof p, path, "pmsm");
        if (tvsim__jv_object(jv, pm, p, k) ||
            tvsim__jv_number(jv, pm, p, "pole_pairs", &m->pmsm.pole_pairs, 1, 50, TVSIM__JV_INT) ||
            tvsim__jv_number(jv, pm, p, "flux", &m->pmsm.flux, 0, 10, TVSIM__JV_GT) ||
            tvsim__jv_number(jv, pm, p, "resistance", &m->pmsm.resistance, 0, 10, 0) ||
            tvsim__jv_number(jv, pm, p, "inductance_q", &m->pmsm.inductance_q, 0, 1, 0) ||
            tvsim__jv_number(jv, pm, p, "iron_resistance", &m->pmsm.iron_resistance, 0, 1e6,
                             TVSIM__JV_GT) ||
            tvsim__jv_number(jv, pm, p, "inverter_drop", &m->pmsm.inverter_drop, 0, 100, 0))
            return -1;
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

static int parse_motor(tvsim__jv *jv, const cJSON *o, const char *path, tvsim__motor_def *m)
{
    if (tvsim__jv_object(jv, o, path, motor_keys)) return -1;
    tvsim__jv_number(jv, o, path, "max_torque", &m->max_torque, 0, 1e5, TVSIM__JV_GT);
    tvsim__jv_number(jv, o, path, "max_speed", &m->max_speed, 0, 1e5, TVSIM__JV_GT);
    tvsim__jv_number(jv, o, path, "max_power", &m->max_power, 0, 1e7, TVSIM__JV_GT);
    tvsim__jv_number(jv, o, path, "rotor_inertia", &m->rotor_inertia, 0, 100, 0);
    tvsim__jv_number(jv, o, path, "gear_ratio", &m->gear_ratio, 0, 100, TVSIM__JV_GT);
    if (!jv->failed) parse_losses(jv, o, path, m);
    return jv->failed ? -1 : 0;
}

static const char *const vehicle_keys[] = {"preset",
                                           "mass",
                                           "yaw_inertia",
                                           "wheelbase",
                                           "front_weight_fraction",
                                           "cg_height",
                                           "track_front",
                                           "track_rear",
                                           "drag_area",
                                           "air_density",
                                           "wheel_inertia",
                                           "roll_stiffness_front",
                                           "load_transfer_tau",
                                           "ackermann",
                                           "max_steer",
                                           "max_brake_torque",
                                           "brake_front_share",
                                           "tire",
                                           "tire_front",
                                           "tire_rear",
                                           "motor",
                                           "control_motor",
                                           NULL};

static int parse_vehicle(tvsim__jv *jv, const cJSON *o, tvsim__vehicle_def *v)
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
    if (tvsim__jv_object(jv, o, path, vehicle_keys) ||
        tvsim__jv_string(jv, o, path, "preset", preset, sizeof preset))
        return -1;
    if (tvsim__vehicle_preset(preset, v) != 0) {
        tvsim__jv_join(p, sizeof p, path, "preset");
        return tvsim__jv_fail(jv, p,
                              "unknown vehicle preset \"%.40s\" (known: toyota_new_ev, "
                              "toyota_conventional, awd_1700, generic_sedan)",
                              preset);
    }
    tvsim__jv_number(jv, o, path, "mass", &v->mass, 0, 1e5, TVSIM__JV_GT);
    tvsim__jv_number(jv, o, path, "yaw_inertia", &v->yaw_inertia, 0, 1e6, TVSIM__JV_GT);
    tvsim__jv_number(jv, o, path, "wheelbase", &v->wheelbase, 0.5, 20, 0);
    tvsim__jv_number(jv, o, path, "front_weight_fraction", &v->front_weight_fraction, 0.05, 0.95,
                     0);
    tvsim__jv_number(jv, o, path, "cg_height", &v->cg_height, 0, 5, 0);
    tvsim__jv_number(jv, o, path, "track_front", &v->track_front, 0.3, 5, 0);
    tvsim__jv_number(jv, o, path, "track_rear", &v->track_rear, 0.3, 5, 0);
    tvsim__jv_number(jv, o, path, "drag_area", &v->drag_area, 0, 20, 0);
    tvsim__jv_number(jv, o, path, "air_density", &v->air_density, 0, 5, 0);
    tvsim__jv_number(jv, o, path, "wheel_inertia", &v->wheel_inertia, 0, 100, TVSIM__JV_GT);
    tvsim__jv_number(jv, o, path, "roll_stiffness_front", &v->roll_stiffness_front, 0, 1, 0);
    tvsim__jv_number(jv, o, path, "load_transfer_tau", &v->load_transfer_tau, 1e-4, 10, 0);
    tvsim__jv_bool(jv, o, path, "ackermann", &v->ackermann);
    tvsim__jv_number(jv, o, path, "max_steer", &v->max_steer, 0, 1.2, TVSIM__JV_GT);
    tvsim__jv_number(jv, o, path, "max_brake_torque", &v->max_brake_torque, 0, 1e5, 0);
    tvsim__jv_number(jv, o, path, "brake_front_share", &v->brake_front_share, 0, 1, 0);
    const cJSON *t = cJSON_GetObjectItemCaseSensitive(o, "tire");
    if (t && !jv->failed) {
        tvsim__jv_join(p, sizeof p, path, "tire");
        if (parse_tire(jv, t, p, &v->tire_front) == 0) parse_tire(jv, t, p, &v->tire_rear);
    }
    const char *axle_keys[2] = {"tire_front", "tire_rear"};
    tvsim_tire_params *axle[2] = {&v->tire_front, &v->tire_rear};
    for (int i = 0; i < 2 && !jv->failed; i++) {
        t = cJSON_GetObjectItemCaseSensitive(o, axle_keys[i]);
        if (t) {
            tvsim__jv_join(p, sizeof p, path, axle_keys[i]);
            parse_tire(jv, t, p, axle[i]);
        }
    }
    t = cJSON_GetObjectItemCaseSensitive(o, "motor");
    if (t && !jv->failed) {
        tvsim__jv_join(p, sizeof p, path, "motor");
        parse_motor(jv, t, p, &v->motor);
    }
    t = cJSON_GetObjectItemCaseSensitive(o, "control_motor");
    if (t && !jv->failed) {
        /* Only the losses: the limits are the mechanism's (control_max_*). */
        static const char *const k[] = {"loss_model", "pmsm", "efficiency_map", NULL};
        tvsim__jv_join(p, sizeof p, path, "control_motor");
        if (tvsim__jv_object(jv, t, p, k) == 0) parse_losses(jv, t, p, &v->control_motor);
    }
    return jv->failed ? -1 : 0;
}

/* ------------------------------------------------------------------------- */

static const char *const mechanism_names[] = {"open",   "locked",        "ntu",  "in_wheel",
                                              "custom", "none",          "ayc",  "magna",
                                              "zf",     "superposition", "elsd", NULL};

static int parse_mechanism_params(tvsim__jv *jv, const cJSON *o, const char *path,
                                  tvsim__mechanism mech, tvsim__mechanism_params *m)
{
    static const char *const common[] = {"case_inertia", "side_gear_inertia", "final_drive_ratio",
                                         NULL};
    static const char *const ntu[] = {"case_inertia",
                                      "side_gear_inertia",
                                      "final_drive_ratio",
                                      "pinion_inertia",
                                      "tv_gear_inertia",
                                      "r",
                                      "r3",
                                      "R3",
                                      "R4",
                                      "brake_model",
                                      "brake_side",
                                      "mesh_efficiency",
                                      NULL};
    static const char *const in_wheel[] = {"motor_ratio", NULL};
    static const char *const ayc[] = {
        "case_inertia", "side_gear_inertia", "final_drive_ratio", "u1",
        "u2",           "aux_inertia",       "mesh_efficiency",   NULL};
    static const char *const magna[] = {
        "case_inertia", "side_gear_inertia", "final_drive_ratio", "u_diff",
        "u_clutch",     "aux_inertia",       "mesh_efficiency",   NULL};
    static const char *const zf[] = {"case_inertia",
                                     "side_gear_inertia",
                                     "final_drive_ratio",
                                     "k",
                                     "aux_inertia",
                                     "mesh_efficiency",
                                     NULL};
    static const char *const sup[] = {"case_inertia",          "side_gear_inertia",
                                      "final_drive_ratio",     "ratio",
                                      "control_motor_inertia", "control_max_torque",
                                      "control_max_speed",     "control_max_power",
                                      "mesh_efficiency",       NULL};
    static const char *const none[] = {NULL};
    for (const cJSON *f = o->child; mech == TVSIM__MECH_CUSTOM && f; f = f->next)
        if (strcmp(f->string, "final_drive_ratio") != 0) {
            char q[256];
            tvsim__jv_join(q, sizeof q, path, f->string);
            return tvsim__jv_fail(jv, q,
                                  "is not used by a custom mechanism: give the links their "
                                  "inertia in /driveline/links");
        }
    static const char *const brake_models[] = {"prescribed", "friction", NULL};
    static const char *const sides[] = {"left", "right", NULL};
    const char *const *keys = mech == TVSIM__MECH_NTU             ? ntu
                              : mech == TVSIM__MECH_IN_WHEEL      ? in_wheel
                              : mech == TVSIM__MECH_AYC           ? ayc
                              : mech == TVSIM__MECH_MAGNA         ? magna
                              : mech == TVSIM__MECH_ZF            ? zf
                              : mech == TVSIM__MECH_SUPERPOSITION ? sup
                              : mech == TVSIM__MECH_NONE          ? none
                                                                  : common;
    if (tvsim__jv_object(jv, o, path, keys)) return -1;
    tvsim__jv_number(jv, o, path, "case_inertia", &m->case_inertia, 0, 1000, 0);
    tvsim__jv_number(jv, o, path, "side_gear_inertia", &m->side_gear_inertia, 0, 100, 0);
    tvsim__jv_number(jv, o, path, "final_drive_ratio", &m->final_drive_ratio, 0, 100, TVSIM__JV_GT);
    tvsim__jv_number(jv, o, path, "motor_ratio", &m->in_wheel_ratio, 0, 100, TVSIM__JV_GT);
    tvsim__jv_number(jv, o, path, "mesh_efficiency", &m->mesh_efficiency, 0.5, 1, 0);
    tvsim__jv_number(jv, o, path, "u1", &m->u1, 1, 3, TVSIM__JV_GT);
    tvsim__jv_number(jv, o, path, "u2", &m->u2, 1, 3, TVSIM__JV_GT);
    tvsim__jv_number(jv, o, path, "aux_inertia", &m->aux_inertia, 0, 10, TVSIM__JV_GT);
    tvsim__jv_number(jv, o, path, "u_diff", &m->u_diff, 0.2, 5, 0);
    tvsim__jv_number(jv, o, path, "u_clutch", &m->u_clutch, 0.2, 5, 0);
    tvsim__jv_number(jv, o, path, "k", &m->k, 0, 1, TVSIM__JV_GT);
    tvsim__jv_number(jv, o, path, "ratio", &m->superposition_ratio, 0, 100, TVSIM__JV_GT);
    tvsim__jv_number(jv, o, path, "control_motor_inertia", &m->control_motor_inertia, 0, 10,
                     TVSIM__JV_GT);
    tvsim__jv_number(jv, o, path, "control_max_torque", &m->control_max_torque, 0, 1e4,
                     TVSIM__JV_GT);
    tvsim__jv_number(jv, o, path, "control_max_speed", &m->control_max_speed, 0, 1e4, TVSIM__JV_GT);
    tvsim__jv_number(jv, o, path, "control_max_power", &m->control_max_power, 0, 1e6, TVSIM__JV_GT);
    if (mech == TVSIM__MECH_MAGNA && !jv->failed && !(m->u_clutch > m->u_diff)) {
        char q[300];
        tvsim__jv_join(q, sizeof q, path, "u_clutch");
        return tvsim__jv_fail(jv, q, "must exceed u_diff = %g (the clutch must overdrive), got %g",
                              m->u_diff, m->u_clutch);
    }
    if (mech == TVSIM__MECH_NTU) {
        int bm = (int)m->brake_model, side = m->brake_side;
        tvsim__jv_number(jv, o, path, "pinion_inertia", &m->pinion_inertia, 0, 100, 0);
        tvsim__jv_number(jv, o, path, "tv_gear_inertia", &m->tv_gear_inertia, 0, 100, 0);
        tvsim__jv_number(jv, o, path, "r", &m->r, 0, 1, TVSIM__JV_GT);
        tvsim__jv_number(jv, o, path, "r3", &m->r3, 0, 1, TVSIM__JV_GT);
        tvsim__jv_number(jv, o, path, "R3", &m->big_r3, 0, 1, TVSIM__JV_GT);
        tvsim__jv_number(jv, o, path, "R4", &m->big_r4, 0, 1, TVSIM__JV_GT);
        tvsim__jv_enum(jv, o, path, "brake_model", brake_models, &bm);
        tvsim__jv_enum(jv, o, path, "brake_side", sides, &side);
        m->brake_model = (tvsim__brake_model)bm;
        m->brake_side = side;
    }
    return jv->failed ? -1 : 0;
}

/* Signal index by name, or -1. */
static int signal_index(const tvsim_scenario *sc, const char *name)
{
    for (int i = 0; i < sc->n_signals; i++)
        if (strcmp(sc->signals[i].name, name) == 0) return i;
    return -1;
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
static int parse_custom(tvsim__jv *jv, const cJSON *d, tvsim_scenario *sc)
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
        el->signal = signal_index(sc, sig);
        if (el->signal < 0) return tvsim__jv_fail(jv, q, "no input named \"%s\"", sig);
    }
    return 0;
}

/* An input by name: the existing one, or a new one with this unit and range. */
static int register_signal_default(tvsim_scenario *sc, const char *name, const char *unit,
                                   double min, double max, double value)
{
    int i = signal_index(sc, name);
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

static int register_signal(tvsim_scenario *sc, const char *name, const char *unit, double min,
                           double max)
{
    int i = signal_index(sc, name);
    if (i >= 0 || sc->n_signals >= TVSIM__MAX_SIGNALS) return i;
    tvsim__signal_def *s = &sc->signals[sc->n_signals];
    memset(s, 0, sizeof *s);
    snprintf(s->name, sizeof s->name, "%s", name);
    s->unit = unit;
    s->min = min;
    s->max = max;
    return sc->n_signals++;
}

static const char *const axle_prefix[2] = {"front_", "rear_"};

/* The inputs of the mechanism on axle a, named "<actuator>" when one axle is
 * driven and "<front_|rear_><actuator>" when both are. */
static int register_actuators(tvsim__jv *jv, tvsim_scenario *sc, int a, int *signals)
{
    int n = 0;
    const tvsim__actuator_def *act = tvsim__mechanism_actuators(sc->axle_mech[a], &n);
    int both = sc->axle_mech[0] != TVSIM__MECH_NONE && sc->axle_mech[1] != TVSIM__MECH_NONE &&
               sc->axle_mech[0] != TVSIM__MECH_IN_WHEEL;
    for (int k = 0; k < n; k++) {
        char name[TVSIM__NAME_MAX];
        snprintf(name, sizeof name, "%s%s", both ? axle_prefix[a] : "", act[k].name);
        signals[k] = register_signal(sc, name, act[k].unit,
                                     act[k].signed_command ? -act[k].max : 0.0, act[k].max);
        if (signals[k] < 0)
            return tvsim__jv_fail(jv, "/driveline", "too many inputs (at most %d)",
                                  TVSIM__MAX_SIGNALS);
    }
    return 0;
}

/* In a car the case is only the case: the paper's 2 kg*m^2 for the NTU rig
 * includes its powertrain, which the vehicle lumps from the motor instead. */
static void vehicle_case_default(const tvsim_scenario *sc, tvsim__mechanism_params *p)
{
    if (sc->mode == TVSIM__MODE_VEHICLE) p->case_inertia = 0.1;
}

static int parse_axle(tvsim__jv *jv, const cJSON *o, const char *path, tvsim_scenario *sc, int a)
{
    static const char *const keys[] = {"mechanism", "params", NULL};
    char p[256];
    int mech = (int)TVSIM__MECH_OPEN;
    if (tvsim__jv_object(jv, o, path, keys) ||
        tvsim__jv_enum(jv, o, path, "mechanism", mechanism_names, &mech))
        return -1;
    if (mech == TVSIM__MECH_CUSTOM || mech == TVSIM__MECH_IN_WHEEL) {
        tvsim__jv_join(p, sizeof p, path, "mechanism");
        return tvsim__jv_fail(jv, p,
                              "\"%s\" describes the whole driveline: use "
                              "/driveline/mechanism instead",
                              mechanism_names[mech]);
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
    static const char *const keys[] = {"mechanism",   "axle",     "params", "links",
                                       "constraints", "elements", "input",  "front",
                                       "rear",        "centre",   NULL};
    static const char *const axles[] = {"front", "rear", NULL};
    const char *path = "/driveline";
    int mech = (int)sc->mechanism, axle = (int)sc->driven_axle;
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
            static const char *const ck[] = {"type", "front_share", "inertia", "primary", NULL};
            static const char *const types[] = {"differential", "locked", "coupling", NULL};
            if (!both)
                return tvsim__jv_fail(jv, "/driveline/centre",
                                      "needs both /driveline/front and /driveline/rear driven");
            if (tvsim__jv_object(jv, centre, "/driveline/centre", ck) ||
                tvsim__jv_enum(jv, centre, "/driveline/centre", "type", types, &sc->centre_type) ||
                tvsim__jv_number(jv, centre, "/driveline/centre", "front_share",
                                 &sc->centre_front_share, 0, 1, TVSIM__JV_GT) ||
                tvsim__jv_number(jv, centre, "/driveline/centre", "inertia", &sc->centre_inertia, 0,
                                 100, 0) ||
                tvsim__jv_enum(jv, centre, "/driveline/centre", "primary", axles,
                               &sc->coupling_primary))
                return -1;
            if (sc->centre_front_share >= 1.0)
                return tvsim__jv_fail(jv, "/driveline/centre/front_share", "must be < 1, got %g",
                                      sc->centre_front_share);
        }
        if (both && sc->centre_type == TVSIM__CENTRE_COUPLING &&
            register_signal(sc, "coupling", "N*m", 0, 1e4) < 0)
            return tvsim__jv_fail(jv, "/driveline", "too many inputs");
        return 0;
    }
    if (centre)
        return tvsim__jv_fail(jv, "/driveline/centre",
                              "needs /driveline/front and /driveline/rear");
    if (tvsim__jv_enum(jv, d, path, "mechanism", mechanism_names, &mech) ||
        tvsim__jv_enum(jv, d, path, "axle", axles, &axle))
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
static int reject_unused(tvsim__jv *jv, const cJSON *root, const tvsim_scenario *sc)
{
    const cJSON *d = cJSON_GetObjectItemCaseSensitive(root, "driveline");
    if (d && sc->body == TVSIM__BODY_SINGLE_TRACK)
        return tvsim__jv_fail(jv, "/driveline", "is not used by the single-track model");
    const cJSON *a = cJSON_GetObjectItemCaseSensitive(root, "actuators");
    if (a && cJSON_GetObjectItemCaseSensitive(a, "yaw_moment") &&
        sc->body != TVSIM__BODY_SINGLE_TRACK)
        return tvsim__jv_fail(jv, "/actuators/yaw_moment",
                              "is not used: a direct yaw moment acts only on the single-track "
                              "model (the two-track model makes it from the tyre forces)");
    const cJSON *p = d ? cJSON_GetObjectItemCaseSensitive(d, "params") : NULL;
    if (p && sc->mode == TVSIM__MODE_VEHICLE &&
        cJSON_GetObjectItemCaseSensitive(p, "final_drive_ratio"))
        return tvsim__jv_fail(jv, "/driveline/params/final_drive_ratio",
                              "is not used in vehicle mode: set /vehicle/motor/gear_ratio");
    static const char *const axle_key[2] = {"front", "rear"};
    for (int x = 0; d && x < 2; x++) {
        const cJSON *ax = cJSON_GetObjectItemCaseSensitive(d, axle_key[x]);
        const cJSON *ap = ax ? cJSON_GetObjectItemCaseSensitive(ax, "params") : NULL;
        if (ap && cJSON_GetObjectItemCaseSensitive(ap, "final_drive_ratio")) {
            char q[96];
            snprintf(q, sizeof q, "/driveline/%s/params/final_drive_ratio", axle_key[x]);
            return tvsim__jv_fail(jv, q,
                                  "is not used in vehicle mode: set /vehicle/motor/gear_ratio");
        }
    }
    const cJSON *ctl = cJSON_GetObjectItemCaseSensitive(root, "controller");
    if (ctl && sc->controller.mode != TVSIM__CTRL_OFF && sc->mechanism != TVSIM__MECH_IN_WHEEL) {
        int any = 0;
        for (int x = 0; x < 2; x++)
            for (int k = 0; k < 4; k++)
                any |= sc->axle_signals[x][k] >= 0;
        if (!any)
            return tvsim__jv_fail(jv, "/controller/mode",
                                  "is not used: this driveline has no actuator to make a yaw "
                                  "moment with (use \"off\", or a torque-vectoring mechanism)");
    }
    const cJSON *c = d ? cJSON_GetObjectItemCaseSensitive(d, "centre") : NULL;
    if (c && cJSON_GetObjectItemCaseSensitive(c, "inertia") &&
        sc->centre_type == TVSIM__CENTRE_COUPLING)
        return tvsim__jv_fail(jv, "/driveline/centre/inertia",
                              "is not used: a coupling has no centre case (the axle cases carry "
                              "the inertia)");
    if (c && cJSON_GetObjectItemCaseSensitive(c, "primary") &&
        sc->centre_type != TVSIM__CENTRE_COUPLING)
        return tvsim__jv_fail(jv, "/driveline/centre/primary",
                              "is not used: only a coupling has a primary axle");
    if (c && cJSON_GetObjectItemCaseSensitive(c, "front_share") &&
        sc->centre_type != TVSIM__CENTRE_DIFFERENTIAL)
        return tvsim__jv_fail(jv, "/driveline/centre/front_share",
                              "is not used: only a centre differential splits by a share");
    /* Built-in actuator inputs that no element of this driveline reads. */
    static const int only_if_used[] = {TVSIM__SIG_TV_BRAKE, TVSIM__SIG_K_F, TVSIM__SIG_K_FL,
                                       TVSIM__SIG_K_RL};
    for (size_t i = 0; a && i < sizeof only_if_used / sizeof only_if_used[0]; i++) {
        int sig = only_if_used[i], used = 0;
        if (!cJSON_GetObjectItemCaseSensitive(a, sc->signals[sig].name)) continue;
        for (int x = 0; x < 2; x++)
            for (int k = 0; k < 4; k++)
                used |= sc->axle_signals[x][k] == sig;
        if (sig != TVSIM__SIG_TV_BRAKE) used = sc->mechanism == TVSIM__MECH_IN_WHEEL;
        if (sc->mechanism == TVSIM__MECH_CUSTOM) used = 1; /* custom elements may read any input */
        if (!used) {
            char q[96];
            snprintf(q, sizeof q, "/actuators/%s", sc->signals[sig].name);
            return tvsim__jv_fail(jv, q, "is not used by this driveline (%s)",
                                  sig == TVSIM__SIG_TV_BRAKE ? "no NTU brake reads it; with two "
                                                               "NTU axles use front_/rear_tv_brake"
                                                             : "only in-wheel motors split by k");
        }
    }
    return 0;
}

/* The controller's live parameters as inputs, defaults from its definition. */
static int register_controller_inputs(tvsim__jv *jv, tvsim_scenario *sc, int enabled)
{
    const tvsim__controller_def *c = &sc->controller;
    static const struct {
        const char *name, *unit;
        double min, max;
    } inputs[TVSIM__CTRL_INPUTS] = {
        {"controller_enable", "1", 0, 1},  {"yaw_gain", "1", 0, 5},
        {"yaw_kp", "N*m/(rad/s)", 0, 1e7}, {"yaw_ki", "N*m/rad", 0, 1e8},
        {"beta_kp", "N*m/rad", 0, 1e8},    {"beta_ki", "N*m/(rad*s)", 0, 1e9},
        {"feedforward", "1", 0, 1},        {"speed_target", "m/s", 0, 100}};
    double values[TVSIM__CTRL_INPUTS] = {enabled,        c->yaw_gain,      c->kp,
                                         c->ki,          c->beta_kp,       c->beta_ki,
                                         c->feedforward, sc->initial_speed};
    for (int i = 0; i < TVSIM__CTRL_INPUTS; i++) {
        sc->ctrl_signals[i] = register_signal_default(sc, inputs[i].name, inputs[i].unit,
                                                      inputs[i].min, inputs[i].max, values[i]);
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
    static const char *const keys[] = {
        "mode",        "enabled", "yaw_gain",      "kp",          "ki",    "beta_kp", "beta_ki",
        "feedforward", "mz_max",  "reference_tau", "sample_rate", "speed", NULL};
    static const char *const modes[] = {"off", "yaw_rate", "sideslip", NULL};
    const char *path = "/controller";
    tvsim__controller_def *c = &sc->controller;
    int enabled = 1;
    if (sc->mode != TVSIM__MODE_VEHICLE || sc->body != TVSIM__BODY_TWO_TRACK)
        return tvsim__jv_fail(jv, path, "needs the two-track vehicle model");
    if (tvsim__jv_object(jv, o, path, keys) ||
        tvsim__jv_enum(jv, o, path, "mode", modes, &c->mode) ||
        tvsim__jv_bool(jv, o, path, "enabled", &enabled) ||
        tvsim__jv_number(jv, o, path, "yaw_gain", &c->yaw_gain, 0, 5, 0) ||
        tvsim__jv_number(jv, o, path, "kp", &c->kp, 0, 1e7, 0) ||
        tvsim__jv_number(jv, o, path, "ki", &c->ki, 0, 1e8, 0) ||
        tvsim__jv_number(jv, o, path, "beta_kp", &c->beta_kp, 0, 1e8, 0) ||
        tvsim__jv_number(jv, o, path, "beta_ki", &c->beta_ki, 0, 1e9, 0) ||
        tvsim__jv_bool(jv, o, path, "feedforward", &c->feedforward) ||
        tvsim__jv_number(jv, o, path, "mz_max", &c->mz_max, 0, 1e5, TVSIM__JV_GT) ||
        tvsim__jv_number(jv, o, path, "reference_tau", &c->reference_tau, 1e-3, 10, 0) ||
        tvsim__jv_number(jv, o, path, "sample_rate", &c->sample_rate, 0, 1e4, 0))
        return -1;
    const cJSON *sp = cJSON_GetObjectItemCaseSensitive(o, "speed");
    if (sp) {
        static const char *const sk[] = {"target", "kp", "ki", NULL};
        c->speed_control = 1;
        if (tvsim__jv_object(jv, sp, "/controller/speed", sk) ||
            tvsim__jv_number(jv, sp, "/controller/speed", "kp", &c->speed_kp, 0, 1e6, 0) ||
            tvsim__jv_number(jv, sp, "/controller/speed", "ki", &c->speed_ki, 0, 1e6, 0))
            return -1;
    }
    if (register_controller_inputs(jv, sc, enabled)) return -1;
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
    static const char *const types[] = {"none",
                                        "step_steer",
                                        "sine_with_dwell",
                                        "double_lane_change",
                                        "steady_state_circular",
                                        "split_mu_acceleration",
                                        NULL};
    static const char *const dirs[] = {"left", "right", NULL};
    static const char *const used[6][12] = {
        {"type", NULL},
        {"type", "speed", "start", "steer", "lateral_acceleration", "rise_time", "direction", NULL},
        {"type", "speed", "start", "frequency", "dwell", "amplitude_scale", "steer_03g",
         "direction", NULL},
        {"type", "speed", "preview", "vehicle_width", "approach", NULL},
        {"type", "radius", "speed", "end_speed", "speed_rate", "start", "preview", NULL},
        {"type", "speed", "start", "preview", "mu_left", "mu_right", NULL}};
    const char *path = "/driver/manoeuvre";
    tvsim__manoeuvre_def *m = &sc->manoeuvre;
    int type = 0, dir = 0;
    char q[256];
    if (!cJSON_IsObject(o)) return tvsim__jv_object(jv, o, path, used[0]);
    if (tvsim__jv_enum(jv, o, path, "type", types, &type)) return -1;
    if (!cJSON_GetObjectItemCaseSensitive(o, "type")) {
        snprintf(q, sizeof q, "%s/type", path);
        return tvsim__jv_fail(jv, q,
                              "is required: one of step_steer, sine_with_dwell, "
                              "double_lane_change, steady_state_circular, "
                              "split_mu_acceleration");
    }
    if (tvsim__jv_object(jv, o, path, used[type])) return -1;
    m->type = (tvsim__manoeuvre_type)type;
    /* Defaults by the standards: ISO 7401 and FMVSS 126 at 80 km/h, ISO 7401
     * a_y 4 m/s^2, FMVSS 0.7 Hz with a 500 ms dwell. */
    m->speed = type == TVSIM__MANOEUVRE_CIRCLE     ? 5.0
               : type == TVSIM__MANOEUVRE_SPLIT_MU ? 2.0
               : type == TVSIM__MANOEUVRE_DLC      ? 50.0 / 3.6
                                                   : 80.0 / 3.6;
    m->start = type == TVSIM__MANOEUVRE_CIRCLE ? 2.0 : 1.0;
    m->direction = 1.0;
    m->lateral_acceleration = 4.0;
    m->rise_time = 0.1;
    m->frequency = 0.7;
    m->dwell = 0.5;
    m->amplitude_scale = 5.0;
    m->radius = 40.0;
    m->speed_rate = 0.1;
    m->end_speed = 20.0;
    m->preview = type == TVSIM__MANOEUVRE_DLC ? 0.1 : type == TVSIM__MANOEUVRE_SPLIT_MU ? 0.3 : 1.0;
    m->vehicle_width = sc->vehicle.track_front + 0.25;
    m->approach = 30.0;
    double mu_left = 0.2, mu_right = 1.0;
    if (tvsim__jv_number(jv, o, path, "speed", &m->speed, 0.5, 70, 0) ||
        tvsim__jv_number(jv, o, path, "start", &m->start, 0, 600, 0) ||
        tvsim__jv_number(jv, o, path, "steer", &m->amplitude, 0, 0.6, TVSIM__JV_GT) ||
        tvsim__jv_number(jv, o, path, "lateral_acceleration", &m->lateral_acceleration, 0, 15,
                         TVSIM__JV_GT) ||
        tvsim__jv_number(jv, o, path, "rise_time", &m->rise_time, 0.001, 5, 0) ||
        tvsim__jv_enum(jv, o, path, "direction", dirs, &dir) ||
        tvsim__jv_number(jv, o, path, "frequency", &m->frequency, 0.05, 5, 0) ||
        tvsim__jv_number(jv, o, path, "dwell", &m->dwell, 0, 5, 0) ||
        tvsim__jv_number(jv, o, path, "amplitude_scale", &m->amplitude_scale, 0, 20,
                         TVSIM__JV_GT) ||
        tvsim__jv_number(jv, o, path, "steer_03g", &m->steer_03g, 0, 0.6, TVSIM__JV_GT) ||
        tvsim__jv_number(jv, o, path, "radius", &m->radius, 5, 10000, 0) ||
        tvsim__jv_number(jv, o, path, "speed_rate", &m->speed_rate, 0, 5, 0) ||
        tvsim__jv_number(jv, o, path, "end_speed", &m->end_speed, 0.5, 70, 0) ||
        tvsim__jv_number(jv, o, path, "preview", &m->preview, 0.05, 5, 0) ||
        tvsim__jv_number(jv, o, path, "vehicle_width", &m->vehicle_width, 0.5, 5, 0) ||
        tvsim__jv_number(jv, o, path, "approach", &m->approach, 0, 1000, 0) ||
        tvsim__jv_number(jv, o, path, "mu_left", &mu_left, 0, 3, 0) ||
        tvsim__jv_number(jv, o, path, "mu_right", &mu_right, 0, 3, 0))
        return -1;
    m->direction = dir ? -1.0 : 1.0;
    sc->initial_speed = m->speed;
    if (type == TVSIM__MANOEUVRE_DLC) sc->initial_x = -m->approach;
    if (type == TVSIM__MANOEUVRE_SPLIT_MU) {
        sc->road_mu[0] = sc->road_mu[2] = mu_left;
        sc->road_mu[1] = sc->road_mu[3] = mu_right;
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

/* ------------------------------------------------------------------------- */
/* Assembly: wheels, the mechanism, drive and brakes as one network.         */

/* Both axles driven: a centre differential (omega_C = s omega_F + (1 - s) omega_R,
 * so the front gets the share s of the torque), a locked centre, or a coupling
 * clutch from the primary axle's case to the other. */
static int assemble_centre(tvsim_scenario *sc, const int *axle_case, int *drive_link, tvsim__jv *jv)
{
    tvsim__driveline_def *dl = &sc->driveline;
    if (sc->centre_type == TVSIM__CENTRE_COUPLING) {
        int primary = axle_case[sc->coupling_primary], other = axle_case[1 - sc->coupling_primary];
        tvsim__element_def *e = tvsim__dl_add_element(dl, "coupling", TVSIM__ELEM_FRICTION);
        if (!e) return tvsim__jv_fail(jv, "/driveline", "too many elements");
        e->role = TVSIM__ROLE_ACTUATOR;
        e->link_a = primary;
        e->link_b = other;
        e->signal = signal_index(sc, "coupling");
        snprintf(e->channel, sizeof e->channel, "clutch_coupling");
        *drive_link = primary;
        return 0;
    }
    int c = tvsim__dl_add_link(dl, "centre_case", sc->centre_inertia);
    if (c < 0) return tvsim__jv_fail(jv, "/driveline", "too many links");
    double s = sc->centre_front_share;
    int l[3] = {axle_case[0], axle_case[1], c};
    double coef[3] = {s, 1.0 - s, -1.0};
    int rc = sc->centre_type == TVSIM__CENTRE_LOCKED
                 ? (tvsim__dl_add_row(dl, "centre_front", 2, (int[]){axle_case[0], c},
                                      (double[]){1.0, -1.0}) < 0 ||
                    tvsim__dl_add_row(dl, "centre_rear", 2, (int[]){axle_case[1], c},
                                      (double[]){1.0, -1.0}) < 0)
                 : tvsim__dl_add_row(dl, "centre", 3, l, coef) < 0;
    if (rc) return tvsim__jv_fail(jv, "/driveline", "too many constraints");
    *drive_link = c;
    return 0;
}

/* Both forms end up per axle; then each mechanism's actuators become inputs. */
static int normalise_axles(tvsim__jv *jv, tvsim_scenario *sc)
{
    if (!sc->two_axle) {
        int driven = sc->mode == TVSIM__MODE_RIG ? 0 : (int)sc->driven_axle;
        sc->axle_mech[driven] = sc->mechanism;
        sc->axle_params[driven] = sc->mech;
        sc->axle_mech[1 - driven] = TVSIM__MECH_NONE;
        tvsim__mechanism_defaults(TVSIM__MECH_NONE, &sc->axle_params[1 - driven]);
    } else {
        int a = sc->axle_mech[1] != TVSIM__MECH_NONE ? 1 : 0;
        sc->mechanism = sc->axle_mech[a];
        sc->driven_axle = (tvsim__axle)a;
        sc->mech = sc->axle_params[a];
    }
    for (int a = 0; a < 2; a++)
        if (register_actuators(jv, sc, a, sc->axle_signals[a])) return -1;
    return 0;
}

static int assemble(tvsim_scenario *sc, const cJSON *custom, tvsim__jv *jv)
{
    tvsim__driveline_def *dl = &sc->driveline;
    tvsim__vehicle_def *v = &sc->vehicle;
    memset(dl, 0, sizeof *dl);
    for (int i = 0; i < 4; i++)
        dl->wheel_link[i] = -1;
    dl->case_link = -1;
    if (sc->body == TVSIM__BODY_SINGLE_TRACK) return 0; /* the reference model has no driveline */
    static const char *const vehicle_wheels[4] = {"wheel_fl", "wheel_fr", "wheel_rl", "wheel_rr"};
    if (sc->mode == TVSIM__MODE_VEHICLE) {
        for (int i = 0; i < 4; i++)
            dl->wheel_link[i] = tvsim__dl_add_link(dl, vehicle_wheels[i], v->wheel_inertia);
    } else {
        dl->wheel_link[0] = tvsim__dl_add_link(dl, "wheel_left", sc->rig_wheel_inertia[0]);
        dl->wheel_link[1] = tvsim__dl_add_link(dl, "wheel_right", sc->rig_wheel_inertia[1]);
    }
    tvsim_error *err = jv->err;
    int case_link = -1;
    if (sc->mechanism == TVSIM__MECH_CUSTOM) {
        if (parse_custom(jv, custom, sc)) return -1;
        char name[TVSIM__NAME_MAX] = "case";
        if (tvsim__jv_string(jv, custom, "/driveline", "input", name, sizeof name)) return -1;
        case_link = tvsim__dl_find_link(dl, name);
        if (case_link < 0 && cJSON_GetObjectItemCaseSensitive(custom, "input"))
            return tvsim__jv_fail(jv, "/driveline/input", "no link named \"%s\"", name);
    } else {
        if (sc->mode == TVSIM__MODE_RIG &&
            (sc->mechanism == TVSIM__MECH_IN_WHEEL || sc->mechanism == TVSIM__MECH_NONE))
            return tvsim__jv_fail(jv, "/driveline/mechanism",
                                  "a rig needs a mechanism with a case, got \"%s\"",
                                  tvsim__mechanism_name(sc->mechanism));
        /* Each driven axle's mechanism between its wheels, through its own case. */
        int axle_case[2] = {-1, -1};
        int both = sc->two_axle && sc->axle_mech[0] != TVSIM__MECH_NONE &&
                   sc->axle_mech[1] != TVSIM__MECH_NONE;
        for (int a = 0; a < 2; a++) {
            int l = dl->wheel_link[2 * a], r = dl->wheel_link[2 * a + 1];
            if (sc->mode == TVSIM__MODE_RIG) l = dl->wheel_link[0], r = dl->wheel_link[1];
            if (sc->axle_mech[a] == TVSIM__MECH_NONE || sc->axle_mech[a] == TVSIM__MECH_IN_WHEEL)
                continue;
            if (tvsim__build_axle(dl, sc->axle_mech[a], &sc->axle_params[a], l, r,
                                  sc->axle_signals[a], both ? axle_prefix[a] : "", &axle_case[a],
                                  err) != TVSIM_OK) {
                jv->failed = 1;
                return -1;
            }
        }
        case_link = axle_case[0] >= 0 ? axle_case[0] : axle_case[1];
        if (both && assemble_centre(sc, axle_case, &case_link, jv)) return -1;
    }
    dl->case_link = case_link;
    tvsim__element_def *e;
    if (sc->mode == TVSIM__MODE_RIG) {
        /* The input torque acts on the case as i_FD * M_in (§1). */
        if (case_link < 0)
            return tvsim__jv_fail(jv, "/driveline/input", "a rig needs an input link (\"case\")");
        e = tvsim__dl_add_element(dl, "input", TVSIM__ELEM_TORQUE);
        e->role = TVSIM__ROLE_DRIVE;
        e->link_a = case_link;
        e->signal = TVSIM__SIG_INPUT_TORQUE;
        e->gain = sc->mech.final_drive_ratio;
        static const char *const names[2] = {"left", "right"};
        for (int i = 0; i < 2; i++) {
            e = tvsim__dl_add_element(dl, names[i], TVSIM__ELEM_TORQUE);
            e->role = TVSIM__ROLE_LOAD;
            e->link_a = dl->wheel_link[i];
            e->signal = TVSIM__SIG_LOAD_LEFT + i;
            e->gain = -1.0; /* a load torque resists forward rotation */
        }
        return 0;
    }
    /* Vehicle: the drive motor(s) and the four service brakes. */
    if (sc->mechanism == TVSIM__MECH_IN_WHEEL) {
        for (int i = 0; i < 4; i++) {
            e = tvsim__dl_add_element(dl, vehicle_wheels[i] + 6, TVSIM__ELEM_MOTOR);
            e->role = TVSIM__ROLE_DRIVE;
            e->link_a = dl->wheel_link[i];
            e->wheel = i;
            e->ratio = sc->mech.in_wheel_ratio;
            e->max_torque = v->motor.max_torque;
            e->max_speed = v->motor.max_speed;
            e->max_power = v->motor.max_power;
            e->losses = 1;
            dl->links[dl->wheel_link[i]].inertia +=
                v->motor.rotor_inertia * e->ratio * e->ratio; /* §1b lumping */
        }
    } else if (case_link >= 0) {
        e = tvsim__dl_add_element(dl, "main", TVSIM__ELEM_MOTOR);
        e->role = TVSIM__ROLE_DRIVE;
        e->link_a = case_link;
        e->ratio = v->motor.gear_ratio;
        e->max_torque = v->motor.max_torque;
        e->max_speed = v->motor.max_speed;
        e->max_power = v->motor.max_power;
        e->losses = 1;
        dl->links[case_link].inertia += v->motor.rotor_inertia * e->ratio * e->ratio;
    }
    for (int i = 0; i < 4; i++) {
        e = tvsim__dl_add_element(dl, vehicle_wheels[i] + 6, TVSIM__ELEM_FRICTION);
        if (!e) return tvsim__jv_fail(jv, "/driveline", "too many elements");
        e->role = TVSIM__ROLE_SERVICE_BRAKE;
        e->link_a = dl->wheel_link[i];
        e->link_b = TVSIM__GROUND;
        e->wheel = i;
        e->signal = TVSIM__SIG_BRAKE;
        e->gain = (i < 2 ? v->brake_front_share : 1.0 - v->brake_front_share) / 2.0;
    }
    return 0;
}

/* ------------------------------------------------------------------------- */

static int parse_document(tvsim__jv *jv, const cJSON *root, tvsim_scenario *sc)
{
    static const char *const keys[] = {
        "name", "description", "mode",   "model", "duration",  "output",     "solver", "vehicle",
        "road", "driveline",   "driver", "rig",   "actuators", "controller", NULL};
    static const char *const modes[] = {"vehicle", "rig", NULL};
    static const char *const models[] = {"two_track", "single_track", NULL};
    char description[2048];
    int mode = 0, model = 0;
    if (tvsim__jv_object(jv, root, "", keys) ||
        tvsim__jv_string(jv, root, "", "name", sc->name, sizeof sc->name) ||
        tvsim__jv_string(jv, root, "", "description", description, sizeof description) ||
        tvsim__jv_enum(jv, root, "", "mode", modes, &mode) ||
        tvsim__jv_enum(jv, root, "", "model", models, &model) ||
        tvsim__jv_number(jv, root, "", "duration", &sc->duration, 0, 36000, TVSIM__JV_GT))
        return -1;
    sc->mode = (tvsim__mode)mode;
    sc->body = (tvsim__body_model)model;
    if (sc->mode == TVSIM__MODE_RIG) {
        if (cJSON_GetObjectItemCaseSensitive(root, "model") && model != 0)
            return tvsim__jv_fail(jv, "/model", "must be \"two_track\" or absent in rig mode");
        tvsim__mechanism_defaults(sc->mechanism, &sc->mech);
    }
    const cJSON *o;
    if ((o = cJSON_GetObjectItemCaseSensitive(root, "output"))) {
        static const char *const k[] = {"rate", NULL};
        if (tvsim__jv_object(jv, o, "/output", k) ||
            tvsim__jv_number(jv, o, "/output", "rate", &sc->sample_rate, 0, 1e5, TVSIM__JV_GT))
            return -1;
    }
    if ((o = cJSON_GetObjectItemCaseSensitive(root, "solver"))) {
        static const char *const k[] = {"method", "rtol", "atol", "max_step", "max_steps", NULL};
        static const char *const methods[] = {"bdf", "adams", NULL};
        double max_steps = (double)sc->solver.max_steps;
        if (tvsim__jv_object(jv, o, "/solver", k) ||
            tvsim__jv_enum(jv, o, "/solver", "method", methods, &sc->solver.adams) ||
            tvsim__jv_number(jv, o, "/solver", "rtol", &sc->solver.rtol, 1e-13, 1e-2, 0) ||
            tvsim__jv_number(jv, o, "/solver", "atol", &sc->solver.atol, 1e-14, 1.0, 0) ||
            tvsim__jv_number(jv, o, "/solver", "max_step", &sc->solver.max_step, 0, 100, 0) ||
            tvsim__jv_number(jv, o, "/solver", "max_steps", &max_steps, 10, 1e8, TVSIM__JV_INT))
            return -1;
        sc->solver.max_steps = (long)max_steps;
    }
    if ((o = cJSON_GetObjectItemCaseSensitive(root, "vehicle"))) {
        if (sc->mode == TVSIM__MODE_RIG)
            return tvsim__jv_fail(jv, "/vehicle", "is not used in rig mode; remove it");
        if (parse_vehicle(jv, o, &sc->vehicle)) return -1;
    }
    if ((o = cJSON_GetObjectItemCaseSensitive(root, "road"))) {
        static const char *const k[] = {"mu", NULL};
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
    if (normalise_axles(jv, sc)) return -1;
    if ((o = cJSON_GetObjectItemCaseSensitive(root, "driver"))) {
        static const char *const k[] = {
            "initial_speed", "steer", "drive_torque", "throttle", "brake", "manoeuvre", NULL};
        static const int sig[] = {
            -1, TVSIM__SIG_STEER, TVSIM__SIG_DRIVE_TORQUE, TVSIM__SIG_THROTTLE, TVSIM__SIG_BRAKE,
            -1};
        if (sc->mode == TVSIM__MODE_RIG)
            return tvsim__jv_fail(jv, "/driver", "is not used in rig mode; use \"rig\"");
        if (tvsim__jv_object(jv, o, "/driver", k) ||
            tvsim__jv_number(jv, o, "/driver", "initial_speed", &sc->initial_speed, 0, 100, 0) ||
            parse_signal_tables(jv, o, "/driver", k, sig, sc))
            return -1;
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
        static const char *const k[] = {
            "input_torque",       "load_left",           "load_right", "initial_case_speed",
            "wheel_inertia_left", "wheel_inertia_right", NULL};
        static const int sig[] = {
            TVSIM__SIG_INPUT_TORQUE, TVSIM__SIG_LOAD_LEFT, TVSIM__SIG_LOAD_RIGHT, -1, -1, -1};
        if (sc->mode != TVSIM__MODE_RIG)
            return tvsim__jv_fail(jv, "/rig", "is only used with \"mode\": \"rig\"");
        if (tvsim__jv_object(jv, o, "/rig", k) ||
            tvsim__jv_number(jv, o, "/rig", "initial_case_speed", &sc->initial_case_speed, -1e4,
                             1e4, 0) ||
            tvsim__jv_number(jv, o, "/rig", "wheel_inertia_left", &sc->rig_wheel_inertia[0], 0, 100,
                             TVSIM__JV_GT) ||
            tvsim__jv_number(jv, o, "/rig", "wheel_inertia_right", &sc->rig_wheel_inertia[1], 0,
                             100, TVSIM__JV_GT) ||
            parse_signal_tables(jv, o, "/rig", k, sig, sc))
            return -1;
    }
    if ((o = cJSON_GetObjectItemCaseSensitive(root, "controller")) && parse_controller(jv, o, sc))
        return -1;
    if (sc->body == TVSIM__BODY_SINGLE_TRACK)
        sc->controller.speed_control = 0; /* the linear model runs at one speed */
    if (sc->controller.speed_control && sc->ctrl_signals[0] < 0 &&
        register_controller_inputs(jv, sc, 1))
        return -1;
    if ((o = cJSON_GetObjectItemCaseSensitive(root, "actuators"))) {
        /* The built-in actuator inputs and those the mechanisms added. */
        const char *k[TVSIM__MAX_SIGNALS + 1];
        int sig[TVSIM__MAX_SIGNALS], n = 0;
        static const int builtin[] = {TVSIM__SIG_TV_BRAKE, TVSIM__SIG_K_F,        TVSIM__SIG_K_FL,
                                      TVSIM__SIG_K_RL,     TVSIM__SIG_YAW_MOMENT, TVSIM__SIG_MU};
        for (size_t i = 0; i < sizeof builtin / sizeof builtin[0]; i++)
            sig[n] = builtin[i], k[n] = sc->signals[builtin[i]].name, n++;
        for (int i = TVSIM__SIG_BUILTIN_COUNT; i < sc->n_signals; i++)
            sig[n] = i, k[n] = sc->signals[i].name, n++;
        k[n] = NULL;
        if (tvsim__jv_object(jv, o, "/actuators", k) ||
            parse_signal_tables(jv, o, "/actuators", k, sig, sc))
            return -1;
    }
    if (reject_unused(jv, root, sc)) return -1;
    if (assemble(sc, custom, jv)) return -1;
    /* A superposition TVD's control motor takes the control motor's losses. */
    for (int e = 0; e < sc->driveline.n_elements; e++)
        if (sc->driveline.elements[e].kind == TVSIM__ELEM_MOTOR &&
            sc->driveline.elements[e].role == TVSIM__ROLE_ACTUATOR &&
            sc->mode == TVSIM__MODE_VEHICLE)
            sc->driveline.elements[e].losses = 2;
    return 0;
}

int tvsim__scenario_finalize(tvsim_scenario *sc, tvsim_error *err)
{
    /* Untouched signals take their defaults as constants. */
    for (int i = 0; i < sc->n_signals; i++) {
        if (sc->signals[i].table.n > 0) continue;
        double v = sc->signals[i].has_default     ? sc->signals[i].value
                   : i < TVSIM__SIG_BUILTIN_COUNT ? builtin_signals[i].value
                                                  : 0.0;
        if (i == TVSIM__SIG_K_F) /* in-wheel front share: the static load share (§5) */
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
static void name_singular_link(const tvsim_scenario *sc, tvsim_error *err)
{
    if (sc->mechanism != TVSIM__MECH_CUSTOM || strstr(err->message, "singular") == NULL) return;
    int first = sc->mode == TVSIM__MODE_RIG ? 2 : 4; /* the wheel links come first */
    /* Motions with every massive link still: their non-zero entries are the
     * massless links the constraints leave free. */
    const tvsim__driveline_def *def = &sc->driveline;
    int n = def->n_links, m = 0;
    double a[TVSIM__MAX_ACTIVE_ROWS * TVSIM__MAX_LINKS] = {0}; /* on the stack: no shared state */
    double nsp[TVSIM__MAX_LINKS * TVSIM__MAX_LINKS];
    int free_link[TVSIM__MAX_LINKS] = {0};
    for (int r = 0; r < def->n_rows; r++, m++)
        for (int k = 0; k < def->rows[r].n_terms; k++)
            a[m * n + def->rows[r].link[k]] += def->rows[r].coef[k];
    for (int i = 0; i < n; i++)
        if (def->links[i].inertia > 0.0 && m < TVSIM__MAX_ACTIVE_ROWS) a[(m++) * n + i] = 1.0;
    int d = tvsim__nullspace(a, m, n, nsp, NULL);
    for (int i = 0; i < n; i++)
        for (int j = 0; j < d; j++)
            free_link[i] |= fabs(nsp[i * d + j]) > 1e-12;
    for (int i = first; i < def->n_links; i++)
        if (sc->driveline.links[i].inertia == 0.0 && (free_link[i] || d == 0)) {
            char path[64];
            snprintf(path, sizeof path, "/driveline/links/%d/inertia", i - first);
            tvsim__fail(err, TVSIM_ESCENARIO, path,
                        "link '%s' has no inertia and is not fixed by the constraints: the "
                        "reduced inertia matrix is singular",
                        sc->driveline.links[i].name);
            return;
        }
}

int tvsim_scenario_parse(const char *json, size_t len, tvsim_scenario **out, tvsim_error *err)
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
    tvsim_error local;
    tvsim__jv jv = {err ? err : &local, 0};
    int rc = parse_document(&jv, root, sc);
    cJSON_Delete(root);
    if (rc == 0) rc = tvsim__scenario_finalize(sc, jv.err) == TVSIM_OK ? 0 : -1;
    if (rc == 0) {
        /* Build a session once to catch network errors (singular inertia,
         * redundant constraints) at validation time. */
        tvsim_session *probe = NULL;
        if (tvsim_session_create(sc, &probe, jv.err) != TVSIM_OK) {
            rc = -1;
            name_singular_link(sc, jv.err);
        }
        tvsim_session_free(probe);
    }
    if (rc != 0) {
        tvsim__scenario_release(sc);
        free(sc);
        if (jv.err->code == 0) tvsim__fail(jv.err, TVSIM_ESCENARIO, "", "invalid scenario");
        return jv.err->code;
    }
    *out = sc;
    return TVSIM_OK;
}

int tvsim_scenario_load(const char *path, tvsim_scenario **out, tvsim_error *err)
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
    int rc = tvsim_scenario_parse(buf, len, out, err);
    free(buf);
    return rc;
}

void tvsim_scenario_free(tvsim_scenario *sc)
{
    if (!sc) return;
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

int tvsim_scenario_set_sample_rate(tvsim_scenario *sc, double rate_hz)
{
    if (!sc || !isfinite(rate_hz) || !(rate_hz > 0.0) || rate_hz > 1e5) return TVSIM_ERANGE;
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
