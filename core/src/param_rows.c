/* The parameter tables: one row per field of the scenario document
 * (docs/scenario.md "Fields" is generated from these rows; params.h says what
 * each column means). Ranges are the validator's; defaults are the engine's.
 * To add a parameter: add its row here, give it a place in its struct, and use
 * it in the physics (CONTRIBUTING.md, "Adding a parameter"). */
#include <stddef.h>

#include "params.h"

#define COUNT(a) ((int)(sizeof(a) / sizeof((a)[0])))
#define GT       TVSIM__JV_GT
#define LT       TVSIM__JV_LT
#define WHOLE    TVSIM__JV_INT
#define BYCODE   TVSIM__P_BYCODE
#define NOPRESET TVSIM__P_NOPRESET

/* A number member of struct st. */
#define NUM(k, st, f, lo, hi, fl, u, d, text)                                                      \
    {                                                                                              \
        .key = k, .type = TVSIM__P_NUMBER, .offset = offsetof(st, f), .min = lo, .max = hi,        \
        .flags = fl, .unit = u, .def = d, .doc = text                                              \
    }
#define ENUM(k, st, f, list, d, text)                                                              \
    {                                                                                              \
        .key = k, .type = TVSIM__P_ENUM, .offset = offsetof(st, f), .choices = list, .def = d,     \
        .doc = text                                                                                \
    }
#define BOOL(k, st, f, d, text)                                                                    \
    {                                                                                              \
        .key = k, .type = TVSIM__P_BOOL, .offset = offsetof(st, f), .min = 0, .max = 1,            \
        .unit = "1", .def = d, .doc = text                                                         \
    }
#define OBJECT(k, text)                                                                            \
    {                                                                                              \
        .key = k, .type = TVSIM__P_OBJECT, .flags = BYCODE, .doc = text                            \
    }
/* An input's time table (docs/scenario.md "Time tables"): sig is its index. */
#define TABLE(k, sig, lo, hi, u, d, text)                                                          \
    {                                                                                              \
        .key = k, .type = TVSIM__P_TABLE, .offset = sig, .min = lo, .max = hi, .unit = u,          \
        .def = d, .doc = text                                                                      \
    }

#define MECH(m)   (1u << TVSIM__MECH_##m)
#define ALL_MECHS ((1u << TVSIM__MECH_COUNT) - 1u)
#define CASED     (ALL_MECHS & ~(MECH(IN_WHEEL) | MECH(NONE) | MECH(CUSTOM)))
#define LOSSY     (MECH(NTU) | MECH(AYC) | MECH(MAGNA) | MECH(ZF) | MECH(SUPERPOSITION))
#define MAN(m)    (1u << TVSIM__MANOEUVRE_##m)

typedef tvsim_scenario sc_t;
typedef tvsim__solver_def solver_t;
typedef tvsim__vehicle_def vehicle_t;
typedef tvsim_tire_params tire_t;
typedef tvsim__motor_def motor_t;
typedef tvsim__mechanism_params mech_t;
typedef tvsim__controller_def ctrl_t;
typedef tvsim__manoeuvre_def man_t;

static const char *const modes[] = {"vehicle", "rig", NULL};
static const char *const body_models[] = {"two_track", "single_track", NULL};
static const char *const axles[] = {"front", "rear", NULL};
const char *const tvsim__mechanism_names[] = {"open",   "locked",        "ntu",  "in_wheel",
                                              "custom", "none",          "ayc",  "magna",
                                              "zf",     "superposition", "elsd", NULL};

/* ------------------------------------------------------------------------- */
/* The document                                                              */

static const tvsim__param root_rows[] = {
    {.key = "name",
     .type = TVSIM__P_STRING,
     .offset = offsetof(sc_t, name),
     .size = 128,
     .def_text = "unnamed",
     .doc = "the scenario's name (CLI output, server)"},
    {.key = "description",
     .type = TVSIM__P_STRING,
     .offset = offsetof(sc_t, description),
     .size = 2048,
     .def_text = "",
     .doc = "free text; not used"},
    ENUM("mode", sc_t, mode, modes, 0,
         "a car on a road, or a driveline on a test rig ([Rig mode](#rig-mode))"),
    ENUM("model", sc_t, body, body_models, 0,
         "the planar two-track body with tyres and driveline, or the linear single-track "
         "reference ([Single-track model](#single-track-model)); rig mode allows only "
         "`two_track`"),
    NUM("duration", sc_t, duration, 0, 36000, GT, "s", 10,
        "how long `tvsim run` and the batch runner simulate; a session itself can be advanced "
        "to any time"),
    OBJECT("output", "[Output](#output)"),
    OBJECT("solver", "[Solver options](#solver-options)"),
    {.key = "vehicle",
     .type = TVSIM__P_SPECIAL,
     .flags = BYCODE,
     .type_text = "string or object",
     .def_text = "`\"generic_sedan\"`",
     .doc = "a preset name or an object ([Vehicle](#vehicle))"},
    OBJECT("road", "[Road](#road)"),
    OBJECT("driveline", "[Driveline](#driveline)"),
    OBJECT("driver", "[Driver](#driver)"),
    OBJECT("rig", "[Rig](#rig)"),
    OBJECT("actuators", "[Actuators](#actuators)"),
    OBJECT("controller", "[Controller](#controller)"),
};

static const tvsim__param output_rows[] = {
    NUM("rate", sc_t, sample_rate, 0, 1e5, GT, "Hz", 100,
        "sample rate: samples at t = k / rate, k = 0, 1, … (the CLI's `--rate` overrides it)"),
};

static const char *const methods[] = {"bdf", "adams", NULL};
static const char *const output_modes[] = {"interpolated", "exact", NULL};
static const tvsim__param solver_rows[] = {
    ENUM("method", solver_t, adams, methods, 0,
         "CVODE's BDF (stiff; the default) or Adams–Moulton; both with Newton iteration and the "
         "dense linear solver"),
    NUM("rtol", solver_t, rtol, 1e-13, 1e-2, 0, "1", 1e-5, "relative tolerance"),
    NUM("atol", solver_t, atol, 1e-14, 1.0, 0, "rad/s, m/s", 1e-6,
        "absolute tolerance on speeds; other states are scaled from it ([Solver](#solver))"),
    NUM("max_step", solver_t, max_step, 0, 100, 0, "s", 0, "largest internal step; 0 = no limit"),
    {.key = "max_steps",
     .type = TVSIM__P_LONG,
     .offset = offsetof(solver_t, max_steps),
     .min = 10,
     .max = 1e8,
     .unit = "1",
     .def = 100000,
     .doc = "most internal steps between two outputs (CVODE `mxstep`)"},
    ENUM("output", solver_t, exact_output, output_modes, 0,
         "how samples are made: `interpolated` evaluates the channels at a few points of each "
         "solver step and interpolates between them, exactly where it matters "
         "([Solver](#solver)); `exact` evaluates the model at every sample time"),
};

