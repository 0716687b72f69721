/* Manoeuvres and KPIs (docs/kpi.md): each input profile as its standard
 * defines it (step timing, the sine-with-dwell timing and amplitude scaling,
 * the ISO 3888-2 gate geometry), the path-following drivers, and the KPIs on
 * the linear single-track model against their closed forms. */
#include <cjson/cJSON.h>

#include "internal.h"
#include "testutil.h"

static double kpi(tu_run *r, const char *name)
{
    tvsim_kpi *k = tvsim_kpi_create(r->session);
    tvsim_kpi_add(k, r->data, r->n);
    char *text = tvsim_kpi_json(k, r->session);
    cJSON *o = cJSON_Parse(text);
    const cJSON *v = cJSON_GetObjectItem(o, name);
    double x = NAN;
    if (cJSON_IsBool(v))
        x = cJSON_IsTrue(v);
    else if (v)
        x = cJSON_GetNumberValue(cJSON_GetObjectItem(v, "value"));
    cJSON_Delete(o);
    free(text);
    tvsim_kpi_free(k);
    return x;
}

/* Linear single-track closed forms for the generic sedan (m 1500, l 2.7, d_f 0.57,
 * normalised CP 15 front, 17 rear). */
static const double m_ = 1500, l_ = 2.7, df_ = 0.57, g_ = 9.80665;
static double stability_factor(void)
{
    double af = l_ * (1 - df_), ar = l_ * df_;
    double cf = 15.0 * m_ * g_ * df_, cr = 17.0 * m_ * g_ * (1 - df_);
    return -m_ * (af * cf - ar * cr) / (l_ * l_ * cf * cr);
}

static void step_steer(void)
{
    double v = 22.222, ay = 4.0, k = stability_factor();
    double amplitude = (l_ / (v * v) + k * l_) * ay; /* delta for a_y on the linear model */
    tu_run r =
        tu_run_json("{\"model\":\"single_track\",\"vehicle\":\"generic_sedan\",\"duration\":6,"
                    "\"output\":{\"rate\":1000},\"solver\":{\"rtol\":1e-9,\"atol\":1e-10},"
                    "\"driver\":{\"manoeuvre\":{\"type\":\"step_steer\",\"speed\":22.222,"
                    "\"lateral_acceleration\":4,\"start\":1,\"rise_time\":0.1}}}");
    CHECK_NEAR(tu_at(&r, "steer", 0.999), 0.0, 1e-12, "no steer before the step");
    CHECK_REL(tu_at(&r, "steer", 1.05), 0.5 * amplitude, 1e-9, "half-way through the 0.1 s ramp");
    CHECK_REL(tu_at(&r, "steer", 1.2), amplitude, 1e-9,
              "the amplitude gives a_y = 4 on the linear model");
    /* KPIs against the closed forms: gain V / (l (1 + K V^2)), steady a_y. */
    CHECK_REL(kpi(&r, "yaw_rate_gain"), v / (l_ * (1 + k * v * v)), 1e-5, "ISO 7401 yaw-rate gain");
    CHECK_REL(kpi(&r, "lateral_acceleration_steady"), ay, 1e-4, "steady lateral acceleration");
    double peak_rt = kpi(&r, "yaw_rate_peak_response_time"), rt = kpi(&r, "yaw_rate_response_time");
    CHECK(rt > 0 && rt < 1.0 && peak_rt >= rt, "response times ordered (%g <= %g s)", rt, peak_rt);
    CHECK(kpi(&r, "yaw_rate_overshoot") >= 0, "overshoot is reported");
    tu_free(&r);
}

