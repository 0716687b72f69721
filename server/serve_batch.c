/* Runs to completion (POST /runs and batch runs) and batch submission: validation,
 * sweep expansion (full factorial grid or an explicit list) and storage. */
#include "serve_internal.h"
#include "serve_design.h"
#include "out.h"

#include <dirent.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

/* Sim time between checks for due live sessions, cancellation and the budgets. */
#define TVSIM__RUN_SLICE_S 0.25

char *tvsim__serve_error_body(const char *code, const char *path, const char *message)
{
    tvsim__serve_buf b;
    tvsim__serve_buf_init(&b, 0);
    tvsim__serve_buf_str(&b, "{\"error\":{\"code\":");
    tvsim__serve_buf_json_str(&b, code);
    tvsim__serve_buf_str(&b, ",\"path\":");
    tvsim__serve_buf_json_str(&b, path ? path : "");
    tvsim__serve_buf_str(&b, ",\"message\":");
    tvsim__serve_buf_json_str(&b, message);
    tvsim__serve_buf_str(&b, "}}");
    if (b.oom) {
        tvsim__serve_buf_free(&b);
        return NULL;
    }
    return b.data;
}

/* 1 when name is one of the core's vehicle presets; else 0 with why naming the
 * known ones and the closest bundled scenario or preset within two edits. */
static int tvsim__vehicle_preset_known(const tvsim__serve_server *srv, const char *name, char *why,
                                       size_t why_cap)
{
    char *text = tvsim_presets_json();
    cJSON *all = text ? cJSON_Parse(text) : NULL;
    free(text);
    const cJSON *vehicles = cJSON_GetObjectItemCaseSensitive(all, "vehicles");
    enum { MAX_NAMES = 256 };
    const char *known[MAX_NAMES + 1];
    char *owned[MAX_NAMES];
    size_t n = 0, nowned = 0;
    char list[300] = "";
    const cJSON *v;
    cJSON_ArrayForEach(v, vehicles)
    {
        if (!v->string || n >= MAX_NAMES) continue;
        if (!strcmp(v->string, name)) {
            cJSON_Delete(all);
            return 1;
        }
        size_t l = strlen(list);
        snprintf(list + l, sizeof list - l, "%s%s", l ? ", " : "", v->string);
        known[n++] = v->string;
    }
    /* The bundled scenarios, for the suggestion ("toyota_step_stear"). */
    DIR *d = opendir(srv->opt.scenarios_dir);
    struct dirent *e;
    while (d && n < MAX_NAMES && (e = readdir(d)) != NULL) {
        size_t l = strlen(e->d_name);
        if (l <= 5 || strcmp(e->d_name + l - 5, ".json")) continue;
        char *s = strndup(e->d_name, l - 5);
        if (!s) break;
        owned[nowned++] = s;
        known[n++] = s;
    }
    if (d) closedir(d);
    known[n] = NULL;
    const char *near = tvsim_json_suggest(name, known);
    char hint[160] = "";
    if (near) snprintf(hint, sizeof hint, " (did you mean \"%s\"?)", near);
    snprintf(why, why_cap,
             "no bundled scenario or vehicle preset named \"%.100s\"%s; the bundled scenarios "
             "are listed by GET /api/v1/scenarios, the vehicle presets are %s",
             name, hint, list[0] ? list : "(none)");
    for (size_t i = 0; i < nowned; i++)
        free(owned[i]);
    cJSON_Delete(all);
    return 0;
}

cJSON *tvsim__serve_load_preset(const tvsim__serve_server *srv, const char *name, char *why,
                                size_t why_cap)
{
    size_t n = strlen(name);
    if (!n || n > 100 || name[0] == '.' ||
        strspn(name, "abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_-.") != n) {
        snprintf(why, why_cap, "must be a preset name (letters, digits, _ - .), got \"%.100s\"",
                 name);
        return NULL;
    }
    char file[PATH_MAX + 128];
    snprintf(file, sizeof file, "%s/%s.json", srv->opt.scenarios_dir, name);
    size_t len = 0;
    char *text = tvsim__serve_read_file(file, TVSIM_MAX_DOCUMENT_BYTES, &len);
    cJSON *doc;
    if (text) {
        doc = cJSON_ParseWithLength(text, len);
        free(text);
        if (!doc) snprintf(why, why_cap, "the bundled scenario \"%s\" is not valid JSON", name);
        return doc;
    }
    /* Not a bundled scenario: a vehicle preset of the core. An unknown name is the
     * client's "preset" field that is wrong, not a field of the document it would
     * have become (/preset, not /preset/vehicle or /overrides/vehicle). */
    if (!tvsim__vehicle_preset_known(srv, name, why, why_cap)) return NULL;
    doc = cJSON_CreateObject();
    if (!doc) {
        snprintf(why, why_cap, "out of memory");
        return NULL;
    }
    cJSON_AddStringToObject(doc, "mode", "vehicle");
    cJSON_AddStringToObject(doc, "vehicle", name);
    return doc;
}

/* ------------------------------------------------------------ run options */

int tvsim__serve_check_run_opts(const cJSON *o, const char *base, char *path, size_t path_cap,
                                char *msg, size_t msg_cap)
{
    const cJSON *tr = cJSON_GetObjectItemCaseSensitive(o, "traces");
    const cJSON *ch = cJSON_GetObjectItemCaseSensitive(o, "channels");
    const cJSON *sr = cJSON_GetObjectItemCaseSensitive(o, "sample_rate");
    if (tr && !cJSON_IsBool(tr)) {
        snprintf(path, path_cap, "%s/traces", base);
        snprintf(msg, msg_cap, "%s: must be true or false", path);
        return -1;
    }
    if (ch) {
        if (!cJSON_IsArray(ch) || cJSON_GetArraySize(ch) > 512) {
            snprintf(path, path_cap, "%s/channels", base);
            snprintf(msg, msg_cap, "%s: must be an array of at most 512 channel names", path);
            return -1;
        }
        int i = 0;
        const cJSON *c;
        cJSON_ArrayForEach(c, ch)
        {
            if (!cJSON_IsString(c) || strlen(c->valuestring) == 0 || strlen(c->valuestring) > 63) {
                snprintf(path, path_cap, "%s/channels/%d", base, i);
                snprintf(msg, msg_cap, "%s: must be a channel name (1..63 characters)", path);
                return -1;
            }
            i++;
        }
    }
    if (sr && (!cJSON_IsNumber(sr) || !isfinite(sr->valuedouble) || sr->valuedouble <= 0 ||
               sr->valuedouble > 100000)) {
        snprintf(path, path_cap, "%s/sample_rate", base);
        snprintf(msg, msg_cap, "%s: must be a number in (0, 100000] Hz", path);
        return -1;
    }
    return 0;
}

