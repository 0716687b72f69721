/* Sessions: CVODE integration with stops at discontinuities, stick/slip roots,
 * the sample and event buffers, and the public session API. */
#include <assert.h>
#include <float.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <cvode/cvode.h>

#include "newton.h"
#include "session.h"

static int rhs_fn(sunrealtype t, N_Vector y, N_Vector ydot, void *user)
{
    tvsim_session *s = user;
    tvsim__eval ev;
    double *yd = N_VGetArrayPointer(ydot);
    tvsim__model_eval(s, t, N_VGetArrayPointer(y), &ev, yd);
    for (int i = 0; i < s->n_state; i++)
        if (!isfinite(yd[i])) return 1; /* recoverable: CVODE retries with a smaller step */
    return 0;
}

/* CVODE's Newton matrix through newton.c: its own Jacobian and factor. */
static int linsys_fn(sunrealtype t, N_Vector y, N_Vector fy, SUNMatrix a, sunbooleantype jok,
                     sunbooleantype *jcur, sunrealtype gamma, void *user, N_Vector tmp1,
                     N_Vector tmp2, N_Vector tmp3)
{
    (void)a;
    (void)tmp3;
    tvsim_session *s = user;
    int cur = 0;
    int rc = tvsim__newton_linsys(s->ls, s->cvode, t, y, fy, jok, &cur, gamma, tmp1, tmp2);
    *jcur = cur ? SUNTRUE : SUNFALSE;
    return rc;
}

static int root_fn(sunrealtype t, N_Vector y, sunrealtype *g, void *user)
{
    tvsim__model_roots(user, t, N_VGetArrayPointer(y), g);
    return 0;
}

/* CVODE's own messages go into the session instead of stderr. */
static void cvode_error_handler(int code, const char *module, const char *function, char *msg,
                                void *user)
{
    tvsim_session *s = user;
    if (code < 0) snprintf(s->error, sizeof s->error, "%s: %s", function, msg);
}

/* The event ring grows on demand, doubling up to TVSIM_EVENT_BUFFER: most
 * sessions have a few events between reads (memory per session). */
static void grow_events(tvsim_session *s)
{
    size_t cap = s->event_cap * 2 < TVSIM_EVENT_BUFFER ? s->event_cap * 2 : TVSIM_EVENT_BUFFER;
    tvsim_event *ring = malloc(sizeof *ring * cap);
    if (!ring) return; /* out of memory: the ring stays as it is and drops the oldest */
    for (size_t i = 0; i < s->event_count; i++) /* oldest first, from slot 0 */
        ring[i] = s->events[(s->event_head + i) % s->event_cap];
    free(s->events);
    s->events = ring;
    s->event_cap = cap;
    s->event_head = 0;
}

void tvsim__session_event(tvsim_session *s, double t, tvsim_event_kind kind, const char *fmt, ...)
{
    size_t slot;
    if (s->event_count == s->event_cap && s->event_cap < TVSIM_EVENT_BUFFER) grow_events(s);
    if (s->event_count == s->event_cap) { /* full: drop the oldest */
        s->event_head = (s->event_head + 1) % s->event_cap;
        s->event_count--;
    }
    slot = (s->event_head + s->event_count) % s->event_cap;
    tvsim_event *e = &s->events[slot];
    e->t = t;
    e->kind = kind;
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(e->text, sizeof e->text, fmt, ap);
    va_end(ap);
    s->event_count++;
}

/* Add CVODE's counters (reset by every CVodeReInit) into st. */
static void add_cvode_stats(void *cvode, tvsim_solver_stats *st)
{
    long v = 0;
    if (!cvode) return;
    void *mem = cvode;
    if (CVodeGetNumSteps(mem, &v) == CV_SUCCESS) st->steps += v;
    if (CVodeGetNumRhsEvals(mem, &v) == CV_SUCCESS) st->rhs_evals += v;
    if (CVodeGetNumLinRhsEvals(mem, &v) == CV_SUCCESS) st->rhs_evals += v;
    if (CVodeGetNumJacEvals(mem, &v) == CV_SUCCESS) st->jac_evals += v;
    if (CVodeGetNumLinSolvSetups(mem, &v) == CV_SUCCESS) st->lin_setups += v;
    if (CVodeGetNumNonlinSolvIters(mem, &v) == CV_SUCCESS) st->nonlin_iters += v;
    if (CVodeGetNumErrTestFails(mem, &v) == CV_SUCCESS) st->error_fails += v;
    if (CVodeGetNumGEvals(mem, &v) == CV_SUCCESS) st->root_evals += v;
}

static void accumulate_stats(tvsim_session *s)
{
    add_cvode_stats(s->cvode, &s->stats_done);
}

static double *ring_slot(tvsim_session *s, size_t i)
{
    assert(s->sample_head < s->sample_cap && i < s->sample_cap);
    return &s->samples[((s->sample_head + i) % s->sample_cap) * (size_t)s->n_channels];
}

/* Relative check of the interpolant against the model at the check point, per
 * channel range: 10x under the accuracy guard's bounds (tests/unit/test_output.c). */
static const double check_rel[] = {[TVSIM__INTERP_SMOOTH] = 1e-6, [TVSIM__INTERP_TIGHT] = 1e-7};

/* Each channel's range over the model's evaluations so far (interpolated
 * output checks against it): rows rows of channels at v (session.c's
 * instruction-set versions, below). */
static void keep_ranges(tvsim_session *s, const double *v, int rows);
static void keep_range(tvsim_session *s, const double *v)
{
    keep_ranges(s, v, 1);
}

/* The manoeuvre's phases that began by ts, looked up only when one is due. */
static void phases_due(tvsim_session *s, double ts)
{
    if (s->next_phase_t > ts + 1e-9) return;
    double phase_t[8];
    const char *phase_name[8];
    int n_phase = tvsim__driver_phases(s, phase_t, phase_name, 8);
    while (s->driver.next_phase < n_phase && phase_t[s->driver.next_phase] <= ts + 1e-9) {
        tvsim__session_event(s, phase_t[s->driver.next_phase], TVSIM_EVENT_PHASE, "%s",
                             phase_name[s->driver.next_phase]);
        s->driver.next_phase++;
    }
    s->next_phase_t = s->driver.next_phase < n_phase ? phase_t[s->driver.next_phase] : INFINITY;
}

/* A saturation event when the sample at ts has the flag the last one had not. */
static void saturation_due(tvsim_session *s, double ts)
{
    if (s->sample_saturated == s->last_saturated) return;
    tvsim__session_event(s, ts, TVSIM_EVENT_SATURATION,
                         s->sample_saturated ? "torque vectoring saturated"
                                             : "torque vectoring within limits");
    s->last_saturated = s->sample_saturated;
}

/* The sample at ts is in its ring slot: count it and announce what happened by ts. */
static void sample_done(tvsim_session *s, double ts)
{
    s->sample_count++;
    s->next_sample++;
    s->steps_since_sample = 0;
    phases_due(s, ts);
    saturation_due(s, ts);
}

/* n samples from ts_first to ts_last, all with the flag sample_saturated, are
 * in their slots: the events sample_done would announce sample by sample, in
 * the same order (the flag can only change at the first). */
static void samples_done(tvsim_session *s, long n, double ts_first, double ts_last)
{
    s->sample_count += (size_t)n;
    s->next_sample += n;
    s->steps_since_sample = 0;
    phases_due(s, ts_first);
    saturation_due(s, ts_first);
    phases_due(s, ts_last);
}

/* The sample at s->t from the model at (s->t, s->y). */
static void emit_sample(tvsim_session *s)
{
    assert(s->sample_count < s->sample_cap); /* callers stop when the ring is full */
    double *out = ring_slot(s, s->sample_count);
    tvsim__model_outputs(s, s->t, N_VGetArrayPointer(s->y), out);
    s->stats_done.output_evals++;
    keep_range(s, out);
    sample_done(s, s->t);
}

static double ecu_tick_time(const tvsim_session *s, long k)
{
    return (double)k / s->sc->controller.sample_rate;
}

