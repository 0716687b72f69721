/* libtvsim internals: shared by core/src only. Double prefix tvsim__ for
 * internal names, as libuv does. */
#ifndef TVSIM_INTERNAL_H
#define TVSIM_INTERNAL_H

#include <stddef.h>

#include "tvsim/physics.h"
#include "tvsim/tvsim.h"

#define TVSIM__PI      3.14159265358979323846
#define TVSIM__GRAVITY 9.80665 /* m/s^2 */

#define TVSIM__NAME_MAX        32
#define TVSIM__MAX_LINKS       24
#define TVSIM__MAX_ROWS        24
#define TVSIM__MAX_ELEMENTS    32
#define TVSIM__MAX_SIGNALS     32
#define TVSIM__MAX_TABLE       100000 /* points in one time table */
#define TVSIM__ROW_TERMS       4
#define TVSIM__MAX_ACTIVE_ROWS (TVSIM__MAX_ROWS + TVSIM__MAX_ELEMENTS)
#define TVSIM__GROUND          (-1) /* link index of the casing / ground */

/* ---------------------------------------------------------------------------
 * Tyres given the lateral slip tan(alpha) in place of alpha (tire.c,
 * tire_mf.c): the body computes it as v_y / v_x without a tan(atan()).
 * ------------------------------------------------------------------------- */

tvsim_tire_force tvsim__tire_eval_slip(const tvsim_tire *tire, double kappa, double slip_lat,
                                       double fz, double road_mu);
tvsim_wheel_force tvsim__tire_wheel_slip(const tvsim_tire *tire, double kappa, double slip_lat,
                                         double fz, double road_mu, double omega, double vx);
/* tvsim__tire_wheel_slip() of four wheels at once, out[i] for tires[i] (each
 * axle's tyre); the same forces to the bit, faster for the Magic Formula. */
void tvsim__tire_wheels4(const tvsim_tire *const tires[4], const double kappa[4],
                         const double slip_lat[4], const double fz[4], const double road_mu[4],
                         const double omega[4], const double vx[4], tvsim_wheel_force out[4]);
/* tvsim_mf_forces() given alpha_star = tan(alpha) (ISO-W) in place of alpha. */
tvsim_tire_force tvsim__mf_forces_tan(const tvsim_mf_tire *tire, double kappa, double alpha_star,
                                      double gamma, double fz, double road_mu);

/* ---------------------------------------------------------------------------
 * Time tables and signals
 * ------------------------------------------------------------------------- */

/* A piecewise-linear function of time, held constant outside its range. Two
 * points at the same time make a step (right-continuous). n == 1 is constant. */
typedef struct tvsim__table {
    size_t n;
    double *t; /* s, non-decreasing */
    double *v;
} tvsim__table;

double tvsim__table_eval(const tvsim__table *table, double t);
/* tvsim__table_eval() starting from a remembered interval *cursor (any value
 * is safe; 0 to start), which it updates: O(1) while t moves little. */
double tvsim__table_eval_cursor(const tvsim__table *table, double t, size_t *cursor);
int tvsim__table_copy(tvsim__table *dst, const tvsim__table *src);
void tvsim__table_free(tvsim__table *table);
int tvsim__table_constant(tvsim__table *table, double value);

/* A named input: driver command, actuator command or road friction. */
typedef struct tvsim__signal_def {
    char name[TVSIM__NAME_MAX];
    const char *unit;
    tvsim__table table;
    double min, max; /* allowed range for live changes */
    double value;    /* default when the scenario gives no table */
    int has_default; /* value applies (else the built-in default) */
} tvsim__signal_def;

/* ---------------------------------------------------------------------------
 * Driveline network (physics.md §1)
 * ------------------------------------------------------------------------- */

typedef struct tvsim__link_def {
    char name[TVSIM__NAME_MAX];
    double inertia; /* kg*m^2, >= 0 */
} tvsim__link_def;