void tvsim__serve_run_opts_parse(const cJSON *o, tvsim__serve_run_opts *out)
{
    memset(out, 0, sizeof *out);
    if (!o) return;
    const cJSON *tr = cJSON_GetObjectItemCaseSensitive(o, "traces");
    const cJSON *ch = cJSON_GetObjectItemCaseSensitive(o, "channels");
    const cJSON *sr = cJSON_GetObjectItemCaseSensitive(o, "sample_rate");
    out->traces = cJSON_IsTrue(tr) || cJSON_IsArray(ch);
    if (cJSON_IsArray(ch)) {
        int n = cJSON_GetArraySize(ch);
        out->channels = calloc((size_t)(n ? n : 1), sizeof *out->channels);
        const cJSON *c;
        cJSON_ArrayForEach(c, ch)
        {
            if (out->channels && cJSON_IsString(c))
                out->channels[out->nchannels++] = strdup(c->valuestring);
        }
    }
    if (cJSON_IsNumber(sr)) out->sample_rate_hz = sr->valuedouble;
}

void tvsim__serve_run_opts_free(tvsim__serve_run_opts *o)
{
    for (size_t i = 0; i < o->nchannels; i++)
        free(o->channels[i]);
    free(o->channels);
    memset(o, 0, sizeof *o);
}

/* ------------------------------------------------------------------- runs */

static void tvsim__err(tvsim_error *e, int code, const char *path, const char *fmt, const char *a)
{
    e->code = code;
    snprintf(e->path, sizeof e->path, "%s", path);
    char m[400];
    snprintf(m, sizeof m, fmt, a);
    snprintf(e->message, sizeof e->message, "%s%s%s", path, path[0] ? ": " : "", m);
}

/* Errors of the scenario itself point into the request's "scenario" member. */
static void tvsim__prefix_scenario(tvsim_error *e)
{
    char path[sizeof e->path], msg[sizeof e->message];
    snprintf(path, sizeof path, "/scenario%.240s", e->path);
    snprintf(msg, sizeof msg, "/scenario%s%.480s", e->path[0] ? "" : ": ", e->message);
    snprintf(e->path, sizeof e->path, "%s", path);
    snprintf(e->message, sizeof e->message, "%s", msg);
}

static int64_t tvsim__thread_cpu_ns(void)
{
    struct timespec ts;
    if (clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts)) return 0;
    return (int64_t)ts.tv_sec * 1000000000LL + ts.tv_nsec;
}

static void tvsim__budget_err(tvsim_error *e, const char *path, const char *fmt, ...)
    __attribute__((format(printf, 3, 4)));

static void tvsim__budget_err(tvsim_error *e, const char *path, const char *fmt, ...)
{
    char m[400];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(m, sizeof m, fmt, ap);
    va_end(ap);
    e->code = TVSIM__SERVE_EBUDGET;
    snprintf(e->path, sizeof e->path, "%s", path);
    snprintf(e->message, sizeof e->message, "%s%s%s", path, path[0] ? ": " : "", m);
}

