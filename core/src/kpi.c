/* KPIs of a run (docs/kpi.md): the ISO 7401 step-steer figures, the ISO 4138
 * understeer gradient, the FMVSS 126 sine-with-dwell criteria, the ISO 3888-2
 * lane-change result, and peak values and energy for every run. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <cjson/cJSON.h>

#include "session.h"

/* The series the manoeuvre KPIs need, one entry per sample. */
enum { K_T = 0, K_YAW, K_STEER, K_AY, K_X, K_Y, K_PSI, K_BETA, K_VX, K_SERIES };
#define TVSIM__KPI_MAX_SAMPLES 2000000

struct tvsim_kpi {
    int n_channels;
    int index[K_SERIES];
    int i_omega_l, i_omega_r;
    size_t n, cap;
    double *series; /* n x K_SERIES */
    double max_dw;
    tvsim__manoeuvre_def man;
    tvsim__dlc dlc;
    double wheelbase, radius_ref;
    int truncated;
    int battery_index;
    double battery_last;
};

static double at_battery(const tvsim_kpi *k)
{
    return k->battery_last;
}

tvsim_kpi *tvsim_kpi_create(const tvsim_session *s)
{
    if (!s) return NULL;
    tvsim_kpi *k = calloc(1, sizeof *k);
    if (!k) return NULL;
    static const char *const names[K_SERIES] = {"t", "yaw_rate", "steer", "ay", "x",
                                                "y", "psi",      "beta",  "vx"};
    k->n_channels = (int)tvsim_session_channel_count(s);
    for (int i = 0; i < K_SERIES; i++)
        k->index[i] = tvsim_session_channel_index(s, names[i]);
    k->i_omega_l = tvsim_session_channel_index(s, "omega_left");
    k->i_omega_r = tvsim_session_channel_index(s, "omega_right");
    k->battery_index = tvsim_session_channel_index(s, "energy_battery");
    k->man = s->sc.manoeuvre;
    k->dlc = s->driver.dlc;
    k->wheelbase = s->sc.vehicle.wheelbase;
    return k;
}

void tvsim_kpi_add(tvsim_kpi *k, const double *samples, size_t n)
{
    if (!k || !samples) return;
    for (size_t j = 0; j < n; j++) {
        const double *row = &samples[j * (size_t)k->n_channels];
        if (k->i_omega_l >= 0)
            k->max_dw = fmax(k->max_dw, fabs(row[k->i_omega_r] - row[k->i_omega_l]));
        if (k->battery_index >= 0) k->battery_last = row[k->battery_index];
        if (k->n == k->cap) {
            if (k->cap >= TVSIM__KPI_MAX_SAMPLES) {
                k->truncated = 1;
                continue;
            }
            size_t cap = k->cap ? 2 * k->cap : 1024;
            double *grown = realloc(k->series, sizeof(double) * K_SERIES * cap);
            if (!grown) {
                k->truncated = 1;
                continue;
            }
            k->series = grown;
            k->cap = cap;
        }
        double *dst = &k->series[k->n * K_SERIES];
        for (int i = 0; i < K_SERIES; i++)
            dst[i] = k->index[i] >= 0 ? row[k->index[i]] : 0.0;
        k->n++;
    }
}

static double at(const tvsim_kpi *k, size_t i, int what)
{
    return k->series[i * K_SERIES + what];
}

/* Linear interpolation of a series at time t. */
static double interp(const tvsim_kpi *k, int what, double t)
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

static void put(cJSON *o, const char *name, double value, const char *unit)
{
    cJSON *v = cJSON_AddObjectToObject(o, name);
    if (isfinite(value))
        cJSON_AddNumberToObject(v, "value", value);
    else
        cJSON_AddNullToObject(v, "value"); /* not reached in this run */
    cJSON_AddStringToObject(v, "unit", unit);
}

static void put_bool(cJSON *o, const char *name, int ok)
{
    cJSON_AddBoolToObject(o, name, ok);
}

/* ISO 7401: gain, overshoot, response and peak response times, all measured
 * from the instant the steer reaches half its final value. */
static void step_kpis(const tvsim_kpi *k, cJSON *o)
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
    put(o, "yaw_rate_steady", yaw_ss, "rad/s");
    put(o, "yaw_rate_gain", fabs(steer_ss) > 0 ? yaw_ss / steer_ss : NAN, "1/s");
    put(o, "yaw_rate_overshoot",
        fabs(yaw_ss) > 0 ? 100.0 * (peak - fabs(yaw_ss)) / fabs(yaw_ss) : NAN, "%");
    put(o, "yaw_rate_response_time", t90 - t50, "s");
    put(o, "yaw_rate_peak_response_time", t_peak - t50, "s");
    put(o, "lateral_acceleration_steady", at(k, k->n - 1, K_AY), "m/s^2");
}

/* FMVSS 126 S5.2: yaw-rate ratios 1.0 s and 1.75 s after the completion of
 * steer (<= 35 % and <= 20 %), and the lateral displacement 1.07 s after the
 * beginning of steer (>= 1.83 m when the amplitude is at least 5 x the steer at
 * 0.3 g, for vehicles up to 3500 kg). */