/* One homogeneous linear speed constraint sum_k coef_k * omega_{link_k} = 0. */
typedef struct tvsim__row_def {
    char name[TVSIM__NAME_MAX];
    int n_terms;
    int link[TVSIM__ROW_TERMS];
    double coef[TVSIM__ROW_TERMS];
    int force_row; /* 1: coefficients are radii, so the multiplier is a mesh force (N) */
    /* Mesh losses (physics.md §1 "lossy meshes", §4.3 eq. 6): efficiency < 1
     * makes the torque row differ from the speed row. The terms in scale_mask
     * carry eta (power entering through input_term) or 1/eta (leaving); a
     * sum_term >= 0 takes minus the sum of the other torque coefficients. */
    double efficiency;
    unsigned scale_mask;
    int input_term;
    int ref_term; /* the term the input's speed is relative to, or -1 */
    int sum_term;
} tvsim__row_def;

typedef enum tvsim__element_kind {
    TVSIM__ELEM_TORQUE = 1, /* prescribed torque gain * signal(t) on a link */
    TVSIM__ELEM_FRICTION,   /* clutch (link-link) or brake (link-ground), stick/slip */
    TVSIM__ELEM_MOTOR       /* torque command with torque, speed and power limits */
} tvsim__element_kind;

typedef enum tvsim__element_role {
    TVSIM__ROLE_ACTUATOR = 0, /* a mechanism's own element */
    TVSIM__ROLE_DRIVE,        /* the drive source (main or in-wheel motor, rig input) */
    TVSIM__ROLE_LOAD,         /* rig load torque on a wheel */
    TVSIM__ROLE_SERVICE_BRAKE /* wheel brake against the casing */
} tvsim__element_role;

typedef struct tvsim__element_def {
    char name[TVSIM__NAME_MAX]; /* channel stem: "tv_brake" gives "brake_tv"... see outputs.c */
    tvsim__element_kind kind;
    tvsim__element_role role;
    int link_a; /* link index */
    int link_b; /* friction: second link or TVSIM__GROUND */
    double c_a; /* friction: gear factor on link a (slip s = c_a w_a - c_b w_b) */
    double c_b;
    int signal;        /* index of the command signal, or -1 for a constant 1 */
    double gain;       /* torque (or capacity) = gain * signal, N*m per signal unit */
    double ratio;      /* motor: rotor speed / link speed; torque on the link = ratio * T */
    double max_torque; /* motor: |T| limit at the rotor, N*m */
    double max_speed;  /* motor: rotor speed limit, rad/s */
    double max_power;  /* motor: |T * w| limit, W */
    int wheel;         /* in-wheel motor / service brake: wheel index 0..3, else -1 */
    char channel[TVSIM__NAME_MAX + 16]; /* output channel name, "" for the default */
    int losses; /* motor: 1 = vehicle motor's loss model, 2 = control motor's, 0 none */
} tvsim__element_def;

typedef struct tvsim__driveline_def {
    int n_links;
    tvsim__link_def links[TVSIM__MAX_LINKS];
    int n_rows;
    tvsim__row_def rows[TVSIM__MAX_ROWS];
    int n_elements;
    tvsim__element_def elements[TVSIM__MAX_ELEMENTS];
    /* Wheel links: vehicle fl, fr, rl, rr; rig left, right (then -1, -1). */
    int wheel_link[4];
    int case_link; /* where a central drive acts, or -1 */
} tvsim__driveline_def;

int tvsim__dl_add_link(tvsim__driveline_def *dl, const char *name, double inertia);
int tvsim__dl_find_link(const tvsim__driveline_def *dl, const char *name);
int tvsim__dl_add_row(tvsim__driveline_def *dl, const char *name, int n, const int *links,
                      const double *coefs);
