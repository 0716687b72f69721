/* Built-in vehicles and mechanism defaults (physics.md §2.4, §3.4, §4.1). */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "internal.h"

/* Values a paper does not give are stated as typical and documented in
 * docs/scenario.md ("Presets"). */
static int vehicle_preset(const char *name, tvsim__vehicle_def *v);

static void base_vehicle(tvsim__vehicle_def *v)
{
    memset(v, 0, sizeof *v);
    v->air_density = 1.20;          /* [H] default, §4.1 */
    v->roll_stiffness_front = 0.55; /* typical: slightly more front roll stiffness */
    v->load_transfer_tau = 0.05;
    v->ackermann = 0;
    v->max_steer = 0.6;
    v->max_brake_torque = 6000.0;
    v->brake_front_share = 0.65;
    v->tire_front = v->tire_rear = tvsim_default_tire_params();
    /* PMSM loss defaults (physics.md §4.4 gives no electrical data): a small
     * surface-magnet machine, about 96 % efficient at part load. */
    v->motor.loss_model = TVSIM__LOSS_PMSM;
    v->motor.pmsm = (tvsim_pmsm){.pole_pairs = 4,
                                 .flux = 0.08,
                                 .resistance = 0.015,
                                 .inductance_q = 2e-4,
                                 .iron_resistance = 100,
                                 .inverter_drop = 1.0};
    v->control_motor.loss_model = TVSIM__LOSS_PMSM;
    v->control_motor.pmsm = (tvsim_pmsm){.pole_pairs = 4,
                                         .flux = 0.1,
                                         .resistance = 0.03,
                                         .inductance_q = 3e-4,
                                         .iron_resistance = 50,
                                         .inverter_drop = 1.0};
}

static void size_pmsm(tvsim__vehicle_def *v)
{
    /* Flux for about 250 A at the torque limit; resistance scaled to keep the
     * copper loss near 4 % of the rated power. */
    v->motor.pmsm.flux = v->motor.max_torque / (v->motor.pmsm.pole_pairs * 250.0);
    v->motor.pmsm.resistance = 0.04 * v->motor.max_power / (250.0 * 250.0);
}

int tvsim__vehicle_preset(const char *name, tvsim__vehicle_def *v)
{
    int rc = vehicle_preset(name, v);
    if (rc == 0) size_pmsm(v);
    return rc;
}