/* ------------------------------------------------------------------------- */
/* Vehicle, tyres, motors: defaults from the preset (presets.c)              */

static const tvsim__param vehicle_rows[] = {
    {.key = "preset",
     .type = TVSIM__P_STRING,
     .offset = offsetof(vehicle_t, preset),
     .size = TVSIM__NAME_MAX,
     .flags = BYCODE | NOPRESET,
     .def_text = "generic_sedan",
     .type_text = "string",
     .doc = "the starting point: `toyota_new_ev`, `toyota_conventional`, `awd_1700`, "
            "`generic_sedan` ([Vehicle presets](#vehicle-presets)); applied first"},
    NUM("mass", vehicle_t, mass, 0, 1e5, GT, "kg", 0, "total mass m, sprung and unsprung"),
    NUM("yaw_inertia", vehicle_t, yaw_inertia, 0, 1e6, GT, "kg*m^2", 0,
        "yaw moment of inertia I_z about the CG"),
    NUM("wheelbase", vehicle_t, wheelbase, 0.5, 20, 0, "m", 0, "wheelbase l"),
    NUM("front_weight_fraction", vehicle_t, front_weight_fraction, 0.05, 0.95, 0, "1", 0,
        "static front axle load / total load; places the CG: a_f = l·(1 − fraction) behind the "
        "front axle"),
    NUM("cg_height", vehicle_t, cg_height, 0, 5, 0, "m", 0,
        "CG height h (load transfer; also the height at which aero drag acts)"),
    NUM("track_front", vehicle_t, track_front, 0.3, 5, 0, "m", 0, "front tread w_F"),
    NUM("track_rear", vehicle_t, track_rear, 0.3, 5, 0, "m", 0, "rear tread w_R"),
    NUM("drag_area", vehicle_t, drag_area, 0, 20, 0, "m^2", 0,
        "C_d·A; drag F = ½ ρ C_d A v_x\\|v_x\\|"),
    NUM("air_density", vehicle_t, air_density, 0, 5, 0, "kg/m^3", 0, "air density ρ"),
    NUM("wheel_inertia", vehicle_t, wheel_inertia, 0, 100, GT, "kg*m^2", 0,
        "each wheel's spin inertia with hub, disc and half-shaft (side gears come from the "
        "mechanism)"),
    NUM("roll_stiffness_front", vehicle_t, roll_stiffness_front, 0, 1, 0, "1", 0,
        "χ_F, the front axle's share of the lateral load transfer"),
    NUM("load_transfer_tau", vehicle_t, load_transfer_tau, 1e-4, 10, 0, "s", 0,
        "time constant of the first-order filter on a_x, a_y used for load transfer"),
    {.key = "ackermann",
     .type = TVSIM__P_BOOL,
     .offset = offsetof(vehicle_t, ackermann),
     .min = 0,
     .max = 1,
     .flags = NOPRESET,
     .doc = "true: Ackermann front steer (inner wheel steers more); false: both front wheels "
            "at the commanded angle"},
    NUM("max_steer", vehicle_t, max_steer, 0, 1.2, GT, "rad", 0,
        "road-wheel angle limit; `steer` is clipped to ±max_steer"),
    NUM("max_brake_torque", vehicle_t, max_brake_torque, 0, 1e5, 0, "N*m", 0,
        "**documentation only**: not applied (the `brake` input is limited by its own range, "
        "10⁵ N·m)"),
    NUM("brake_front_share", vehicle_t, brake_front_share, 0, 1, 0, "1", 0,
        "front axle's share of the service brake torque"),
    OBJECT("tire", "[tyre fields](#tyre-fields), applied to both axles"),
    OBJECT("tire_front", "[tyre fields](#tyre-fields), front axle only (after `tire`)"),
    OBJECT("tire_rear", "[tyre fields](#tyre-fields), rear axle only (after `tire`)"),
    OBJECT("motor", "[motor fields](#motor-fields): the central drive motor, or each of the "
                    "four in-wheel motors"),
    OBJECT("control_motor", "`loss_model`, `pmsm` and `efficiency_map` only: the losses of a "
                            "`superposition` TVD's control motor"),
};

static const char *const tire_models[] = {"magic_formula", "linear", "mf_tir", NULL};
static const tvsim__param tire_rows[] = {
    ENUM("model", tire_t, model, tire_models, 0,
         "Pacejka Magic Formula with combined slip, linear (no saturation), or the Magic "
         "Formula 5.2/6.1/6.2 of a .tir file (`tir` or `tir_file`; [docs/tyres.md](tyres.md))"),
    {.key = "tir",
     .type = TVSIM__P_SPECIAL,
     .flags = BYCODE | NOPRESET,
     .type_text = "string",
     .def_text = "–",
     .doc = "`mf_tir`: the text of a TYDEX/TNO .tir property file (at most 1 MiB); its "
            "UNLOADED_RADIUS sets `radius`, its QSY* (if any) the rolling resistance"},
    {.key = "tir_file",
     .type = TVSIM__P_SPECIAL,
     .flags = BYCODE | NOPRESET,
     .type_text = "string",
     .def_text = "–",
     .doc = "`mf_tir`, CLI only: a .tir file's path, relative to the scenario file; the server "
            "refuses it (send the text in `tir`)"},
    NUM("cornering_stiffness", tire_t, cornering_stiffness, 0, 100, GT, "1/rad", 16.1,
        "C_α/F_z: dF_y/dα per unit load at zero slip ([H] Table 1 normalised CP)"),
    NUM("longitudinal_stiffness", tire_t, longitudinal_stiffness, 0, 200, GT, "1", 20,
        "C_κ/F_z: dF_x/dκ per unit load at zero slip"),
    NUM("mu", tire_t, mu, 0, 3, GT, "1", 1.0, "tyre peak friction coefficient on a μ = 1 road"),
    NUM("shape_lat", tire_t, shape_lat, 1, 2, GT, "1", 1.3,
        "MF shape factor C_y (> 1 gives a peak)"),
    NUM("curvature_lat", tire_t, curvature_lat, -10, 0.99, 0, "1", -0.5, "MF curvature factor E_y"),
    NUM("shape_long", tire_t, shape_long, 1, 2, GT, "1", 1.65, "MF shape factor C_x"),
    NUM("curvature_long", tire_t, curvature_long, -10, 0.99, 0, "1", 0, "MF curvature factor E_x"),
    NUM("relaxation_lat", tire_t, relaxation_lat, 0, 5, 0, "m", 0.4,
        "lateral relaxation length σ_y; 0 = none"),
    NUM("relaxation_long", tire_t, relaxation_long, 0, 5, 0, "m", 0,
        "longitudinal relaxation length σ_x; 0 = none, the default"),
    NUM("radius", tire_t, radius, 0.05, 2, 0, "m", 0.32, "effective rolling radius r"),
    NUM("rolling_resistance", tire_t, rolling_resistance, 0, 0.1, 0, "1", 0.010,
        "rolling resistance coefficient μ_r"),
};

