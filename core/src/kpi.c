/* KPIs of a run (docs/kpi.md): the ISO 7401 step-steer figures, the ISO 4138
 * understeer gradient, the FMVSS 126 sine-with-dwell criteria, the ISO 3888-2
 * lane-change result, the tracking and control-effort figures of a yaw
 * controller, and peak values and energy for every run. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <cjson/cJSON.h>

#include "tvsim/json.h"

#include "kpi.h"
#include "session.h"

/* ---- figures of a signal linear between its samples (kpi.h) ---- */

/* max(m, v) as fmax gives it (a NaN v leaves m), without fmax's call. */
static inline double max_of(double m, double v)
{
    return v > m || isnan(m) ? v : m;
}

/* Inline here: one call per signal per sample. */
static inline void stat_add(tvsim__kpi_stat *st, double t, double x)
{
    double ax = fabs(x);
    if (st->n == 0) {
        st->t_first = t;
        st->peak = ax;
    } else if (t > st->t_last) {
        double dt = t - st->t_last, a = st->x_last, b = x;
        st->integral += dt * (a + b) / 2;
        /* Divided by 3 once at the end (tvsim__kpi_stat_integral_sq). */
        st->integral_sq3 += dt * (a * a + a * b + b * b);
        /* A sign change inside the segment splits it at the zero crossing. */
        double aa = fabs(a);
        st->integral_abs +=
            a * b >= 0 ? dt * (aa + ax) / 2 : dt * (a * a + b * b) / (2 * (aa + ax));
    }
    st->peak = max_of(st->peak, ax);
    st->t_last = t;
    st->x_last = x;
    st->n++;
}

void tvsim__kpi_stat_add(tvsim__kpi_stat *st, double t, double x)
{
    stat_add(st, t, x);
}

double tvsim__kpi_stat_integral_sq(const tvsim__kpi_stat *st)
{
    return st->integral_sq3 / 3;
}

double tvsim__kpi_stat_duration(const tvsim__kpi_stat *st)
{
    return st->n > 1 ? st->t_last - st->t_first : 0.0;
}

double tvsim__kpi_stat_rms(const tvsim__kpi_stat *st)
{
    double d = tvsim__kpi_stat_duration(st);
    return d > 0 ? sqrt(tvsim__kpi_stat_integral_sq(st) / d) : NAN;
}

typedef struct span {
    double lo, hi; /* fractions of the segment */
} span;

/* The part of [0, 1] where a + (b - a) s >= level, as one span (or none). */
static int above(double a, double b, double level, span *out)
{
    if (a >= level && b >= level) {
        *out = (span){0.0, 1.0};
        return 1;
    }
    if (a < level && b < level) return 0;
    double s = (level - a) / (b - a);
    *out = a >= level ? (span){0.0, s} : (span){s, 1.0};
    return 1;
}

/* Whether some signal is at or beyond its limit at an end of the segment:
 * else no span (the usual case), and no call of tvsim__kpi_limit_time. */
static inline int near_limit(int n, const double *a, const double *b, const double *limit)
{
    int near = 0;
    for (int k = 0; k < n; k++)
        near |= !(fabs(a[k]) < limit[k]) || !(fabs(b[k]) < limit[k]);
    return near;
}

double tvsim__kpi_limit_time(double t0, double t1, int n, const double *a, const double *b,
                             const double *limit)
{
    enum { MAX_SIGNALS = 32 };
    span spans[2 * MAX_SIGNALS];
    int m = 0;
    if (!(t1 > t0)) return 0.0;
    for (int k = 0; k < n && k < MAX_SIGNALS; k++) {
        double level = limit[k] > 0.0 ? limit[k] : 0.0;
        /* Both ends inside the band: no span (the usual case, so no sort). */
        if (fabs(a[k]) < level && fabs(b[k]) < level) continue;
        m += above(a[k], b[k], level, &spans[m]);   /* x >= +limit */
        m += above(-a[k], -b[k], level, &spans[m]); /* x <= -limit */
    }
    if (m == 0) return 0.0;
    /* At most 2 spans a signal and few signals: an insertion sort by lo. */
    for (int i = 1; i < m; i++) {
        span v = spans[i];
        int j = i;
        for (; j > 0 && spans[j - 1].lo > v.lo; j--)
            spans[j] = spans[j - 1];
        spans[j] = v;
    }
    double covered = 0.0, lo = 0.0, hi = -1.0;
    for (int i = 0; i < m; i++) {
        if (spans[i].lo > hi) {
            if (hi > lo) covered += hi - lo;
            lo = spans[i].lo;
            hi = spans[i].hi;
        } else {
            hi = max_of(hi, spans[i].hi);
        }
    }
    if (hi > lo) covered += hi - lo;
    return covered * (t1 - t0);
}

