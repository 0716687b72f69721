/* tvsim serve: options (command line, config file, environment), startup, the
 * service loop, the worker->service mailbox, and shutdown.
 *
 * Signals: SIGINT/SIGTERM are blocked in every thread and taken by a dedicated
 * signal thread with sigwait(), which sets srv->stop and calls lws_cancel_service()
 * (the one lws call allowed from other threads). So there is no global mutable
 * state at all: no handler, no static context pointer. */
#include "serve.h"
#include "serve_internal.h"

#include <errno.h>
#include <math.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <unistd.h>

#ifndef TVSIM_SERVE_SOURCE_DIR
#define TVSIM_SERVE_SOURCE_DIR "."
#endif

#define TVSIM__HOUSEKEEP_US 250000 /* orphan expiry and gauges, 4 times a second */

/* ---------------------------------------------------------------- options */

typedef enum {
    TVSIM__OPT_STR,
    TVSIM__OPT_INT,
    TVSIM__OPT_LONG,
    TVSIM__OPT_DBL,
    TVSIM__OPT_SIZE,
    TVSIM__OPT_FLAG
} tvsim__opt_type;

typedef struct tvsim__opt {
    const char *name;
    tvsim__opt_type type;
    size_t offset;
    size_t size;   /* for strings */
    double lo, hi; /* for numbers */
    const char *help;
} tvsim__opt;

#define TVSIM__O(f) offsetof(tvsim_serve_options, f)
#define TVSIM__S(f) sizeof(((tvsim_serve_options *)0)->f)