/* ECU mode: the controller runs at this tick and its commands are held. */
static void ecu_sample(tvsim_session *s)
{
    double *y = N_VGetArrayPointer(s->y);
    double *ydot = calloc((size_t)s->n_state, sizeof(double));
    tvsim__eval ev;
    s->ctrl.ecu_mode = 0;
    tvsim__model_eval(s, s->t, y, &ev, ydot);
    s->ctrl.ecu_mode = 1;
    s->ctrl.ecu_ev = ev;
    if (ydot) memcpy(s->ctrl.ecu_dc, &ydot[s->i_ctrl], sizeof(double) * (size_t)s->n_ctrl);
    free(ydot);
    while (ecu_tick_time(s, s->ctrl.next_ecu_tick) <= s->t + 1e-12 * (1.0 + fabs(s->t)))
        s->ctrl.next_ecu_tick++;
}

static double sample_time(const tvsim_session *s, long k)
{
    return (double)k / s->sc->sample_rate;
}

/* The next discontinuity: a table breakpoint or an ECU tick. */
static double next_stop_time(tvsim_session *s)
{
    double reached = s->t + 1e-12 * (1.0 + fabs(s->t)); /* within round-off of now */
    while (s->next_breakpoint < s->n_breakpoints && s->breakpoints[s->next_breakpoint] <= reached)
        s->next_breakpoint++;
    double stop =
        s->next_breakpoint < s->n_breakpoints ? s->breakpoints[s->next_breakpoint] : INFINITY;
    if (s->ctrl.ecu_mode && ecu_tick_time(s, s->ctrl.next_ecu_tick) < stop)
        stop = ecu_tick_time(s, s->ctrl.next_ecu_tick);
    return stop;
}

static void set_next_stop(tvsim_session *s)
{
    double stop = next_stop_time(s);
    s->pending_stop = stop;
    /* SUNDIALS 6.4 has no CVodeClearStopTime and keeps an old one across
     * CVodeReInit, so "no stop" is a stop far away. */
    CVodeSetStopTime(s->cvode, isfinite(stop) ? stop : 1e30);
}

/* Re-initialise at s->t after a discontinuity: resolve stick/slip first. */
static int reinit(tvsim_session *s, int at_root, const int *roots)
{
    double *y = N_VGetArrayPointer(s->y);
    if (s->ctrl.ecu_mode &&
        ecu_tick_time(s, s->ctrl.next_ecu_tick) <= s->t + 1e-12 * (1.0 + fabs(s->t)))
        ecu_sample(s);
    int changed = tvsim__model_resolve_friction(s, s->t, y, at_root, roots);
    if (changed < 0) return TVSIM_ESCENARIO;
    if (changed) s->stats_done.mode_switches++;
    accumulate_stats(s);
    if (CVodeReInit(s->cvode, s->t, s->y) != CV_SUCCESS) return TVSIM_ESOLVER;
    s->stats_done.reinits++;
    set_next_stop(s);
    s->need_reinit = 0;
    s->step_open = 0;    /* the old step's polynomial is gone */
    s->start_smooth = 0; /* the next step starts at a discontinuity */
    s->end_row = -1;
    s->cv_t = s->t;
    return TVSIM_OK;
}

static int fail(tvsim_session *s, const char *what, double t)
{
    char detail[sizeof s->error];
    snprintf(detail, sizeof detail, "%s", s->error);
    snprintf(s->error, sizeof s->error, "%.60s at t = %.6g s%s%.160s", what, t,
             detail[0] ? ": " : "", detail);
    s->failed = 1;
    tvsim__session_event(s, t, TVSIM_EVENT_ERROR, "%.110s", s->error);
    return TVSIM_ESOLVER;
}

/* fail() named by CVODE's return flag. */
static int fail_cvode(tvsim_session *s, int flag, double t)
{
    char *name = CVodeGetReturnFlagName(flag); /* malloc'd by SUNDIALS */
    int rc = fail(s, name ? name : "CVODE failure", t);
    free(name);
    return rc;
}

static int collect_breakpoints(tvsim_session *s)
{
    double phase_t[8];
    const char *phase_name[8];
    int n_phase = tvsim__driver_phases(s, phase_t, phase_name, 8);
    size_t total = (size_t)n_phase;
    for (int i = 0; i < s->sc->n_signals; i++)
        total += s->sc->signals[i].table.n;
    free(s->breakpoints);
    s->breakpoints = malloc(sizeof(double) * (total + 1));
    if (!s->breakpoints) return TVSIM_ENOMEM;
    size_t n = 0;
    for (int i = 0; i < s->sc->n_signals; i++) {
        const tvsim__table *tb = &s->sc->signals[i].table;
        if (tb->n < 2) continue;
        for (size_t k = 0; k < tb->n; k++)
            if (tb->t[k] > 0.0) s->breakpoints[n++] = tb->t[k];
    }
    for (int i = 0; i < n_phase; i++) /* manoeuvre phases are discontinuities too */
        if (phase_t[i] > 0.0) s->breakpoints[n++] = phase_t[i];
    /* Sort (insertion: tables are already sorted, so this is near-linear per
     * table) and drop duplicates. */
    for (size_t i = 1; i < n; i++) {
        double v = s->breakpoints[i];
        size_t j = i;
        while (j > 0 && s->breakpoints[j - 1] > v) {
            s->breakpoints[j] = s->breakpoints[j - 1];
            j--;
        }
        s->breakpoints[j] = v;
    }
    size_t u = 0;
    for (size_t i = 0; i < n; i++)
        if (u == 0 || s->breakpoints[i] > s->breakpoints[u - 1])
            s->breakpoints[u++] = s->breakpoints[i];
    s->n_breakpoints = u;
    s->next_breakpoint = 0;
    return TVSIM_OK;
}

/* Absolute tolerances per state component, scaled from solver.atol (speeds). */
static void set_abstol(tvsim_session *s)
{
    double *a = N_VGetArrayPointer(s->abstol), base = s->sc->solver.atol;
    for (int i = 0; i < s->n_state; i++)
        a[i] = base;
    if (s->sc->mode == TVSIM__MODE_VEHICLE) {
        a[s->i_body + 0] = a[s->i_body + 1] = 100.0 * base; /* positions, m */
        for (int i = s->i_relax; i < s->i_work; i++)
            a[i] = 0.01 * base; /* slips */
    }
    a[s->i_work] = a[s->i_work + 1] = a[s->i_work + 2] = 1000.0 * base; /* energies, J */
}

static int start_state(tvsim_session *s, tvsim_error *err)
{
    double *y = N_VGetArrayPointer(s->y);
    memset(s->in.overridden, 0, sizeof s->in.overridden);
    for (int k = 0; k < s->dl.n_friction; k++)
        s->dl.state[k] = TVSIM__FRICTION_OPEN;
    if (!tvsim__driveline_mode(&s->dl, err)) return TVSIM_ESCENARIO;
    s->t = 0.0;
    s->next_sample = 0;
    s->sample_head = s->sample_count = 0;
    s->event_head = s->event_count = 0;
    s->failed = 0;
    s->error[0] = '\0';
    memset(&s->stats_done, 0, sizeof s->stats_done);
    tvsim__newton_reset_counts(s->ls);
    tvsim__model_initial_state(s, y);
    memset(s->in.auto_on, 0, sizeof s->in.auto_on);
    s->ctrl.speed_torque = 0.0;
    s->ctrl.sat_held = 0;
    s->last_saturated = 0;
    s->ctrl.next_ecu_tick = 0;
    s->driver.next_phase = 0;
    {
        double phase_t[8];
        const char *phase_name[8];
        s->next_phase_t =
            tvsim__driver_phases(s, phase_t, phase_name, 8) > 0 ? phase_t[0] : INFINITY;
    }
    if (s->ctrl.ecu_mode) ecu_sample(s);
    if (tvsim__model_resolve_friction(s, 0.0, y, 0, NULL) < 0) {
        if (err) *err = s->rhs_error;
        return TVSIM_ESCENARIO;
    }
    /* The trimmed start; then the ECU's commands and the friction elements
     * again, at the trimmed speeds (docs/scenario.md "Initial state"). */
    s->trim_iterations = tvsim__model_trim(s, y);
    if (s->trim_iterations > 0) {
        if (s->ctrl.ecu_mode) ecu_sample(s);
        if (tvsim__model_resolve_friction(s, 0.0, y, 0, NULL) < 0) {
            if (err) *err = s->rhs_error;
            return TVSIM_ESCENARIO;
        }
    }
    s->kinetic0 = tvsim__model_kinetic_energy(s, y);
    s->next_breakpoint = 0;
    s->need_reinit = 0;
    s->step_open = 0;
    s->start_smooth = 0;
    s->end_row = -1;
    s->check_sample = -1;
    s->out_failed = 0;
    s->cv_t = 0.0;
    s->y_stale = 0;
    s->steps_since_sample = 0;
    for (int c = 0; c < s->n_channels; c++) {
        s->ch_lo[c] = INFINITY;
        s->ch_hi[c] = -INFINITY;
    }
    return TVSIM_OK;
}

