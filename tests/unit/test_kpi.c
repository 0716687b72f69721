/* The tracking and effort KPIs' signal figures (core/src/kpi.h, docs/kpi.md)
 * on synthetic signals with closed-form answers: a sine's RMS and IAE, a
 * triangle and ramps (piecewise linear, so exact), and saturation patterns
 * whose limit crossings fall between samples. */
#include <math.h>

#include "internal.h"
#include "kpi.h"
#include "testutil.h"

static tvsim__kpi_stat stat_of(double (*f)(double), double t0, double t1, int n)
{
    tvsim__kpi_stat st = {0};
    for (int i = 0; i <= n; i++) {
        double t = t0 + (t1 - t0) * i / n;
        tvsim__kpi_stat_add(&st, t, f(t));
    }
    return st;
}

static const double A = 0.3, T = 1.6; /* amplitude, period */

static double sine(double t)
{
    return A * sin(2 * TVSIM__PI * t / T);
}

/* A triangle wave between -A and A, vertices at quarter periods. */
static double triangle(double t)
{
    double p = fmod(t / T, 1.0);
    return p < 0.25 ? 4 * A * p : p < 0.75 ? 2 * A - 4 * A * p : 4 * A * p - 4 * A;
}

static double ramp_through_zero(double t)
{
    return t - 1.0;
}

static void test_sine(void)
{
    /* Three whole periods: RMS = A / sqrt 2, IAE = 3 * 2 A T / pi, peak A. The
     * linear interpolation errs by O(h^2): 2000 samples a period give ~1e-6. */
    tvsim__kpi_stat st = stat_of(sine, 0.0, 3 * T, 6000);
    CHECK_REL(tvsim__kpi_stat_rms(&st), A / sqrt(2.0), 1e-5, "sine RMS = A/sqrt2");
    CHECK_REL(st.integral_abs, 3 * 2 * A * T / TVSIM__PI, 1e-5, "sine IAE = 2AT/pi per period");
    CHECK_NEAR(st.integral, 0.0, 1e-9, "sine mean over whole periods is 0");
    CHECK_REL(st.peak, A, 1e-9, "sine peak = A");
    CHECK_REL(tvsim__kpi_stat_duration(&st), 3 * T, 1e-12, "duration");
}

static void test_piecewise_linear(void)
{
    /* A triangle sampled on its vertices is its own interpolant: exact. */
    tvsim__kpi_stat tri = stat_of(triangle, 0.0, 2 * T, 8);
    CHECK_REL(tvsim__kpi_stat_rms(&tri), A / sqrt(3.0), 1e-12, "triangle RMS = A/sqrt3");
    CHECK_REL(tri.integral_abs, 2 * A * T / 2, 1e-12, "triangle IAE = A T/2 per period");
    /* A ramp x = c t on [0, L] in two samples: int x^2 = c^2 L^3 / 3. */
    tvsim__kpi_stat ramp = {0};
    tvsim__kpi_stat_add(&ramp, 0.0, 0.0);
    tvsim__kpi_stat_add(&ramp, 2.0, 5.0);
    CHECK_REL(tvsim__kpi_stat_rms(&ramp), 5.0 / sqrt(3.0), 1e-12, "ramp RMS = cL/sqrt3");
    CHECK_REL(ramp.integral_abs, 5.0, 1e-12, "ramp IAE = cL^2/2");
    /* x = t - 1 on [0, 3], sampled at 0, 1.5, 3: the zero at t = 1 lies inside
     * the first segment; IAE = 1/2 + 2 = 2.5, RMS^2 = (2^3 + 1^3) / 3 / 3 = 1. */
    tvsim__kpi_stat z = stat_of(ramp_through_zero, 0.0, 3.0, 2);
    CHECK_REL(z.integral_abs, 2.5, 1e-12, "ramp through zero: IAE split at the crossing");
    CHECK_REL(tvsim__kpi_stat_rms(&z), 1.0, 1e-12, "ramp through zero: RMS");
    CHECK_REL(z.peak, 2.0, 1e-12, "ramp through zero: peak");
    /* A repeated time (an event sample) adds no area. */
    tvsim__kpi_stat d = {0};
    tvsim__kpi_stat_add(&d, 0.0, 1.0);
    tvsim__kpi_stat_add(&d, 1.0, 1.0);
    tvsim__kpi_stat_add(&d, 1.0, 3.0);
    tvsim__kpi_stat_add(&d, 2.0, 3.0);
    CHECK_REL(d.integral_abs, 4.0, 1e-12, "repeated time: a step, no area of its own");
    tvsim__kpi_stat one = {0};
    tvsim__kpi_stat_add(&one, 1.0, 2.0);
    CHECK(isnan(tvsim__kpi_stat_rms(&one)), "one sample: no RMS");
}

