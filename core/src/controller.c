/* Vehicle controllers (physics.md §4.6, §5): the yaw-rate reference, yaw-rate
 * and sideslip PI feedback with the §5 feed-forward, the speed PI on the main
 * motor, and the allocation of the wanted yaw moment to each mechanism's
 * actuators within their limits and their kinematic feasibility. Continuous
 * (inside the right-hand side) or sampled at an ECU rate. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "session.h"

/* Slip over which the allocator fades a clutch or brake out near zero, rad/s. */
#define TVSIM__SLIP_FADE 0.5
/* Dead band of an axle's torque difference for a clutch or brake, N*m: below it
 * the element stays open, so round-off in the yaw moment demand of a car going
 * straight (~1e-9 N*m) never engages it (physics.md §5, "allocation"). */
#define TVSIM__DT_DEADBAND 0.01

/* Quasi-static gain of each actuator: d(T_R - T_L)/d(command) on its axle with
 * every wheel held and the actuator slipping forwards (s > 0), from the
 * network's own multipliers (physics.md §1, "quasi-static torque split"). A
 * friction element slipping backwards has the opposite gain. */
static int actuator_gains(const tvsim_session *s, tvsim__controller_state *c, tvsim_error *err)
{
    const tvsim__driveline_def *full = &s->sc->driveline;
    tvsim__driveline_def *def = malloc(sizeof *def);
    if (!def) return tvsim__fail(err, TVSIM_ENOMEM, NULL, "out of memory");
    *def = *full;
    for (int w = 0; w < 4; w++) {
        tvsim__element_def *e = tvsim__dl_add_element(def, "hold", TVSIM__ELEM_FRICTION);
        if (!e) {
            free(def);
            return tvsim__fail(err, TVSIM_ESCENARIO, "/driveline", "too many elements");
        }
        e->link_a = full->wheel_link[w];
    }
    tvsim__driveline dl;
    int rc = tvsim__driveline_init(&dl, def, err);
    if (rc == TVSIM_OK) {
        for (int k = 0; k < dl.n_friction; k++)
            dl.state[k] = dl.friction_element[k] >= full->n_elements ? TVSIM__FRICTION_STICK
                                                                     : TVSIM__FRICTION_OPEN;
        tvsim__dl_mode *mode = tvsim__driveline_mode(&dl, err);
        for (int a = 0; mode && a < 2; a++)
            for (int k = 0; k < 4; k++) {
                int sig = s->sc->axle_signals[a][k];
                c->gain[a][k] = 0.0;
                if (sig < 0) continue;
                double tau[TVSIM__MAX_LINKS] = {0}, wdot[TVSIM__MAX_LINKS];
                double lambda[TVSIM__MAX_ACTIVE_ROWS];
                for (int e = 0; e < full->n_elements; e++) {
                    const tvsim__element_def *el = &full->elements[e];
                    if (el->signal != sig || el->role != TVSIM__ROLE_ACTUATOR) continue;
                    c->element[a][k] = e;
                    if (el->kind == TVSIM__ELEM_FRICTION) {
                        tau[el->link_a] -= el->c_a;
                        if (el->link_b != TVSIM__GROUND) tau[el->link_b] += el->c_b;
                    } else {
                        tau[el->link_a] += el->kind == TVSIM__ELEM_MOTOR ? el->ratio : el->gain;
                    }
                }
                tvsim__driveline_accel(mode, dl.n, tau, wdot);
                tvsim__driveline_multipliers(&dl, mode, wdot, tau, lambda);
                /* Hold rows are the last four: fl, fr, rl, rr; T_hs = -lambda. */
                int base = mode->n_active - 4;
                c->gain[a][k] = -lambda[base + 2 * a + 1] + lambda[base + 2 * a];
            }
        if (!mode) rc = TVSIM_ESCENARIO;
        tvsim__driveline_release(&dl);
    }
    free(def);
    return rc;
}

int tvsim__controller_setup(const tvsim_session *s, tvsim__controller_state *c, tvsim_error *err)
{
    /* The layout's fields (ecu_mode, sig_ctrl) are set already: keep them. */
    memset(c->gain, 0, sizeof c->gain);
    memset(c->element, 0, sizeof c->element);
    for (int a = 0; a < 2; a++)
        for (int k = 0; k < 4; k++)
            c->element[a][k] = -1;
    if (s->sc->mode != TVSIM__MODE_VEHICLE || s->sc->body != TVSIM__BODY_TWO_TRACK) return TVSIM_OK;
    return actuator_gains(s, c, err);
}