int tvsim_session_create(const tvsim_scenario *scenario, tvsim_session **out, tvsim_error *err)
{
    if (!scenario || !out)
        return tvsim__fail(err, TVSIM_EINVAL, NULL, "scenario and out must not be NULL");
    *out = NULL;
    tvsim_session *s = calloc(1, sizeof *s);
    /* Not calloc: a slot is written before it is read. It grows when full. */
    tvsim_event *events = s ? malloc(sizeof *events * TVSIM__EVENTS_FIRST) : NULL;
    if (!s || !events) {
        free(s);
        free(events);
        return tvsim__fail(err, TVSIM_ENOMEM, NULL, "out of memory");
    }
    s->events = events;
    s->event_cap = TVSIM__EVENTS_FIRST;
    s->sc = tvsim__scenario_share(scenario); /* not a copy per session (scenario.c) */
    int rc = s->sc ? TVSIM_OK : TVSIM_ENOMEM;
    if (rc == TVSIM_OK) rc = tvsim__model_setup(s, err);
    if (rc == TVSIM_OK) rc = collect_breakpoints(s);
    if (rc == TVSIM_OK && SUNContext_Create(NULL, &s->ctx) != 0) rc = TVSIM_ENOMEM;
    if (rc == TVSIM_OK) {
        s->sample_cap = TVSIM_SAMPLE_BUFFER;
        s->samples = malloc(sizeof(double) * s->sample_cap * (size_t)s->n_channels);
        s->y = N_VNew_Serial(s->n_state, s->ctx);
        s->abstol = N_VNew_Serial(s->n_state, s->ctx);
        s->jac = SUNDenseMatrix(s->n_state, s->n_state, s->ctx);
        s->y_end = N_VNew_Serial(s->n_state, s->ctx);
        s->y_tmp = N_VNew_Serial(s->n_state, s->ctx);
        s->node_out = malloc(sizeof(double) * TVSIM__OUT_NODES * (size_t)s->n_channels);
        s->ch_lo = malloc(sizeof(double) * 3 * (size_t)s->n_channels);
        if (s->ch_lo) {
            s->ch_hi = s->ch_lo + s->n_channels;
            s->ch_rel = s->ch_hi + s->n_channels;
            for (int c = 0; c < s->n_channels; c++) { /* time and flags are never checked */
                const int interp = s->channels[c].interp;
                s->ch_rel[c] = interp == TVSIM__INTERP_SMOOTH || interp == TVSIM__INTERP_TIGHT
                                   ? check_rel[interp]
                                   : 0.0;
            }
        }
        if (!s->samples || !s->y || !s->abstol || !s->jac || !s->y_end || !s->y_tmp ||
            !s->node_out || !s->ch_lo)
            rc = TVSIM_ENOMEM;
        else { /* CVODE clones s->y: its vectors all get the optimised operations */
            tvsim__session_set_output_isa(s, -1);
            tvsim__nvector_fast_ops(s->y);
            tvsim__nvector_fast_ops(s->abstol);
            tvsim__nvector_fast_ops(s->y_end);
            tvsim__nvector_fast_ops(s->y_tmp);
        }
    }
    if (rc == TVSIM_OK) {
        s->ls = tvsim__newton_solver(s->n_state, s->ctx); /* newton.c */
        if (s->ls) {
            tvsim__newton_set_rhs(s->ls, rhs_fn, s);
            tvsim__model_jacobian_structure(s, s->ls);
        }
        s->cvode = CVodeCreate(s->sc->solver.adams ? CV_ADAMS : CV_BDF, s->ctx);
        if (!s->ls || !s->cvode) rc = TVSIM_ENOMEM;
    }
    if (rc == TVSIM_OK) rc = start_state(s, err);
    if (rc == TVSIM_OK) {
        set_abstol(s);
        int f = CVodeInit(s->cvode, rhs_fn, 0.0, s->y);
        f = f ? f : CVodeSetUserData(s->cvode, s);
        f = f ? f : CVodeSetErrHandlerFn(s->cvode, cvode_error_handler, s);
        f = f ? f : CVodeSVtolerances(s->cvode, s->sc->solver.rtol, s->abstol);
        f = f ? f : CVodeSetLinearSolver(s->cvode, s->ls, s->jac);
        f = f ? f : CVodeSetLinSysFn(s->cvode, linsys_fn);
        f = f ? f : CVodeSetMaxNumSteps(s->cvode, s->sc->solver.max_steps);
        if (!f && s->sc->solver.max_step > 0) f = CVodeSetMaxStep(s->cvode, s->sc->solver.max_step);
        if (!f && tvsim__model_root_count(s) > 0) {
            f = CVodeRootInit(s->cvode, tvsim__model_root_count(s), root_fn);
            f = f ? f : CVodeSetNoInactiveRootWarn(s->cvode);
        }
        if (f) {
            char *name = CVodeGetReturnFlagName(f);
            rc = tvsim__fail(err, TVSIM_ESOLVER, "/solver", "CVODE set-up failed: %s",
                             name ? name : "?");
            free(name);
        } else
            set_next_stop(s);
    }
    if (rc != TVSIM_OK) {
        if (err && err->code == 0) tvsim__fail(err, rc, NULL, "%s", tvsim_strerror(rc));
        tvsim_session_free(s);
        return rc;
    }
    emit_sample(s);
    *out = s;
    return TVSIM_OK;
}

void tvsim_session_free(tvsim_session *s)
{
    if (!s) return;
    if (s->cvode) CVodeFree(&s->cvode);
    if (s->ls) SUNLinSolFree(s->ls);
    if (s->jac) SUNMatDestroy(s->jac);
    if (s->y) N_VDestroy(s->y);
    if (s->abstol) N_VDestroy(s->abstol);
    if (s->y_end) N_VDestroy(s->y_end);
    if (s->y_tmp) N_VDestroy(s->y_tmp);
    free(s->node_out);
    free(s->ch_lo);
    if (s->ctx) SUNContext_Free(&s->ctx);
    tvsim__driveline_release(&s->dl);
    tvsim__scenario_unshare(s->sc);
    free(s->breakpoints);
    free(s->channels);
    free(s->out_copies);
    free(s->out_computed);
    free(s->samples);
    free(s->events);
    free(s);
}

int tvsim_session_reset(tvsim_session *s)
{
    if (!s) return TVSIM_EINVAL;
    tvsim_error err;
    int rc = start_state(s, &err);
    if (rc != TVSIM_OK) return rc;
    if (CVodeReInit(s->cvode, 0.0, s->y) != CV_SUCCESS) return TVSIM_ESOLVER;
    set_next_stop(s);
    emit_sample(s);
    return TVSIM_OK;
}

/* ------------------------------------------------------------------------- */
/* Interpolated output (docs/scenario.md "Solver"): CVODE takes one step at a
 * time; the channels are evaluated at Chebyshev nodes inside the step (from
 * CVODE's own polynomial of the states) and interpolated at the samples in
 * it. A check point, the flags and the step's length decide when a step's
 * samples are evaluated from the model instead. */

/* Lagrange coefficients of the step's interpolant at t, in the first form
 * l_j(t) = w_j prod_{i != j} (t - t_i) with w_j = 1 / prod_{i != j} (t_j - t_i)
 * from step_prepare: products before and after j, no division per sample. */
