/* Controllers (physics.md §4.6, §5): AYC on low mu against the open
 * differential, sideslip (beta = 0) control within and beyond the actuator
 * limits, yaw-rate tracking on a step steer, the kinematic limit of a clutch,
 * the ECU mode's held commands, and the speed PI. */
#include "testutil.h"

/* Mean of a channel over [t0, t1]. */
static double mean(const tu_run *r, const char *name, double t0, double t1)
{
    int c = tu_channel(r, name);
    double s = 0;
    int n = 0;
    for (size_t i = 0; i < r->n; i++) {
        double t = r->data[i * r->width];
        if (t >= t0 && t <= t1) {
            s += r->data[i * r->width + (size_t)c];
            n++;
        }
    }
    return n ? s / n : NAN;
}

static double max_abs(const tu_run *r, const char *name, double t0, double t1)
{
    int c = tu_channel(r, name);
    double m = 0;
    for (size_t i = 0; i < r->n; i++) {
        double t = r->data[i * r->width];
        if (t >= t0 && t <= t1) m = fmax(m, fabs(r->data[i * r->width + (size_t)c]));
    }
    return m;
}

static void ayc_low_mu(void)
{
    /* [A] §5: the AYC car builds a larger yaw rate (less understeer) than the
     * conventional one on ice with snow, on the same steering input. */
    tu_run ayc = tu_run_file("scenarios/ankinovich_awd_ayc.json");
    tu_run open = tu_run_file("scenarios/ankinovich_awd_open.json");
    double r_ayc = mean(&ayc, "yaw_rate", 3, 10), r_open = mean(&open, "yaw_rate", 3, 10);
    CHECK(r_ayc > r_open, "AYC yaw rate %g > open %g", r_ayc, r_open);
    double lag_ayc = mean(&ayc, "yaw_rate_ref", 3, 10) - r_ayc;
    double lag_open = mean(&open, "yaw_rate_ref", 3, 10) - r_open;
    CHECK(fabs(lag_ayc) < fabs(lag_open), "AYC is nearer its reference (%g vs %g rad/s)", lag_ayc,
          lag_open);
    /* Understeer: the steer per unit path curvature (delta / (r / V)) is smaller. */
    double us_ayc = 0.12 / (r_ayc / mean(&ayc, "vx", 3, 10));
    double us_open = 0.12 / (r_open / mean(&open, "vx", 3, 10));
    CHECK(us_ayc < us_open, "AYC needs less steer per curvature (%g < %g m)", us_ayc, us_open);
    CHECK(max_abs(&ayc, "clutch_rear_1", 2, 10) > 1.0, "the AYC clutch worked");
    tu_free(&ayc);
    tu_free(&open);
}

/* Driving straight with the yaw controller on, every clutch and brake stays
 * open: the yaw moment demand is round-off (1e-10 N*m), inside the allocator's
 * dead band, so no stick/slip root fires on noise and nothing saturates
 * (physics.md §5, "dead band"). Then a steer engages the actuator. */
static void dead_band(void)
{
    static const struct {
        const char *mechanism, *params;
    } cases[] = {{"ayc", ""},
                 {"magna", ""},
                 {"zf", ""},
                 {"elsd", ""},
                 {"ntu", ",\"params\":{\"brake_model\":\"friction\"}"}};
    const char *fmt = "{\"vehicle\":\"awd_1700\",\"duration\":3,\"road\":{\"mu\":0.35},"
                      "\"driveline\":{\"mechanism\":\"%s\",\"axle\":\"rear\"%s},"
                      "\"driver\":{\"initial_speed\":6.944,\"steer\":[[0,0],[%g,0],[%g,0.1]]},"
                      "\"controller\":{\"mode\":\"yaw_rate\",\"speed\":{\"target\":"
                      "[[0,6.944],[10,9.722]],\"kp\":300,\"ki\":100}}}";
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        const char *m = cases[i].mechanism;
        tu_run r = tu_run_jsonf(fmt, m, cases[i].params, 10.0, 11.0); /* no steer within 3 s */
        tvsim_solver_stats st;
        tvsim_session_stats(r.session, &st);
        CHECK(st.mode_switches == 0, "%s straight: no clutch or brake engaged (%ld switches)", m,
              st.mode_switches);
        CHECK(max_abs(&r, "tvd_saturated", 0, 3) == 0.0, "%s straight: never saturated", m);
        CHECK(max_abs(&r, "yaw_moment_demand", 0, 3) < 1e-6, "%s straight: demand %g N*m", m,
              max_abs(&r, "yaw_moment_demand", 0, 3));
        tvsim_event ev[TVSIM_EVENT_BUFFER];
        size_t n = tvsim_session_read_events(r.session, ev, TVSIM_EVENT_BUFFER);
        CHECK(n == 0, "%s straight: no events (%zu, first %s)", m, n, n ? ev[0].text : "");
        tu_free(&r);
        r = tu_run_jsonf(fmt, m, cases[i].params, 1.0, 1.5);
        tvsim_session_stats(r.session, &st);
        CHECK(st.mode_switches >= 1, "%s steered: a clutch or brake engages", m);
        tu_free(&r);
    }
}

