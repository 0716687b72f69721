/* The streaming manoeuvre KPIs (core/src/kpi.c) against the stored-series
 * computation they replaced, kept here as the reference: each bundled scenario
 * of a manoeuvre (step steer, sine with dwell, lane change, circle) is run once,
 * every sample kept; tvsim_kpi is fed the samples in uneven chunks and every
 * KPI the reference computes must agree (the same value, or both not
 * evaluated). Only the distance's sum differs, sqrt for hypot: round-off. */
#include <cjson/cJSON.h>
#include <math.h>

#include "internal.h"
#include "kpi.h"
#include "session.h"
#include "testutil.h"

/* The series the manoeuvre KPIs need, one entry per sample (the old layout). */
enum { K_T = 0, K_YAW, K_STEER, K_AY, K_X, K_Y, K_PSI, K_BETA, K_VX, K_SERIES };

typedef struct ref_kpi {
    size_t n;
    double *series; /* n x K_SERIES */
    tvsim__manoeuvre_def man;
    tvsim__dlc dlc;
    double wheelbase;
} ref_kpi;

static double at(const ref_kpi *k, size_t i, int what)
{
    return k->series[i * K_SERIES + what];
}

/* Linear interpolation of a series at time t. */
static double interp(const ref_kpi *k, int what, double t)
{
    if (k->n == 0) return NAN;
    if (t <= at(k, 0, K_T)) return at(k, 0, what);
    for (size_t i = 1; i < k->n; i++)
        if (at(k, i, K_T) >= t) {
            double t0 = at(k, i - 1, K_T), t1 = at(k, i, K_T);
            double w = t1 > t0 ? (t - t0) / (t1 - t0) : 1.0;
            return at(k, i - 1, what) + w * (at(k, i, what) - at(k, i - 1, what));
        }
    return NAN; /* the run ended before t */
}

/* ISO 7401: gain, overshoot, response and peak response times, all measured
 * from the instant the steer reaches half its final value. */
static void step_kpis(const ref_kpi *k, cJSON *o)
{
    const tvsim__manoeuvre_def *m = &k->man;
    double t50 = m->start + 0.5 * m->rise_time;
    double yaw_ss = at(k, k->n - 1, K_YAW), steer_ss = at(k, k->n - 1, K_STEER);
    double peak = 0.0, t_peak = NAN, t90 = NAN;
    for (size_t i = 0; i < k->n; i++) {
        double t = at(k, i, K_T), r = at(k, i, K_YAW) * (yaw_ss < 0 ? -1 : 1);
        if (t < t50) continue;
        if (isnan(t90) && r >= 0.9 * fabs(yaw_ss)) t90 = t;
        if (r > peak) {
            peak = r;
            t_peak = t;
        }
    }
    tvsim__kpi_put(o, "yaw_rate_steady", yaw_ss, "rad/s");
    tvsim__kpi_put_why(o, "yaw_rate_gain", fabs(steer_ss) > 0 ? yaw_ss / steer_ss : NAN, "1/s",
                       "the steer at the end of the run is zero");
    tvsim__kpi_put_why(o, "yaw_rate_overshoot",
                       fabs(yaw_ss) > 0 ? 100.0 * (peak - fabs(yaw_ss)) / fabs(yaw_ss) : NAN, "%",
                       "the yaw rate at the end of the run is zero");
    tvsim__kpi_put_why(
        o, "yaw_rate_response_time", t90 - t50, "s",
        "the yaw rate did not reach 90 % of its final value after the steer's 50 % point");
    tvsim__kpi_put_why(o, "yaw_rate_peak_response_time", t_peak - t50, "s",
                       "no yaw-rate peak after the steer's 50 % point");
    tvsim__kpi_put(o, "lateral_acceleration_steady", at(k, k->n - 1, K_AY), "m/s^2");
}