/* Give row r a mesh efficiency (physics.md §4.3): see tvsim__row_def. */
void tvsim__dl_row_losses(tvsim__driveline_def *dl, int row, double efficiency, int input_term,
                          int ref_term, unsigned scale_mask, int sum_term);
tvsim__element_def *tvsim__dl_add_element(tvsim__driveline_def *dl, const char *name,
                                          tvsim__element_kind kind);

/* Built-in mechanisms, made of links, rows and elements (physics.md §3, §5). */
typedef enum tvsim__mechanism {
    TVSIM__MECH_OPEN = 0,
    TVSIM__MECH_LOCKED,
    TVSIM__MECH_NTU,
    TVSIM__MECH_IN_WHEEL,
    TVSIM__MECH_CUSTOM,
    TVSIM__MECH_NONE,          /* undriven axle: wheels roll free */
    TVSIM__MECH_AYC,           /* Mitsubishi AYC (physics.md §2.1) */
    TVSIM__MECH_MAGNA,         /* Magna twin-clutch (§2.2) */
    TVSIM__MECH_ZF,            /* ZF with planetary brakes (§2.3) */
    TVSIM__MECH_SUPERPOSITION, /* control-motor superposition TVD (§4.2) */
    TVSIM__MECH_ELSD,          /* electronically controlled limited-slip (clutch pack) */
    TVSIM__MECH_COUNT
} tvsim__mechanism;

/* An actuator command a mechanism takes: one input signal each. */
typedef struct tvsim__actuator_def {
    const char *name; /* input name, e.g. "tv_brake", "clutch_1" */
    const char *unit;
    double max; /* upper limit of the command (lower limit 0, or -max if signed) */
    int signed_command;
    const char *doc;
} tvsim__actuator_def;

/* The actuators of a mechanism, in the order build_axle takes their signals. */
const tvsim__actuator_def *tvsim__mechanism_actuators(tvsim__mechanism mech, int *count);

typedef enum tvsim__brake_model {
    TVSIM__BRAKE_PRESCRIBED = 0, /* the paper's constant torque -Tb ([C] eq. 6) */
    TVSIM__BRAKE_FRICTION        /* a real friction brake with stick/slip */
} tvsim__brake_model;

typedef struct tvsim__mechanism_params {
    double case_inertia;      /* J_H of the case incl. lumped input side, kg*m^2 */
    double side_gear_inertia; /* added to each wheel link, kg*m^2 */
    double final_drive_ratio; /* rig: i_FD = input shaft speed / case speed */
    double in_wheel_ratio;    /* in-wheel: rotor speed / wheel speed */
    /* NTU TVD ([C] Table 2) */
    double pinion_inertia;  /* I3, kg*m^2 */
    double tv_gear_inertia; /* I4, each, kg*m^2 */
    double r;               /* side gear radius, m */
    double r3;              /* inner differential gear radius, m */
    double big_r3;          /* R3, outer differential gear radius, m */
    double big_r4;          /* R4, torque-vectoring gear radius, m */
    tvsim__brake_model brake_model;
    int brake_side;         /* 0: the left TV gear (the paper), 1: the right */
    double mesh_efficiency; /* per lossy mesh (eq. 6), 1 = ideal; [H] uses 0.97 */
    /* AYC ([A] §2.1) */
    double u1;          /* overdrive of aux link 1, omega_1 = u1 omega_H, > 1 */
    double u2;          /* underdrive of aux link 2, omega_2 = omega_H / u2, > 1 */
    double aux_inertia; /* each auxiliary link (AYC, Magna) or braked member (ZF) */
    /* Magna ([A] §2.2): aux link at rho_A omega_H, clutch plate at rho_B omega_k */
    double u_diff;   /* rho_A = 1 / u_diff */
    double u_clutch; /* rho_B = 1 / u_clutch; overdrive u_clutch / u_diff */
    /* ZF ([A] §2.3) */
    double k; /* basic ratio: brake member overdrive at lock, < 1 */
    /* Control-motor superposition ([H] §4.2) */
    double superposition_ratio; /* G: omega_M = (G/2)(omega_L - omega_R) */
    double control_motor_inertia;
    double control_max_torque; /* N*m */
    double control_max_speed;  /* rad/s */
    double control_max_power;  /* W */
} tvsim__mechanism_params;