static int friction_index(const tvsim_session *s, int element)
{
    for (int k = 0; k < s->dl.n_friction; k++)
        if (s->dl.friction_element[k] == element) return k;
    return -1;
}

static double clamp(double x, double lo, double hi)
{
    return x < lo ? lo : x > hi ? hi : x;
}

/* Commands for one axle's actuators that make T_R - T_L = dT, using the
 * actuator whose transfer in its present slip direction points the right way.
 * Returns the saturation margin, continuous in (t, y) while the actuator
 * stays the same: the least of (max - |command wanted|) / max and the slip
 * fade's |slip| / fade - 1; < 0 when the request cannot be met in full. */
static double allocate_axle(const tvsim_session *s, const tvsim__controller_state *cs,
                            tvsim__inputs *in, int a, double dT, const double *omega, double t)
{
    const tvsim__driveline_def *def = &s->sc->driveline;
    int best = -1;
    double best_gain = 0.0, cmd_max = 0.0, best_fade = 1.0, best_fade_margin = 1.0;
    for (int k = 0; k < 4; k++) {
        int sig = s->sc->axle_signals[a][k], e = cs->element[a][k];
        if (sig < 0 || e < 0) continue;
        in->auto_on[sig] = 1;
        in->auto_value[sig] = 0.0; /* every other actuator of the axle rests */
        const tvsim__element_def *el = &def->elements[e];
        double g = cs->gain[a][k], fade = 1.0, fade_margin = 1.0;
        if (el->kind == TVSIM__ELEM_FRICTION) {
            /* A clutch or brake moves torque only the way its slip allows (§1); a
             * stuck one holds whichever way is needed, up to its capacity. */
            int fk = friction_index(s, e);
            tvsim__friction_state st = fk >= 0 ? s->dl.state[fk] : TVSIM__FRICTION_OPEN;
            double slip = el->c_a * omega[el->link_a] -
                          (el->link_b != TVSIM__GROUND ? el->c_b * omega[el->link_b] : 0.0);
            fade = 1.0;
            if (st == TVSIM__FRICTION_STICK) { /* it transmits the way it held at the lock */
                g = s->stuck_sign[fk] > 0 ? g : s->stuck_sign[fk] < 0 ? -g : 0.0;
            } else {
                g = slip > 0 ? g : slip < 0 ? -g : 0.0;
                /* Fade out over the last TVSIM__SLIP_FADE of slip, so the clutch never
                 * locks at its kinematic limit and then drags the wrong way. */
                fade = fmin(fabs(slip) / TVSIM__SLIP_FADE, 1.0);
                fade_margin = fmin(fabs(slip) / TVSIM__SLIP_FADE - 1.0, 1.0);
            }
        }
        /* A motor pushes either way; a clutch or brake only along its gain. */
        int usable = el->kind == TVSIM__ELEM_MOTOR ? g != 0.0 : g * dT > 0;
        if (usable && fabs(g) > fabs(best_gain)) {
            best = k;
            best_gain = g;
            best_fade = fade;
            best_fade_margin = fade_margin;
            cmd_max = s->sc->signals[sig].max;
            if (el->kind == TVSIM__ELEM_MOTOR) cmd_max = fmin(cmd_max, el->max_torque);
        }
    }
    (void)t;
    if (fabs(dT) < 1e-9) return 1.0;
    if (best < 0 || def->elements[cs->element[a][best]].kind == TVSIM__ELEM_FRICTION) {
        /* A continuous dead band for clutches and brakes: the capacity grows from
         * 0 at |dT| = band, where the element's own root (capacity appears)
         * switches it to slipping; inside it nothing is wanted (not saturated). */
        double beyond = fabs(dT) - TVSIM__DT_DEADBAND;
        /* No actuator can move torque that way now: saturated beyond the band. */
        if (best < 0) return -beyond / TVSIM__DT_DEADBAND;
        if (beyond <= 0.0) return 1.0;
        dT = copysign(beyond, dT);
    }
    int sig = s->sc->axle_signals[a][best];
    const tvsim__element_def *el = &def->elements[cs->element[a][best]];
    double want = dT / best_gain; /* positive for friction, signed for a motor */
    if (el->kind == TVSIM__ELEM_MOTOR) want = dT / cs->gain[a][best];
    double lo = el->kind == TVSIM__ELEM_MOTOR ? -cmd_max : 0.0;
    double cmd = clamp(el->kind == TVSIM__ELEM_MOTOR ? want : fabs(want), lo, cmd_max);
    in->auto_value[sig] = cmd * best_fade;
    double margin = cmd_max > 0.0 ? (cmd_max - fabs(want)) / cmd_max : -1.0;
    return fmin(margin, best_fade_margin);
}