static int vehicle_preset(const char *name, tvsim__vehicle_def *v)
{
    base_vehicle(v);
    snprintf(v->preset, sizeof v->preset, "%s", name);
    if (strcmp(name, "toyota_new_ev") == 0) {
        /* [H] Table 1, New EV column (§4.1); tread, radius from the §4.1 defaults. */
        v->mass = 750.0;
        v->yaw_inertia = 869.0;
        v->wheelbase = 2.6;
        v->front_weight_fraction = 0.48;
        v->cg_height = 0.38;
        v->drag_area = 0.392;
        v->track_front = v->track_rear = 1.40;
        v->wheel_inertia = 0.6;
        v->tire_front.cornering_stiffness = v->tire_rear.cornering_stiffness = 16.1;
        v->tire_front.rolling_resistance = v->tire_rear.rolling_resistance = 5.0e-3;
        v->tire_front.radius = v->tire_rear.radius = 0.32;
        v->max_brake_torque = 3000.0;
        /* [H] Table 2 main motor: 65 N*m, 10 000 rpm, 15 kW. */
        v->motor.max_torque = 65.0;
        v->motor.max_speed = 10000.0 * 2.0 * TVSIM__PI / 60.0;
        v->motor.max_power = 15000.0;
        v->motor.rotor_inertia = 0.01;
        v->motor.gear_ratio = 10.0;
    } else if (strcmp(name, "toyota_conventional") == 0) {
        /* [H] Table 1, conventional column (§4.1). */
        v->mass = 1240.0;
        v->yaw_inertia = 2104.0;
        v->wheelbase = 2.6;
        v->front_weight_fraction = 0.62;
        v->cg_height = 0.55;
        v->drag_area = 0.644;
        v->track_front = v->track_rear = 1.40;
        v->wheel_inertia = 0.8;
        v->tire_front.cornering_stiffness = v->tire_rear.cornering_stiffness = 20.4;
        v->tire_front.rolling_resistance = v->tire_rear.rolling_resistance = 8.8e-3;
        v->tire_front.radius = v->tire_rear.radius = 0.32;
        v->max_brake_torque = 5000.0;
        v->motor.max_torque = 200.0;
        v->motor.max_speed = 6000.0 * 2.0 * TVSIM__PI / 60.0;
        v->motor.max_power = 60000.0;
        v->motor.rotor_inertia = 0.1;
        v->motor.gear_ratio = 4.0;
    } else if (strcmp(name, "awd_1700") == 0) {
        /* [A] §5: 1700 kg AWD car; the paper gives only the mass, the rest is typical. */
        v->mass = 1700.0;
        v->yaw_inertia = 2900.0;
        v->wheelbase = 2.75;
        v->front_weight_fraction = 0.56;
        v->cg_height = 0.55;
        v->drag_area = 0.70;
        v->track_front = v->track_rear = 1.58;
        v->wheel_inertia = 1.0;
        v->tire_front.cornering_stiffness = v->tire_rear.cornering_stiffness = 15.0;
        v->tire_front.rolling_resistance = v->tire_rear.rolling_resistance = 0.012;
        v->tire_front.radius = v->tire_rear.radius = 0.33;
        v->max_brake_torque = 8000.0;
        v->motor.max_torque = 350.0;
        v->motor.max_speed = 6500.0 * 2.0 * TVSIM__PI / 60.0;
        v->motor.max_power = 150000.0;
        v->motor.rotor_inertia = 0.15;
        v->motor.gear_ratio = 3.9;
    } else if (strcmp(name, "generic_sedan") == 0) {
        /* A mid-size sedan, mildly understeering: the front tyres have the lower
         * cornering stiffness per unit load. */
        v->mass = 1500.0;
        v->yaw_inertia = 2500.0;
        v->wheelbase = 2.7;
        v->front_weight_fraction = 0.57;
        v->cg_height = 0.52;
        v->drag_area = 0.62;
        v->track_front = v->track_rear = 1.55;
        v->wheel_inertia = 0.9;
        v->tire_front.cornering_stiffness = 15.0;
        v->tire_rear.cornering_stiffness = 17.0;
        v->tire_front.rolling_resistance = v->tire_rear.rolling_resistance = 0.010;
        v->tire_front.radius = v->tire_rear.radius = 0.31;
        v->motor.max_torque = 300.0;
        v->motor.max_speed = 12000.0 * 2.0 * TVSIM__PI / 60.0;
        v->motor.max_power = 120000.0;
        v->motor.rotor_inertia = 0.03;
        v->motor.gear_ratio = 9.0;
    } else {
        return -1;
    }
    return 0;
}

const char *tvsim__vehicle_preset_names(size_t index)
{
    static const char *const names[] = {"toyota_new_ev", "toyota_conventional", "awd_1700",
                                        "generic_sedan"};
    return index < sizeof names / sizeof names[0] ? names[index] : NULL;
}

void tvsim__mechanism_defaults(tvsim__mechanism mech, tvsim__mechanism_params *p)
{
    memset(p, 0, sizeof *p);
    p->case_inertia = 0.1;
    p->final_drive_ratio = 1.0;
    p->in_wheel_ratio = 1.0;
    p->mesh_efficiency = 1.0; /* ideal unless the scenario says (0.97 in [H] §4.3) */
    if (mech == TVSIM__MECH_NTU) {
        /* [C] Table 2 (§3.4). */
        p->case_inertia = 2.0;
        p->pinion_inertia = 0.01;
        p->tv_gear_inertia = 0.01;
        p->r = 0.032;
        p->r3 = 0.025;
        p->big_r3 = 0.05;
        p->big_r4 = 0.041;
        p->brake_model = TVSIM__BRAKE_PRESCRIBED;
        p->brake_side = 0;
    }
    /* [A] gives no ratios: about 10 % overdrive is typical (physics.md §2.1-2.3). */
    p->u1 = 1.1;
    p->u2 = 1.1;
    p->aux_inertia = 0.005;
    p->u_diff = 1.0;
    p->u_clutch = 1.1;
    p->k = 0.1;
    /* [H] Table 2 control motor and the §4.1 default G = 10. */
    p->superposition_ratio = 10.0;
    p->control_motor_inertia = 0.002;
    p->control_max_torque = 40.0;
    p->control_max_speed = 1050.0 * 2.0 * TVSIM__PI / 60.0;
    p->control_max_power = 2000.0;
}