static void sine_with_dwell(void)
{
    double v = 80 / 3.6, k = stability_factor(), f = 0.7;
    double d03 = (l_ / (v * v) + k * l_) * 0.3 * g_, a = 5.0 * d03;
    tu_run r =
        tu_run_json("{\"model\":\"single_track\",\"vehicle\":\"generic_sedan\",\"duration\":5,"
                    "\"output\":{\"rate\":1000},"
                    "\"driver\":{\"manoeuvre\":{\"type\":\"sine_with_dwell\",\"start\":1}}}");
    /* FMVSS 126 S6.5: 0.7 Hz sine; first peak at 1/(4f), dwell of 500 ms at the
     * second peak 3/(4f), completion at 1/f + 0.5 s. */
    CHECK_REL(tu_at(&r, "steer", 1 + 0.25 / f), a, 1e-4, "first peak = 5 x steer at 0.3 g");
    CHECK_REL(tu_at(&r, "steer", 1 + 0.75 / f), -a, 1e-4, "second peak");
    CHECK_REL(tu_at(&r, "steer", 1 + 0.75 / f + 0.25), -a, 1e-12, "held during the dwell");
    CHECK_REL(tu_at(&r, "steer", 1 + 0.75 / f + 0.499), -a, 1e-12, "still held at 499 ms");
    CHECK(fabs(tu_at(&r, "steer", 1 + 0.75 / f + 0.6)) < a, "released after 500 ms");
    CHECK_NEAR(tu_at(&r, "steer", 1 + 1.0 / f + 0.5 + 0.01), 0.0, 1e-12, "zero after completion");
    CHECK_REL(kpi(&r, "swd_steer_at_0.3g"), d03, 1e-9, "steer at 0.3 g from the linear model");
    /* The linear car is stable: the yaw rate decays after the steer ends. */
    CHECK(kpi(&r, "swd_yaw_rate_ratio_1_75s") < 20.0, "linear model passes the 1.75 s ratio");
    CHECK(kpi(&r, "swd_lateral_displacement") > 0, "lateral displacement towards the first turn");
    tvsim_event ev[TVSIM_EVENT_BUFFER];
    size_t n = tvsim_session_read_events(r.session, ev, TVSIM_EVENT_BUFFER);
    int phases = 0;
    for (size_t i = 0; i < n; i++)
        phases += ev[i].kind == TVSIM_EVENT_PHASE;
    CHECK(phases == 4, "four phase events (%d)", phases);
    tu_free(&r);
}

static void lane_change_geometry(void)
{
    /* ISO 3888-2 for W = 1.8 m: widths 1.1W + 0.25, W + 1, 1.3W + 0.25 (>= 3 m);
     * sections 12, 13.5, 11, 12.5, 12 m; side lane 1 m beside the entry lane. */
    tvsim__dlc d;
    tvsim__dlc_layout(1.8, &d);
    CHECK_NEAR(d.width[0], 1.1 * 1.8 + 0.25, 1e-12, "entry lane width");
    CHECK_NEAR(d.width[1], 1.8 + 1.0, 1e-12, "side lane width");
    CHECK_NEAR(d.width[2], 3.0, 1e-12, "exit lane width (at least 3 m)");
    double len[5] = {12, 13.5, 11, 12.5, 12};
    for (int i = 0; i < 5; i++)
        CHECK_NEAR(d.x[i + 1] - d.x[i], len[i], 1e-12, "section length");
    CHECK_NEAR((d.centre[1] - d.width[1] / 2) - (d.centre[0] + d.width[0] / 2), 1.0, 1e-12,
               "1 m between the entry lane's left edge and the side lane's right edge");
    CHECK_NEAR(d.centre[2] - d.width[2] / 2, d.centre[0] - d.width[0] / 2, 1e-12,
               "exit and entry lanes share the right edge");
    tvsim__dlc_layout(2.3, &d);
    CHECK_NEAR(d.width[2], 1.3 * 2.3 + 0.25, 1e-12, "wide car: exit 1.3 W + 0.25");
}

static void lane_change_driving(void)
{
    /* At 50 km/h the path-following driver clears every cone; at 90 km/h the car
     * cannot, and the hit cones are counted. */
    tu_run slow = tu_run_file("scenarios/iso3888_2_double_lane_change.json");
    CHECK(kpi(&slow, "dlc_cones_hit") == 0, "50 km/h: no cone hit");
    CHECK(kpi(&slow, "dlc_pass") == 1, "50 km/h: pass");
    CHECK(kpi(&slow, "dlc_max_path_deviation") < 0.7, "stays near the lane centres (%g m)",
          kpi(&slow, "dlc_max_path_deviation"));
    CHECK(tu_at(&slow, "vx", 0.5) > tu_last(&slow, "vx"), "pedal released: the car coasts");
    tu_run fast =
        tu_run_json("{\"vehicle\":\"generic_sedan\",\"duration\":6,"
                    "\"driver\":{\"manoeuvre\":{\"type\":\"double_lane_change\",\"speed\":25}}}");
    CHECK(kpi(&fast, "dlc_cones_hit") > 0, "90 km/h: cones hit (%g)", kpi(&fast, "dlc_cones_hit"));
    CHECK(kpi(&fast, "dlc_pass") == 0, "90 km/h: fail");
    tu_free(&slow);
    tu_free(&fast);
}

