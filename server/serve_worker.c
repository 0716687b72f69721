/* The store agent and `tvsim worker`.
 *
 * The agent is one thread per process (serve or worker). It keeps this process's
 * leases alive with a heartbeat (every lease/3, at most 1 s apart), which also puts
 * the runs of dead workers back in the queue; it waits on the store's wake-ups
 * (LISTEN/NOTIFY on PostgreSQL) and kicks the batch workers; and it keeps a cached
 * view of the store (reachable, queue depth, workers seen) so that /api/v1/health and
 * /metrics never wait on the store.
 *
 * `tvsim worker --store URI [--workers N]` is the same pool and agent with no
 * listener: it runs batch runs from a shared store on any machine. SIGTERM: the run
 * in progress on each thread finishes and is stored, claimed runs not yet started go
 * back to the queue, then it exits 0. */
#include "serve_internal.h"

#include <assert.h>
#include <errno.h>
#include <malloc.h>
#include <math.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#define TVSIM__AGENT_WAIT_MS 250  /* longest wait between looks at the stop flag */
#define TVSIM__WORKER_SEEN_S 60.0 /* the worker list shows processes seen this recently */
#define TVSIM__WORKERS_SHOWN 64
#define TVSIM__RATE_WINDOW_S 60.0 /* runs_per_s: over the last minute (or since start) */
#define TVSIM__RATE_SAMPLES  128  /* heartbeats are at most 1 s apart: 60+ fit */

typedef struct tvsim__seen {
    char id[96], host[64], kind[16];
    int threads;
    long long runs_done;
    double runs_per_s, age_s;
} tvsim__seen;

struct tvsim__serve_agent {
    tvsim__serve_server *srv;
    pthread_t thread;
    atomic_int stop;
    char host[64];
    /* Cache (mu). */
    pthread_mutex_t mu;
    int reachable;
    long queued;
    tvsim__seen seen[TVSIM__WORKERS_SHOWN];
    int nseen;
    double last_beat_wall_s;
    /* Agent thread only: (time, runs done) at each heartbeat, the last minute's. */
    int64_t rate_ns[TVSIM__RATE_SAMPLES];
    uint64_t rate_runs[TVSIM__RATE_SAMPLES];
    int rate_head, rate_n;
    int serving; /* tvsim serve (it has WebSockets whose keys to recheck), not tvsim worker */
};

typedef struct tvsim__key_list {
    tvsim__serve_active_key *k;
    size_t n, cap;
    int oom;
} tvsim__key_list;

static void tvsim__collect_active(void *ctx, const tvsim_serve_key *k)
{
    tvsim__key_list *l = ctx;
    if (k->revoked_s > 0 || l->oom) return;
    if (l->n == l->cap) {
        size_t cap = l->cap ? 2 * l->cap : 16;
        tvsim__serve_active_key *nk = realloc(l->k, cap * sizeof *nk);
        if (!nk) {
            l->oom = 1;
            return;
        }
        l->k = nk;
        l->cap = cap;
    }
    snprintf(l->k[l->n].name, sizeof l->k[l->n].name, "%s", k->name);
    l->k[l->n].created_s = k->created_s;
    l->n++;
}

/* Reads the active keys (here, off the service thread) and hands them to the
 * service thread, which closes the WebSockets of keys no longer among them. A store
 * that cannot be read changes nothing: the next look tries again. */
static void tvsim__recheck_keys(tvsim__serve_agent *a)
{
    tvsim__serve_server *srv = a->srv;
    if (!strcmp(srv->opt.auth, "none")) return;
    tvsim__key_list l = {0};
    if (tvsim_serve_store_keys(srv->store, tvsim__collect_active, &l) != 0 || l.oom) {
        free(l.k);
        return;
    }
    pthread_mutex_lock(&srv->mail_mu);
    free(srv->active_keys);
    srv->active_keys = l.k;
    srv->nactive_keys = l.n;
    srv->active_keys_fresh = 1;
    pthread_mutex_unlock(&srv->mail_mu);
    tvsim__serve_notify(srv);
}

static void tvsim__collect_seen(void *ctx, const char *id, const char *host, const char *kind,
                                int threads, long long runs_done, double runs_per_s, double age_s)
{
    tvsim__serve_agent *a = ctx;
    if (a->nseen >= TVSIM__WORKERS_SHOWN) return;
    tvsim__seen *w = &a->seen[a->nseen++];
    snprintf(w->id, sizeof w->id, "%s", id ? id : "");
    snprintf(w->host, sizeof w->host, "%s", host ? host : "");
    snprintf(w->kind, sizeof w->kind, "%s", kind ? kind : "");
    w->threads = threads;
    w->runs_done = runs_done;
    w->runs_per_s = runs_per_s;
    w->age_s = age_s;
}