int tvsim__serve_run_scenario(tvsim__serve_server *srv, const char *json, size_t len,
                              const tvsim__serve_run_opts *o, char **result, tvsim_error *err)
{
    *result = NULL;
    memset(err, 0, sizeof *err);
    int64_t t_start = tvsim__serve_mono_ns();
    int64_t cpu_ns = 0; /* the integrator's CPU time (the thread's clock) */
    tvsim_scenario *sc = NULL;
    tvsim_session *sim = NULL;
    tvsim_kpi *kpi = NULL;
    double *buf = NULL, **tr = NULL;
    int *idx = NULL;
    size_t ntr = 0, nsamp = 0, cap = 0;
    char *kjson = NULL;
    int rc = tvsim_scenario_parse(json, len, &sc, err);
    if (rc < 0) {
        tvsim__prefix_scenario(err);
        goto out;
    }
    if (o->sample_rate_hz > 0 && (rc = tvsim_scenario_set_sample_rate(sc, o->sample_rate_hz)) < 0) {
        tvsim__err(err, rc, "/sample_rate", "%s", tvsim_strerror(rc));
        goto out;
    }
    if ((rc = tvsim_session_create(sc, &sim, err)) < 0) {
        tvsim__prefix_scenario(err);
        goto out;
    }
    if (o->parsed) o->parsed(o->parsed_ctx);
    size_t nch = tvsim_session_channel_count(sim);
    kpi = tvsim_kpi_create(sim);
    buf = malloc(sizeof(double) * TVSIM_SAMPLE_BUFFER * (nch ? nch : 1));
    if (!kpi || !buf) {
        rc = TVSIM_ENOMEM;
        tvsim__err(err, rc, "", "%s", "out of memory");
        goto out;
    }
    if (o->traces) {
        ntr = o->channels ? o->nchannels : nch;
        idx = calloc(ntr ? ntr : 1, sizeof *idx);
        tr = calloc(ntr ? ntr : 1, sizeof *tr);
        if (!idx || !tr) {
            rc = TVSIM_ENOMEM;
            tvsim__err(err, rc, "", "%s", "out of memory");
            goto out;
        }
        for (size_t i = 0; i < ntr; i++) {
            idx[i] = o->channels ? tvsim_session_channel_index(sim, o->channels[i]) : (int)i;
            if (idx[i] < 0) {
                char p[64];
                snprintf(p, sizeof p, "/channels/%zu", i);
                rc = TVSIM_EINVAL;
                const char *best = tvsim__channel_suggest(sim, o->channels[i]);
                char what[200];
                snprintf(what, sizeof what, "no channel named \"%.63s\" in this scenario%s%s%s",
                         o->channels[i], best ? " (did you mean \"" : "", best ? best : "",
                         best ? "\"?)" : "");
                tvsim__err(err, rc, p, "%s", what);
                goto out;
            }
        }
    }
    double duration = tvsim_scenario_duration(sc);
    double t = tvsim_session_time(sim);
    if (srv) {
        /* Budgets before any work: a request that asks too much says which option. */
        double rate = tvsim_session_sample_rate(sim);
        double samples = (duration - t) * rate;
        if (samples > srv->opt.max_run_samples) {
            rc = TVSIM__SERVE_EBUDGET;
            tvsim__budget_err(err, "/scenario/duration",
                              "%g s at %g Hz is %.3g samples, over the limit of %.3g "
                              "(--max-run-samples)",
                              duration, rate, samples, srv->opt.max_run_samples);
            goto out;
        }
        double bytes = samples * (double)ntr * 8.0;
        if (tr && bytes > (double)srv->opt.max_trace_bytes) {
            rc = TVSIM__SERVE_EBUDGET;
            tvsim__budget_err(err, "/traces",
                              "%zu channels x %.3g samples is %.3g bytes of traces, over the "
                              "limit of %zu (--max-trace-bytes); ask for fewer channels or a "
                              "lower sample_rate",
                              ntr, samples, bytes, srv->opt.max_trace_bytes);
            goto out;
        }
    }
    for (int guard = 0; guard < 100000000; guard++) {
        double slice = t + TVSIM__RUN_SLICE_S < duration ? t + TVSIM__RUN_SLICE_S : duration;
        int64_t c0 = tvsim__thread_cpu_ns();
        rc = tvsim_session_advance(sim, slice);
        cpu_ns += tvsim__thread_cpu_ns() - c0;
        size_t got;
        while ((got = tvsim_session_read(sim, buf, TVSIM_SAMPLE_BUFFER)) > 0) {
            tvsim_kpi_add(kpi, buf, got);
            if (!tr) continue;
            if (nsamp + got > cap) {
                size_t ncap = cap ? cap * 2 : 1024;
                while (ncap < nsamp + got)
                    ncap *= 2;
                for (size_t i = 0; i < ntr; i++) {
                    double *d = realloc(tr[i], ncap * sizeof(double));
                    if (!d) {
                        rc = TVSIM_ENOMEM;
                        tvsim__err(err, rc, "", "%s", "out of memory");
                        goto out;
                    }
                    tr[i] = d;
                }
                cap = ncap;
            }
            for (size_t k = 0; k < got; k++)
                for (size_t i = 0; i < ntr; i++)
                    tr[i][nsamp + k] = buf[k * nch + (size_t)idx[i]];
            nsamp += got;
        }
        if (rc < 0) {
            const char *why = tvsim_session_error(sim);
            tvsim__err(err, rc, "", "%s", why ? why : tvsim_strerror(rc));
            goto out;
        }
        double tn = tvsim_session_time(sim);
        if (tn >= duration - 1e-12 || (tn <= t && tvsim_session_pending(sim) == 0)) break;
        t = tn;
        if (!srv) continue;
        if ((o->cancel && atomic_load(o->cancel)) ||
            (srv->pool && tvsim__serve_pool_stopping(srv->pool))) {
            rc = TVSIM__SERVE_ECANCELLED;
            tvsim__err(err, rc, "", "%s",
                       o->cancel && atomic_load(o->cancel)
                           ? "cancelled: the client went away"
                           : "cancelled: the server is shutting down");
            goto out;
        }
        double wall_s = (double)(tvsim__serve_mono_ns() - t_start) * 1e-9;
        if (wall_s > srv->opt.max_run_wall_s) {
            rc = TVSIM__SERVE_EBUDGET;
            tvsim__budget_err(err, "",
                              "the run took over %g s of wall time (--max-run-wall) "
                              "and was stopped at t = %g s of %g s",
                              srv->opt.max_run_wall_s, tn, duration);
            goto out;
        }
        if ((double)cpu_ns * 1e-9 > srv->opt.max_run_cpu_s) {
            rc = TVSIM__SERVE_EBUDGET;
            tvsim__budget_err(err, "",
                              "the run took over %g s of CPU time (--max-run-cpu) "
                              "and was stopped at t = %g s of %g s",
                              srv->opt.max_run_cpu_s, tn, duration);
            goto out;
        }
        if (srv->pool) tvsim__serve_pool_service_due(srv->pool);
    }
    kjson = tvsim_kpi_json(kpi, sim);
    tvsim__serve_buf b;
    tvsim__serve_buf_init(&b, 0);
    tvsim__serve_buf_str(&b, "{\"kpis\":");
    tvsim__serve_buf_str(&b, kjson ? kjson : "{}");
    tvsim_solver_stats stats;
    tvsim_session_stats(sim, &stats);
    tvsim__serve_buf_printf(&b,
                            ",\"solver\":{\"steps\":%ld,\"rhs_evals\":%ld,\"jac_evals\":%ld,"
                            "\"reinits\":%ld}",
                            stats.steps, stats.rhs_evals, stats.jac_evals, stats.reinits);
    if (tr) {
        tvsim__serve_buf_str(&b, ",\"traces\":{");
        for (size_t i = 0; i < ntr; i++) {
            if (i) tvsim__serve_buf_str(&b, ",");
            tvsim__serve_buf_json_str(&b, tvsim_session_channel_name(sim, (size_t)idx[i]));
            tvsim__serve_buf_str(&b, ":[");
            for (size_t k = 0; k < nsamp; k++) {
                if (k) tvsim__serve_buf_add(&b, ",", 1);
                tvsim__serve_buf_double9(&b, tr[i][k]);
            }
            tvsim__serve_buf_str(&b, "]");
        }
        tvsim__serve_buf_str(&b, "},\"units\":{");
        for (size_t i = 0; i < ntr; i++) {
            if (i) tvsim__serve_buf_str(&b, ",");
            tvsim__serve_buf_json_str(&b, tvsim_session_channel_name(sim, (size_t)idx[i]));
            tvsim__serve_buf_str(&b, ":");
            tvsim__serve_buf_json_str(&b, tvsim_session_channel_unit(sim, (size_t)idx[i]));
        }
        tvsim__serve_buf_str(&b, "}");
    }
    tvsim__serve_buf_str(&b, "}");
    if (b.oom) {
        tvsim__serve_buf_free(&b);
        rc = TVSIM_ENOMEM;
        tvsim__err(err, rc, "", "%s", "out of memory");
        goto out;
    }
    *result = b.data;
    rc = 0;
    if (srv) {
        atomic_fetch_add(&srv->metrics.sim_us_runs, (uint64_t)llround(duration * 1e6));
    }
out:
    /* Charged to the key whatever the outcome (docs/security.md, key-cpu-per-hour):
     * a batch run's with its result in the store, a REST run's here. */
    if (o->cpu_used_s)
        *o->cpu_used_s = (double)cpu_ns * 1e-9;
    else if (srv && o->owner && o->owner[0])
        tvsim__serve_usage_add(srv, o->owner, (double)cpu_ns * 1e-9);
    if (srv) {
        int64_t dt = tvsim__serve_mono_ns() - t_start;
        tvsim__serve_hist_add(&srv->metrics.run_duration, dt);
        atomic_fetch_add(&srv->metrics.run_cpu_ns, (uint64_t)dt);
        atomic_fetch_add(rc == 0                         ? &srv->metrics.runs_ok
                         : rc == TVSIM__SERVE_ECANCELLED ? &srv->metrics.runs_cancelled
                                                         : &srv->metrics.runs_failed,
                         1);
    }
    free(kjson);
    for (size_t i = 0; tr && i < ntr; i++)
        free(tr[i]);
    free(tr);
    free(idx);
    free(buf);
    tvsim_kpi_free(kpi);
    tvsim_session_free(sim);
    tvsim_scenario_free(sc);
    return rc;
}

