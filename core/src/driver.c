/* Driver models for the standard manoeuvres (docs/kpi.md): ISO 7401 step
 * steer, FMVSS 126 sine with dwell, ISO 3888-2 double lane change with a
 * path-following (pure pursuit) driver, ISO 4138 steady-state circular, and
 * split-mu straight-line acceleration. The driver writes the steer input and
 * the speed target, as a person at the wheel would. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "session.h"

/* Road-wheel steer for a steady lateral acceleration ay at speed v on the
 * linear single-track model: delta = (l / v^2 + K l) ay (physics.md §4.6). */
double tvsim__steer_for_lateral(const tvsim_single_track *st, double v, double ay)
{
    double l = st->a_front + st->a_rear;
    return (l / (v * v) + tvsim_single_track_understeer_gradient(st)) * ay;
}

/* ISO 3888-2 lane geometry from the vehicle width W (our reading of the
 * standard's figure 1; docs/kpi.md): section lengths 12, 13.5, 11, 12.5, 12 m;
 * lane widths 1.1 W + 0.25, W + 1, 1.3 W + 0.25 (at least 3 m); the side lane
 * 1 m to the left of the entry lane; entry and exit lanes share their right edge. */
void tvsim__dlc_layout(double width, tvsim__dlc *d)
{
    double w1 = 1.1 * width + 0.25, w3 = width + 1.0, w5 = fmax(1.3 * width + 0.25, 3.0);
    double x[6] = {0.0, 12.0, 25.5, 36.5, 49.0, 61.0};
    memcpy(d->x, x, sizeof x);
    d->width[0] = w1;
    d->width[1] = w3;
    d->width[2] = w5;
    d->centre[0] = 0.0;
    d->centre[1] = w1 / 2 + 1.0 + w3 / 2;
    d->centre[2] = -w1 / 2 + w5 / 2;
}

/* The lane-centre path the driver follows: straight lanes joined by cosine
 * transitions over sections 2 and 4. */
double tvsim__dlc_path(const tvsim__dlc *d, double x)
{
    if (x <= d->x[1]) return d->centre[0];
    if (x < d->x[2]) {
        double u = (x - d->x[1]) / (d->x[2] - d->x[1]);
        return d->centre[0] + (d->centre[1] - d->centre[0]) * 0.5 * (1 - cos(TVSIM__PI * u));
    }
    if (x <= d->x[3]) return d->centre[1];
    if (x < d->x[4]) {
        double u = (x - d->x[3]) / (d->x[4] - d->x[3]);
        return d->centre[1] + (d->centre[2] - d->centre[1]) * 0.5 * (1 - cos(TVSIM__PI * u));
    }
    return d->centre[2];
}

/* The point on the circle (radius R, centre (0, R): left-hand, starting along
 * +x) the driver aims at, ahead by the preview distance. */
static void circle_target(const tvsim__manoeuvre_def *m, double x, double y, double preview,
                          double *tx, double *ty)
{
    double ang = atan2(x, m->radius - y) + preview / m->radius;
    *tx = m->radius * sin(ang);
    *ty = m->radius - m->radius * cos(ang);
}

/* Stanley cross-track gain, 1/s. */
#define TVSIM__STANLEY_GAIN 2.0

/* The straight-line paths: lane centres (DLC) or the x axis (split mu). */
static double path_y(const tvsim__manoeuvre_def *m, const tvsim__dlc *dlc, double x)
{
    return m->type == TVSIM__MANOEUVRE_DLC ? tvsim__dlc_path(dlc, x) : 0.0;
}

/* Sine with dwell steer (FMVSS 126): A sin(2 pi f tau) to the second peak at
 * tau = 3/(4f), held for the dwell, then back to zero at tau = 1/f + dwell. */