static inline __attribute__((always_inline)) void node_coefficients(const tvsim_session *s,
                                                                    double t, double *c)
{
    const int m = s->step_nodes;
    double d[TVSIM__OUT_NODES], before = 1.0, after = 1.0;
    for (int j = 0; j < m; j++) {
        d[j] = t - s->node_t[j];
        c[j] = before;
        before *= d[j];
    }
    for (int j = m - 1; j >= 0; j--) {
        c[j] *= after * s->node_w[j];
        after *= d[j];
    }
}

/* Channels per block of the interpolation: a block's node rows stay in
 * registers while it is written into every sample of a run. */
#define TVSIM__INTERP_BLOCK 8
/* Samples per pass over the blocks: their rows (about 600 bytes each for a
 * vehicle) stay in the L1 cache while every block is written into them. */
#define TVSIM__INTERP_RUN 32

/* A block as one vector (GCC's vector extension): four xmm registers on the
 * baseline, two ymm with AVX2, one zmm with AVX-512; element by element the
 * same operations, whatever the registers. */
typedef double tvsim__block_v __attribute__((vector_size(8 * TVSIM__INTERP_BLOCK)));
typedef long long tvsim__mask_v __attribute__((vector_size(8 * TVSIM__INTERP_BLOCK)));

/* The lanes of an 8-bit mask as a vector mask (all ones where set). */
static inline __attribute__((always_inline)) void lanes(unsigned bits, tvsim__mask_v *v)
{
    for (int e = 0; e < TVSIM__INTERP_BLOCK; e++)
        (*v)[e] = bits >> e & 1 ? -1LL : 0;
}

/* a's lanes of mask taken from v: a bitwise select, exact. */
static inline __attribute__((always_inline)) void
select_lanes(tvsim__block_v *a, const tvsim__block_v *v, const tvsim__mask_v *mask)
{
    *a = (tvsim__block_v)(((tvsim__mask_v)*a & ~*mask) | ((tvsim__mask_v)*v & *mask));
}

/* One block with copied or time lanes at n samples: interpolated (when
 * interp), the copied lanes node 0's value, the time lanes (when time) the
 * sample time. interp and time constants where inlined. */
static inline __attribute__((always_inline)) void
interp_samples(const double (*c)[TVSIM__INTERP_RUN], const double *ts, int n, int m,
               const tvsim__block_v *row, const tvsim__mask_v *copy_mask,
               const tvsim__mask_v *time_mask, int interp, int time, double *o, size_t nc)
{
    for (int i = 0; i < n; i++, o += nc) {
        tvsim__block_v a = row[0];
        if (interp) {
            a = c[0][i] * row[0];
            for (int j = 1; j < m; j++)
                a += c[j][i] * row[j];
            select_lanes(&a, &row[0], copy_mask);
        }
        if (time) {
            tvsim__block_v t = {0};
            t += ts[i];
            select_lanes(&a, &t, time_mask);
        }
        memcpy(o, &a, sizeof a);
    }
}

/* Every channel at n samples (rows out, n_channels apart) with coefficients
 * c[j][i] of node j at sample i from m nodes: block by block, each block's m
 * node rows loaded once and the samples walked. An interpolated channel is
 * c_0 f_0 + c_1 f_1 + ... in that order, as for one sample alone, so a run
 * gives the bits that sample by sample would, and blocks may overlap. The
 * copied lanes take node 0's value, the time lanes the sample time. m a
 * constant where inlined, so the loops over the nodes unroll. */
static inline __attribute__((always_inline)) void
interp_channels(const tvsim_session *s, const double (*c)[TVSIM__INTERP_RUN], const double *ts,
                int n, int m, double *out)
{
    const double *f = s->node_out;
    const size_t nc = (size_t)s->n_channels;
    if (nc < TVSIM__INTERP_BLOCK) {
        for (int i = 0; i < n; i++) {
            double *o = &out[(size_t)i * nc];
            for (size_t k = 0; k < nc; k++) {
                double a = c[0][i] * f[k];
                for (int j = 1; j < m; j++)
                    a += c[j][i] * f[(size_t)j * nc + k];
                o[k] = a;
            }
            for (int j = 0; j < s->n_copied;
                 j++) /* held exactly: a sum of equal values may not be */
                o[s->copied[j]] = f[s->copied[j]];
            for (int j = 0; j < s->n_time_channels; j++)
                o[s->time_channel[j]] = ts[i];
        }
        return;
    }
    for (int b = 0; b < s->n_blocks; b++) {
        const size_t k = (size_t)s->block[b];
        tvsim__block_v row[TVSIM__OUT_NODES_MAX];
        for (int j = 0; j < m; j++)
            memcpy(&row[j], &f[(size_t)j * nc + k], sizeof row[j]); /* unaligned loads */
        double *o = &out[k];
        const unsigned copy = s->block_copy[b], time = s->block_time[b];
        if (!copy && !time) { /* every lane interpolated: most blocks */
            for (int i = 0; i < n; i++, o += nc) {
                tvsim__block_v a = c[0][i] * row[0];
                for (int j = 1; j < m; j++)
                    a += c[j][i] * row[j];
                memcpy(o, &a, sizeof a); /* and stores */
            }
            continue;
        }
        /* Copied lanes held exactly (a sum of equal values may not be), time
         * lanes the sample time. */
        tvsim__mask_v copy_mask = {0}, time_mask = {0};
        lanes(copy, &copy_mask);
        lanes(time, &time_mask);
        if ((copy | time) == (1u << TVSIM__INTERP_BLOCK) - 1) /* nothing to interpolate */
            interp_samples(c, ts, n, m, row, &copy_mask, &time_mask, 0, time != 0, o, nc);
        else if (!time)
            interp_samples(c, ts, n, m, row, &copy_mask, &time_mask, 1, 0, o, nc);
        else
            interp_samples(c, ts, n, m, row, &copy_mask, &time_mask, 1, 1, o, nc);
    }
}

/* The times ts and Lagrange coefficients c[j][i] (node_coefficients) of the r
 * samples from k, 8 side by side: in each lane the operations of
 * sample_time and node_coefficients for that sample, in the same order
 * ((double)k + i is exact below 2^53, so the times are those of sample_time). */
static inline __attribute__((always_inline)) void run_coefficients(const tvsim_session *s, long k,
                                                                   int r, int m, double *ts,
                                                                   double (*c)[TVSIM__INTERP_RUN])
{
    const tvsim__block_v lane = {0, 1, 2, 3, 4, 5, 6, 7};
    for (int i = 0; i < r; i += TVSIM__INTERP_BLOCK) {
        tvsim__block_v t = lane + (double)(k + i), d[TVSIM__OUT_NODES_MAX], before = {0}, after;
        t /= s->sc->sample_rate;
        memcpy(&ts[i], &t, sizeof t);
        before += 1.0;
        after = before;
        for (int j = 0; j < m; j++) {
            d[j] = t - s->node_t[j];
            memcpy(&c[j][i], &before, sizeof before);
            before *= d[j];
        }
        for (int j = m - 1; j >= 0; j--) {
            tvsim__block_v cj;
            memcpy(&cj, &c[j][i], sizeof cj);
            cj *= after * s->node_w[j];
            memcpy(&c[j][i], &cj, sizeof cj);
            after *= d[j];
        }
    }
}

/* The samples k0 .. k0 + n - 1 of the open step, interpolated into rows out
 * (n_channels apart): TVSIM__INTERP_RUN samples a pass. */
static inline __attribute__((always_inline)) void interpolate_m(const tvsim_session *s, long k0,
                                                                long n, int m, double *out)
{
    const size_t nc = (size_t)s->n_channels;
    double c[TVSIM__OUT_NODES_MAX][TVSIM__INTERP_RUN], ts[TVSIM__INTERP_RUN];
    for (long i0 = 0; i0 < n; i0 += TVSIM__INTERP_RUN) {
        const int r = n - i0 < TVSIM__INTERP_RUN ? (int)(n - i0) : TVSIM__INTERP_RUN;
        run_coefficients(s, k0 + i0, r, m, ts, c);
        interp_channels(s, c, ts, r, m, &out[(size_t)i0 * nc]);
    }
}

