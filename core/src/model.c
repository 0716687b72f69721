/* The physics right-hand side: two-track body, tyres, wheels and the driveline
 * network (physics.md §1, §1b, §5), the driveline rig, and the linear
 * single-track reference (§4.6). Also the output channels. */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "session.h"

/* Hysteresis of a lossy mesh's power-flow branch, W. */
#define TVSIM__BRANCH_BAND 1e-3
/* Speeds below this are floored in slip denominators and relaxation rates, m/s. */
#define TVSIM__V_LOW 0.5
/* Rolling resistance fades in over this wheel speed, rad/s (smooth sign()). */
#define TVSIM__OMEGA_RR 0.5

enum {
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
};

static const char *const wheel_tag[4] = {"fl", "fr", "rl", "rr"};

double tvsim__signal(const tvsim_session *s, int signal, double t)
{
    if (signal < 0) return 1.0;
    /* The controller drives its actuators; a caller's live steer overrides a driver model. */
    if (s->auto_on[signal] && !(signal == TVSIM__SIG_STEER && s->overridden[signal]))
        return s->auto_value[signal];
    if (s->overridden[signal]) return s->override_value[signal];
    return tvsim__table_eval(&s->sc.signals[signal].table, t);
}

/* The driver's drive command for one drive motor: drive_torque plus throttle
 * times the motors' summed torque limit, shared by k_F, k_Fl, k_Rl for
 * in-wheel motors ([K] eqs. 16-19). */
static double drive_command(const tvsim_session *s, const tvsim__element_def *e, double t)
{
    int in_wheel = e->wheel >= 0;
    double limit = in_wheel ? 4.0 * e->max_torque : e->max_torque;
    double total = tvsim__signal(s, TVSIM__SIG_DRIVE_TORQUE, t) +
                   tvsim__signal(s, TVSIM__SIG_THROTTLE, t) * limit + s->speed_torque;
    if (!in_wheel) return total;
    double kf = tvsim__signal(s, TVSIM__SIG_K_F, t);
    double kfl = tvsim__signal(s, TVSIM__SIG_K_FL, t), krl = tvsim__signal(s, TVSIM__SIG_K_RL, t);
    static const int front[4] = {1, 1, 0, 0}, left[4] = {1, 0, 1, 0};
    double axle = front[e->wheel] ? kf : 1.0 - kf;
    double kl = front[e->wheel] ? kfl : krl;
    /* The yaw controller's torque difference on top, not through k ([K]: k_l is
     * singular as the total torque goes to zero, physics.md §5). */
    double dT = s->ctrl_dT[front[e->wheel] ? 0 : 1];
    return total * axle * (left[e->wheel] ? kl : 1.0 - kl) + (left[e->wheel] ? -0.5 : 0.5) * dT;
}

static double element_command(const tvsim_session *s, const tvsim__element_def *e, double t)
{
    if (e->role == TVSIM__ROLE_DRIVE && s->sc.mode == TVSIM__MODE_VEHICLE)
        return drive_command(s, e, t);
    return e->gain * tvsim__signal(s, e->signal, t);
}

/* Friction capacity: never negative. */
static double friction_capacity(const tvsim_session *s, int k, double t)
{
    const tvsim__element_def *e = &s->dl.def->elements[s->dl.friction_element[k]];
    double c = element_command(s, e, t);
    if (e->role == TVSIM__ROLE_SERVICE_BRAKE) /* the brake system's torque limit */
        c = fmin(c, e->gain * s->sc.vehicle.max_brake_torque);
    return c > 0.0 ? c : 0.0;
}

/* Motor torque at the rotor after the torque, power and speed limits (§1). */
static double motor_torque(const tvsim__element_def *e, double command, double rotor_speed)
{
    double tq = command;
    if (tq > e->max_torque) tq = e->max_torque;
    if (tq < -e->max_torque) tq = -e->max_torque;
    double w = fabs(rotor_speed);
    if (w * fabs(tq) > e->max_power) tq = copysign(e->max_power / w, tq);
    /* Taper the motoring torque to zero over the last 2 % below the speed limit. */
    if (tq * rotor_speed > 0.0 && w > 0.98 * e->max_speed) {
        double f = (e->max_speed - w) / (0.02 * e->max_speed);
        tq *= f > 0.0 ? f : 0.0;
    }
    return tq;
}

/* ------------------------------------------------------------------------- */

