/* The session object shared by the model (model.c and the files it
 * orchestrates: inputs, body, elements, friction, outputs, driver,
 * controller) and session.c (integration, buffers and the public API). */
#ifndef TVSIM_SESSION_H
#define TVSIM_SESSION_H

#include <sundials/sundials_context.h>
#include <nvector/nvector_serial.h>
#include <sunlinsol/sunlinsol_dense.h>
#include <sunmatrix/sunmatrix_dense.h>

#include "driveline.h"

#define TVSIM__MAX_CHANNELS 160
#define TVSIM__EVENTS_FIRST 8 /* event ring slots at first; it doubles when full */
/* Interpolation nodes per step: q + 1 for CVODE's order q, within these
 * (session.c step_prepare), and one row more for the check point. */
#define TVSIM__OUT_NODES_MIN 3
#define TVSIM__OUT_NODES_MAX 5
#define TVSIM__OUT_NODES     (TVSIM__OUT_NODES_MAX + 1)
/* Below this (SI units) a channel's difference is round-off: a channel that is
 * zero in exact arithmetic (a torque of an idle wheel) is noise of ~1e-16. */
#define TVSIM__OUT_FLOOR 1e-11
/* A step is interpolated when that saves more than this many evaluations
 * over evaluating its samples one by one; the second after a step whose
 * check failed (session.c step_prepare). */
#define TVSIM__OUT_MARGIN        0
#define TVSIM__OUT_MARGIN_FAILED 2
/* Root functions at most: friction elements, lossy meshes, the controller's saturation. */
#define TVSIM__MAX_ROOTS (TVSIM__MAX_FRICTION + TVSIM__MAX_ROWS + 1)

/* How interpolated output makes a channel inside a solver step (session.c). */
typedef enum {
    TVSIM__INTERP_SMOOTH = 0, /* interpolated, checked to 1e-6 of its range */
    TVSIM__INTERP_TIGHT,      /* yaw rate, sideslip, wheel speeds: checked to 1e-7 */
    TVSIM__INTERP_TIME,       /* t itself */
    TVSIM__INTERP_HELD        /* a flag: held, and the step is exact if it changes */
} tvsim__interp;

/* What a channel is (tvsim__channel.source), evaluated in outputs.c. */
typedef enum tvsim__channel_source {
    TVSIM__CH_TIME = 0,
    TVSIM__CH_X,
    TVSIM__CH_Y,
    TVSIM__CH_PSI,
    TVSIM__CH_VX,
    TVSIM__CH_VY,
    TVSIM__CH_YAW_RATE,
    TVSIM__CH_YAW_RATE_REF,
    TVSIM__CH_BETA,
    TVSIM__CH_AX,
    TVSIM__CH_AY,
    TVSIM__CH_STEER,
    TVSIM__CH_OMEGA_WHEEL,
    TVSIM__CH_TORQUE_WHEEL,
    TVSIM__CH_FX,
    TVSIM__CH_FY,
    TVSIM__CH_FZ,
    TVSIM__CH_KAPPA,
    TVSIM__CH_ALPHA,
    TVSIM__CH_SPLIT_FRONT,
    TVSIM__CH_SPLIT_REAR,
    TVSIM__CH_YAW_MOMENT,
    TVSIM__CH_LINK_OMEGA,
    TVSIM__CH_ELEMENT,
    TVSIM__CH_POWER_DRIVE,
    TVSIM__CH_POWER_LOSS,
    TVSIM__CH_ENERGY,
    TVSIM__CH_DISSIPATED,
    TVSIM__CH_MESH,
    TVSIM__CH_MZ_DEMAND,
    TVSIM__CH_SATURATED,
    TVSIM__CH_ELEMENT_POWER,
    TVSIM__CH_MOTOR_LOSS,
    TVSIM__CH_BATTERY_POWER,
    TVSIM__CH_BATTERY_ENERGY,
    TVSIM__CH_MESH_LOSS,
    TVSIM__CH_P_ROLLING,
    TVSIM__CH_P_AERO,
    TVSIM__CH_P_CORNERING,
    TVSIM__CH_P_TIRE_LONG
} tvsim__channel_source;