static double swd_steer(const tvsim__manoeuvre_def *m, double t)
{
    double tau = t - m->start, f = m->frequency, a = m->amplitude * m->direction;
    if (tau <= 0) return 0.0;
    if (tau < 0.75 / f) return a * sin(2 * TVSIM__PI * f * tau);
    if (tau < 0.75 / f + m->dwell) return -a;
    if (tau < 1.0 / f + m->dwell) return a * sin(2 * TVSIM__PI * f * (tau - m->dwell));
    return 0.0;
}

/* Manoeuvre amplitudes the scenario left to the linear model (§4.6), and the
 * ISO 3888-2 gates, into the session's copy of the manoeuvre (s->driver.man:
 * sessions share their scenario, which nothing writes). */
void tvsim__driver_setup(tvsim_session *s)
{
    tvsim__manoeuvre_def *m = &s->driver.man;
    if (m->type == TVSIM__MANOEUVRE_STEP && m->amplitude == 0.0)
        m->amplitude = tvsim__steer_for_lateral(&s->ref, m->speed, m->lateral_acceleration);
    if (m->type == TVSIM__MANOEUVRE_SWD) {
        if (m->steer_03g == 0.0) /* FMVSS 126's slowly increasing steer, in closed form */
            m->steer_03g = tvsim__steer_for_lateral(&s->ref, m->speed, 0.3 * TVSIM__GRAVITY);
        m->amplitude = m->amplitude_scale * m->steer_03g;
    }
    if (m->type == TVSIM__MANOEUVRE_DLC) tvsim__dlc_layout(m->vehicle_width, &s->driver.dlc);
}

/* The driver's commands at (t, y): the steer, the throttle (split mu) and the
 * speed target, written as commands into the inputs. */
void tvsim__driver_eval(const tvsim_session *s, const tvsim__driver_state *d, tvsim__inputs *in,
                        double t, const double *y)
{
    const tvsim__manoeuvre_def *m = &s->driver.man;
    if (m->type == TVSIM__MANOEUVRE_NONE) return;
    const double *b = &y[s->i_body];
    int single = s->sc->body == TVSIM__BODY_SINGLE_TRACK;
    double x = b[0], yy = b[1], psi = b[2], vx = single ? s->sc->initial_speed : b[3];
    double steer = 0.0;
    switch (m->type) {
    case TVSIM__MANOEUVRE_STEP: {
        double u = (t - m->start) / m->rise_time;
        steer = m->amplitude * m->direction * (u <= 0 ? 0.0 : u >= 1 ? 1.0 : u);
        break;
    }
    case TVSIM__MANOEUVRE_SWD:
        steer = swd_steer(m, t);
        break;
    case TVSIM__MANOEUVRE_CIRCLE: {
        /* Pure pursuit on the circle: steer = atan(2 l sin(alpha) / L_d) towards
         * the point L_d ahead (preview time times speed, at least 3 m). */
        double ld = fmax(m->preview * fabs(vx), 3.0), tx, ty;
        circle_target(m, x, yy, ld, &tx, &ty);
        double alpha = atan2(ty - yy, tx - x) - psi;
        alpha = atan2(sin(alpha), cos(alpha));
        double dist = hypot(tx - x, ty - yy);
        steer = atan(2.0 * s->sc->vehicle.wheelbase * sin(alpha) / fmax(dist, 1.0));
        break;
    }
    case TVSIM__MANOEUVRE_DLC:
    case TVSIM__MANOEUVRE_SPLIT_MU: {
        /* A Stanley driver at the front axle (heading error plus atan of the
         * lateral error), with the path curvature a preview time ahead as
         * feed-forward: it tracks lanes without cutting corners. */
        double xf = x + s->a_front * cos(psi), yf = yy + s->a_front * sin(psi);
        double h = 0.5, v = fmax(fabs(vx), 1.0);
        double yp = path_y(m, &d->dlc, xf);
        double slope = (path_y(m, &d->dlc, xf + h) - path_y(m, &d->dlc, xf - h)) / (2 * h);
        double xp = xf + m->preview * v;
        double curv =
            (path_y(m, &d->dlc, xp + h) - 2 * path_y(m, &d->dlc, xp) + path_y(m, &d->dlc, xp - h)) /
            (h * h);
        double heading_err = atan(slope) - psi;
        heading_err = atan2(sin(heading_err), cos(heading_err));
        double lateral_err = (yp - yf) * cos(atan(slope));
        steer = heading_err + atan(TVSIM__STANLEY_GAIN * lateral_err / (v + 1.0)) +
                s->sc->vehicle.wheelbase * curv;
        break;
    }
    default:
        break;
    }
    in->auto_on[TVSIM__SIG_STEER] = 1;
    in->auto_value[TVSIM__SIG_STEER] = steer;
    if (m->type == TVSIM__MANOEUVRE_SPLIT_MU) { /* full throttle from the start */
        in->auto_on[TVSIM__SIG_THROTTLE] = 1;
        in->auto_value[TVSIM__SIG_THROTTLE] = t >= m->start ? 1.0 : 0.0;
    }
    /* The speed the driver holds (a ramp for ISO 4138), until the manoeuvre
     * says to release the pedal. */
    int target = s->sc->ctrl_signals[TVSIM__CTRL_SPEED_TARGET];
    if (target >= 0) {
        double v = m->speed;
        if (m->type == TVSIM__MANOEUVRE_CIRCLE && t > m->start)
            v = fmin(m->speed + m->speed_rate * (t - m->start), m->end_speed);
        in->auto_on[target] = 1;
        in->auto_value[target] = v;
    }
}