static void tvsim__beat(tvsim__serve_agent *a)
{
    tvsim__serve_server *srv = a->srv;
    int64_t now = tvsim__serve_mono_ns();
    uint64_t runs = atomic_load(&srv->metrics.batch_runs_done);
    /* Over the last minute, not the last beat: a worker that just finished a batch
     * still shows what it did (docs/rest.md, health). */
    int64_t window_ns = (int64_t)(TVSIM__RATE_WINDOW_S * 1e9);
    while (a->rate_n > 1) {
        int oldest = (a->rate_head - a->rate_n + TVSIM__RATE_SAMPLES) % TVSIM__RATE_SAMPLES;
        int next = (oldest + 1) % TVSIM__RATE_SAMPLES;
        if (now - a->rate_ns[next] < window_ns) break; /* the next still spans the window */
        a->rate_n--;
    }
    double rate = 0;
    if (a->rate_n > 0) {
        int oldest = (a->rate_head - a->rate_n + TVSIM__RATE_SAMPLES) % TVSIM__RATE_SAMPLES;
        if (now > a->rate_ns[oldest])
            rate = (double)(runs - a->rate_runs[oldest]) * 1e9 / (double)(now - a->rate_ns[oldest]);
    }
    if (a->rate_n == TVSIM__RATE_SAMPLES) a->rate_n--; /* full: the oldest goes */
    a->rate_ns[a->rate_head] = now;
    a->rate_runs[a->rate_head] = runs;
    a->rate_head = (a->rate_head + 1) % TVSIM__RATE_SAMPLES;
    a->rate_n++;
    tvsim_serve_beat b = {
        a->host, (long)getpid(), srv->opt.batch_workers, (long long)runs, rate, NULL, 0};
    long requeued = tvsim_serve_store_heartbeat(srv->store, &b);
    long queued = tvsim_serve_store_queued(srv->store);
    if (queued >= 0) atomic_store(&srv->batch_queued, queued);
    pthread_mutex_lock(&a->mu);
    a->reachable = requeued >= 0 && queued >= 0;
    a->queued = queued;
    if (a->reachable) a->last_beat_wall_s = tvsim__serve_wall_s();
    pthread_mutex_unlock(&a->mu);
    /* The list is built outside the lock, then swapped in. */
    tvsim__serve_agent tmp;
    tmp.nseen = 0;
    if (a->reachable && tvsim_serve_store_workers(srv->store, TVSIM__WORKER_SEEN_S,
                                                  tvsim__collect_seen, &tmp) == 0) {
        pthread_mutex_lock(&a->mu);
        memcpy(a->seen, tmp.seen, sizeof(tvsim__seen) * (size_t)tmp.nseen);
        a->nseen = tmp.nseen;
        pthread_mutex_unlock(&a->mu);
    }
    if (srv->pool && (requeued > 0 || queued > 0)) tvsim__serve_pool_batch_kick(srv->pool);
}

/* Resident bytes of this process, from /proc/self/statm; 0 when unreadable. */
static uint64_t tvsim__resident_bytes(void)
{
    FILE *f = fopen("/proc/self/statm", "r");
    unsigned long size = 0, resident = 0;
    int n = f ? fscanf(f, "%lu %lu", &size, &resident) : 0;
    if (f) fclose(f);
    return n == 2 ? (uint64_t)resident * (uint64_t)sysconf(_SC_PAGESIZE) : 0;
}

/* Give freed heap memory back to the system. Live sessions come and go and
 * their rings grow and shrink, on several threads' arenas: glibc keeps the
 * freed pages between live chunks resident (at 2,500 sessions about half the
 * RSS, bench/load/README.md), and only malloc_trim returns them. It walks
 * every arena, so it runs here, never on the service thread. */
static void tvsim__heap_trim(tvsim__serve_server *srv)
{
    tvsim__serve_metrics *m = &srv->metrics;
    uint64_t before = tvsim__resident_bytes();
    int64_t t0 = tvsim__serve_mono_ns();
    malloc_trim(0);
    int64_t t1 = tvsim__serve_mono_ns();
    uint64_t after = tvsim__resident_bytes();
    struct mallinfo2 mi = mallinfo2();
    atomic_fetch_add(&m->heap_trims, 1);
    atomic_fetch_add(&m->heap_trim_ns, (uint64_t)(t1 - t0));
    if (before > after) atomic_fetch_add(&m->heap_released, before - after);
    atomic_store(&m->heap_in_use, (uint64_t)(mi.uordblks + mi.hblkhd));
}