static inline __attribute__((always_inline)) void interpolate_body(const tvsim_session *s, long k0,
                                                                   long n, double *out)
{
    switch (s->step_nodes) { /* TVSIM__OUT_NODES_MIN to _MAX (step_prepare) */
    case 3:
        interpolate_m(s, k0, n, 3, out);
        break;
    case 4:
        interpolate_m(s, k0, n, 4, out);
        break;
    default:
        assert(s->step_nodes == 5);
        interpolate_m(s, k0, n, 5, out);
        break;
    }
}

static inline __attribute__((always_inline)) void keep_ranges_body(tvsim_session *s,
                                                                   const double *v, int rows)
{
    const int nc = s->n_channels;
    double *lo = s->ch_lo, *hi = s->ch_hi;
    for (int r = 0; r < rows; r++, v += nc)
        for (int c = 0; c < nc; c++) {
            lo[c] = v[c] < lo[c] ? v[c] : lo[c];
            hi[c] = v[c] > hi[c] ? v[c] : hi[c];
        }
}

/* Each channel of the open step against its check (step_prepare), m nodes
 * with the check point's coefficients c: bit 0 when it is the same at every
 * node and the check point, bit 1 when the interpolant is within the check's
 * bound there (ch_rel of its range, 8 ulp of its size and the floor). m a
 * constant where inlined. */
static inline __attribute__((always_inline)) void
check_channels_m(const tvsim_session *s, int m, const double *c, unsigned char *cls)
{
    const double *f = s->node_out, *ch_lo = s->ch_lo, *ch_hi = s->ch_hi, *rel = s->ch_rel;
    const size_t nc = (size_t)s->n_channels;
    const double *f_check = &f[(size_t)m * nc];
    for (size_t k = 0; k < nc; k++) {
        int constant = 1;
        for (int j = 1; j <= m && constant; j++)
            constant = f[(size_t)j * nc + k] == f[k];
        if (constant) {
            cls[k] = 1;
            continue;
        }
        double p = 0.0;
        for (int j = 0; j < m; j++)
            p += c[j] * f[(size_t)j * nc + k];
        const double lo = ch_lo[k], hi = ch_hi[k], a_lo = fabs(lo), a_hi = fabs(hi);
        /* a_lo > a_hi ? : is fmax here: neither is NaN (keep_ranges takes none) */
        const double tol =
            rel[k] * (hi - lo) + 8 * DBL_EPSILON * (a_lo > a_hi ? a_lo : a_hi) + TVSIM__OUT_FLOOR;
        cls[k] = fabs(p - f_check[k]) <= tol ? 2 : 0;
    }
}

static inline __attribute__((always_inline)) void
check_channels_body(const tvsim_session *s, int m, const double *c, unsigned char *cls)
{
    switch (m) { /* TVSIM__OUT_NODES_MIN to _MAX (step_prepare) */
    case 3:
        check_channels_m(s, 3, c, cls);
        break;
    case 4:
        check_channels_m(s, 4, c, cls);
        break;
    default:
        assert(m == 5);
        check_channels_m(s, 5, c, cls);
        break;
    }
}

/* The output path's loops for the baseline x86-64, AVX2 (a block is two ymm
 * registers) and AVX-512 (one zmm), chosen per session from the CPU
 * (tvsim__session_set_output_isa). Without FMA (the build is ISO C17, so
 * -ffp-contract=off): every clone rounds every product and every sum alike, so
 * the samples are the same bit for bit on every x86-64 (test_output "isa").
 * Chosen by a plain branch, not an ifunc: an ifunc's resolver runs while the
 * program is relocated, before ThreadSanitizer's runtime is up, and crashes it. */
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
#define TVSIM__OUT_WIDE 1
#define TVSIM__OUT_CLONES(name, params, args)                                                      \
    __attribute__((target("avx2"))) static void name##_avx2 params                                 \
    {                                                                                              \
        name##_body args;                                                                          \
    }                                                                                              \
    __attribute__((target("avx512f,prefer-vector-width=512"))) static void name##_avx512f params   \
    {                                                                                              \
        name##_body args;                                                                          \
    }                                                                                              \
    static void name##_baseline params                                                             \
    {                                                                                              \
        name##_body args;                                                                          \
    }                                                                                              \
    static void name params                                                                        \
    {                                                                                              \
        if (s->out_isa == TVSIM__ISA_AVX512F)                                                      \
            name##_avx512f args;                                                                   \
        else if (s->out_isa == TVSIM__ISA_AVX2)                                                    \
            name##_avx2 args;                                                                      \
        else                                                                                       \
            name##_baseline args;                                                                  \
    }
#else
#define TVSIM__OUT_WIDE 0
#define TVSIM__OUT_CLONES(name, params, args)                                                      \
    static void name params                                                                        \
    {                                                                                              \
        name##_body args;                                                                          \
    }
#endif

TVSIM__OUT_CLONES(interpolate, (const tvsim_session *s, long k0, long n, double *out),
                  (s, k0, n, out))
TVSIM__OUT_CLONES(keep_ranges, (tvsim_session * s, const double *v, int rows), (s, v, rows))
TVSIM__OUT_CLONES(check_channels,
                  (const tvsim_session *s, int m, const double *c, unsigned char *cls),
                  (s, m, c, cls))

int tvsim__output_isa_supported(int isa)
{
    if (isa == TVSIM__ISA_BASELINE) return 1;
#if TVSIM__OUT_WIDE
    __builtin_cpu_init();
    if (isa == TVSIM__ISA_AVX2) return !!__builtin_cpu_supports("avx2");
    if (isa == TVSIM__ISA_AVX512F) return !!__builtin_cpu_supports("avx512f");
#endif
    return 0;
}

int tvsim__session_set_output_isa(tvsim_session *s, int isa)
{
    if (isa < 0) { /* the widest this CPU has */
        isa = tvsim__output_isa_supported(TVSIM__ISA_AVX512F) ? TVSIM__ISA_AVX512F
              : tvsim__output_isa_supported(TVSIM__ISA_AVX2)  ? TVSIM__ISA_AVX2
                                                              : TVSIM__ISA_BASELINE;
    }
    if (!tvsim__output_isa_supported(isa)) return -1;
    s->out_isa = isa;
    return 0;
}

/* The samples of the open step, ts in (step_t0, step_t1]: the one at a
 * stopping step's end comes after the re-initialisation instead. */
static int in_step(const tvsim_session *s, long k)
{
    const double e1 = 1e-12 * (1.0 + fabs(s->step_t1)), ts = sample_time(s, k);
    return !(ts > s->step_t1 + e1 || (s->step_stop && ts >= s->step_t1 - e1));
}

static long step_samples(const tvsim_session *s)
{
    /* The first sample past the step from k = t1 * rate, then moved to the
     * exact boundary (in_step is true up to it, false after): a few
     * divisions, not one a sample. */
    double guess = floor(s->step_t1 * s->sc->sample_rate);
    long k = guess > (double)s->next_sample ? (long)guess : s->next_sample;
    while (k > s->next_sample && !in_step(s, k - 1))
        k--;
    while (in_step(s, k))
        k++;
    return k - s->next_sample;
}

/* y(t) from the open step's polynomial. A sample up to in_step's e1 past the
 * step's end counts as the step's, but CVODE interpolates only to its own
 * rounding past it (CV_BAD_T, y left as it was): from the end on, the end's
 * state (the difference is below 1e-11 s of motion). */
static void step_state(tvsim_session *s, double t, N_Vector y)
{
    if (t >= s->step_t1)
        N_VScale(1.0, s->y_end, y);
    else
        CVodeGetDky(s->cvode, t, 0, y);
}

/* Nodes for the open step, or step_nodes = 0 when its samples are better
 * evaluated one by one: few of them, a flag that changes inside the step, or
 * a kink (a clamp or saturation) that the check point shows. A step that
 * neither starts nor ends at a stop takes Chebyshev-Lobatto nodes, both ends
 * included, so that its end node is the next step's start node: CVODE's new
 * polynomial passes through the old step's end (docs/scenario.md). The check
 * point is the step's sample nearest the middle of the widest gap between
 * nodes: its evaluation is that sample's output too. */