/* Add an axle mechanism between wheel links left/right, driven through a case
 * link it creates (returned in *case_link; -1 for in-wheel and none). */
int tvsim__build_axle(tvsim__driveline_def *dl, tvsim__mechanism mech,
                      const tvsim__mechanism_params *p, int left, int right, const int *signals,
                      const char *prefix, int *case_link, tvsim_error *err);

/* ---------------------------------------------------------------------------
 * Vehicle, rig and scenario definitions
 * ------------------------------------------------------------------------- */

/* An efficiency map over rotor speed and torque magnitude (grid, row-major by
 * speed). */
#define TVSIM__MAP_MAX 32
typedef struct tvsim__efficiency_map {
    size_t n_speed, n_torque;
    double speed[TVSIM__MAP_MAX];                       /* rad/s, increasing */
    double torque[TVSIM__MAP_MAX];                      /* N*m, increasing */
    double efficiency[TVSIM__MAP_MAX * TVSIM__MAP_MAX]; /* 0 < eta <= 1 */
} tvsim__efficiency_map;

enum { TVSIM__LOSS_NONE = 0, TVSIM__LOSS_PMSM, TVSIM__LOSS_MAP };

typedef struct tvsim__motor_def {
    int loss_model; /* TVSIM__LOSS_*: electrical losses for the battery energy */
    tvsim_pmsm pmsm;
    tvsim__efficiency_map map;
    double max_torque;    /* N*m at the rotor */
    double max_speed;     /* rad/s at the rotor */
    double max_power;     /* W */
    double rotor_inertia; /* kg*m^2 at the rotor */
    double gear_ratio;    /* rotor speed / case speed (central motor) */
} tvsim__motor_def;

typedef struct tvsim__vehicle_def {
    char preset[TVSIM__NAME_MAX];
    double mass;                  /* kg */
    double yaw_inertia;           /* kg*m^2 */
    double wheelbase;             /* m */
    double front_weight_fraction; /* static front axle load / total load, 1 */
    double cg_height;             /* m */
    double track_front;           /* m */
    double track_rear;            /* m */
    double drag_area;             /* C_d * A, m^2 */
    double air_density;           /* kg/m^3 */
    double wheel_inertia;         /* per wheel, kg*m^2 */
    double roll_stiffness_front;  /* front share of lateral load transfer chi_F, 1 */
    double load_transfer_tau;     /* time constant of the filtered a_x, a_y, s */
    int ackermann;                /* 1: Ackermann front steer, 0: parallel */
    double max_steer;             /* |road-wheel angle| limit, rad */
    double max_brake_torque;      /* total service brake torque at brake = max, N*m */
    double brake_front_share;     /* front share of the service brake torque, 1 */
    tvsim_tire_params tire_front;
    tvsim_tire_params tire_rear;
    tvsim__motor_def motor;         /* main (central) or each in-wheel motor */
    tvsim__motor_def control_motor; /* losses of a superposition TVD's control motor */
} tvsim__vehicle_def;

typedef enum tvsim__mode { TVSIM__MODE_VEHICLE = 0, TVSIM__MODE_RIG } tvsim__mode;
enum { TVSIM__CENTRE_DIFFERENTIAL = 0, TVSIM__CENTRE_LOCKED, TVSIM__CENTRE_COUPLING };
typedef enum tvsim__body_model {
    TVSIM__BODY_TWO_TRACK = 0,
    TVSIM__BODY_SINGLE_TRACK
} tvsim__body_model;
typedef enum tvsim__axle { TVSIM__AXLE_FRONT = 0, TVSIM__AXLE_REAR } tvsim__axle;