/* FMVSS 126 S5.2: yaw-rate ratios 1.0 s and 1.75 s after the completion of
 * steer (<= 35 % and <= 20 %), and the lateral displacement 1.07 s after the
 * beginning of steer (>= 1.83 m when the amplitude is at least 5 x the steer at
 * 0.3 g, for vehicles up to 3500 kg). */
static void swd_kpis(const ref_kpi *k, cJSON *o)
{
    const tvsim__manoeuvre_def *m = &k->man;
    double bos = m->start, cos_t = m->start + 1.0 / m->frequency + m->dwell;
    double sign = -m->direction; /* the reversal turns the other way */
    double peak = 0.0;
    for (size_t i = 0; i < k->n; i++) {
        double t = at(k, i, K_T);
        if (t >= bos + 0.25 / m->frequency && t <= cos_t + 1.0)
            peak = fmax(peak, sign * at(k, i, K_YAW));
    }
    double yrr1 = peak > 0 ? 100.0 * sign * interp(k, K_YAW, cos_t + 1.0) / peak : NAN;
    double yrr175 = peak > 0 ? 100.0 * sign * interp(k, K_YAW, cos_t + 1.75) / peak : NAN;
    double y0 = interp(k, K_Y, bos), x0 = interp(k, K_X, bos), psi0 = interp(k, K_PSI, bos);
    double dx = interp(k, K_X, bos + 1.07) - x0, dy = interp(k, K_Y, bos + 1.07) - y0;
    double lateral = m->direction * (-sin(psi0) * dx + cos(psi0) * dy);
    tvsim__kpi_put(o, "swd_amplitude", m->amplitude, "rad");
    tvsim__kpi_put(o, "swd_steer_at_0.3g", m->steer_03g, "rad");
    /* A run too short for a ratio gives no verdict at all, not a failure. */
    char short1[160], short175[160], short107[160];
    const char *no_peak = "no yaw-rate peak of the steering reversal (the yaw rate never turned)";
    double t_end = k->n ? at(k, k->n - 1, K_T) : 0.0;
    snprintf(short1, sizeof short1,
             "the run ends at %.4g s, before COS + 1.0 s = %.4g s (FMVSS 126 S5.2.1)", t_end,
             cos_t + 1.0);
    snprintf(short175, sizeof short175,
             "the run ends at %.4g s, before COS + 1.75 s = %.4g s (FMVSS 126 S5.2.2)", t_end,
             cos_t + 1.75);
    snprintf(short107, sizeof short107,
             "the run ends at %.4g s, before BOS + 1.07 s = %.4g s (FMVSS 126 S5.2.3)", t_end,
             bos + 1.07);
    tvsim__kpi_put_why(o, "swd_peak_yaw_rate", peak > 0 ? peak : NAN, "rad/s", no_peak);
    tvsim__kpi_put_why(o, "swd_yaw_rate_ratio_1s", yrr1, "%", peak > 0 ? short1 : no_peak);
    tvsim__kpi_put_why(o, "swd_yaw_rate_ratio_1_75s", yrr175, "%", peak > 0 ? short175 : no_peak);
    tvsim__kpi_put_why(o, "swd_lateral_displacement", lateral, "m", short107);
    const char *why_stable = !isfinite(yrr1)     ? (peak > 0 ? short1 : no_peak)
                             : !isfinite(yrr175) ? short175
                                                 : NULL;
    const char *why_resp = m->amplitude_scale < 5.0 || isfinite(lateral) ? NULL : short107;
    int stable = yrr1 <= 35.0 && yrr175 <= 20.0;
    int responsive = m->amplitude_scale < 5.0 || lateral >= 1.83;
    tvsim__kpi_put_bool(o, "swd_stability_pass", stable, why_stable);
    tvsim__kpi_put_bool(o, "swd_responsiveness_pass", responsive, why_resp);
    tvsim__kpi_put_bool(o, "swd_pass", stable && responsive, why_stable ? why_stable : why_resp);
}