const char *tvsim__mechanism_name(tvsim__mechanism mech)
{
    static const char *const names[] = {"open", "locked", "ntu", "in_wheel",      "custom", "none",
                                        "ayc",  "magna",  "zf",  "superposition", "elsd"};
    return (unsigned)mech < sizeof names / sizeof names[0] ? names[mech] : "?";
}

/* ------------------------------------------------------------------------- */
/* tvsim presets: every built-in with its parameters, units and defaults.    */

#include <cjson/cJSON.h>

static void param(cJSON *o, const char *name, double value, const char *unit, const char *doc)
{
    cJSON *p = cJSON_AddObjectToObject(o, name);
    cJSON_AddNumberToObject(p, "default", value);
    cJSON_AddStringToObject(p, "unit", unit);
    cJSON_AddStringToObject(p, "doc", doc);
}

static void tire_json(cJSON *o, const tvsim_tire_params *t)
{
    cJSON_AddStringToObject(o, "model", t->model == TVSIM_TIRE_LINEAR ? "linear" : "magic_formula");
    param(o, "cornering_stiffness", t->cornering_stiffness, "1/rad", "dFy/dalpha per unit Fz");
    param(o, "longitudinal_stiffness", t->longitudinal_stiffness, "1", "dFx/dkappa per unit Fz");
    param(o, "mu", t->mu, "1", "peak friction on a mu = 1 road");
    param(o, "shape_lat", t->shape_lat, "1", "Magic Formula C_y");
    param(o, "curvature_lat", t->curvature_lat, "1", "Magic Formula E_y");
    param(o, "shape_long", t->shape_long, "1", "Magic Formula C_x");
    param(o, "curvature_long", t->curvature_long, "1", "Magic Formula E_x");
    param(o, "relaxation_lat", t->relaxation_lat, "m", "lateral relaxation length");
    param(o, "relaxation_long", t->relaxation_long, "m", "longitudinal relaxation length");
    param(o, "radius", t->radius, "m", "effective rolling radius");
    param(o, "rolling_resistance", t->rolling_resistance, "1", "rolling resistance coefficient");
}