/* Signal indices every scenario has (inputs.c and body.c rely on this order). */
enum {
    TVSIM__SIG_STEER = 0,    /* rad, road-wheel angle */
    TVSIM__SIG_DRIVE_TORQUE, /* N*m at the drive motor(s), total */
    TVSIM__SIG_THROTTLE,     /* 0..1 of the motor torque limit */
    TVSIM__SIG_BRAKE,        /* N*m total service brake torque */
    TVSIM__SIG_MU,           /* road friction multiplier on all wheels, 1 */
    TVSIM__SIG_TV_BRAKE,     /* N*m NTU torque-vectoring brake */
    TVSIM__SIG_K_F,          /* in-wheel front share of the drive torque, 1 */
    TVSIM__SIG_K_FL,         /* in-wheel left share at the front, 1 */
    TVSIM__SIG_K_RL,         /* in-wheel left share at the rear, 1 */
    TVSIM__SIG_YAW_MOMENT,   /* N*m direct yaw moment (single-track model only) */
    TVSIM__SIG_LOAD_LEFT,    /* rig: N*m load torque on the left wheel */
    TVSIM__SIG_LOAD_RIGHT,   /* rig: N*m load torque on the right wheel */
    TVSIM__SIG_INPUT_TORQUE, /* rig: N*m input torque on the case */
    TVSIM__SIG_BUILTIN_COUNT
};

/* The yaw controller and the speed PI (controller.c, physics.md §4.6, §5). */
enum { TVSIM__CTRL_OFF = 0, TVSIM__CTRL_YAW_RATE, TVSIM__CTRL_SIDESLIP };

/* The controller's live parameters are inputs, in this order. */
enum {
    TVSIM__CTRL_ENABLE = 0,   /* "controller_enable", 0/1 */
    TVSIM__CTRL_YAW_GAIN,     /* "yaw_gain": K of the reference, 1 */
    TVSIM__CTRL_KP,           /* "yaw_kp": N*m per rad/s */
    TVSIM__CTRL_KI,           /* "yaw_ki": N*m per rad */
    TVSIM__CTRL_BETA_KP,      /* "beta_kp": N*m per rad */
    TVSIM__CTRL_BETA_KI,      /* "beta_ki": N*m per rad*s */
    TVSIM__CTRL_FEEDFORWARD,  /* "feedforward", 0/1 */
    TVSIM__CTRL_SPEED_TARGET, /* "speed_target", m/s */
    TVSIM__CTRL_INPUTS
};

typedef struct tvsim__controller_def {
    int mode;                /* TVSIM__CTRL_*: what the yaw controller tracks */
    int enabled;             /* initial value of the controller_enable input, 0/1 */
    double yaw_gain;         /* K in gamma* = K gamma_ss(delta, V), 1 */
    double kp, ki;           /* yaw-rate PI, N*m/(rad/s), N*m/rad */
    double beta_kp, beta_ki; /* sideslip PI, N*m/rad, N*m/(rad*s) */
    int feedforward;         /* add the §5 eq. (5) feed-forward yaw moment */
    double mz_max;           /* limit of the demanded yaw moment, N*m */
    double reference_tau;    /* filter on gamma* for its derivative, s */
    double sample_rate;      /* ECU mode: Hz; 0 = continuous */
    int speed_control;       /* speed PI on the main motor(s) */
    double speed_kp;         /* N*m per m/s */
    double speed_ki;         /* N*m per m */
} tvsim__controller_def;

/* The standard manoeuvres (driver.c, docs/kpi.md). */
typedef enum tvsim__manoeuvre_type {
    TVSIM__MANOEUVRE_NONE = 0, /* open-loop tables only */
    TVSIM__MANOEUVRE_STEP,     /* ISO 7401 step steer */
    TVSIM__MANOEUVRE_SWD,      /* FMVSS 126 sine with dwell */
    TVSIM__MANOEUVRE_DLC,      /* ISO 3888-2 double lane change */
    TVSIM__MANOEUVRE_CIRCLE,   /* ISO 4138 steady-state circular, constant radius */
    TVSIM__MANOEUVRE_SPLIT_MU  /* straight-line acceleration on split mu */
} tvsim__manoeuvre_type;

