/* `tvsim sweep`: a study run locally on threads, without a server - the same
 * expansion (serve_batch.c, serve_design.c), the same runs and the same
 * results rows and CSV as a REST batch (docs/rest.md, docs/cli.md). */
#include <math.h>
#include <pthread.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "cmd_common.h"
#include "serve_internal.h"

int tvsim_sweep_main(int argc, char **argv);

static const char HELP_SWEEP[] =
    "usage: tvsim sweep BASE.json [--grid /PATH=A:STEP:B]... [--list /PATH=V1,V2,...]...\n"
    "                  [--design lhs|sobol|random --samples N [--seed S]\n"
    "                   --param /PATH=MIN:MAX[:log] | --param /PATH=V1,V2,...]...\n"
    "                  [--workers N] [--rate HZ] [--out DIR|FILE] [--format csv|json]\n"
    "\n"
    "Run a study of BASE.json locally, on threads, and write its results: the\n"
    "same runs, rows, columns and KPI names as a REST batch of the same sweep\n"
    "(POST /api/v1/batches, GET .../results; docs/rest.md). Parameters are JSON\n"
    "pointers into the scenario. A progress bar shows on stderr when it is a\n"
    "terminal.\n"
    "\n"
    "  -g, --grid /P=A:STEP:B  an axis A, A+STEP, ..., B (B included when on the step)\n"
    "  -l, --list /P=V1,V2     an axis of these values (numbers, true/false, or text)\n"
    "                          every combination of the axes is a run, the last\n"
    "                          axis varying fastest\n"
    "  -d, --design TYPE       a designed experiment instead: lhs, sobol or random\n"
    "  -n, --samples N         its number of runs\n"
    "      --seed S            its seed (default 1; lhs and random)\n"
    "  -p, --param /P=MIN:MAX[:log] | /P=V1,V2\n"
    "                          a parameter of the design: a range (log: on a log\n"
    "                          scale) or discrete values\n"
    "  -j, --workers N         threads (default: the number of cores)\n"
    "  -r, --rate HZ           the sample rate of every run\n"
    "  -o, --out DIR|FILE      write FILE, or DIR/results.csv (.json); default stdout\n"
    "  -f, --format FMT        csv (default) or json ({\"total\", \"done\", \"failed\",\n"
    "                          \"results\": [the rows of REST's results]})\n"
    "  -h, --help              this help\n"
    "\n"
    "Exit 0 when every run succeeded, 3 when some failed (their rows say why),\n"
    "2 for bad arguments or a bad sweep (the error names the value).\n"
    "\n"
    "examples:\n"
    "  tvsim sweep scenarios/iso3888_2_double_lane_change.json \\\n"
    "      --grid /driver/manoeuvre/speed=12:2:24 --out dlc.csv\n"
    "  tvsim sweep scenarios/hirano_r60_40kmh_yaw.json --list /controller/mode=yaw_rate,sideslip "
    "\\\n"
    "      --grid=/controller/kp=2000:2000:10000 --format=json --out results/\n"
    "  tvsim sweep base.json --design lhs --samples 64 --seed 7 \\\n"
    "      --param /vehicle/mass=1200:1800 --param /driver/initial_speed=10:30:log\n";

/* The batch limit of a local sweep (a REST batch has --max-batch-runs). */
#define TVSIM__SWEEP_MAX_RUNS 1000000

static int fail_arg(const char *fmt, const char *a, const char *b)
{
    fprintf(stderr, "tvsim sweep: ");
    fprintf(stderr, fmt, a, b);
    fputc('\n', stderr);
    return TVSIM__EXIT_INVALID;
}

/* "/path=rest": the pointer and the value text. */
static int split_spec(const char *opt, const char *spec, char *ptr, size_t size, const char **rest)
{
    const char *eq = strchr(spec, '=');
    if (spec[0] != '/' || !eq || eq == spec + 1) {
        fprintf(stderr,
                "tvsim sweep: %s: expected /JSON/POINTER=VALUES, like "
                "/driver/initial_speed=10:5:30, got \"%s\"\n",
                opt, spec);
        return -1;
    }
    snprintf(ptr, size, "%.*s", (int)(eq - spec), spec);
    *rest = eq + 1;
    return 0;
}

static int number(const char *text, double *out)
{
    char *end;
    *out = strtod(text, &end);
    return end != text && *end == '\0' && isfinite(*out) ? 0 : -1;
}

