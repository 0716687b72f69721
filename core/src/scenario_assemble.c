/* Assembly: the scenario's definitions become one driveline network (physics.md
 * §1): the wheel links, each axle's mechanism from mechanism.c's parts, the
 * centre unit, the drive motor(s) and the four service brakes. */
#include <stdio.h>
#include <string.h>

#include "scenario.h"

const char *const tvsim__axle_prefix[2] = {"front_", "rear_"};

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
        snprintf(name, sizeof name, "%s%s", both ? tvsim__axle_prefix[a] : "", act[k].name);
        signals[k] = tvsim__scenario_add_input(
            sc, name, act[k].unit, act[k].signed_command ? -act[k].max : 0.0, act[k].max);
        if (signals[k] < 0)
            return tvsim__jv_fail(jv, "/driveline", "too many inputs (at most %d)",
                                  TVSIM__MAX_SIGNALS);
    }
    return 0;
}

/* In a car the case is only the case: the paper's 2 kg*m^2 for the NTU rig
 * includes its powertrain, which the vehicle lumps from the motor instead. */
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
        e->signal = tvsim__scenario_signal_index(sc, "coupling");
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

int tvsim__scenario_axle_inputs(tvsim__jv *jv, tvsim_scenario *sc)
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

int tvsim__scenario_assemble(tvsim_scenario *sc, const cJSON *custom, tvsim__jv *jv)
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
        if (tvsim__scenario_parse_custom(jv, custom, sc)) return -1;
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
                                  sc->axle_signals[a], both ? tvsim__axle_prefix[a] : "",
                                  &axle_case[a], err) != TVSIM_OK) {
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
    /* A superposition TVD's control motor takes the control motor's losses. */
    for (int k = 0; k < dl->n_elements; k++)
        if (dl->elements[k].kind == TVSIM__ELEM_MOTOR &&
            dl->elements[k].role == TVSIM__ROLE_ACTUATOR)
            dl->elements[k].losses = 2;
    return 0;
}
