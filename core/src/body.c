/* The vehicle body: the planar two-track body with its tyres and wheel
 * loads (physics.md §1b, §5), and the linear single-track reference (§4.6). */
#include <math.h>

#include "fastmath.h"
#include "session.h"

/* Speeds below this are floored in slip denominators and relaxation rates, m/s. */
#define TVSIM__V_LOW 0.5

/* Wheel positions, the linear reference and the tyres' precomputed peaks. */
void tvsim__body_setup(tvsim_session *s)
{
    const tvsim__vehicle_def *v = &s->sc->vehicle;
    s->a_front = v->wheelbase * (1.0 - v->front_weight_fraction);
    s->a_rear = v->wheelbase * v->front_weight_fraction;
    double xs[4] = {s->a_front, s->a_front, -s->a_rear, -s->a_rear};
    double ys[4] = {v->track_front / 2, -v->track_front / 2, v->track_rear / 2, -v->track_rear / 2};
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
    tvsim_tire_init(&s->tires[0], &v->tire_front);
    tvsim_tire_init(&s->tires[1], &v->tire_rear);
}

/* Steer angles, wheel loads, tyre slips and forces, and their sums on the body. */
void tvsim__body_forces(const tvsim_session *s, double t, const double *y, tvsim__eval *ev)
{
    const tvsim__vehicle_def *v = &s->sc->vehicle;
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
        double radius = l / tvsim__tan(fabs(delta)), w = v->track_front;
        double inner = tvsim__atan(l / (radius - w / 2)), outer = tvsim__atan(l / (radius + w / 2));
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
    /* The steer's cosine and sine once per angle: both front wheels share it
     * unless Ackermann splits them; an unsteered wheel has cos 0 and sin 0 exactly. */
    double cds[4] = {1.0, 1.0, 1.0, 1.0}, sds[4] = {0.0, 0.0, 0.0, 0.0};
    for (int i = 0; i < 4; i++) {
        if (ev->steer[i] == 0.0) continue;
        if (i > 0 && ev->steer[i] == ev->steer[i - 1]) {
            cds[i] = cds[i - 1];
            sds[i] = sds[i - 1];
        } else {
            tvsim__sincos(ev->steer[i], &sds[i], &cds[i]);
        }
    }
    /* Three passes over the wheels, so that the four wheels' slips, then their
     * tyre forces, are independent work side by side (their transcendental
     * functions overlap in the processor) rather than one long chain. */
    double omega[4], sr[4], kr[4];
    for (int i = 0; i < 4; i++) {
        const tvsim_tire_params *tp = i < 2 ? &v->tire_front : &v->tire_rear;
        omega[i] = y[s->i_omega + s->sc->driveline.wheel_link[i]];
        double cx = vx - r * s->wheel_y[i], cy = vy + r * s->wheel_x[i];
        double cd = cds[i], sd = sds[i];
        double vxw = cd * cx + sd * cy, vyw = -sd * cx + cd * cy;
        double den = fmax(fabs(vxw), TVSIM__V_LOW);
        double kappa = (omega[i] * tp->radius - vxw) / den; /* §1b */
        double slip_lat = -vyw / den;                       /* tan(alpha) */
        ev->fz[i] = fz[i] > 0.0 ? fz[i] : 0.0;
        ev->kappa[i] = kappa;
        ev->alpha[i] = -tvsim__atan(vyw / den);
        ev->vxw[i] = vxw;
        ev->vyw[i] = vyw;
        ev->mu[i] = s->sc->road_mu[i] * mu_all;
        /* Relaxed slips where this tyre has a relaxation length, else the slips now. */
        kr[i] = s->relax_long && tp->relaxation_long > 0 ? y[s->i_relax + i] : kappa;
        /* The relaxed angle's tangent; else the slip itself, not tan(atan()). */
        sr[i] = s->relax_lat && tp->relaxation_lat > 0
                    ? tvsim__tan(y[s->i_relax + 4 * s->relax_long + i])
                    : slip_lat;
    }
    /* Forces and rolling moments of the four wheels in one call (internal.h). */
    tvsim_wheel_force f[4];
    const tvsim_tire *tires[4] = {&s->tires[0], &s->tires[0], &s->tires[1], &s->tires[1]};
    tvsim__tire_wheels4(tires, kr, sr, ev->fz, ev->mu, omega, ev->vxw, f);
    for (int i = 0; i < 4; i++) {
        const tvsim_tire_params *tp = i < 2 ? &v->tire_front : &v->tire_rear;
        double cd = cds[i], sd = sds[i], vxw = ev->vxw[i], vyw = ev->vyw[i];
        ev->fx[i] = f[i].fx;
        ev->fy[i] = f[i].fy;
        double fbx = cd * f[i].fx - sd * f[i].fy, fby = sd * f[i].fx + cd * f[i].fy;
        sum_fx += fbx;
        sum_fy += fby;
        sum_mz += s->wheel_x[i] * fby - s->wheel_y[i] * fbx; /* §1b: lever w/2 */
        /* Slip power: what the tyre forces take from the wheel and body. */
        ev->p_tire_long += f[i].fx * (omega[i] * tp->radius - vxw);
        ev->p_cornering += -f[i].fy * vyw; /* §4.5 P_sy from the actual forces and slips */
        ev->p_dissipated += f[i].fx * (omega[i] * tp->radius - vxw) - f[i].fy * vyw;
        double mrr = f[i].rolling_moment;
        ev->p_rolling += mrr * omega[i];
        ev->p_dissipated += mrr * omega[i];
        ev->tau_road[i] = -f[i].fx * tp->radius - mrr;
    }
    ev->ax = sum_fx / m;
    ev->ay = sum_fy / m;
    ev->mz = sum_mz;
}