typedef struct tvsim__manoeuvre_def {
    tvsim__manoeuvre_type type;
    double speed;                /* m/s: test (or initial) speed */
    double start;                /* s: beginning of steer / of the ramp */
    double amplitude;            /* rad: road-wheel steer amplitude (step, SWD) */
    double direction;            /* +1 left, -1 right */
    double lateral_acceleration; /* m/s^2: step target, gives the amplitude */
    double rise_time;            /* s: step ramp */
    double frequency;            /* Hz: SWD sine */
    double dwell;                /* s: SWD dwell */
    double amplitude_scale;      /* SWD: amplitude / steer at 0.3 g */
    double steer_03g;            /* rad: SWD reference steer at 0.3 g */
    double radius;               /* m: ISO 4138 circle */
    double speed_rate;           /* m/s^2: ISO 4138 speed ramp */
    double end_speed;            /* m/s: ISO 4138 final speed */
    double preview;              /* s: path-following preview time */
    double vehicle_width;        /* m: ISO 3888-2 lane widths */
    double approach;             /* m: run-up before the first gate */
    int side;                    /* the "direction" member: 0 left, 1 right */
    double mu_left, mu_right;    /* split mu: road under the left and right wheels, 1 */
} tvsim__manoeuvre_def;

/* ISO 3888-2 gates: section boundaries x[0..5], lane widths and centres of
 * the entry, side and exit lanes. */
typedef struct tvsim__dlc {
    double x[6];
    double width[3];
    double centre[3];
} tvsim__dlc;

void tvsim__dlc_layout(double width, tvsim__dlc *dlc);
double tvsim__dlc_path(const tvsim__dlc *dlc, double x);
double tvsim__steer_for_lateral(const tvsim_single_track *st, double v, double ay);

typedef struct tvsim__solver_def {
    double rtol;      /* relative tolerance, 1 */
    double atol;      /* absolute tolerance on speeds (rad/s, m/s); others scaled */
    double max_step;  /* s, 0 = no limit */
    int adams;        /* 1: Adams-Moulton; 0: BDF (default); both with the dense solver */
    long max_steps;   /* internal steps per output interval */
    int exact_output; /* 1: every sample from the model at its time; 0: interpolated in steps */
} tvsim__solver_def;

struct tvsim_scenario {
    char name[128];
    char description[2048];
    tvsim__mode mode;
    tvsim__body_model body;
    double duration;    /* s */
    double sample_rate; /* Hz */
    tvsim__solver_def solver;
    tvsim__vehicle_def vehicle;
    double road_mu[4];           /* per wheel fl, fr, rl, rr */
    double initial_speed;        /* m/s, vehicle */
    int initial_trim;            /* 1: trimmed start (docs/scenario.md "Initial state") */
    double initial_case_speed;   /* rad/s, rig */
    double rig_wheel_inertia[2]; /* rig: left, right wheel inertia, kg*m^2 */
    tvsim__mechanism mechanism;  /* single-axle form ("mechanism", "axle") */
    tvsim__axle driven_axle;
    tvsim__mechanism_params mech;
    /* Per axle (front, rear), filled from either form; NONE = undriven. */
    tvsim__mechanism axle_mech[2];
    tvsim__mechanism_params axle_params[2];
    int two_axle;              /* the "front"/"rear" form: actuators get axle prefixes */
    int centre_type;           /* TVSIM__CENTRE_* when both axles are driven */
    double centre_front_share; /* differential: front share of the drive torque, 1 */
    double centre_inertia;     /* kg*m^2 */
    int coupling_primary;      /* coupling: the axle the motor drives (0 front, 1 rear) */
    int axle_signals[2][4];    /* input index of each actuator of each axle's mechanism */
    tvsim__controller_def controller;
    tvsim__manoeuvre_def manoeuvre;
    double initial_x;                     /* m, vehicle start position along X */
    int ctrl_signals[TVSIM__CTRL_INPUTS]; /* input index of each live controller parameter */
    tvsim__driveline_def driveline;
    int n_signals;
    tvsim__signal_def signals[TVSIM__MAX_SIGNALS];
    /* While tvsim_scenario_load parses: the scenario file's directory, for
     * "tir_file" (docs/tyres.md); NULL otherwise, so the server reads no path. */
    const char *source_dir;
    /* Last, not copied (tvsim__scenario_copy): the immutable copy the scenario's
     * sessions share (tvsim__scenario_share), made by its first session and
     * dropped when the scenario changes or is freed; and on such a copy, how
     * many hold it (the scenario and each session). Both atomic. */
    struct tvsim_scenario *shared;
    long refs;
};