#define MAIN_MOTOR (1u << TVSIM__MOTOR_MAIN)
static const char *const motor_variants[] = {"motor", "control_motor", NULL};
static const char *const loss_models[] = {"none", "pmsm", "map", NULL};
static const tvsim__param motor_rows[] = {
    {.key = "max_torque",
     .type = TVSIM__P_NUMBER,
     .offset = offsetof(motor_t, max_torque),
     .min = 0,
     .max = 1e5,
     .flags = GT,
     .unit = "N*m",
     .used_by = MAIN_MOTOR,
     .doc = "rotor torque limit \\|T\\| ≤ T_max"},
    {.key = "max_speed",
     .type = TVSIM__P_NUMBER,
     .offset = offsetof(motor_t, max_speed),
     .min = 0,
     .max = 1e5,
     .flags = GT,
     .unit = "rad/s",
     .used_by = MAIN_MOTOR,
     .doc = "rotor speed limit; motoring torque tapers linearly to 0 over the last 2 % below it"},
    {.key = "max_power",
     .type = TVSIM__P_NUMBER,
     .offset = offsetof(motor_t, max_power),
     .min = 0,
     .max = 1e7,
     .flags = GT,
     .unit = "W",
     .used_by = MAIN_MOTOR,
     .doc = "\\|T·ω\\| ≤ P_max"},
    {.key = "rotor_inertia",
     .type = TVSIM__P_NUMBER,
     .offset = offsetof(motor_t, rotor_inertia),
     .min = 0,
     .max = 100,
     .unit = "kg*m^2",
     .used_by = MAIN_MOTOR,
     .doc = "rotor inertia; lumped into the driven link as J_rotor·i²"},
    {.key = "gear_ratio",
     .type = TVSIM__P_NUMBER,
     .offset = offsetof(motor_t, gear_ratio),
     .min = 0,
     .max = 100,
     .flags = GT,
     .unit = "1",
     .used_by = MAIN_MOTOR,
     .doc = "central motor: rotor speed / case speed (the torque on the case is gear_ratio·T). "
            "Not used by in-wheel motors (they use `driveline.params.motor_ratio`)"},
    {.key = "loss_model",
     .type = TVSIM__P_ENUM,
     .offset = offsetof(motor_t, loss_model),
     .choices = loss_models,
     .flags = NOPRESET,
     .doc = "the electrical losses that the battery energy adds to the motor power (physics.md "
            "§4.4)"},
    OBJECT("pmsm", "PMSM parameters ([below](#motor-fields))"),
    {.key = "efficiency_map",
     .type = TVSIM__P_SPECIAL,
     .flags = BYCODE,
     .type_text = "object",
     .doc = "`{\"speed\": [rad/s...], \"torque\": [N·m...], \"efficiency\": [[...], ...]}`: one "
            "row per speed, one value in (0, 1] per torque, bilinear in \\|speed\\| and "
            "\\|torque\\|, clamped to the grid (at most 32 × 32). Motoring draws P/η, generating "
            "returns P·η. Required with `\"loss_model\": \"map\"`"},
};

static const tvsim__param pmsm_rows[] = {
    {.key = "pole_pairs",
     .type = TVSIM__P_NUMBER,
     .offset = offsetof(tvsim_pmsm, pole_pairs),
     .min = 1,
     .max = 50,
     .flags = WHOLE,
     .unit = "1",
     .doc = "p_n"},
    NUM("flux", tvsim_pmsm, flux, 0, 10, GT, "Wb", 0,
        "ψ_a, the magnet flux linkage; sized for 250 A at the torque limit by default"),
    NUM("resistance", tvsim_pmsm, resistance, 0, 10, 0, "ohm", 0,
        "R_a; sized for copper losses near 4 % of the rated power by default"),
    NUM("inductance_q", tvsim_pmsm, inductance_q, 0, 1, 0, "H", 0, "L_q"),
    NUM("iron_resistance", tvsim_pmsm, iron_resistance, 0, 1e6, GT, "ohm", 0,
        "R_c, the iron-loss resistance"),
    NUM("inverter_drop", tvsim_pmsm, inverter_drop, 0, 100, 0, "V", 0,
        "κ in L_Inv = κ·I_a ([H] eq. 12)"),
};

/* ------------------------------------------------------------------------- */
/* Road, driveline, mechanisms                                               */

static const tvsim__param road_rows[] = {
    {.key = "mu",
     .type = TVSIM__P_SPECIAL,
     .flags = BYCODE,
     .min = 0,
     .max = 3,
     .unit = "1",
     .def = 1,
     .type_text = "number or array of 4 numbers",
     .doc = "road friction per wheel: one number for all, or `[fl, fr, rl, rr]` (split-μ), each "
            "in [0, 3]. Multiplied by the `mu` input; the tyre's peak force is D = tire.mu · road "
            "μ · mu(t) · F_z"},
};