/* --------------------------------------------------------------- batches */

void tvsim__serve_expansion_free(tvsim__expansion *e)
{
    for (size_t i = 0; i < e->n; i++) {
        free(e->scenarios[i]);
        free(e->params[i]);
    }
    free(e->scenarios);
    free(e->params);
}

static int tvsim__expansion_add(tvsim__expansion *e, char *scenario, char *params)
{
    if (e->n == e->cap) {
        size_t cap = e->cap ? e->cap * 2 : 64;
        char **s = realloc(e->scenarios, cap * sizeof *s);
        if (!s) return -1;
        e->scenarios = s;
        char **p = realloc(e->params, cap * sizeof *p);
        if (!p) return -1;
        e->params = p;
        e->cap = cap;
    }
    e->scenarios[e->n] = scenario;
    e->params[e->n] = params;
    e->n++;
    return 0;
}

static int tvsim__fail(char **err_body, int status, const char *code, const char *path,
                       const char *msg)
{
    *err_body = tvsim__serve_error_body(code, path, msg);
    return status;
}

/* Validates one expanded scenario; on failure builds the error with base + its path. */
static int tvsim__validate(const char *json, const char *base, char *path, size_t path_cap,
                           char *msg, size_t msg_cap)
{
    tvsim_scenario *sc = NULL;
    tvsim_error e;
    memset(&e, 0, sizeof e);
    int rc = tvsim_scenario_parse(json, strlen(json), &sc, &e);
    tvsim_scenario_free(sc);
    if (rc == 0) return 0;
    snprintf(path, path_cap, "%s%s", base, e.path);
    /* The core's message starts with its own path; prefix ours. */
    snprintf(msg, msg_cap, "%s%s%s", base, e.path[0] ? "" : ": ", e.message);
    return -1;
}

/* A sweep {base, grid | list | design} expanded into its runs, each validated:
 * ex gets each run's varied pairs (params, JSON) and, in scenarios, the whole
 * scenario when keep_scenarios, else the pairs again (the store keeps the base
 * once, in the batch's options). Returns 0, or the HTTP status with *err_body
 * naming the first bad value's path. Shared by POST /api/v1/batches and
 * `tvsim sweep`. */