/* The values of a sample the manoeuvre KPIs read. They are taken as the
 * samples arrive (streaming), so no series of the whole run is kept; only the
 * step steer keeps the record highs of its yaw rate (step_add). */
enum { K_T = 0, K_YAW, K_STEER, K_AY, K_X, K_Y, K_PSI, K_BETA, K_VX, K_SERIES };
/* The bound on the step steer's stored records (kpi_samples_truncated beyond). */
#define TVSIM__KPI_MAX_SAMPLES 2000000

/* A value of the series at a time known before the run, linear between the
 * samples around it (the first sample's value before the first sample, NAN
 * when the run ends before it). */
typedef struct kpi_probe {
    double t; /* s */
    int done;
    double v[K_SERIES];
} kpi_probe;

/* The record highs of +yaw_rate or -yaw_rate after the steer's 50 % point:
 * the first sample at or beyond a level found after the run is a record. */
typedef struct kpi_records {
    size_t n, cap;
    double *t, *r; /* s, rad/s (signed as the records' side) */
    double high;   /* the highest so far */
} kpi_records;

#define TVSIM__KPI_MAX_CONES 200

/* The torque-vectoring actuators: the mechanism's own clutches, brakes and
 * control motors (TVSIM__ROLE_ACTUATOR). */
#define TVSIM__KPI_MAX_ACTUATORS 16

typedef struct kpi_actuator {
    int torque;     /* channel of its torque, N*m */
    int power;      /* friction: channel of its slip power, W; else -1 */
    int omega;      /* motor, prescribed torque: channel of its link's speed, rad/s; else -1 */
    int prescribed; /* a prescribed torque (the NTU paper's brake model): a drive source */
    double ratio;   /* motor: rotor speed / link speed */
    double limit;   /* |torque| at its command limit, N*m */
    tvsim__kpi_stat stat;
} kpi_actuator;

struct tvsim_kpi {
    int n_channels;
    int index[K_SERIES];
    int i_omega_l, i_omega_r;
    size_t n;               /* samples seen */
    double first[K_SERIES]; /* the first sample */
    double last[K_SERIES];  /* the last sample */
    double max_yaw, max_beta, max_ay, distance;
    double max_dw;
    tvsim__manoeuvre_def man;
    tvsim__dlc dlc;
    double wheelbase, radius_ref;
    int truncated;
    int battery_index;
    double battery_last;
    int vehicle;    /* a car (not the rig) */
    int controller; /* /controller/mode is not "off" */
    int i_yaw_ref, i_saturated, i_yaw_moment;
    tvsim__kpi_stat yaw_error;   /* yaw_rate_ref - yaw_rate, rad/s */
    tvsim__kpi_stat sideslip;    /* beta, rad */
    tvsim__kpi_stat yaw_moment;  /* N*m */
    tvsim__kpi_stat slip_power;  /* the actuators' clutch and brake slip, W */
    tvsim__kpi_stat motor_power; /* the control motors' mechanical power, W */
    int n_act, n_friction, n_motor, n_prescribed;
    kpi_actuator act[TVSIM__KPI_MAX_ACTUATORS];
    double saturation_time, limit_time; /* s */
    double t_prev, sat_prev;
    double act_prev[TVSIM__KPI_MAX_ACTUATORS];
    double limit[TVSIM__KPI_MAX_ACTUATORS]; /* act[i].limit, as one array */
    int have_prev;
    /* The manoeuvre's own figures, streaming. */
    int n_probes;
    kpi_probe probe[4];
    double t50;                          /* step: the steer's 50 % point, s */
    double step_peak[2], step_t_peak[2]; /* step: highest +yaw and -yaw after t50 */
    kpi_records step_rec[2];             /* step: record highs of +yaw and -yaw */
    double swd_peak;                     /* rad/s */
    int n_cones, n_hit, reached_end;     /* dlc */
    double cones[TVSIM__KPI_MAX_CONES][2];
    unsigned char hit[TVSIM__KPI_MAX_CONES];
    double half_len, half_w, dlc_dev; /* dlc: m */
    double c_sx, c_sy, c_sxx, c_sxy;  /* circle: the fit's sums */
    int c_n;
};

