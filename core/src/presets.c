/* Built-in vehicles and mechanism defaults (physics.md §2.4, §3.4, §4.1). */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "params.h"
#include "tvsim/json.h"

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
    /* The rows' defaults: [C] Table 2 for the NTU unit, [H] Table 2 and §4.1
     * for the superposition TVD; [A] gives no ratios, so about 10 % overdrive
     * (physics.md §2.1-2.3). */
    memset(p, 0, sizeof *p);
    tvsim__params_defaults(&tvsim__section_mechanism, (int)mech, p);
}

const char *tvsim__mechanism_name(tvsim__mechanism mech)
{
    return (unsigned)mech < TVSIM__MECH_COUNT ? tvsim__mechanism_names[mech] : "?";
}

/* ------------------------------------------------------------------------- */
/* tvsim presets: every built-in with its parameters, units and defaults.    */

/* Every built-in with its parameters as the rows describe them (params.h):
 * default (the preset's value where there is a preset), unit, range and doc. */
char *tvsim_presets_json(void)
{
    cJSON *root = cJSON_CreateObject();
    cJSON *vehicles = cJSON_AddObjectToObject(root, "vehicles");
    for (size_t i = 0; tvsim__vehicle_preset_names(i); i++) {
        tvsim__vehicle_def v;
        tvsim__vehicle_preset(tvsim__vehicle_preset_names(i), &v);
        cJSON *o = cJSON_AddObjectToObject(vehicles, v.preset);
        tvsim__params_json(o, &tvsim__section_vehicle, -1, &v, NULL);
        tvsim__params_json(cJSON_AddObjectToObject(o, "motor"), &tvsim__section_motor,
                           TVSIM__MOTOR_MAIN, &v.motor, NULL);
        cJSON *tf = cJSON_AddObjectToObject(o, "tire_front");
        tvsim__params_json(tf, &tvsim__section_tire, -1, &v.tire_front, NULL);
        cJSON *tr = cJSON_AddObjectToObject(o, "tire_rear");
        tvsim__params_json(tr, &tvsim__section_tire, -1, &v.tire_rear, NULL);
    }
    cJSON *tires = cJSON_AddObjectToObject(root, "tires");
    tvsim_tire_params t = tvsim_default_tire_params();
    for (int m = 0; m < 2; m++) {
        t.model = m ? TVSIM_TIRE_LINEAR : TVSIM_TIRE_MAGIC_FORMULA;
        cJSON *o = cJSON_AddObjectToObject(tires, m ? "linear" : "magic_formula");
        tvsim__params_json(o, &tvsim__section_tire, -1, &t, NULL);
    }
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
        tvsim__params_json(cJSON_AddObjectToObject(o, "params"), &tvsim__section_mechanism, k, &p,
                           NULL);
    }
    /* Controllers: the modes a client can choose (/controller/mode) and every
     * parameter with its unit, range and default (the scenario's own). */
    cJSON *ctrl = cJSON_AddObjectToObject(root, "controllers");
    cJSON *modes = cJSON_AddArrayToObject(ctrl, "modes");
    const tvsim__param *mode_row = tvsim__param_find(&tvsim__section_controller, "mode");
    for (int i = 0; mode_row->choices[i]; i++)
        cJSON_AddItemToArray(modes, cJSON_CreateString(mode_row->choices[i]));
    cJSON *cp = cJSON_AddObjectToObject(ctrl, "params");
    tvsim__params_json(cp, &tvsim__section_controller, -1, NULL, NULL);
    cJSON_DeleteItemFromObjectCaseSensitive(cp, "mode");
    tvsim__params_json(cp, &tvsim__section_speed, -1, NULL, "speed_");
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
    char *text = tvsim_json_print(root, 1);
    cJSON_Delete(root);
    return text;
}
