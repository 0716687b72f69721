/* tvsim: the command line. `tvsim run`, `validate`, `presets`, and `serve`
 * (the server, in serve_*.c). Exit codes: 0 success, 2 invalid scenario or
 * bad arguments, 3 simulation failure. */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "cmd_common.h"
#include "cmd_keys.h"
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
int tvsim_sweep_main(int argc, char **argv) __attribute__((weak));
/* `tvsim fmu` (cmd_fmu.c), `tvsim presets` (cmd_presets.c), `tvsim sweep` (cmd_sweep.c). */
int tvsim__fmu_main(int argc, char **argv);
int tvsim__cmd_presets(int argc, char **argv);

/* main's own argv, for handing a command to tvsim-full unchanged. */
static char **main_argv;

/* This binary has the CLI's commands with the core's libraries only
 * (server/CMakeLists.txt): the server's commands and MAT-files run the binary
 * tvsim-full beside it (the same directory), with the same arguments and the
 * same process. Returns only when it cannot. */
static int run_full(const char *what)
{
#ifdef TVSIM_FULL_EXE
    char path[4096];
    ssize_t n = readlink("/proc/self/exe", path, sizeof path - sizeof TVSIM_FULL_EXE - 1);
    if (n > 0) path[n] = '\0';
    char *slash = n > 0 ? strrchr(path, '/') : NULL;
    if (slash) {
        memcpy(slash + 1, TVSIM_FULL_EXE, sizeof TVSIM_FULL_EXE);
        execv(path, main_argv);
        fprintf(stderr, "tvsim %s: cannot run %s: %s\n", what, path, strerror(errno));
    } else
        fprintf(stderr, "tvsim %s: cannot find this binary's directory (/proc/self/exe)\n", what);
    return EXIT_INVALID;
#else
    fprintf(stderr, "tvsim %s: this build has no server\n", what);
    return EXIT_INVALID;
#endif
}

static void usage(FILE *f)
{
    fputs(
        "usage: tvsim COMMAND [options]      (tvsim COMMAND --help for each)\n"
        "\n"
        "run       simulate a scenario and write its channels (CSV to stdout by default),\n"
        "          its KPIs (--kpi) or a summary (--summary)\n"
        "validate  check a scenario; prints \"ok\" or every error found, each with its JSON path\n"
        "presets   the built-in vehicles, tyres, mechanisms and controllers (JSON, or --text)\n"
        "tire      a Magic Formula tyre from a .tir file: fz,kappa,alpha,fx,fy (ISO-W signs)\n"
        "report    run the seed-paper scenarios and write DIR/index.html, the validation report\n"
        "schema    the JSON Schema of scenario documents (for editors and tools)\n"
        "fmu       export a scenario as an FMI 2.0 Co-Simulation FMU\n"
        "sweep     run a study (grid, list or designed experiment) on local threads, with the\n"
        "          results of the same REST batch\n"
        "serve     start the WebSocket/REST server and the dashboard\n"
        "worker    run batch runs from a shared job store (docs/deploy.md)\n"
        "--version the library version\n"
        "\n"
        "Options take their value as `--opt value` or `--opt=value`.\n"
        "exit codes: 0 success, 2 invalid scenario or arguments, 3 simulation failure\n",
        f);
}

static const char HELP_RUN[] =
    "usage: tvsim run SCENARIO.json [--out FILE] [--format csv|json|mat] [--rate HZ]\n"
    "                 [--channels A,B,...] [--units-row] [--mat-version 5|7.3]\n"
    "                 [--kpi] [--summary]\n"
    "\n"
    "Simulate SCENARIO.json to its duration and write every channel, one row per\n"
    "sample (docs/outputs.md). A run that takes longer than a second shows its\n"
    "progress on stderr when stderr is a terminal.\n"
    "\n"
    "  -o, --out FILE        write to FILE instead of stdout (needed for mat)\n"
    "  -f, --format FMT      csv (default, round-trip numbers), json or mat\n"
    "  -r, --rate HZ         sample rate, overrides /output/rate, (0, 100000]\n"
    "  -c, --channels LIST   only these channels, comma-separated (t is always first)\n"
    "      --units-row       CSV: a second header row with the units\n"
    "      --mat-version V   MAT-file version 5 (default) or 7.3 (HDF5)\n"
    "  -k, --kpi             print the KPIs as one JSON object (docs/kpi.md)\n"
    "  -s, --summary         print a short summary: final values, solver, KPIs\n"
    "  -h, --help            this help\n"
    "\n"
    "examples:\n"
    "  tvsim run scenarios/iso7401_step_steer.json --kpi\n"
    "  tvsim run scenarios/toyota_step_steer.json --rate=20 --channels=t,yaw_rate,beta\n"
    "  tvsim run scenarios/chen_ntu_tb20.json --format mat --out tb20.mat\n";