enum { P_SWD_COS1 = 0, P_SWD_COS175, P_SWD_BOS, P_SWD_BOS107 };
enum { P_DLC_ENTRY = 0 };

static double at_battery(const tvsim_kpi *k)
{
    return k->battery_last;
}

/* The times the manoeuvre's KPIs read and the cones of the lane change, known
 * before the run. */
static void manoeuvre_setup(tvsim_kpi *k)
{
    const tvsim__manoeuvre_def *m = &k->man;
    k->step_peak[0] = k->step_peak[1] = 0.0;
    k->step_t_peak[0] = k->step_t_peak[1] = NAN;
    k->step_rec[0].high = k->step_rec[1].high = -INFINITY;
    switch (m->type) {
    case TVSIM__MANOEUVRE_STEP:
        k->t50 = m->start + 0.5 * m->rise_time;
        break;
    case TVSIM__MANOEUVRE_SWD: {
        double bos = m->start, cos_t = m->start + 1.0 / m->frequency + m->dwell;
        k->probe[P_SWD_COS1].t = cos_t + 1.0;
        k->probe[P_SWD_COS175].t = cos_t + 1.75;
        k->probe[P_SWD_BOS].t = bos;
        k->probe[P_SWD_BOS107].t = bos + 1.07;
        k->n_probes = 4;
        break;
    }
    case TVSIM__MANOEUVRE_DLC: {
        /* ISO 3888-2: cones on the lane edges of sections 1, 3 and 5, every 2 m
         * or less. */
        const tvsim__dlc *d = &k->dlc;
        for (int sec = 0; sec < 3; sec++) {
            double x0 = d->x[2 * sec], x1 = d->x[2 * sec + 1];
            int n = (int)ceil((x1 - x0) / 2.0);
            for (int i = 0; i <= n && k->n_cones + 2 <= TVSIM__KPI_MAX_CONES; i++) {
                double x = x0 + (x1 - x0) * i / n;
                k->cones[k->n_cones][0] = x;
                k->cones[k->n_cones++][1] = d->centre[sec] + d->width[sec] / 2;
                k->cones[k->n_cones][0] = x;
                k->cones[k->n_cones++][1] = d->centre[sec] - d->width[sec] / 2;
            }
        }
        k->half_len = (k->wheelbase + 1.8) / 2;
        k->half_w = m->vehicle_width / 2;
        k->probe[P_DLC_ENTRY].t = 0.0;
        k->n_probes = 1;
        break;
    }
    default:
        break;
    }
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
    k->man = s->driver.man; /* amplitudes resolved (driver.c) */
    k->dlc = s->driver.dlc;
    k->wheelbase = s->sc->vehicle.wheelbase;
    k->vehicle = s->sc->mode == TVSIM__MODE_VEHICLE;
    k->controller = k->vehicle && s->sc->controller.mode != TVSIM__CTRL_OFF;
    k->i_yaw_ref = tvsim_session_channel_index(s, "yaw_rate_ref");
    k->i_saturated = tvsim_session_channel_index(s, "tvd_saturated");
    k->i_yaw_moment = tvsim_session_channel_index(s, "yaw_moment");
    const tvsim__driveline_def *def = &s->sc->driveline;
    for (int e = 0; e < def->n_elements && k->n_act < TVSIM__KPI_MAX_ACTUATORS; e++) {
        const tvsim__element_def *el = &def->elements[e];
        if (el->role != TVSIM__ROLE_ACTUATOR) continue;
        kpi_actuator *a = &k->act[k->n_act];
        a->torque = tvsim__outputs_find(s, TVSIM__OUT_ELEMENT_TORQUE, e);
        a->power = el->kind == TVSIM__ELEM_FRICTION
                       ? tvsim__outputs_find(s, TVSIM__OUT_ELEMENT_POWER, e)
                       : -1;
        a->omega = el->kind == TVSIM__ELEM_MOTOR
                       ? tvsim__outputs_find(s, TVSIM__OUT_LINK_OMEGA, el->link_a)
                       : -1;
        a->prescribed = el->kind == TVSIM__ELEM_TORQUE;
        if (a->torque < 0) continue;
        /* Capacity (or torque) = gain * command, the command within its range. */
        double cmd_max = el->signal >= 0 ? s->sc->signals[el->signal].max : 1.0;
        a->limit = fabs(el->gain ? el->gain : 1.0) * cmd_max;
        if (el->kind == TVSIM__ELEM_MOTOR && el->max_torque > 0)
            a->limit = fmin(a->limit, el->max_torque);
        a->ratio = el->ratio;
        k->n_friction += el->kind == TVSIM__ELEM_FRICTION;
        k->n_prescribed += a->prescribed;
        k->n_motor += el->kind == TVSIM__ELEM_MOTOR && a->omega >= 0;
        k->limit[k->n_act] = a->limit;
        k->n_act++;
    }
    manoeuvre_setup(k);
    return k;
}

