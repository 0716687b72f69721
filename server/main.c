/* tvsim: the command line. `tvsim run`, `validate`, `presets`, and `serve`
 * (the server, in serve_*.c). Exit codes: 0 success, 2 invalid scenario or
 * bad arguments, 3 simulation failure. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cmd_report.h"
#include "cmd_tire.h"
#include "out.h"
#include "tvsim/tir.h"
#include "tvsim/tvsim.h"

#define EXIT_INVALID 2
#define EXIT_SIMFAIL 3

/* Defined by the server (serve_*.c) when it is built in; weak so the CLI
 * links without it. */
int tvsim_serve_main(int argc, char **argv) __attribute__((weak));
int tvsim_worker_main(int argc, char **argv) __attribute__((weak));
/* `tvsim fmu` (cmd_fmu.c). */
int tvsim__fmu_main(int argc, char **argv);

static void usage(FILE *f)
{
    fputs(
        "usage: tvsim run SCENARIO.json [--out FILE] [--format csv|json|mat] [--rate HZ]\n"
        "                                [--channels A,B,...] [--units-row] [--mat-version 5|7.3]\n"
        "                                [--kpi] [--summary]\n"
        "       tvsim fmu SCENARIO.json -o NAME.fmu\n"
        "       tvsim validate SCENARIO.json\n"
        "       tvsim presets\n"
        "       tvsim tire FILE.tir [--fz N,N,...] [--kappa A:STEP:B] [--alpha A:STEP:B]\n"
        "                           [--format csv|json]\n"
        "       tvsim report --out DIR [--scenarios DIR]\n"
        "       tvsim schema\n"
        "       tvsim serve [--host H] [--port P] [--workers N] [--data-dir DIR] ...\n"
        "       tvsim worker --store URI [--workers N]\n"
        "       tvsim --version\n"
        "\n"
        "run       simulate a scenario and write its channels (CSV to stdout by default);\n"
        "          --kpi prints one JSON object of KPIs instead, --summary a short summary;\n"
        "          --format mat writes a MAT-file (needs --out), --units-row adds a CSV row of "
        "units\n"
        "fmu       export the scenario as an FMI 2.0 Co-Simulation FMU\n"
        "validate  check a scenario; prints \"ok\" or the error with its JSON path\n"
        "presets   the built-in vehicles, tyres and mechanisms as JSON\n"
        "tire      a Magic Formula tyre from a .tir file: fz,kappa,alpha,fx,fy (ISO-W signs)\n"
        "report    run the seed-paper scenarios and write DIR/index.html, the validation report\n"
        "          (exit 1 when a figure fails)\n"
        "schema    the JSON Schema of scenario documents (for editors and tools)\n"
        "serve     start the WebSocket/REST server and the dashboard\n"
        "worker    run batch runs from a shared job store (docs/deploy.md)\n"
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

typedef enum { FORMAT_CSV, FORMAT_JSON, FORMAT_MAT } output_format;

typedef struct run_options {
    const char *scenario;
    const char *out;
    output_format format;
    double rate;
    int kpi;
    int summary;
    const char *channels; /* comma-separated selection, NULL for all */
    int units_row;
    int mat_version; /* 5 or 73 */
} run_options;

static int parse_run_args(int argc, char **argv, run_options *o)
{
    memset(o, 0, sizeof *o);
    o->mat_version = 5;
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
            else if (strcmp(f, "mat") == 0)
                o->format = FORMAT_MAT;
            else {
                fprintf(stderr, "tvsim: --format must be csv, json or mat, got \"%s\"\n", f);
                return -1;
            }
        } else if (strcmp(a, "--channels") == 0 && i + 1 < argc) {
            o->channels = argv[++i];
        } else if (strcmp(a, "--units-row") == 0) {
            o->units_row = 1;
        } else if (strcmp(a, "--mat-version") == 0 && i + 1 < argc) {
            const char *v = argv[++i];
            if (strcmp(v, "5") == 0)
                o->mat_version = 5;
            else if (strcmp(v, "7.3") == 0)
                o->mat_version = 73;
            else {
                fprintf(stderr, "tvsim: --mat-version must be 5 or 7.3, got \"%s\"\n", v);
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
    if (o->format == FORMAT_MAT && !o->out) {
        fprintf(stderr, "tvsim: --format mat needs --out FILE.mat\n");
        return -1;
    }
    if (o->units_row && o->format != FORMAT_CSV) {
        fprintf(stderr, "tvsim: --units-row is for --format csv\n");
        return -1;
    }
    return 0;
}

static void write_header(FILE *f, const tvsim__trace *sel, const run_options *o)
{
    if (o->format == FORMAT_CSV) {
        tvsim__csv_header(f, sel, o->units_row);
        return;
    }
    if (o->format != FORMAT_JSON) return;
    fputs("{\"channels\": [", f);
    for (size_t i = 0; i < sel->n_channels; i++)
        fprintf(f, "%s\"%s\"", i ? ", " : "", sel->names[i]);
    fputs("],\n \"units\": [", f);
    for (size_t i = 0; i < sel->n_channels; i++)
        fprintf(f, "%s\"%s\"", i ? ", " : "", sel->units[i]);
    fputs("],\n \"data\": [", f);
}

/* Rows of the selected channels: CSV and JSON are streamed, a MAT-file's
 * columns are kept until the end. */
static int write_rows(FILE *f, const double *buf, size_t rows, size_t width, const size_t *idx,
                      tvsim__trace *sel, output_format format, long *written)
{
    double *row = malloc(sizeof(double) * (sel->n_channels ? sel->n_channels : 1));
    if (!row) return TVSIM_ENOMEM;
    for (size_t r = 0; r < rows; r++) {
        for (size_t i = 0; i < sel->n_channels; i++)
            row[i] = buf[r * width + idx[i]];
        if (format == FORMAT_MAT) {
            if (tvsim__trace_append(sel, row) != TVSIM_OK) {
                free(row);
                return TVSIM_ENOMEM;
            }
        } else if (format == FORMAT_CSV) {
            tvsim__csv_row(f, row, sel->n_channels);
        } else {
            fputs(*written ? ",\n  [" : "\n  [", f);
            for (size_t i = 0; i < sel->n_channels; i++)
                fprintf(f, "%s%.10g", i ? "," : "", isfinite(row[i]) ? row[i] : 0.0);
            fputs("]", f);
        }
        (*written)++;
    }
    free(row);
    return TVSIM_OK;
}

/* The scenario file's text, for the MAT-file's `scenario` variable. */
static char *read_text(const char *path)
{
    FILE *f = fopen(path, "rb");
    if (!f) return NULL;
    size_t cap = 4096, n = 0;
    char *t = malloc(cap);
    size_t got;
    while (t && (got = fread(t + n, 1, cap - n - 1, f)) > 0) {
        n += got;
        if (n + 1 == cap) {
            char *u = n < TVSIM_MAX_DOCUMENT_BYTES ? realloc(t, cap *= 2) : NULL;
            if (!u) free(t);
            t = u;
        }
    }
    fclose(f);
    if (t) t[n] = '\0';
    return t;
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
    size_t width = tvsim_session_channel_count(s);
    size_t *idx = NULL, n_sel = 0;
    char msg[300];
    if (tvsim__select_channels(s, o.channels, &idx, &n_sel, msg, sizeof msg) != TVSIM_OK) {
        fprintf(stderr, "tvsim: %s\n", msg);
        tvsim_session_free(s);
        tvsim_scenario_free(sc);
        return EXIT_INVALID;
    }
    if (o.format == FORMAT_MAT && !tvsim__mat_available()) {
        fprintf(stderr, "tvsim: --format mat: this build has no MAT-file support "
                        "(libmatio was not found when it was configured)\n");
        free(idx);
        tvsim_session_free(s);
        tvsim_scenario_free(sc);
        return EXIT_INVALID;
    }
    tvsim__trace sel = {0};
    {
        const char **names = malloc(sizeof(char *) * (n_sel ? n_sel : 1));
        const char **units = malloc(sizeof(char *) * (n_sel ? n_sel : 1));
        int irc = names && units ? TVSIM_OK : TVSIM_ENOMEM;
        for (size_t i = 0; irc == TVSIM_OK && i < n_sel; i++) {
            names[i] = tvsim_session_channel_name(s, idx[i]);
            units[i] = tvsim_session_channel_unit(s, idx[i]);
        }
        if (irc == TVSIM_OK) irc = tvsim__trace_init(&sel, n_sel, names, units);
        free(names);
        free(units);
        if (irc != TVSIM_OK) {
            fprintf(stderr, "tvsim: out of memory\n");
            free(idx);
            tvsim_session_free(s);
            tvsim_scenario_free(sc);
            return EXIT_SIMFAIL;
        }
    }
    FILE *out = stdout;
    int write_data = !o.kpi && !o.summary;
    if (o.out && o.format != FORMAT_MAT) {
        out = fopen(o.out, "w");
        if (!out) {
            fprintf(stderr, "tvsim: cannot write %s\n", o.out);
            tvsim__trace_free(&sel);
            free(idx);
            tvsim_session_free(s);
            tvsim_scenario_free(sc);
            return EXIT_INVALID;
        }
    }
    if (o.out) write_data = 1;
    double *buf = malloc(sizeof(double) * width * TVSIM_SAMPLE_BUFFER);
    double *last = calloc(width, sizeof(double));
    tvsim_kpi *kpi = tvsim_kpi_create(s);
    int rc = 0;
    long written = 0;
    if (!buf || !last || !kpi) {
        fprintf(stderr, "tvsim: out of memory\n");
        rc = EXIT_SIMFAIL;
    }
    if (!rc && write_data) write_header(out, &sel, &o);
    double t_end = tvsim_scenario_duration(sc);
    while (!rc) {
        int a = tvsim_session_advance(s, t_end);
        size_t n = tvsim_session_read(s, buf, TVSIM_SAMPLE_BUFFER);
        tvsim_kpi_add(kpi, buf, n);
        if (n) memcpy(last, &buf[(n - 1) * width], sizeof(double) * width);
        if (write_data &&
            write_rows(out, buf, n, width, idx, &sel, o.format, &written) != TVSIM_OK) {
            fprintf(stderr, "tvsim: out of memory\n");
            rc = EXIT_SIMFAIL;
        } else if (a != TVSIM_OK) {
            fprintf(stderr, "tvsim: %s: simulation failed: %s\n", o.scenario,
                    tvsim_session_error(s) ? tvsim_session_error(s) : tvsim_strerror(a));
            rc = EXIT_SIMFAIL;
        } else if (tvsim_session_time(s) >= t_end && tvsim_session_pending(s) == 0) {
            break;
        }
    }
    if (write_data && o.format == FORMAT_JSON) fputs("\n ]}\n", out);
    if (!rc && o.format == FORMAT_MAT) {
        char *text = read_text(o.scenario);
        int m = tvsim__mat_write_run(o.out, o.mat_version, &sel, text ? text : "", msg, sizeof msg);
        free(text);
        if (m != TVSIM_OK) {
            fprintf(stderr, "tvsim: %s: %s\n", o.out, msg);
            rc = m == TVSIM__MAT_ENOVER || m == TVSIM__MAT_ENOTBUILT ? EXIT_INVALID : EXIT_SIMFAIL;
        }
    }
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
    tvsim__trace_free(&sel);
    free(idx);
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
        /* .tir tyres: the version and the optional keywords that took defaults. */
        for (int axle = 0; axle < 2; axle++) {
            const tvsim_mf_tire *mf = tvsim_scenario_mf_tire(sc, axle);
            if (!mf) continue;
            printf("tyre %s: %s (FITTYP %d), defaulted:", axle ? "rear" : "front",
                   tvsim_mf_version_name(mf->version), mf->fittyp);
            for (int i = 0; i < mf->n_defaulted; i++)
                printf("%s %s", i ? "," : "", mf->defaulted[i]);
            printf("%s\n", mf->n_defaulted ? "" : " none");
        }
        tvsim_scenario_free(sc);
        return 0;
    }
    if (strcmp(cmd, "fmu") == 0) return tvsim__fmu_main(argc, argv);
    if (strcmp(cmd, "schema") == 0) {
        char *p = tvsim_scenario_schema_json();
        if (!p) return EXIT_SIMFAIL;
        printf("%s\n", p);
        free(p);
        return 0;
    }
    if (strcmp(cmd, "presets") == 0) {
        char *p = tvsim_presets_json();
        if (!p) return EXIT_SIMFAIL;
        printf("%s\n", p);
        free(p);
        return 0;
    }
    if (strcmp(cmd, "tire") == 0) return tvsim__cmd_tire(argc - 1, argv + 1);
    if (strcmp(cmd, "report") == 0) return tvsim__cmd_report(argc - 1, argv + 1);
    if (strcmp(cmd, "serve") == 0) {
        if (!tvsim_serve_main) {
            fprintf(stderr, "tvsim: this build has no server\n");
            return EXIT_INVALID;
        }
        return tvsim_serve_main(argc - 1, argv + 1);
    }
    if (strcmp(cmd, "--version") == 0) {
        printf("tvsim %s\n", tvsim_version());
        return 0;
    }
    if (strcmp(cmd, "worker") == 0) {
        if (!tvsim_worker_main) {
            fprintf(stderr, "tvsim: this build has no server\n");
            return EXIT_INVALID;
        }
        return tvsim_worker_main(argc - 1, argv + 1);
    }
    if (strcmp(cmd, "--help") == 0 || strcmp(cmd, "-h") == 0 || strcmp(cmd, "help") == 0) {
        usage(stdout);
        return 0;
    }
    fprintf(stderr, "tvsim: unknown command \"%s\"\n", cmd);
    usage(stderr);
    return EXIT_INVALID;
}
