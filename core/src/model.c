/* The right-hand side's orchestration: the state layout and initial state,
 * one evaluation at (t, y) in the order driver, body, controller, element
 * torques, driveline accelerations (physics.md §1, §1b), the root functions
 * and the switching of the driveline's discrete states. The physics lives in
 * body.c, elements.c, friction.c, controller.c and driver.c; the channels in
 * outputs.c, the signals in inputs.c. */
#include <assert.h>
#include <float.h>
#include <math.h>
#include <string.h>

#include "newton.h"
#include "session.h"

/* Hysteresis of a lossy mesh's power-flow branch, W. */
#define TVSIM__BRANCH_BAND 1e-3
/* Hysteresis of the controller's saturation, relative to the limit: held
 * until the request is 0.1 % inside it, so a demand sliding along its limit
 * switches a few times, not at every step (physics.md §5). */
#define TVSIM__SAT_BAND 0.001
/* Speeds below this are floored in the reference's speed, m/s. */
#define TVSIM__V_LOW 0.5

void tvsim__model_eval(tvsim_session *s, double t, const double *y, tvsim__eval *ev, double *ydot)
{
    int n = s->dl.n;
    memset(ev, 0, sizeof *ev);
    tvsim__signals_at(s, t); /* every table once, not at each use */
    if (s->sc->body == TVSIM__BODY_SINGLE_TRACK) {
        tvsim__driver_eval(s, &s->driver, &s->in, t, y);
        tvsim__single_track_eval(s, t, y, ev, ydot);
        return;
    }
    if (s->sc->mode == TVSIM__MODE_VEHICLE) {
        tvsim__driver_eval(s, &s->driver, &s->in, t, y); /* the manoeuvre's steer and speed */
        tvsim__body_forces(s, t, y, ev);
        for (int i = 0; i < 4; i++)
            ev->tau[s->sc->driveline.wheel_link[i]] += ev->tau_road[i];
        if (s->n_ctrl && !s->ctrl.ecu_mode)
            tvsim__controller_eval(s, &s->ctrl, &s->in, t, y, ev, ydot);
        else if (s->n_ctrl)
            tvsim__controller_hold(&s->ctrl, s->n_ctrl, ev, ydot ? &ydot[s->i_ctrl] : NULL);
    }
    tvsim__element_torques(s, t, y, ev);
    if (s->dl.current) tvsim__driveline_accel(s->dl.current, n, ev->tau, ev->omega_dot);
    if (s->dl.n_lossy) {
        /* Mesh loss = -(power of the constraint torques) = -w^T (J w' - tau) (§1). */
        double p = 0.0;
        for (int i = 0; i < n; i++)
            p += y[s->i_omega + i] * (s->dl.inertia[i] * ev->omega_dot[i] - ev->tau[i]);
        ev->p_mesh_loss = -p;
        ev->p_dissipated += ev->p_mesh_loss;
    }
    if (s->sc->mode == TVSIM__MODE_VEHICLE) {
        /* Without a controller the reference is a channel only: not in the
         * right-hand side (ydot) or its Jacobian's columns. */
        if (!ydot && (!s->n_ctrl || s->sc->controller.mode == TVSIM__CTRL_OFF)) {
            double gref, bref, vx = y[s->i_body + 3];
            tvsim_single_track_steady_state(&s->ref, fmax(fabs(vx), TVSIM__V_LOW),
                                            ev->steer[0] * 0.5 + ev->steer[1] * 0.5, &gref, &bref);
            ev->yaw_rate_ref = gref;
        }
        if (ydot) tvsim__body_derivatives(s, y, ev, ydot);
    }
    if (ydot) {
        memcpy(&ydot[s->i_omega], ev->omega_dot, sizeof(double) * (size_t)n);
        ydot[s->i_work] = ev->p_work;
        ydot[s->i_work + 1] = ev->p_dissipated;
        ydot[s->i_work + 2] = ev->p_battery;
    }
}