int tvsim__serve_sweep_expand(const cJSON *sweep, size_t max, int keep_scenarios,
                              tvsim__serve_pool *pool, tvsim__expansion *ex, const cJSON **base_out,
                              char **err_body)
{
    char path[600], msg[1200];
    int status = 500;
    cJSON *designed = NULL;
    const cJSON ***axis_items = NULL;
    size_t naxis_items = 0;
    const cJSON *it;
    tvsim_error ferr;
    const char *fcode;
    if (!cJSON_IsObject(sweep)) {
        status = tvsim__fail(err_body, 400, "bad_value", "/sweep",
                             "/sweep: must be an object {base, grid} or {base, list}");
        goto out;
    }
    static const char *const sweep_fields[] = {"base", "grid", "list", "design", NULL};
    fcode = tvsim__serve_check_fields(sweep, "/sweep", sweep_fields, &ferr);
    if (fcode) {
        status = tvsim__fail(err_body, 400, fcode, ferr.path, ferr.message);
        goto out;
    }
    const cJSON *base = cJSON_GetObjectItemCaseSensitive(sweep, "base");
    const cJSON *grid = cJSON_GetObjectItemCaseSensitive(sweep, "grid");
    const cJSON *plist = cJSON_GetObjectItemCaseSensitive(sweep, "list");
    const cJSON *design = cJSON_GetObjectItemCaseSensitive(sweep, "design");
    if (!cJSON_IsObject(base)) {
        status = tvsim__fail(err_body, 400, "bad_value", "/sweep/base",
                             "/sweep/base: must be a scenario object");
        goto out;
    }
    if ((grid != NULL) + (plist != NULL) + (design != NULL) != 1) {
        status = tvsim__fail(err_body, 400, "bad_request", "/sweep",
                             "/sweep: give exactly one of \"grid\", \"list\" or \"design\"");
        goto out;
    }
    if (design) {
        /* A designed experiment is expanded into the list it stands for
         * (serve_design.c); its errors point into /sweep/design. */
        int dstatus = 400;
        designed = tvsim__design_expand(design, max, &dstatus, path, sizeof path, msg, sizeof msg);
        if (!designed) {
            status = tvsim__fail(err_body, dstatus,
                                 dstatus == 413 ? "batch_too_large" : "bad_value", path, msg);
            goto out;
        }
        plist = designed;
    }
    /* Each run is a set of (pointer, value) pairs; grid runs are the product. */
    size_t nkeys = 0, total = 1;
    const cJSON *axes[64];
    size_t axis_n[64];
    if (grid) {
        if (!cJSON_IsObject(grid) || cJSON_GetArraySize(grid) == 0 ||
            cJSON_GetArraySize(grid) > 64) {
            status = tvsim__fail(err_body, 400, "bad_value", "/sweep/grid",
                                 "/sweep/grid: must map 1..64 JSON pointers to value arrays");
            goto out;
        }
        cJSON_ArrayForEach(it, grid)
        {
            snprintf(path, sizeof path, "/sweep/grid");
            tvsim__serve_path_push(path, sizeof path, it->string);
            if (it->string[0] != '/') {
                snprintf(msg, sizeof msg,
                         "%s: the key must be a JSON pointer into the scenario, like "
                         "\"/driver/initial_speed\"",
                         path);
                status = tvsim__fail(err_body, 400, "bad_value", path, msg);
                goto out;
            }
            if (!cJSON_IsArray(it) || cJSON_GetArraySize(it) == 0) {
                snprintf(msg, sizeof msg, "%s: must be a non-empty array of values", path);
                status = tvsim__fail(err_body, 400, "bad_value", path, msg);
                goto out;
            }
            size_t k = (size_t)cJSON_GetArraySize(it);
            if (total > max / k + 1 || total * k > max) {
                snprintf(msg, sizeof msg,
                         "/sweep/grid: the grid has more runs than the batch limit of %zu", max);
                status = tvsim__fail(err_body, 413, "batch_too_large", "/sweep/grid", msg);
                goto out;
            }
            total *= k;
            axis_n[nkeys] = k;
            axes[nkeys++] = it;
        }
    } else {
        if (!cJSON_IsArray(plist) || cJSON_GetArraySize(plist) == 0) {
            status = tvsim__fail(err_body, 400, "bad_value", "/sweep/list",
                                 "/sweep/list: must be a non-empty array of objects");
            goto out;
        }
        total = (size_t)cJSON_GetArraySize(plist);
        if (total > max) {
            snprintf(msg, sizeof msg, "/sweep/list: %zu runs exceed the batch limit of %zu", total,
                     max);
            status = tvsim__fail(err_body, 413, "batch_too_large", "/sweep/list", msg);
            goto out;
        }
    }
    /* The axes' values by index, so each run costs the same (no list walks). */
    axis_items = calloc(nkeys ? nkeys : 1, sizeof *axis_items);
    for (size_t k = 0; axis_items && k < nkeys; k++) {
        axis_items[k] = calloc(axis_n[k], sizeof **axis_items);
        if (!axis_items[k]) {
            status = tvsim__fail(err_body, 500, "internal", "", "out of memory");
            goto out;
        }
        size_t j = 0;
        for (const cJSON *v = axes[k]->child; v && j < axis_n[k]; v = v->next)
            axis_items[k][j++] = v;
    }
    if (!axis_items) {
        status = tvsim__fail(err_body, 500, "internal", "", "out of memory");
        goto out;
    }
    naxis_items = nkeys;
    /* The base is stored once (in the options); each run keeps its pairs only. */
    *base_out = base;
    const cJSON *pairs = grid ? NULL : plist->child;
    for (size_t r = 0; r < total; r++, pairs = pairs ? pairs->next : NULL) {
        /* Expansion runs on a worker; live sessions due meanwhile still tick. */
        if (r % 256 == 255 && pool) tvsim__serve_pool_service_due(pool);
        cJSON *doc = cJSON_Duplicate(base, 1);
        cJSON *params = cJSON_CreateObject();
        if (!doc || !params) {
            cJSON_Delete(doc);
            cJSON_Delete(params);
            status = tvsim__fail(err_body, 500, "internal", "", "out of memory");
            goto out;
        }
        size_t rem = r;
        char vpath[600] = "";
        if (!grid && !cJSON_IsObject(pairs)) {
            snprintf(path, sizeof path, "%s/%zu", designed ? "/sweep/design/runs" : "/sweep/list",
                     r);
            snprintf(msg, sizeof msg, "%s: must be an object of JSON pointer: value", path);
            cJSON_Delete(doc);
            cJSON_Delete(params);
            status = tvsim__fail(err_body, 400, "bad_value", path, msg);
            goto out;
        }
        /* Grid: the last axis varies fastest. */
        size_t nset = grid ? nkeys : (size_t)cJSON_GetArraySize(pairs);
        const cJSON *pv = grid ? NULL : pairs->child;
        size_t stride_div[64];
        if (grid) {
            size_t stride = 1;
            for (size_t k = nkeys; k-- > 0;) {
                stride_div[k] = stride;
                stride *= axis_n[k];
            }
        }
        int bad = 0;
        for (size_t k = 0; k < nset && !bad; k++) {
            const char *key;
            const cJSON *val;
            if (grid) {
                size_t j = (rem / stride_div[k]) % axis_n[k];
                key = axes[k]->string;
                val = axis_items[k][j];
                snprintf(vpath, sizeof vpath, "/sweep/grid");
                tvsim__serve_path_push(vpath, sizeof vpath, key);
                snprintf(vpath + strlen(vpath), sizeof vpath - strlen(vpath), "/%zu", j);
            } else {
                key = pv->string;
                val = pv;
                snprintf(vpath, sizeof vpath, "%s/%zu",
                         designed ? "/sweep/design/runs" : "/sweep/list", r);
                tvsim__serve_path_push(vpath, sizeof vpath, key);
                pv = pv->next;
            }
            char why[400];
            if (tvsim__serve_json_set_pointer(doc, key, val, why, sizeof why)) {
                snprintf(msg, sizeof msg, "%s: %s", vpath, why);
                status = tvsim__fail(err_body, 400, "bad_value", vpath, msg);
                bad = 1;
                break;
            }
            cJSON_AddItemToObject(params, key, cJSON_Duplicate(val, 1));
        }
        char *text = bad ? NULL : tvsim_json_print(doc, 0);
        char *ptext = bad ? NULL : tvsim_json_print(params, 0);
        cJSON_Delete(doc);
        cJSON_Delete(params);
        if (bad) goto out;
        char *pcopy = ptext ? strdup(keep_scenarios && text ? text : ptext) : NULL;
        if (!text || !ptext || !pcopy || tvsim__expansion_add(ex, pcopy, ptext)) {
            free(text);
            free(ptext);
            free(pcopy);
            status = tvsim__fail(err_body, 500, "internal", "", "out of memory");
            goto out;
        }
        if (tvsim__validate(text, "/sweep/base", path, sizeof path, msg, sizeof msg)) {
            /* Point at the varied value when the failing field is one of them. */
            tvsim_scenario *sc = NULL;
            tvsim_error e;
            memset(&e, 0, sizeof e);
            tvsim_scenario_parse(text, strlen(text), &sc, &e);
            tvsim_scenario_free(sc);
            const cJSON *pp;
            cJSON *pj = cJSON_Parse(ptext);
            cJSON_ArrayForEach(pp, pj)
            {
                size_t kl = strlen(pp->string);
                if (!strncmp(e.path, pp->string, kl) && (e.path[kl] == '\0' || e.path[kl] == '/')) {
                    if (grid) {
                        const cJSON *ax = cJSON_GetObjectItemCaseSensitive(grid, pp->string);
                        size_t k = 0;
                        while (k < nkeys && axes[k] != ax)
                            k++;
                        size_t n = (size_t)cJSON_GetArraySize(ax);
                        snprintf(path, sizeof path, "/sweep/grid");
                        tvsim__serve_path_push(path, sizeof path, pp->string);
                        snprintf(path + strlen(path), sizeof path - strlen(path), "/%zu",
                                 (r / stride_div[k]) % n);
                    } else {
                        snprintf(path, sizeof path, "%s/%zu",
                                 designed ? "/sweep/design/runs" : "/sweep/list", r);
                        tvsim__serve_path_push(path, sizeof path, pp->string);
                    }
                    snprintf(msg, sizeof msg, "%s: run %zu: %s", path, r, e.message);
                    break;
                }
            }
            cJSON_Delete(pj);
            free(text);
            status = tvsim__fail(err_body, 400, "bad_scenario", path, msg);
            goto out;
        }
        free(text);
    }
    status = 0;
out:
    for (size_t k = 0; axis_items && k < naxis_items; k++)
        free(axis_items[k]);
    free(axis_items);
    cJSON_Delete(designed);
    return status;
}