/* ISO 3888-2: cones on the lane edges of sections 1, 3 and 5, every 2 m or
 * less; a cone is hit when it lies inside the body outline (wheelbase + 1.8 m
 * long, the lane width's W wide) at any sample. */
static void dlc_kpis(const ref_kpi *k, cJSON *o)
{
    const tvsim__dlc *d = &k->dlc;
    double cones[200][2];
    int n_cones = 0;
    for (int sec = 0; sec < 3; sec++) {
        double x0 = d->x[2 * sec], x1 = d->x[2 * sec + 1];
        int n = (int)ceil((x1 - x0) / 2.0);
        for (int i = 0; i <= n && n_cones + 2 <= 200; i++) {
            double x = x0 + (x1 - x0) * i / n;
            cones[n_cones][0] = x;
            cones[n_cones++][1] = d->centre[sec] + d->width[sec] / 2;
            cones[n_cones][0] = x;
            cones[n_cones++][1] = d->centre[sec] - d->width[sec] / 2;
        }
    }
    int hit[200] = {0}, n_hit = 0;
    double half_len = (k->wheelbase + 1.8) / 2, half_w = k->man.vehicle_width / 2;
    double dev = 0.0;
    int reached_end = 0;
    for (size_t i = 0; i < k->n; i++) {
        double x = at(k, i, K_X), y = at(k, i, K_Y), psi = at(k, i, K_PSI);
        if (x >= d->x[0] && x <= d->x[5]) dev = fmax(dev, fabs(y - tvsim__dlc_path(d, x)));
        if (x >= d->x[5]) reached_end = 1;
        for (int c = 0; c < n_cones; c++) {
            double dx = cones[c][0] - x, dy = cones[c][1] - y;
            double lx = cos(psi) * dx + sin(psi) * dy, ly = -sin(psi) * dx + cos(psi) * dy;
            if (!hit[c] && fabs(lx) <= half_len && fabs(ly) <= half_w) {
                hit[c] = 1;
                n_hit++;
            }
        }
    }
    tvsim__kpi_put(o, "dlc_cones", n_cones, "1");
    tvsim__kpi_put(o, "dlc_cones_hit", n_hit, "1");
    tvsim__kpi_put(o, "dlc_max_path_deviation", dev, "m");
    tvsim__kpi_put(o, "dlc_entry_speed", interp(k, K_VX, 0.0), "m/s");
    tvsim__kpi_put_bool(o, "dlc_completed", reached_end, NULL);
    tvsim__kpi_put_bool(o, "dlc_pass", reached_end && n_hit == 0, NULL);
}

/* ISO 4138 constant radius: the slope of (road-wheel steer - l/R) over the
 * lateral acceleration, fitted over 0.5 .. 4 m/s^2 of the speed ramp. The
 * path's curvature is taken as driven (yaw rate / speed), so a driver's small
 * radius errors do not enter the gradient. */
static void circle_kpis(const ref_kpi *k, cJSON *o)
{
    double sx = 0, sy = 0, sxx = 0, sxy = 0;
    int n = 0;
    for (size_t i = 0; i < k->n; i++) {
        double ay = fabs(at(k, i, K_AY)), v = fabs(at(k, i, K_VX));
        if (at(k, i, K_T) < k->man.start || ay < 0.5 || ay > 4.0 || v < 1.0) continue;
        double d = fabs(at(k, i, K_STEER)) - k->wheelbase * fabs(at(k, i, K_YAW)) / v;
        sx += ay;
        sy += d;
        sxx += ay * ay;
        sxy += ay * d;
        n++;
    }
    double slope = n > 2 ? (n * sxy - sx * sy) / (n * sxx - sx * sx) : NAN;
    const char *why = "fewer than 3 samples with 0.5 <= a_y <= 4 m/s^2 after the start of the ramp";
    tvsim__kpi_put_why(o, "understeer_gradient", slope, "rad/(m/s^2)", why);
    tvsim__kpi_put_why(o, "understeer_gradient_deg_per_g",
                       slope * 180.0 / TVSIM__PI * TVSIM__GRAVITY, "deg/g", why);
    tvsim__kpi_put(o, "understeer_fit_points", n, "1");
}