double tvsim__model_kinetic_energy(const tvsim_session *s, const double *y)
{
    double ke = 0.0;
    for (int i = 0; i < s->dl.n; i++)
        ke += 0.5 * s->dl.inertia[i] * y[s->i_omega + i] * y[s->i_omega + i];
    if (s->sc->mode == TVSIM__MODE_VEHICLE && s->sc->body == TVSIM__BODY_TWO_TRACK) {
        const double *b = &y[s->i_body];
        ke += 0.5 * s->sc->vehicle.mass * (b[3] * b[3] + b[4] * b[4]) +
              0.5 * s->sc->vehicle.yaw_inertia * b[5] * b[5];
    }
    return ke;
}

/* ------------------------------------------------------------------------- */
/* Discrete states: friction elements (friction.c) and lossy mesh branches.  */

/* Power entering each lossy mesh through its input, W (physics.md §4.3). */
static double mesh_input_power(const tvsim_session *s, int k, const double *lambda, const double *y)
{
    return tvsim__driveline_mesh_input_power(&s->dl, k, lambda[s->dl.lossy_row[k]], &y[s->i_omega]);
}

void tvsim__model_roots(tvsim_session *s, double t, const double *y, double *g)
{
    tvsim__eval ev;
    double tc[TVSIM__MAX_FRICTION] = {0};
    /* Stuck elements and lossy meshes need lambda, and controller-set capacities
     * depend on (t, y). */
    double lambda[TVSIM__MAX_ACTIVE_ROWS] = {0};
    if (tvsim__driveline_stuck_mask(&s->dl) || s->dl.n_lossy || (s->n_ctrl && !s->ctrl.ecu_mode)) {
        tvsim__model_eval(s, t, y, &ev, NULL);
        tvsim__friction_stuck_torques(s, &ev, tc, lambda);
    }
    /* A lossy mesh's branch flips when its input power changes sign beyond a
     * small band (physics.md §1: no fixed-point iteration within a step). */
    for (int k = 0; k < s->dl.n_lossy; k++)
        g[s->dl.n_friction + k] =
            s->dl.branch[k] * mesh_input_power(s, k, lambda, y) + TVSIM__BRANCH_BAND;
    /* Saturation: the margin reaching 0, or the band on the way back. */
    if (s->ctrl.sat_root)
        g[s->dl.n_friction + s->dl.n_lossy] =
            s->ctrl.sat_held ? TVSIM__SAT_BAND - ev.saturation_margin : ev.saturation_margin;
    tvsim__friction_roots(s, t, y, tc, g);
}

int tvsim__model_root_count(const tvsim_session *s)
{
    return s->dl.n_friction + s->dl.n_lossy + s->ctrl.sat_root;
}

/* The held saturation at (t, y): it switches at its own root, and elsewhere
 * (a breakpoint, an input, another root) when the margin is past 0 or the band. */
static void resolve_saturation(tvsim_session *s, double t, const double *y, int own_root)
{
    tvsim__eval ev;
    tvsim__model_eval(s, t, y, &ev, NULL);
    double m = ev.saturation_margin;
    if (own_root)
        s->ctrl.sat_held = !s->ctrl.sat_held;
    else if (!s->ctrl.sat_held && m < 0.0)
        s->ctrl.sat_held = 1;
    else if (s->ctrl.sat_held && m > TVSIM__SAT_BAND)
        s->ctrl.sat_held = 0;
}

/* A new mode after a switch; -1 (and rhs_error) if its system is singular. */
static int enter_mode(tvsim_session *s)
{
    tvsim_error err;
    if (tvsim__driveline_mode(&s->dl, &err)) return 0;
    s->rhs_error = err;
    return -1;
}