static const char *const tvsim__batch_fields[] = {"scenarios",   "sweep", "traces", "channels",
                                                  "sample_rate", "name",  NULL};

int tvsim__serve_batch_submit(tvsim__serve_server *srv, const char *body, size_t len,
                              const char *owner, char *id_out, size_t id_cap, char **err_body)
{
    *err_body = NULL;
    char path[600], msg[1200];
    tvsim__expansion ex = {0};
    int status = 500;
    cJSON *root = NULL, *opts = NULL;
    const cJSON *sweep_base = NULL;
    if (!tvsim__serve_utf8_valid((const unsigned char *)body, len))
        return tvsim__fail(err_body, 400, "bad_utf8", "", "the body is not valid UTF-8");
    root = tvsim__serve_parse_one(body, len);
    if (!root)
        return tvsim__fail(err_body, 400, "bad_json", "", "the body is not one valid JSON value");
    if (!cJSON_IsObject(root)) {
        status = tvsim__fail(err_body, 400, "bad_request", "", "the body must be a JSON object");
        goto out;
    }
    tvsim_error ferr;
    const char *fcode = tvsim__serve_check_fields(root, "", tvsim__batch_fields, &ferr);
    if (fcode) {
        status = tvsim__fail(err_body, 400, fcode, ferr.path, ferr.message);
        goto out;
    }
    if (tvsim__serve_check_run_opts(root, "", path, sizeof path, msg, sizeof msg)) {
        status = tvsim__fail(err_body, 400, "bad_value", path, msg);
        goto out;
    }
    const cJSON *name = cJSON_GetObjectItemCaseSensitive(root, "name");
    if (name && (!cJSON_IsString(name) || strlen(name->valuestring) > 200)) {
        status = tvsim__fail(err_body, 400, "bad_value", "/name",
                             "/name: must be a string of at most 200 characters");
        goto out;
    }
    const cJSON *list = cJSON_GetObjectItemCaseSensitive(root, "scenarios");
    const cJSON *sweep = cJSON_GetObjectItemCaseSensitive(root, "sweep");
    if ((list != NULL) == (sweep != NULL)) {
        status = tvsim__fail(err_body, 400, "bad_request", "",
                             "give exactly one of \"scenarios\" (a list) or \"sweep\"");
        goto out;
    }
    size_t max = (size_t)srv->opt.max_batch_runs;
    if (list) {
        if (!cJSON_IsArray(list) || cJSON_GetArraySize(list) == 0) {
            status = tvsim__fail(err_body, 400, "bad_value", "/scenarios",
                                 "/scenarios: must be a non-empty array of scenario objects");
            goto out;
        }
        if ((size_t)cJSON_GetArraySize(list) > max) {
            snprintf(msg, sizeof msg, "/scenarios: %d runs exceed the batch limit of %zu",
                     cJSON_GetArraySize(list), max);
            status = tvsim__fail(err_body, 413, "batch_too_large", "/scenarios", msg);
            goto out;
        }
        int i = 0;
        const cJSON *sc;
        cJSON_ArrayForEach(sc, list)
        {
            char base[64];
            snprintf(base, sizeof base, "/scenarios/%d", i);
            if (!cJSON_IsObject(sc)) {
                snprintf(msg, sizeof msg, "%s: must be a scenario object", base);
                status = tvsim__fail(err_body, 400, "bad_scenario", base, msg);
                goto out;
            }
            char *text = tvsim_json_print(sc, 0);
            if (!text || tvsim__expansion_add(&ex, text, NULL)) {
                free(text);
                status = tvsim__fail(err_body, 500, "internal", "", "out of memory");
                goto out;
            }
            if (tvsim__validate(text, base, path, sizeof path, msg, sizeof msg)) {
                status = tvsim__fail(err_body, 400, "bad_scenario", path, msg);
                goto out;
            }
            i++;
        }
    } else {
        status = tvsim__serve_sweep_expand(sweep, max, 0, srv->pool, &ex, &sweep_base, err_body);
        if (status) goto out;
        status = 500;
    }
    opts = cJSON_CreateObject();
    const cJSON *tr = cJSON_GetObjectItemCaseSensitive(root, "traces");
    const cJSON *ch = cJSON_GetObjectItemCaseSensitive(root, "channels");
    const cJSON *sr = cJSON_GetObjectItemCaseSensitive(root, "sample_rate");
    int traces = cJSON_IsTrue(tr) || ch;
    if (traces && ex.n > (size_t)srv->opt.max_trace_runs) {
        snprintf(msg, sizeof msg,
                 "/traces: batches with traces may have at most %d runs, this one has %zu",
                 srv->opt.max_trace_runs, ex.n);
        status = tvsim__fail(err_body, 413, "batch_too_large", "/traces", msg);
        goto out;
    }
    if (tr) cJSON_AddItemToObject(opts, "traces", cJSON_Duplicate(tr, 1));
    if (ch) cJSON_AddItemToObject(opts, "channels", cJSON_Duplicate(ch, 1));
    if (sr) cJSON_AddItemToObject(opts, "sample_rate", cJSON_Duplicate(sr, 1));
    if (name) cJSON_AddItemToObject(opts, "name", cJSON_Duplicate(name, 1));
    if (sweep_base) cJSON_AddItemToObject(opts, "base", cJSON_Duplicate(sweep_base, 1));
    /* Who the runs are charged to (the key's CPU quota): read back by the workers. */
    if (owner && owner[0]) cJSON_AddStringToObject(opts, "owner", owner);
    long queued = atomic_load(&srv->batch_queued);
    if ((long)ex.n > srv->opt.max_queued_runs) {
        snprintf(msg, sizeof msg, "%zu runs can never fit the batch queue of %ld runs", ex.n,
                 srv->opt.max_queued_runs);
        status = tvsim__fail(err_body, 413, "batch_too_large", "", msg);
        goto out;
    }
    if (queued + (long)ex.n > srv->opt.max_queued_runs) {
        snprintf(msg, sizeof msg,
                 "the batch queue is full: %ld runs waiting, %zu more would exceed %ld; retry "
                 "later",
                 queued, ex.n, srv->opt.max_queued_runs);
        status = tvsim__fail(err_body, 429, "queue_full", "", msg);
        goto out;
    }
    if (owner && owner[0]) {
        /* The key's own share of the queue (docs/security.md, quotas per key). */
        long mine = tvsim_serve_store_queued_by(srv->store, owner);
        if (mine == TVSIM_SERVE_STORE_EUNAVAIL) {
            status =
                tvsim__fail(err_body, 503, "store_unavailable", "",
                            "the job store cannot be reached; nothing was stored, retry later");
            goto out;
        }
        if (mine >= 0 && mine + (long)ex.n > srv->opt.key_max_queued_runs) {
            snprintf(msg, sizeof msg,
                     "quota key-max-queued-runs: key \"%.64s\" has %ld runs waiting, %zu more "
                     "would exceed %ld; retry when some have run",
                     owner, mine, ex.n, srv->opt.key_max_queued_runs);
            status = tvsim__fail(err_body, 429, "quota_exceeded", "", msg);
            goto out;
        }
    }
    char id[TVSIM__SERVE_ID_LEN] = "b_";
    if (tvsim__serve_random_hex(id + 2, 32)) {
        status = tvsim__fail(err_body, 500, "internal", "", "no randomness for an id");
        goto out;
    }
    char *otext = tvsim_json_print(opts, 0);
    int src = otext ? tvsim_serve_store_batch_create(srv->store, id, otext, owner, ex.n,
                                                     ex.scenarios, ex.params)
                    : -1;
    free(otext);
    if (src == TVSIM_SERVE_STORE_EUNAVAIL && tvsim_serve_store_broken(srv->store)) {
        char why[420];
        snprintf(why, sizeof why, "the job store %.380s", tvsim_serve_store_broken(srv->store));
        status = tvsim__fail(err_body, 503, "store_unavailable", "", why);
        goto out;
    }
    if (src == TVSIM_SERVE_STORE_EUNAVAIL) {
        status = tvsim__fail(err_body, 503, "store_unavailable", "",
                             "the job store cannot be reached; nothing was stored, retry later");
        goto out;
    }
    if (src) {
        status = tvsim__fail(err_body, 500, "store_error", "", "the job store refused the batch");
        goto out;
    }
    atomic_fetch_add(&srv->batch_queued, (long)ex.n);
    atomic_fetch_add(&srv->metrics.batches_accepted, 1);
    snprintf(id_out, id_cap, "%s", id);
    tvsim__serve_pool_batch_kick(srv->pool);
    status = 202;
out:
    tvsim__serve_expansion_free(&ex);
    cJSON_Delete(opts);
    cJSON_Delete(root);
    return status;
}