static const tvsim__opt tvsim__opts[] = {
    {"host", TVSIM__OPT_STR, TVSIM__O(host), TVSIM__S(host), 0, 0,
     "address to listen on (default 127.0.0.1)"},
    {"port", TVSIM__OPT_INT, TVSIM__O(port), 0, 0, 65535, "TCP port (default 8080; 0 = any free)"},
    {"workers", TVSIM__OPT_INT, TVSIM__O(workers), 0, 1, 256,
     "worker threads (default: the number of cores)"},
    {"data-dir", TVSIM__OPT_STR, TVSIM__O(data_dir), TVSIM__S(data_dir), 0, 0,
     "job store directory (default ./tvsim-data)"},
    {"web-dir", TVSIM__OPT_STR, TVSIM__O(web_dir), TVSIM__S(web_dir), 0, 0,
     "dashboard files (default ./web, else the source tree's web/)"},
    {"scenarios-dir", TVSIM__OPT_STR, TVSIM__O(scenarios_dir), TVSIM__S(scenarios_dir), 0, 0,
     "bundled scenarios for presets (default ./scenarios, else the source tree's)"},
    {"max-sessions", TVSIM__OPT_INT, TVSIM__O(max_sessions), 0, 1, 1000000,
     "live sessions, server-wide (default 1000)"},
    {"max-conn-sessions", TVSIM__OPT_INT, TVSIM__O(max_conn_sessions), 0, 1, 1000000,
     "live sessions one connection may own (default 100)"},
    {"max-msg-rate", TVSIM__OPT_DBL, TVSIM__O(max_msg_rate_hz), 0, 0.1, 1e6,
     "client messages per second per connection (default 200)"},
    {"msg-burst", TVSIM__OPT_DBL, TVSIM__O(msg_burst), 0, 1, 1e6,
     "message burst allowance (default 400)"},
    {"max-message-bytes", TVSIM__OPT_SIZE, TVSIM__O(max_message_bytes), 0, 64, 1 << 30,
     "WebSocket message cap, larger ones close with 1009 (default 1048576)"},
    {"max-body-bytes", TVSIM__OPT_SIZE, TVSIM__O(max_body_bytes), 0, 64, 1 << 30,
     "REST body cap, larger ones get 413 (default 16777216)"},
    {"ring-frames", TVSIM__OPT_INT, TVSIM__O(ring_frames), 0, 2, 100000,
     "frames kept per session for slow readers (default 16)"},
    {"ring-samples", TVSIM__OPT_INT, TVSIM__O(ring_samples), 0, 16, 10000000,
     "samples kept per session (default 4096)"},
    {"grace", TVSIM__OPT_DBL, TVSIM__O(grace_s), 0, 0, 86400,
     "seconds a disconnected owner's sessions are kept (default 60)"},
    {"max-batch-runs", TVSIM__OPT_INT, TVSIM__O(max_batch_runs), 0, 1, 10000000,
     "runs in one batch (default 100000)"},
    {"max-queued-runs", TVSIM__OPT_LONG, TVSIM__O(max_queued_runs), 0, 1, 1e9,
     "batch runs waiting server-wide, 429 beyond (default 1000000)"},
    {"max-pending-runs", TVSIM__OPT_INT, TVSIM__O(max_pending_runs), 0, 1, 1000000,
     "POST /runs waiting for a worker, 429 beyond (default 256)"},
    {"max-trace-runs", TVSIM__OPT_INT, TVSIM__O(max_trace_runs), 0, 1, 10000000,
     "runs in a batch that keeps traces (default 1000)"},
    {"max-out-messages", TVSIM__OPT_INT, TVSIM__O(max_out_messages), 0, 8, 1000000,
     "replies queued per connection before it is cut off (default 1024)"},
    {"max-run-samples", TVSIM__OPT_DBL, TVSIM__O(max_run_samples), 0, 1, 1e12,
     "samples (duration x sample rate) one run may compute (default 20000000)"},
    {"max-trace-bytes", TVSIM__OPT_SIZE, TVSIM__O(max_trace_bytes), 0, 1024, 1e12,
     "trace data one request may ask for, 8 bytes a value (default 268435456)"},
    {"max-run-wall", TVSIM__OPT_DBL, TVSIM__O(max_run_wall_s), 0, 0.001, 1e7,
     "wall seconds one run may take (default 600)"},
    {"max-run-cpu", TVSIM__OPT_DBL, TVSIM__O(max_run_cpu_s), 0, 0.001, 1e7,
     "CPU seconds one run may take (default 600)"},
    {"max-tick-steps", TVSIM__OPT_LONG, TVSIM__O(max_tick_steps), 0, 10, 1e8,
     "solver steps a live session may take per output interval; a session that needs "
     "more ends with an error event (default 5000)"},
    {"cors-origin", TVSIM__OPT_STR, TVSIM__O(cors_origin), TVSIM__S(cors_origin), 0, 0,
     "allow this origin (or *) cross-origin REST access (default: off)"},
    {"allowed-origins", TVSIM__OPT_STR, TVSIM__O(allowed_origins), TVSIM__S(allowed_origins), 0, 0,
     "WebSocket origins accepted beside the server's own, comma-separated (default: none)"},
    {"allowed-hosts", TVSIM__OPT_STR, TVSIM__O(allowed_hosts), TVSIM__S(allowed_hosts), 0, 0,
     "Host names answered beside the bound name and loopback, comma-separated, * = any "
     "(default: none)"},
    {"quiet", TVSIM__OPT_FLAG, TVSIM__O(quiet), 0, 0, 1, "log errors only"},
    {"store", TVSIM__OPT_STR, TVSIM__O(store), TVSIM__S(store), 0, 0,
     "job store: sqlite:PATH or postgresql://user@host:port/db (default DATA_DIR/tvsim.db)"},
    {"batch-workers", TVSIM__OPT_INT, TVSIM__O(batch_workers), 0, 0, 256,
     "workers that also run batch runs (default: all; 0 leaves them to tvsim worker)"},
    {"lease", TVSIM__OPT_DBL, TVSIM__O(lease_s), 0, 1, 86400,
     "seconds a claimed batch run is held without a heartbeat (default 30)"},
    {"node-id", TVSIM__OPT_STR, TVSIM__O(node_id), TVSIM__S(node_id), 0, 0,
     "this node's id behind a proxy: in session ids and reconnect URLs (default none)"},
    {"public-url", TVSIM__OPT_STR, TVSIM__O(public_url), TVSIM__S(public_url), 0, 0,
     "WebSocket URL clients reach the nodes by, e.g. ws://lb:8000/ws (default this node's)"},
    {"tls-cert", TVSIM__OPT_STR, TVSIM__O(tls_cert), TVSIM__S(tls_cert), 0, 0,
     "PEM certificate (chain) file: serve https:// and wss:// on the port (with --tls-key)"},
    {"tls-key", TVSIM__OPT_STR, TVSIM__O(tls_key), TVSIM__S(tls_key), 0, 0,
     "PEM private key file of --tls-cert"},
    {"auth", TVSIM__OPT_STR, TVSIM__O(auth), TVSIM__S(auth), 0, 0,
     "none, required or auto: API keys needed once one exists (default auto; tvsim keys)"},
    {"audit-log", TVSIM__OPT_STR, TVSIM__O(audit_log), TVSIM__S(audit_log), 0, 0,
     "append audit lines (one JSON object each) to this file (default: stderr)"},
    {"key-max-sessions", TVSIM__OPT_INT, TVSIM__O(key_max_sessions), 0, 1, 1000000,
     "live sessions one API key may own (default 100)"},
    {"key-max-queued-runs", TVSIM__OPT_LONG, TVSIM__O(key_max_queued_runs), 0, 1, 1e9,
     "batch runs of one API key waiting in the queue, 429 beyond (default 100000)"},
    {"key-cpu-per-hour", TVSIM__OPT_DBL, TVSIM__O(key_cpu_per_hour), 0, 1, 1e9,
     "CPU seconds one API key's runs may use per hour, 429 beyond (default 7200)"},
    {"key-max-conns", TVSIM__OPT_INT, TVSIM__O(key_max_conns), 0, 1, 1000000,
     "WebSocket connections of one API key (default 64)"},
    {"key-recheck", TVSIM__OPT_DBL, TVSIM__O(key_recheck_s), 0, 0.05, 3600,
     "seconds between checks of open WebSockets' API keys: revoked ones are closed "
     "(default 2)"},
    {"heap-trim", TVSIM__OPT_DBL, TVSIM__O(heap_trim_s), 0, 0, 3600,
     "seconds between returns of freed heap memory to the system (malloc_trim, on the "
     "agent thread), 0: never (default 1)"},
    {"max-conns-per-addr", TVSIM__OPT_INT, TVSIM__O(max_conns_per_addr), 0, 1, 1000000,
     "WebSocket connections from one remote address (default 64)"},
    {"max-sessions-per-addr", TVSIM__OPT_INT, TVSIM__O(max_sessions_per_addr), 0, 1, 1000000,
     "live sessions owned from one remote address (default 250)"},
};