static void swd_kpis(const tvsim_kpi *k, cJSON *o)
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
    double yrr1 = 100.0 * sign * interp(k, K_YAW, cos_t + 1.0) / peak;
    double yrr175 = 100.0 * sign * interp(k, K_YAW, cos_t + 1.75) / peak;
    double y0 = interp(k, K_Y, bos), x0 = interp(k, K_X, bos), psi0 = interp(k, K_PSI, bos);
    double dx = interp(k, K_X, bos + 1.07) - x0, dy = interp(k, K_Y, bos + 1.07) - y0;
    double lateral = m->direction * (-sin(psi0) * dx + cos(psi0) * dy);
    put(o, "swd_amplitude", m->amplitude, "rad");
    put(o, "swd_steer_at_0.3g", m->steer_03g, "rad");
    put(o, "swd_peak_yaw_rate", peak, "rad/s");
    put(o, "swd_yaw_rate_ratio_1s", yrr1, "%");
    put(o, "swd_yaw_rate_ratio_1_75s", yrr175, "%");
    put(o, "swd_lateral_displacement", lateral, "m");
    int stable = yrr1 <= 35.0 && yrr175 <= 20.0;
    int responsive = m->amplitude_scale < 5.0 || lateral >= 1.83;
    put_bool(o, "swd_stability_pass", stable && isfinite(yrr175));
    put_bool(o, "swd_responsiveness_pass", responsive && isfinite(lateral));
    put_bool(o, "swd_pass", stable && responsive && isfinite(yrr175) && isfinite(lateral));
}

/* ISO 3888-2: cones on the lane edges of sections 1, 3 and 5, every 2 m or
 * less; a cone is hit when it lies inside the body outline (wheelbase + 1.8 m
 * long, the lane width's W wide) at any sample. */
static void dlc_kpis(const tvsim_kpi *k, cJSON *o)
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
    put(o, "dlc_cones", n_cones, "1");
    put(o, "dlc_cones_hit", n_hit, "1");
    put(o, "dlc_max_path_deviation", dev, "m");
    put(o, "dlc_entry_speed", interp(k, K_VX, 0.0), "m/s");
    put_bool(o, "dlc_completed", reached_end);
    put_bool(o, "dlc_pass", reached_end && n_hit == 0);
}

/* ISO 4138 constant radius: the slope of (road-wheel steer - l/R) over the
 * lateral acceleration, fitted over 0.5 .. 4 m/s^2 of the speed ramp. The
 * path's curvature is taken as driven (yaw rate / speed), so a driver's small
 * radius errors do not enter the gradient. */
static void circle_kpis(const tvsim_kpi *k, cJSON *o)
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
    put(o, "understeer_gradient", slope, "rad/(m/s^2)");
    put(o, "understeer_gradient_deg_per_g", slope * 180.0 / TVSIM__PI * TVSIM__GRAVITY, "deg/g");
    put(o, "understeer_fit_points", n, "1");
}

char *tvsim_kpi_json(const tvsim_kpi *k, const tvsim_session *s)
{
    if (!k || !s) return NULL;
    cJSON *o = cJSON_CreateObject();
    tvsim_energy e;
    tvsim_session_energy(s, &e);
    double t0 = k->n ? at(k, 0, K_T) : 0.0, t1 = k->n ? at(k, k->n - 1, K_T) : 0.0;
    put(o, "duration", t1 - t0, "s");
    put(o, "samples", (double)k->n, "1");
    if (k->index[K_YAW] >= 0 && k->n) {
        double max_yaw = 0, max_beta = 0, max_ay = 0, dist = 0;
        for (size_t i = 0; i < k->n; i++) {
            max_yaw = fmax(max_yaw, fabs(at(k, i, K_YAW)));
            max_beta = fmax(max_beta, fabs(at(k, i, K_BETA)));
            max_ay = fmax(max_ay, fabs(at(k, i, K_AY)));
            if (i)
                dist += hypot(at(k, i, K_X) - at(k, i - 1, K_X), at(k, i, K_Y) - at(k, i - 1, K_Y));
        }
        put(o, "max_yaw_rate", max_yaw, "rad/s");
        put(o, "max_sideslip", max_beta, "rad");
        put(o, "max_lateral_acceleration", max_ay, "m/s^2");
        put(o, "initial_speed", at(k, 0, K_VX), "m/s");
        put(o, "final_speed", at(k, k->n - 1, K_VX), "m/s");
        put(o, "distance", dist, "m");
        if (dist > 1.0) put(o, "energy_per_distance", e.work / 3.6e6 / (dist / 1000.0), "kWh/km");
        if (dist > 1.0 && k->battery_index >= 0)
            put(o, "battery_energy_per_distance", at_battery(k) / 3.6e6 / (dist / 1000.0),
                "kWh/km");
        if (k->battery_index >= 0) put(o, "battery_energy", at_battery(k), "J");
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
            if (k->man.speed_rate > 0) /* a gradient needs a sweep of a_y */
                circle_kpis(k, o);
            break;
        default:
            break;
        }
    }
    if (k->i_omega_l >= 0) put(o, "max_wheel_speed_difference", k->max_dw, "rad/s");
    put(o, "drive_energy", e.work, "J");
    put(o, "dissipated_energy", e.dissipated, "J");
    double scale = fmax(fabs(e.work) + fabs(e.dissipated) + fabs(e.kinetic0), 1e-9);
    put(o, "energy_balance_error", (e.kinetic - e.kinetic0 - e.work + e.dissipated) / scale, "1");
    if (k->truncated) cJSON_AddBoolToObject(o, "kpi_samples_truncated", 1);
    char *text = cJSON_PrintUnformatted(o);
    cJSON_Delete(o);
    return text;
}

void tvsim_kpi_free(tvsim_kpi *k)
{
    if (!k) return;
    free(k->series);
    free(k);
}