static const char HELP_VALIDATE[] =
    "usage: tvsim validate SCENARIO.json\n"
    "\n"
    "Check a scenario without running it. Prints \"ok: NAME (MODE mode, DURATION s)\"\n"
    "and the .tir tyres' versions, or every error found (up to 50), one a line on\n"
    "stderr, each with its JSON path, the rule and the value:\n"
    "  /vehicle/mass: must be > 0, got -5\n"
    "Reading goes on after an error wherever the rest of the document still means\n"
    "the same (a value out of range or of the wrong type, an unknown field); an\n"
    "error that changes what follows (a wrong mechanism, a wrong shape) ends the list.\n"
    "Exit 0 when valid, 2 when not.\n"
    "\n"
    "examples:\n"
    "  tvsim validate scenarios/hirano_r60_40kmh_yaw.json\n"
    "  tvsim validate my_car.json 2>&1 | head\n";

static const char HELP_SCHEMA[] =
    "usage: tvsim schema\n"
    "\n"
    "Print the JSON Schema (draft 2020-12) of scenario documents, generated from\n"
    "the parameter tables: for editors' completion and for tools that check\n"
    "documents before they reach tvsim (docs/schema).\n"
    "\n"
    "examples:\n"
    "  tvsim schema > tvsim.schema.json\n";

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