#define TVSIM__NOPTS (sizeof tvsim__opts / sizeof tvsim__opts[0])

void tvsim__serve_budget_defaults(tvsim_serve_options *o)
{
    o->max_run_samples = 2e7;
    o->max_trace_bytes = (size_t)256 << 20;
    o->max_run_wall_s = 600;
    o->max_run_cpu_s = 600;
    o->max_tick_steps = 5000;
}

void tvsim__serve_default_options(tvsim_serve_options *o)
{
    memset(o, 0, sizeof *o);
    snprintf(o->host, sizeof o->host, "127.0.0.1");
    o->port = 8080;
    long n = sysconf(_SC_NPROCESSORS_ONLN);
    o->workers = n > 0 ? (int)n : 1;
    snprintf(o->data_dir, sizeof o->data_dir, "./tvsim-data");
    struct stat st;
    if (stat("web", &st) == 0 && S_ISDIR(st.st_mode))
        snprintf(o->web_dir, sizeof o->web_dir, "web");
    else
        snprintf(o->web_dir, sizeof o->web_dir, "%s/web", TVSIM_SERVE_SOURCE_DIR);
    if (stat("scenarios", &st) == 0 && S_ISDIR(st.st_mode))
        snprintf(o->scenarios_dir, sizeof o->scenarios_dir, "scenarios");
    else
        snprintf(o->scenarios_dir, sizeof o->scenarios_dir, "%s/scenarios", TVSIM_SERVE_SOURCE_DIR);
    o->max_sessions = 1000;
    o->max_conn_sessions = 100;
    o->max_msg_rate_hz = 200;
    o->msg_burst = 400;
    o->max_message_bytes = 1u << 20;
    o->max_body_bytes = 16u << 20;
    o->ring_frames = 16; /* 0.32 s at 50 frames/s: 18 KiB of 70 channels at 100 Hz (issue 15) */
    o->ring_samples = 4096;
    o->grace_s = 60;
    o->max_batch_runs = 100000;
    o->max_queued_runs = 1000000;
    o->max_pending_runs = 256;
    o->max_trace_runs = 1000;
    o->max_out_messages = 1024;
    o->batch_workers = -1;
    o->lease_s = 30;
    snprintf(o->auth, sizeof o->auth, "auto");
    o->key_max_sessions = 100;
    o->key_max_queued_runs = 100000;
    o->key_cpu_per_hour = 7200;
    o->key_max_conns = 64;
    o->key_recheck_s = 2;
    o->heap_trim_s = 1;
    o->max_conns_per_addr = 64;
    o->max_sessions_per_addr = 250;
    tvsim__serve_budget_defaults(o);
}