/* What a channel reads from a tvsim__eval. */
typedef struct tvsim__channel {
    char name[64];
    const char *unit;
    int source; /* TVSIM__CH_* */
    int index;  /* wheel, link or element index */
    int interp; /* tvsim__interp */
} tvsim__channel;

/* Everything computed from one (t, y): the right-hand side's intermediate
 * quantities, kept so that outputs and root functions reuse them. */
typedef struct tvsim__eval {
    double steer[4]; /* road-wheel angle per wheel, rad */
    double fz[4], fx[4], fy[4];
    double kappa[4], alpha[4];
    double vxw[4], vyw[4];        /* wheel-centre speed in the wheel frame, m/s */
    double ax, ay;                /* body-frame acceleration sum F / m, m/s^2 */
    double mz;                    /* yaw moment of the tyre forces about the CG, N*m */
    double tau[TVSIM__MAX_LINKS]; /* all applied link torques, N*m */
    double tau_road[4];           /* tyre + rolling resistance torque on each wheel link */
    double omega_dot[TVSIM__MAX_LINKS];
    double element_torque[TVSIM__MAX_ELEMENTS]; /* motor rotor torque, friction T, source */
    double p_work;                              /* power of the driving sources, W */
    double p_dissipated;                        /* friction + tyre slip + aero + rolling, W */
    double p_motor_loss;                        /* motor and inverter losses (electrical side), W */
    double p_battery;   /* electrical power drawn: motor power + losses, W */
    double p_mesh_loss; /* gear mesh losses (physics.md §4.3 eq. 6), W */
    double p_aero, p_rolling, p_cornering, p_tire_long; /* §4.5 driving resistances, W */
    double yaw_rate_ref; /* single-track steady-state yaw rate, rad/s */
    double mu[4];
    double yaw_moment_demand; /* the controller's wanted yaw moment, N*m */
    int saturated;            /* the allocation could not meet it */
    double saturation_margin; /* min over the limits of (limit - |request|) / limit: < 0 beyond */
    double speed_torque;      /* the speed PI's drive torque, N*m */
} tvsim__eval;

/* Controller integrator states, in this order from i_ctrl. */
enum { TVSIM__CX_REF = 0, TVSIM__CX_YAW, TVSIM__CX_BETA, TVSIM__CX_SPEED, TVSIM__CX_COUNT };

/* Inputs (inputs.c): what each signal reads. A driver's or controller's
 * command replaces the table; a caller's set_input replaces it by a constant. */
typedef struct tvsim__inputs {
    unsigned char auto_on[TVSIM__MAX_SIGNALS]; /* the driver or controller drives this input */
    double auto_value[TVSIM__MAX_SIGNALS];
    int overridden[TVSIM__MAX_SIGNALS]; /* a live set_input holds this value */
    double override_value[TVSIM__MAX_SIGNALS];
    /* Every time table's value at table_t, looked up once per right-hand side
     * (tvsim__signals_at), and each table's remembered interval. */
    int table_valid;
    double table_t;
    double table_value[TVSIM__MAX_SIGNALS];
    size_t table_cursor[TVSIM__MAX_SIGNALS];
} tvsim__inputs;

/* Controller state (controller.c): set-up, the commands it writes besides
 * the inputs, and the ECU's held outputs. */
typedef struct tvsim__controller_state {
    double gain[2][4]; /* d(T_R - T_L)/d(command) per axle actuator, slipping forwards */
    int element[2][4]; /* the element each axle actuator commands, or -1 */
    int sig_ctrl[TVSIM__CTRL_INPUTS];
    double ctrl_dT[2];   /* in-wheel: T_R - T_L wanted per axle, N*m */
    double speed_torque; /* the speed PI's latest drive torque, N*m */
    int ecu_mode;        /* sampled controller: commands held between ticks */
    /* Continuous controller: saturation is a discrete state, switched only at
     * its root (saturation_margin crossing 0, or the band on the way back),
     * so the integrator's anti-windup switch is an event (physics.md §5). */
    int sat_root; /* 1 when the saturation root is registered */
    int sat_held; /* the held saturation: the integrator is stopped */
    long next_ecu_tick;
    double ecu_dc[TVSIM__CX_COUNT];
    tvsim__eval ecu_ev; /* the controller's outputs at the last tick */
} tvsim__controller_state;