/* The tracking and effort integrals, one sample at a time (kpi.h). */
static void track(tvsim_kpi *k, const double *row)
{
    double t = row[k->index[K_T]];
    if (k->vehicle && k->index[K_YAW] >= 0) {
        if (k->controller && k->i_yaw_ref >= 0)
            stat_add(&k->yaw_error, t, row[k->i_yaw_ref] - row[k->index[K_YAW]]);
        if (k->index[K_BETA] >= 0) stat_add(&k->sideslip, t, row[k->index[K_BETA]]);
        if (k->i_yaw_moment >= 0) stat_add(&k->yaw_moment, t, row[k->i_yaw_moment]);
    }
    double torque[TVSIM__KPI_MAX_ACTUATORS];
    if (k->n_act > 0) {
        double slip = 0.0, motor = 0.0;
        for (int i = 0; i < k->n_act; i++) {
            kpi_actuator *a = &k->act[i];
            torque[i] = row[a->torque];
            stat_add(&a->stat, t, torque[i]);
            if (a->power >= 0) slip += row[a->power];
            if (a->omega >= 0) motor += torque[i] * a->ratio * row[a->omega];
        }
        /* Only the sums a KPI reports (tracking_kpis): no motor, no motor power. */
        if (k->n_friction) stat_add(&k->slip_power, t, slip);
        if (k->n_motor) stat_add(&k->motor_power, t, motor);
    }
    double sat = k->i_saturated >= 0 ? row[k->i_saturated] : 0.0;
    if (k->have_prev) {
        /* The flag is known at the samples only: it switches midway between two
         * that differ (the 0/1 interpolant crosses 1/2 there). */
        const double half = 0.5;
        if (k->i_saturated >= 0 && near_limit(1, &k->sat_prev, &sat, &half))
            k->saturation_time += tvsim__kpi_limit_time(k->t_prev, t, 1, &k->sat_prev, &sat, &half);
        if (k->n_act > 0 && near_limit(k->n_act, k->act_prev, torque, k->limit))
            k->limit_time +=
                tvsim__kpi_limit_time(k->t_prev, t, k->n_act, k->act_prev, torque, k->limit);
    }
    k->have_prev = 1;
    k->t_prev = t;
    k->sat_prev = sat;
    for (int i = 0; i < k->n_act; i++) /* a few values: no memcpy call */
        k->act_prev[i] = torque[i];
}

static void records_add(tvsim_kpi *k, kpi_records *rc, double t, double r)
{
    if (!(r > rc->high)) return;
    rc->high = r;
    if (rc->n == rc->cap) {
        if (rc->cap >= TVSIM__KPI_MAX_SAMPLES) {
            k->truncated = 1;
            return;
        }
        size_t cap = rc->cap ? 2 * rc->cap : 256;
        double *gt = realloc(rc->t, sizeof(double) * cap);
        if (gt) rc->t = gt;
        double *gr = gt ? realloc(rc->r, sizeof(double) * cap) : NULL;
        if (!gr) {
            k->truncated = 1;
            return;
        }
        rc->r = gr;
        rc->cap = cap;
    }
    rc->t[rc->n] = t;
    rc->r[rc->n++] = r;
}

/* ISO 7401 after the steer's 50 % point: the peak of either sign (the sign is
 * that of the final yaw rate, known at the end) and the record highs. */
static void step_add(tvsim_kpi *k, const double *v)
{
    double t = v[K_T];
    if (t < k->t50) return;
    for (int side = 0; side < 2; side++) {
        double r = side ? -v[K_YAW] : v[K_YAW];
        if (r > k->step_peak[side]) {
            k->step_peak[side] = r;
            k->step_t_peak[side] = t;
        }
        records_add(k, &k->step_rec[side], t, r);
    }
}