static int tvsim__set_option(tvsim_serve_options *o, const char *name, const char *value,
                             const char *source)
{
    for (size_t i = 0; i < TVSIM__NOPTS; i++) {
        const tvsim__opt *d = &tvsim__opts[i];
        if (strcmp(d->name, name)) continue;
        char *field = (char *)o + d->offset;
        if (d->type == TVSIM__OPT_STR) {
            if (strlen(value) >= d->size) {
                fprintf(stderr, "tvsim serve: %s: %s is too long\n", source, name);
                return -1;
            }
            snprintf(field, d->size, "%s", value);
            return 0;
        }
        if (d->type == TVSIM__OPT_FLAG) {
            int v = !strcmp(value, "1") || !strcmp(value, "true") || !strcmp(value, "yes") ||
                    !strcmp(value, "on");
            if (!v && strcmp(value, "0") && strcmp(value, "false") && strcmp(value, "no") &&
                strcmp(value, "off")) {
                fprintf(stderr, "tvsim serve: %s: %s must be true or false, got \"%s\"\n", source,
                        name, value);
                return -1;
            }
            *(int *)field = v;
            return 0;
        }
        char *end = NULL;
        errno = 0;
        double v = strtod(value, &end);
        if (!*value || *end || errno || !isfinite(v) || v < d->lo || v > d->hi ||
            (d->type != TVSIM__OPT_DBL && v != floor(v))) {
            fprintf(stderr, "tvsim serve: %s: %s must be %s in [%g, %g], got \"%s\"\n", source,
                    name, d->type == TVSIM__OPT_DBL ? "a number" : "a whole number", d->lo, d->hi,
                    value);
            return -1;
        }
        switch (d->type) {
        case TVSIM__OPT_INT:
            *(int *)field = (int)v;
            break;
        case TVSIM__OPT_LONG:
            *(long *)field = (long)v;
            break;
        case TVSIM__OPT_SIZE:
            *(size_t *)field = (size_t)v;
            break;
        default:
            *(double *)field = v;
            break;
        }
        return 0;
    }
    fprintf(stderr, "tvsim serve: %s: unknown option \"%s\" (see tvsim serve --help)\n", source,
            name);
    return -1;
}

static int tvsim__load_config(tvsim_serve_options *o, const char *path)
{
    FILE *f = fopen(path, "r");
    if (!f) {
        fprintf(stderr, "tvsim serve: cannot read config file %s: %s\n", path, strerror(errno));
        return -1;
    }
    char line[PATH_MAX + 256];
    int lineno = 0, rc = 0;
    while (rc == 0 && fgets(line, sizeof line, f)) {
        lineno++;
        char *p = line + strspn(line, " \t");
        if (*p == '#' || *p == '\n' || *p == '\0') continue;
        char *eq = strchr(p, '=');
        char where[PATH_MAX + 32];
        snprintf(where, sizeof where, "%s:%d", path, lineno);
        if (!eq) {
            fprintf(stderr, "tvsim serve: %s: expected \"name = value\"\n", where);
            rc = -1;
            break;
        }
        char *k_end = eq;
        while (k_end > p && (k_end[-1] == ' ' || k_end[-1] == '\t'))
            k_end--;
        *k_end = '\0';
        char *v = eq + 1 + strspn(eq + 1, " \t");
        size_t vl = strlen(v);
        while (vl && (v[vl - 1] == '\n' || v[vl - 1] == '\r' || v[vl - 1] == ' '))
            v[--vl] = '\0';
        if (vl >= 2 && v[0] == '"' && v[vl - 1] == '"') {
            v[vl - 1] = '\0';
            v++;
        }
        rc = tvsim__set_option(o, p, v, where);
    }
    fclose(f);
    return rc;
}

static void tvsim__usage(FILE *f)
{
    fprintf(f, "usage: tvsim serve [options]\n\n"
               "Serves the dashboard, the WebSocket protocol tvsim.v1 and REST /api/v1 on one "
               "port.\nOptions (also \"name = value\" lines in --config FILE, or environment "
               "TVSIM_NAME;\ncommand line beats environment beats config file):\n");
    for (size_t i = 0; i < TVSIM__NOPTS; i++)
        fprintf(f, "  --%-20s %s\n", tvsim__opts[i].name, tvsim__opts[i].help);
    fprintf(f, "  --%-20s %s\n  --%-20s %s\n", "config FILE", "read options from FILE", "help",
            "show this help");
    fprintf(f, "Job store backends in this build: sqlite%s\n",
            tvsim_serve_store_backend_available("postgresql") ? ", postgresql" : "");
    fprintf(f, "\nexamples:\n"
               "  tvsim serve                                  # 127.0.0.1:8080, data in "
               "./tvsim-data\n"
               "  tvsim serve --port=0 --data-dir /tmp/tv      # any free port (printed)\n"
               "  tvsim serve --host 0.0.0.0 --workers 8 --config /etc/tvsim.conf\n");
}