static void test_limit_time(void)
{
    /* Samples 0, 2, 2, 0 at t = 0..3, limit 1.5: at the limit from 0.75 to 2.25. */
    double x[4] = {0, 2, 2, 0}, limit = 1.5, total = 0.0;
    for (int i = 0; i < 3; i++)
        total += tvsim__kpi_limit_time(i, i + 1, 1, &x[i], &x[i + 1], &limit);
    CHECK_REL(total, 1.5, 1e-12, "one actuator: crossings between samples located");
    /* Negative torque counts as well: |x| >= limit. */
    double neg[4] = {0, -2, -2, 0};
    total = 0.0;
    for (int i = 0; i < 3; i++)
        total += tvsim__kpi_limit_time(i, i + 1, 1, &neg[i], &neg[i + 1], &limit);
    CHECK_REL(total, 1.5, 1e-12, "negative side");
    /* Two actuators: a (limit 1.5) from 0.75 to 2.25, b (limit 1) samples
     * 0, 0, -2, -2 from 1.5 to 3. Union: 0.75 .. 3 = 2.25 (not 1.5 + 1.5). */
    double b[4] = {0, 0, -2, -2}, lim2[2] = {1.5, 1.0};
    total = 0.0;
    for (int i = 0; i < 3; i++) {
        double a0[2] = {x[i], b[i]}, a1[2] = {x[i + 1], b[i + 1]};
        total += tvsim__kpi_limit_time(i, i + 1, 2, a0, a1, lim2);
    }
    CHECK_REL(total, 2.25, 1e-12, "two actuators: the union of their times at the limit");
    /* A segment through both limits: x from -2 to 2 over [0, 4], limit 1: at
     * the limit for 0..1 and 3..4. */
    double lo = -2, hi = 2, one = 1;
    CHECK_REL(tvsim__kpi_limit_time(0, 4, 1, &lo, &hi, &one), 2.0, 1e-12,
              "a segment from -limit past +limit");
    /* A 0/1 flag with limit 1/2 switches midway: 0,1,1,0 at 0..3 gives 2. */
    double flag[4] = {0, 1, 1, 0}, half = 0.5;
    total = 0.0;
    for (int i = 0; i < 3; i++)
        total += tvsim__kpi_limit_time(i, i + 1, 1, &flag[i], &flag[i + 1], &half);
    CHECK_REL(total, 2.0, 1e-12, "a flag switches midway between samples");
    CHECK(tvsim__kpi_limit_time(1, 1, 1, &hi, &hi, &one) == 0.0, "zero-length segment");
}

/* The straightforward reference: every time a signal meets a limit splits the
 * segment; a piece is at the limit when any signal is at its midpoint. */
static double limit_time_reference(double t0, double t1, int n, const double *a, const double *b,
                                   const double *limit)
{
    if (!(t1 > t0)) return 0.0;
    double cut[2 + 4 * 32];
    int m = 0;
    cut[m++] = 0.0;
    cut[m++] = 1.0;
    for (int k = 0; k < n; k++)
        for (int side = -1; side <= 1; side += 2) {
            double level = side * fmax(limit[k], 0.0);
            if (b[k] != a[k]) {
                double s = (level - a[k]) / (b[k] - a[k]);
                if (s > 0.0 && s < 1.0) cut[m++] = s;
            }
        }
    for (int i = 1; i < m; i++) /* sort the cuts */
        for (int j = i; j > 0 && cut[j - 1] > cut[j]; j--) {
            double c = cut[j];
            cut[j] = cut[j - 1];
            cut[j - 1] = c;
        }
    double covered = 0.0;
    for (int i = 1; i < m; i++) {
        double s = 0.5 * (cut[i - 1] + cut[i]);
        int at = 0;
        for (int k = 0; k < n; k++)
            at |= fabs(a[k] + (b[k] - a[k]) * s) >= fmax(limit[k], 0.0);
        if (at) covered += cut[i] - cut[i - 1];
    }
    return covered * (t1 - t0);
}

