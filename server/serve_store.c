/* The job store: picks a backend from the store URI and dispatches to it (see
 * serve_store.h for the contract, serve_store_impl.h for the backends). */
#include "serve_store_impl.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

double tvsim__store_wall_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_REALTIME, &ts);
    return (double)ts.tv_sec + ts.tv_nsec * 1e-9;
}

/* The URI without its password, for logs and /api/v1/health. */
static void tvsim__hide_password(const char *uri, char *out, size_t cap)
{
    snprintf(out, cap, "%s", uri);
    char *scheme = strstr(out, "://");
    if (!scheme) return;
    char *auth = scheme + 3;
    char *at = strchr(auth, '@');
    char *slash = strchr(auth, '/');
    if (!at || (slash && slash < at)) return;
    char *colon = memchr(auth, ':', (size_t)(at - auth));
    if (!colon) return;
    char rest[512];
    snprintf(rest, sizeof rest, "%s", at);
    snprintf(colon, cap - (size_t)(colon - out), ":***%s", rest);
}

void tvsim__store_base_init(tvsim_serve_store *st, const tvsim__store_ops *ops,
                            const tvsim_serve_store_config *cfg)
{
    st->ops = ops;
    st->lease_s = cfg->lease_s > 0 ? cfg->lease_s : 30.0;
    st->connections = cfg->connections > 0 ? cfg->connections : 4;
    if (cfg->worker_id && cfg->worker_id[0]) {
        snprintf(st->worker_id, sizeof st->worker_id, "%s", cfg->worker_id);
    } else {
        char host[64] = "localhost";
        gethostname(host, sizeof host - 1);
        snprintf(st->worker_id, sizeof st->worker_id, "%.64s:%ld", host, (long)getpid());
    }
    snprintf(st->kind, sizeof st->kind, "%s", cfg->kind ? cfg->kind : "serve");
    pthread_mutex_init(&st->held_mu, NULL);
}

char *tvsim__store_held_json(const long long *held, int n)
{
    size_t cap = 3 + (size_t)n * 21;
    char *out = malloc(cap);
    if (!out) return NULL;
    size_t len = 0;
    out[len++] = '[';
    for (int i = 0; i < n; i++)
        len += (size_t)snprintf(out + len, cap - len, "%s%lld", i ? "," : "", held[i]);
    out[len++] = ']';
    out[len] = '\0';
    return out;
}

static void tvsim__held_add(tvsim_serve_store *st, const tvsim_serve_claim *c, int n)
{
    pthread_mutex_lock(&st->held_mu);
    if (st->nheld + n > st->held_cap) {
        int cap = st->held_cap ? st->held_cap : 64;
        while (cap < st->nheld + n)
            cap *= 2;
        long long *h = realloc(st->held, (size_t)cap * sizeof *h);
        if (h) {
            st->held = h;
            st->held_cap = cap;
        }
    }
    /* Out of memory: the run is not held, so its lease expires and it runs again. */
    for (int i = 0; i < n && st->nheld < st->held_cap; i++)
        st->held[st->nheld++] = c[i].run_id;
    pthread_mutex_unlock(&st->held_mu);
}

static void tvsim__held_remove(tvsim_serve_store *st, long long run_id)
{
    pthread_mutex_lock(&st->held_mu);
    for (int i = 0; i < st->nheld; i++)
        if (st->held[i] == run_id) {
            st->held[i] = st->held[--st->nheld];
            break;
        }
    pthread_mutex_unlock(&st->held_mu);
}

void tvsim__store_state(tvsim_serve_batch_status *s, int cancelled)
{
    if (cancelled)
        snprintf(s->state, sizeof s->state, "%s", s->running ? "cancelling" : "cancelled");
    else if (s->done + s->failed == s->total)
        snprintf(s->state, sizeof s->state, "done");
    else if (s->running + s->done + s->failed > 0)
        snprintf(s->state, sizeof s->state, "running");
    else
        snprintf(s->state, sizeof s->state, "queued");
}

int tvsim_serve_store_backend_available(const char *backend)
{
    if (!strcmp(backend, "sqlite")) return 1;
    if (!strcmp(backend, "postgresql")) return tvsim__store_pg_available();
    return 0;
}