/* The body's state derivatives from its forces (§1b), the filtered
 * accelerations for the load transfer, and the tyres' slip relaxation. */
void tvsim__body_derivatives(const tvsim_session *s, const double *y, const tvsim__eval *ev,
                             double *ydot)
{
    const double *b = &y[s->i_body];
    double vx = b[3], vy = b[4], r = b[5];
    double *d = &ydot[s->i_body];
    double cpsi, spsi;
    tvsim__sincos(b[2], &spsi, &cpsi);
    d[0] = vx * cpsi - vy * spsi;
    d[1] = vx * spsi + vy * cpsi;
    d[2] = r;
    d[3] = ev->ax + r * vy; /* m (v_x' - r v_y) = sum F_x (§1b) */
    d[4] = ev->ay - r * vx;
    d[5] = ev->mz / s->sc->vehicle.yaw_inertia;
    d[6] = (ev->ax - b[6]) / s->sc->vehicle.load_transfer_tau;
    d[7] = (ev->ay - b[7]) / s->sc->vehicle.load_transfer_tau;
    /* First-order relaxation of slip: sigma x' = |v| (x_ss - x). */
    for (int i = 0; i < 4; i++) {
        const tvsim_tire_params *tp =
            i < 2 ? &s->sc->vehicle.tire_front : &s->sc->vehicle.tire_rear;
        double rate_v = fmax(fabs(ev->vxw[i]), TVSIM__V_LOW);
        if (s->relax_long)
            ydot[s->i_relax + i] = tp->relaxation_long > 0 ? rate_v / tp->relaxation_long *
                                                                 (ev->kappa[i] - y[s->i_relax + i])
                                                           : 0.0;
        if (s->relax_lat) {
            int j = s->i_relax + 4 * s->relax_long + i;
            ydot[j] =
                tp->relaxation_lat > 0 ? rate_v / tp->relaxation_lat * (ev->alpha[i] - y[j]) : 0.0;
        }
    }
}

/* The whole right-hand side of the linear single-track model from the
 * steer and a direct yaw moment input; V is held constant. */
void tvsim__single_track_eval(const tvsim_session *s, double t, const double *y, tvsim__eval *ev,
                              double *ydot)
{
    /* Linear single-track reference (§4.6): states X, Y, psi, beta, gamma. */
    const double *b = &y[s->i_body];
    double v = s->sc->initial_speed, beta = b[3], gamma = b[4];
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
}