int tvsim__scenario_copy(tvsim_scenario *dst, const tvsim_scenario *src);
void tvsim__scenario_release(tvsim_scenario *sc);
/* The immutable copy of sc that sessions share instead of a copy each (memory
 * per live session, docs/design.md): made on the first call, then the same
 * one, with one more holder; NULL when out of memory. Thread-safe against
 * other calls on sc, not against changing sc. */
const tvsim_scenario *tvsim__scenario_share(const tvsim_scenario *sc);
/* A holder lets go of a shared copy; the last frees it. Any thread. */
void tvsim__scenario_unshare(const tvsim_scenario *shared);
/* After changing sc's fields in place (as tests do): its sessions keep the
 * copy they share, the next session gets one of the new values. */
void tvsim__scenario_changed(tvsim_scenario *sc);
void tvsim__scenario_defaults(tvsim_scenario *sc);
int tvsim__scenario_finalize(tvsim_scenario *sc, tvsim_error *err);

/* Motor losses (motor.c): W, at rotor torque and speed. */
double tvsim__motor_loss(const tvsim__motor_def *motor, double torque, double speed);
double tvsim__map_efficiency(const tvsim__efficiency_map *map, double speed, double torque);

/* Presets (presets.c) */
int tvsim__vehicle_preset(const char *name, tvsim__vehicle_def *out);
const char *tvsim__vehicle_preset_names(size_t index);
void tvsim__mechanism_defaults(tvsim__mechanism mech, tvsim__mechanism_params *p);
const char *tvsim__mechanism_name(tvsim__mechanism mech);

/* ---------------------------------------------------------------------------
 * Small dense linear algebra (linalg.c), row-major
 * ------------------------------------------------------------------------- */

/* Null space of the m x n matrix a: writes an n x d basis into nullspace (row-
 * major, n rows, d columns) and the independent-row flags; returns d, the rank
 * deficiency n - rank. */
int tvsim__nullspace(const double *a, int m, int n, double *nullspace, int *row_independent);
/* Solve the SPD system a x = b in place (Cholesky); returns -1 if not PD. */
int tvsim__cholesky_solve(double *a, int n, double *b, int nrhs);
/* Invert the n x n SPD matrix a in place; returns -1 if not PD. */
int tvsim__spd_inverse(double *a, int n);
/* Solve the square system k x = rhs (nrhs columns, row-major n x nrhs) by LU
 * with partial pivoting, in place; returns -1 if k is singular. */
int tvsim__lu_solve(double *k, int n, double *rhs, int nrhs);

/* Error helper: fill err with code, path and printf-style message. */
int tvsim__fail(tvsim_error *err, int code, const char *path, const char *fmt, ...)
    __attribute__((format(printf, 4, 5)));

#endif /* TVSIM_INTERNAL_H */