int tvsim__model_resolve_friction(tvsim_session *s, double t, double *y, int at_root,
                                  const int *roots_found)
{
    uint32_t mask0 = tvsim__driveline_stuck_mask(&s->dl);
    int released[TVSIM__MAX_FRICTION] = {0};
    int own_root[TVSIM__MAX_FRICTION] = {0};
    tvsim__friction_own_roots(s, at_root, roots_found, own_root);
    int changed_any = 0;
    for (int iter = 0; iter < 2 * s->dl.n_friction + 2; iter++) {
        tvsim__eval ev;
        double tc[TVSIM__MAX_FRICTION], lambda[TVSIM__MAX_ACTIVE_ROWS];
        tvsim__model_eval(s, t, y, &ev, NULL);
        tvsim__friction_stuck_torques(s, &ev, tc, lambda);
        if (!tvsim__friction_switch(s, t, y, tc, own_root, released)) break;
        changed_any = 1;
        if (enter_mode(s) < 0) return -1;
        tvsim__driveline_project(&s->dl, s->dl.current, &y[s->i_omega]);
    }
    if (s->dl.n_lossy) {
        /* Mesh branches by the sign of their input power (with the band). */
        tvsim__eval ev;
        double lambda[TVSIM__MAX_ACTIVE_ROWS];
        tvsim__model_eval(s, t, y, &ev, NULL);
        tvsim__driveline_multipliers(&s->dl, s->dl.current, ev.omega_dot, ev.tau, lambda);
        int flipped = 0;
        for (int k = 0; k < s->dl.n_lossy; k++)
            if (s->dl.branch[k] * mesh_input_power(s, k, lambda, y) < -TVSIM__BRANCH_BAND) {
                s->dl.branch[k] = -s->dl.branch[k];
                flipped = 1;
            }
        if (flipped) {
            if (enter_mode(s) < 0) return -1;
            changed_any = 1;
        }
    }
    tvsim__friction_events(s, t, mask0);
    if (s->ctrl.sat_root)
        resolve_saturation(s, t, y,
                           at_root && roots_found && roots_found[s->dl.n_friction + s->dl.n_lossy]);
    return changed_any;
}

/* ------------------------------------------------------------------------- */
/* The Jacobian's structure, from the model's (newton.c; docs/scenario.md    */
/* "Newton matrix"): which states no equation reads.                         */

/* 1 if an equation other than the energy integrals' can read link k's
 * speed: the tyres read the wheels' (body.c), a motor its own link's (its
 * power and speed limits, elements.c), a continuous yaw controller the slips
 * of the clutches and brakes it allocates to (controller.c). The meshes read
 * no speed (they enter through the torques), nor do a slipping element's
 * torque (its sign is the discrete state), a prescribed torque, the mesh loss
 * (a power) or an ECU (it reads the state at its ticks, outside the step). */
static int link_read(const tvsim_session *s, int k)
{
    const tvsim__driveline_def *def = &s->sc->driveline;
    if (s->sc->mode == TVSIM__MODE_VEHICLE && s->sc->body == TVSIM__BODY_TWO_TRACK)
        for (int i = 0; i < 4; i++)
            if (def->wheel_link[i] == k) return 1;
    for (int e = 0; e < def->n_elements; e++) {
        const tvsim__element_def *el = &def->elements[e];
        if (el->kind == TVSIM__ELEM_MOTOR && el->link_a == k) return 1;
    }
    if (!s->n_ctrl || s->ctrl.ecu_mode || s->sc->controller.mode == TVSIM__CTRL_OFF) return 0;
    for (int a = 0; a < 2; a++)
        for (int i = 0; i < 4; i++) {
            int e = s->ctrl.element[a][i];
            if (e < 0 || def->elements[e].kind != TVSIM__ELEM_FRICTION) continue;
            if (def->elements[e].link_a == k || def->elements[e].link_b == k) return 1;
        }
    return 0;
}

void tvsim__model_jacobian_structure(const tvsim_session *s, SUNLinearSolver ls)
{
    for (int k = 0; k < 3; k++) /* the energies integrate powers no equation reads */
        tvsim__newton_set_passive(ls, s->i_work + k);
    /* Nor the position, but a path follower; then only the position reads
     * the heading: their Newton corrections miss its part. */
    if (s->sc->mode == TVSIM__MODE_VEHICLE && !tvsim__driver_reads_position(s))
        for (int k = 0; k < 3; k++)
            tvsim__newton_set_passive(ls, s->i_body + k);
    /* A link only the energies read: their corrections miss its part. */
    for (int k = 0; k < s->dl.n; k++)
        if (!link_read(s, k)) tvsim__newton_set_passive(ls, s->i_omega + k);
}

/* ------------------------------------------------------------------------- */
/* Set-up: state layout, initial state.                                      */