static const tvsim__param driveline_rows[] = {
    {.key = "mechanism",
     .type = TVSIM__P_ENUM,
     .offset = offsetof(sc_t, mechanism),
     .choices = tvsim__mechanism_names,
     .flags = BYCODE,
     .doc = "the axle mechanism ([Mechanisms](#mechanisms))"},
    {.key = "axle",
     .type = TVSIM__P_ENUM,
     .offset = offsetof(sc_t, driven_axle),
     .choices = axles,
     .def = 1,
     .flags = BYCODE,
     .doc = "the axle the mechanism sits on. Vehicle mode and built-in axle mechanisms only: an "
            "error in rig mode, with `in_wheel` and with `custom`"},
    OBJECT("params", "the mechanism's parameters ([below](#mechanism-parameters))"),
    {.key = "links",
     .type = TVSIM__P_SPECIAL,
     .flags = BYCODE,
     .type_text = "array",
     .doc = "`custom` only ([Custom mechanisms](#custom-mechanisms))"},
    {.key = "constraints",
     .type = TVSIM__P_SPECIAL,
     .flags = BYCODE,
     .type_text = "array",
     .doc = "`custom` only"},
    {.key = "elements",
     .type = TVSIM__P_SPECIAL,
     .flags = BYCODE,
     .type_text = "array",
     .doc = "`custom` only"},
    {.key = "input",
     .type = TVSIM__P_STRING,
     .flags = BYCODE,
     .size = TVSIM__NAME_MAX,
     .def_text = "case",
     .doc = "`custom` only: the link the drive acts on"},
    OBJECT("front", "per-axle form: the front axle's mechanism ([below](#driveline))"),
    OBJECT("rear", "per-axle form: the rear axle's mechanism"),
    OBJECT("centre", "per-axle form: how the drive reaches the two axles"),
};

/* /driveline/front and /driveline/rear. */
static const tvsim__param axle_rows[] = {
    {.key = "mechanism",
     .type = TVSIM__P_ENUM,
     .flags = BYCODE,
     .choices = tvsim__mechanism_names,
     .doc = "any built-in except `in_wheel` and `custom`, which describe the whole driveline"},
    OBJECT("params", "as in the single-axle form"),
};

static const char *const centre_types[] = {"differential", "locked", "coupling", NULL};
static const tvsim__param centre_rows[] = {
    ENUM("type", sc_t, centre_type, centre_types, 0,
         "`differential`: a centre differential; `locked`: both axle cases turn together; "
         "`coupling`: the drive goes to the primary axle, and a clutch (the `coupling` input, "
         "N·m capacity) joins its case to the other axle's case"),
    {.key = "front_share",
     .type = TVSIM__P_NUMBER,
     .offset = offsetof(sc_t, centre_front_share),
     .min = 0,
     .max = 1,
     .flags = GT | LT,
     .unit = "1",
     .def_text = "`vehicle.front_weight_fraction`",
     .doc = "the differential's front share of the drive torque (row s·ω_F,case + (1 − s)·ω_R,case "
            "− ω_centre = 0, so the front case gets s·T)"},
    NUM("inertia", sc_t, centre_inertia, 0, 100, 0, "kg*m^2", 0,
        "the centre differential's case (`centre_case` link; the drive motor's rotor inertia is "
        "added to it)"),
    ENUM("primary", sc_t, coupling_primary, axles, 0,
         "the axle a coupling's motor drives directly"),
};

