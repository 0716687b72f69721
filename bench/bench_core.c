/* bench/run: real-time factor of a step steer of the full vehicle model, with
 * the in-wheel driveline and with the NTU driveline, at 100 Hz and 1 kHz
 * output, with CVODE's statistics and the cost per output sample. Prints
 * figures and optionally writes them as JSON (bench/README.md); asserts nothing.
 *
 * usage: tvsim_bench [--runs N] [--duration S] [--json FILE] [--label L]
 *                    [--case ID] [--rate HZ] [--free-rolling] [RUNS]
 * --case and --rate keep one driveline or one output rate (to profile one);
 * --free-rolling starts every case free rolling instead of trimmed
 * (driver.initial_trim false, docs/scenario.md "Initial state"), as every
 * run started before the trim. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "tvsim/tvsim.h"

/* %g is replaced by the run's duration (s), %s by the driver's initial_trim member. */
static const struct {
    const char *id, *name, *json;
} cases[] = {
    {"in_wheel", "in-wheel, generic sedan",
     "{\"vehicle\":\"generic_sedan\",\"duration\":%g,\"driveline\":{\"mechanism\":\"in_wheel\"},"
     "\"driver\":{%s\"initial_speed\":22.2,\"steer\":[[0,0],[1,0],[1.1,0.03]],\"drive_torque\":200}"
     "}"},
    {"ntu", "NTU (friction brake), Toyota New EV",
     "{\"vehicle\":\"toyota_new_ev\",\"duration\":%g,\"driveline\":{\"mechanism\":\"ntu\","
     "\"params\":{\"brake_model\":\"friction\",\"case_inertia\":0.1}},"
     "\"driver\":{%s\"initial_speed\":16.7,\"steer\":[[0,0],[1,0],[1.1,0.03]],\"drive_torque\":8},"
     "\"actuators\":{\"tv_brake\":[[0,0],[2,0],[2.1,20]]}}"},
};

static const double rates_hz[] = {100.0, 1000.0};

static double now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

/* CPU time of this process: on a shared, loaded machine the per-core figure. */
static double cpu_now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

/* The label goes into a JSON string: keep only characters that need no escape. */
static void json_safe(char *s)
{
    for (; *s; s++)
        if (*s == '"' || *s == '\\' || (unsigned char)*s < 0x20) *s = '_';
}