/* Returns 0 to run, 1 when help was printed, -1 on a bad option. */
/* TLS needs both files, readable, before the port opens: a typo is a startup
 * error that names the file, not a server that silently speaks plain HTTP. */
static int tvsim__check_tls(const tvsim_serve_options *o)
{
    if (!o->tls_cert[0] && !o->tls_key[0]) return 0;
    if (!o->tls_cert[0] || !o->tls_key[0]) {
        fprintf(stderr, "tvsim serve: --tls-cert and --tls-key go together (got only --%s)\n",
                o->tls_cert[0] ? "tls-cert" : "tls-key");
        return -1;
    }
    const char *files[2][2] = {{"tls-cert", o->tls_cert}, {"tls-key", o->tls_key}};
    for (int i = 0; i < 2; i++) {
        FILE *f = fopen(files[i][1], "rb");
        if (!f) {
            fprintf(stderr, "tvsim serve: --%s: cannot read \"%s\": %s\n", files[i][0], files[i][1],
                    strerror(errno));
            return -1;
        }
        fclose(f);
    }
    return 0;
}

static int tvsim__parse_options(tvsim_serve_options *o, int argc, char **argv)
{
    tvsim__serve_default_options(o);
    const char *config = getenv("TVSIM_CONFIG");
    for (int i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "--help") || !strcmp(argv[i], "-h")) {
            tvsim__usage(stdout);
            return 1;
        }
        if (!strcmp(argv[i], "--config") && i + 1 < argc) config = argv[i + 1];
        if (!strncmp(argv[i], "--config=", 9)) config = argv[i] + 9;
    }
    if (config && tvsim__load_config(o, config)) return -1;
    for (size_t i = 0; i < TVSIM__NOPTS; i++) {
        char env[64] = "TVSIM_";
        size_t n = strlen(env);
        for (const char *p = tvsim__opts[i].name; *p && n + 1 < sizeof env; p++)
            env[n++] = *p == '-' ? '_' : (char)(*p >= 'a' && *p <= 'z' ? *p - 32 : *p);
        env[n] = '\0';
        const char *v = getenv(env);
        if (v && tvsim__set_option(o, tvsim__opts[i].name, v, env)) return -1;
    }
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        if (strncmp(a, "--", 2)) {
            fprintf(stderr, "tvsim serve: unexpected argument \"%s\" (see --help)\n", a);
            return -1;
        }
        char name[64];
        const char *value = NULL;
        const char *eq = strchr(a + 2, '=');
        size_t nl = eq ? (size_t)(eq - a - 2) : strlen(a + 2);
        if (nl >= sizeof name) nl = sizeof name - 1;
        memcpy(name, a + 2, nl);
        name[nl] = '\0';
        int is_flag = 0, known = !strcmp(name, "config");
        for (size_t k = 0; k < TVSIM__NOPTS; k++) {
            if (strcmp(tvsim__opts[k].name, name)) continue;
            known = 1;
            if (tvsim__opts[k].type == TVSIM__OPT_FLAG) is_flag = 1;
        }
        /* An unknown name is the error, whatever follows it (not "needs a value"). */
        if (!known) {
            fprintf(stderr, "tvsim serve: unknown option \"--%s\" (see --help)\n", name);
            return -1;
        }
        if (eq) {
            value = eq + 1;
        } else if (is_flag) {
            value = "1";
        } else if (i + 1 < argc) {
            value = argv[++i];
        } else {
            fprintf(stderr, "tvsim serve: --%s needs a value\n", name);
            return -1;
        }
        if (!strcmp(name, "config")) continue;
        if (tvsim__set_option(o, name, value, "command line")) return -1;
    }
    if (o->msg_burst < 1) o->msg_burst = 1;
    if (o->batch_workers < 0 || o->batch_workers > o->workers) o->batch_workers = o->workers;
    if (strspn(o->node_id, "abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789-") !=
        strlen(o->node_id)) {
        fprintf(stderr, "tvsim serve: node-id must be letters, digits and -, got \"%s\"\n",
                o->node_id);
        return -1;
    }
    return tvsim__check_tls(o);
}

/* ---------------------------------------------------------------- mailbox */

/* Coalesces wake-ups of the service thread: at most one pending, and none during the
 * quiet period after a drain (the service thread's sul_mail timer drains then). This
 * caps poll() rounds at about 1000/s however many sessions tick. */
static void tvsim__signal_locked(tvsim__serve_server *srv, int *sig)
{
    *sig = 0;
    if (srv->mail_signalled) return;
    srv->mail_signalled = 1;
    *sig = tvsim__serve_mono_ns() >= srv->mail_quiet_until_ns;
}