int tvsim__driver_reads_position(const tvsim_session *s)
{
    int type = s->driver.man.type; /* the path followers of tvsim__driver_eval */
    return type == TVSIM__MANOEUVRE_CIRCLE || type == TVSIM__MANOEUVRE_DLC ||
           type == TVSIM__MANOEUVRE_SPLIT_MU;
}

int tvsim__driver_holds_speed(const tvsim_session *s, double t, const double *y)
{
    const tvsim__manoeuvre_def *m = &s->driver.man;
    if (m->type == TVSIM__MANOEUVRE_NONE) return 1;
    if (m->type == TVSIM__MANOEUVRE_SWD) /* FMVSS 126: coast from the start of steer */
        return t < m->start;
    if (m->type == TVSIM__MANOEUVRE_DLC) /* ISO 3888-2: pedal released at the entry gate */
        return y && y[s->i_body] < 0.0;
    return m->type != TVSIM__MANOEUVRE_SPLIT_MU; /* split-mu: full throttle instead */
}

/* Phase boundaries of the manoeuvre, for events and integrator stops. */
int tvsim__driver_phases(const tvsim_session *s, double *times, const char **names, int max)
{
    const tvsim__manoeuvre_def *m = &s->driver.man;
    int n = 0;
#define PHASE(tt, nn)                                                                              \
    do {                                                                                           \
        if (n < max) {                                                                             \
            times[n] = (tt);                                                                       \
            names[n] = (nn);                                                                       \
            n++;                                                                                   \
        }                                                                                          \
    } while (0)
    switch (m->type) {
    case TVSIM__MANOEUVRE_STEP:
        PHASE(m->start, "steer ramp");
        PHASE(m->start + m->rise_time, "steer hold");
        break;
    case TVSIM__MANOEUVRE_SWD:
        PHASE(m->start, "sine: first half-wave (beginning of steer)");
        PHASE(m->start + 0.75 / m->frequency, "dwell");
        PHASE(m->start + 0.75 / m->frequency + m->dwell, "return to centre");
        PHASE(m->start + 1.0 / m->frequency + m->dwell, "completion of steer");
        break;
    case TVSIM__MANOEUVRE_CIRCLE:
        PHASE(m->start, "speed ramp");
        break;
    default:
        break;
    }
#undef PHASE
    return n;
}