/* A value as the user wrote it: a JSON number, true/false/null, or a string. */
static cJSON *value_of(const char *text)
{
    double x;
    if (number(text, &x) == 0) return cJSON_CreateNumber(x);
    if (!strcmp(text, "true")) return cJSON_CreateTrue();
    if (!strcmp(text, "false")) return cJSON_CreateFalse();
    if (!strcmp(text, "null")) return cJSON_CreateNull();
    return cJSON_CreateString(text);
}

/* A, A+STEP, ..., B; each value rounded to 15 digits so 0.1 steps give 0.3. */
static cJSON *grid_axis(const char *spec, const char *text, char *why, size_t why_size)
{
    char a_s[64], s_s[64], b_s[64];
    const char *c1 = strchr(text, ':'), *c2 = c1 ? strchr(c1 + 1, ':') : NULL;
    if (!c1 || !c2 || strchr(c2 + 1, ':') || c1 - text >= 64 || c2 - c1 > 64 ||
        strlen(c2 + 1) >= 64) {
        snprintf(why, why_size, "--grid %s: expected A:STEP:B, like 10:5:30", spec);
        return NULL;
    }
    snprintf(a_s, sizeof a_s, "%.*s", (int)(c1 - text), text);
    snprintf(s_s, sizeof s_s, "%.*s", (int)(c2 - c1 - 1), c1 + 1);
    snprintf(b_s, sizeof b_s, "%s", c2 + 1);
    double a, step, b;
    if (number(a_s, &a) || number(s_s, &step) || number(b_s, &b)) {
        snprintf(why, why_size, "--grid %s: A, STEP and B must be numbers", spec);
        return NULL;
    }
    if (!(step != 0) || (b - a) / step < 0) {
        snprintf(why, why_size, "--grid %s: STEP must be non-zero and lead from A to B", spec);
        return NULL;
    }
    double n = floor((b - a) / step + 1e-9) + 1;
    if (n > TVSIM__SWEEP_MAX_RUNS) {
        snprintf(why, why_size, "--grid %s: %.0f values, more than %d", spec, n,
                 TVSIM__SWEEP_MAX_RUNS);
        return NULL;
    }
    cJSON *arr = cJSON_CreateArray();
    for (long i = 0; arr && i < (long)n; i++) {
        char t[40];
        snprintf(t, sizeof t, "%.15g", a + (double)i * step);
        cJSON_AddItemToArray(arr, cJSON_CreateNumber(strtod(t, NULL)));
    }
    return arr;
}

static cJSON *list_axis(const char *text)
{
    cJSON *arr = cJSON_CreateArray();
    const char *p = text;
    while (arr) {
        size_t n = strcspn(p, ",");
        char v[512];
        snprintf(v, sizeof v, "%.*s", (int)(n < sizeof v ? n : sizeof v - 1), p);
        cJSON_AddItemToArray(arr, value_of(v));
        if (!p[n]) break;
        p += n + 1;
    }
    return arr;
}

/* One design parameter: /P=MIN:MAX[:log] or /P=V1,V2,... */
static cJSON *design_param(const char *ptr, const char *text, char *why, size_t why_size)
{
    cJSON *o = cJSON_CreateObject();
    cJSON_AddStringToObject(o, "path", ptr);
    if (strchr(text, ',') || !strchr(text, ':')) {
        cJSON_AddItemToObject(o, "values", list_axis(text));
        return o;
    }
    char lo_s[64] = "", hi_s[64] = "", scale[16] = "";
    const char *c1 = strchr(text, ':'), *c2 = strchr(c1 + 1, ':');
    snprintf(lo_s, sizeof lo_s, "%.*s", (int)(c1 - text < 63 ? c1 - text : 63), text);
    if (c2) {
        snprintf(hi_s, sizeof hi_s, "%.*s", (int)(c2 - c1 - 1 < 63 ? c2 - c1 - 1 : 63), c1 + 1);
        snprintf(scale, sizeof scale, "%s", c2 + 1);
    } else {
        snprintf(hi_s, sizeof hi_s, "%s", c1 + 1);
    }
    double lo, hi;
    if (number(lo_s, &lo) || number(hi_s, &hi) ||
        (c2 && strcmp(scale, "log") && strcmp(scale, "linear"))) {
        snprintf(why, why_size, "--param %s=%s: expected MIN:MAX, MIN:MAX:log or V1,V2,...", ptr,
                 text);
        cJSON_Delete(o);
        return NULL;
    }
    cJSON_AddNumberToObject(o, "min", lo);
    cJSON_AddNumberToObject(o, "max", hi);
    if (c2) cJSON_AddStringToObject(o, "scale", scale);
    return o;
}