static const char *const brake_models[] = {"prescribed", "friction", NULL};
static const char *const sides[] = {"left", "right", NULL};
static const tvsim__param mechanism_rows[] = {
    {.key = "case_inertia",
     .type = TVSIM__P_NUMBER,
     .offset = offsetof(mech_t, case_inertia),
     .min = 0,
     .max = 1000,
     .unit = "kg*m^2",
     .def = 0.1,
     .used_by = CASED,
     .variant_def = {{MECH(NTU), 2.0}},
     .doc = "J of the case link, with the input side lumped in (rig: J_H += i_FD²·J_in, "
            "physics.md §1). The NTU default is [C] Table 2's I = 2 kg·m² \"carrier + "
            "powertrain\", a rig value; in a car the case is 0.1 unless given (the motor's rotor "
            "is added on top)"},
    {.key = "side_gear_inertia",
     .type = TVSIM__P_NUMBER,
     .offset = offsetof(mech_t, side_gear_inertia),
     .min = 0,
     .max = 100,
     .unit = "kg*m^2",
     .used_by = CASED,
     .doc = "added to each wheel link of the axle"},
    {.key = "final_drive_ratio",
     .type = TVSIM__P_NUMBER,
     .offset = offsetof(mech_t, final_drive_ratio),
     .min = 0,
     .max = 100,
     .flags = GT,
     .unit = "1",
     .def = 1,
     .used_by = CASED | MECH(CUSTOM),
     .doc = "i_FD = input shaft speed / case speed; **rig mode only** (the case gets "
            "i_FD·input_torque). In vehicle mode the motor's `gear_ratio` is the ratio"},
    {.key = "motor_ratio",
     .type = TVSIM__P_NUMBER,
     .offset = offsetof(mech_t, in_wheel_ratio),
     .min = 0,
     .max = 100,
     .flags = GT,
     .unit = "1",
     .def = 1,
     .used_by = MECH(IN_WHEEL),
     .doc = "rotor speed / wheel speed of each in-wheel motor (the wheel gets motor_ratio·T)"},
    {.key = "mesh_efficiency",
     .type = TVSIM__P_NUMBER,
     .offset = offsetof(mech_t, mesh_efficiency),
     .min = 0.5,
     .max = 1,
     .unit = "1",
     .def = 1,
     .used_by = LOSSY,
     .doc = "efficiency of each lossy gear mesh ([H] §4.3 eq. 6: 0.97); 1 = ideal ([Gear mesh "
            "losses](#gear-mesh-losses))"},
    {.key = "u1",
     .type = TVSIM__P_NUMBER,
     .offset = offsetof(mech_t, u1),
     .min = 1,
     .max = 3,
     .flags = GT,
     .unit = "1",
     .def = 1.1,
     .used_by = MECH(AYC),
     .doc = "overdrive of aux link 1: ω_1 = u1·ω_case"},
    {.key = "u2",
     .type = TVSIM__P_NUMBER,
     .offset = offsetof(mech_t, u2),
     .min = 1,
     .max = 3,
     .flags = GT,
     .unit = "1",
     .def = 1.1,
     .used_by = MECH(AYC),
     .doc = "underdrive of aux link 2: ω_2 = ω_case/u2"},
    {.key = "aux_inertia",
     .type = TVSIM__P_NUMBER,
     .offset = offsetof(mech_t, aux_inertia),
     .min = 0,
     .max = 10,
     .flags = GT,
     .unit = "kg*m^2",
     .def = 0.005,
     .used_by = MECH(AYC) | MECH(MAGNA) | MECH(ZF),
     .doc = "each aux link (AYC, Magna) or braked member (ZF)"},
    {.key = "u_diff",
     .type = TVSIM__P_NUMBER,
     .offset = offsetof(mech_t, u_diff),
     .min = 0.2,
     .max = 5,
     .unit = "1",
     .def = 1.0,
     .used_by = MECH(MAGNA),
     .doc = "first stage: the aux link turns at ω_case/u_diff"},
    {.key = "u_clutch",
     .type = TVSIM__P_NUMBER,
     .offset = offsetof(mech_t, u_clutch),
     .min = 0.2,
     .max = 5,
     .unit = "1",
     .def = 1.1,
     .used_by = MECH(MAGNA),
     .doc = "second stage: the clutch's axle-side plate turns at ω_wheel/u_clutch; the overdrive "
            "is u_clutch/u_diff, so it must exceed u_diff"},
    {.key = "k",
     .type = TVSIM__P_NUMBER,
     .offset = offsetof(mech_t, k),
     .min = 0,
     .max = 1,
     .flags = GT,
     .unit = "1",
     .def = 0.1,
     .used_by = MECH(ZF),
     .doc = "basic ratio of each planetary multiplier: the braked member's overdrive at brake "
            "lock"},
    {.key = "ratio",
     .type = TVSIM__P_NUMBER,
     .offset = offsetof(mech_t, superposition_ratio),
     .min = 0,
     .max = 100,
     .flags = GT,
     .unit = "1",
     .def = 10,
     .used_by = MECH(SUPERPOSITION),
     .doc = "G: ω_M = (G/2)(ω_L − ω_R)"},
    {.key = "control_motor_inertia",
     .type = TVSIM__P_NUMBER,
     .offset = offsetof(mech_t, control_motor_inertia),
     .min = 0,
     .max = 10,
     .flags = GT,
     .unit = "kg*m^2",
     .def = 0.002,
     .used_by = MECH(SUPERPOSITION),
     .doc = "control motor rotor"},
    {.key = "control_max_torque",
     .type = TVSIM__P_NUMBER,
     .offset = offsetof(mech_t, control_max_torque),
     .min = 0,
     .max = 1e4,
     .flags = GT,
     .unit = "N*m",
     .def = 40,
     .used_by = MECH(SUPERPOSITION),
     .doc = "control motor torque limit ([H] Table 2: 40)"},
    {.key = "control_max_speed",
     .type = TVSIM__P_NUMBER,
     .offset = offsetof(mech_t, control_max_speed),
     .min = 0,
     .max = 1e4,
     .flags = GT,
     .unit = "rad/s",
     .def = 1050.0 * 2.0 * TVSIM__PI / 60.0,
     .used_by = MECH(SUPERPOSITION),
     .doc = "control motor speed limit ([H] Table 2: 1050 rpm)"},
    {.key = "control_max_power",
     .type = TVSIM__P_NUMBER,
     .offset = offsetof(mech_t, control_max_power),
     .min = 0,
     .max = 1e6,
     .flags = GT,
     .unit = "W",
     .def = 2000,
     .used_by = MECH(SUPERPOSITION),
     .doc = "control motor power limit ([H] Table 2: 2 kW)"},
    {.key = "pinion_inertia",
     .type = TVSIM__P_NUMBER,
     .offset = offsetof(mech_t, pinion_inertia),
     .min = 0,
     .max = 100,
     .unit = "kg*m^2",
     .def = 0.01,
     .used_by = MECH(NTU),
     .doc = "I3, the compound pinion ([C] Table 2)"},
    {.key = "tv_gear_inertia",
     .type = TVSIM__P_NUMBER,
     .offset = offsetof(mech_t, tv_gear_inertia),
     .min = 0,
     .max = 100,
     .unit = "kg*m^2",
     .def = 0.01,
     .used_by = MECH(NTU),
     .doc = "I4, each torque-vectoring gear"},
    {.key = "r",
     .type = TVSIM__P_NUMBER,
     .offset = offsetof(mech_t, r),
     .min = 0,
     .max = 1,
     .flags = GT,
     .unit = "m",
     .def = 0.032,
     .used_by = MECH(NTU),
     .doc = "side gear radius"},
    {.key = "r3",
     .type = TVSIM__P_NUMBER,
     .offset = offsetof(mech_t, r3),
     .min = 0,
     .max = 1,
     .flags = GT,
     .unit = "m",
     .def = 0.025,
     .used_by = MECH(NTU),
     .doc = "inner differential gear radius (meshes with the side gears)"},
    {.key = "R3",
     .type = TVSIM__P_NUMBER,
     .offset = offsetof(mech_t, big_r3),
     .min = 0,
     .max = 1,
     .flags = GT,
     .unit = "m",
     .def = 0.05,
     .used_by = MECH(NTU),
     .doc = "outer differential gear radius (meshes with the TV gears)"},
    {.key = "R4",
     .type = TVSIM__P_NUMBER,
     .offset = offsetof(mech_t, big_r4),
     .min = 0,
     .max = 1,
     .flags = GT,
     .unit = "m",
     .def = 0.041,
     .used_by = MECH(NTU),
     .doc = "torque-vectoring gear radius"},
    {.key = "brake_model",
     .type = TVSIM__P_ENUM,
     .offset = offsetof(mech_t, brake_model),
     .choices = brake_models,
     .used_by = MECH(NTU),
     .doc = "the TV brake as [C]'s constant torque, or as a real friction brake ([NTU](#ntu-brake-"
            "tvd-ntu))"},
    {.key = "brake_side",
     .type = TVSIM__P_ENUM,
     .offset = offsetof(mech_t, brake_side),
     .choices = sides,
     .used_by = MECH(NTU),
     .doc = "which TV gear is braked; braking the left TV gear moves torque to the right wheel"},
};

/* ------------------------------------------------------------------------- */
/* Inputs: driver, rig, actuators (physics.md §1 inputs; docs "Inputs")      */