/* The reference's figures of every run and of the run's manoeuvre. */
static cJSON *reference(const tu_run *r)
{
    static const char *const names[K_SERIES] = {"t", "yaw_rate", "steer", "ay", "x",
                                                "y", "psi",      "beta",  "vx"};
    const tvsim_session *s = r->session;
    ref_kpi rk = {.n = r->n,
                  .man = s->driver.man,
                  .dlc = s->driver.dlc,
                  .wheelbase = s->sc->vehicle.wheelbase};
    const ref_kpi *k = &rk;
    rk.series = malloc(sizeof(double) * K_SERIES * (r->n ? r->n : 1));
    for (size_t i = 0; i < r->n; i++)
        for (int c = 0; c < K_SERIES; c++) {
            int idx = tvsim_session_channel_index(s, names[c]);
            rk.series[i * K_SERIES + c] = idx >= 0 ? r->data[i * r->width + (size_t)idx] : 0.0;
        }
    cJSON *o = cJSON_CreateObject();
    tvsim__kpi_put(o, "duration", at(k, k->n - 1, K_T) - at(k, 0, K_T), "s");
    tvsim__kpi_put(o, "samples", (double)k->n, "1");
    double max_yaw = 0, max_beta = 0, max_ay = 0, dist = 0;
    for (size_t i = 0; i < k->n; i++) {
        max_yaw = fmax(max_yaw, fabs(at(k, i, K_YAW)));
        max_beta = fmax(max_beta, fabs(at(k, i, K_BETA)));
        max_ay = fmax(max_ay, fabs(at(k, i, K_AY)));
        if (i) dist += hypot(at(k, i, K_X) - at(k, i - 1, K_X), at(k, i, K_Y) - at(k, i - 1, K_Y));
    }
    tvsim__kpi_put(o, "max_yaw_rate", max_yaw, "rad/s");
    tvsim__kpi_put(o, "max_sideslip", max_beta, "rad");
    tvsim__kpi_put(o, "max_lateral_acceleration", max_ay, "m/s^2");
    tvsim__kpi_put(o, "initial_speed", at(k, 0, K_VX), "m/s");
    tvsim__kpi_put(o, "final_speed", at(k, k->n - 1, K_VX), "m/s");
    tvsim__kpi_put(o, "distance", dist, "m");
    switch (k->man.type) {
    case TVSIM__MANOEUVRE_STEP:
        step_kpis(k, o);
        break;
    case TVSIM__MANOEUVRE_SWD:
        swd_kpis(k, o);
        break;
    case TVSIM__MANOEUVRE_DLC:
        dlc_kpis(k, o);
        break;
    case TVSIM__MANOEUVRE_CIRCLE:
        circle_kpis(k, o);
        break;
    default:
        break;
    }
    free(rk.series);
    return o;
}

/* tvsim_kpi of the same samples, fed in chunks of 1, 2, 3, ... samples. */
static cJSON *streamed(const tu_run *r)
{
    tvsim_kpi *kpi = tvsim_kpi_create(r->session);
    for (size_t i = 0, chunk = 1; i < r->n; i += chunk, chunk = chunk % 97 + 1) {
        size_t n = i + chunk <= r->n ? chunk : r->n - i;
        tvsim_kpi_add(kpi, &r->data[i * r->width], n);
    }
    char *text = tvsim_kpi_json(kpi, r->session);
    cJSON *o = cJSON_Parse(text);
    free(text);
    tvsim_kpi_free(kpi);
    return o;
}