static void *tvsim__agent_main(void *arg)
{
    tvsim__serve_agent *a = arg;
    tvsim__serve_server *srv = a->srv;
    double lease = srv->opt.lease_s > 0 ? srv->opt.lease_s : 30.0;
    int64_t beat_ns = (int64_t)(fmin(1.0, lease / 3.0) * 1e9);
    int64_t next_beat = 0, next_keys = 0;
    int64_t keys_ns = (int64_t)(srv->opt.key_recheck_s * 1e9);
    int64_t trim_ns = (int64_t)(srv->opt.heap_trim_s * 1e9);
    int64_t next_trim = tvsim__serve_mono_ns() + trim_ns;
    while (!atomic_load(&a->stop)) {
        int64_t now = tvsim__serve_mono_ns();
        if (now >= next_beat) {
            tvsim__beat(a);
            next_beat = now + beat_ns;
        }
        if (a->serving && keys_ns > 0 && now >= next_keys) {
            tvsim__recheck_keys(a);
            next_keys = now + keys_ns;
        }
        if (trim_ns > 0 && now >= next_trim) {
            tvsim__heap_trim(srv);
            next_trim = tvsim__serve_mono_ns() + trim_ns;
        }
        int64_t due = a->serving && keys_ns > 0 && next_keys < next_beat ? next_keys : next_beat;
        if (trim_ns > 0 && next_trim < due) due = next_trim;
        int64_t left_ms = (due - tvsim__serve_mono_ns()) / 1000000;
        int wait_ms = left_ms < TVSIM__AGENT_WAIT_MS ? (int)(left_ms > 1 ? left_ms : 1)
                                                     : TVSIM__AGENT_WAIT_MS;
        int w = tvsim_serve_store_wait(srv->store, wait_ms);
        if (w > 0 && srv->pool && srv->opt.batch_workers != 0)
            tvsim__serve_pool_batch_kick(srv->pool);
    }
    return NULL;
}

int tvsim__serve_agent_start(tvsim__serve_server *srv)
{
    tvsim__serve_agent *a = calloc(1, sizeof *a);
    if (!a) return -1;
    a->srv = srv;
    a->serving = srv->ctx != NULL;
    pthread_mutex_init(&a->mu, NULL);
    if (gethostname(a->host, sizeof a->host - 1) != 0) snprintf(a->host, sizeof a->host, "?");
    a->reachable = 1;
    a->queued = atomic_load(&srv->batch_queued);
    srv->agent = a;
    tvsim__beat(a); /* listed at once, and the cache is filled before the first request */
    if (pthread_create(&a->thread, NULL, tvsim__agent_main, a) != 0) {
        srv->agent = NULL;
        pthread_mutex_destroy(&a->mu);
        free(a);
        return -1;
    }
    return 0;
}

void tvsim__serve_agent_stop(tvsim__serve_server *srv)
{
    tvsim__serve_agent *a = srv->agent;
    if (!a) return;
    atomic_store(&a->stop, 1);
    pthread_join(a->thread, NULL);
    tvsim_serve_store_goodbye(srv->store);
    srv->agent = NULL;
    pthread_mutex_destroy(&a->mu);
    free(a);
}

int tvsim__serve_agent_store_up(tvsim__serve_server *srv)
{
    tvsim__serve_agent *a = srv->agent;
    if (!a) return 1;
    pthread_mutex_lock(&a->mu);
    int up = a->reachable;
    pthread_mutex_unlock(&a->mu);
    return up;
}