static const tvsim__param driver_rows[] = {
    NUM("initial_speed", sc_t, initial_speed, 0, 100, 0, "m/s", 20,
        "forward speed at t = 0, the driveline speeds consistent with its constraints (every "
        "wheel at v/r, or trimmed: `initial_trim`). The single-track model keeps this speed for "
        "the whole run and needs > 0.5 m/s"),
    BOOL("initial_trim", sc_t, initial_trim, 1,
         "true: a car that starts straight, unsteered and at >= 1 m/s starts trimmed: its wheel "
         "slips, filtered accelerations and relaxed slips where the inputs at t = 0 hold them "
         "([Initial state](#initial-state)); false: every wheel rolling at v/r, no slip"),
    TABLE("steer", TVSIM__SIG_STEER, -1.0, 1.0, "rad", 0,
          "front road-wheel angle (not the steering-wheel angle), limited to "
          "±`vehicle.max_steer`; + turns left"),
    TABLE("drive_torque", TVSIM__SIG_DRIVE_TORQUE, -1e5, 1e5, "N*m", 0,
          "drive motor torque command at the rotor (the sum over the four in-wheel motors); added "
          "to the throttle term"),
    TABLE("throttle", TVSIM__SIG_THROTTLE, 0.0, 1.0, "1", 0,
          "fraction of the motor torque limit: adds `throttle · max_torque` (central motor) or "
          "`throttle · 4 · max_torque` (four in-wheel motors, total) to the command"),
    TABLE("brake", TVSIM__SIG_BRAKE, 0.0, 1e5, "N*m", 0,
          "total service brake torque capacity of the four wheel brakes, shared front/rear by "
          "`vehicle.brake_front_share`, half to each wheel"),
    OBJECT("manoeuvre", "a standard manoeuvre with its driver model ([below](#driver)); not with "
                        "`/driver/steer` or `/driver/initial_speed` (the manoeuvre sets both)"),
};

static const tvsim__param rig_rows[] = {
    TABLE("input_torque", TVSIM__SIG_INPUT_TORQUE, -1e5, 1e5, "N*m", 0,
          "rig: torque on the input shaft; the case gets `final_drive_ratio · input_torque`"),
    TABLE("load_left", TVSIM__SIG_LOAD_LEFT, -1e5, 1e5, "N*m", 0,
          "rig: load torque on the left wheel, applied as −load (a positive load resists "
          "forward rotation; a constant torque, as in [C], not a friction)"),
    TABLE("load_right", TVSIM__SIG_LOAD_RIGHT, -1e5, 1e5, "N*m", 0,
          "rig: load torque on the right wheel, likewise"),
    NUM("initial_case_speed", sc_t, initial_case_speed, -1e4, 1e4, 0, "rad/s", 0,
        "case and wheel speed at t = 0 (the paper's rig starts from rest)"),
    {.key = "wheel_inertia_left",
     .type = TVSIM__P_NUMBER,
     .offset = offsetof(sc_t, rig_wheel_inertia),
     .min = 0,
     .max = 100,
     .flags = GT,
     .unit = "kg*m^2",
     .def = 0.1,
     .doc = "left wheel link (I2 in [C] Table 2)"},
    {.key = "wheel_inertia_right",
     .type = TVSIM__P_NUMBER,
     .offset = offsetof(sc_t, rig_wheel_inertia) + sizeof(double),
     .min = 0,
     .max = 100,
     .flags = GT,
     .unit = "kg*m^2",
     .def = 0.1,
     .doc = "right wheel link (I1)"},
};

/* The built-in actuator inputs; a mechanism's own inputs join them at parse time. */
static const tvsim__param actuator_rows[] = {
    TABLE("tv_brake", TVSIM__SIG_TV_BRAKE, 0.0, 1e4, "N*m", 0,
          "the NTU TVD's torque-vectoring brake (one driven axle): the prescribed torque T_b, or "
          "the friction brake's capacity"),
    {.key = "k_f",
     .type = TVSIM__P_TABLE,
     .offset = TVSIM__SIG_K_F,
     .min = 0,
     .max = 1,
     .unit = "1",
     .def = 0.5,
     .def_text = "`vehicle.front_weight_fraction`",
     .doc = "in-wheel motors: front axle's share of the total drive command ([K] eqs. 16–19)"},
    TABLE("k_fl", TVSIM__SIG_K_FL, 0.0, 1.0, "1", 0.5,
          "in-wheel motors: left wheel's share at the front"),
    TABLE("k_rl", TVSIM__SIG_K_RL, 0.0, 1.0, "1", 0.5,
          "in-wheel motors: left wheel's share at the rear"),
    TABLE("yaw_moment", TVSIM__SIG_YAW_MOMENT, -1e5, 1e5, "N*m", 0,
          "direct yaw moment N on the **single-track model only** (+ turns left); a table for it "
          "is an error with the two-track model, whose yaw moment comes from the tyre forces "
          "(physics.md §1b)"),
    TABLE("mu", TVSIM__SIG_MU, 0.0, 2.0, "1", 1,
          "road friction multiplier on all four wheels, on top of `road.mu` (a μ-jump, a patch "
          "of ice)"),
};

/* ------------------------------------------------------------------------- */
/* Controller (physics.md §4.6, §5) and manoeuvres (docs/kpi.md)             */