void tvsim__serve_notify(tvsim__serve_server *srv)
{
    int sig;
    pthread_mutex_lock(&srv->mail_mu);
    tvsim__signal_locked(srv, &sig);
    pthread_mutex_unlock(&srv->mail_mu);
    if (sig && srv->ctx) lws_cancel_service(srv->ctx);
}

void tvsim__serve_mark_dirty(tvsim__serve_server *srv, tvsim__serve_session *s)
{
    int sig;
    pthread_mutex_lock(&srv->mail_mu);
    if (!s->in_mailbox) {
        if (srv->ndirty == srv->dirty_cap) {
            size_t cap = srv->dirty_cap ? srv->dirty_cap * 2 : 64;
            tvsim__serve_session **d = realloc(srv->dirty, cap * sizeof *d);
            if (d) {
                srv->dirty = d;
                srv->dirty_cap = cap;
            }
        }
        if (srv->ndirty < srv->dirty_cap) {
            srv->dirty[srv->ndirty++] = s;
            s->in_mailbox = 1;
        }
    }
    tvsim__signal_locked(srv, &sig);
    pthread_mutex_unlock(&srv->mail_mu);
    if (sig && srv->ctx) lws_cancel_service(srv->ctx);
}

void tvsim__serve_job_done(tvsim__serve_server *srv, tvsim__serve_job *job)
{
    int sig;
    pthread_mutex_lock(&srv->mail_mu);
    job->next = srv->done_jobs;
    srv->done_jobs = job;
    tvsim__signal_locked(srv, &sig);
    pthread_mutex_unlock(&srv->mail_mu);
    if (sig && srv->ctx) lws_cancel_service(srv->ctx);
}

void tvsim__serve_retire(tvsim__serve_server *srv, tvsim__serve_session *s)
{
    int sig;
    pthread_mutex_lock(&srv->mail_mu);
    s->hash_next = srv->retired;
    srv->retired = s;
    tvsim__signal_locked(srv, &sig);
    pthread_mutex_unlock(&srv->mail_mu);
    if (sig && srv->ctx) lws_cancel_service(srv->ctx);
}

/* ------------------------------------------------------------- lifecycle */

typedef struct tvsim__sigctx {
    tvsim__serve_server *srv;
    sigset_t set;
} tvsim__sigctx;

static void *tvsim__signal_thread(void *arg)
{
    tvsim__sigctx *sc = arg;
    for (;;) {
        int sig = 0;
        if (sigwait(&sc->set, &sig) != 0) continue;
        if (sig == SIGUSR1) return NULL; /* the main thread is done */
        if (atomic_exchange(&sc->srv->stop, 1)) {
            static const char msg[] = "tvsim serve: second signal, exiting now\n";
            ssize_t w = write(2, msg, sizeof msg - 1);
            (void)w;
            _exit(130);
        }
        lws_cancel_service(sc->srv->ctx);
    }
}

static void tvsim__housekeep(lws_sorted_usec_list_t *sul)
{
    tvsim__serve_server *srv = lws_container_of(sul, tvsim__serve_server, sul_housekeep);
    tvsim__serve_ws_housekeep(srv);
    tvsim__serve_conn_check_masks(srv);
    tvsim__serve_metrics_sample_rtf(srv);
    lws_sul_schedule(srv->ctx, 0, &srv->sul_housekeep, tvsim__housekeep, TVSIM__HOUSEKEEP_US);
}

static void tvsim__raise_fd_limit(void)
{
    /* Each WebSocket is a descriptor; the soft limit (often 1024) is too low. */
    struct rlimit rl;
    if (getrlimit(RLIMIT_NOFILE, &rl) == 0 && rl.rlim_cur < rl.rlim_max) {
        rl.rlim_cur = rl.rlim_max;
        setrlimit(RLIMIT_NOFILE, &rl);
    }
}