int main(int argc, char **argv)
{
    int reps = 50;
    double duration_s = 10.0;
    const char *json_path = NULL;
    char label[128] = "unlabelled";
    const char *only_case = NULL;
    double only_rate = 0.0;
    const char *trim = "";
    for (int i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "--runs") && i + 1 < argc)
            reps = atoi(argv[++i]);
        else if (!strcmp(argv[i], "--duration") && i + 1 < argc)
            duration_s = strtod(argv[++i], NULL);
        else if (!strcmp(argv[i], "--json") && i + 1 < argc)
            json_path = argv[++i];
        else if (!strcmp(argv[i], "--label") && i + 1 < argc)
            snprintf(label, sizeof label, "%s", argv[++i]);
        else if (!strcmp(argv[i], "--case") && i + 1 < argc)
            only_case = argv[++i];
        else if (!strcmp(argv[i], "--rate") && i + 1 < argc)
            only_rate = strtod(argv[++i], NULL);
        else if (!strcmp(argv[i], "--free-rolling"))
            trim = "\"initial_trim\":false,";
        else if (argv[i][0] != '-')
            reps = atoi(argv[i]);
        else {
            fprintf(stderr,
                    "usage: tvsim_bench [--runs N] [--duration S] [--json FILE] [--label L] "
                    "[--case in_wheel|ntu] [--rate HZ] [--free-rolling]\n");
            return 2;
        }
    }
    if (reps < 1 || !(duration_s > 0.0)) {
        fprintf(stderr, "tvsim_bench: --runs must be >= 1 and --duration > 0\n");
        return 2;
    }
    json_safe(label);
    FILE *js = NULL;
    if (json_path) {
        js = fopen(json_path, "w");
        if (!js) {
            perror(json_path);
            return 1;
        }
        fprintf(js,
                "{\n  \"label\": \"%s\",\n  \"duration_s\": %.17g,\n  \"runs\": %d,\n"
                "  \"cases\": [",
                label, duration_s, reps);
    }
    printf("tvsim core benchmark: %g s step steer, %d runs each, one core%s\n", duration_s, reps,
           trim[0] ? ", free rolling at t = 0" : "");
    printf("%-36s %7s %10s %9s %9s %9s %7s %8s %5s %7s %8s %7s %6s\n", "driveline", "rate Hz",
           "RT factor", "RT (CPU)", "ms/run", "us/sample", "steps", "rhs", "jac", "reinits",
           "switches", "out ev", "exact");
    int first = 1;
    for (size_t c = 0; c < sizeof cases / sizeof cases[0]; c++)
        for (size_t r = 0; r < sizeof rates_hz / sizeof rates_hz[0]; r++) {
            if ((only_case && strcmp(only_case, cases[c].id)) ||
                (only_rate > 0 && only_rate != rates_hz[r]))
                continue;
            char text[1024];
            snprintf(text, sizeof text, cases[c].json, duration_s, trim);
            tvsim_scenario *sc;
            tvsim_error err;
            if (tvsim_scenario_parse(text, strlen(text), &sc, &err) != TVSIM_OK) {
                printf("bad scenario: %s\n", err.message);
                return 1;
            }
            tvsim_scenario_set_sample_rate(sc, rates_hz[r]);
            size_t width = 0;
            double *buf = NULL;
            tvsim_solver_stats st = {0};
            long samples = 0;
            double t0 = now(), c0 = cpu_now();
            for (int k = 0; k < reps; k++) {
                tvsim_session *s;
                if (tvsim_session_create(sc, &s, &err) != TVSIM_OK) {
                    printf("session: %s\n", err.message);
                    return 1;
                }
                if (!buf) {
                    width = tvsim_session_channel_count(s);
                    buf = malloc(sizeof(double) * width * TVSIM_SAMPLE_BUFFER);
                    if (!buf) return 1;
                }
                samples = 0;
                /* The samples go straight into buf (as `tvsim run` reads them). */
                while (tvsim_session_time(s) < duration_s || tvsim_session_pending(s)) {
                    size_t got = 0;
                    int rc =
                        tvsim_session_advance_read(s, duration_s, buf, TVSIM_SAMPLE_BUFFER, &got);
                    samples += (long)got;
                    if (rc != TVSIM_OK) break;
                }
                tvsim_session_stats(s, &st);
                tvsim_session_free(s);
            }
            double wall = (now() - t0) / reps; /* s per run */
            double cpu = (cpu_now() - c0) / reps;
            /* Whole run (solver and sampling) divided by the samples it produced. */
            double us_per_sample = samples > 0 ? wall * 1e6 / samples : 0.0;
            printf("%-36s %7.0f %10.0f %9.0f %9.3f %9.3f %7ld %8ld %5ld %7ld %8ld %7ld %6ld\n",
                   cases[c].name, rates_hz[r], duration_s / wall, duration_s / cpu, wall * 1e3,
                   us_per_sample, st.steps, st.rhs_evals, st.jac_evals, st.reinits,
                   st.mode_switches, st.output_evals, st.exact_steps);
            if (js) {
                fprintf(js,
                        "%s\n    {\"driveline\": \"%s\", \"name\": \"%s\", \"rate_hz\": %.17g, "
                        "\"channels\": %zu, \"samples\": %ld,\n"
                        "     \"rt_factor\": %.6g, \"rt_factor_cpu\": %.6g, \"ms_per_run\": %.6g, "
                        "\"us_per_sample\": %.6g,\n"
                        "     \"cvode\": {\"steps\": %ld, \"rhs_evals\": %ld, \"jac_evals\": %ld, "
                        "\"lin_setups\": %ld, \"nonlin_iters\": %ld, \"error_fails\": %ld, "
                        "\"root_evals\": %ld, \"reinits\": %ld, \"mode_switches\": %ld, "
                        "\"output_evals\": %ld, \"exact_steps\": %ld}}",
                        first ? "" : ",", cases[c].id, cases[c].name, rates_hz[r], width, samples,
                        duration_s / wall, duration_s / cpu, wall * 1e3, us_per_sample, st.steps,
                        st.rhs_evals, st.jac_evals, st.lin_setups, st.nonlin_iters, st.error_fails,
                        st.root_evals, st.reinits, st.mode_switches, st.output_evals,
                        st.exact_steps);
                first = 0;
            }
            free(buf);
            tvsim_scenario_free(sc);
        }
    if (js) {
        fprintf(js, "\n  ]\n}\n");
        if (fclose(js) != 0) {
            perror(json_path);
            return 1;
        }
        printf("wrote %s\n", json_path);
    }
    return 0;
}