int tvsim__model_setup(tvsim_session *s, tvsim_error *err)
{
    const tvsim__vehicle_def *v = &s->sc->vehicle;
    int rc = tvsim__driveline_init(&s->dl, &s->sc->driveline, err);
    if (rc != TVSIM_OK) return rc;
    int n = s->dl.n;
    s->i_omega = 0;
    s->i_body = n;
    s->relax_long = s->relax_lat = 0;
    s->driver.man = s->sc->manoeuvre; /* the driver's own copy (driver.c resolves it) */
    if (s->sc->mode == TVSIM__MODE_VEHICLE) {
        tvsim__body_setup(s);
        tvsim__driver_setup(s);
        if (s->sc->body == TVSIM__BODY_TWO_TRACK) {
            s->relax_long = v->tire_front.relaxation_long > 0 || v->tire_rear.relaxation_long > 0;
            s->relax_lat = v->tire_front.relaxation_lat > 0 || v->tire_rear.relaxation_lat > 0;
            s->i_relax = s->i_body + 8;
            s->i_ctrl = s->i_relax + 4 * (s->relax_long + s->relax_lat);
            const tvsim__controller_def *c = &s->sc->controller;
            s->n_ctrl = (c->mode != TVSIM__CTRL_OFF || c->speed_control) ? TVSIM__CX_COUNT : 0;
            s->ctrl.ecu_mode = s->n_ctrl && c->sample_rate > 0;
            s->ctrl.sat_root = s->n_ctrl && c->mode != TVSIM__CTRL_OFF && !s->ctrl.ecu_mode;
            memcpy(s->ctrl.sig_ctrl, s->sc->ctrl_signals, sizeof s->ctrl.sig_ctrl);
            s->i_work = s->i_ctrl + s->n_ctrl;
        } else {
            s->i_relax = s->i_body + 5;
            s->i_work = s->i_relax;
        }
    } else {
        s->i_relax = s->i_work = s->i_body;
    }
    s->n_state = s->i_work + 3; /* work, dissipated, battery energy */
    if (tvsim__outputs_setup(s) != TVSIM_OK)
        return tvsim__fail(err, TVSIM_ENOMEM, NULL, "out of memory");
    return tvsim__controller_setup(s, &s->ctrl, err);
}

/* Speeds consistent with the constraints and closest to the targets, weighted
 * towards the wheels and the case (a least-squares fit in the null space). */
static void consistent_speeds(const tvsim_session *s, const double *target, const double *weight,
                              double *omega)
{
    const tvsim__driveline_def *def = &s->sc->driveline;
    int n = def->n_links, m = def->n_rows;
    double a[TVSIM__MAX_ACTIVE_ROWS * TVSIM__MAX_LINKS] = {0};
    double nsp[TVSIM__MAX_LINKS * TVSIM__MAX_LINKS];
    for (int r = 0; r < m; r++)
        for (int k = 0; k < def->rows[r].n_terms; k++)
            a[r * n + def->rows[r].link[k]] += def->rows[r].coef[k];
    int d = tvsim__nullspace(a, m, n, nsp, NULL);
    double mm[TVSIM__MAX_LINKS * TVSIM__MAX_LINKS], q[TVSIM__MAX_LINKS];
    for (int i = 0; i < d; i++) {
        q[i] = 0.0;
        for (int k = 0; k < n; k++)
            q[i] += nsp[k * d + i] * weight[k] * target[k];
        for (int j = 0; j < d; j++) {
            double acc = 0.0;
            for (int k = 0; k < n; k++)
                acc += nsp[k * d + i] * weight[k] * nsp[k * d + j];
            mm[i * d + j] = acc;
        }
    }
    if (d > 0 && tvsim__cholesky_solve(mm, d, q, 1) != 0) memset(q, 0, sizeof(double) * (size_t)d);
    for (int k = 0; k < n; k++) {
        omega[k] = 0.0;
        for (int i = 0; i < d; i++)
            omega[k] += nsp[k * d + i] * q[i];
    }
}