int tvsim_serve_main(int argc, char **argv)
{
    tvsim__serve_server *srv = calloc(1, sizeof *srv);
    if (!srv) return 1;
    int prc = tvsim__parse_options(&srv->opt, argc, argv);
    if (prc) {
        free(srv);
        return prc > 0 ? 0 : 2;
    }
    int status = 1;
    pthread_mutex_init(&srv->mail_mu, NULL);
    srv->nbuckets = 4096;
    srv->buckets = calloc(srv->nbuckets, sizeof *srv->buckets);
    srv->started_wall_s = tvsim__serve_wall_s();
    if (!srv->buckets) goto out;
    char *real = realpath(srv->opt.web_dir, NULL);
    if (real) {
        snprintf(srv->web_root, sizeof srv->web_root, "%s", real);
        free(real);
    } else if (!srv->opt.quiet) {
        fprintf(stderr, "tvsim serve: no dashboard directory %s; serving the API only\n",
                srv->opt.web_dir);
    }
    char wid[96] = "";
    if (srv->opt.node_id[0]) snprintf(wid, sizeof wid, "%s:%ld", srv->opt.node_id, (long)getpid());
    tvsim_serve_store_config scfg = {srv->opt.store, srv->opt.data_dir, wid[0] ? wid : NULL,
                                     "serve",        srv->opt.lease_s,  srv->opt.workers + 2};
    char err[600];
    if (tvsim_serve_store_open_config(&scfg, &srv->store, err, sizeof err)) {
        fprintf(stderr, "tvsim serve: %s\n", err);
        goto out;
    }
    int arc = tvsim__serve_auth_start(srv);
    if (arc) {
        status = arc;
        goto out;
    }
    long requeued = tvsim_serve_store_recover(srv->store);
    long queued_at_start = tvsim_serve_store_queued(srv->store);
    /* A store that cannot answer (an error code) counts as none queued. */
    atomic_store(&srv->batch_queued, queued_at_start > 0 ? queued_at_start : 0);
    tvsim__raise_fd_limit();

    /* Block the stop signals before any thread exists, so only sigwait sees them. */
    tvsim__sigctx sc = {srv, {{0}}};
    sigemptyset(&sc.set);
    sigaddset(&sc.set, SIGINT);
    sigaddset(&sc.set, SIGTERM);
    sigaddset(&sc.set, SIGUSR1);
    sigset_t old;
    pthread_sigmask(SIG_BLOCK, &sc.set, &old);
    signal(SIGPIPE, SIG_IGN); /* a peer closing mid-write must not kill the server */

    lws_set_log_level(srv->opt.quiet ? LLL_ERR : (LLL_ERR | LLL_WARN), NULL);
    struct lws_protocols *pr = srv->protocols;
    pr[0].name = "http";
    pr[0].callback = tvsim__serve_http_callback;
    pr[0].per_session_data_size = tvsim__serve_http_pss_size();
    pr[1].name = TVSIM__SERVE_PROTOCOL;
    pr[1].callback = tvsim__serve_ws_callback;
    pr[1].per_session_data_size = sizeof(tvsim__serve_conn *);
    pr[1].rx_buffer_size = 65536;
    struct lws_context_creation_info info;
    memset(&info, 0, sizeof info);
    info.port = srv->opt.port; /* 0: the kernel picks a free port, read back below */
    info.iface = srv->opt.host;
    info.protocols = srv->protocols;
    info.user = srv;
    /* A port that cannot be bound is a startup error, not a silent deaf server. */
    info.options = LWS_SERVER_OPTION_FAIL_UPON_UNABLE_TO_BIND;
    if (!strchr(srv->opt.host, ':')) info.options |= LWS_SERVER_OPTION_DISABLE_IPV6;
    info.timeout_secs = 30;
    /* Room for requests past the 414/431 limits (serve_rest.c), so they get an answer. */
    info.max_http_header_data = 49152;
    info.keepalive_timeout = 30;
    info.pt_serv_buf_size = 65536;
    int tls = srv->opt.tls_cert[0] != '\0';
    if (tls) {
        /* One port, TLS only (lws with Debian's OpenSSL): https://, wss://. */
        info.options |= LWS_SERVER_OPTION_DO_SSL_GLOBAL_INIT;
        info.ssl_cert_filepath = srv->opt.tls_cert;
        info.ssl_private_key_filepath = srv->opt.tls_key;
        /* HTTP/1.1 only: the status lines (reason phrases) and the WebSocket upgrade
         * are HTTP/1.1's; Debian's lws would otherwise offer h2 by ALPN. */
        info.alpn = "http/1.1";
    }
    srv->ctx = lws_create_context(&info);
    if (!srv->ctx) {
        fprintf(stderr, "tvsim serve: cannot listen on %s:%d%s\n", srv->opt.host, srv->opt.port,
                tls ? " (or the TLS certificate and key do not load or do not match)" : "");
        pthread_sigmask(SIG_SETMASK, &old, NULL);
        goto out;
    }
    srv->vhost = lws_get_vhost_by_name(srv->ctx, "default");
    srv->port = srv->vhost ? lws_get_vhost_listen_port(srv->vhost) : srv->opt.port;
    if (tvsim__serve_pool_start(srv, srv->opt.workers, &srv->pool)) {
        fprintf(stderr, "tvsim serve: cannot start %d workers\n", srv->opt.workers);
        lws_context_destroy(srv->ctx);
        srv->ctx = NULL;
        pthread_sigmask(SIG_SETMASK, &old, NULL);
        goto out;
    }
    if (tvsim__serve_agent_start(srv)) {
        fprintf(stderr, "tvsim serve: cannot start the store agent\n");
        tvsim__serve_pool_stop(srv->pool);
        tvsim__serve_pool_free(srv->pool);
        srv->pool = NULL;
        lws_context_destroy(srv->ctx);
        srv->ctx = NULL;
        pthread_sigmask(SIG_SETMASK, &old, NULL);
        goto out;
    }
    pthread_t sig_thread;
    int have_sig_thread = pthread_create(&sig_thread, NULL, tvsim__signal_thread, &sc) == 0;
    lws_sul_schedule(srv->ctx, 0, &srv->sul_housekeep, tvsim__housekeep, TVSIM__HOUSEKEEP_US);

    const char *shown = strcmp(srv->opt.host, "0.0.0.0") ? srv->opt.host : "localhost";
    char shown_store[512];
    tvsim_serve_store_describe(srv->store, shown_store, sizeof shown_store);
    if (!srv->opt.public_url[0])
        snprintf(srv->opt.public_url, sizeof srv->opt.public_url, "%s://%s:%d/ws",
                 tls ? "wss" : "ws", shown, srv->port);
    const char *http = tls ? "https" : "http", *ws = tls ? "wss" : "ws";
    printf("tvsim serve: dashboard at %s://%s:%d/\n", http, shown, srv->port);
    printf("tvsim serve: WebSocket %s://%s:%d/ws (protocol %s), REST %s://%s:%d/api/v1, "
           "%d workers, store %s",
           ws, shown, srv->port, TVSIM__SERVE_PROTOCOL, http, shown, srv->port, srv->opt.workers,
           shown_store);
    if (srv->opt.node_id[0]) printf(", node %s", srv->opt.node_id);
    if (requeued > 0) printf(", %ld unfinished batch runs resumed", requeued);
    printf("\n");
    fflush(stdout);

    while (!atomic_load(&srv->stop))
        lws_service(srv->ctx, 250);

    /* Shutdown: stop accepting, finish in-flight runs, close sockets with 1001. */
    if (!srv->opt.quiet) fprintf(stderr, "tvsim serve: shutting down\n");
    srv->stopping = 1;
    tvsim__serve_pool_stop(srv->pool);
    tvsim__serve_agent_stop(srv);
    tvsim__serve_report_stop(srv); /* cancels a generation under way at its next slice */
    tvsim__serve_ws_drain_mailbox(srv);
    tvsim__serve_ws_close_all(srv, LWS_CLOSE_STATUS_GOINGAWAY, "server shutting down");
    int64_t deadline = tvsim__serve_mono_ns() + 2000000000;
    while (srv->nconns > 0 && tvsim__serve_mono_ns() < deadline)
        lws_service(srv->ctx, 50);
    lws_sul_cancel(&srv->sul_housekeep);
    lws_sul_cancel(&srv->sul_mail);
    tvsim__serve_ws_free_all(srv);
    tvsim__serve_pool_free(srv->pool);
    srv->pool = NULL;
    tvsim__serve_ws_drain_mailbox(srv);
    /* The signal thread may call lws_cancel_service(): it must be gone first. */
    if (have_sig_thread) {
        pthread_kill(sig_thread, SIGUSR1);
        pthread_join(sig_thread, NULL);
    }
    lws_context_destroy(srv->ctx);
    srv->ctx = NULL;
    /* Anything the closing HTTP connections left behind. */
    pthread_mutex_lock(&srv->mail_mu);
    for (tvsim__serve_job *j = srv->done_jobs, *n; j; j = n) {
        n = j->next;
        free(j->scenario_json);
        free(j->options_json);
        free(j->body);
        free(j);
    }
    srv->done_jobs = NULL;
    pthread_mutex_unlock(&srv->mail_mu);
    /* The stop signals stay blocked: a late second SIGTERM must not kill a clean exit. */
    if (!srv->opt.quiet) fprintf(stderr, "tvsim serve: stopped\n");
    status = 0;
out:
    tvsim__serve_auth_stop(srv);
    if (srv->store) tvsim_serve_store_close(srv->store);
    free(srv->buckets);
    free(srv->dirty);
    pthread_mutex_destroy(&srv->mail_mu);
    free(srv);
    return status;
}