static void body_forces(tvsim_session *s, double t, const double *y, tvsim__eval *ev)
{
    const tvsim__vehicle_def *v = &s->sc.vehicle;
    const double *b = &y[s->i_body];
    double vx = b[3], vy = b[4], r = b[5], axf = b[6], ayf = b[7];
    double m = v->mass, l = v->wheelbase, h = v->cg_height;
    double delta = tvsim__signal(s, TVSIM__SIG_STEER, t);
    if (delta > v->max_steer) delta = v->max_steer;
    if (delta < -v->max_steer) delta = -v->max_steer;
    ev->steer[0] = ev->steer[1] = delta;
    ev->steer[2] = ev->steer[3] = 0.0;
    if (v->ackermann && fabs(delta) > 1e-9) {
        /* Ackermann (§5): tan d_in = L/(R - w/2), tan d_out = L/(R + w/2), tan d = L/R. */
        double radius = l / tan(fabs(delta)), w = v->track_front;
        double inner = atan(l / (radius - w / 2)), outer = atan(l / (radius + w / 2));
        double sg = delta > 0 ? 1.0 : -1.0; /* left turn: the left wheel is inner */
        ev->steer[0] = sg * (delta > 0 ? inner : outer);
        ev->steer[1] = sg * (delta > 0 ? outer : inner);
    }
    /* Loads (§5 eq. 15) from the filtered accelerations: no algebraic loop. */
    double fa = 0.5 * v->air_density * v->drag_area * vx * fabs(vx);
    double dfx = (h * fa + h * m * axf) / l; /* front-to-rear transfer, N */
    double fzf = m * TVSIM__GRAVITY * v->front_weight_fraction - dfx;
    double fzr = m * TVSIM__GRAVITY * (1.0 - v->front_weight_fraction) + dfx;
    double dyf = v->roll_stiffness_front * m * ayf * h / v->track_front;
    double dyr = (1.0 - v->roll_stiffness_front) * m * ayf * h / v->track_rear;
    double fz[4] = {fzf / 2 - dyf, fzf / 2 + dyf, fzr / 2 - dyr, fzr / 2 + dyr};
    double mu_all = tvsim__signal(s, TVSIM__SIG_MU, t);
    double sum_fx = -fa, sum_fy = 0.0, sum_mz = 0.0;
    ev->p_aero = fa * vx;
    ev->p_dissipated += ev->p_aero;
    for (int i = 0; i < 4; i++) {
        const tvsim_tire_params *tp = i < 2 ? &v->tire_front : &v->tire_rear;
        double omega = y[s->i_omega + s->sc.driveline.wheel_link[i]];
        double cx = vx - r * s->wheel_y[i], cy = vy + r * s->wheel_x[i];
        double cd = cos(ev->steer[i]), sd = sin(ev->steer[i]);
        double vxw = cd * cx + sd * cy, vyw = -sd * cx + cd * cy;
        double den = fmax(fabs(vxw), TVSIM__V_LOW);
        double kappa = (omega * tp->radius - vxw) / den; /* §1b */
        double alpha = -atan(vyw / den);
        ev->fz[i] = fz[i] > 0.0 ? fz[i] : 0.0;
        ev->kappa[i] = kappa;
        ev->alpha[i] = alpha;
        ev->vxw[i] = vxw;
        ev->vyw[i] = vyw;
        ev->mu[i] = s->sc.road_mu[i] * mu_all;
        /* Relaxed slips where this tyre has a relaxation length, else the slips now. */
        double kr = s->relax_long && tp->relaxation_long > 0 ? y[s->i_relax + i] : kappa;
        double ar =
            s->relax_lat && tp->relaxation_lat > 0 ? y[s->i_relax + 4 * s->relax_long + i] : alpha;
        tvsim_tire_force f = tvsim_tire_eval(&s->tires[i], kr, ar, ev->fz[i], ev->mu[i]);
        ev->fx[i] = f.fx;
        ev->fy[i] = f.fy;
        double fbx = cd * f.fx - sd * f.fy, fby = sd * f.fx + cd * f.fy;
        sum_fx += fbx;
        sum_fy += fby;
        sum_mz += s->wheel_x[i] * fby - s->wheel_y[i] * fbx; /* §1b: lever w/2 */
        /* Slip power: what the tyre forces take from the wheel and body. */
        ev->p_tire_long += f.fx * (omega * tp->radius - vxw);
        ev->p_cornering += -f.fy * vyw; /* §4.5 P_sy from the actual forces and slips */
        ev->p_dissipated += f.fx * (omega * tp->radius - vxw) - f.fy * vyw;
        double mrr =
            tp->rolling_resistance * ev->fz[i] * tp->radius * tanh(omega / TVSIM__OMEGA_RR);
        ev->p_rolling += mrr * omega;
        ev->p_dissipated += mrr * omega;
        ev->tau_road[i] = -f.fx * tp->radius - mrr;
    }
    ev->ax = sum_fx / m;
    ev->ay = sum_fy / m;
    ev->mz = sum_mz;
}

/* Driveline torques from elements (not the stuck ones: those are rows). */
static void driveline_torques(tvsim_session *s, double t, const double *y, tvsim__eval *ev)
{
    const tvsim__driveline_def *def = &s->sc.driveline;
    const double *omega = &y[s->i_omega];
    int fk = 0;
    for (int e = 0; e < def->n_elements; e++) {
        const tvsim__element_def *el = &def->elements[e];
        double *ta = &ev->tau[el->link_a];
        switch (el->kind) {
        case TVSIM__ELEM_TORQUE: {
            double tq = element_command(s, el, t);
            *ta += tq;
            ev->element_torque[e] = tq;
            ev->p_work += tq * omega[el->link_a];
            break;
        }
        case TVSIM__ELEM_MOTOR: {
            double cmd = element_command(s, el, t);
            double rotor = el->ratio * omega[el->link_a];
            double tq = motor_torque(el, cmd, rotor);
            *ta += el->ratio * tq;
            ev->element_torque[e] = tq;
            ev->p_work += el->ratio * tq * omega[el->link_a];
            /* The battery supplies the motor power plus its losses (§4.4, §4.5 eq. 15). */
            const tvsim__motor_def *md = el->losses == 1   ? &s->sc.vehicle.motor
                                         : el->losses == 2 ? &s->sc.vehicle.control_motor
                                                           : NULL;
            double loss = md ? tvsim__motor_loss(md, tq, rotor) : 0.0;
            ev->p_motor_loss += loss;
            ev->p_battery += tq * rotor + loss;
            break;
        }
        case TVSIM__ELEM_FRICTION: {
            tvsim__friction_state st = s->dl.state[fk];
            double cap = friction_capacity(s, fk, t), tq = 0.0;
            if (st == TVSIM__FRICTION_SLIP_POS)
                tq = cap;
            else if (st == TVSIM__FRICTION_SLIP_NEG)
                tq = -cap;
            if (st != TVSIM__FRICTION_STICK) {
                *ta -= el->c_a * tq;
                if (el->link_b != TVSIM__GROUND) ev->tau[el->link_b] += el->c_b * tq;
                ev->p_dissipated += tq * tvsim__driveline_slip(&s->dl, fk, omega);
            }
            ev->element_torque[e] = tq;
            fk++;
            break;
        }
        }
    }
}