void tvsim__serve_agent_health(tvsim__serve_server *srv, tvsim__serve_buf *b)
{
    /* Its one caller, GET /api/v1/health, is answered only by a server whose store
     * is open: serve_main.c opens it before it listens (and exits when it cannot),
     * fuzz_server.c aborts without one. The agent (srv->agent) may be absent. */
    assert(srv && srv->store && b);
    tvsim__serve_agent *a = srv->agent;
    char uri[512];
    tvsim_serve_store_describe(srv->store, uri, sizeof uri);
    tvsim__serve_buf_str(b, ",\"node\":");
    tvsim__serve_buf_json_str(b, srv->opt.node_id);
    tvsim__serve_buf_str(b, ",\"store\":{\"backend\":");
    tvsim__serve_buf_json_str(b, tvsim_serve_store_backend(srv->store));
    tvsim__serve_buf_str(b, ",\"uri\":");
    tvsim__serve_buf_json_str(b, uri);
    if (!a) {
        tvsim__serve_buf_str(b, "}");
        return;
    }
    pthread_mutex_lock(&a->mu);
    tvsim__serve_buf_printf(b, ",\"reachable\":%s,\"queue_depth\":%ld,\"schema_version\":%d",
                            a->reachable ? "true" : "false", a->queued,
                            TVSIM_SERVE_STORE_SCHEMA_VERSION);
    /* The integrity check's verdict: "ok", or why the store is not used. */
    const char *broken = tvsim_serve_store_broken(srv->store);
    tvsim__serve_buf_str(b, ",\"integrity\":");
    tvsim__serve_buf_json_str(b, broken ? broken : "ok");
    tvsim__serve_buf_str(b, "}");
    tvsim__serve_buf_str(b, ",\"worker_processes\":[");
    for (int i = 0; i < a->nseen; i++) {
        const tvsim__seen *w = &a->seen[i];
        tvsim__serve_buf_str(b, i ? ",{\"id\":" : "{\"id\":");
        tvsim__serve_buf_json_str(b, w->id);
        tvsim__serve_buf_str(b, ",\"host\":");
        tvsim__serve_buf_json_str(b, w->host);
        tvsim__serve_buf_str(b, ",\"kind\":");
        tvsim__serve_buf_json_str(b, w->kind);
        tvsim__serve_buf_printf(b, ",\"threads\":%d,\"runs_done\":%lld,\"runs_per_s\":", w->threads,
                                w->runs_done);
        tvsim__serve_buf_double(b, w->runs_per_s);
        tvsim__serve_buf_str(b, ",\"last_heartbeat_s\":");
        tvsim__serve_buf_double(b, w->age_s);
        tvsim__serve_buf_str(b, "}");
    }
    tvsim__serve_buf_str(b, "]");
    pthread_mutex_unlock(&a->mu);
}

/* Prometheus label values: backslash, quote and newline escaped. */
static void tvsim__label(tvsim__serve_buf *b, const char *s)
{
    for (; *s; s++) {
        if (*s == '\\' || *s == '"')
            tvsim__serve_buf_add(b, "\\", 1);
        else if (*s == '\n') {
            tvsim__serve_buf_str(b, "\\n");
            continue;
        }
        tvsim__serve_buf_add(b, s, 1);
    }
}

void tvsim__serve_agent_metrics(tvsim__serve_server *srv, tvsim__serve_buf *b)
{
    tvsim__serve_agent *a = srv->agent;
    if (!a) return;
    pthread_mutex_lock(&a->mu);
    tvsim__serve_buf_printf(
        b,
        "# HELP tvsim_store_up 1 when the job store answered the last "
        "heartbeat.\n# TYPE tvsim_store_up gauge\ntvsim_store_up{backend=\"%s\"} "
        "%d\n",
        tvsim_serve_store_backend(srv->store), a->reachable);
    tvsim__serve_buf_printf(b,
                            "# HELP tvsim_store_queue_runs Runs waiting in the job store, all "
                            "nodes.\n# TYPE tvsim_store_queue_runs gauge\ntvsim_store_queue_runs "
                            "%ld\n",
                            a->queued > 0 ? a->queued : 0);
    tvsim__serve_buf_printf(b,
                            "# HELP tvsim_batch_store_seconds_total Wall time this process spent "
                            "in job store claims, checks and commits.\n# TYPE "
                            "tvsim_batch_store_seconds_total counter\n"
                            "tvsim_batch_store_seconds_total %.6f\n",
                            (double)atomic_load(&srv->metrics.batch_store_ns) * 1e-9);
    tvsim__serve_buf_printf(b,
                            "# HELP tvsim_worker_processes Processes that sent a heartbeat "
                            "in the last minute.\n# TYPE tvsim_worker_processes gauge\n"
                            "tvsim_worker_processes %d\n",
                            a->nseen);
    tvsim__serve_buf_str(
        b, "# HELP tvsim_worker_runs_per_second Batch runs stored per second over the "
           "last minute, per process.\n# TYPE tvsim_worker_runs_per_second gauge\n");
    for (int i = 0; i < a->nseen; i++) {
        tvsim__serve_buf_str(b, "tvsim_worker_runs_per_second{id=\"");
        tvsim__label(b, a->seen[i].id);
        tvsim__serve_buf_str(b, "\",host=\"");
        tvsim__label(b, a->seen[i].host);
        tvsim__serve_buf_str(b, "\"} ");
        tvsim__serve_buf_double(b, a->seen[i].runs_per_s);
        tvsim__serve_buf_str(b, "\n");
    }
    tvsim__serve_buf_str(b, "# HELP tvsim_worker_heartbeat_age_seconds Seconds since a "
                            "process's last heartbeat.\n# TYPE tvsim_worker_heartbeat_age_seconds "
                            "gauge\n");
    for (int i = 0; i < a->nseen; i++) {
        tvsim__serve_buf_str(b, "tvsim_worker_heartbeat_age_seconds{id=\"");
        tvsim__label(b, a->seen[i].id);
        tvsim__serve_buf_str(b, "\",host=\"");
        tvsim__label(b, a->seen[i].host);
        tvsim__serve_buf_str(b, "\"} ");
        tvsim__serve_buf_double(b, a->seen[i].age_s);
        tvsim__serve_buf_str(b, "\n");
    }
    pthread_mutex_unlock(&a->mu);
}