/* ---- the runs, on threads ---- */

typedef struct sweep_job {
    const tvsim__expansion *ex;
    const tvsim__serve_run_opts *opts;
    tvsim__rows *rows;
    atomic_size_t next;
    atomic_size_t done;
    atomic_size_t failed;
} sweep_job;

static void *sweep_worker(void *arg)
{
    sweep_job *j = arg;
    for (;;) {
        size_t i = atomic_fetch_add(&j->next, 1);
        if (i >= j->ex->n) break;
        const char *text = j->ex->scenarios[i];
        char *result = NULL;
        tvsim_error err;
        int r = tvsim__serve_run_scenario(NULL, text, strlen(text), j->opts, &result, &err);
        tvsim__row *w = &j->rows->v[i];
        w->idx = (long)i;
        /* As the job store records a run: done with its result, or failed with why. */
        snprintf(w->state, sizeof w->state, "%s", r == 0 ? "done" : "failed");
        w->result = r == 0 ? result : NULL;
        if (r != 0) {
            free(result);
            w->error = strdup(err.message);
            atomic_fetch_add(&j->failed, 1);
        }
        atomic_fetch_add(&j->done, 1);
    }
    return NULL;
}

static int is_dir(const char *path)
{
    struct stat st;
    size_t n = strlen(path);
    return (n && path[n - 1] == '/') || (stat(path, &st) == 0 && S_ISDIR(st.st_mode));
}