/* The sideslip controller of hirano_r60_40kmh_beta0 runs into the control
 * motor's 40 N*m limit while beta is still settling: its demand slides along
 * the limit. Saturation is a held state switched at its root (with a 0.1 %
 * band), so the integrator's anti-windup switch is an event and the flag is
 * the same at every sample whatever the solver's tolerance; stepped over
 * blindly it differed at 25 of 601 samples between rtol 1e-5, 1e-6 and 1e-7. */
static void saturation_event(void)
{
    const char *fmt = "{\"vehicle\":\"toyota_new_ev\",\"duration\":4,\"output\":{\"rate\":20},"
                      "\"driveline\":{\"mechanism\":\"superposition\",\"axle\":\"rear\"},"
                      "\"driver\":{\"manoeuvre\":{\"type\":\"steady_state_circular\","
                      "\"radius\":60,\"speed\":11.111,\"end_speed\":11.111,\"speed_rate\":0,"
                      "\"start\":1}},\"controller\":{\"mode\":\"sideslip\"},"
                      "\"solver\":{\"rtol\":%g,\"atol\":%g}}";
    tu_run ref = tu_run_jsonf(fmt, 1e-5, 1e-6);
    int c = tu_channel(&ref, "tvd_saturated"), switches = 0;
    for (size_t i = 1; i < ref.n; i++)
        switches +=
            ref.data[i * ref.width + (size_t)c] != ref.data[(i - 1) * ref.width + (size_t)c];
    CHECK(switches >= 2 && tu_last(&ref, "tvd_saturated") == 1.0,
          "it saturates, recovers and saturates for good (%d switches)", switches);
    for (double rtol = 1e-6; rtol > 1e-8; rtol /= 10) {
        tu_run r = tu_run_jsonf(fmt, rtol, rtol / 10);
        int differ = r.n != ref.n;
        for (size_t i = 0; i < r.n && !differ; i++)
            differ = r.data[i * r.width + (size_t)c] != ref.data[i * ref.width + (size_t)c];
        CHECK(!differ, "rtol %g: the saturation flag is the same at every sample as at 1e-5", rtol);
        tu_free(&r);
    }
    /* A reset session, saturated at its end, runs again exactly as a new one. */
    tu_run again = {.session = ref.session};
    CHECK(tvsim_session_reset(ref.session) == TVSIM_OK, "reset");
    tu_run_session(&again, 4.0);
    CHECK(again.n == ref.n && !memcmp(again.data, ref.data, sizeof(double) * ref.n * ref.width),
          "after a reset the same samples, bit for bit");
    free(again.data);
    tu_free(&ref);
}

static const char *beta_zero =
    "{\"vehicle\":\"toyota_new_ev\",\"duration\":12,\"output\":{\"rate\":20},"
    "\"driveline\":{\"mechanism\":\"superposition\",\"axle\":\"rear\"%s},"
    "\"driver\":{\"initial_speed\":16.667,\"steer\":[[0,0],[1,0],[3,0.0193]]},"
    "\"controller\":{\"mode\":\"sideslip\",\"speed\":{\"target\":16.667}}}";

static void sideslip_control(void)
{
    /* [H] §4.7 (iii)/(iv) at 60 km/h, R about 135 m: within the 40 N*m limit
     * beta goes to zero, with an outward (negative) yaw moment (§4.7 Doubt). */
    tu_run ok = tu_run_jsonf(beta_zero, "");
    CHECK(fabs(tu_last(&ok, "beta")) < 1e-4, "beta = 0 control: steady beta %g rad",
          tu_last(&ok, "beta"));
    CHECK(tu_last(&ok, "yaw_moment_demand") < 0, "it needs an outward yaw moment (%g N*m)",
          tu_last(&ok, "yaw_moment_demand"));
    CHECK(fabs(tu_last(&ok, "motor_control")) < 40.0, "control motor within 40 N*m (%g)",
          tu_last(&ok, "motor_control"));
    CHECK(max_abs(&ok, "tvd_saturated", 4, 12) == 0.0, "no saturation within the limits");
    /* A 5 N*m control motor cannot: it saturates and says so; beta stays. */
    tu_run sat = tu_run_jsonf(beta_zero, ",\"params\":{\"control_max_torque\":5}");
    CHECK(tu_last(&sat, "tvd_saturated") == 1.0, "saturation reported in the channel");
    CHECK_NEAR(fabs(tu_last(&sat, "motor_control")), 5.0, 1e-6, "the motor at its limit");
    CHECK(fabs(tu_last(&sat, "beta")) > 1e-3, "beta left over when saturated (%g)",
          tu_last(&sat, "beta"));
    tvsim_event ev[TVSIM_EVENT_BUFFER];
    size_t n = tvsim_session_read_events(sat.session, ev, TVSIM_EVENT_BUFFER);
    int seen = 0;
    for (size_t i = 0; i < n; i++)
        seen |= ev[i].kind == TVSIM_EVENT_SATURATION && strstr(ev[i].text, "saturated");
    CHECK(seen, "a saturation event was raised");
    tu_free(&ok);
    tu_free(&sat);
}