/* Uniform in [lo, hi) from a fixed-seed generator (the test is repeatable). */
static double uniform(unsigned long long *state, double lo, double hi)
{
    *state = *state * 6364136223846793005ull + 1442695040888963407ull;
    return lo + (hi - lo) * (double)(*state >> 11) / 9007199254740992.0;
}

static void test_limit_time_reference(void)
{
    /* Hand-made cases: overlapping and touching spans, a signal through both
     * limits, a signal exactly at its limit, many actuators, zero length. */
    struct {
        const char *what;
        int n;
        double a[16], b[16], limit[16];
    } cases[] = {
        {"overlapping spans", 2, {0.0, 3.0}, {3.0, 0.0}, {1.0, 1.0}},
        {"touching spans", 2, {0.0, 2.0}, {2.0, 0.0}, {1.0, 1.0}},
        {"disjoint spans", 2, {0.0, 4.0}, {4.0, 0.0}, {3.0, 3.0}},
        {"both limits in one segment", 1, {-3.0}, {3.0}, {1.0}},
        {"both limits, falling", 1, {2.0}, {-5.0}, {1.5}},
        {"at the limit throughout", 1, {1.0}, {1.0}, {1.0}},
        {"at the limit at one end", 1, {0.0}, {1.0}, {1.0}},
        {"inside the band", 3, {0.1, -0.2, 0.3}, {0.2, -0.1, 0.0}, {1.0, 1.0, 1.0}},
        {"a zero limit", 1, {0.0}, {0.0}, {0.0}},
        {"a negative limit", 1, {0.5}, {-0.5}, {-1.0}},
        {"one inside another", 2, {-4.0, 0.0}, {4.0, 1.5}, {1.0, 1.0}},
        {"many actuators",
         16,
         {0.0, 1.0, 2.0, 3.0, -1.0, -2.0, -3.0, 0.5, 0.0, 1.0, 2.0, 3.0, -1.0, -2.0, -3.0, 0.5},
         {3.0, 2.0, 1.0, 0.0, -3.0, 2.0, 3.0, -0.5, 1.0, -1.0, 0.0, 2.5, 1.0, -2.5, 0.0, 4.0},
         {2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 3.5, 1.5, 1.0, 2.0, 3.0, 2.0, 2.9, 3.9}},
    };
    for (size_t c = 0; c < sizeof cases / sizeof cases[0]; c++) {
        double got =
            tvsim__kpi_limit_time(1.0, 3.0, cases[c].n, cases[c].a, cases[c].b, cases[c].limit);
        double want =
            limit_time_reference(1.0, 3.0, cases[c].n, cases[c].a, cases[c].b, cases[c].limit);
        CHECK_NEAR(got, want, 1e-12, cases[c].what);
        CHECK(tvsim__kpi_limit_time(2.0, 2.0, cases[c].n, cases[c].a, cases[c].b, cases[c].limit) ==
                  0.0,
              "%s: a segment of zero length", cases[c].what);
    }
    /* Random segments, 1 to 16 signals each, many near their limits. */
    unsigned long long state = 15;
    int agree = 0, trials = 20000;
    for (int i = 0; i < trials; i++) {
        int n = 1 + (int)uniform(&state, 0.0, 16.0);
        double a[16], b[16], limit[16];
        for (int k = 0; k < n; k++) {
            limit[k] = uniform(&state, 0.0, 2.0);
            a[k] = uniform(&state, -2.5, 2.5);
            b[k] = uniform(&state, 0.0, 1.0) < 0.1 ? a[k] : uniform(&state, -2.5, 2.5);
        }
        double t0 = uniform(&state, 0.0, 10.0), dt = uniform(&state, 0.0, 0.01);
        double got = tvsim__kpi_limit_time(t0, t0 + dt, n, a, b, limit);
        double want = limit_time_reference(t0, t0 + dt, n, a, b, limit);
        agree += fabs(got - want) <= 1e-12 * dt + 1e-300;
    }
    CHECK(agree == trials, "random segments: %d of %d agree with the reference", agree, trials);
}

int main(void)
{
    test_sine();
    test_piecewise_linear();
    test_limit_time();
    test_limit_time_reference();
    return tu_finish();
}