/* Does this vehicle have anything the yaw controller can command? */
static int has_actuators(const tvsim_session *s, const tvsim__controller_state *cs)
{
    if (s->sc->mechanism == TVSIM__MECH_IN_WHEEL) return 1;
    for (int a = 0; a < 2; a++)
        for (int k = 0; k < 4; k++)
            if (cs->element[a][k] >= 0) return 1;
    return 0;
}

void tvsim__controller_eval(const tvsim_session *s, tvsim__controller_state *cs, tvsim__inputs *in,
                            double t, const double *y, tvsim__eval *ev, double *ydot)
{
    const tvsim__controller_def *c = &s->sc->controller;
    const tvsim__vehicle_def *v = &s->sc->vehicle;
    const double *b = &y[s->i_body];
    double vx = b[3], vy = b[4], r = b[5];
    double speed = fmax(fabs(vx), 0.5);
    double delta = 0.5 * (ev->steer[0] + ev->steer[1]);
    double *xc = s->n_ctrl ? (double *)&y[s->i_ctrl] : NULL;
    double dc[4] = {0};

    /* Yaw-rate reference: K * single-track steady state, |.| <= mu g / V (§4.6 eq. 19). */
    double g_ss, b_ss;
    tvsim_single_track_steady_state(&s->ref, speed, delta, &g_ss, &b_ss);
    double mu = 0.25 * (ev->mu[0] + ev->mu[1] + ev->mu[2] + ev->mu[3]) * v->tire_rear.mu;
    double gain = tvsim__signal(s, cs->sig_ctrl[TVSIM__CTRL_YAW_GAIN], t);
    double limit = mu * TVSIM__GRAVITY / speed;
    ev->yaw_rate_ref = clamp(gain * g_ss, -limit, limit);

    /* Speed PI on the main motor(s): drive torque on top of the driver's. */
    cs->speed_torque = ev->speed_torque = 0.0;
    if (c->speed_control && tvsim__driver_holds_speed(s, t, y)) {
        double err_v = tvsim__signal(s, cs->sig_ctrl[TVSIM__CTRL_SPEED_TARGET], t) - vx;
        double tq = c->speed_kp * err_v + c->speed_ki * xc[TVSIM__CX_SPEED];
        double tq_max =
            v->motor.max_torque * (s->sc->mechanism == TVSIM__MECH_IN_WHEEL ? 4.0 : 1.0);
        double tq_c = clamp(tq, -tq_max, tq_max);
        ev->speed_torque = tq_c;
        cs->speed_torque = tq_c;
        /* Conditional integration: no wind-up while the motor is at its limit. */
        dc[TVSIM__CX_SPEED] = (tq_c != tq && tq * err_v > 0) ? 0.0 : err_v;
    }

    ev->saturation_margin = 1.0;
    int enabled = c->mode != TVSIM__CTRL_OFF &&
                  tvsim__signal(s, cs->sig_ctrl[TVSIM__CTRL_ENABLE], t) > 0.5 &&
                  has_actuators(s, cs);
    if (c->mode != TVSIM__CTRL_OFF) {
        /* Filtered reference for the feed-forward's d(gamma_d)/dt. */
        dc[TVSIM__CX_REF] = (ev->yaw_rate_ref - xc[TVSIM__CX_REF]) / c->reference_tau;
    }
    if (!enabled) {
        for (int a = 0; a < 2; a++)
            for (int k = 0; k < 4; k++)
                if (s->sc->axle_signals[a][k] >= 0) in->auto_on[s->sc->axle_signals[a][k]] = 0;
        cs->ctrl_dT[0] = cs->ctrl_dT[1] = 0.0;
        if (ydot && s->n_ctrl) memcpy(&ydot[s->i_ctrl], dc, sizeof(double) * (size_t)s->n_ctrl);
        return;
    }
    double e_yaw = ev->yaw_rate_ref - r;
    double beta = atan2(vy, speed);
    double mz;
    if (c->mode == TVSIM__CTRL_YAW_RATE)
        mz = tvsim__signal(s, cs->sig_ctrl[TVSIM__CTRL_KP], t) * e_yaw +
             tvsim__signal(s, cs->sig_ctrl[TVSIM__CTRL_KI], t) * xc[TVSIM__CX_YAW];
    else /* a positive yaw moment raises gamma and lowers beta (§4.6 eq. 13) */
        mz = tvsim__signal(s, cs->sig_ctrl[TVSIM__CTRL_BETA_KP], t) * beta +
             tvsim__signal(s, cs->sig_ctrl[TVSIM__CTRL_BETA_KI], t) * xc[TVSIM__CX_BETA];
    if (tvsim__signal(s, cs->sig_ctrl[TVSIM__CTRL_FEEDFORWARD], t) > 0.5) {
        /* §5 eq. (5): M = I_z gamma_d' - (l_F F_yF cos d - l_R F_yR) + feedback. */
        double fyf = ev->fy[0] + ev->fy[1], fyr = ev->fy[2] + ev->fy[3];
        mz +=
            v->yaw_inertia * dc[TVSIM__CX_REF] - (s->a_front * fyf * cos(delta) - s->a_rear * fyr);
    }
    double mz_c = clamp(mz, -c->mz_max, c->mz_max);
    double margin = (c->mz_max - fabs(mz)) / c->mz_max;
    ev->yaw_moment_demand = mz_c;

    /* Share between the axles that can act, then T_R - T_L per axle (§5):
     * M = (w/2r)(dT_F cos d + dT_R). */
    int can[2] = {0, 0};
    for (int a = 0; a < 2; a++)
        for (int k = 0; k < 4; k++)
            can[a] |= cs->element[a][k] >= 0;
    if (s->sc->mechanism == TVSIM__MECH_IN_WHEEL) can[0] = can[1] = 1;
    int n_can = can[0] + can[1];
    for (int a = 0; a < 2; a++) {
        double w = a ? v->track_rear : v->track_front;
        double rw = a ? v->tire_rear.radius : v->tire_front.radius;
        double share = can[a] ? mz_c / n_can : 0.0;
        double lever = w / (2.0 * rw) * (a ? 1.0 : fmax(cos(delta), 0.1));
        double dT = share / lever;
        cs->ctrl_dT[a] = 0.0;
        if (!can[a]) continue;
        if (s->sc->mechanism == TVSIM__MECH_IN_WHEEL) {
            cs->ctrl_dT[a] = dT; /* inputs.c adds -dT/2, +dT/2 to the left, right motors */
            continue;
        }
        margin = fmin(margin, allocate_axle(s, cs, in, a, dT, &y[s->i_omega], t));
    }
    /* A continuous controller's saturation is the held state, switched at the
     * margin's root (model.c); an ECU's is decided at each tick. */
    int saturated = cs->sat_root ? cs->sat_held : margin < 0.0;
    ev->saturation_margin = margin;
    ev->saturated = saturated;
    if (s->n_ctrl) {
        /* Integrate the error unless saturation would wind the integrator up. */
        dc[TVSIM__CX_YAW] = (saturated && c->mode == TVSIM__CTRL_YAW_RATE) ? 0.0 : e_yaw;
        dc[TVSIM__CX_BETA] = (saturated && c->mode == TVSIM__CTRL_SIDESLIP) ? 0.0 : beta;
        if (ydot) memcpy(&ydot[s->i_ctrl], dc, sizeof(double) * (size_t)s->n_ctrl);
    }
}

void tvsim__controller_hold(tvsim__controller_state *c, int n_ctrl, tvsim__eval *ev,
                            double *ydot_ctrl)
{
    ev->yaw_rate_ref = c->ecu_ev.yaw_rate_ref;
    ev->yaw_moment_demand = c->ecu_ev.yaw_moment_demand;
    ev->saturated = c->ecu_ev.saturated;
    ev->speed_torque = c->speed_torque = c->ecu_ev.speed_torque;
    if (ydot_ctrl) memcpy(ydot_ctrl, c->ecu_dc, sizeof(double) * (size_t)n_ctrl);
}