void tvsim__model_initial_state(tvsim_session *s, double *y)
{
    const tvsim__driveline_def *def = &s->sc->driveline;
    memset(y, 0, sizeof(double) * (size_t)s->n_state);
    double target[TVSIM__MAX_LINKS], weight[TVSIM__MAX_LINKS];
    double spin = 0.0;
    if (s->sc->mode == TVSIM__MODE_VEHICLE) {
        spin = s->sc->initial_speed / s->sc->vehicle.tire_rear.radius;
        if (s->sc->body == TVSIM__BODY_TWO_TRACK) {
            y[s->i_body + 0] = s->sc->initial_x;
            y[s->i_body + 3] = s->sc->initial_speed;
        }
    } else {
        spin = s->sc->initial_case_speed;
    }
    for (int k = 0; k < def->n_links; k++) {
        target[k] = 0.0;
        weight[k] = 1e-6;
    }
    for (int i = 0; i < 4; i++) {
        int w = def->wheel_link[i];
        if (w < 0) continue;
        const tvsim_tire_params *tp =
            i < 2 ? &s->sc->vehicle.tire_front : &s->sc->vehicle.tire_rear;
        target[w] = s->sc->mode == TVSIM__MODE_VEHICLE ? s->sc->initial_speed / tp->radius : spin;
        weight[w] = 1.0;
    }
    if (def->case_link >= 0) {
        target[def->case_link] = spin;
        weight[def->case_link] = 1.0;
    }
    consistent_speeds(s, target, weight, &y[s->i_omega]);
}

/* ------------------------------------------------------------------------- */
/* The trimmed start (docs/scenario.md "Initial state").                     */

/* Unknowns at most: the driveline's independent speeds, the two filtered
 * accelerations, eight relaxed slips. */
#define TVSIM__TRIM_MAX (TVSIM__MAX_LINKS + 2 + 8)
/* States at most: links, body, relaxed slips, controller, energies (model_setup). */
#define TVSIM__TRIM_STATES (TVSIM__MAX_LINKS + 8 + 8 + TVSIM__CX_COUNT + 3)
/* Newton iterations at most: from free rolling the trim takes 3 to 5. */
#define TVSIM__TRIM_ITERATIONS 12
/* Converged when every update is below this, relative to 1 + |unknown|. */
#define TVSIM__TRIM_TOL 1e-10
/* Trimmed link speeds stay within this share of the wheels' rolling speed
 * v/r of free rolling (slips of a few per cent at most); else no trim. */
#define TVSIM__TRIM_MAX_SLIP 0.1

static int trim_relaxed(const tvsim_session *s)
{
    return 4 * (s->relax_long + s->relax_lat);
}

/* The state at the trim's unknowns z: link speeds y0 + N z[0 .. d), then the
 * filtered accelerations a_x, a_y and the relaxed slips. */
static void trim_state(const tvsim_session *s, const double *y0, const double *basis, int d,
                       const double *z, double *y)
{
    memcpy(y, y0, sizeof(double) * (size_t)s->n_state);
    for (int i = 0; i < s->dl.n; i++) {
        double w = y0[s->i_omega + i];
        for (int j = 0; j < d; j++)
            w += basis[i * d + j] * z[j];
        y[s->i_omega + i] = w;
    }
    y[s->i_body + 6] = z[d];
    y[s->i_body + 7] = z[d + 1];
    for (int k = 0; k < trim_relaxed(s); k++)
        y[s->i_relax + k] = z[d + 2 + k];
}

/* Residuals at y: each independent speed's share of w' - w vx'/vx (every link
 * speed keeps its ratio to the car's speed, so no slip changes), then the
 * filters' and the relaxed slips' own rates. -1 if one is not finite. */
static int trim_residual(tvsim_session *s, const double *y, const double *basis, int d, double *r)
{
    double ydot[TVSIM__TRIM_STATES];
    tvsim__eval ev;
    tvsim__model_eval(s, 0.0, y, &ev, ydot);
    double growth = ydot[s->i_body + 3] / y[s->i_body + 3]; /* vx' / vx, 1/s */
    int nz = d + 2 + trim_relaxed(s);
    for (int j = 0; j < d; j++) {
        double acc = 0.0;
        for (int i = 0; i < s->dl.n; i++)
            acc += basis[i * d + j] * (ydot[s->i_omega + i] - y[s->i_omega + i] * growth);
        r[j] = acc;
    }
    r[d] = ydot[s->i_body + 6];
    r[d + 1] = ydot[s->i_body + 7];
    for (int k = 0; k < trim_relaxed(s); k++)
        r[d + 2 + k] = ydot[s->i_relax + k];
    for (int j = 0; j < nz; j++)
        if (!isfinite(r[j])) return -1;
    return 0;
}

