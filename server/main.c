/* tvsim: the command line. `tvsim run`, `validate`, `presets`, and `serve`
 * (the server, in serve_*.c). Exit codes: 0 success, 2 invalid scenario or
 * bad arguments, 3 simulation failure. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "tvsim/tvsim.h"

#define EXIT_INVALID 2
#define EXIT_SIMFAIL 3

/* Defined by the server (serve_*.c) when it is built in; weak so the CLI
 * links without it. */
int tvsim_serve_main(int argc, char **argv) __attribute__((weak));

static void usage(FILE *f)
{
    fputs("usage: tvsim run SCENARIO.json [--out FILE] [--format csv|json] [--rate HZ]\n"
          "                                [--kpi] [--summary]\n"
          "       tvsim validate SCENARIO.json\n"
          "       tvsim presets\n"
          "       tvsim serve [--host H] [--port P] [--workers N] [--data-dir DIR] ...\n"
          "\n"
          "run       simulate a scenario and write its channels (CSV to stdout by default);\n"
          "          --kpi prints one JSON object of KPIs instead, --summary a short summary\n"
          "validate  check a scenario; prints \"ok\" or the error with its JSON path\n"
          "presets   the built-in vehicles, tyres and mechanisms as JSON\n"
          "serve     start the WebSocket/REST server and the dashboard\n"
          "exit codes: 0 success, 2 invalid scenario or arguments, 3 simulation failure\n",
          f);
}

static int load(const char *path, tvsim_scenario **sc)
{
    tvsim_error err = {0};
    int rc = tvsim_scenario_load(path, sc, &err);
    if (rc != TVSIM_OK) {
        fprintf(stderr, "tvsim: %s: %s\n", path, err.message[0] ? err.message : tvsim_strerror(rc));
        return EXIT_INVALID;
    }
    return 0;
}

typedef enum { FORMAT_CSV, FORMAT_JSON } output_format;

typedef struct run_options {
    const char *scenario;
    const char *out;
    output_format format;
    double rate;
    int kpi;
    int summary;
} run_options;

static int parse_run_args(int argc, char **argv, run_options *o)
{
    memset(o, 0, sizeof *o);
    for (int i = 2; i < argc; i++) {
        const char *a = argv[i];
        if (strcmp(a, "--out") == 0 && i + 1 < argc) {
            o->out = argv[++i];
        } else if (strcmp(a, "--format") == 0 && i + 1 < argc) {
            const char *f = argv[++i];
            if (strcmp(f, "csv") == 0)
                o->format = FORMAT_CSV;
            else if (strcmp(f, "json") == 0)
                o->format = FORMAT_JSON;
            else {
                fprintf(stderr, "tvsim: --format must be csv or json, got \"%s\"\n", f);
                return -1;
            }
        } else if (strcmp(a, "--rate") == 0 && i + 1 < argc) {
            char *end;
            o->rate = strtod(argv[++i], &end);
            if (*end || !isfinite(o->rate) || !(o->rate > 0) || o->rate > 1e5) {
                fprintf(stderr, "tvsim: --rate must be a number in (0, 100000] Hz, got \"%s\"\n",
                        argv[i]);
                return -1;
            }
        } else if (strcmp(a, "--kpi") == 0) {
            o->kpi = 1;
        } else if (strcmp(a, "--summary") == 0) {
            o->summary = 1;
        } else if (a[0] == '-') {
            fprintf(stderr, "tvsim: unknown option \"%s\"\n", a);
            return -1;
        } else if (!o->scenario) {
            o->scenario = a;
        } else {
            fprintf(stderr, "tvsim: unexpected argument \"%s\"\n", a);
            return -1;
        }
    }
    if (!o->scenario) {
        fprintf(stderr, "tvsim: run needs a scenario file\n");
        return -1;
    }
    return 0;
}

static void write_header(FILE *f, const tvsim_session *s, output_format format)
{
    size_t n = tvsim_session_channel_count(s);
    if (format == FORMAT_CSV) {
        for (size_t i = 0; i < n; i++)
            fprintf(f, "%s%s", i ? "," : "", tvsim_session_channel_name(s, i));
        fputc('\n', f);
        return;
    }
    fputs("{\"channels\": [", f);
    for (size_t i = 0; i < n; i++)
        fprintf(f, "%s\"%s\"", i ? ", " : "", tvsim_session_channel_name(s, i));
    fputs("],\n \"units\": [", f);
    for (size_t i = 0; i < n; i++)
        fprintf(f, "%s\"%s\"", i ? ", " : "", tvsim_session_channel_unit(s, i));
    fputs("],\n \"data\": [", f);
}

static void write_rows(FILE *f, const double *buf, size_t rows, size_t width, output_format format,
                       long *written)
{
    for (size_t r = 0; r < rows; r++) {
        const double *row = &buf[r * width];
        if (format == FORMAT_JSON) fputs(*written ? ",\n  [" : "\n  [", f);
        for (size_t i = 0; i < width; i++)
            fprintf(f, "%s%.10g", i ? "," : "", isfinite(row[i]) ? row[i] : 0.0);
        fputs(format == FORMAT_JSON ? "]" : "\n", f);
        (*written)++;
    }
}