/* FMVSS 126: the peak yaw rate of the steering reversal. */
static void swd_add(tvsim_kpi *k, const double *v)
{
    const tvsim__manoeuvre_def *m = &k->man;
    double t = v[K_T], bos = m->start, cos_t = m->start + 1.0 / m->frequency + m->dwell;
    if (t >= bos + 0.25 / m->frequency && t <= cos_t + 1.0)
        k->swd_peak = max_of(k->swd_peak, -m->direction * v[K_YAW]);
}

/* ISO 3888-2: the cones inside the body outline at this sample, the path
 * deviation inside the course. */
static void dlc_add(tvsim_kpi *k, const double *v)
{
    const tvsim__dlc *d = &k->dlc;
    double x = v[K_X], y = v[K_Y], c = cos(v[K_PSI]), s = sin(v[K_PSI]);
    if (x >= d->x[0] && x <= d->x[5])
        k->dlc_dev = max_of(k->dlc_dev, fabs(y - tvsim__dlc_path(d, x)));
    if (x >= d->x[5]) k->reached_end = 1;
    for (int i = 0; i < k->n_cones; i++) {
        double dx = k->cones[i][0] - x, dy = k->cones[i][1] - y;
        double lx = c * dx + s * dy, ly = -s * dx + c * dy;
        if (!k->hit[i] && fabs(lx) <= k->half_len && fabs(ly) <= k->half_w) {
            k->hit[i] = 1;
            k->n_hit++;
        }
    }
}

/* ISO 4138: the sums of the least-squares fit over 0.5 .. 4 m/s^2. */
static void circle_add(tvsim_kpi *k, const double *v)
{
    double ay = fabs(v[K_AY]), vx = fabs(v[K_VX]);
    if (v[K_T] < k->man.start || ay < 0.5 || ay > 4.0 || vx < 1.0) return;
    double d = fabs(v[K_STEER]) - k->wheelbase * fabs(v[K_YAW]) / vx;
    k->c_sx += ay;
    k->c_sy += d;
    k->c_sxx += ay * ay;
    k->c_sxy += ay * d;
    k->c_n++;
}

/* The series' figures of one sample v, the previous one in k->last. */
static void series_add(tvsim_kpi *k, const double *v)
{
    if (k->n == 0) {
        memcpy(k->first, v, sizeof k->first);
        for (int p = 0; p < k->n_probes; p++)
            if (k->probe[p].t <= v[K_T]) {
                memcpy(k->probe[p].v, v, sizeof k->probe[p].v);
                k->probe[p].done = 1;
            }
    } else {
        const double *u = k->last;
        double dx = v[K_X] - u[K_X], dy = v[K_Y] - u[K_Y];
        /* Not hypot: the steps are metres, far from overflow or underflow. */
        k->distance += sqrt(dx * dx + dy * dy);
        for (int p = 0; p < k->n_probes; p++) {
            kpi_probe *q = &k->probe[p];
            if (q->done || !(v[K_T] >= q->t)) continue;
            double t0 = u[K_T], t1 = v[K_T];
            double w = t1 > t0 ? (q->t - t0) / (t1 - t0) : 1.0;
            for (int i = 0; i < K_SERIES; i++)
                q->v[i] = u[i] + w * (v[i] - u[i]);
            q->done = 1;
        }
    }
    k->max_yaw = max_of(k->max_yaw, fabs(v[K_YAW]));
    k->max_beta = max_of(k->max_beta, fabs(v[K_BETA]));
    k->max_ay = max_of(k->max_ay, fabs(v[K_AY]));
    switch (k->man.type) {
    case TVSIM__MANOEUVRE_STEP:
        step_add(k, v);
        break;
    case TVSIM__MANOEUVRE_SWD:
        swd_add(k, v);
        break;
    case TVSIM__MANOEUVRE_DLC:
        dlc_add(k, v);
        break;
    case TVSIM__MANOEUVRE_CIRCLE:
        if (k->man.speed_rate > 0) circle_add(k, v);
        break;
    default:
        break;
    }
    memcpy(k->last, v, sizeof k->last);
    k->n++;
}

void tvsim_kpi_add(tvsim_kpi *k, const double *samples, size_t n)
{
    if (!k || !samples) return;
    for (size_t j = 0; j < n; j++) {
        const double *row = &samples[j * (size_t)k->n_channels];
        if (k->i_omega_l >= 0)
            k->max_dw = max_of(k->max_dw, fabs(row[k->i_omega_r] - row[k->i_omega_l]));
        if (k->battery_index >= 0) k->battery_last = row[k->battery_index];
        if (k->index[K_T] >= 0) track(k, row);
        double v[K_SERIES];
        for (int i = 0; i < K_SERIES; i++)
            v[i] = k->index[i] >= 0 ? row[k->index[i]] : 0.0;
        series_add(k, v);
    }
}