static const char *const ctrl_modes[] = {"off", "yaw_rate", "sideslip", NULL};
static const tvsim__param controller_rows[] = {
    ENUM("mode", ctrl_t, mode, ctrl_modes, 0,
         "what the yaw controller tracks: the yaw-rate reference, or zero sideslip (β = 0)"),
    {.key = "enabled",
     .type = TVSIM__P_BOOL,
     .offset = offsetof(ctrl_t, enabled),
     .min = 0,
     .max = 1,
     .unit = "1",
     .def = 1,
     .input = "controller_enable",
     .doc = "initial value of the live input `controller_enable`"},
    {.key = "yaw_gain",
     .type = TVSIM__P_NUMBER,
     .offset = offsetof(ctrl_t, yaw_gain),
     .min = 0,
     .max = 5,
     .unit = "1",
     .def = 1,
     .input = "yaw_gain",
     .doc = "K in the reference γ* = K·γ_ss(δ, V), γ_ss the single-track steady state for the "
            "current mean front steer angle and speed; γ* is limited to ±μ·g/V (μ: mean road μ "
            "of the four wheels × the rear tyre's mu)"},
    {.key = "kp",
     .type = TVSIM__P_NUMBER,
     .offset = offsetof(ctrl_t, kp),
     .min = 0,
     .max = 1e7,
     .unit = "N*m/(rad/s)",
     .def = 8000,
     .input = "yaw_kp",
     .doc = "yaw-rate P gain"},
    {.key = "ki",
     .type = TVSIM__P_NUMBER,
     .offset = offsetof(ctrl_t, ki),
     .min = 0,
     .max = 1e8,
     .unit = "N*m/rad",
     .def = 40000,
     .input = "yaw_ki",
     .doc = "yaw-rate I gain"},
    {.key = "beta_kp",
     .type = TVSIM__P_NUMBER,
     .offset = offsetof(ctrl_t, beta_kp),
     .min = 0,
     .max = 1e8,
     .unit = "N*m/rad",
     .def = 60000,
     .input = "beta_kp",
     .doc = "sideslip P gain"},
    {.key = "beta_ki",
     .type = TVSIM__P_NUMBER,
     .offset = offsetof(ctrl_t, beta_ki),
     .min = 0,
     .max = 1e9,
     .unit = "N*m/(rad*s)",
     .def = 300000,
     .input = "beta_ki",
     .doc = "sideslip I gain"},
    {.key = "feedforward",
     .type = TVSIM__P_BOOL,
     .offset = offsetof(ctrl_t, feedforward),
     .min = 0,
     .max = 1,
     .unit = "1",
     .def = 0,
     .input = "feedforward",
     .doc = "add the feed-forward of [K] eq. (5), I_z·γ̇* − (l_F·F_y,F·cos δ − l_R·F_y,R)"},
    NUM("mz_max", ctrl_t, mz_max, 0, 1e5, GT, "N*m", 6000, "limit of the demanded yaw moment"),
    NUM("reference_tau", ctrl_t, reference_tau, 1e-3, 10, 0, "s", 0.05,
        "first-order filter on γ*, whose derivative the feed-forward uses"),
    NUM("sample_rate", ctrl_t, sample_rate, 0, 1e4, 0, "Hz", 0,
        "0: continuous (inside the right-hand side); > 0: an ECU that samples at this rate and "
        "holds its commands between ticks (the integrator stops at every tick)"),
    OBJECT("speed", "a PI on the main motor(s) that holds a speed (absent: no speed control)"),
};

/* /controller/speed; tvsim presets shows these as speed_kp, speed_ki. */
static const tvsim__param speed_rows[] = {
    {.key = "target",
     .type = TVSIM__P_TABLE,
     .flags = BYCODE | NOPRESET,
     .min = 0,
     .max = 100,
     .unit = "m/s",
     .def_text = "`driver.initial_speed`",
     .input = "speed_target",
     .doc = "target speed"},
    NUM("kp", ctrl_t, speed_kp, 0, 1e6, 0, "N*m/(m/s)", 200,
        "P gain, rotor torque per speed error"),
    NUM("ki", ctrl_t, speed_ki, 0, 1e6, 0, "N*m/m", 50, "I gain"),
};

const char *const tvsim__manoeuvre_names[] = {"none",
                                              "step_steer",
                                              "sine_with_dwell",
                                              "double_lane_change",
                                              "steady_state_circular",
                                              "split_mu_acceleration",
                                              NULL};