static void compare(const char *scenario, tvsim__manoeuvre_type manoeuvre, const char *probe_key)
{
    tu_run r = tu_run_file(scenario);
    CHECK(r.status == TVSIM_OK && r.n > 10, "%s: ran", scenario);
    CHECK(r.session->driver.man.type == manoeuvre, "%s: the manoeuvre under test", scenario);
    cJSON *ref = reference(&r), *got = streamed(&r);
    CHECK(got != NULL, "%s: KPI JSON parses", scenario);
    int compared = 0;
    for (cJSON *e = ref ? ref->child : NULL; e && got; e = e->next) {
        cJSON *g = cJSON_GetObjectItemCaseSensitive(got, e->string);
        CHECK(g != NULL, "%s: %s present", scenario, e->string);
        if (!g) continue;
        if (cJSON_IsBool(e)) {
            CHECK(cJSON_IsBool(g) && cJSON_IsTrue(e) == cJSON_IsTrue(g), "%s: %s", scenario,
                  e->string);
            compared++;
            continue;
        }
        cJSON *ev = cJSON_GetObjectItemCaseSensitive(e, "value");
        cJSON *gv = cJSON_GetObjectItemCaseSensitive(g, "value");
        CHECK(cJSON_IsNumber(ev) == cJSON_IsNumber(gv), "%s: %s evaluated in both or neither",
              scenario, e->string);
        if (cJSON_IsNumber(ev) && cJSON_IsNumber(gv)) {
            double a = gv->valuedouble, b = ev->valuedouble;
            CHECK(fabs(a - b) <= 1e-12 * fmax(fabs(b), 1e-300), "%s: %s %.17g vs %.17g", scenario,
                  e->string, a, b);
        }
        compared++;
    }
    cJSON *p = got ? cJSON_GetObjectItemCaseSensitive(got, probe_key) : NULL;
    CHECK(p && (cJSON_IsBool(p) || cJSON_IsNumber(cJSON_GetObjectItemCaseSensitive(p, "value"))),
          "%s: %s evaluated (the comparison covers the manoeuvre's figures)", scenario, probe_key);
    printf("%s: %d KPIs agree with the stored-series reference\n", scenario, compared);
    cJSON_Delete(ref);
    cJSON_Delete(got);
    tu_free(&r);
}

/* No samples, or one: every KPI still present, none computed from a missing
 * sample (the streaming state starts empty; ASan watches the reads). */
static void few_samples(const char *scenario)
{
    tu_run r = tu_run_file(scenario);
    for (size_t n = 0; n <= 2 && n <= r.n; n++) {
        tvsim_kpi *kpi = tvsim_kpi_create(r.session);
        tvsim_kpi_add(kpi, r.data, n);
        char *text = tvsim_kpi_json(kpi, r.session);
        cJSON *o = cJSON_Parse(text);
        cJSON *samples = cJSON_GetObjectItemCaseSensitive(o, "samples");
        cJSON *value = cJSON_GetObjectItemCaseSensitive(samples, "value");
        CHECK(cJSON_IsNumber(value) && value->valuedouble == (double)n, "%s: %zu samples counted",
              scenario, n);
        cJSON *steady = cJSON_GetObjectItemCaseSensitive(o, "yaw_rate_steady");
        CHECK(n == 0 || steady != NULL, "%s: %zu samples: the step's KPIs present", scenario, n);
        cJSON_Delete(o);
        free(text);
        tvsim_kpi_free(kpi);
    }
    tu_free(&r);
}

int main(void)
{
    few_samples("scenarios/iso7401_step_steer.json");
    compare("scenarios/iso7401_step_steer.json", TVSIM__MANOEUVRE_STEP, "yaw_rate_response_time");
    compare("scenarios/fmvss126_sine_with_dwell.json", TVSIM__MANOEUVRE_SWD,
            "swd_lateral_displacement");
    compare("scenarios/iso3888_2_double_lane_change.json", TVSIM__MANOEUVRE_DLC,
            "dlc_max_path_deviation");
    compare("scenarios/iso4138_steady_state_circle.json", TVSIM__MANOEUVRE_CIRCLE,
            "understeer_gradient");
    return tu_finish();
}
