/* libtvsim: simulation of cars with torque-vectoring drivelines.
 *
 * One public header. Everything is reached through opaque handles; there is no
 * global state, so sessions may run side by side on any threads (one session is
 * used by one thread at a time). Errors are negative codes; tvsim_strerror()
 * names them, and a tvsim_error carries the JSON path and a sentence.
 *
 * Life of a run:
 *   tvsim_scenario_parse()  JSON text -> validated scenario (defaults filled in)
 *   tvsim_session_create()  scenario -> session at t = 0
 *   tvsim_session_advance() integrate to a time, buffering samples
 *   tvsim_session_read()    copy buffered samples into a caller-owned buffer
 *   tvsim_session_set_input() change a driver or actuator input between steps
 *   tvsim_session_reset() / tvsim_session_free()
 *
 * Units are SI throughout (s, m, rad, rad/s, N, N*m, kg, kg*m^2, W, J).
 * Physics references (physics.md §n) are to docs/physics.md.
 */
#ifndef TVSIM_TVSIM_H
#define TVSIM_TVSIM_H

#include <stddef.h>

#include "tvsim/version.h"

#ifdef __cplusplus
extern "C" {
#endif

/* The library's version, "MAJOR.MINOR.PATCH": TVSIM_VERSION_STRING of the build
 * that compiled libtvsim (the header's macros say which one a caller compiled
 * against). */
const char *tvsim_version(void);

/* Return codes: 0 is success, every error is negative. */
#define TVSIM_OK        0
#define TVSIM_EINVAL    (-1) /* a bad argument to an API call */
#define TVSIM_ESCENARIO (-2) /* the scenario document is invalid (see tvsim_error) */
#define TVSIM_ENOMEM    (-3) /* out of memory */
#define TVSIM_ESOLVER   (-4) /* the integrator failed; the session is now in error */
#define TVSIM_ENOINPUT  (-5) /* no input of that name in this session */
#define TVSIM_ESTATE    (-6) /* the session is in error; reset or free it */
#define TVSIM_EIO       (-7) /* a file could not be read */
#define TVSIM_ERANGE    (-8) /* a value is out of its allowed range */

/* The symbolic name of a return code ("TVSIM_ESCENARIO: invalid scenario"). */
const char *tvsim_strerror(int code);

/* Where and why something failed. path is a JSON pointer ("/driveline/params/r3")
 * or empty; message is the whole sentence, path first:
 * "/driveline/params/r3: must be > 0, got -0.01". */
typedef struct tvsim_error {
    int code;          /* one of the TVSIM_E* codes */
    char path[256];    /* JSON pointer of the offending field, "" when none */
    char message[512]; /* human-readable, starts with the path when there is one */
} tvsim_error;

/* ---------------------------------------------------------------------------
 * Scenarios (docs/scenario.md documents every field)
 * ------------------------------------------------------------------------- */

typedef struct tvsim_scenario tvsim_scenario;

/* Parse and validate a scenario document of len bytes (it need not be
 * NUL-terminated). On success *out owns the scenario; on failure *out is NULL
 * and err (if not NULL) says where and why. Never crashes on any input. */
int tvsim_scenario_parse(const char *json, size_t len, tvsim_scenario **out, tvsim_error *err);

/* Read a file and parse it. Files over TVSIM_MAX_DOCUMENT_BYTES are refused. */
int tvsim_scenario_load(const char *path, tvsim_scenario **out, tvsim_error *err);
/* tvsim_scenario_load() that reads on after an error wherever the rest of the
 * document still means the same (a value out of range or of the wrong type, an
 * unknown or duplicate field: the default stays) and reports up to max errors,
 * in document order, each with its JSON path. *n_errors gets how many were
 * found (at most max: reading stops there). An error that changes what the rest
 * means (a wrong mechanism, a wrong shape) ends the list. Returns the first
 * error's code, or TVSIM_OK with *out. */
int tvsim_scenario_load_all(const char *path, tvsim_scenario **out, tvsim_error *errors, int max,
                            int *n_errors);

#define TVSIM_MAX_DOCUMENT_BYTES (16u * 1024u * 1024u)

void tvsim_scenario_free(tvsim_scenario *scenario);

/* The scenario's name, mode ("vehicle" or "rig") and duration (s). */
const char *tvsim_scenario_name(const tvsim_scenario *scenario);
const char *tvsim_scenario_mode(const tvsim_scenario *scenario);
double tvsim_scenario_duration(const tvsim_scenario *scenario);

/* The mechanism on one axle (0 front, 1 rear): "open", "ayc", ..., "none" for
 * an undriven axle. A rig has one mechanism, returned for either axle. */
const char *tvsim_scenario_axle_mechanism(const tvsim_scenario *scenario, int axle);

/* A short label of the whole driveline for people and dashboards: "ayc (rear)",
 * "open (front) + ayc (rear), centre differential", "ntu (rig)". Writes at most
 * size bytes (NUL-terminated); returns the length it needed, as snprintf. */
int tvsim_scenario_driveline_label(const tvsim_scenario *scenario, char *buf, size_t size);

/* The Magic Formula tyre read from a .tir file for one axle (0 front, 1 rear),
 * or NULL when that axle's tyre is not "mf_tir" (physics.h, docs/tyres.md).
 * Its defaulted[] lists the optional keywords the file left out. */
struct tvsim_mf_tire;
const struct tvsim_mf_tire *tvsim_scenario_mf_tire(const tvsim_scenario *scenario, int axle);

/* The tyre of one axle (0 front, 1 rear) exactly as the body evaluates it, any
 * model (physics.h tvsim_tire_params; evaluate it with tvsim_tire_curve() or
 * tvsim_tire_eval()), or NULL for a rig or a bad axle. */
struct tvsim_tire_params;
const struct tvsim_tire_params *tvsim_scenario_tire(const tvsim_scenario *scenario, int axle);

/* The static load of one wheel of an axle (0 front, 1 rear), N: at rest on level
 * ground, half the axle's share m g f_front or m g (1 - f_front) (physics.md §5
 * eq. 15 with no acceleration or drag); 0 for a rig or a bad axle. */
double tvsim_scenario_static_wheel_load(const tvsim_scenario *scenario, int axle);

/* Set the output sample rate (Hz), as the CLI's --rate does. */
int tvsim_scenario_set_sample_rate(tvsim_scenario *scenario, double rate_hz);

/* The built-in vehicles, tires and mechanisms with their parameters, units and
 * defaults, as a JSON document. The caller frees the string with free(). */
char *tvsim_presets_json(void);

/* The JSON Schema (draft 2020-12) of scenario documents, generated from the
 * same parameter tables as the parser: members, types, ranges, units
 * ("x-unit"), defaults, and the members each mechanism and manoeuvre reads.
 * Rules between members stay the parser's (tvsim_scenario_parse). The caller
 * frees the string with free(). */
char *tvsim_scenario_schema_json(void);

/* ---------------------------------------------------------------------------
 * Sessions
 * ------------------------------------------------------------------------- */

typedef struct tvsim_session tvsim_session;

/* Build a session at t = 0 from a scenario. The sessions of one scenario share
 * one read-only copy of it, made by the first (memory per session); the
 * scenario may be freed or changed afterwards: its sessions keep what they were
 * made from. Sessions may be made from one scenario on several threads at once,
 * while nothing changes it. */
int tvsim_session_create(const tvsim_scenario *scenario, tvsim_session **out, tvsim_error *err);

void tvsim_session_free(tvsim_session *session);

/* Back to t = 0 with the scenario's initial state and inputs; clears an error. */
int tvsim_session_reset(tvsim_session *session);

/* Output channels: every sample is channel_count doubles, in this order. Names
 * and units follow docs/design.md ("yaw_rate", "rad/s"). Channel 0 is "t". */
size_t tvsim_session_channel_count(const tvsim_session *session);
const char *tvsim_session_channel_name(const tvsim_session *session, size_t index);
const char *tvsim_session_channel_unit(const tvsim_session *session, size_t index);
/* Index of a channel by name, or -1. */
int tvsim_session_channel_index(const tvsim_session *session, const char *name);

/* Samples are taken at t = k / sample_rate, k = 0, 1, ... */
double tvsim_session_sample_rate(const tvsim_session *session);

/* The simulated time (s) the session has reached. */
double tvsim_session_time(const tvsim_session *session);

/* Integrate to t_end (s). Samples are buffered inside the session, up to
 * TVSIM_SAMPLE_BUFFER samples: when the buffer is full, advance stops early
 * (still returning TVSIM_OK) and the caller reads, then calls again. Returns
 * TVSIM_ESOLVER when the integrator fails (tvsim_session_error() says how). */
int tvsim_session_advance(tvsim_session *session, double t_end);

#define TVSIM_SAMPLE_BUFFER 4096u

/* The sample buffer holds TVSIM_SAMPLE_BUFFER samples unless set otherwise: a
 * caller that reads after every short advance (a live server, one tick of
 * samples at a time) needs only a few, and saves channel_count * 8 bytes per
 * sample it does not keep. 1 <= max_samples <= TVSIM_SAMPLE_BUFFER; pending
 * samples are kept (TVSIM_ESTATE when more are pending than max_samples). */
int tvsim_session_set_sample_capacity(tvsim_session *session, size_t max_samples);
size_t tvsim_session_sample_capacity(const tvsim_session *session);

/* Every channel's value now, at tvsim_session_time() (channel_count doubles
 * into out), whether or not a sample falls there: what a co-simulation step
 * hands on. Does not touch the sample buffer. */
int tvsim_session_outputs(tvsim_session *session, double *out);

/* Number of buffered samples not yet read. */
size_t tvsim_session_pending(const tvsim_session *session);

/* Copy up to max_samples buffered samples (each channel_count doubles) into
 * buf, oldest first, and drop them from the buffer. Returns the number copied. */
size_t tvsim_session_read(tvsim_session *session, double *buf, size_t max_samples);

/* Advance and read in one call, with the samples written straight into buf
 * (up to max_samples rows of channel_count doubles), not copied out of the
 * session's buffer: the pending samples first, then the new ones until t_end
 * or until buf is full (advance then stops early, as when the session's
 * buffer is full, and the caller calls again). *n_read gets the rows written.
 * The samples, events and state are those of tvsim_session_advance() followed
 * by tvsim_session_read(); max_samples is not bounded by the session's buffer.
 * Returns what tvsim_session_advance() returns (TVSIM_EINVAL for a NULL
 * argument or max_samples 0); the samples written before a failure are kept. */
int tvsim_session_advance_read(tvsim_session *session, double t_end, double *buf,
                               size_t max_samples, size_t *n_read);

/* Inputs are the named signals a scenario drives: driver inputs ("steer" rad,
 * "drive_torque" N*m, "throttle" 0..1, "brake" N*m), actuator commands
 * ("tv_brake" N*m, ...) and road friction ("mu"). Setting one replaces its
 * time table by a constant from the current time on; the change takes effect
 * at the start of the next advance. */
int tvsim_session_set_input(tvsim_session *session, const char *name, double value);
/* The input's current value, into *value. */
int tvsim_session_get_input(const tvsim_session *session, const char *name, double *value);
size_t tvsim_session_input_count(const tvsim_session *session);
const char *tvsim_session_input_name(const tvsim_session *session, size_t index);
/* An input's unit ("rad", "N*m", "1"), the range tvsim_session_set_input()
 * accepts, and its value now. Any out pointer may be NULL. */
int tvsim_session_input_info(const tvsim_session *session, size_t index, const char **unit,
                             double *min, double *max, double *value);

/* Why the session is in error ("CV_CONV_FAILURE at t = 1.234 s: ..."), or NULL. */
const char *tvsim_session_error(const tvsim_session *session);

/* Discrete events (stick/slip switches, saturation, errors) since the last call. */
typedef enum tvsim_event_kind {
    TVSIM_EVENT_STICK = 1,  /* a friction element locked */
    TVSIM_EVENT_SLIP,       /* a friction element broke away */
    TVSIM_EVENT_INPUT,      /* an input was changed by the caller */
    TVSIM_EVENT_ERROR,      /* the integrator failed */
    TVSIM_EVENT_SATURATION, /* the TVD could not deliver the wanted yaw moment (or recovered) */
    TVSIM_EVENT_PHASE       /* a manoeuvre phase began ("steer", "dwell", ...) */
} tvsim_event_kind;

typedef struct tvsim_event {
    double t; /* s */
    tvsim_event_kind kind;
    char text[120]; /* e.g. "tv_brake stuck" */
} tvsim_event;

#define TVSIM_EVENT_BUFFER 256u

/* Copy up to max events into buf and drop them. Returns the number copied.
 * When more than TVSIM_EVENT_BUFFER accumulate unread, the oldest are dropped. */
size_t tvsim_session_read_events(tvsim_session *session, tvsim_event *buf, size_t max);

/* Integrator statistics, summed over the whole run (across re-initialisations). */
typedef struct tvsim_solver_stats {
    long steps;         /* internal steps */
    long rhs_evals;     /* right-hand-side evaluations, including Jacobian ones */
    long jac_evals;     /* Jacobian evaluations */
    long lin_setups;    /* linear solver setups */
    long nonlin_iters;  /* Newton iterations */
    long error_fails;   /* local error test failures */
    long root_evals;    /* root-function evaluations */
    long reinits;       /* re-initialisations at discontinuities */
    long mode_switches; /* stick/slip changes */
    long output_evals;  /* model evaluations made for output samples (nodes or samples) */
    long exact_steps;   /* steps whose samples were all evaluated from the model */
    long shared_nodes;  /* output nodes taken from the previous step's end, not evaluated */
} tvsim_solver_stats;

void tvsim_session_stats(const tvsim_session *session, tvsim_solver_stats *stats);

/* Energy bookkeeping (J), integrated alongside the state: the kinetic energy
 * now and at t = 0, the work of the driving sources (motors, prescribed
 * torques), and everything dissipated (friction elements, tyres, aero, rolling
 * resistance, brakes). Balance: kinetic - kinetic0 = work - dissipated. */
typedef struct tvsim_energy {
    double kinetic;
    double kinetic0;
    double work;
    double dissipated;
} tvsim_energy;

void tvsim_session_energy(const tvsim_session *session, tvsim_energy *energy);

/* ---------------------------------------------------------------------------
 * KPIs: summary figures of a run, fed with the samples as they are read
 * ------------------------------------------------------------------------- */

typedef struct tvsim_kpi tvsim_kpi;

/* An accumulator for the channels of this session (it keeps no samples). */
tvsim_kpi *tvsim_kpi_create(const tvsim_session *session);
/* Feed n samples as returned by tvsim_session_read(). */
void tvsim_kpi_add(tvsim_kpi *kpi, const double *samples, size_t n);
/* One JSON object of KPIs with their units, e.g.
 * {"duration":{"value":10,"unit":"s"},"max_yaw_rate":{"value":0.31,"unit":"rad/s"},...}.
 * The energy figures are read from the session. The caller frees with free(). */
char *tvsim_kpi_json(const tvsim_kpi *kpi, const tvsim_session *session);
void tvsim_kpi_free(tvsim_kpi *kpi);

#ifdef __cplusplus
}
#endif

#endif /* TVSIM_TVSIM_H */