static void step_prepare(tvsim_session *s)
{
    int q = 1;
    CVodeGetLastOrder(s->cvode, &q);
    /* q + 1 nodes reproduce CVODE's degree-q polynomial of the states (wheel
     * speeds, yaw rate, positions, energies) exactly; at least a quadratic,
     * and at most a quartic: a fifth-order step's states are then within the
     * check's bound instead of exact, for one model evaluation less. */
    const int m = q + 1 < TVSIM__OUT_NODES_MIN   ? TVSIM__OUT_NODES_MIN
                  : q + 1 > TVSIM__OUT_NODES_MAX ? TVSIM__OUT_NODES_MAX
                                                 : q + 1;
    long n = step_samples(s);
    s->step_k_end = s->next_sample + n;
    const int lobatto = !s->step_stop && s->start_smooth;
    const int shared = lobatto && s->end_row >= 0; /* node 0: the last step's end node */
    const int prev_end = s->end_row, prev_sat = s->end_sat;
    s->end_row = -1;
    s->step_nodes = 0;
    s->check_sample = -1;
    /* m + 1 - shared evaluations (the check point is one of the samples)
     * against n: interpolate when that saves more than the margin, a wider one
     * after a step whose check failed (a kink that lasts: its evaluations were
     * spent for nothing). */
    const int margin = s->out_failed ? TVSIM__OUT_MARGIN_FAILED : TVSIM__OUT_MARGIN;
    if (n <= m + 1 + margin - shared) {
        if (n > 0) s->stats_done.exact_steps++;
        return;
    }
    const size_t nc = (size_t)s->n_channels;
    if (shared && prev_end > 0)
        memmove(s->node_out, &s->node_out[(size_t)prev_end * nc], sizeof(double) * nc);
    const double mid = 0.5 * (s->step_t0 + s->step_t1), half = 0.5 * (s->step_t1 - s->step_t0);
    const double pi = 3.14159265358979323846;
    for (int j = 0; j < m; j++) {
        if (lobatto) /* Chebyshev points of the second kind: the ends exactly */
            s->node_t[j] = j == 0       ? s->step_t0
                           : j == m - 1 ? s->step_t1
                                        : mid - half * cos(pi * j / (m - 1));
        else /* Chebyshev points of the first kind: inside, never at a stop */
            s->node_t[j] = mid - half * cos(pi * (2 * j + 1) / (2.0 * m));
    }
    for (int j = 0; j < m; j++) { /* Lagrange weights (node_coefficients) */
        double p = 1.0;
        for (int i = 0; i < m; i++)
            if (i != j) p *= s->node_t[j] - s->node_t[i];
        s->node_w[j] = 1.0 / p;
    }
    /* The check: the sample nearest the middle of the two middle nodes (the
     * largest gap), not at a node; its time as sample_time makes it. */
    const double t_ideal = m & 1 ? 0.5 * (s->node_t[m / 2] + s->node_t[m / 2 + 1]) : mid;
    long k_first = s->next_sample, k_last = s->next_sample + n - 1;
    long k_near = lround(t_ideal * s->sc->sample_rate);
    k_near = k_near < k_first ? k_first : k_near > k_last ? k_last : k_near;
    long k_check = k_near;
    for (long step = 1; step <= 2 * n; step++) { /* n > m: a sample off every node exists */
        int at_node = 0;
        for (int j = 0; j < m; j++)
            at_node |= sample_time(s, k_check) == s->node_t[j];
        if (!at_node) break;
        long k = k_near + (step & 1 ? (step + 1) / 2 : -(step / 2)); /* +1, -1, +2, ... */
        if (k >= k_first && k <= k_last) k_check = k;
    }
    const double t_check = sample_time(s, k_check);
    int sat[TVSIM__OUT_NODES];
    for (int j = 0; j <= m; j++) {
        if (j == 0 && shared) {
            sat[0] = prev_sat;
            continue;
        }
        double t = j < m ? s->node_t[j] : t_check;
        step_state(s, t, s->y_tmp);
        tvsim__model_outputs(s, t, N_VGetArrayPointer(s->y_tmp), &s->node_out[(size_t)j * nc]);
        sat[j] = s->sample_saturated;
    }
    s->check_sample = k_check; /* whatever the step's samples take, this one is evaluated */
    s->check_row = m;
    s->check_sat = sat[m];
    if (lobatto) { /* and its end node is exact */
        s->end_row = m - 1;
        s->end_sat = sat[m - 1];
    }
    s->stats_done.output_evals += m + 1 - shared;
    s->stats_done.shared_nodes += shared;
    for (int j = 1; j <= m; j++)
        if (sat[j] != sat[0]) goto exact;
    keep_ranges(s, s->node_out, m + 1);
    s->step_nodes = m;
    double c[TVSIM__OUT_NODES];
    node_coefficients(s, t_check, c);
    unsigned char cls[TVSIM__MAX_CHANNELS];
    check_channels(s, m, c, cls);
    s->n_copied = s->n_time_channels = 0;
    for (size_t k = 0; k < nc; k++) {
        const int interp = s->channels[k].interp;
        if (interp == TVSIM__INTERP_TIME) {
            s->time_channel[s->n_time_channels++] = (short)k;
            continue;
        }
        if (cls[k] & 1) { /* the same at every node and the check point */
            s->copied[s->n_copied++] = (short)k;
            continue;
        }
        if (interp == TVSIM__INTERP_HELD) goto exact; /* a flag that changes */
        if (!(cls[k] & 2)) goto exact;                /* the check failed */
    }
    /* Blocks of 8 channels over every channel, the last at nc - 8 (it may
     * overlap the one before), each with its copied and time lanes. */
    s->n_blocks = 0;
    if (nc >= TVSIM__INTERP_BLOCK) {
        unsigned char kind[TVSIM__MAX_CHANNELS]; /* 0 interpolated, 1 copied, 2 time */
        memset(kind, 0, nc);
        for (int i = 0; i < s->n_copied; i++)
            kind[s->copied[i]] = 1;
        for (int i = 0; i < s->n_time_channels; i++)
            kind[s->time_channel[i]] = 2;
        for (size_t k = 0; k < nc; k += TVSIM__INTERP_BLOCK) {
            size_t at = k + TVSIM__INTERP_BLOCK <= nc ? k : nc - TVSIM__INTERP_BLOCK;
            unsigned copy = 0, time = 0;
            for (int e = 0; e < TVSIM__INTERP_BLOCK; e++) {
                copy |= (unsigned)(kind[at + (size_t)e] == 1) << e;
                time |= (unsigned)(kind[at + (size_t)e] == 2) << e;
            }
            s->block[s->n_blocks] = (short)at;
            s->block_copy[s->n_blocks] = (unsigned char)copy;
            s->block_time[s->n_blocks++] = (unsigned char)time;
        }
    }
    s->node_saturated = sat[0];
    s->out_failed = 0;
    return;
exact:
    s->step_nodes = 0;
    s->out_failed = 1;
    s->stats_done.exact_steps++;
}

/* How many of the open step's samples from next_sample (at ts <= t_lim) on
 * can be interpolated in one run: up to the step's last sample, the check
 * sample (the model's own), the last sample at or before t_lim and the end of
 * the ring's free slots (contiguous: up to the ring's last slot). */
static long run_length(const tvsim_session *s, double t_lim)
{
    const long k0 = s->next_sample;
    long k1 = s->step_k_end; /* the first sample past the step */
    if (s->check_sample >= k0 && s->check_sample < k1) k1 = s->check_sample;
    /* The first sample after t_lim from k = t_lim * rate, moved to the exact
     * boundary of the test the advance makes sample by sample. */
    double guess = floor(t_lim * s->sc->sample_rate) + 1.0;
    long k = guess <= (double)k0 ? k0 : guess >= (double)k1 ? k1 : (long)guess;
    while (k > k0 + 1 && sample_time(s, k - 1) > t_lim)
        k--;
    while (k < k1 && sample_time(s, k) <= t_lim)
        k++;
    const size_t slot = (s->sample_head + s->sample_count) % s->sample_cap;
    const size_t room = s->sample_cap - s->sample_count, to_end = s->sample_cap - slot;
    const size_t fit = room < to_end ? room : to_end;
    long n = k - k0;
    return (size_t)n > fit ? (long)fit : n;
}