static void circle_and_gradient(void)
{
    /* ISO 4138 on the single-track model: the gradient is K l exactly. */
    /* A single-track run holds one speed, so the sweep is three runs. */
    double k = stability_factor(), pts[3][2];
    const double speeds[3] = {8.0, 11.0, 13.0};
    for (int i = 0; i < 3; i++) {
        char json[512];
        snprintf(json, sizeof json,
                 "{\"model\":\"single_track\",\"vehicle\":\"generic_sedan\",\"duration\":60,"
                 "\"solver\":{\"rtol\":1e-9,\"atol\":1e-10},\"driver\":{\"manoeuvre\":{\"type\":"
                 "\"steady_state_circular\",\"radius\":40,"
                 "\"speed\":%g,\"end_speed\":%g,\"speed_rate\":0}}}",
                 speeds[i], speeds[i]);
        tu_run r = tu_run_json(json);
        pts[i][0] = tu_last(&r, "ay");
        pts[i][1] = tu_last(&r, "steer") - l_ * tu_last(&r, "yaw_rate") / speeds[i];
        CHECK_REL(hypot(tu_last(&r, "x"), tu_last(&r, "y") - 40.0), 40.0, 0.02,
                  "driver holds R = 40 m");
        tu_free(&r);
    }
    double slope = (pts[2][1] - pts[0][1]) / (pts[2][0] - pts[0][0]);
    CHECK_REL(slope, k * l_, 1e-3, "single-track understeer gradient = K l");
    /* The two-track ISO 4138 run with linear tyres and no load-transfer effects:
     * the New EV (one normalised CP) is neutral, the sedan understeers. */
    const char *fmt =
        "{\"vehicle\":{\"preset\":\"%s\",\"drag_area\":0,\"tire\":{\"model\":\"linear\","
        "\"rolling_resistance\":0}},\"duration\":90,\"output\":{\"rate\":20},"
        "\"driver\":{\"manoeuvre\":{\"type\":\"steady_state_circular\",\"radius\":60,"
        "\"speed\":6,\"end_speed\":15,\"speed_rate\":0.15,\"start\":5}}}";
    tu_run ev = tu_run_jsonf(fmt, "toyota_new_ev");
    tu_run sed = tu_run_jsonf(fmt, "generic_sedan");
    double g_ev = kpi(&ev, "understeer_gradient"), g_sed = kpi(&sed, "understeer_gradient");
    /* ISO 4138's slow speed ramp: 6 m/s until t = 5 s, then +0.15 m/s^2 to 15 m/s. */
    CHECK_NEAR(tu_at(&sed, "vx", 4.0), 6.0, 0.1, "speed held before the ramp");
    CHECK_NEAR(tu_at(&sed, "vx", 45.0), 6.0 + 0.15 * 40.0, 0.3, "speed follows the ramp");
    CHECK_NEAR(tu_last(&sed, "vx"), 15.0, 0.3, "and stops at the end speed");
    CHECK_REL(hypot(tu_last(&sed, "x"), tu_last(&sed, "y") - 60.0), 60.0, 0.03,
              "on the 60 m circle");
    CHECK(fabs(g_ev) < 1e-4, "New EV neutral: gradient %g rad/(m/s^2)", g_ev);
    CHECK(g_sed > 2e-4, "front-weak sedan understeers: gradient %g rad/(m/s^2)", g_sed);
    CHECK_REL(g_sed, k * l_, 0.25, "sedan near its linear K l");
    tu_free(&ev);
    tu_free(&sed);
}

static void split_mu(void)
{
    tu_run r = tu_run_file("scenarios/split_mu_acceleration.json");
    CHECK(fabs(tu_last(&r, "y")) < 0.3, "the driver keeps the car on its line (y %g m)",
          tu_last(&r, "y"));
    CHECK(tu_last(&r, "omega_rl") > 1.2 * tu_last(&r, "omega_rr"), "the low-mu rear wheel spins");
    CHECK(tu_last(&r, "vx") > 4.0, "the car accelerates (%g m/s)", tu_last(&r, "vx"));
    tu_free(&r);
}

int main(void)
{
    step_steer();
    sine_with_dwell();
    lane_change_geometry();
    lane_change_driving();
    circle_and_gradient();
    split_mu();
    return tu_finish();
}