/* Driver state (driver.c): the manoeuvre's geometry and its progress. */
typedef struct tvsim__driver_state {
    tvsim__manoeuvre_def man; /* the scenario's, with the amplitudes the linear model gives */
    tvsim__dlc dlc;           /* ISO 3888-2 gates, when that is the manoeuvre */
    int next_phase;           /* manoeuvre phases announced so far */
} tvsim__driver_state;

struct tvsim_session {
    const tvsim_scenario *sc; /* shared with the scenario's other sessions, read only */
    tvsim__driveline dl;
    int n_state;
    int i_omega, i_body, i_relax, i_ctrl, i_work; /* offsets into y */
    int n_ctrl;                                   /* controller integrator states */
    int relax_long, relax_lat;                    /* tyre relaxation states present */
    double a_front, a_rear;                       /* CG to axles, m */
    double wheel_x[4], wheel_y[4];                /* wheel positions in the body frame, m */
    double fz_static[4];                          /* N */
    tvsim_single_track ref;                       /* linear reference of this vehicle */
    tvsim_tire tires[2]; /* front, rear (wheel i >> 1), precomputed peaks */

    tvsim__inputs in;
    tvsim__controller_state ctrl;
    tvsim__driver_state driver;
    int last_saturated, sample_saturated;
    double next_phase_t; /* when driver.next_phase is due (session.c sample_done), or INFINITY */
    signed char stuck_sign[TVSIM__MAX_FRICTION]; /* sign of a stuck element's torque */
    double friction_excess; /* max over samples of (|T| - capacity) / capacity, 1 */
    int roots_here;         /* root returns at last_root_t without progress */
    double last_root_t;

    /* Time and discontinuities */
    double t;
    double *breakpoints; /* sorted, unique table times > 0 */
    size_t n_breakpoints, next_breakpoint;
    int need_reinit;
    double pending_stop; /* the stop time CVODE was given, s */
    long next_sample;    /* index k of the next sample at t = k / rate */
    double kinetic0;
    int trim_iterations; /* the start's trim (model.c): Newton iterations, 0 none, -1 failed */

    /* Interpolated output (session.c, docs/scenario.md "Solver"): the last
     * one-step solver step [step_t0, step_t1] while its samples are made. */
    int step_open;
    double step_t0, step_t1, cv_t; /* cv_t: where CVODE's last step ended, s */
    int step_stop;                 /* it ended at a root (2) or a stop time (1) */
    int step_roots[TVSIM__MAX_ROOTS];
    int step_nodes; /* channels at nodes; 0: every sample from the model */
    double node_t[TVSIM__OUT_NODES];
    double node_w[TVSIM__OUT_NODES]; /* Lagrange weights 1 / prod (t_j - t_i) */
    int node_saturated;              /* the allocation's flag, the same at every node */
    int start_smooth;                /* the open step starts where the last ended, no stop */
    int end_row, end_sat; /* node_out's row of the channels at step_t1 and its flag, or -1 */
    long step_k_end;      /* the first sample after the open step's */
    long check_sample;    /* the sample evaluated as the check point (row check_row), or -1 */
    int check_row, check_sat;
    int out_failed; /* the last interpolated step failed its check: exact instead */
    int n_copied;   /* channels copied, not interpolated: flags, constants */
    short copied[TVSIM__MAX_CHANNELS];
    int n_time_channels; /* channels that are t itself */
    short time_channel[TVSIM__MAX_CHANNELS];
    int n_blocks; /* blocks of 8 channels, each from channel block[b] */
    short block[TVSIM__MAX_CHANNELS / 8 + 1];
    /* Each block's lanes (bit e: channel block[b] + e) that are copied, and
     * those that are t itself; the others are interpolated. */
    unsigned char block_copy[TVSIM__MAX_CHANNELS / 8 + 1], block_time[TVSIM__MAX_CHANNELS / 8 + 1];
    int out_isa;           /* TVSIM__ISA_*: the interpolation's instruction set */
    double *node_out;      /* TVSIM__OUT_NODES * n_channels */
    double *ch_lo, *ch_hi; /* each channel's range so far */
    double *ch_rel;        /* each channel's check bound, of its range (step_prepare) */
    int y_stale;           /* s->y is not yet y(s->t) */
    long steps_since_sample;
    N_Vector y_end, y_tmp;