/* A probe's value of the series (NAN when the run ended before its time). */
static double probed(const tvsim_kpi *k, int p, int what)
{
    return k->probe[p].done ? k->probe[p].v[what] : NAN;
}

/* A KPI {"value": x, "unit": u}; one that cannot be computed for this run is
 * {"value": null, "unit": u, "not_evaluated": why}, never a misleading number. */
void tvsim__kpi_put_why(cJSON *o, const char *name, double value, const char *unit, const char *why)
{
    cJSON *v = cJSON_AddObjectToObject(o, name);
    if (isfinite(value))
        cJSON_AddNumberToObject(v, "value", value);
    else
        cJSON_AddNullToObject(v, "value");
    cJSON_AddStringToObject(v, "unit", unit);
    if (!isfinite(value)) cJSON_AddStringToObject(v, "not_evaluated", why);
}

void tvsim__kpi_put(cJSON *o, const char *name, double value, const char *unit)
{
    tvsim__kpi_put_why(o, name, value, unit, "not reached in this run");
}

/* A verdict is a plain boolean; one that cannot be given is a null KPI. */
void tvsim__kpi_put_bool(cJSON *o, const char *name, int ok, const char *why)
{
    if (why)
        tvsim__kpi_put_why(o, name, NAN, "1", why);
    else
        cJSON_AddBoolToObject(o, name, ok);
}

/* ISO 7401: gain, overshoot, response and peak response times, all measured
 * from the instant the steer reaches half its final value. */