/* The samples inside the open step from ts (the next, at or before t_lim):
 * the check sample, one sample from the model in a step that is not
 * interpolated, or a run of interpolated ones. Returns the last one's time. */
static double emit_step_samples(tvsim_session *s, double ts, double t_lim)
{
    assert(s->sample_count < s->sample_cap && ts <= t_lim);
    double *out = ring_slot(s, s->sample_count);
    if (s->step_nodes && s->next_sample != s->check_sample) {
        const long n = run_length(s, t_lim);
        assert(n >= 1);
        interpolate(s, s->next_sample, n, out);
        s->sample_saturated = s->node_saturated;
        const double ts_last = sample_time(s, s->next_sample + n - 1);
        samples_done(s, n, ts, ts_last);
        return ts_last;
    }
    if (s->next_sample == s->check_sample) { /* evaluated as the check point */
        memcpy(out, &s->node_out[(size_t)s->check_row * (size_t)s->n_channels],
               sizeof(double) * (size_t)s->n_channels);
        s->sample_saturated = s->check_sat;
        if (!s->step_nodes) keep_range(s, out);
    } else {
        step_state(s, ts, s->y_tmp);
        tvsim__model_outputs(s, ts, N_VGetArrayPointer(s->y_tmp), out);
        s->stats_done.output_evals++;
        keep_range(s, out);
    }
    sample_done(s, ts);
    return ts;
}

/* s->y = y(s->t) from the open step's polynomial. */
static void sync_state(tvsim_session *s)
{
    if (!s->y_stale) return;
    step_state(s, s->t, s->y);
    s->y_stale = 0;
}

static int advance_interpolated(tvsim_session *s, double t_end)
{
    const double eps = 1e-12 * (1.0 + fabs(t_end));
    while (s->t < t_end - eps) {
        if (s->sample_count >= s->sample_cap) {
            sync_state(s);
            return TVSIM_OK; /* full: the caller reads, then calls again */
        }
        if (s->need_reinit) { /* a live input change, or a stop time reached */
            sync_state(s);
            if (reinit(s, 0, NULL) != TVSIM_OK) return fail(s, "re-initialisation failed", s->t);
        }
        double ts = sample_time(s, s->next_sample);
        if (!s->step_open && ts <= s->t + eps) { /* a sample due now (e.g. at a breakpoint) */
            emit_sample(s);
            continue;
        }
        if (s->step_open) {
            const double e1 = 1e-12 * (1.0 + fabs(s->step_t1));
            int at_stop = s->step_stop && ts >= s->step_t1 - e1;
            if (ts <= s->step_t1 + e1 && !at_stop) {
                if (ts > t_end + eps) break; /* the next advance makes it */
                s->t = emit_step_samples(s, ts, t_end + eps);
                s->y_stale = 1;
                continue;
            }
            if (t_end < s->step_t1 - e1) break; /* nothing more in this advance */
            s->t = s->step_t1;
            N_VScale(1.0, s->y_end, s->y);
            s->y_stale = 0;
            s->step_open = 0;
            s->start_smooth = !s->step_stop; /* the next step starts where this one ended */
            if (s->step_stop == 2) {         /* a stick/slip root */
                /* Guard against switching forever at one instant (a model inconsistency). */
                s->roots_here = s->t > s->last_root_t ? 1 : s->roots_here + 1;
                s->last_root_t = s->t;
                if (s->roots_here > 1000) {
                    snprintf(s->error, sizeof s->error, "stick/slip switching does not settle");
                    return fail(s, "CV_ROOT_RETURN", s->t);
                }
                if (reinit(s, 1, s->step_roots) != TVSIM_OK)
                    return fail(s, "stick/slip switch failed", s->t);
            } else if (s->step_stop == 1)
                s->need_reinit = 1; /* a table breakpoint or an ECU tick */
            if (ts <= s->t + e1 && s->sample_count < s->sample_cap) {
                /* The sample at the stop, after the re-initialisation (as the exact path). */
                if (s->need_reinit && reinit(s, 0, NULL) != TVSIM_OK)
                    return fail(s, "re-initialisation failed", s->t);
                emit_sample(s);
            }
            continue;
        }
        /* One step. tout only sizes CVODE's first step after a (re)start: the
         * same as the exact path's, so both take the same steps. */
        if (++s->steps_since_sample > s->sc->solver.max_steps) {
            snprintf(s->error, sizeof s->error,
                     "%ld steps taken before reaching the next sample (solver.max_steps)",
                     s->sc->solver.max_steps);
            return fail(s, "CV_TOO_MUCH_WORK", s->cv_t);
        }
        double target = ts < t_end ? ts : t_end;
        sunrealtype tret = s->cv_t;
        int flag = CVode(s->cvode, target, s->y, &tret, CV_ONE_STEP);
        if (flag < 0) return fail_cvode(s, flag, tret);
        s->step_t0 = s->cv_t;
        s->step_t1 = s->cv_t = tret;
        N_VScale(1.0, s->y, s->y_end);
        s->y_stale = 1;
        s->step_stop = 0;
        if (flag == CV_ROOT_RETURN) {
            s->step_stop = 2;
            memset(s->step_roots, 0, sizeof s->step_roots);
            CVodeGetRootInfo(s->cvode, s->step_roots);
        } else if (flag == CV_TSTOP_RETURN || tret >= s->pending_stop - 1e-12 * (1.0 + fabs(tret)))
            s->step_stop = 1;
        s->step_open = 1;
        step_prepare(s);
    }
    if (s->t < t_end) {
        s->t = t_end;
        s->y_stale = s->step_open; /* y(t_end) from the open step */
    }
    sync_state(s);
    return TVSIM_OK;
}

int tvsim_session_advance(tvsim_session *s, double t_end)
{
    if (!s || !isfinite(t_end)) return TVSIM_EINVAL;
    if (s->failed) return TVSIM_ESTATE;
    if (!s->sc->solver.exact_output) return advance_interpolated(s, t_end);
    const double eps = 1e-12 * (1.0 + fabs(t_end));
    while (s->t < t_end - eps) {
        if (s->sample_count >= s->sample_cap)
            return TVSIM_OK; /* full: the caller reads, then calls again */
        if (s->need_reinit && reinit(s, 0, NULL) != TVSIM_OK)
            return fail(s, "re-initialisation failed", s->t);
        double ts = sample_time(s, s->next_sample);
        if (ts <= s->t + eps) { /* a sample due now (e.g. at a breakpoint) */
            emit_sample(s);
            continue;
        }
        double target = ts < t_end ? ts : t_end;
        sunrealtype tret = s->t;
        int flag = CVode(s->cvode, target, s->y, &tret, CV_NORMAL);
        if (flag < 0) return fail_cvode(s, flag, tret);
        s->t = tret;
        if (flag == CV_ROOT_RETURN) {
            int roots[TVSIM__MAX_ROOTS] = {0};
            /* Guard against switching forever at one instant (a model inconsistency). */
            s->roots_here = tret > s->last_root_t ? 1 : s->roots_here + 1;
            s->last_root_t = tret;
            if (s->roots_here > 1000) {
                snprintf(s->error, sizeof s->error, "stick/slip switching does not settle");
                return fail(s, "CV_ROOT_RETURN", tret);
            }
            CVodeGetRootInfo(s->cvode, roots);
            if (reinit(s, 1, roots) != TVSIM_OK) return fail(s, "stick/slip switch failed", s->t);
        } else if (flag == CV_TSTOP_RETURN ||
                   s->t >= s->pending_stop - 1e-12 * (1.0 + fabs(s->t))) {
            s->need_reinit = 1; /* a table breakpoint or an ECU tick */
        }
        if (fabs(s->t - ts) <= eps && s->sample_count < s->sample_cap) {
            if (s->need_reinit && reinit(s, 0, NULL) != TVSIM_OK)
                return fail(s, "re-initialisation failed", s->t);
            emit_sample(s);
        }
    }
    s->t = s->t > t_end ? s->t : t_end;
    return TVSIM_OK;
}