    /* SUNDIALS */
    SUNContext ctx;
    void *cvode;
    N_Vector y, abstol;
    SUNMatrix jac;
    SUNLinearSolver ls;
    tvsim_solver_stats stats_done; /* summed over finished CVODE runs */

    /* Outputs */
    int n_channels;
    tvsim__channel *channels; /* n_channels of them (outputs.c) */
    /* The channels that are a value the evaluation already holds, as
     * (channel, where): where < 0 is y[-1 - where], else the double at byte
     * offset where in tvsim__eval; the rest go through outputs.c's switch
     * (out_computed). */
    int n_out_copies, n_out_computed;
    int (*out_copies)[2];
    int *out_computed;
    double *samples; /* ring of sample_cap * n_channels */
    size_t sample_cap, sample_head, sample_count;
    tvsim_event *events; /* ring of event_cap <= TVSIM_EVENT_BUFFER (memory per session) */
    size_t event_cap, event_head, event_count;

    int failed;
    char error[256];
    tvsim_error rhs_error; /* a failure inside the right-hand side */
};

/* model.c: state layout, initial state, and the right-hand side's orchestration. */
int tvsim__model_setup(tvsim_session *s, tvsim_error *err);
void tvsim__model_initial_state(tvsim_session *s, double *y);
/* The trimmed start: y's fast states (link speeds, filtered accelerations,
 * relaxed slips) where straight running at t = 0 holds them (docs/scenario.md
 * "Initial state"). Newton iterations taken; 0 where no trim applies (not a
 * two-track car, driver.initial_trim false, slower than 1 m/s, steered at
 * t = 0); -1 if it did not converge, y unchanged. */
int tvsim__model_trim(tvsim_session *s, double *y);
void tvsim__model_eval(tvsim_session *s, double t, const double *y, tvsim__eval *ev, double *ydot);
double tvsim__model_kinetic_energy(const tvsim_session *s, const double *y);
/* Set passive in newton.c's solver the states only passive states read (the
 * energies, the position and heading, links only the energies read): their
 * Jacobian columns are not computed (docs/scenario.md "Newton matrix"). */
void tvsim__model_jacobian_structure(const tvsim_session *s, SUNLinearSolver ls);
/* Every output channel at (t, y) (outputs.c names them). Also keeps the
 * largest friction_excess and, in debug builds, asserts it within 1e-6. */
void tvsim__model_outputs(tvsim_session *s, double t, const double *y, double *out);
/* Root function values: one per friction element, then one per lossy mesh,
 * then the controller's saturation (tvsim__model_root_count() in all). */
void tvsim__model_roots(tvsim_session *s, double t, const double *y, double *g);
int tvsim__model_root_count(const tvsim_session *s);
/* Decide every friction element's state and every lossy mesh's branch at
 * (t, y); returns 1 if the mode changed (y's speeds are then projected onto
 * the new constraints), -1 on a singular mode. */
int tvsim__model_resolve_friction(tvsim_session *s, double t, double *y, int at_root,
                                  const int *roots_found);

/* inputs.c: signals (time tables), live overrides, commands (physics.md §1). */
double tvsim__signal(const tvsim_session *s, int signal, double t);
/* Look every time table up at t once, for the tvsim__signal calls at t. */
void tvsim__signals_at(tvsim_session *s, double t);
/* The torque (or capacity) command of an element at t, N*m. */
double tvsim__element_command(const tvsim_session *s, const tvsim__element_def *e, double t);

/* body.c: the two-track body and its tyres (physics.md §1b, §5), and the
 * linear single-track reference (§4.6). */
void tvsim__body_setup(tvsim_session *s);
void tvsim__body_forces(const tvsim_session *s, double t, const double *y, tvsim__eval *ev);
void tvsim__body_derivatives(const tvsim_session *s, const double *y, const tvsim__eval *ev,
                             double *ydot);
void tvsim__single_track_eval(const tvsim_session *s, double t, const double *y, tvsim__eval *ev,
                              double *ydot);

/* elements.c: the driveline's external torque elements (physics.md §1). */
void tvsim__element_torques(const tvsim_session *s, double t, const double *y, tvsim__eval *ev);