int tvsim__model_trim(tvsim_session *s, double *y)
{
    if (s->sc->mode != TVSIM__MODE_VEHICLE || s->sc->body != TVSIM__BODY_TWO_TRACK ||
        !s->sc->initial_trim || y[s->i_body + 3] < 2.0 * TVSIM__V_LOW)
        return 0;
    /* Straight running only: a car steered at t = 0 is not at rest laterally
     * either, and its lateral start stays as it was (free rolling). */
    tvsim__eval ev;
    tvsim__model_eval(s, 0.0, y, &ev, NULL);
    for (int i = 0; i < 4; i++)
        if (ev.steer[i] != 0.0) return 0;
    assert(s->n_state <= TVSIM__TRIM_STATES);
    double basis[TVSIM__MAX_LINKS * TVSIM__MAX_LINKS];
    int d = tvsim__driveline_null_space(&s->dl, basis);
    int nz = d + 2 + trim_relaxed(s);
    double y0[TVSIM__TRIM_STATES], yt[TVSIM__TRIM_STATES];
    double z[TVSIM__TRIM_MAX], r[TVSIM__TRIM_MAX], r1[TVSIM__TRIM_MAX];
    double jac[TVSIM__TRIM_MAX * TVSIM__TRIM_MAX], typical[TVSIM__TRIM_MAX];
    memcpy(y0, y, sizeof(double) * (size_t)s->n_state);
    const double rolling = y[s->i_body + 3] / s->sc->vehicle.tire_rear.radius; /* rad/s */
    for (int j = 0; j < nz; j++) {
        z[j] = j < d ? 0.0 : j < d + 2 ? y0[s->i_body + 6 + j - d] : y0[s->i_relax + j - d - 2];
        typical[j] = j < d ? rolling : j < d + 2 ? 1.0 : 0.01; /* rad/s, m/s^2, 1 */
    }
    const double h_rel = sqrt(DBL_EPSILON);
    for (int it = 1; it <= TVSIM__TRIM_ITERATIONS; it++) {
        trim_state(s, y0, basis, d, z, yt);
        if (trim_residual(s, yt, basis, d, r) != 0) break;
        for (int j = 0; j < nz; j++) { /* difference quotients, column by column */
            double saved = z[j], h = h_rel * fmax(fabs(saved), typical[j]);
            z[j] = saved + h;
            trim_state(s, y0, basis, d, z, yt);
            int bad = trim_residual(s, yt, basis, d, r1);
            z[j] = saved;
            if (bad) goto fail;
            for (int i = 0; i < nz; i++)
                jac[i * nz + j] = (r1[i] - r[i]) / h;
        }
        for (int i = 0; i < nz; i++)
            r[i] = -r[i];
        if (tvsim__lu_solve(jac, nz, r, 1) != 0) break;
        int converged = 1;
        for (int j = 0; j < nz; j++) {
            z[j] += r[j];
            converged &= fabs(r[j]) <= TVSIM__TRIM_TOL * (1.0 + fabs(z[j]));
        }
        if (!converged) continue;
        trim_state(s, y0, basis, d, z, yt);
        for (int i = 0; i < s->dl.n; i++)
            if (!(fabs(yt[s->i_omega + i] - y0[s->i_omega + i]) <= TVSIM__TRIM_MAX_SLIP * rolling))
                goto fail;
        memcpy(y, yt, sizeof(double) * (size_t)s->n_state);
        return it;
    }
fail:
    return -1; /* y is as it came: free rolling */
}

/* ------------------------------------------------------------------------- */

void tvsim__model_outputs(tvsim_session *s, double t, const double *y, double *out)
{
    tvsim__eval ev;
    double tc[TVSIM__MAX_FRICTION] = {0};
    double lambda[TVSIM__MAX_ACTIVE_ROWS] = {0};
    tvsim__model_eval(s, t, y, &ev, NULL);
    tvsim__friction_stuck_torques(s, &ev, tc, lambda);
    s->sample_saturated = ev.saturated;
    /* No clutch or brake carries more than its capacity (physics.md §1). */
    double excess = tvsim__friction_excess(s, t, tc);
    if (excess > s->friction_excess) s->friction_excess = excess;
    assert(excess <= 1e-6);
    tvsim__outputs_eval(s, t, y, &ev, tc, lambda, out);
}