#define STEERED (MAN(STEP) | MAN(SWD))
static const tvsim__param manoeuvre_rows[] = {
    {.key = "type",
     .type = TVSIM__P_ENUM,
     .offset = offsetof(man_t, type),
     .choices = tvsim__manoeuvre_names,
     .flags = BYCODE,
     .doc = "the manoeuvre (required; [kpi.md](kpi.md) has each one's standard and KPIs)"},
    {.key = "speed",
     .type = TVSIM__P_NUMBER,
     .offset = offsetof(man_t, speed),
     .min = 0.5,
     .max = 70,
     .unit = "m/s",
     .def = 80.0 / 3.6,
     .used_by = STEERED | MAN(DLC) | MAN(CIRCLE) | MAN(SPLIT_MU),
     .variant_def = {{MAN(DLC), 50.0 / 3.6}, {MAN(CIRCLE), 5.0}, {MAN(SPLIT_MU), 2.0}},
     .doc = "test (or initial) speed; the speed PI holds it"},
    {.key = "start",
     .type = TVSIM__P_NUMBER,
     .offset = offsetof(man_t, start),
     .min = 0,
     .max = 600,
     .unit = "s",
     .def = 1.0,
     .used_by = STEERED | MAN(CIRCLE) | MAN(SPLIT_MU),
     .variant_def = {{MAN(CIRCLE), 2.0}},
     .doc = "beginning of the steer (step, sine with dwell), of the speed ramp (circle) or of "
            "full throttle (split μ)"},
    {.key = "steer",
     .type = TVSIM__P_NUMBER,
     .offset = offsetof(man_t, amplitude),
     .min = 0,
     .max = 0.6,
     .flags = GT,
     .unit = "rad",
     .used_by = MAN(STEP),
     .def_text = "from `lateral_acceleration`",
     .doc = "road-wheel steer amplitude; without it the steer that gives `lateral_acceleration` "
            "on the linear model"},
    {.key = "lateral_acceleration",
     .type = TVSIM__P_NUMBER,
     .offset = offsetof(man_t, lateral_acceleration),
     .min = 0,
     .max = 15,
     .flags = GT,
     .unit = "m/s^2",
     .def = 4.0,
     .used_by = MAN(STEP),
     .doc = "ISO 7401 target lateral acceleration"},
    {.key = "rise_time",
     .type = TVSIM__P_NUMBER,
     .offset = offsetof(man_t, rise_time),
     .min = 0.001,
     .max = 5,
     .unit = "s",
     .def = 0.1,
     .used_by = MAN(STEP),
     .doc = "steer ramp time"},
    {.key = "direction",
     .type = TVSIM__P_ENUM,
     .offset = offsetof(man_t, side),
     .choices = sides,
     .used_by = STEERED,
     .doc = "first steer to the left or right"},
    {.key = "frequency",
     .type = TVSIM__P_NUMBER,
     .offset = offsetof(man_t, frequency),
     .min = 0.05,
     .max = 5,
     .unit = "Hz",
     .def = 0.7,
     .used_by = MAN(SWD),
     .doc = "FMVSS 126 sine frequency"},
    {.key = "dwell",
     .type = TVSIM__P_NUMBER,
     .offset = offsetof(man_t, dwell),
     .min = 0,
     .max = 5,
     .unit = "s",
     .def = 0.5,
     .used_by = MAN(SWD),
     .doc = "dwell at the second peak"},
    {.key = "amplitude_scale",
     .type = TVSIM__P_NUMBER,
     .offset = offsetof(man_t, amplitude_scale),
     .min = 0,
     .max = 20,
     .flags = GT,
     .unit = "1",
     .def = 5.0,
     .used_by = MAN(SWD),
     .doc = "steer amplitude / steer at 0.3 g"},
    {.key = "steer_03g",
     .type = TVSIM__P_NUMBER,
     .offset = offsetof(man_t, steer_03g),
     .min = 0,
     .max = 0.6,
     .flags = GT,
     .unit = "rad",
     .used_by = MAN(SWD),
     .def_text = "from the linear model",
     .doc = "road-wheel steer at 0.3 g lateral acceleration (the slowly increasing steer test)"},
    {.key = "radius",
     .type = TVSIM__P_NUMBER,
     .offset = offsetof(man_t, radius),
     .min = 5,
     .max = 10000,
     .unit = "m",
     .def = 40.0,
     .used_by = MAN(CIRCLE),
     .doc = "ISO 4138 circle radius"},
    {.key = "end_speed",
     .type = TVSIM__P_NUMBER,
     .offset = offsetof(man_t, end_speed),
     .min = 0.5,
     .max = 70,
     .unit = "m/s",
     .def = 20.0,
     .used_by = MAN(CIRCLE),
     .doc = "speed at the end of the ramp"},
    {.key = "speed_rate",
     .type = TVSIM__P_NUMBER,
     .offset = offsetof(man_t, speed_rate),
     .min = 0,
     .max = 5,
     .unit = "m/s^2",
     .def = 0.1,
     .used_by = MAN(CIRCLE),
     .doc = "speed ramp (quasi-steady: ISO 4138 asks for slow)"},
    {.key = "preview",
     .type = TVSIM__P_NUMBER,
     .offset = offsetof(man_t, preview),
     .min = 0.05,
     .max = 5,
     .unit = "s",
     .def = 1.0,
     .used_by = MAN(DLC) | MAN(CIRCLE) | MAN(SPLIT_MU),
     .variant_def = {{MAN(DLC), 0.1}, {MAN(SPLIT_MU), 0.3}},
     .doc = "path-following driver's preview time"},
    {.key = "vehicle_width",
     .type = TVSIM__P_NUMBER,
     .offset = offsetof(man_t, vehicle_width),
     .min = 0.5,
     .max = 5,
     .unit = "m",
     .used_by = MAN(DLC),
     .def_text = "track + 0.25",
     .doc = "ISO 3888-2 vehicle width, which sets the lane widths"},
    {.key = "approach",
     .type = TVSIM__P_NUMBER,
     .offset = offsetof(man_t, approach),
     .min = 0,
     .max = 1000,
     .unit = "m",
     .def = 30.0,
     .used_by = MAN(DLC),
     .doc = "run-up before the first gate"},
    {.key = "mu_left",
     .type = TVSIM__P_NUMBER,
     .offset = offsetof(man_t, mu_left),
     .min = 0,
     .max = 3,
     .unit = "1",
     .def = 0.2,
     .used_by = MAN(SPLIT_MU),
     .doc = "road μ under the left wheels"},
    {.key = "mu_right",
     .type = TVSIM__P_NUMBER,
     .offset = offsetof(man_t, mu_right),
     .min = 0,
     .max = 3,
     .unit = "1",
     .def = 1.0,
     .used_by = MAN(SPLIT_MU),
     .doc = "road μ under the right wheels"},
};

/* ------------------------------------------------------------------------- */

#define SECTION(name, id_, path_, rows_, defaults_, ...)                                           \
    const tvsim__section tvsim__section_##name = {.id = id_,                                       \
                                                  .path = path_,                                   \
                                                  .rows = rows_,                                   \
                                                  .n_rows = COUNT(rows_),                          \
                                                  .defaults = defaults_,                           \
                                                  __VA_ARGS__}

SECTION(root, "root", "", root_rows, 1);
SECTION(output, "output", "/output", output_rows, 1);
SECTION(solver, "solver", "/solver", solver_rows, 1);
SECTION(vehicle, "vehicle", "/vehicle", vehicle_rows, 0);
SECTION(tire, "tire", "/vehicle/tire", tire_rows, 1, .member_column = 1);
SECTION(motor, "motor", "/vehicle/motor", motor_rows, 0, .member_column = 1,
        .variant_kind = "motor", .variant_names = motor_variants);
SECTION(pmsm, "pmsm", "/vehicle/motor/pmsm", pmsm_rows, 0, .member_column = 1);
SECTION(road, "road", "/road", road_rows, 1);
SECTION(driveline, "driveline", "/driveline", driveline_rows, 1);
SECTION(axle, "axle", "/driveline/front", axle_rows, 1, .member_column = 1);
SECTION(centre, "centre", "/driveline/centre", centre_rows, 1);
SECTION(mechanism, "mechanism", "/driveline/params", mechanism_rows, 1, .member_column = 1,
        .variant_kind = "mechanism", .variant_names = tvsim__mechanism_names);
SECTION(driver, "driver", "/driver", driver_rows, 1);
SECTION(rig, "rig", "/rig", rig_rows, 1);
SECTION(actuators, "actuators", "/actuators", actuator_rows, 1);
SECTION(controller, "controller", "/controller", controller_rows, 1);
SECTION(speed, "speed", "/controller/speed", speed_rows, 1);
SECTION(manoeuvre, "manoeuvre", "/driver/manoeuvre", manoeuvre_rows, 1, .member_column = 1,
        .variant_kind = "manoeuvre", .variant_names = tvsim__manoeuvre_names);

const tvsim__section *const tvsim__sections[] = {&tvsim__section_root,
                                                 &tvsim__section_output,
                                                 &tvsim__section_solver,
                                                 &tvsim__section_vehicle,
                                                 &tvsim__section_tire,
                                                 &tvsim__section_motor,
                                                 &tvsim__section_pmsm,
                                                 &tvsim__section_road,
                                                 &tvsim__section_driveline,
                                                 &tvsim__section_axle,
                                                 &tvsim__section_centre,
                                                 &tvsim__section_mechanism,
                                                 &tvsim__section_driver,
                                                 &tvsim__section_rig,
                                                 &tvsim__section_actuators,
                                                 &tvsim__section_controller,
                                                 &tvsim__section_speed,
                                                 &tvsim__section_manoeuvre,
                                                 NULL};