/* Returns 0 to run, 1 when the help was printed, -1 on bad arguments. */
static int parse_run_args(int argc, char **argv, run_options *o)
{
    memset(o, 0, sizeof *o);
    o->mat_version = 5;
    enum { OPT_UNITS_ROW = 256, OPT_MAT_VERSION };
    static const struct option longopts[] = {
        {"out", required_argument, NULL, 'o'},
        {"format", required_argument, NULL, 'f'},
        {"rate", required_argument, NULL, 'r'},
        {"channels", required_argument, NULL, 'c'},
        {"units-row", no_argument, NULL, OPT_UNITS_ROW},
        {"mat-version", required_argument, NULL, OPT_MAT_VERSION},
        {"kpi", no_argument, NULL, 'k'},
        {"summary", no_argument, NULL, 's'},
        {"help", no_argument, NULL, 'h'},
        {NULL, 0, NULL, 0}};
    tvsim__cli_reset();
    int c;
    while ((c = tvsim__cli_next("run", argc, argv, "o:f:r:c:ksh", longopts)) != -1) {
        switch (c) {
        case 'o':
            o->out = optarg;
            break;
        case 'f':
            if (strcmp(optarg, "csv") == 0)
                o->format = FORMAT_CSV;
            else if (strcmp(optarg, "json") == 0)
                o->format = FORMAT_JSON;
            else if (strcmp(optarg, "mat") == 0)
                o->format = FORMAT_MAT;
            else {
                fprintf(stderr, "tvsim run: --format must be csv, json or mat, got \"%s\"\n",
                        optarg);
                return -1;
            }
            break;
        case 'c':
            o->channels = optarg;
            break;
        case OPT_UNITS_ROW:
            o->units_row = 1;
            break;
        case OPT_MAT_VERSION:
            if (strcmp(optarg, "5") == 0)
                o->mat_version = 5;
            else if (strcmp(optarg, "7.3") == 0)
                o->mat_version = 73;
            else {
                fprintf(stderr, "tvsim run: --mat-version must be 5 or 7.3, got \"%s\"\n", optarg);
                return -1;
            }
            break;
        case 'r': {
            char *end;
            o->rate = strtod(optarg, &end);
            if (end == optarg || *end || !isfinite(o->rate) || !(o->rate > 0) || o->rate > 1e5) {
                fprintf(stderr,
                        "tvsim run: --rate must be a number in (0, 100000] Hz, got \"%s\"\n",
                        optarg);
                return -1;
            }
            break;
        }
        case 'k':
            o->kpi = 1;
            break;
        case 's':
            o->summary = 1;
            break;
        case 'h':
            fputs(HELP_RUN, stdout);
            return 1;
        default:
            return -1;
        }
    }
    for (int i = optind; i < argc; i++) {
        if (!o->scenario) {
            o->scenario = argv[i];
        } else {
            fprintf(stderr, "tvsim run: unexpected argument \"%s\"\n", argv[i]);
            return -1;
        }
    }
    if (!o->scenario) {
        fprintf(stderr, "tvsim run: needs a scenario file (see tvsim run --help)\n");
        return -1;
    }
    if (o->format == FORMAT_MAT && !o->out) {
        fprintf(stderr, "tvsim run: --format mat needs --out FILE.mat\n");
        return -1;
    }
    if (o->units_row && o->format != FORMAT_CSV) {
        fprintf(stderr, "tvsim run: --units-row is for --format csv\n");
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
            char num[32];
            for (size_t i = 0; i < sel->n_channels; i++) {
                size_t len = tvsim_format_double(num, sizeof num, row[i]); /* as the CSV */
                if (i) fputc(',', f);
                fwrite(num, 1, len, f);
            }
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
    int prc = parse_run_args(argc, argv, &o);
    if (prc) return prc > 0 ? 0 : EXIT_INVALID;
#ifdef TVSIM_FULL_EXE
    if (o.format == FORMAT_MAT && !tvsim__mat_available()) return run_full("run --format mat");
#endif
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
    /* Rows go out in 1 MiB writes, not stdio's 4 KiB (a 100 s run at 100 Hz is ~11 MB). */
    static char out_buffer[1 << 20];
    if (write_data && o.format != FORMAT_MAT) setvbuf(out, out_buffer, _IOFBF, sizeof out_buffer);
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
    /* Advance in steps of about 1 % of the run, each ending on a sample time, so
     * that progress can be shown; the samples are those of one long advance. */
    double rate = tvsim_session_sample_rate(s);
    double k_step = fmax(1.0, ceil(rate * t_end / 100.0));
    tvsim__progress progress;
    tvsim__progress_begin(&progress, "tvsim run");
    while (!rc) {
        double k_now = floor(tvsim_session_time(s) * rate + 1e-9);
        double target = fmin(t_end, (k_now + k_step) / rate);
        size_t n = 0; /* the samples straight into buf, not copied out of the session */
        int a = tvsim_session_advance_read(s, target, buf, TVSIM_SAMPLE_BUFFER, &n);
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
        char detail[64];
        snprintf(detail, sizeof detail, "(%.4g of %.4g s)", tvsim_session_time(s), t_end);
        tvsim__progress_update(&progress, t_end > 0 ? tvsim_session_time(s) / t_end : 1.0, detail);
    }
    tvsim__progress_end(&progress);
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

/* `tvsim validate`: every error found, up to a bound, each with its JSON path. */
#define TVSIM__VALIDATE_MAX_ERRORS 50

static int cmd_validate(int argc, char **argv)
{
    static const struct option longopts[] = {{"help", no_argument, NULL, 'h'}, {NULL, 0, NULL, 0}};
    tvsim__cli_reset();
    int c;
    while ((c = tvsim__cli_next("validate", argc, argv, "h", longopts)) != -1) {
        if (c == 'h') {
            fputs(HELP_VALIDATE, stdout);
            return 0;
        }
        return EXIT_INVALID;
    }
    if (argc - optind != 1) {
        fprintf(stderr, "tvsim validate: needs one scenario file (see tvsim validate --help)\n");
        return EXIT_INVALID;
    }
    const char *path = argv[optind];
    tvsim_scenario *sc = NULL;
    tvsim_error *errors = calloc(TVSIM__VALIDATE_MAX_ERRORS, sizeof *errors);
    if (!errors) return EXIT_SIMFAIL;
    int n = 0;
    int rc = tvsim_scenario_load_all(path, &sc, errors, TVSIM__VALIDATE_MAX_ERRORS, &n);
    if (rc != TVSIM_OK) {
        for (int i = 0; i < n; i++)
            fprintf(stderr, "tvsim: %s: %s\n", path,
                    errors[i].message[0] ? errors[i].message : tvsim_strerror(errors[i].code));
        if (n == 0) fprintf(stderr, "tvsim: %s: %s\n", path, tvsim_strerror(rc));
        if (n > 1)
            fprintf(stderr, "tvsim: %s: %d errors%s\n", path, n,
                    n >= TVSIM__VALIDATE_MAX_ERRORS ? " (the first 50; there may be more)" : "");
        free(errors);
        return EXIT_INVALID;
    }
    free(errors);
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

/* A command without options of its own: only --help. */
static int no_options(const char *cmd, const char *help, int argc, char **argv)
{
    static const struct option longopts[] = {{"help", no_argument, NULL, 'h'}, {NULL, 0, NULL, 0}};
    tvsim__cli_reset();
    int c;
    while ((c = tvsim__cli_next(cmd, argc, argv, "h", longopts)) != -1) {
        if (c == 'h') {
            fputs(help, stdout);
            return 1;
        }
        return -1;
    }
    if (optind < argc) {
        fprintf(stderr, "tvsim %s: unexpected argument \"%s\" (see tvsim %s --help)\n", cmd,
                argv[optind], cmd);
        return -1;
    }
    return 0;
}

static int cmd_schema(int argc, char **argv)
{
    int o = no_options("schema", HELP_SCHEMA, argc, argv);
    if (o) return o > 0 ? 0 : EXIT_INVALID;
    char *p = tvsim_scenario_schema_json();
    if (!p) return EXIT_SIMFAIL;
    printf("%s\n", p);
    free(p);
    return 0;
}

static int server_command(int (*entry)(int, char **), int argc, char **argv)
{
    if (!entry) return run_full(argv[0]);
    return entry(argc, argv);
}

int main(int argc, char **argv)
{
    if (argc < 2) {
        usage(stderr);
        return EXIT_INVALID;
    }
    main_argv = argv;
    const char *cmd = argv[1];
    int n = argc - 1;
    char **v = argv + 1; /* v[0] is the command */
    if (strcmp(cmd, "run") == 0) return cmd_run(n, v);
    if (strcmp(cmd, "validate") == 0) return cmd_validate(n, v);
    if (strcmp(cmd, "fmu") == 0) return tvsim__fmu_main(n, v);
    if (strcmp(cmd, "schema") == 0) return cmd_schema(n, v);
    if (strcmp(cmd, "presets") == 0) return tvsim__cmd_presets(n, v);
    if (strcmp(cmd, "tire") == 0) return tvsim__cmd_tire(n, v);
    if (strcmp(cmd, "report") == 0) return tvsim__cmd_report(n, v);
#if defined(TVSIM_FULL_EXE) && !defined(TVSIM_HAVE_SERVER)
    if (strcmp(cmd, "keys") == 0) return run_full("keys"); /* the job store's keys */
#else
    if (strcmp(cmd, "keys") == 0) return tvsim__cmd_keys(n, v);
#endif
    if (strcmp(cmd, "serve") == 0) return server_command(tvsim_serve_main, n, v);
    if (strcmp(cmd, "worker") == 0) return server_command(tvsim_worker_main, n, v);
    if (strcmp(cmd, "sweep") == 0) return server_command(tvsim_sweep_main, n, v);
    if (strcmp(cmd, "--version") == 0 || strcmp(cmd, "-V") == 0) {
        printf("tvsim %s\n", tvsim_version());
        return 0;
    }
    if (strcmp(cmd, "--help") == 0 || strcmp(cmd, "-h") == 0 || strcmp(cmd, "help") == 0) {
        if (argc == 3 && strcmp(cmd, "help") == 0 && strcmp(argv[2], "help") != 0) {
            static char help_opt[] = "--help"; /* tvsim help CMD = tvsim CMD --help */
            char *again[] = {argv[0], argv[2], help_opt, NULL};
            return main(3, again);
        }
        usage(stdout);
        return 0;
    }
    fprintf(stderr, "tvsim: unknown command \"%s\"\n", cmd);
    usage(stderr);
    return EXIT_INVALID;
}