/* ------------------------------------------------------------ tvsim worker */

static void tvsim__worker_usage(FILE *f)
{
    fprintf(f, "usage: tvsim worker --store URI [--workers N] [--lease S] [--id ID] [--quiet]\n\n"
               "Runs batch runs from a shared job store (docs/deploy.md).\n"
               "  --store URI    postgresql://user@host:port/db or sqlite:PATH "
               "(environment TVSIM_STORE)\n"
               "  --workers N    worker threads (default: the number of cores; TVSIM_WORKERS)\n"
               "  --lease S      seconds a claimed run is held without a heartbeat (default "
               "30; TVSIM_LEASE)\n"
               "  --id ID        this worker's id in the store (default HOST:PID)\n"
               "  --quiet        log errors only\n"
               "  --help         this help\n"
               "Options take their value as --opt value or --opt=value.\n"
               "SIGTERM finishes the runs in progress, puts the others back, and exits 0.\n\n"
               "examples:\n"
               "  tvsim worker --store postgresql://tvsim@db:5432/tvsim --workers 8\n"
               "  TVSIM_STORE=sqlite:/srv/tvsim/jobs.db tvsim worker --lease=60 --quiet\n");
}

static int tvsim__worker_number(const char *name, const char *v, double lo, double hi, double *out)
{
    char *end = NULL;
    errno = 0;
    double x = strtod(v, &end);
    if (!*v || *end || errno || !isfinite(x) || x < lo || x > hi) {
        fprintf(stderr, "tvsim worker: %s must be a number in [%g, %g], got \"%s\"\n", name, lo, hi,
                v);
        return -1;
    }
    *out = x;
    return 0;
}