static void step_kpis(const tvsim_kpi *k, cJSON *o)
{
    double yaw_ss = k->last[K_YAW], steer_ss = k->last[K_STEER];
    int side = yaw_ss < 0; /* the records of -yaw_rate when the final yaw rate is negative */
    double peak = k->step_peak[side], t_peak = k->step_t_peak[side], t90 = NAN;
    double t50 = k->t50, level = 0.9 * fabs(yaw_ss);
    const kpi_records *rc = &k->step_rec[side];
    for (size_t i = 0; i < rc->n; i++)
        if (rc->r[i] >= level) {
            t90 = rc->t[i];
            break;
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
    tvsim__kpi_put(o, "lateral_acceleration_steady", k->last[K_AY], "m/s^2");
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
    double peak = k->swd_peak;
    double yrr1 = peak > 0 ? 100.0 * sign * probed(k, P_SWD_COS1, K_YAW) / peak : NAN;
    double yrr175 = peak > 0 ? 100.0 * sign * probed(k, P_SWD_COS175, K_YAW) / peak : NAN;
    double y0 = probed(k, P_SWD_BOS, K_Y), x0 = probed(k, P_SWD_BOS, K_X);
    double psi0 = probed(k, P_SWD_BOS, K_PSI);
    double dx = probed(k, P_SWD_BOS107, K_X) - x0, dy = probed(k, P_SWD_BOS107, K_Y) - y0;
    double lateral = m->direction * (-sin(psi0) * dx + cos(psi0) * dy);
    tvsim__kpi_put(o, "swd_amplitude", m->amplitude, "rad");
    tvsim__kpi_put(o, "swd_steer_at_0.3g", m->steer_03g, "rad");
    /* A run too short for a ratio gives no verdict at all, not a failure. */
    char short1[160], short175[160], short107[160];
    const char *no_peak = "no yaw-rate peak of the steering reversal (the yaw rate never turned)";
    double t_end = k->n ? k->last[K_T] : 0.0;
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

/* ISO 3888-2: a cone is hit when it lies inside the body outline (wheelbase
 * + 1.8 m long, the lane width's W wide) at any sample (dlc_add). */
static void dlc_kpis(const tvsim_kpi *k, cJSON *o)
{
    tvsim__kpi_put(o, "dlc_cones", k->n_cones, "1");
    tvsim__kpi_put(o, "dlc_cones_hit", k->n_hit, "1");
    tvsim__kpi_put(o, "dlc_max_path_deviation", k->dlc_dev, "m");
    tvsim__kpi_put(o, "dlc_entry_speed", probed(k, P_DLC_ENTRY, K_VX), "m/s");
    tvsim__kpi_put_bool(o, "dlc_completed", k->reached_end, NULL);
    tvsim__kpi_put_bool(o, "dlc_pass", k->reached_end && k->n_hit == 0, NULL);
}

/* ISO 4138 constant radius: the slope of (road-wheel steer - l/R) over the
 * lateral acceleration, fitted over 0.5 .. 4 m/s^2 of the speed ramp. The
 * path's curvature is taken as driven (yaw rate / speed), so a driver's small
 * radius errors do not enter the gradient. */
static void circle_kpis(const tvsim_kpi *k, cJSON *o)
{
    double sx = k->c_sx, sy = k->c_sy, sxx = k->c_sxx, sxy = k->c_sxy;
    int n = k->c_n;
    double slope = n > 2 ? (n * sxy - sx * sy) / (n * sxx - sx * sx) : NAN;
    const char *why = "fewer than 3 samples with 0.5 <= a_y <= 4 m/s^2 after the start of the ramp";
    tvsim__kpi_put_why(o, "understeer_gradient", slope, "rad/(m/s^2)", why);
    tvsim__kpi_put_why(o, "understeer_gradient_deg_per_g",
                       slope * 180.0 / TVSIM__PI * TVSIM__GRAVITY, "deg/g", why);
    tvsim__kpi_put(o, "understeer_fit_points", n, "1");
}

/* Tracking and control effort (docs/kpi.md): how well the yaw controller
 * follows its reference, what it costs in actuator torque and energy. */
static void tracking_kpis(const tvsim_kpi *k, cJSON *o)
{
    if (k->vehicle && k->index[K_YAW] >= 0) {
        const char *why_ref = !k->controller
                                  ? "no yaw controller (/controller/mode is \"off\"), so no "
                                    "yaw-rate reference"
                                  : "fewer than two samples";
        const tvsim__kpi_stat *e = &k->yaw_error;
        int has_e = k->controller && tvsim__kpi_stat_duration(e) > 0;
        tvsim__kpi_put_why(o, "yaw_rate_error_rms", has_e ? tvsim__kpi_stat_rms(e) : NAN, "rad/s",
                           why_ref);
        tvsim__kpi_put_why(o, "yaw_rate_error_iae", has_e ? e->integral_abs : NAN, "rad", why_ref);
        tvsim__kpi_put_why(o, "yaw_rate_error_peak", has_e ? e->peak : NAN, "rad/s", why_ref);
        const tvsim__kpi_stat *b = &k->sideslip;
        int has_b = tvsim__kpi_stat_duration(b) > 0;
        tvsim__kpi_put_why(o, "sideslip_rms", has_b ? tvsim__kpi_stat_rms(b) : NAN, "rad",
                           "fewer than two samples");
        tvsim__kpi_put_why(o, "sideslip_iae", has_b ? b->integral_abs : NAN, "rad*s",
                           "fewer than two samples");
        const char *why_mz = k->i_yaw_moment < 0 ? "the single-track model has no wheel torques"
                                                 : "fewer than two samples";
        const tvsim__kpi_stat *m = &k->yaw_moment;
        int has_m = k->i_yaw_moment >= 0 && tvsim__kpi_stat_duration(m) > 0;
        tvsim__kpi_put_why(o, "yaw_moment_rms", has_m ? tvsim__kpi_stat_rms(m) : NAN, "N*m",
                           why_mz);
        tvsim__kpi_put_why(o, "yaw_moment_peak", has_m ? m->peak : NAN, "N*m", why_mz);
        tvsim__kpi_put_why(o, "saturation_time",
                           k->i_saturated >= 0 && k->have_prev ? k->saturation_time : NAN, "s",
                           k->controller ? "fewer than two samples"
                                         : "no yaw controller (/controller/mode is \"off\")");
    }
    const char *why_act = "the driveline has no torque-vectoring actuator (clutch, brake or "
                          "control motor of its mechanism)";
    double sq = 0.0, peak = 0.0, duration = 0.0;
    for (int i = 0; i < k->n_act; i++) {
        sq += tvsim__kpi_stat_integral_sq(&k->act[i].stat);
        peak = fmax(peak, k->act[i].stat.peak);
        duration = tvsim__kpi_stat_duration(&k->act[i].stat);
    }
    int has_a = k->n_act > 0 && duration > 0;
    tvsim__kpi_put_why(o, "actuator_torque_rms", has_a ? sqrt(sq / duration) : NAN, "N*m", why_act);
    tvsim__kpi_put_why(o, "actuator_torque_peak", has_a ? peak : NAN, "N*m", why_act);
    tvsim__kpi_put_why(o, "actuator_limit_time", has_a ? k->limit_time : NAN, "s", why_act);
    double slip = k->n_friction ? k->slip_power.integral : NAN;
    double motor = k->n_motor ? k->motor_power.integral : NAN;
    const char *why_prescribed =
        "the actuator is a prescribed torque (brake_model \"prescribed\"): "
        "its work is part of drive_energy";
    tvsim__kpi_put_why(o, "tv_slip_energy", has_a ? slip : NAN, "J",
                       !k->n_act         ? why_act
                       : k->n_prescribed ? why_prescribed
                                         : "no torque-vectoring clutch or brake");
    tvsim__kpi_put_why(o, "control_motor_energy", has_a ? motor : NAN, "J",
                       k->n_act ? "no control motor" : why_act);
    int has_e = has_a && (k->n_friction || k->n_motor);
    tvsim__kpi_put_why(o, "tv_energy",
                       has_e ? (isfinite(slip) ? slip : 0.0) + (isfinite(motor) ? motor : 0.0)
                             : NAN,
                       "J", !k->n_act ? why_act : why_prescribed);
}

char *tvsim_kpi_json(const tvsim_kpi *k, const tvsim_session *s)
{
    if (!k || !s) return NULL;
    cJSON *o = cJSON_CreateObject();
    tvsim_energy e;
    tvsim_session_energy(s, &e);
    double t0 = k->n ? k->first[K_T] : 0.0, t1 = k->n ? k->last[K_T] : 0.0;
    tvsim__kpi_put(o, "duration", t1 - t0, "s");
    tvsim__kpi_put(o, "samples", (double)k->n, "1");
    if (k->index[K_YAW] >= 0 && k->n) {
        double dist = k->distance;
        tvsim__kpi_put(o, "max_yaw_rate", k->max_yaw, "rad/s");
        tvsim__kpi_put(o, "max_sideslip", k->max_beta, "rad");
        tvsim__kpi_put(o, "max_lateral_acceleration", k->max_ay, "m/s^2");
        tvsim__kpi_put(o, "initial_speed", k->first[K_VX], "m/s");
        tvsim__kpi_put(o, "final_speed", k->last[K_VX], "m/s");
        tvsim__kpi_put(o, "distance", dist, "m");
        const char *why_d = "the car moved less than 1 m";
        tvsim__kpi_put_why(o, "energy_per_distance",
                           dist > 1.0 ? e.work / 3.6e6 / (dist / 1000.0) : NAN, "kWh/km", why_d);
        if (k->battery_index >= 0)
            tvsim__kpi_put_why(o, "battery_energy_per_distance",
                               dist > 1.0 ? at_battery(k) / 3.6e6 / (dist / 1000.0) : NAN, "kWh/km",
                               why_d);
        if (k->battery_index >= 0) tvsim__kpi_put(o, "battery_energy", at_battery(k), "J");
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
            if (k->man.speed_rate > 0) { /* a gradient needs a sweep of a_y */
                circle_kpis(k, o);
            } else {
                const char *why = "a constant-speed circle (speed_rate 0) sweeps no a_y";
                tvsim__kpi_put_why(o, "understeer_gradient", NAN, "rad/(m/s^2)", why);
                tvsim__kpi_put_why(o, "understeer_gradient_deg_per_g", NAN, "deg/g", why);
            }
            break;
        default:
            break;
        }
    }
    tracking_kpis(k, o);
    if (k->i_omega_l >= 0) tvsim__kpi_put(o, "max_wheel_speed_difference", k->max_dw, "rad/s");
    tvsim__kpi_put(o, "drive_energy", e.work, "J");
    tvsim__kpi_put(o, "dissipated_energy", e.dissipated, "J");
    double scale = fmax(fabs(e.work) + fabs(e.dissipated) + fabs(e.kinetic0), 1e-9);
    tvsim__kpi_put(o, "energy_balance_error",
                   (e.kinetic - e.kinetic0 - e.work + e.dissipated) / scale, "1");
    if (k->truncated) cJSON_AddBoolToObject(o, "kpi_samples_truncated", 1);
    char *text = tvsim_json_print(o, 0);
    cJSON_Delete(o);
    return text;
}

void tvsim_kpi_free(tvsim_kpi *k)
{
    if (!k) return;
    for (int side = 0; side < 2; side++) {
        free(k->step_rec[side].t);
        free(k->step_rec[side].r);
    }
    free(k);
}