char *tvsim__serve_batch_scenario(const cJSON *options, const char *stored)
{
    const cJSON *base = cJSON_GetObjectItemCaseSensitive(options, "base");
    if (!cJSON_IsObject(base)) return strdup(stored);
    cJSON *doc = cJSON_Duplicate(base, 1);
    cJSON *pairs = cJSON_Parse(stored);
    const cJSON *pv;
    char why[400];
    cJSON_ArrayForEach(pv, pairs)
    {
        /* Checked at submission; a failure here leaves the base value. */
        (void)tvsim__serve_json_set_pointer(doc, pv->string, pv, why, sizeof why);
    }
    char *text = doc ? tvsim_json_print(doc, 0) : NULL;
    cJSON_Delete(pairs);
    cJSON_Delete(doc);
    return text;
}

#define TVSIM__CLAIM_BLOCK 8 /* runs claimed (and stored) per store transaction */

/* A result that could not be stored (the store went away) is retried until it is:
 * the heartbeat keeps the lease meanwhile. On shutdown, after this long the runs are
 * left to their leases. */
#define TVSIM__FINISH_GIVE_UP_NS 10000000000LL

static void tvsim__store_outcomes(tvsim__serve_server *srv, const tvsim_serve_outcome *o, int n)
{
    int64_t since = 0;
    for (int attempt = 0;; attempt++) {
        int rc = tvsim_serve_store_finish_many(srv->store, o, n);
        if (rc == 0) return;
        if (rc != TVSIM_SERVE_STORE_EUNAVAIL && attempt >= 2) break;
        int64_t now = tvsim__serve_mono_ns();
        if (!since) since = now;
        if (tvsim__serve_pool_stopping(srv->pool) && now - since > TVSIM__FINISH_GIVE_UP_NS) break;
        struct timespec ts = {0, 200000000L};
        nanosleep(&ts, NULL);
    }
    for (int i = 0; i < n; i++)
        tvsim_serve_store_release(srv->store, o[i].run_id);
    if (!srv->opt.quiet)
        fprintf(stderr, "tvsim: could not store %d batch results; their leases will expire\n", n);
}

