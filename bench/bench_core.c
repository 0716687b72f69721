/* bench/run: real-time factor of a 10 s step steer of the full vehicle model,
 * with the in-wheel driveline and with the NTU driveline, and CVODE's
 * statistics. Prints figures; asserts nothing. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "tvsim/tvsim.h"

static const char *const cases[][2] = {
    {"in-wheel, generic sedan",
     "{\"vehicle\":\"generic_sedan\",\"duration\":10,\"driveline\":{\"mechanism\":\"in_wheel\"},"
     "\"driver\":{\"initial_speed\":22.2,\"steer\":[[0,0],[1,0],[1.1,0.03]],\"drive_torque\":200}"
     "}"},
    {"NTU (friction brake), Toyota New EV",
     "{\"vehicle\":\"toyota_new_ev\",\"duration\":10,\"driveline\":{\"mechanism\":\"ntu\","
     "\"params\":{\"brake_model\":\"friction\",\"case_inertia\":0.1}},"
     "\"driver\":{\"initial_speed\":16.7,\"steer\":[[0,0],[1,0],[1.1,0.03]],\"drive_torque\":8},"
     "\"actuators\":{\"tv_brake\":[[0,0],[2,0],[2.1,20]]}}"},
};

static double now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

int main(int argc, char **argv)
{
    double rates[] = {50.0, 100.0};
    int reps = argc > 1 ? atoi(argv[1]) : 50;
    printf("tvsim core benchmark: 10 s step steer, %d runs each, one core\n", reps);
    printf("%-38s %8s %12s %10s %8s %8s %6s %8s\n", "driveline", "rate Hz", "RT factor", "ms/run",
           "steps", "rhs", "jac", "switches");
    for (size_t c = 0; c < sizeof cases / sizeof cases[0]; c++)
        for (size_t r = 0; r < sizeof rates / sizeof rates[0]; r++) {
            tvsim_scenario *sc;
            tvsim_error err;
            if (tvsim_scenario_parse(cases[c][1], strlen(cases[c][1]), &sc, &err) != TVSIM_OK) {
                printf("bad scenario: %s\n", err.message);
                return 1;
            }
            tvsim_scenario_set_sample_rate(sc, rates[r]);
            size_t width = 0;
            double *buf = NULL;
            tvsim_solver_stats st = {0};
            double t0 = now();
            for (int k = 0; k < reps; k++) {
                tvsim_session *s;
                tvsim_session_create(sc, &s, &err);
                if (!buf) {
                    width = tvsim_session_channel_count(s);
                    buf = malloc(sizeof(double) * width * TVSIM_SAMPLE_BUFFER);
                }
                while (tvsim_session_time(s) < 10.0 || tvsim_session_pending(s)) {
                    if (tvsim_session_advance(s, 10.0) != TVSIM_OK) break;
                    tvsim_session_read(s, buf, TVSIM_SAMPLE_BUFFER);
                }
                tvsim_session_stats(s, &st);
                tvsim_session_free(s);
            }
            double wall = (now() - t0) / reps;
            printf("%-38s %8.0f %12.0f %10.3f %8ld %8ld %6ld %8ld\n", cases[c][0], rates[r],
                   10.0 / wall, wall * 1e3, st.steps, st.rhs_evals, st.jac_evals, st.mode_switches);
            free(buf);
            tvsim_scenario_free(sc);
        }
    return 0;
}