static void yaw_rate_tracking(void)
{
    /* Step steer at 60 km/h with gain 1.2: within 1 % of the reference 1 s after
     * the step, and the yaw rate is 1.2 x the passive one. */
    const char *fmt =
        "{\"vehicle\":\"toyota_new_ev\",\"duration\":6,"
        "\"driveline\":{\"mechanism\":\"superposition\",\"axle\":\"rear\"},"
        "\"driver\":{\"initial_speed\":16.667,\"steer\":[[0,0],[1,0],[1.1,0.03]]},"
        "\"controller\":{\"mode\":\"%s\",\"yaw_gain\":1.2,\"speed\":{\"target\":16.667}}}";
    tu_run on = tu_run_jsonf(fmt, "yaw_rate");
    tu_run off = tu_run_jsonf(fmt, "off");
    int within = 1;
    for (size_t i = 0; i < on.n; i++) {
        double t = on.data[i * on.width];
        double r = tu_at(&on, "yaw_rate", t), ref = tu_at(&on, "yaw_rate_ref", t);
        if (t >= 2.1 && fabs(r - ref) > 0.01 * fabs(ref)) within = 0;
    }
    CHECK(within, "yaw rate within 1 %% of its reference from 1 s after the step");
    CHECK_REL(tu_last(&on, "yaw_rate"), 1.2 * tu_last(&off, "yaw_rate"), 0.03,
              "gain 1.2 gives 1.2 x the passive yaw rate (neutral car)");
    tu_free(&on);
    tu_free(&off);
}

static void kinematic_limit(void)
{
    /* AYC with only 2 % overdrive in a tight turn: the outer right wheel runs
     * 5 % faster than the case, so CL1 slips the wrong way and cannot move
     * torque right: the allocator leaves it open and reports saturation. */
    tu_run r = tu_run_json("{\"vehicle\":\"awd_1700\",\"duration\":5,"
                           "\"driveline\":{\"mechanism\":\"ayc\",\"axle\":\"rear\","
                           "\"params\":{\"u1\":1.02,\"u2\":1.02}},"
                           "\"driver\":{\"initial_speed\":5,\"steer\":[[0,0],[0.5,0],[1,0.2]]},"
                           "\"controller\":{\"mode\":\"yaw_rate\",\"yaw_gain\":1.5,"
                           "\"speed\":{\"target\":5}}}");
    CHECK(tu_last(&r, "omega_rr") > tu_last(&r, "link.aux_1.omega"), "CL1 slip is negative");
    CHECK(max_abs(&r, "clutch_1", 1.5, 5) == 0.0, "CL1 transfers nothing (max %g N*m)",
          max_abs(&r, "clutch_1", 1.5, 5));
    CHECK(max_abs(&r, "clutch_2", 1.5, 5) == 0.0, "CL2 would send torque the wrong way: open");
    CHECK(tu_last(&r, "tvd_saturated") == 1.0, "saturation reported");
    CHECK(tu_last(&r, "yaw_moment_demand") > 0, "a left-turning moment was wanted");
    tvsim_solver_stats st;
    tvsim_session_stats(r.session, &st);
    CHECK(st.mode_switches < 10, "no stick/slip chatter at the limit (%ld switches)",
          st.mode_switches);
    tu_free(&r);
}