int tvsim__serve_batch_work_one(tvsim__serve_server *srv)
{
    tvsim_serve_claim c[TVSIM__CLAIM_BLOCK];
    int64_t t0 = tvsim__serve_mono_ns(), store_ns = 0;
    int n = tvsim_serve_store_claim_many(srv->store, c, TVSIM__CLAIM_BLOCK);
    store_ns += tvsim__serve_mono_ns() - t0;
    if (n <= 0) {
        if (n == 0) atomic_store(&srv->batch_queued, 0);
        return 0;
    }
    long q = atomic_load(&srv->batch_queued);
    atomic_store(&srv->batch_queued, q > n ? q - n : 0);
    tvsim_serve_outcome out[TVSIM__CLAIM_BLOCK];
    char *results[TVSIM__CLAIM_BLOCK] = {0};
    char errors[TVSIM__CLAIM_BLOCK][512];
    int done = 0, nout = 0;
    for (; done < n; done++) {
        /* Shutting down: the runs not started go back to the queue (checkpoint). */
        if (done > 0 && tvsim__serve_pool_stopping(srv->pool)) break;
        /* A cancel reaches claimed runs here; so does a lease lost to a long stall. */
        t0 = tvsim__serve_mono_ns();
        int go = tvsim_serve_store_run_check(srv->store, &c[done]);
        store_ns += tvsim__serve_mono_ns() - t0;
        if (go == 0) continue;
        cJSON *o = c[done].options ? cJSON_Parse(c[done].options) : NULL;
        tvsim__serve_run_opts opts;
        tvsim__serve_run_opts_parse(o, &opts);
        char owner[72] = "";
        const cJSON *ow = cJSON_GetObjectItemCaseSensitive(o, "owner");
        if (cJSON_IsString(ow)) snprintf(owner, sizeof owner, "%s", ow->valuestring);
        opts.owner = owner;
        double cpu_s = 0;
        opts.cpu_used_s = &cpu_s; /* stored with the outcome, for every process to count */
        char *text = tvsim__serve_batch_scenario(o, c[done].scenario);
        cJSON_Delete(o);
        tvsim_error err;
        int r =
            text ? tvsim__serve_run_scenario(srv, text, strlen(text), &opts, &results[nout], &err)
                 : TVSIM_ENOMEM;
        if (!text) snprintf(err.message, sizeof err.message, "out of memory");
        free(text);
        tvsim__serve_run_opts_free(&opts);
        if (r == TVSIM__SERVE_ECANCELLED) break; /* shutdown: back to the queue below */
        snprintf(errors[nout], sizeof errors[nout], "%s", r == 0 ? "" : err.message);
        out[nout].run_id = c[done].run_id;
        out[nout].ok = r == 0;
        out[nout].result = results[nout];
        out[nout].error = errors[nout];
        out[nout].cpu_s = cpu_s;
        nout++;
    }
    t0 = tvsim__serve_mono_ns();
    if (nout > 0) tvsim__store_outcomes(srv, out, nout);
    store_ns += tvsim__serve_mono_ns() - t0;
    atomic_fetch_add(&srv->metrics.batch_store_ns, (uint64_t)store_ns);
    atomic_fetch_add(&srv->metrics.batch_runs_done, (uint64_t)nout);
    for (int i = done; i < n; i++) {
        tvsim_serve_store_unclaim(srv->store, c[i].run_id);
        atomic_fetch_add(&srv->batch_queued, 1);
    }
    for (int i = 0; i < n; i++) {
        free(results[i]);
        tvsim_serve_claim_free(&c[i]);
    }
    return 1;
}
