/* Linear single-track model (physics.md §4.6): its steady state against the
 * closed form, and the two-track model with linear tyres at small steer
 * against it (within 1 %). */
#include "testutil.h"
#include "tvsim/physics.h"

/* Closed forms written out here, independently of the library. */
static void closed_form(double m, double l, double af, double ar, double cf, double cr, double v,
                        double delta, double *gamma, double *beta)
{
    double k = -m * (af * cf - ar * cr) / (l * l * cf * cr); /* stability factor */
    *gamma = v * delta / (l * (1 + k * v * v));
    *beta = (ar - m * af * v * v / (l * cr)) * delta / (l * (1 + k * v * v));
}

static void single_track_steady_state(void)
{
    /* generic_sedan: m 1500, l 2.7, d_f 0.57, CP 15 / 17 per rad (understeer). */
    double m = 1500, l = 2.7, df = 0.57, g = 9.80665, v = 25.0, delta = 0.02;
    double af = l * (1 - df), ar = l * df, cf = 15.0 * m * g * df, cr = 17.0 * m * g * (1 - df);
    double gamma, beta;
    closed_form(m, l, af, ar, cf, cr, v, delta, &gamma, &beta);
    tu_run r =
        tu_run_json("{\"model\":\"single_track\",\"vehicle\":\"generic_sedan\",\"duration\":8,"
                    "\"solver\":{\"rtol\":1e-9,\"atol\":1e-10},"
                    "\"driver\":{\"initial_speed\":25,\"steer\":[[0,0],[0.5,0],[0.6,0.02]]}}");
    CHECK_REL(tu_last(&r, "yaw_rate"), gamma, 1e-6, "single-track steady yaw rate = closed form");
    CHECK_REL(tu_last(&r, "beta"), beta, 1e-5, "single-track steady sideslip = closed form");
    CHECK_REL(tu_last(&r, "yaw_rate_ref"), gamma, 1e-9, "yaw_rate_ref is the steady state");
    tvsim_single_track st = {m, 2500, af, ar, cf, cr};
    double g2, b2;
    tvsim_single_track_steady_state(&st, v, delta, &g2, &b2);
    CHECK_REL(g2, gamma, 1e-12, "library steady yaw rate");
    CHECK_REL(b2, beta, 1e-12, "library steady sideslip");
    CHECK(tvsim_single_track_understeer_gradient(&st) > 0, "front-weak sedan understeers");
    /* Toyota New EV: one normalised CP on both axles -> exactly neutral (§4.6). */
    double me = 750, le = 2.6, dfe = 0.48;
    tvsim_single_track ev = {
        me, 869, le * (1 - dfe), le * dfe, 16.1 * me * g * dfe, 16.1 * me * g * (1 - dfe)};
    CHECK_NEAR(tvsim_single_track_understeer_gradient(&ev), 0.0, 1e-15, "New EV is neutral steer");
    /* beta_ss = 0 at 50.5 km/h for the New EV (§4.6). */
    double gg, bb;
    tvsim_single_track_steady_state(&ev, 50.5 / 3.6, 0.02, &gg, &bb);
    CHECK_NEAR(bb, 0.0, 2e-5, "New EV sideslip vanishes at 50.5 km/h");
    /* A yaw moment N turns the car left (positive). */
    double db, dg;
    tvsim_single_track_derivatives(&ev, 15.0, 0.0, 0.0, 0.0, 0.0, 100.0, &db, &dg);
    CHECK(dg > 0, "positive yaw moment -> positive yaw acceleration");
    tu_free(&r);
}

static void two_track_matches(void)
{
    /* Linear tyres, no aero or rolling resistance, small steer: the two-track
     * steady yaw rate and sideslip match the single-track at the same speed. */
    tu_run r =
        tu_run_json("{\"vehicle\":{\"preset\":\"generic_sedan\",\"drag_area\":0,"
                    "\"tire\":{\"model\":\"linear\",\"rolling_resistance\":0}},"
                    "\"duration\":8,\"driveline\":{\"mechanism\":\"open\"},"
                    "\"driver\":{\"initial_speed\":25,\"steer\":[[0,0],[0.5,0],[0.6,0.005]]}}");
    double m = 1500, l = 2.7, df = 0.57, g = 9.80665, delta = 0.005;
    double af = l * (1 - df), ar = l * df, cf = 15.0 * m * g * df, cr = 17.0 * m * g * (1 - df);
    double v = tu_last(&r, "vx"), gamma, beta;
    closed_form(m, l, af, ar, cf, cr, v, delta, &gamma, &beta);
    CHECK_REL(tu_last(&r, "yaw_rate"), gamma, 0.01,
              "two-track yaw rate within 1 % of single-track");
    CHECK_REL(tu_last(&r, "beta"), beta, 0.01, "two-track sideslip within 1 % of single-track");
    CHECK(fabs(v - 25.0) < 0.5, "speed nearly held (%g m/s)", v);
    tu_free(&r);
}

int main(void)
{
    single_track_steady_state();
    two_track_matches();
    return tu_finish();
}