int tvsim_worker_main(int argc, char **argv)
{
    char store[1024] = "", id[96] = "";
    long ncpu = sysconf(_SC_NPROCESSORS_ONLN);
    double workers = ncpu > 0 ? (double)ncpu : 1, lease = 30;
    int quiet = 0;
    const char *e;
    if ((e = getenv("TVSIM_STORE")) != NULL) snprintf(store, sizeof store, "%s", e);
    if ((e = getenv("TVSIM_WORKERS")) != NULL &&
        tvsim__worker_number("TVSIM_WORKERS", e, 1, 256, &workers))
        return 2;
    if ((e = getenv("TVSIM_LEASE")) != NULL &&
        tvsim__worker_number("TVSIM_LEASE", e, 1, 86400, &lease))
        return 2;
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        if (!strcmp(a, "--help") || !strcmp(a, "-h")) {
            tvsim__worker_usage(stdout);
            return 0;
        }
        if (!strcmp(a, "--quiet")) {
            quiet = 1;
            continue;
        }
        /* --opt=value or --opt value */
        char opt[32];
        const char *eq = strchr(a, '=');
        snprintf(opt, sizeof opt, "%.*s", eq ? (int)(eq - a) : (int)strlen(a), a);
        if (!strncmp(a, "--", 2) && strcmp(opt, "--store") && strcmp(opt, "--id") &&
            strcmp(opt, "--workers") && strcmp(opt, "--lease")) {
            fprintf(stderr, "tvsim worker: unknown option \"%s\" (see --help)\n", opt);
            return 2;
        }
        if (strncmp(a, "--", 2) || (!eq && i + 1 >= argc)) {
            fprintf(stderr, "tvsim worker: %s \"%s\" (see --help)\n",
                    strncmp(a, "--", 2) ? "unexpected argument" : "a value is missing after", a);
            return 2;
        }
        const char *v = eq ? eq + 1 : argv[++i];
        a = opt;
        if (!strcmp(a, "--store")) {
            snprintf(store, sizeof store, "%s", v);
        } else if (!strcmp(a, "--id")) {
            snprintf(id, sizeof id, "%s", v);
        } else if (!strcmp(a, "--workers")) {
            if (tvsim__worker_number("--workers", v, 1, 256, &workers) || workers != floor(workers))
                return 2;
        } else if (!strcmp(a, "--lease")) {
            if (tvsim__worker_number("--lease", v, 1, 86400, &lease)) return 2;
        } else {
            fprintf(stderr, "tvsim worker: unknown option \"%s\" (see --help)\n", a);
            return 2;
        }
    }
    if (!store[0]) {
        fprintf(stderr, "tvsim worker: --store URI is required (or TVSIM_STORE), e.g. "
                        "postgresql://tvsim@db:5432/tvsim\n");
        return 2;
    }
    tvsim__serve_server *srv = calloc(1, sizeof *srv);
    if (!srv) return 1;
    srv->opt.workers = (int)workers;
    srv->opt.batch_workers = (int)workers;
    srv->opt.lease_s = lease;
    srv->opt.max_pending_runs = 1;
    tvsim__serve_budget_defaults(&srv->opt);
    srv->opt.quiet = quiet;
    snprintf(srv->opt.store, sizeof srv->opt.store, "%s", store);
    pthread_mutex_init(&srv->mail_mu, NULL);
    pthread_mutex_init(&srv->usage_mu, NULL); /* CPU charged per key (serve_auth.c) */
    int status = 1;
    char err[600];
    tvsim_serve_store_config cfg = {store,    NULL,  id[0] ? id : NULL,
                                    "worker", lease, (int)workers + 2};
    if (tvsim_serve_store_open_config(&cfg, &srv->store, err, sizeof err)) {
        fprintf(stderr, "tvsim worker: %s\n", err);
        goto out;
    }
    sigset_t set, old;
    sigemptyset(&set);
    sigaddset(&set, SIGINT);
    sigaddset(&set, SIGTERM);
    pthread_sigmask(SIG_BLOCK, &set, &old);
    signal(SIGPIPE, SIG_IGN);
    if (tvsim__serve_pool_start(srv, srv->opt.workers, &srv->pool) ||
        tvsim__serve_agent_start(srv)) {
        fprintf(stderr, "tvsim worker: cannot start %d workers\n", srv->opt.workers);
        if (srv->pool) {
            tvsim__serve_pool_stop(srv->pool);
            tvsim__serve_pool_free(srv->pool);
            srv->pool = NULL;
        }
        goto out;
    }
    char shown[512];
    tvsim_serve_store_describe(srv->store, shown, sizeof shown);
    printf("tvsim worker: %d workers on %s, id %s\n", srv->opt.workers, shown,
           tvsim_serve_store_worker_id(srv->store));
    fflush(stdout);
    int sig = 0;
    while (sigwait(&set, &sig) != 0) {
    }
    if (!quiet) fprintf(stderr, "tvsim worker: signal %d, finishing the runs in progress\n", sig);
    tvsim__serve_pool_stop(srv->pool); /* in-flight runs stored, unstarted claims put back */
    tvsim__serve_agent_stop(srv);
    tvsim__serve_pool_free(srv->pool);
    srv->pool = NULL;
    uint64_t runs = atomic_load(&srv->metrics.batch_runs_done);
    double store_ms = (double)atomic_load(&srv->metrics.batch_store_ns) * 1e-6;
    /* The benchmark (bench/load/store.py) reads this line. */
    fprintf(stderr, "tvsim worker: stopped after %llu batch runs, %.3f ms of store calls per run\n",
            (unsigned long long)runs, runs ? store_ms / (double)runs : 0.0);
    status = 0;
out:
    tvsim_serve_store_close(srv->store);
    pthread_mutex_destroy(&srv->mail_mu);
    pthread_mutex_destroy(&srv->usage_mu);
    free(srv->usage);
    free(srv);
    return status;
}