/* friction.c: clutches and brakes, stick/slip and its root functions (physics.md §1). */
double tvsim__friction_capacity(const tvsim_session *s, int k, double t);
/* Torque of friction element k while it slips (+-capacity), else 0, N*m. */
double tvsim__friction_slip_torque(const tvsim_session *s, int k, double t);
/* Torque T of each stuck element (-lambda of its row) and every row's multiplier. */
void tvsim__friction_stuck_torques(const tvsim_session *s, const tvsim__eval *ev, double *torque,
                                   double *lambda);
/* g[k] per element: capacity appearing, slip reaching zero, or break-away. */
void tvsim__friction_roots(const tvsim_session *s, double t, const double *y, const double *stuck,
                           double *g);
/* Which elements' own root functions crossed zero at this return, and in
 * which state (0 none, else 1 + state). */
void tvsim__friction_own_roots(const tvsim_session *s, int at_root, const int *roots_found,
                               int *own_root);
/* One pass of the switching rules at (t, y) with the stuck torques of the
 * present mode; returns 1 if any state changed. released[] carries over passes. */
int tvsim__friction_switch(tvsim_session *s, double t, const double *y, const double *stuck,
                           const int *own_root, int *released);
/* The largest (|T| - capacity) / capacity over the elements at t, 0 if none
 * exceeds its capacity; stuck[] as from tvsim__friction_stuck_torques. */
double tvsim__friction_excess(const tvsim_session *s, double t, const double *stuck);
/* Stick and slip events for the elements whose state changed since stuck_before. */
void tvsim__friction_events(tvsim_session *s, double t, uint32_t stuck_before);

/* outputs.c: output channels. */
/* The channel table of this scenario; TVSIM_ENOMEM when out of memory. */
int tvsim__outputs_setup(tvsim_session *s);
/* The channel of element e's torque, of its slip power, or of link e's speed; -1 if none. */
typedef enum {
    TVSIM__OUT_ELEMENT_TORQUE,
    TVSIM__OUT_ELEMENT_POWER,
    TVSIM__OUT_LINK_OMEGA
} tvsim__out_kind;
int tvsim__outputs_find(const tvsim_session *s, tvsim__out_kind kind, int index);
void tvsim__outputs_eval(const tvsim_session *s, double t, const double *y, tvsim__eval *ev,
                         const double *tc, const double *lambda, double *out);

/* driver.c */
void tvsim__driver_setup(tvsim_session *s);
void tvsim__driver_eval(const tvsim_session *s, const tvsim__driver_state *d, tvsim__inputs *in,
                        double t, const double *y);
int tvsim__driver_holds_speed(const tvsim_session *s, double t, const double *y);
/* 1 if the driver reads the car's position x, y (a path to follow); else no
 * equation does, and the Newton matrix skips their columns. */
int tvsim__driver_reads_position(const tvsim_session *s);
int tvsim__driver_phases(const tvsim_session *s, double *times, const char **names, int max);

/* controller.c */
int tvsim__controller_setup(const tvsim_session *s, tvsim__controller_state *c, tvsim_error *err);
void tvsim__controller_eval(const tvsim_session *s, tvsim__controller_state *c, tvsim__inputs *in,
                            double t, const double *y, tvsim__eval *ev, double *ydot);
/* ECU mode between ticks: the commands and errors held since the last tick. */
void tvsim__controller_hold(tvsim__controller_state *c, int n_ctrl, tvsim__eval *ev,
                            double *ydot_ctrl);

/* session.c: the instruction set of the output interpolation, for tests
 * (every one gives the same samples bit for bit). isa < 0: the widest the
 * CPU has (the default). -1 when the CPU lacks it. */
enum { TVSIM__ISA_BASELINE = 0, TVSIM__ISA_AVX2, TVSIM__ISA_AVX512F, TVSIM__ISA_COUNT };
int tvsim__output_isa_supported(int isa);
int tvsim__session_set_output_isa(tvsim_session *s, int isa);

void tvsim__session_event(tvsim_session *s, double t, tvsim_event_kind kind, const char *fmt, ...)
    __attribute__((format(printf, 4, 5)));

#endif