int tvsim_serve_store_open_config(const tvsim_serve_store_config *cfg, tvsim_serve_store **out,
                                  char *err, size_t err_cap)
{
    *out = NULL;
    const char *uri = cfg->uri ? cfg->uri : "";
    int rc;
    char shown[512];
    if (!uri[0]) {
        char path[4200];
        snprintf(path, sizeof path, "%s/tvsim.db", cfg->data_dir ? cfg->data_dir : ".");
        rc = tvsim__store_sqlite_open(path, cfg, out, err, err_cap);
        snprintf(shown, sizeof shown, "sqlite:%.500s", path);
    } else if (!strncmp(uri, "sqlite:", 7)) {
        if (!uri[7]) {
            snprintf(err, err_cap, "store URI \"%s\": sqlite: needs a file path", uri);
            return -1;
        }
        rc = tvsim__store_sqlite_open(uri + 7, cfg, out, err, err_cap);
        tvsim__hide_password(uri, shown, sizeof shown);
    } else if (!strncmp(uri, "postgresql://", 13) || !strncmp(uri, "postgres://", 11)) {
        if (!tvsim__store_pg_available()) {
            snprintf(err, err_cap,
                     "store URI \"%.200s\": this build has no PostgreSQL support (libpq was not "
                     "found when it was configured)",
                     uri);
            return -1;
        }
        rc = tvsim__store_pg_open(uri, cfg, out, err, err_cap);
        tvsim__hide_password(uri, shown, sizeof shown);
    } else {
        snprintf(err, err_cap,
                 "store URI \"%.200s\": must be sqlite:PATH or postgresql://user@host:port/db",
                 uri);
        return -1;
    }
    if (rc == 0 && *out) snprintf((*out)->shown_uri, sizeof(*out)->shown_uri, "%s", shown);
    return rc;
}

int tvsim_serve_store_open(const char *dir, tvsim_serve_store **out, char *err, size_t err_cap)
{
    tvsim_serve_store_config cfg = {0};
    cfg.data_dir = dir;
    return tvsim_serve_store_open_config(&cfg, out, err, err_cap);
}

void tvsim_serve_store_close(tvsim_serve_store *st)
{
    if (!st) return;
    free(st->held);
    st->held = NULL;
    pthread_mutex_destroy(&st->held_mu);
    st->ops->close(st);
}

const char *tvsim_serve_store_backend(const tvsim_serve_store *st)
{
    return st->ops->backend;
}

const char *tvsim_serve_store_worker_id(const tvsim_serve_store *st)
{
    return st->worker_id;
}

void tvsim_serve_store_describe(const tvsim_serve_store *st, char *out, size_t cap)
{
    snprintf(out, cap, "%s", st->shown_uri);
}

long tvsim_serve_store_recover(tvsim_serve_store *st)
{
    if (st->broken[0]) return TVSIM_SERVE_STORE_EUNAVAIL;
    return st->ops->recover(st);
}

int tvsim_serve_store_batch_create(tvsim_serve_store *st, const char *id, const char *options,
                                   const char *owner, size_t n, char *const *scenarios,
                                   char *const *params)
{
    if (st->broken[0]) return TVSIM_SERVE_STORE_EUNAVAIL;
    return st->ops->batch_create(st, id, options, owner && owner[0] ? owner : NULL, n, scenarios,
                                 params);
}

int tvsim_serve_store_claim_many(tvsim_serve_store *st, tvsim_serve_claim *out, int max)
{
    if (st->broken[0]) return TVSIM_SERVE_STORE_EUNAVAIL;
    int n = st->ops->claim_many(st, out, max);
    if (n > 0) tvsim__held_add(st, out, n);
    return n;
}

int tvsim_serve_store_claim(tvsim_serve_store *st, tvsim_serve_claim *out)
{
    memset(out, 0, sizeof *out);
    return tvsim_serve_store_claim_many(st, out, 1);
}

void tvsim_serve_claim_free(tvsim_serve_claim *c)
{
    free(c->scenario);
    free(c->options);
    c->scenario = c->options = NULL;
}

int tvsim_serve_store_run_check(tvsim_serve_store *st, const tvsim_serve_claim *c)
{
    if (st->broken[0]) return TVSIM_SERVE_STORE_EUNAVAIL;
    int rc = st->ops->run_check(st, c);
    if (rc == 0) tvsim__held_remove(st, c->run_id);
    return rc;
}

int tvsim_serve_store_finish_many(tvsim_serve_store *st, const tvsim_serve_outcome *o, int n)
{
    if (st->broken[0]) return TVSIM_SERVE_STORE_EUNAVAIL;
    int rc = n > 0 ? st->ops->finish_many(st, o, n) : 0;
    /* Not stored: still held (the caller retries, and the lease is kept meanwhile). */
    for (int i = 0; rc == 0 && i < n; i++)
        tvsim__held_remove(st, o[i].run_id);
    return rc;
}

int tvsim_serve_store_finish(tvsim_serve_store *st, long long run_id, int ok, const char *result,
                             const char *error)
{
    tvsim_serve_outcome o = {run_id, ok, result, error, 0};
    return tvsim_serve_store_finish_many(st, &o, 1);
}

int tvsim_serve_store_unclaim(tvsim_serve_store *st, long long run_id)
{
    /* Let go even when the store is away: the lease then expires and it runs again. */
    tvsim__held_remove(st, run_id);
    return st->ops->unclaim(st, run_id);
}

void tvsim_serve_store_release(tvsim_serve_store *st, long long run_id)
{
    tvsim__held_remove(st, run_id);
}