static void ecu_mode(void)
{
    /* Commands held between 50 Hz ECU ticks; the result stays close to the
     * continuous controller's. */
    const char *fmt = "{\"vehicle\":\"toyota_new_ev\",\"duration\":4,\"output\":{\"rate\":1000},"
                      "\"driveline\":{\"mechanism\":\"superposition\",\"axle\":\"rear\"},"
                      "\"driver\":{\"initial_speed\":16.667,\"steer\":[[0,0],[1,0],[1.1,0.03]]},"
                      "\"controller\":{\"mode\":\"yaw_rate\",\"yaw_gain\":1.2,\"sample_rate\":%g}}";
    tu_run ecu = tu_run_jsonf(fmt, 50.0);
    tu_run cont = tu_run_jsonf(fmt, 0.0);
    int c = tu_channel(&ecu, "motor_control"), held = 1, changes = 0;
    for (size_t i = 1; i < ecu.n; i++) {
        double t = ecu.data[i * ecu.width];
        double now = ecu.data[i * ecu.width + (size_t)c],
               before = ecu.data[(i - 1) * ecu.width + (size_t)c];
        double phase = fmod(t * 50.0 + 1e-9, 1.0);
        if (now != before) {
            changes++;
            if (phase > 1e-6) held = 0; /* changed between ticks */
        }
    }
    CHECK(held, "the ECU command changes only at its 20 ms ticks");
    CHECK(changes > 10, "and it does change (%d times)", changes);
    CHECK_REL(tu_last(&ecu, "yaw_rate"), tu_last(&cont, "yaw_rate"), 0.02,
              "ECU close to continuous");
    tu_free(&ecu);
    tu_free(&cont);
}

static void speed_pi(void)
{
    tu_run r = tu_run_json("{\"vehicle\":\"generic_sedan\",\"duration\":20,"
                           "\"driver\":{\"initial_speed\":15},"
                           "\"controller\":{\"speed\":{\"target\":[[0,15],[2,15],[6,25]],"
                           "\"kp\":400,\"ki\":100}}}");
    CHECK_NEAR(tu_last(&r, "vx"), 25.0, 0.1, "speed PI reaches its target");
    CHECK_NEAR(tu_at(&r, "vx", 1.0), 15.0, 0.1, "and holds the first one");
    tu_free(&r);
}

static void in_wheel_yaw(void)
{
    /* In-wheel motors: the yaw controller's torque difference goes straight to
     * the motors (physics.md §5), right wheels more in a left turn with gain 1.3. */
    tu_run r = tu_run_json("{\"vehicle\":\"generic_sedan\",\"duration\":5,"
                           "\"driveline\":{\"mechanism\":\"in_wheel\"},"
                           "\"driver\":{\"initial_speed\":20,\"steer\":[[0,0],[1,0],[1.2,0.02]]},"
                           "\"controller\":{\"mode\":\"yaw_rate\",\"yaw_gain\":1.3,"
                           "\"speed\":{\"target\":20}}}");
    CHECK(tu_last(&r, "torque_rr") > tu_last(&r, "torque_rl") + 10, "rear right > rear left");
    CHECK(tu_last(&r, "torque_fr") > tu_last(&r, "torque_fl") + 10, "front right > front left");
    CHECK_REL(tu_last(&r, "yaw_rate"), tu_last(&r, "yaw_rate_ref"), 0.01, "tracks its reference");
    tu_free(&r);
}

static void live_inputs(void)
{
    /* The controller's gains and switch are inputs, with units and ranges. */
    tvsim_scenario *sc;
    tvsim_error err;
    const char *json =
        "{\"vehicle\":\"toyota_new_ev\",\"driveline\":{\"mechanism\":\"superposition\"},"
        "\"controller\":{\"mode\":\"yaw_rate\",\"kp\":5000}}";
    CHECK(tvsim_scenario_parse(json, strlen(json), &sc, &err) == TVSIM_OK, "%s", err.message);
    tvsim_session *s;
    tvsim_session_create(sc, &s, &err);
    int found = 0;
    for (size_t i = 0; i < tvsim_session_input_count(s); i++) {
        const char *unit;
        double lo, hi, v;
        tvsim_session_input_info(s, i, &unit, &lo, &hi, &v);
        if (strcmp(tvsim_session_input_name(s, i), "yaw_kp") == 0) {
            found = 1;
            CHECK(strcmp(unit, "N*m/(rad/s)") == 0, "yaw_kp unit %s", unit);
            CHECK(v == 5000 && lo == 0 && hi > 1e6, "yaw_kp value %g range %g..%g", v, lo, hi);
        }
    }
    CHECK(found, "yaw_kp is an input");
    CHECK(tvsim_session_set_input(s, "controller_enable", 0) == TVSIM_OK,
          "switch the controller off");
    CHECK(tvsim_session_set_input(s, "controller_enable", 2) == TVSIM_ERANGE,
          "out of range refused");
    CHECK(tvsim_session_set_input(s, "control_motor", 1e9) == TVSIM_ERANGE, "actuator range");
    CHECK(tvsim_session_input_info(s, 999, NULL, NULL, NULL, NULL) == TVSIM_EINVAL, "bad index");
    tvsim_session_free(s);
    tvsim_scenario_free(sc);
}

int main(void)
{
    live_inputs();
    ayc_low_mu();
    dead_band();
    saturation_event();
    sideslip_control();
    yaw_rate_tracking();
    kinematic_limit();
    ecu_mode();
    speed_pi();
    in_wheel_yaw();
    return tu_finish();
}