int tvsim_sweep_main(int argc, char **argv)
{
    enum { OPT_SEED = 256 };
    static const struct option longopts[] = {{"grid", required_argument, NULL, 'g'},
                                             {"list", required_argument, NULL, 'l'},
                                             {"design", required_argument, NULL, 'd'},
                                             {"samples", required_argument, NULL, 'n'},
                                             {"seed", required_argument, NULL, OPT_SEED},
                                             {"param", required_argument, NULL, 'p'},
                                             {"workers", required_argument, NULL, 'j'},
                                             {"rate", required_argument, NULL, 'r'},
                                             {"out", required_argument, NULL, 'o'},
                                             {"format", required_argument, NULL, 'f'},
                                             {"help", no_argument, NULL, 'h'},
                                             {NULL, 0, NULL, 0}};
    const char *out = NULL, *base_path = NULL, *design_type = NULL;
    int json = 0, rc = TVSIM__EXIT_INVALID;
    double samples = -1, seed = -1, rate = 0;
    long ncpu = sysconf(_SC_NPROCESSORS_ONLN);
    double workers = ncpu > 0 ? (double)ncpu : 1;
    char why[600], ptr[300];
    cJSON *grid = cJSON_CreateObject(), *params = cJSON_CreateArray(), *sweep = NULL;
    tvsim__expansion ex = {0};
    tvsim__rows rows = {0};
    char *err_body = NULL;
    tvsim__cli_reset();
    int c;
    while ((c = tvsim__cli_next("sweep", argc, argv, "g:l:d:n:p:j:r:o:f:h", longopts)) != -1) {
        const char *rest;
        switch (c) {
        case 'g':
        case 'l': {
            const char *opt = c == 'g' ? "--grid" : "--list";
            if (split_spec(opt, optarg, ptr, sizeof ptr, &rest)) goto out;
            if (cJSON_GetObjectItemCaseSensitive(grid, ptr)) {
                rc = fail_arg("%s: the axis %s is given twice", opt, ptr);
                goto out;
            }
            cJSON *axis = c == 'g' ? grid_axis(optarg, rest, why, sizeof why) : list_axis(rest);
            if (!axis) {
                fprintf(stderr, "tvsim sweep: %s\n", why);
                goto out;
            }
            cJSON_AddItemToObject(grid, ptr, axis);
            break;
        }
        case 'd':
            if (strcmp(optarg, "lhs") && strcmp(optarg, "sobol") && strcmp(optarg, "random")) {
                rc = fail_arg("--design must be lhs, sobol or random, got \"%s\"%s", optarg, "");
                goto out;
            }
            design_type = optarg;
            break;
        case 'n':
        case OPT_SEED: {
            double x;
            if (number(optarg, &x) || x != floor(x) || x < (c == 'n' ? 1 : 0) || x > 9.007e15) {
                rc = fail_arg("%s must be a whole number%s", c == 'n' ? "--samples" : "--seed",
                              c == 'n' ? " >= 1" : " >= 0");
                goto out;
            }
            *(c == 'n' ? &samples : &seed) = x;
            break;
        }
        case 'p': {
            if (split_spec("--param", optarg, ptr, sizeof ptr, &rest)) goto out;
            cJSON *p = design_param(ptr, rest, why, sizeof why);
            if (!p) {
                fprintf(stderr, "tvsim sweep: %s\n", why);
                goto out;
            }
            cJSON_AddItemToArray(params, p);
            break;
        }
        case 'j':
            if (number(optarg, &workers) || workers != floor(workers) || workers < 1 ||
                workers > 1024) {
                rc = fail_arg("--workers must be a whole number in [1, 1024], got \"%s\"%s", optarg,
                              "");
                goto out;
            }
            break;
        case 'r':
            if (number(optarg, &rate) || !(rate > 0) || rate > 1e5) {
                rc =
                    fail_arg("--rate must be a number in (0, 100000] Hz, got \"%s\"%s", optarg, "");
                goto out;
            }
            break;
        case 'o':
            out = optarg;
            break;
        case 'f':
            if (strcmp(optarg, "csv") && strcmp(optarg, "json")) {
                rc = fail_arg("--format must be csv or json, got \"%s\"%s", optarg, "");
                goto out;
            }
            json = !strcmp(optarg, "json");
            break;
        case 'h':
            fputs(HELP_SWEEP, stdout);
            rc = 0;
            goto out;
        default:
            goto out;
        }
    }
    for (int i = optind; i < argc; i++) {
        if (base_path) {
            rc = fail_arg("unexpected argument \"%s\"%s", argv[i], "");
            goto out;
        }
        base_path = argv[i];
    }
    if (!base_path) {
        rc = fail_arg("needs a base scenario file (see tvsim sweep --help)%s%s", "", "");
        goto out;
    }
    int has_grid = cJSON_GetArraySize(grid) > 0, has_design = design_type != NULL;
    if (has_grid == has_design || (!has_design && cJSON_GetArraySize(params) > 0)) {
        rc = fail_arg("give axes (--grid, --list) or a design (--design, --samples, --param), "
                      "not both or neither%s%s",
                      "", "");
        goto out;
    }
    if (has_design && (samples < 1 || cJSON_GetArraySize(params) == 0)) {
        rc = fail_arg("--design needs --samples N and at least one --param%s%s", "", "");
        goto out;
    }
    /* The base document, as REST's sweep.base. */
    FILE *f = fopen(base_path, "rb");
    char *text = NULL;
    size_t len = 0;
    if (f) {
        size_t cap = 0, got;
        do {
            if (len + 4096 > cap) {
                char *t =
                    cap < TVSIM_MAX_DOCUMENT_BYTES ? realloc(text, cap = cap * 2 + 65536) : NULL;
                if (!t) break;
                text = t;
            }
            got = fread(text + len, 1, cap - len - 1, f);
            len += got;
        } while (got > 0);
        fclose(f);
    }
    cJSON *base = text ? (text[len] = '\0', cJSON_Parse(text)) : NULL;
    free(text);
    if (!cJSON_IsObject(base)) {
        cJSON_Delete(base);
        rc = fail_arg(f ? "%s: not a JSON object%s" : "cannot read %s%s", base_path, "");
        goto out;
    }
    sweep = cJSON_CreateObject();
    cJSON_AddItemToObject(sweep, "base", base);
    if (has_grid) {
        cJSON_AddItemToObject(sweep, "grid", grid);
        grid = NULL;
    } else {
        cJSON *d = cJSON_AddObjectToObject(sweep, "design");
        cJSON_AddStringToObject(d, "type", design_type);
        cJSON_AddNumberToObject(d, "samples", samples);
        if (seed >= 0) cJSON_AddNumberToObject(d, "seed", seed);
        cJSON_AddItemToObject(d, "parameters", params);
        params = NULL;
    }
    const cJSON *stored_base = NULL;
    int status = tvsim__serve_sweep_expand(sweep, TVSIM__SWEEP_MAX_RUNS, 1, NULL, &ex, &stored_base,
                                           &err_body);
    if (status) {
        cJSON *e = err_body ? cJSON_Parse(err_body) : NULL;
        const cJSON *m = cJSON_GetObjectItemCaseSensitive(
            cJSON_GetObjectItemCaseSensitive(e, "error"), "message");
        fprintf(stderr, "tvsim sweep: %s\n",
                cJSON_IsString(m) ? m->valuestring : "the sweep could not be expanded");
        cJSON_Delete(e);
        rc = status >= 500 ? TVSIM__EXIT_SIMFAIL : TVSIM__EXIT_INVALID;
        goto out;
    }
    rows.v = calloc(ex.n ? ex.n : 1, sizeof *rows.v);
    if (!rows.v) {
        rc = TVSIM__EXIT_SIMFAIL;
        goto out;
    }
    rows.n = rows.cap = ex.n;
    for (size_t i = 0; i < ex.n; i++) {
        rows.v[i].params = ex.params[i];
        ex.params[i] = NULL; /* the rows own them now */
    }
    tvsim__serve_run_opts opts = {0};
    opts.sample_rate_hz = rate;
    sweep_job job = {.ex = &ex, .opts = &opts, .rows = &rows};
    size_t n_threads = (size_t)workers < ex.n ? (size_t)workers : ex.n;
    pthread_t *th = calloc(n_threads ? n_threads : 1, sizeof *th);
    size_t started = 0;
    for (; th && started < n_threads; started++)
        if (pthread_create(&th[started], NULL, sweep_worker, &job)) break;
    if (started == 0) sweep_worker(&job); /* no threads: run here */
    tvsim__progress progress;
    tvsim__progress_begin(&progress, "tvsim sweep");
    while (started && atomic_load(&job.done) < ex.n) {
        char detail[80];
        size_t done = atomic_load(&job.done);
        snprintf(detail, sizeof detail, "(%zu of %zu runs, %zu failed)", done, ex.n,
                 (size_t)atomic_load(&job.failed));
        tvsim__progress_update(&progress, (double)done / (double)ex.n, detail);
        struct timespec ts = {0, 50000000L};
        nanosleep(&ts, NULL);
    }
    for (size_t i = 0; i < started; i++)
        pthread_join(th[i], NULL);
    free(th);
    tvsim__progress_end(&progress);
    /* The results: REST's rows (CSV, or JSON with the counts). */
    char *doc = NULL;
    if (json) {
        tvsim__serve_buf b;
        tvsim__serve_buf_init(&b, 0);
        tvsim__serve_buf_printf(&b, "{\"total\":%zu,\"done\":%zu,\"failed\":%zu,\"results\":", ex.n,
                                ex.n - (size_t)atomic_load(&job.failed),
                                (size_t)atomic_load(&job.failed));
        tvsim__serve_results_rows_json(&b, &rows);
        tvsim__serve_buf_str(&b, "}\n");
        if (b.oom)
            tvsim__serve_buf_free(&b);
        else
            doc = b.data;
    } else {
        doc = tvsim__serve_results_csv(&rows);
    }
    if (!doc) {
        fprintf(stderr, "tvsim sweep: out of memory\n");
        rc = TVSIM__EXIT_SIMFAIL;
        goto out;
    }
    char file[4200];
    FILE *o = stdout;
    if (out) {
        if (is_dir(out)) {
            mkdir(out, 0777);
            snprintf(file, sizeof file, "%s%sresults.%s", out,
                     out[strlen(out) - 1] == '/' ? "" : "/", json ? "json" : "csv");
        } else {
            snprintf(file, sizeof file, "%s", out);
        }
        o = fopen(file, "w");
        if (!o) {
            free(doc);
            rc = fail_arg("cannot write %s%s", file, "");
            goto out;
        }
    }
    fputs(doc, o);
    free(doc);
    if (o != stdout && fclose(o) != 0) {
        rc = fail_arg("error writing %s%s", file, "");
        goto out;
    }
    size_t failed = (size_t)atomic_load(&job.failed);
    if (failed)
        fprintf(stderr, "tvsim sweep: %zu of %zu runs failed (see their error column)\n", failed,
                ex.n);
    rc = failed ? TVSIM__EXIT_SIMFAIL : 0;
out:
    free(err_body);
    tvsim__serve_rows_free(&rows);
    tvsim__serve_expansion_free(&ex);
    cJSON_Delete(sweep);
    cJSON_Delete(grid);
    cJSON_Delete(params);
    return rc;
}