int tvsim_serve_store_status(tvsim_serve_store *st, const char *id, tvsim_serve_batch_status *out)
{
    memset(out, 0, sizeof *out);
    if (st->broken[0]) return TVSIM_SERVE_STORE_EUNAVAIL;
    return st->ops->status(st, id, out);
}

int tvsim_serve_store_results(tvsim_serve_store *st, const char *id, int only_failed,
                              tvsim_serve_store_row_fn fn, void *ctx)
{
    if (st->broken[0]) return TVSIM_SERVE_STORE_EUNAVAIL;
    return st->ops->results(st, id, only_failed, fn, ctx);
}

int tvsim_serve_store_cancel(tvsim_serve_store *st, const char *id)
{
    if (st->broken[0]) return TVSIM_SERVE_STORE_EUNAVAIL;
    return st->ops->cancel(st, id);
}

long tvsim_serve_store_queued(tvsim_serve_store *st)
{
    if (st->broken[0]) return TVSIM_SERVE_STORE_EUNAVAIL;
    return st->ops->queued(st);
}

long tvsim_serve_store_heartbeat(tvsim_serve_store *st, const tvsim_serve_beat *b)
{
    if (st->broken[0]) return TVSIM_SERVE_STORE_EUNAVAIL;
    tvsim_serve_beat beat = *b;
    pthread_mutex_lock(&st->held_mu);
    long long *copy = st->nheld ? malloc((size_t)st->nheld * sizeof *copy) : NULL;
    if (copy) memcpy(copy, st->held, (size_t)st->nheld * sizeof *copy);
    beat.held = copy;
    beat.nheld = copy ? st->nheld : 0;
    pthread_mutex_unlock(&st->held_mu);
    long rc = st->ops->heartbeat(st, &beat);
    free(copy);
    return rc;
}

int tvsim_serve_store_goodbye(tvsim_serve_store *st)
{
    if (st->broken[0]) return TVSIM_SERVE_STORE_EUNAVAIL;
    return st->ops->goodbye(st);
}

int tvsim_serve_store_workers(tvsim_serve_store *st, double max_age_s, tvsim_serve_worker_fn fn,
                              void *ctx)
{
    if (st->broken[0]) return TVSIM_SERVE_STORE_EUNAVAIL;
    return st->ops->workers(st, max_age_s, fn, ctx);
}

int tvsim_serve_store_wait(tvsim_serve_store *st, int timeout_ms)
{
    if (st->broken[0]) {
        /* Nothing will come: wait out the time instead of spinning the caller. */
        if (timeout_ms > 0) {
            struct timespec ts = {timeout_ms / 1000, (long)(timeout_ms % 1000) * 1000000L};
            nanosleep(&ts, NULL);
        }
        return 0;
    }
    return st->ops->wait(st, timeout_ms);
}

const char *tvsim_serve_store_broken(const tvsim_serve_store *st)
{
    return st->broken[0] ? st->broken : NULL;
}

int tvsim_serve_store_ping(tvsim_serve_store *st)
{
    if (st->broken[0]) return TVSIM_SERVE_STORE_EUNAVAIL;
    return st->ops->ping(st);
}

int tvsim_serve_store_cpu_by(tvsim_serve_store *st, const char *owner, double since_s,
                             double *cpu_s)
{
    *cpu_s = 0;
    if (st->broken[0]) return TVSIM_SERVE_STORE_EUNAVAIL;
    return st->ops->cpu_by(st, owner ? owner : "", since_s, cpu_s);
}

long tvsim_serve_store_queued_by(tvsim_serve_store *st, const char *owner)
{
    if (st->broken[0]) return TVSIM_SERVE_STORE_EUNAVAIL;
    return st->ops->queued_by(st, owner ? owner : "");
}

int tvsim_serve_store_key_add(tvsim_serve_store *st, const char *name, const char *role,
                              const char *hash_hex)
{
    if (st->broken[0]) return TVSIM_SERVE_STORE_EUNAVAIL;
    return st->ops->key_add(st, name, role, hash_hex);
}

int tvsim_serve_store_key_revoke(tvsim_serve_store *st, const char *name)
{
    if (st->broken[0]) return TVSIM_SERVE_STORE_EUNAVAIL;
    return st->ops->key_revoke(st, name);
}

int tvsim_serve_store_keys(tvsim_serve_store *st, tvsim_serve_key_fn fn, void *ctx)
{
    if (st->broken[0]) return TVSIM_SERVE_STORE_EUNAVAIL;
    return st->ops->keys(st, fn, ctx);
}

int tvsim_serve_store_key_find(tvsim_serve_store *st, const char *hash_hex, tvsim_serve_key *out,
                               long *active)
{
    tvsim_serve_key scratch;
    long n = 0;
    memset(out ? out : &scratch, 0, sizeof scratch);
    if (active) *active = 0;
    if (st->broken[0]) return TVSIM_SERVE_STORE_EUNAVAIL;
    int rc = st->ops->key_find(st, hash_hex, out ? out : &scratch, &n);
    if (active) *active = n;
    return rc;
}