char *tvsim_presets_json(void)
{
    cJSON *root = cJSON_CreateObject();
    cJSON *vehicles = cJSON_AddObjectToObject(root, "vehicles");
    for (size_t i = 0; tvsim__vehicle_preset_names(i); i++) {
        tvsim__vehicle_def v;
        tvsim__vehicle_preset(tvsim__vehicle_preset_names(i), &v);
        cJSON *o = cJSON_AddObjectToObject(vehicles, v.preset);
        param(o, "mass", v.mass, "kg", "vehicle mass");
        param(o, "yaw_inertia", v.yaw_inertia, "kg*m^2", "yaw moment of inertia I_z");
        param(o, "wheelbase", v.wheelbase, "m", "wheelbase l");
        param(o, "front_weight_fraction", v.front_weight_fraction, "1",
              "static front axle load share");
        param(o, "cg_height", v.cg_height, "m", "centre of gravity height");
        param(o, "track_front", v.track_front, "m", "front tread");
        param(o, "track_rear", v.track_rear, "m", "rear tread");
        param(o, "drag_area", v.drag_area, "m^2", "C_d * A");
        param(o, "air_density", v.air_density, "kg/m^3", "air density");
        param(o, "wheel_inertia", v.wheel_inertia, "kg*m^2",
              "each wheel with hub, disc, half-shaft");
        param(o, "roll_stiffness_front", v.roll_stiffness_front, "1",
              "front share of lateral load transfer");
        param(o, "load_transfer_tau", v.load_transfer_tau, "s",
              "filter on a_x, a_y for load transfer");
        param(o, "max_steer", v.max_steer, "rad", "road-wheel angle limit");
        param(o, "max_brake_torque", v.max_brake_torque, "N*m",
              "limit of the total service brake torque");
        param(o, "brake_front_share", v.brake_front_share, "1",
              "front share of the service brake torque");
        cJSON *m = cJSON_AddObjectToObject(o, "motor");
        param(m, "max_torque", v.motor.max_torque, "N*m", "rotor torque limit");
        param(m, "max_speed", v.motor.max_speed, "rad/s", "rotor speed limit");
        param(m, "max_power", v.motor.max_power, "W", "power limit");
        param(m, "rotor_inertia", v.motor.rotor_inertia, "kg*m^2", "rotor inertia");
        param(m, "gear_ratio", v.motor.gear_ratio, "1", "rotor speed / case speed");
        tire_json(cJSON_AddObjectToObject(o, "tire_front"), &v.tire_front);
        tire_json(cJSON_AddObjectToObject(o, "tire_rear"), &v.tire_rear);
    }
    cJSON *tires = cJSON_AddObjectToObject(root, "tires");
    tvsim_tire_params t = tvsim_default_tire_params();
    tire_json(cJSON_AddObjectToObject(tires, "magic_formula"), &t);
    t.model = TVSIM_TIRE_LINEAR;
    tire_json(cJSON_AddObjectToObject(tires, "linear"), &t);
    cJSON *mechs = cJSON_AddObjectToObject(root, "mechanisms");
    static const char *const docs[TVSIM__MECH_COUNT] = {
        "bevel differential, massless pinions (physics.md 3.6)",
        "spool: both wheels locked to the case",
        "NTU brake TVD with compound pinions (physics.md 3)",
        "four in-wheel motors split by k_f, k_fl, k_rl (physics.md 5)",
        "links, constraints and elements given in the scenario",
        "undriven axle",
        "Mitsubishi AYC: two clutched aux links on the right half-axle (physics.md 2.1)",
        "Magna twin-clutch: a clutched overdrive on each side (physics.md 2.2)",
        "ZF: a braked planetary multiplier on each side (physics.md 2.3)",
        "control-motor superposition TVD, one ratio G (physics.md 4.2)",
        "electronically controlled limited-slip differential (clutch pack between the side gears)"};
    for (int k = 0; k < TVSIM__MECH_COUNT; k++) {
        tvsim__mechanism_params p;
        tvsim__mechanism_defaults((tvsim__mechanism)k, &p);
        cJSON *o = cJSON_AddObjectToObject(mechs, tvsim__mechanism_name((tvsim__mechanism)k));
        cJSON_AddStringToObject(o, "doc", docs[k]);
        int n_act = 0;
        const tvsim__actuator_def *act = tvsim__mechanism_actuators((tvsim__mechanism)k, &n_act);
        cJSON *acts = cJSON_AddObjectToObject(o, "actuators");
        for (int i = 0; i < n_act; i++) {
            cJSON *a = cJSON_AddObjectToObject(acts, act[i].name);
            cJSON_AddStringToObject(a, "unit", act[i].unit);
            cJSON_AddNumberToObject(a, "min", act[i].signed_command ? -act[i].max : 0.0);
            cJSON_AddNumberToObject(a, "max", act[i].max);
            cJSON_AddStringToObject(a, "doc", act[i].doc);
        }
        cJSON *pp = cJSON_AddObjectToObject(o, "params");
        if (k == TVSIM__MECH_IN_WHEEL) {
            param(pp, "motor_ratio", p.in_wheel_ratio, "1", "rotor speed / wheel speed");
            continue;
        }
        if (k == TVSIM__MECH_CUSTOM || k == TVSIM__MECH_NONE) continue;
        param(pp, "case_inertia", p.case_inertia, "kg*m^2", "case and lumped input side");
        param(pp, "side_gear_inertia", p.side_gear_inertia, "kg*m^2", "added to each wheel link");
        param(pp, "final_drive_ratio", p.final_drive_ratio, "1", "rig input shaft / case speed");
        if (k == TVSIM__MECH_NTU) {
            param(pp, "pinion_inertia", p.pinion_inertia, "kg*m^2", "I3, compound pinion");
            param(pp, "tv_gear_inertia", p.tv_gear_inertia, "kg*m^2", "I4, each TV gear");
            param(pp, "r", p.r, "m", "side gear radius");
            param(pp, "r3", p.r3, "m", "inner differential gear radius");
            param(pp, "R3", p.big_r3, "m", "outer differential gear radius");
            param(pp, "R4", p.big_r4, "m", "torque-vectoring gear radius");
            cJSON_AddStringToObject(pp, "brake_model",
                                    "prescribed | friction (default prescribed)");
            cJSON_AddStringToObject(pp, "brake_side", "left | right (default left)");
        } else if (k == TVSIM__MECH_AYC) {
            param(pp, "u1", p.u1, "1", "aux 1 overdrive, omega_1 = u1 omega_H (> 1)");
            param(pp, "u2", p.u2, "1", "aux 2 underdrive, omega_2 = omega_H / u2 (> 1)");
            param(pp, "aux_inertia", p.aux_inertia, "kg*m^2", "each aux link");
        } else if (k == TVSIM__MECH_MAGNA) {
            param(pp, "u_diff", p.u_diff, "1", "aux link at omega_H / u_diff");
            param(pp, "u_clutch", p.u_clutch, "1",
                  "clutch plate at omega_k / u_clutch; overdrive u_clutch / u_diff");
            param(pp, "aux_inertia", p.aux_inertia, "kg*m^2", "each aux link");
        } else if (k == TVSIM__MECH_ZF) {
            param(pp, "k", p.k, "1", "basic ratio: braked-member overdrive at lock (< 1)");
            param(pp, "aux_inertia", p.aux_inertia, "kg*m^2", "each braked member");
        } else if (k == TVSIM__MECH_SUPERPOSITION) {
            param(pp, "ratio", p.superposition_ratio, "1", "G: omega_M = (G/2)(omega_L - omega_R)");
            param(pp, "control_motor_inertia", p.control_motor_inertia, "kg*m^2",
                  "control motor rotor");
            param(pp, "control_max_torque", p.control_max_torque, "N*m", "[H] Table 2: 40");
            param(pp, "control_max_speed", p.control_max_speed, "rad/s", "[H] Table 2: 1050 rpm");
            param(pp, "control_max_power", p.control_max_power, "W", "[H] Table 2: 2 kW");
        }
    }
    /* Controllers and manoeuvres: what /controller and /driver/manoeuvre take. */
    cJSON *ctrl = cJSON_AddObjectToObject(root, "controllers");
    cJSON *modes = cJSON_AddArrayToObject(ctrl, "modes");
    static const char *const mode_names[] = {"off", "yaw_rate", "sideslip"};
    for (int i = 0; i < 3; i++)
        cJSON_AddItemToArray(modes, cJSON_CreateString(mode_names[i]));
    cJSON *cp = cJSON_AddObjectToObject(ctrl, "params");
    /* The defaults are the scenario's own (one source: tvsim__scenario_defaults). */
    tvsim_scenario *sc = malloc(sizeof *sc);
    if (sc) {
        tvsim__scenario_defaults(sc);
        const tvsim__controller_def *c = &sc->controller;
        param(cp, "yaw_gain", c->yaw_gain, "1",
              "K: gamma* = K gamma_ss(delta, V), |gamma*| <= mu g / V");
        param(cp, "kp", c->kp, "N*m/(rad/s)", "yaw-rate P gain (input yaw_kp)");
        param(cp, "ki", c->ki, "N*m/rad", "yaw-rate I gain (input yaw_ki)");
        param(cp, "beta_kp", c->beta_kp, "N*m/rad", "sideslip P gain (input beta_kp)");
        param(cp, "beta_ki", c->beta_ki, "N*m/(rad*s)", "sideslip I gain (input beta_ki)");
        param(cp, "mz_max", c->mz_max, "N*m", "limit of the demanded yaw moment");
        param(cp, "sample_rate", c->sample_rate, "Hz", "ECU mode; 0 = continuous");
        param(cp, "speed_kp", c->speed_kp, "N*m/(m/s)", "speed PI P gain");
        param(cp, "speed_ki", c->speed_ki, "N*m/m", "speed PI I gain");
        free(sc);
    }
    cJSON *man = cJSON_AddObjectToObject(root, "manoeuvres");
    static const struct {
        const char *name, *doc;
    } mans[] = {
        {"step_steer",
         "ISO 7401 step steer: speed, lateral_acceleration or steer, start, rise_time"},
        {"sine_with_dwell", "FMVSS 126: speed, amplitude_scale x steer at 0.3 g, frequency, dwell"},
        {"double_lane_change", "ISO 3888-2: speed, vehicle_width, preview, approach"},
        {"steady_state_circular", "ISO 4138 constant radius: radius, speed, end_speed, speed_rate"},
        {"split_mu_acceleration", "full throttle on mu_left / mu_right from speed"}};
    for (size_t i = 0; i < sizeof mans / sizeof mans[0]; i++)
        cJSON_AddStringToObject(man, mans[i].name, mans[i].doc);
    char *text = cJSON_Print(root);
    cJSON_Delete(root);
    return text;
}
