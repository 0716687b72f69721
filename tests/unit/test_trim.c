/* The trimmed start (docs/scenario.md "Initial state"):
 * 1. Every bundled scenario of a car that starts straight is trimmed: at
 *    t = 0 each link speed grows with the car's speed (w'/w = vx'/vx), the
 *    filtered accelerations equal the accelerations, the relaxed slips their
 *    slips; a steered start, the rig and the single-track model are not.
 * 2. The trim is where the free-rolling start settles: driven hard from
 *    t = 0, the trimmed car's wheel slip holds from the first sample, and
 *    the free-rolling car's slip and a_x reach the trimmed car's once its
 *    start-up transient is over (6 load-transfer time constants, 0.3 s).
 * 3. A wheel that cannot carry its torque at t = 0 has no trim: the run
 *    starts free rolling, every wheel at v/r. */
#include <math.h>

#include <nvector/nvector_serial.h>

#include "session.h"
#include "testutil.h"

typedef struct bundled_counts {
    int trimmed, straight_untrimmed, other;
} bundled_counts;

static void check_bundled(const char *path, const char *name, void *ctx)
{
    bundled_counts *count = ctx;
    tvsim_scenario *sc;
    tvsim_session *s;
    if (tu_open_file(path, name, &sc, &s) != 0) return;
    const double *y = N_VGetArrayPointer(s->y);
    double ydot[128];
    tvsim__eval ev;
    tvsim__model_eval(s, 0.0, y, &ev, ydot);
    int two_track = sc->mode == TVSIM__MODE_VEHICLE && sc->body == TVSIM__BODY_TWO_TRACK;
    int straight =
        two_track && ev.steer[0] == 0.0 && ev.steer[1] == 0.0 && sc->initial_speed >= 1.0;
    if (!straight) {
        CHECK(s->trim_iterations == 0, "%s: not a straight start, no trim (%d)", name,
              s->trim_iterations);
        count->other++;
    } else if (s->trim_iterations > 0) {
        count->trimmed++;
        CHECK(s->trim_iterations <= 6, "%s: trimmed in %d Newton iterations", name,
              s->trim_iterations);
        double growth = ydot[s->i_body + 3] / y[s->i_body + 3], worst = 0.0;
        for (int i = 0; i < s->dl.n; i++) {
            double w = y[s->i_omega + i];
            if (fabs(w) > 1.0) worst = fmax(worst, fabs(ydot[s->i_omega + i] / w - growth));
        }
        CHECK(worst <= 1e-8, "%s: every link speed grows with vx at t = 0 (%.3g 1/s off)", name,
              worst);
        double filters = fmax(fabs(ev.ax - y[s->i_body + 6]), fabs(ev.ay - y[s->i_body + 7]));
        CHECK(filters <= 1e-9, "%s: filtered accelerations at a_x, a_y (%.3g m/s^2 off)", name,
              filters);
        double relax = 0.0;
        for (int k = 0; k < 4 * (s->relax_long + s->relax_lat); k++)
            relax = fmax(relax, fabs(ydot[s->i_relax + k]));
        CHECK(relax <= 1e-9, "%s: relaxed slips at their slips (rate %.3g)", name, relax);
    } else {
        CHECK(0, "%s: a straight start that did not trim (%d)", name, s->trim_iterations);
        count->straight_untrimmed++;
    }
    tvsim_session_free(s);
    tvsim_scenario_free(sc);
}

/* A 0.3 s straight run of the generic sedan with four in-wheel motors
 * driving 600 N*m in all from t = 0, at 1 kHz. */
static tu_run drive_off(const char *trim, const char *relax)
{
    return tu_run_jsonf(
        "{\"vehicle\":{\"preset\":\"generic_sedan\",\"tire\":{\"relaxation_lat\":%s}},"
        "\"duration\":0.3,\"output\":{\"rate\":1000},"
        "\"driveline\":{\"mechanism\":\"in_wheel\"},"
        "\"driver\":{\"initial_speed\":22.2,\"initial_trim\":%s,\"drive_torque\":600}}",
        relax, trim);
}

static void settles_to_trim(void)
{
    const char *relax[] = {"0", "0.3"};
    for (int k = 0; k < 2; k++) {
        tu_run trim = drive_off("true", relax[k]), free_rolling = drive_off("false", relax[k]);
        double k0 = tu_at(&trim, "kappa_rl", 0.0);
        CHECK(k0 > 1e-4, "relaxation %s: driven rear wheel starts slipping: kappa %.3g", relax[k],
              k0);
        double drift = 0.0;
        for (double t = 0.0; t <= 0.05; t += 0.001)
            drift = fmax(drift, fabs(tu_at(&trim, "kappa_rl", t) - k0));
        CHECK(drift <= 1e-3 * k0, "relaxation %s: trimmed slip holds: moves %.3g of %.3g", relax[k],
              drift, k0);
        CHECK(tu_at(&free_rolling, "kappa_rl", 0.0) == 0.0 &&
                  tu_at(&free_rolling, "omega_rl", 0.0) == 22.2 / 0.31,
              "relaxation %s: free rolling starts at v/r, no slip (omega %.17g)", relax[k],
              tu_at(&free_rolling, "omega_rl", 0.0));
        double kf = tu_last(&free_rolling, "kappa_rl"), kt = tu_last(&trim, "kappa_rl");
        double axf = tu_last(&free_rolling, "ax"), axt = tu_last(&trim, "ax");
        CHECK(fabs(kf - kt) <= 0.005 * kt && fabs(axf - axt) <= 0.005 * fabs(axt),
              "relaxation %s: free rolling settles to the trim by 0.3 s: kappa %.6g vs %.6g, "
              "ax %.6g vs %.6g",
              relax[k], kf, kt, axf, axt);
        tu_free(&trim);
        tu_free(&free_rolling);
    }
}

static void no_trim_without_grip(void)
{
    /* 8,000 N*m at the wheels on mu 0.1: no slip carries it. */
    tu_run r =
        tu_run_jsonf("{\"vehicle\":\"generic_sedan\",\"duration\":0.01,\"road\":{\"mu\":0.1},"
                     "\"driveline\":{\"mechanism\":\"in_wheel\"},"
                     "\"driver\":{\"initial_speed\":20,\"drive_torque\":8000}}");
    CHECK(r.session->trim_iterations == -1, "no trim without grip (%d)",
          r.session->trim_iterations);
    CHECK(tu_at(&r, "omega_fl", 0.0) == 20.0 / 0.31 && tu_at(&r, "kappa_fl", 0.0) == 0.0,
          "it starts free rolling: omega %.17g", tu_at(&r, "omega_fl", 0.0));
    tu_free(&r);
}

int main(void)
{
    bundled_counts count = {0};
    int n = tu_each_bundled(check_bundled, &count);
    CHECK(n >= 20, "bundled scenarios found (%d)", n);
    CHECK(count.trimmed >= 8 && count.other >= 3,
          "trimmed %d bundled scenarios, %d start otherwise (steered, rig, single-track)",
          count.trimmed, count.other);
    settles_to_trim();
    no_trim_without_grip();
    return tu_finish();
}