static void print_summary(FILE *f, const tvsim_scenario *sc, const tvsim_session *s,
                          const double *last, const char *kpi)
{
    fprintf(f, "scenario   %s (%s mode), %.3g s simulated, %zu channels\n", tvsim_scenario_name(sc),
            tvsim_scenario_mode(sc), tvsim_session_time(s), tvsim_session_channel_count(s));
    static const char *const show[] = {"vx",         "yaw_rate",    "beta",        "ay",
                                       "omega_left", "omega_right", "torque_left", "torque_right"};
    for (size_t i = 0; i < sizeof show / sizeof show[0]; i++) {
        int c = tvsim_session_channel_index(s, show[i]);
        if (c >= 0)
            fprintf(f, "final %-12s %12.5g %s\n", show[i], last[c],
                    tvsim_session_channel_unit(s, (size_t)c));
    }
    tvsim_solver_stats st;
    tvsim_session_stats(s, &st);
    fprintf(f,
            "solver     %ld steps, %ld rhs evaluations, %ld jacobians, %ld stick/slip switches\n",
            st.steps, st.rhs_evals, st.jac_evals, st.mode_switches);
    fprintf(f, "kpi        %s\n", kpi);
}

static int cmd_run(int argc, char **argv)
{
    run_options o;
    if (parse_run_args(argc, argv, &o) != 0) {
        usage(stderr);
        return EXIT_INVALID;
    }
    tvsim_scenario *sc = NULL;
    if (load(o.scenario, &sc)) return EXIT_INVALID;
    if (o.rate > 0) tvsim_scenario_set_sample_rate(sc, o.rate);
    tvsim_session *s = NULL;
    tvsim_error err = {0};
    if (tvsim_session_create(sc, &s, &err) != TVSIM_OK) {
        fprintf(stderr, "tvsim: %s: %s\n", o.scenario, err.message);
        tvsim_scenario_free(sc);
        return EXIT_INVALID;
    }
    FILE *out = stdout;
    int write_data = !o.kpi && !o.summary;
    if (o.out) {
        out = fopen(o.out, "w");
        if (!out) {
            fprintf(stderr, "tvsim: cannot write %s\n", o.out);
            tvsim_session_free(s);
            tvsim_scenario_free(sc);
            return EXIT_INVALID;
        }
        write_data = 1;
    }
    size_t width = tvsim_session_channel_count(s);
    double *buf = malloc(sizeof(double) * width * TVSIM_SAMPLE_BUFFER);
    double *last = calloc(width, sizeof(double));
    tvsim_kpi *kpi = tvsim_kpi_create(s);
    int rc = 0;
    long written = 0;
    if (!buf || !last || !kpi) {
        fprintf(stderr, "tvsim: out of memory\n");
        rc = EXIT_SIMFAIL;
    }
    if (!rc && write_data) write_header(out, s, o.format);
    double t_end = tvsim_scenario_duration(sc);
    while (!rc) {
        int a = tvsim_session_advance(s, t_end);
        size_t n = tvsim_session_read(s, buf, TVSIM_SAMPLE_BUFFER);
        tvsim_kpi_add(kpi, buf, n);
        if (n) memcpy(last, &buf[(n - 1) * width], sizeof(double) * width);
        if (write_data) write_rows(out, buf, n, width, o.format, &written);
        if (a != TVSIM_OK) {
            fprintf(stderr, "tvsim: %s: simulation failed: %s\n", o.scenario,
                    tvsim_session_error(s) ? tvsim_session_error(s) : tvsim_strerror(a));
            rc = EXIT_SIMFAIL;
        } else if (tvsim_session_time(s) >= t_end && tvsim_session_pending(s) == 0) {
            break;
        }
    }
    if (write_data && o.format == FORMAT_JSON) fputs("\n ]}\n", out);
    if (!rc) {
        char *k = tvsim_kpi_json(kpi, s);
        if (o.kpi) printf("%s\n", k ? k : "{}");
        if (o.summary) print_summary(stdout, sc, s, last, k ? k : "{}");
        free(k);
    }
    if (out != stdout && fclose(out) != 0 && !rc) {
        fprintf(stderr, "tvsim: error writing %s\n", o.out);
        rc = EXIT_SIMFAIL;
    }
    tvsim_kpi_free(kpi);
    free(buf);
    free(last);
    tvsim_session_free(s);
    tvsim_scenario_free(sc);
    return rc;
}

int main(int argc, char **argv)
{
    if (argc < 2) {
        usage(stderr);
        return EXIT_INVALID;
    }
    const char *cmd = argv[1];
    if (strcmp(cmd, "run") == 0) return cmd_run(argc, argv);
    if (strcmp(cmd, "validate") == 0) {
        if (argc != 3) {
            usage(stderr);
            return EXIT_INVALID;
        }
        tvsim_scenario *sc = NULL;
        if (load(argv[2], &sc)) return EXIT_INVALID;
        printf("ok: %s (%s mode, %.6g s)\n", tvsim_scenario_name(sc), tvsim_scenario_mode(sc),
               tvsim_scenario_duration(sc));
        tvsim_scenario_free(sc);
        return 0;
    }
    if (strcmp(cmd, "presets") == 0) {
        char *p = tvsim_presets_json();
        if (!p) return EXIT_SIMFAIL;
        printf("%s\n", p);
        free(p);
        return 0;
    }
    if (strcmp(cmd, "serve") == 0) {
        if (!tvsim_serve_main) {
            fprintf(stderr, "tvsim: this build has no server\n");
            return EXIT_INVALID;
        }
        return tvsim_serve_main(argc - 1, argv + 1);
    }
    if (strcmp(cmd, "--help") == 0 || strcmp(cmd, "-h") == 0 || strcmp(cmd, "help") == 0) {
        usage(stdout);
        return 0;
    }
    fprintf(stderr, "tvsim: unknown command \"%s\"\n", cmd);
    usage(stderr);
    return EXIT_INVALID;
}