int tvsim_session_outputs(tvsim_session *s, double *out)
{
    if (!s || !out) return TVSIM_EINVAL;
    if (s->failed) return TVSIM_ESTATE;
    int saturated = s->sample_saturated;
    tvsim__model_outputs(s, s->t, N_VGetArrayPointer(s->y), out);
    s->sample_saturated = saturated; /* saturation events follow the samples only */
    return TVSIM_OK;
}

size_t tvsim_session_pending(const tvsim_session *s)
{
    return s ? s->sample_count : 0;
}

size_t tvsim_session_read(tvsim_session *s, double *buf, size_t max_samples)
{
    if (!s || !buf) return 0;
    size_t n = s->sample_count < max_samples ? s->sample_count : max_samples;
    size_t width = (size_t)s->n_channels;
    for (size_t i = 0; i < n; i++)
        memcpy(&buf[i * width], ring_slot(s, i), sizeof(double) * width);
    assert(n <= s->sample_count && s->sample_head < s->sample_cap);
    s->sample_head = (s->sample_head + n) % s->sample_cap;
    s->sample_count -= n;
    if (s->sample_count == 0)
        s->sample_head = 0; /* reuse the first slots: a session read every tick touches few pages */
    return n;
}

int tvsim_session_advance_read(tvsim_session *s, double t_end, double *buf, size_t max_samples,
                               size_t *n_read)
{
    if (n_read) *n_read = 0;
    if (!s || !buf || !n_read || max_samples == 0 || !isfinite(t_end)) return TVSIM_EINVAL;
    size_t done = tvsim_session_read(s, buf, max_samples);
    *n_read = done;
    if (s->failed) return TVSIM_ESTATE;
    if (done == max_samples) return TVSIM_OK; /* full before advancing: call again */
    /* The caller's rows after the pending ones are the ring for this advance (the
     * ring is empty now), so each sample is written once, where it is read. */
    double *ring = s->samples;
    size_t cap = s->sample_cap;
    s->samples = &buf[done * (size_t)s->n_channels];
    s->sample_cap = max_samples - done;
    s->sample_head = s->sample_count = 0;
    int rc = tvsim_session_advance(s, t_end);
    *n_read = done + s->sample_count;
    s->samples = ring;
    s->sample_cap = cap;
    s->sample_head = s->sample_count = 0;
    return rc;
}

size_t tvsim_session_sample_capacity(const tvsim_session *s)
{
    return s ? s->sample_cap : 0;
}

int tvsim_session_set_sample_capacity(tvsim_session *s, size_t max_samples)
{
    if (!s || max_samples < 1 || max_samples > TVSIM_SAMPLE_BUFFER) return TVSIM_EINVAL;
    if (max_samples < s->sample_count) return TVSIM_ESTATE; /* read the pending ones first */
    size_t width = (size_t)s->n_channels;
    double *ring = malloc(sizeof(double) * max_samples * width);
    if (!ring) return TVSIM_ENOMEM;
    for (size_t i = 0; i < s->sample_count; i++) /* pending samples move to the front */
        memcpy(&ring[i * width], ring_slot(s, i), sizeof(double) * width);
    free(s->samples);
    s->samples = ring;
    s->sample_cap = max_samples;
    s->sample_head = 0;
    return TVSIM_OK;
}

static int find_signal(const tvsim_session *s, const char *name)
{
    for (int i = 0; i < s->sc->n_signals; i++)
        if (strcmp(s->sc->signals[i].name, name) == 0) return i;
    return -1;
}

int tvsim_session_set_input(tvsim_session *s, const char *name, double value)
{
    if (!s || !name) return TVSIM_EINVAL;
    int i = find_signal(s, name);
    if (i < 0) return TVSIM_ENOINPUT;
    const tvsim__signal_def *sig = &s->sc->signals[i];
    if (!isfinite(value) || value < sig->min || value > sig->max) return TVSIM_ERANGE;
    s->in.overridden[i] = 1;
    s->in.override_value[i] = value;
    s->need_reinit = 1;
    tvsim__session_event(s, s->t, TVSIM_EVENT_INPUT, "%s = %g %s", name, value, sig->unit);
    return TVSIM_OK;
}

int tvsim_session_get_input(const tvsim_session *s, const char *name, double *value)
{
    if (!s || !name || !value) return TVSIM_EINVAL;
    int i = find_signal(s, name);
    if (i < 0) return TVSIM_ENOINPUT;
    *value = tvsim__signal(s, i, s->t);
    return TVSIM_OK;
}

size_t tvsim_session_input_count(const tvsim_session *s)
{
    return s ? (size_t)s->sc->n_signals : 0;
}

const char *tvsim_session_input_name(const tvsim_session *s, size_t index)
{
    return s && index < (size_t)s->sc->n_signals ? s->sc->signals[index].name : NULL;
}

int tvsim_session_input_info(const tvsim_session *s, size_t index, const char **unit, double *min,
                             double *max, double *value)
{
    if (!s || index >= (size_t)s->sc->n_signals) return TVSIM_EINVAL;
    const tvsim__signal_def *sig = &s->sc->signals[index];
    if (unit) *unit = sig->unit;
    if (min) *min = sig->min;
    if (max) *max = sig->max;
    if (value) *value = tvsim__signal(s, (int)index, s->t);
    return TVSIM_OK;
}

size_t tvsim_session_channel_count(const tvsim_session *s)
{
    return s ? (size_t)s->n_channels : 0;
}

const char *tvsim_session_channel_name(const tvsim_session *s, size_t index)
{
    return s && index < (size_t)s->n_channels ? s->channels[index].name : NULL;
}

const char *tvsim_session_channel_unit(const tvsim_session *s, size_t index)
{
    return s && index < (size_t)s->n_channels ? s->channels[index].unit : NULL;
}

int tvsim_session_channel_index(const tvsim_session *s, const char *name)
{
    if (!s || !name) return -1;
    for (int i = 0; i < s->n_channels; i++)
        if (strcmp(s->channels[i].name, name) == 0) return i;
    return -1;
}

double tvsim_session_sample_rate(const tvsim_session *s)
{
    return s ? s->sc->sample_rate : 0.0;
}

double tvsim_session_time(const tvsim_session *s)
{
    return s ? s->t : 0.0;
}

const char *tvsim_session_error(const tvsim_session *s)
{
    return s && s->failed ? s->error : NULL;
}

size_t tvsim_session_read_events(tvsim_session *s, tvsim_event *buf, size_t max)
{
    if (!s || !buf) return 0;
    size_t n = s->event_count < max ? s->event_count : max;
    for (size_t i = 0; i < n; i++)
        buf[i] = s->events[(s->event_head + i) % s->event_cap];
    s->event_head = (s->event_head + n) % s->event_cap;
    s->event_count -= n;
    if (s->event_count == 0) s->event_head = 0; /* as the sample ring: few pages touched */
    return n;
}

void tvsim_session_stats(const tvsim_session *s, tvsim_solver_stats *stats)
{
    if (!s || !stats) return;
    *stats = s->stats_done; /* finished CVODE runs, plus the current one */
    add_cvode_stats(s->cvode, stats);
    /* CVODE counts the Jacobians (jok false) but not newton.c's difference
     * quotients' right-hand sides; those are counted over the whole run. */
    long jac_evals, dq_rhs_evals;
    tvsim__newton_counts(s->ls, &jac_evals, &dq_rhs_evals);
    stats->rhs_evals += dq_rhs_evals;
}

void tvsim_session_energy(const tvsim_session *s, tvsim_energy *energy)
{
    if (!s || !energy) return;
    const double *y = N_VGetArrayPointer(s->y);
    energy->kinetic = tvsim__model_kinetic_energy(s, y);
    energy->kinetic0 = s->kinetic0;
    energy->work = y[s->i_work];
    energy->dissipated = y[s->i_work + 1];
}