void tvsim__model_eval(tvsim_session *s, double t, const double *y, tvsim__eval *ev, double *ydot)
{
    int n = s->dl.n;
    memset(ev, 0, sizeof *ev);
    if (s->sc.body == TVSIM__BODY_SINGLE_TRACK) {
        /* Linear single-track reference (§4.6): states X, Y, psi, beta, gamma. */
        const double *b = &y[s->i_body];
        double v = s->sc.initial_speed, beta = b[3], gamma = b[4];
        tvsim__driver_eval(s, t, y);
        double delta = tvsim__signal(s, TVSIM__SIG_STEER, t);
        double nz = tvsim__signal(s, TVSIM__SIG_YAW_MOMENT, t);
        double db, dg;
        tvsim_single_track_derivatives(&s->ref, v, beta, gamma, delta, 0.0, nz, &db, &dg);
        double gref, bref;
        tvsim_single_track_steady_state(&s->ref, v, delta, &gref, &bref);
        ev->yaw_rate_ref = gref;
        ev->steer[0] = ev->steer[1] = delta;
        ev->ay = v * (db + gamma);
        /* The linear model holds V constant, so it keeps no energy account. */
        if (ydot) {
            double *d = &ydot[s->i_body];
            d[0] = v * cos(b[2] + beta);
            d[1] = v * sin(b[2] + beta);
            d[2] = gamma;
            d[3] = db;
            d[4] = dg;
            ydot[s->i_work] = ydot[s->i_work + 1] = ydot[s->i_work + 2] = 0.0;
        }
        return;
    }
    if (s->sc.mode == TVSIM__MODE_VEHICLE) {
        tvsim__driver_eval(s, t, y); /* the manoeuvre's steer and speed target */
        body_forces(s, t, y, ev);
        for (int i = 0; i < 4; i++)
            ev->tau[s->sc.driveline.wheel_link[i]] += ev->tau_road[i];
        if (s->n_ctrl && !s->ecu_mode) {
            tvsim__controller_eval(s, t, y, ev, ydot);
        } else if (s->n_ctrl) { /* ECU: the commands and errors held since the last tick */
            ev->yaw_rate_ref = s->ecu_ev.yaw_rate_ref;
            ev->yaw_moment_demand = s->ecu_ev.yaw_moment_demand;
            ev->saturated = s->ecu_ev.saturated;
            ev->speed_torque = s->speed_torque = s->ecu_ev.speed_torque;
            if (ydot) memcpy(&ydot[s->i_ctrl], s->ecu_dc, sizeof(double) * (size_t)s->n_ctrl);
        }
    }
    driveline_torques(s, t, y, ev);
    if (s->dl.current) tvsim__driveline_accel(s->dl.current, n, ev->tau, ev->omega_dot);
    if (s->dl.n_lossy) {
        /* Mesh loss = -(power of the constraint torques) = -w^T (J w' - tau) (§1). */
        double p = 0.0;
        for (int i = 0; i < n; i++)
            p += y[s->i_omega + i] * (s->dl.inertia[i] * ev->omega_dot[i] - ev->tau[i]);
        ev->p_mesh_loss = -p;
        ev->p_dissipated += ev->p_mesh_loss;
    }
    if (s->sc.mode == TVSIM__MODE_VEHICLE) {
        const double *b = &y[s->i_body];
        double vx = b[3], vy = b[4], r = b[5];
        if (!s->n_ctrl || s->sc.controller.mode == TVSIM__CTRL_OFF) {
            double gref, bref;
            tvsim_single_track_steady_state(&s->ref, fmax(fabs(vx), TVSIM__V_LOW),
                                            ev->steer[0] * 0.5 + ev->steer[1] * 0.5, &gref, &bref);
            ev->yaw_rate_ref = gref;
        }
        if (ydot) {
            double *d = &ydot[s->i_body];
            d[0] = vx * cos(b[2]) - vy * sin(b[2]);
            d[1] = vx * sin(b[2]) + vy * cos(b[2]);
            d[2] = r;
            d[3] = ev->ax + r * vy; /* m (v_x' - r v_y) = sum F_x (§1b) */
            d[4] = ev->ay - r * vx;
            d[5] = ev->mz / s->sc.vehicle.yaw_inertia;
            d[6] = (ev->ax - b[6]) / s->sc.vehicle.load_transfer_tau;
            d[7] = (ev->ay - b[7]) / s->sc.vehicle.load_transfer_tau;
            /* First-order relaxation of slip: sigma x' = |v| (x_ss - x). */
            for (int i = 0; i < 4; i++) {
                const tvsim_tire_params *tp =
                    i < 2 ? &s->sc.vehicle.tire_front : &s->sc.vehicle.tire_rear;
                double rate_v = fmax(fabs(ev->vxw[i]), TVSIM__V_LOW);
                if (s->relax_long)
                    ydot[s->i_relax + i] =
                        tp->relaxation_long > 0
                            ? rate_v / tp->relaxation_long * (ev->kappa[i] - y[s->i_relax + i])
                            : 0.0;
                if (s->relax_lat) {
                    int j = s->i_relax + 4 * s->relax_long + i;
                    ydot[j] = tp->relaxation_lat > 0
                                  ? rate_v / tp->relaxation_lat * (ev->alpha[i] - y[j])
                                  : 0.0;
                }
            }
        }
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
    if (s->sc.mode == TVSIM__MODE_VEHICLE && s->sc.body == TVSIM__BODY_TWO_TRACK) {
        const double *b = &y[s->i_body];
        ke += 0.5 * s->sc.vehicle.mass * (b[3] * b[3] + b[4] * b[4]) +
              0.5 * s->sc.vehicle.yaw_inertia * b[5] * b[5];
    }
    return ke;
}

/* ------------------------------------------------------------------------- */
/* Friction elements: torques of stuck ones, root functions, switching.      */

/* Torque T carried by each stuck element (T = -lambda of its row, §1). */
/* Also returns every row's multiplier in lambda (ideal rows first). */
static void stuck_torques(tvsim_session *s, const tvsim__eval *ev, double *torque, double *lambda)
{
    const tvsim__dl_mode *mode = s->dl.current;
    if (!mode) return;
    tvsim__driveline_multipliers(&s->dl, mode, ev->omega_dot, ev->tau, lambda);
    int row = s->sc.driveline.n_rows;
    for (int k = 0; k < s->dl.n_friction; k++)
        torque[k] = s->dl.state[k] == TVSIM__FRICTION_STICK ? -lambda[row++] : 0.0;
}

void tvsim__model_roots(tvsim_session *s, double t, const double *y, double *g)
{
    tvsim__eval ev;
    double tc[TVSIM__MAX_FRICTION] = {0};
    /* Stuck elements and lossy meshes need lambda, and controller-set capacities
     * depend on (t, y). */
    double lambda[TVSIM__MAX_ACTIVE_ROWS] = {0};
    if (tvsim__driveline_stuck_mask(&s->dl) || s->dl.n_lossy || (s->n_ctrl && !s->ecu_mode)) {
        tvsim__model_eval(s, t, y, &ev, NULL);
        stuck_torques(s, &ev, tc, lambda);
    }
    /* A lossy mesh's branch flips when its input power changes sign beyond a
     * small band (physics.md §1: no fixed-point iteration within a step). */
    for (int k = 0; k < s->dl.n_lossy; k++) {
        double p_in = tvsim__driveline_mesh_input_power(&s->dl, k, lambda[s->dl.lossy_row[k]],
                                                        &y[s->i_omega]);
        g[s->dl.n_friction + k] = s->dl.branch[k] * p_in + TVSIM__BRANCH_BAND;
    }
    for (int k = 0; k < s->dl.n_friction; k++) {
        double slip = tvsim__driveline_slip(&s->dl, k, &y[s->i_omega]);
        double cap = friction_capacity(s, k, t);
        switch (s->dl.state[k]) {
        case TVSIM__FRICTION_OPEN:
            g[k] = cap - 1e-9;
            break; /* capacity appears */
        case TVSIM__FRICTION_SLIP_POS:
            g[k] = slip;
            break; /* slip reaches zero */
        case TVSIM__FRICTION_SLIP_NEG:
            g[k] = -slip;
            break;
        case TVSIM__FRICTION_STICK:
            g[k] = cap - fabs(tc[k]);
            break; /* break-away */
        }
    }
}

static const char *friction_name(const tvsim_session *s, int k)
{
    return s->sc.driveline.elements[s->dl.friction_element[k]].name;
}

int tvsim__model_resolve_friction(tvsim_session *s, double t, double *y, int at_root,
                                  const int *roots_found)
{
    uint32_t mask0 = tvsim__driveline_stuck_mask(&s->dl);
    int released[TVSIM__MAX_FRICTION] = {0};
    /* A root of a slipping element is its slip reaching zero (model_roots). */
    int slip_root[TVSIM__MAX_FRICTION] = {0};
    for (int k = 0; k < s->dl.n_friction; k++)
        slip_root[k] = at_root && roots_found && roots_found[k] &&
                       (s->dl.state[k] == TVSIM__FRICTION_SLIP_POS ||
                        s->dl.state[k] == TVSIM__FRICTION_SLIP_NEG);
    int changed_any = 0;
    for (int iter = 0; iter < 2 * s->dl.n_friction + 2; iter++) {
        tvsim__eval ev;
        double tc[TVSIM__MAX_FRICTION], lambda[TVSIM__MAX_ACTIVE_ROWS];
        tvsim__model_eval(s, t, y, &ev, NULL);
        stuck_torques(s, &ev, tc, lambda);
        int changed = 0;
        for (int k = 0; k < s->dl.n_friction; k++) {
            tvsim__friction_state st = s->dl.state[k], next = st;
            double cap = friction_capacity(s, k, t);
            const tvsim__element_def *e = &s->sc.driveline.elements[s->dl.friction_element[k]];
            double slip = tvsim__driveline_slip(&s->dl, k, &y[s->i_omega]);
            double scale =
                fabs(e->c_a * y[s->i_omega + e->link_a]) +
                (e->link_b != TVSIM__GROUND ? fabs(e->c_b * y[s->i_omega + e->link_b]) : 0.0);
            int at_zero = fabs(slip) <= 1e-9 * (1.0 + scale) ||
                          (slip_root[k] && fabs(slip) <= 1e-6 * (1.0 + scale));
            if (cap <= 0.0) {
                next = TVSIM__FRICTION_OPEN;
            } else if (st == TVSIM__FRICTION_STICK) {
                /* Break away once the torque needed to hold exceeds the capacity. */
                if (fabs(tc[k]) > cap * (1.0 + 1e-9)) {
                    next = tc[k] > 0 ? TVSIM__FRICTION_SLIP_POS : TVSIM__FRICTION_SLIP_NEG;
                    released[k] = 1;
                }
            } else if (at_zero && !released[k]) {
                next = TVSIM__FRICTION_STICK; /* tried; released next pass if it cannot hold */
            } else if (!at_zero) {
                next = slip > 0 ? TVSIM__FRICTION_SLIP_POS : TVSIM__FRICTION_SLIP_NEG;
            } else if (st == TVSIM__FRICTION_OPEN) {
                next = TVSIM__FRICTION_SLIP_POS;
            }
            if (next != st) {
                s->dl.state[k] = next;
                changed = 1;
            }
        }
        for (int k = 0; k < s->dl.n_friction; k++)
            if (s->dl.state[k] == TVSIM__FRICTION_STICK)
                s->stuck_sign[k] = tc[k] > 0 ? 1 : tc[k] < 0 ? -1 : 0;
        if (!changed) break;
        changed_any = 1;
        tvsim_error err;
        if (!tvsim__driveline_mode(&s->dl, &err)) {
            s->rhs_error = err;
            return -1;
        }
        tvsim__driveline_project(&s->dl, s->dl.current, &y[s->i_omega]);
    }
    if (s->dl.n_lossy) {
        /* Mesh branches by the sign of their input power (with the band). */
        tvsim__eval ev;
        double lambda[TVSIM__MAX_ACTIVE_ROWS];
        tvsim__model_eval(s, t, y, &ev, NULL);
        tvsim__driveline_multipliers(&s->dl, s->dl.current, ev.omega_dot, ev.tau, lambda);
        int flipped = 0;
        for (int k = 0; k < s->dl.n_lossy; k++) {
            double p_in = tvsim__driveline_mesh_input_power(&s->dl, k, lambda[s->dl.lossy_row[k]],
                                                            &y[s->i_omega]);
            if (s->dl.branch[k] * p_in < -TVSIM__BRANCH_BAND) {
                s->dl.branch[k] = -s->dl.branch[k];
                flipped = 1;
            }
        }
        if (flipped) {
            tvsim_error err;
            if (!tvsim__driveline_mode(&s->dl, &err)) {
                s->rhs_error = err;
                return -1;
            }
            changed_any = 1;
        }
    }
    uint32_t mask1 = tvsim__driveline_stuck_mask(&s->dl);
    for (int k = 0; k < s->dl.n_friction; k++) {
        uint32_t bit = (uint32_t)1 << k;
        if ((mask1 & bit) && !(mask0 & bit))
            tvsim__session_event(s, t, TVSIM_EVENT_STICK, "%s stuck", friction_name(s, k));
        if (!(mask1 & bit) && (mask0 & bit))
            tvsim__session_event(s, t, TVSIM_EVENT_SLIP, "%s slipping", friction_name(s, k));
    }
    return changed_any;
}

/* ------------------------------------------------------------------------- */
/* Set-up: geometry, state layout, initial state and channels.               */

static int add_channel(tvsim_session *s, const char *name, const char *unit, int source, int index)
{
    if (s->n_channels >= TVSIM__MAX_CHANNELS) return -1;
    tvsim__channel *c = &s->channels[s->n_channels++];
    snprintf(c->name, sizeof c->name, "%s", name);
    c->unit = unit;
    c->source = source;
    c->index = index;
    return 0;
}

/* Channel name of an element: brake_tv, brake_fl, motor_main, motor_fl, ... */
static void element_channel_name(const tvsim__element_def *e, char *out, size_t size)
{
    if (e->channel[0]) {
        snprintf(out, size, "%s", e->channel);
        return;
    }
    switch (e->role) {
    case TVSIM__ROLE_SERVICE_BRAKE:
        snprintf(out, size, "brake_%s", wheel_tag[e->wheel]);
        break;
    case TVSIM__ROLE_DRIVE:
        if (e->wheel >= 0)
            snprintf(out, size, "motor_%s", wheel_tag[e->wheel]);
        else if (e->kind == TVSIM__ELEM_TORQUE)
            snprintf(out, size, "input_torque"); /* the rig's input on the case */
        else
            snprintf(out, size, "motor_%s", e->name);
        break;
    case TVSIM__ROLE_LOAD:
        snprintf(out, size, "load_%s", e->name);
        break;
    default: {
        /* Custom elements: <kind>_<name>, unless the name already says its kind. */
        const char *kind = e->kind == TVSIM__ELEM_FRICTION
                               ? (e->link_b == TVSIM__GROUND ? "brake" : "clutch")
                           : e->kind == TVSIM__ELEM_MOTOR ? "motor"
                                                          : "torque";
        static const char *const words[] = {"clutch_", "brake_", "motor_", "torque_"};
        for (size_t w = 0; w < 4; w++)
            if (strncmp(e->name, words[w], strlen(words[w])) == 0) {
                snprintf(out, size, "%s", e->name);
                return;
            }
        snprintf(out, size, "%s_%s", kind, e->name);
    }
    }
}

static void setup_channels(tvsim_session *s)
{
    const tvsim__driveline_def *def = &s->sc.driveline;
    char name[64];
    add_channel(s, "t", "s", TVSIM__CH_TIME, 0);
    if (s->sc.mode == TVSIM__MODE_VEHICLE) {
        static const struct {
            const char *n, *u;
            int src;
        } body[] = {{"x", "m", TVSIM__CH_X},
                    {"y", "m", TVSIM__CH_Y},
                    {"psi", "rad", TVSIM__CH_PSI},
                    {"vx", "m/s", TVSIM__CH_VX},
                    {"vy", "m/s", TVSIM__CH_VY},
                    {"yaw_rate", "rad/s", TVSIM__CH_YAW_RATE},
                    {"yaw_rate_ref", "rad/s", TVSIM__CH_YAW_RATE_REF},
                    {"beta", "rad", TVSIM__CH_BETA},
                    {"ax", "m/s^2", TVSIM__CH_AX},
                    {"ay", "m/s^2", TVSIM__CH_AY},
                    {"steer", "rad", TVSIM__CH_STEER}};
        for (size_t i = 0; i < sizeof body / sizeof body[0]; i++)
            add_channel(s, body[i].n, body[i].u, body[i].src, 0);
        if (s->sc.body == TVSIM__BODY_TWO_TRACK) {
            static const struct {
                const char *stem, *u;
                int src;
            } per_wheel[] = {{"omega", "rad/s", TVSIM__CH_OMEGA_WHEEL},
                             {"torque", "N*m", TVSIM__CH_TORQUE_WHEEL},
                             {"fx", "N", TVSIM__CH_FX},
                             {"fy", "N", TVSIM__CH_FY},
                             {"fz", "N", TVSIM__CH_FZ},
                             {"kappa", "1", TVSIM__CH_KAPPA},
                             {"alpha", "rad", TVSIM__CH_ALPHA}};
            for (size_t c = 0; c < sizeof per_wheel / sizeof per_wheel[0]; c++)
                for (int i = 0; i < 4; i++) {
                    snprintf(name, sizeof name, "%s_%s", per_wheel[c].stem, wheel_tag[i]);
                    add_channel(s, name, per_wheel[c].u, per_wheel[c].src, i);
                }
            if (s->sc.controller.mode != TVSIM__CTRL_OFF) {
                add_channel(s, "yaw_moment_demand", "N*m", TVSIM__CH_MZ_DEMAND, 0);
                add_channel(s, "tvd_saturated", "1", TVSIM__CH_SATURATED, 0);
            }
            add_channel(s, "split_front", "1", TVSIM__CH_SPLIT_FRONT, 0);
            add_channel(s, "split_rear", "1", TVSIM__CH_SPLIT_REAR, 0);
            add_channel(s, "yaw_moment", "N*m", TVSIM__CH_YAW_MOMENT, 0);
        }
    } else {
        add_channel(s, "omega_left", "rad/s", TVSIM__CH_OMEGA_WHEEL, 0);
        add_channel(s, "omega_right", "rad/s", TVSIM__CH_OMEGA_WHEEL, 1);
        add_channel(s, "torque_left", "N*m", TVSIM__CH_TORQUE_WHEEL, 0);
        add_channel(s, "torque_right", "N*m", TVSIM__CH_TORQUE_WHEEL, 1);
    }
    for (int e = 0; e < def->n_elements; e++) {
        if (def->elements[e].role == TVSIM__ROLE_LOAD) continue;
        element_channel_name(&def->elements[e], name, sizeof name);
        add_channel(s, name, "N*m", TVSIM__CH_ELEMENT, e);
        /* Slip dissipation of each clutch and brake, T * s >= 0 (physics.md §1). */
        if (def->elements[e].kind == TVSIM__ELEM_FRICTION) {
            char pname[64];
            snprintf(pname, sizeof pname, "power_%.50s", name);
            add_channel(s, pname, "W", TVSIM__CH_ELEMENT_POWER, e);
        }
    }
    add_channel(s, "power_drive", "W", TVSIM__CH_POWER_DRIVE, 0);
    add_channel(s, "power_loss", "W", TVSIM__CH_POWER_LOSS, 0);
    add_channel(s, "energy", "J", TVSIM__CH_ENERGY, 0);
    add_channel(s, "energy_dissipated", "J", TVSIM__CH_DISSIPATED, 0);
    if (s->sc.body == TVSIM__BODY_TWO_TRACK)
        add_channel(s, "power_mesh_loss", "W", TVSIM__CH_MESH_LOSS, 0);
    if (s->sc.mode == TVSIM__MODE_VEHICLE && s->sc.body == TVSIM__BODY_TWO_TRACK) {
        add_channel(s, "power_motor_loss", "W", TVSIM__CH_MOTOR_LOSS, 0);
        add_channel(s, "power_rolling", "W", TVSIM__CH_P_ROLLING, 0);
        add_channel(s, "power_aero", "W", TVSIM__CH_P_AERO, 0);
        add_channel(s, "power_cornering", "W", TVSIM__CH_P_CORNERING, 0);
        add_channel(s, "power_tire_slip", "W", TVSIM__CH_P_TIRE_LONG, 0);
        add_channel(s, "power_battery", "W", TVSIM__CH_BATTERY_POWER, 0);
        add_channel(s, "energy_battery", "J", TVSIM__CH_BATTERY_ENERGY, 0);
    }
    if (s->sc.mode == TVSIM__MODE_RIG || s->sc.body == TVSIM__BODY_TWO_TRACK)
        for (int i = 0; i < def->n_links; i++) {
            snprintf(name, sizeof name, "link.%s.omega", def->links[i].name);
            add_channel(s, name, "rad/s", TVSIM__CH_LINK_OMEGA, i);
        }
    /* Mesh multipliers: the torque (or, for rows in radii, the force) each
     * ideal mesh carries (physics.md §1: lambda = lstsq(A^T, J w' - tau)). */
    for (int r = 0; r < def->n_rows; r++) {
        snprintf(name, sizeof name, "mesh.%s", def->rows[r].name);
        add_channel(s, name, def->rows[r].force_row ? "N" : "N*m", TVSIM__CH_MESH, r);
    }
}

int tvsim__model_setup(tvsim_session *s, tvsim_error *err)
{
    const tvsim__vehicle_def *v = &s->sc.vehicle;
    int rc = tvsim__driveline_init(&s->dl, &s->sc.driveline, err);
    if (rc != TVSIM_OK) return rc;
    int n = s->dl.n;
    s->i_omega = 0;
    s->i_body = n;
    s->relax_long = s->relax_lat = 0;
    if (s->sc.mode == TVSIM__MODE_VEHICLE) {
        s->a_front = v->wheelbase * (1.0 - v->front_weight_fraction);
        s->a_rear = v->wheelbase * v->front_weight_fraction;
        double xs[4] = {s->a_front, s->a_front, -s->a_rear, -s->a_rear};
        double ys[4] = {v->track_front / 2, -v->track_front / 2, v->track_rear / 2,
                        -v->track_rear / 2};
        for (int i = 0; i < 4; i++) {
            s->wheel_x[i] = xs[i];
            s->wheel_y[i] = ys[i];
        }
        /* The linear reference: axle cornering stiffness = normalised CP x axle load (§4.1). */
        double w = v->mass * TVSIM__GRAVITY;
        s->ref.mass = v->mass;
        s->ref.yaw_inertia = v->yaw_inertia;
        s->ref.a_front = s->a_front;
        s->ref.a_rear = s->a_rear;
        s->ref.c_front = v->tire_front.cornering_stiffness * w * v->front_weight_fraction;
        s->ref.c_rear = v->tire_rear.cornering_stiffness * w * (1.0 - v->front_weight_fraction);
        for (int i = 0; i < 4; i++)
            tvsim_tire_init(&s->tires[i], i < 2 ? &v->tire_front : &v->tire_rear);
        /* Manoeuvre amplitudes the scenario left to the linear model (§4.6). */
        tvsim__manoeuvre_def *m = &s->sc.manoeuvre;
        if (m->type == TVSIM__MANOEUVRE_STEP && m->amplitude == 0.0)
            m->amplitude = tvsim__steer_for_lateral(&s->ref, m->speed, m->lateral_acceleration);
        if (m->type == TVSIM__MANOEUVRE_SWD) {
            if (m->steer_03g == 0.0) /* FMVSS 126's slowly increasing steer, in closed form */
                m->steer_03g = tvsim__steer_for_lateral(&s->ref, m->speed, 0.3 * TVSIM__GRAVITY);
            m->amplitude = m->amplitude_scale * m->steer_03g;
        }
        if (m->type == TVSIM__MANOEUVRE_DLC) tvsim__dlc_layout(m->vehicle_width, &s->dlc);
        if (s->sc.body == TVSIM__BODY_TWO_TRACK) {
            s->relax_long = v->tire_front.relaxation_long > 0 || v->tire_rear.relaxation_long > 0;
            s->relax_lat = v->tire_front.relaxation_lat > 0 || v->tire_rear.relaxation_lat > 0;
            s->i_relax = s->i_body + 8;
            s->i_ctrl = s->i_relax + 4 * (s->relax_long + s->relax_lat);
            const tvsim__controller_def *c = &s->sc.controller;
            s->n_ctrl = (c->mode != TVSIM__CTRL_OFF || c->speed_control) ? TVSIM__CX_COUNT : 0;
            s->ecu_mode = s->n_ctrl && c->sample_rate > 0;
            memcpy(s->sig_ctrl, s->sc.ctrl_signals, sizeof s->sig_ctrl);
            s->i_work = s->i_ctrl + s->n_ctrl;
        } else {
            s->i_relax = s->i_body + 5;
            s->i_work = s->i_relax;
        }
    } else {
        s->i_relax = s->i_work = s->i_body;
    }
    s->n_state = s->i_work + 3; /* work, dissipated, battery energy */
    setup_channels(s);
    return tvsim__controller_setup(s, err);
}

/* Speeds consistent with the constraints and closest to the targets, weighted
 * towards the wheels and the case (a least-squares fit in the null space). */
static void consistent_speeds(const tvsim_session *s, const double *target, const double *weight,
                              double *omega)
{
    const tvsim__driveline_def *def = &s->sc.driveline;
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
    const tvsim__driveline_def *def = &s->sc.driveline;
    memset(y, 0, sizeof(double) * (size_t)s->n_state);
    double target[TVSIM__MAX_LINKS], weight[TVSIM__MAX_LINKS];
    double spin = 0.0;
    if (s->sc.mode == TVSIM__MODE_VEHICLE) {
        spin = s->sc.initial_speed / s->sc.vehicle.tire_rear.radius;
        if (s->sc.body == TVSIM__BODY_TWO_TRACK) {
            y[s->i_body + 0] = s->sc.initial_x;
            y[s->i_body + 3] = s->sc.initial_speed;
        }
    } else {
        spin = s->sc.initial_case_speed;
    }
    for (int k = 0; k < def->n_links; k++) {
        target[k] = 0.0;
        weight[k] = 1e-6;
    }
    for (int i = 0; i < 4; i++) {
        int w = def->wheel_link[i];
        if (w < 0) continue;
        const tvsim_tire_params *tp = i < 2 ? &s->sc.vehicle.tire_front : &s->sc.vehicle.tire_rear;
        target[w] = s->sc.mode == TVSIM__MODE_VEHICLE ? s->sc.initial_speed / tp->radius : spin;
        weight[w] = 1.0;
    }
    if (def->case_link >= 0) {
        target[def->case_link] = spin;
        weight[def->case_link] = 1.0;
    }
    consistent_speeds(s, target, weight, &y[s->i_omega]);
}

/* ------------------------------------------------------------------------- */

void tvsim__model_outputs(tvsim_session *s, double t, const double *y, double *out)
{
    tvsim__eval ev;
    double tc[TVSIM__MAX_FRICTION] = {0};
    double lambda[TVSIM__MAX_ACTIVE_ROWS] = {0};
    tvsim__model_eval(s, t, y, &ev, NULL);
    stuck_torques(s, &ev, tc, lambda);
    const tvsim__driveline_def *def = &s->sc.driveline;
    s->sample_saturated = ev.saturated;
    /* Stuck friction elements carry -lambda (§1). */
    for (int k = 0; k < s->dl.n_friction; k++)
        if (s->dl.state[k] == TVSIM__FRICTION_STICK)
            ev.element_torque[s->dl.friction_element[k]] = tc[k];
    /* Half-shaft torque T_hs = J w' - (torques from the road side) (§1b): the
     * road side is tyre + rolling resistance, rig loads and service brakes. */
    double road[4] = {0};
    int n_wheels = s->sc.mode == TVSIM__MODE_RIG ? 2 : s->sc.body == TVSIM__BODY_TWO_TRACK ? 4 : 0;
    for (int i = 0; i < n_wheels; i++)
        road[i] = s->sc.mode == TVSIM__MODE_VEHICLE ? ev.tau_road[i] : 0.0;
    for (int e = 0; e < def->n_elements; e++) {
        const tvsim__element_def *el = &def->elements[e];
        if (el->role != TVSIM__ROLE_LOAD && el->role != TVSIM__ROLE_SERVICE_BRAKE) continue;
        for (int i = 0; i < n_wheels; i++)
            if (def->wheel_link[i] == el->link_a)
                road[i] += el->kind == TVSIM__ELEM_FRICTION ? -el->c_a * ev.element_torque[e]
                                                            : ev.element_torque[e];
    }
    double ths[4] = {0};
    for (int i = 0; i < n_wheels; i++) {
        int w = def->wheel_link[i];
        ths[i] = s->dl.inertia[w] * ev.omega_dot[w] - road[i];
    }
    const double *b = &y[s->i_body];
    int two_track = s->sc.mode == TVSIM__MODE_VEHICLE && s->sc.body == TVSIM__BODY_TWO_TRACK;
    int single = s->sc.body == TVSIM__BODY_SINGLE_TRACK;
    double vx = 0, vy = 0, r = 0;
    if (two_track) {
        vx = b[3];
        vy = b[4];
        r = b[5];
    } else if (single) {
        vx = s->sc.initial_speed * cos(b[3]);
        vy = s->sc.initial_speed * sin(b[3]);
        r = b[4];
    }
    for (int c = 0; c < s->n_channels; c++) {
        const tvsim__channel *ch = &s->channels[c];
        int i = ch->index;
        double val = 0.0;
        switch (ch->source) {
        case TVSIM__CH_TIME:
            val = t;
            break;
        case TVSIM__CH_X:
            val = b[0];
            break;
        case TVSIM__CH_Y:
            val = b[1];
            break;
        case TVSIM__CH_PSI:
            val = b[2];
            break;
        case TVSIM__CH_VX:
            val = vx;
            break;
        case TVSIM__CH_VY:
            val = vy;
            break;
        case TVSIM__CH_YAW_RATE:
            val = r;
            break;
        case TVSIM__CH_YAW_RATE_REF:
            val = ev.yaw_rate_ref;
            break;
        case TVSIM__CH_BETA:
            val = single ? b[3] : atan2(vy, fmax(fabs(vx), 1e-9));
            break;
        case TVSIM__CH_AX:
            val = ev.ax;
            break;
        case TVSIM__CH_AY:
            val = ev.ay;
            break;
        case TVSIM__CH_STEER:
            val = 0.5 * (ev.steer[0] + ev.steer[1]);
            break;
        case TVSIM__CH_OMEGA_WHEEL:
            val = y[s->i_omega + def->wheel_link[i]];
            break;
        case TVSIM__CH_TORQUE_WHEEL:
            val = ths[i];
            break;
        case TVSIM__CH_FX:
            val = ev.fx[i];
            break;
        case TVSIM__CH_FY:
            val = ev.fy[i];
            break;
        case TVSIM__CH_FZ:
            val = ev.fz[i];
            break;
        case TVSIM__CH_KAPPA:
            val = ev.kappa[i];
            break;
        case TVSIM__CH_ALPHA:
            val = ev.alpha[i];
            break;
        case TVSIM__CH_SPLIT_FRONT:
        case TVSIM__CH_SPLIT_REAR: {
            /* Right wheel's share of the axle's drive torque, 0..1 (0.5 at zero). */
            int l = ch->source == TVSIM__CH_SPLIT_FRONT ? 0 : 2;
            double sum_abs = fabs(ths[l]) + fabs(ths[l + 1]);
            val = sum_abs > 1e-9 ? 0.5 + 0.5 * (ths[l + 1] - ths[l]) / sum_abs : 0.5;
            break;
        }
        case TVSIM__CH_YAW_MOMENT: {
            /* From the drive-torque difference (§5): (w/2 r)(dT_F cos d + dT_R), left +. */
            const tvsim__vehicle_def *v = &s->sc.vehicle;
            double d = 0.5 * (ev.steer[0] + ev.steer[1]);
            val = v->track_front / (2 * v->tire_front.radius) * (ths[1] - ths[0]) * cos(d) +
                  v->track_rear / (2 * v->tire_rear.radius) * (ths[3] - ths[2]);
            break;
        }
        case TVSIM__CH_LINK_OMEGA:
            val = y[s->i_omega + i];
            break;
        case TVSIM__CH_ELEMENT:
            val = ev.element_torque[i];
            break;
        case TVSIM__CH_ELEMENT_POWER: {
            const tvsim__element_def *el = &def->elements[i];
            double slip =
                el->c_a * y[s->i_omega + el->link_a] -
                (el->link_b != TVSIM__GROUND ? el->c_b * y[s->i_omega + el->link_b] : 0.0);
            val = ev.element_torque[i] * slip;
            break;
        }
        case TVSIM__CH_POWER_DRIVE:
            val = ev.p_work;
            break;
        case TVSIM__CH_POWER_LOSS:
            val = ev.p_dissipated;
            break;
        case TVSIM__CH_ENERGY:
            val = y[s->i_work];
            break;
        case TVSIM__CH_DISSIPATED:
            val = y[s->i_work + 1];
            break;
        case TVSIM__CH_MOTOR_LOSS:
            val = ev.p_motor_loss;
            break;
        case TVSIM__CH_MESH_LOSS:
            val = ev.p_mesh_loss;
            break;
        case TVSIM__CH_P_ROLLING:
            val = ev.p_rolling;
            break;
        case TVSIM__CH_P_AERO:
            val = ev.p_aero;
            break;
        case TVSIM__CH_P_CORNERING:
            val = ev.p_cornering;
            break;
        case TVSIM__CH_P_TIRE_LONG:
            val = ev.p_tire_long;
            break;
        case TVSIM__CH_BATTERY_POWER:
            val = ev.p_battery;
            break;
        case TVSIM__CH_BATTERY_ENERGY:
            val = y[s->i_work + 2];
            break;
        case TVSIM__CH_MESH:
            val = lambda[i];
            break;
        case TVSIM__CH_MZ_DEMAND:
            val = ev.yaw_moment_demand;
            break;
        case TVSIM__CH_SATURATED:
            val = ev.saturated;
            break;
        default:
            val = 0.0;
        }
        out[c] = val;
    }
}
