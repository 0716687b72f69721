/* The batch job store on a shared PostgreSQL (see serve_store.h for the contract).
 *
 * Several processes on several hosts share one queue: claims take the oldest queued
 * runs with FOR UPDATE SKIP LOCKED (claimers never wait on each other) and lease them
 * to this process; heartbeats extend the leases and put expired ones back. New work
 * is announced with NOTIFY tvsim_runs, which wait() LISTENs for.
 *
 * A few connections, each used by one thread at a time. When the server goes away
 * (restart, network), an operation fails with TVSIM_SERVE_STORE_EUNAVAIL; the next
 * one reconnects, at most once a second per connection, so REST answers 503 at once
 * instead of hanging. An operation that finds its connection broken is retried once
 * on a new one: each is a single transaction and safe to repeat (finish only writes
 * runs still 'running', a repeated batch insert fails on its primary key). */
#include "serve_store_impl.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#ifndef TVSIM_HAVE_LIBPQ

int tvsim__store_pg_available(void)
{
    return 0;
}

int tvsim__store_pg_open(const char *uri, const tvsim_serve_store_config *cfg,
                         tvsim_serve_store **out, char *err, size_t err_cap)
{
    (void)cfg;
    *out = NULL;
    snprintf(err, err_cap, "store URI \"%.200s\": built without PostgreSQL (libpq)", uri);
    return -1;
}

#else

#include <libpq-fe.h>
#include <pthread.h>
#include <sys/select.h>
#include <time.h>

#define TVSIM__PG_RETRY_S  1.0 /* a failed connection is retried after this long */
#define TVSIM__PG_NOW      "extract(epoch from clock_timestamp())::float8"
#define TVSIM__PG_LOCK_KEY "7306813"

typedef struct tvsim__pg_slot {
    PGconn *c;
    int busy;
    double failed_s; /* wall time of the last failed connect, 0 when none */
} tvsim__pg_slot;

typedef struct tvsim__pg_store {
    tvsim_serve_store base;
    char uri[1024];
    pthread_mutex_t mu;
    pthread_cond_t cv;
    tvsim__pg_slot *slots;
    int nslots;
    /* The LISTEN connection (only the heartbeat thread waits). */
    pthread_mutex_t listen_mu;
    PGconn *listen;
    double listen_failed_s;
} tvsim__pg_store;

#define TVSIM__PG(st) ((tvsim__pg_store *)(st))

int tvsim__store_pg_available(void)
{
    return 1;
}

static void tvsim__pg_quiet(void *arg, const char *message)
{
    (void)arg;
    (void)message; /* NOTICEs ("already exists, skipping") are not for the log */
}

static PGconn *tvsim__pg_connect(const char *uri, char *err, size_t err_cap)
{
    /* Defaults first: values in the URI override them (expand_dbname). */
    const char *const keys[] = {"connect_timeout",
                                "application_name",
                                "keepalives_idle",
                                "keepalives_interval",
                                "keepalives_count",
                                "dbname",
                                NULL};
    const char *const vals[] = {"3", "tvsim", "10", "5", "3", uri, NULL};
    PGconn *c = PQconnectdbParams(keys, vals, 1);
    if (!c || PQstatus(c) != CONNECTION_OK) {
        if (err) {
            const char *m = c ? PQerrorMessage(c) : "out of memory";
            snprintf(err, err_cap, "%.*s", (int)strcspn(m, "\n"), m);
        }
        PQfinish(c);
        return NULL;
    }
    PQsetNoticeProcessor(c, tvsim__pg_quiet, NULL);
    return c;
}

/* Takes a free connection slot (waits while all are busy). */
static tvsim__pg_slot *tvsim__pg_acquire(tvsim__pg_store *st)
{
    pthread_mutex_lock(&st->mu);
    for (;;) {
        for (int i = 0; i < st->nslots; i++)
            if (!st->slots[i].busy) {
                st->slots[i].busy = 1;
                pthread_mutex_unlock(&st->mu);
                return &st->slots[i];
            }
        pthread_cond_wait(&st->cv, &st->mu);
    }
}

static void tvsim__pg_release(tvsim__pg_store *st, tvsim__pg_slot *s)
{
    pthread_mutex_lock(&st->mu);
    s->busy = 0;
    pthread_cond_signal(&st->cv);
    pthread_mutex_unlock(&st->mu);
}

typedef int (*tvsim__pg_op)(tvsim__pg_store *st, PGconn *c, void *ctx);

/* Runs op on a connected slot; see the file comment for the retry rule. */
static int tvsim__pg_run(tvsim__pg_store *st, tvsim__pg_op op, void *ctx)
{
    for (int attempt = 0; attempt < 2; attempt++) {
        tvsim__pg_slot *s = tvsim__pg_acquire(st);
        if (!s->c || PQstatus(s->c) != CONNECTION_OK) {
            PQfinish(s->c);
            s->c = NULL;
            double now = tvsim__store_wall_s();
            if (s->failed_s > 0 && now - s->failed_s < TVSIM__PG_RETRY_S) {
                tvsim__pg_release(st, s);
                return TVSIM_SERVE_STORE_EUNAVAIL;
            }
            s->c = tvsim__pg_connect(st->uri, NULL, 0);
            if (!s->c) {
                s->failed_s = now;
                tvsim__pg_release(st, s);
                return TVSIM_SERVE_STORE_EUNAVAIL;
            }
            s->failed_s = 0;
        }
        int rc = op(st, s->c, ctx);
        int broken = PQstatus(s->c) != CONNECTION_OK;
        if (broken) {
            PQfinish(s->c);
            s->c = NULL;
        }
        tvsim__pg_release(st, s);
        if (!broken) return rc;
        if (rc >= 0) return rc;
    }
    return TVSIM_SERVE_STORE_EUNAVAIL;
}

/* PQexecParams with text parameters; NULL (after clearing) unless the status is want. */
static PGresult *tvsim__pg_q(PGconn *c, const char *sql, int n, const char *const *v,
                             ExecStatusType want)
{
    PGresult *r = PQexecParams(c, sql, n, NULL, v, NULL, NULL, 0);
    if (PQresultStatus(r) != want) {
        PQclear(r);
        return NULL;
    }
    return r;
}

static int tvsim__pg_cmd(PGconn *c, const char *sql, int n, const char *const *v)
{
    PGresult *r = tvsim__pg_q(c, sql, n, v, PGRES_COMMAND_OK);
    if (!r) return -1;
    PQclear(r);
    return 0;
}

/* Rows changed by a command, or -1. */
static long tvsim__pg_changes(PGconn *c, const char *sql, int n, const char *const *v)
{
    PGresult *r = tvsim__pg_q(c, sql, n, v, PGRES_COMMAND_OK);
    if (!r) return -1;
    long k = atol(PQcmdTuples(r));
    PQclear(r);
    return k;
}

static void tvsim__pg_rollback(PGconn *c)
{
    PGresult *r = PQexec(c, "ROLLBACK");
    PQclear(r);
}

static char *tvsim__pg_dup(PGresult *r, int row, int col)
{
    return PQgetisnull(r, row, col) ? NULL : strdup(PQgetvalue(r, row, col));
}

static const char *tvsim__pg_val(PGresult *r, int row, int col)
{
    return PQgetisnull(r, row, col) ? NULL : PQgetvalue(r, row, col);
}

/* ------------------------------------------------------------- migrations */

/* The same schema as serve_store_sqlite.c, in PostgreSQL's types. */
static const char *const tvsim__pg_migrations[TVSIM_SERVE_STORE_SCHEMA_VERSION] = {
    "CREATE TABLE IF NOT EXISTS batches ("
    "  id TEXT PRIMARY KEY,"
    "  created_s DOUBLE PRECISION NOT NULL,"
    "  options TEXT NOT NULL,"
    "  total BIGINT NOT NULL,"
    "  cancelled INTEGER NOT NULL DEFAULT 0);"
    "CREATE TABLE IF NOT EXISTS runs ("
    "  run_id BIGSERIAL PRIMARY KEY,"
    "  batch_id TEXT NOT NULL REFERENCES batches(id),"
    "  idx BIGINT NOT NULL,"
    "  state TEXT NOT NULL,"
    "  scenario TEXT NOT NULL,"
    "  params TEXT,"
    "  result TEXT,"
    "  error TEXT,"
    "  UNIQUE (batch_id, idx));"
    "CREATE INDEX IF NOT EXISTS runs_state ON runs(state, run_id);",
    "ALTER TABLE runs ADD COLUMN worker_id TEXT;"
    "ALTER TABLE runs ADD COLUMN lease_until DOUBLE PRECISION;"
    "ALTER TABLE runs ADD COLUMN attempts INTEGER NOT NULL DEFAULT 0;"
    "CREATE INDEX runs_lease ON runs(lease_until) WHERE state='running';"
    "CREATE TABLE workers ("
    "  id TEXT PRIMARY KEY,"
    "  host TEXT NOT NULL,"
    "  kind TEXT NOT NULL,"
    "  pid BIGINT NOT NULL,"
    "  threads INTEGER NOT NULL,"
    "  started_s DOUBLE PRECISION NOT NULL,"
    "  last_seen_s DOUBLE PRECISION NOT NULL,"
    "  runs_done BIGINT NOT NULL,"
    "  runs_per_s DOUBLE PRECISION NOT NULL);",
    "CREATE TABLE api_keys ("
    "  id BIGSERIAL PRIMARY KEY,"
    "  name TEXT NOT NULL,"
    "  role TEXT NOT NULL,"
    "  hash TEXT NOT NULL UNIQUE,"
    "  created_s DOUBLE PRECISION NOT NULL,"
    "  revoked_s DOUBLE PRECISION);"
    "CREATE UNIQUE INDEX api_keys_active ON api_keys(name) WHERE revoked_s IS NULL;"
    "ALTER TABLE batches ADD COLUMN owner TEXT;"
    "CREATE INDEX batches_owner ON batches(owner);",
    /* 4: a batch's progress (GET /batches/ID: counts by state, the failed runs)
     * from the index alone, not by reading every run's scenario and result. */
    "CREATE INDEX runs_batch_state ON runs(batch_id, state, idx);",
    /* 5: each finished run's CPU seconds and when it finished (the per-key CPU quota
     * across processes, docs/security.md). */
    "ALTER TABLE runs ADD COLUMN cpu_s DOUBLE PRECISION;"
    "ALTER TABLE runs ADD COLUMN finished_s DOUBLE PRECISION;"
    "CREATE INDEX runs_finished ON runs(finished_s) WHERE finished_s IS NOT NULL;",
};

static int tvsim__pg_migrate(PGconn *c, char *err, size_t err_cap)
{
    /* The advisory lock makes nodes that start together migrate one after another. */
    PGresult *r = PQexec(c, "BEGIN; SELECT pg_advisory_xact_lock(" TVSIM__PG_LOCK_KEY ");"
                            "CREATE TABLE IF NOT EXISTS tvsim_schema (version INTEGER NOT NULL);"
                            "SELECT coalesce(max(version), 0) FROM tvsim_schema");
    if (PQresultStatus(r) != PGRES_TUPLES_OK) goto fail;
    int version = atoi(PQgetvalue(r, 0, 0));
    PQclear(r);
    r = NULL;
    if (version > TVSIM_SERVE_STORE_SCHEMA_VERSION) {
        snprintf(err, err_cap,
                 "the store's schema is version %d, newer than this build's %d: upgrade tvsim",
                 version, TVSIM_SERVE_STORE_SCHEMA_VERSION);
        tvsim__pg_rollback(c);
        return -1;
    }
    for (int v = version; v < TVSIM_SERVE_STORE_SCHEMA_VERSION; v++) {
        r = PQexec(c, tvsim__pg_migrations[v]);
        if (PQresultStatus(r) != PGRES_COMMAND_OK) goto fail;
        PQclear(r);
        char set[96];
        snprintf(set, sizeof set, "DELETE FROM tvsim_schema; INSERT INTO tvsim_schema VALUES(%d)",
                 v + 1);
        r = PQexec(c, set);
        if (PQresultStatus(r) != PGRES_COMMAND_OK) goto fail;
        PQclear(r);
    }
    r = PQexec(c, "COMMIT");
    if (PQresultStatus(r) != PGRES_COMMAND_OK) goto fail;
    PQclear(r);
    return 0;
fail:
    snprintf(err, err_cap, "cannot migrate the schema: %.*s", (int)strcspn(PQerrorMessage(c), "\n"),
             PQerrorMessage(c));
    PQclear(r);
    tvsim__pg_rollback(c);
    return -1;
}

/* ------------------------------------------------------------- operations */

static void tvsim__pg_close(tvsim_serve_store *base)
{
    tvsim__pg_store *st = TVSIM__PG(base);
    for (int i = 0; i < st->nslots; i++)
        PQfinish(st->slots[i].c);
    free(st->slots);
    PQfinish(st->listen);
    pthread_mutex_destroy(&st->mu);
    pthread_cond_destroy(&st->cv);
    pthread_mutex_destroy(&st->listen_mu);
    free(st);
}

static const char tvsim__pg_requeue_sql[] =
    "UPDATE runs SET state='queued', worker_id=NULL, lease_until=NULL "
    "WHERE state='running' AND lease_until < " TVSIM__PG_NOW;

static int tvsim__op_requeue(tvsim__pg_store *st, PGconn *c, void *ctx)
{
    (void)st;
    long n = tvsim__pg_changes(c, tvsim__pg_requeue_sql, 0, NULL);
    if (n > 0) tvsim__pg_cmd(c, "NOTIFY tvsim_runs", 0, NULL);
    *(long *)ctx = n;
    return n < 0 ? -1 : 0;
}

/* A shared store: only runs whose lease expired go back (others are being worked). */
static long tvsim__pg_recover(tvsim_serve_store *base)
{
    long n = 0;
    int rc = tvsim__pg_run(TVSIM__PG(base), tvsim__op_requeue, &n);
    return rc < 0 ? rc : n;
}

typedef struct tvsim__create_ctx {
    const char *id, *options, *owner;
    size_t n;
    char *const *scenarios, *const *params;
} tvsim__create_ctx;

/* COPY text format: backslash, newline, tab and carriage return escaped. */
static int tvsim__copy_field(char **buf, size_t *len, size_t *cap, const char *s)
{
    size_t need = *len + (s ? strlen(s) * 2 : 2) + 2;
    if (need > *cap) {
        size_t nc = *cap ? *cap : 4096;
        while (nc < need)
            nc *= 2;
        char *b = realloc(*buf, nc);
        if (!b) return -1;
        *buf = b;
        *cap = nc;
    }
    char *o = *buf + *len;
    if (!s) {
        *o++ = '\\';
        *o++ = 'N';
    } else {
        for (; *s; s++) {
            char ch = *s;
            if (ch == '\\' || ch == '\n' || ch == '\t' || ch == '\r') {
                *o++ = '\\';
                ch = ch == '\n' ? 'n' : ch == '\t' ? 't' : ch == '\r' ? 'r' : '\\';
            }
            *o++ = ch;
        }
    }
    *len = (size_t)(o - *buf);
    return 0;
}

static int tvsim__op_batch_create(tvsim__pg_store *st, PGconn *c, void *ctx)
{
    (void)st;
    tvsim__create_ctx *x = ctx;
    char total[32];
    snprintf(total, sizeof total, "%zu", x->n);
    const char *v[] = {x->id, x->options, total, x->owner};
    if (tvsim__pg_cmd(c, "BEGIN", 0, NULL)) return -1;
    if (tvsim__pg_cmd(
            c,
            "INSERT INTO batches(id, created_s, options, total, owner) VALUES($1, " TVSIM__PG_NOW
            ", $2, $3, $4)",
            4, v))
        goto fail;
    PGresult *r = PQexec(c, "COPY runs(batch_id, idx, state, scenario, params) FROM STDIN");
    int copying = PQresultStatus(r) == PGRES_COPY_IN;
    PQclear(r);
    if (!copying) goto fail;
    char *buf = NULL;
    size_t cap = 0;
    int bad = 0;
    for (size_t i = 0; i < x->n && !bad; i++) {
        size_t len = 0;
        char idx[32];
        snprintf(idx, sizeof idx, "%zu", i);
        /* Fields escaped, separators (tab, newline) written as they are. */
        bad = tvsim__copy_field(&buf, &len, &cap, x->id);
        if (!bad) buf[len++] = '\t';
        bad = bad || tvsim__copy_field(&buf, &len, &cap, idx);
        if (!bad) buf[len++] = '\t';
        bad = bad || tvsim__copy_field(&buf, &len, &cap, "queued");
        if (!bad) buf[len++] = '\t';
        bad = bad || tvsim__copy_field(&buf, &len, &cap, x->scenarios[i]);
        if (!bad) buf[len++] = '\t';
        bad = bad || tvsim__copy_field(&buf, &len, &cap, x->params ? x->params[i] : NULL);
        if (!bad) buf[len++] = '\n';
        if (!bad && PQputCopyData(c, buf, (int)len) != 1) bad = 1;
    }
    free(buf);
    if (PQputCopyEnd(c, bad ? "the server could not build the rows" : NULL) != 1) bad = 1;
    r = PQgetResult(c);
    if (PQresultStatus(r) != PGRES_COMMAND_OK) bad = 1;
    PQclear(r);
    while ((r = PQgetResult(c)) != NULL)
        PQclear(r);
    if (bad) goto fail;
    if (tvsim__pg_cmd(c, "NOTIFY tvsim_runs", 0, NULL) || tvsim__pg_cmd(c, "COMMIT", 0, NULL))
        goto fail;
    return 0;
fail:
    tvsim__pg_rollback(c);
    return -1;
}

static int tvsim__pg_batch_create(tvsim_serve_store *base, const char *id, const char *options,
                                  const char *owner, size_t n, char *const *scenarios,
                                  char *const *params)
{
    tvsim__create_ctx x = {id, options, owner, n, scenarios, params};
    return tvsim__pg_run(TVSIM__PG(base), tvsim__op_batch_create, &x);
}

typedef struct tvsim__claim_ctx {
    tvsim_serve_claim *out;
    int max, n;
} tvsim__claim_ctx;

static int tvsim__op_claim(tvsim__pg_store *st, PGconn *c, void *ctx)
{
    tvsim__claim_ctx *x = ctx;
    char max[16], lease[32];
    snprintf(max, sizeof max, "%d", x->max);
    snprintf(lease, sizeof lease, "%.3f", st->base.lease_s);
    const char *v[] = {max, st->base.worker_id, lease};
    PGresult *r = tvsim__pg_q(
        c,
        "WITH c AS (SELECT run_id FROM runs WHERE state='queued' ORDER BY run_id LIMIT $1 "
        "FOR UPDATE SKIP LOCKED) "
        "UPDATE runs r SET state='running', worker_id=$2, lease_until=" TVSIM__PG_NOW
        " + $3::float8, attempts=r.attempts+1 FROM c, batches b "
        "WHERE r.run_id=c.run_id AND b.id=r.batch_id "
        "RETURNING r.run_id, r.batch_id, r.idx, r.scenario, b.options",
        3, v, PGRES_TUPLES_OK);
    x->n = 0;
    if (!r) return -1;
    int rows = PQntuples(r);
    for (int i = 0; i < rows && x->n < x->max; i++) {
        tvsim_serve_claim *cl = &x->out[x->n];
        memset(cl, 0, sizeof *cl);
        cl->run_id = atoll(PQgetvalue(r, i, 0));
        snprintf(cl->batch_id, sizeof cl->batch_id, "%s", PQgetvalue(r, i, 1));
        cl->idx = atol(PQgetvalue(r, i, 2));
        cl->scenario = tvsim__pg_dup(r, i, 3);
        cl->options = tvsim__pg_dup(r, i, 4);
        x->n++;
    }
    PQclear(r);
    return 0;
}

static int tvsim__pg_claim_many(tvsim_serve_store *base, tvsim_serve_claim *out, int max)
{
    tvsim__claim_ctx x = {out, max, 0};
    int rc = tvsim__pg_run(TVSIM__PG(base), tvsim__op_claim, &x);
    return rc < 0 ? rc : x.n;
}

static int tvsim__op_check(tvsim__pg_store *st, PGconn *c, void *ctx)
{
    const tvsim_serve_claim *cl = ctx;
    char id[32];
    snprintf(id, sizeof id, "%lld", cl->run_id);
    const char *v[] = {id, st->base.worker_id};
    PGresult *r = tvsim__pg_q(c,
                              "SELECT r.state, r.worker_id, b.cancelled FROM runs r JOIN batches b "
                              "ON b.id=r.batch_id WHERE r.run_id=$1",
                              1, v, PGRES_TUPLES_OK);
    if (!r) return -1;
    int rc = 0;
    if (PQntuples(r) == 1) {
        const char *state = tvsim__pg_val(r, 0, 0), *holder = tvsim__pg_val(r, 0, 1);
        rc = state && !strcmp(state, "running") && holder && !strcmp(holder, st->base.worker_id);
        if (rc == 1 && atoi(PQgetvalue(r, 0, 2)))
            rc = tvsim__pg_cmd(c,
                               "UPDATE runs SET state='cancelled', worker_id=NULL, "
                               "lease_until=NULL WHERE run_id=$1 AND state='running' AND "
                               "worker_id=$2",
                               2, v)
                     ? -1
                     : 0;
    }
    PQclear(r);
    return rc;
}

static int tvsim__pg_run_check(tvsim_serve_store *base, const tvsim_serve_claim *c)
{
    return tvsim__pg_run(TVSIM__PG(base), tvsim__op_check, (void *)c);
}

typedef struct tvsim__finish_ctx {
    const tvsim_serve_outcome *o;
    int n;
} tvsim__finish_ctx;

static int tvsim__op_finish(tvsim__pg_store *st, PGconn *c, void *ctx)
{
    (void)st;
    tvsim__finish_ctx *x = ctx;
    if (tvsim__pg_cmd(c, "BEGIN", 0, NULL)) return -1;
    for (int i = 0; i < x->n; i++) {
        char id[32];
        snprintf(id, sizeof id, "%lld", x->o[i].run_id);
        char cpu[32];
        snprintf(cpu, sizeof cpu, "%.9g", x->o[i].cpu_s > 0 ? x->o[i].cpu_s : 0.0);
        const char *v[] = {id, x->o[i].ok ? "done" : "failed", x->o[i].ok ? x->o[i].result : NULL,
                           x->o[i].ok ? NULL : x->o[i].error, cpu};
        if (tvsim__pg_cmd(c,
                          "UPDATE runs SET state=$2, result=$3, error=$4, lease_until=NULL, "
                          "cpu_s=$5, finished_s=" TVSIM__PG_NOW " WHERE run_id=$1 AND "
                          "state='running'",
                          5, v)) {
            tvsim__pg_rollback(c);
            return -1;
        }
    }
    if (tvsim__pg_cmd(c, "COMMIT", 0, NULL)) {
        tvsim__pg_rollback(c);
        return -1;
    }
    return 0;
}

static int tvsim__pg_finish_many(tvsim_serve_store *base, const tvsim_serve_outcome *o, int n)
{
    tvsim__finish_ctx x = {o, n};
    return tvsim__pg_run(TVSIM__PG(base), tvsim__op_finish, &x);
}

static int tvsim__op_unclaim(tvsim__pg_store *st, PGconn *c, void *ctx)
{
    char id[32];
    snprintf(id, sizeof id, "%lld", *(const long long *)ctx);
    const char *v[] = {id, st->base.worker_id};
    long n = tvsim__pg_changes(c,
                               "UPDATE runs SET state='queued', worker_id=NULL, lease_until=NULL "
                               "WHERE run_id=$1 AND state='running' AND worker_id=$2",
                               2, v);
    if (n > 0) tvsim__pg_cmd(c, "NOTIFY tvsim_runs", 0, NULL);
    return n < 0 ? -1 : 0;
}

static int tvsim__pg_unclaim(tvsim_serve_store *base, long long run_id)
{
    return tvsim__pg_run(TVSIM__PG(base), tvsim__op_unclaim, &run_id);
}

typedef struct tvsim__status_ctx {
    const char *id;
    tvsim_serve_batch_status *out;
} tvsim__status_ctx;

static int tvsim__op_status(tvsim__pg_store *st, PGconn *c, void *ctx)
{
    (void)st;
    tvsim__status_ctx *x = ctx;
    const char *v[] = {x->id};
    PGresult *r =
        tvsim__pg_q(c,
                    "SELECT b.created_s, b.total, b.cancelled, r.state, count(r.run_id), "
                    "b.owner FROM batches b LEFT JOIN runs r ON r.batch_id=b.id WHERE "
                    "b.id=$1 GROUP BY b.created_s, b.total, b.cancelled, r.state, b.owner",
                    1, v, PGRES_TUPLES_OK);
    if (!r) return -1;
    int rows = PQntuples(r);
    if (rows == 0) {
        PQclear(r);
        return 1;
    }
    tvsim_serve_batch_status *o = x->out;
    memset(o, 0, sizeof *o);
    o->created_s = atof(PQgetvalue(r, 0, 0));
    o->total = atol(PQgetvalue(r, 0, 1));
    int cancelled = atoi(PQgetvalue(r, 0, 2));
    const char *owner = tvsim__pg_val(r, 0, 5);
    snprintf(o->owner, sizeof o->owner, "%s", owner ? owner : "");
    for (int i = 0; i < rows; i++) {
        const char *s = tvsim__pg_val(r, i, 3);
        long k = atol(PQgetvalue(r, i, 4));
        if (!s) continue;
        if (!strcmp(s, "queued"))
            o->queued = k;
        else if (!strcmp(s, "running"))
            o->running = k;
        else if (!strcmp(s, "done"))
            o->done = k;
        else if (!strcmp(s, "failed"))
            o->failed = k;
        else if (!strcmp(s, "cancelled"))
            o->cancelled = k;
    }
    PQclear(r);
    tvsim__store_state(o, cancelled);
    return 0;
}

static int tvsim__pg_status(tvsim_serve_store *base, const char *id, tvsim_serve_batch_status *out)
{
    tvsim__status_ctx x = {id, out};
    return tvsim__pg_run(TVSIM__PG(base), tvsim__op_status, &x);
}

typedef struct tvsim__results_ctx {
    const char *id;
    int only_failed;
    PGresult *r;
} tvsim__results_ctx;

static int tvsim__op_results(tvsim__pg_store *st, PGconn *c, void *ctx)
{
    (void)st;
    tvsim__results_ctx *x = ctx;
    const char *v[] = {x->id};
    PGresult *e = tvsim__pg_q(c, "SELECT 1 FROM batches WHERE id=$1", 1, v, PGRES_TUPLES_OK);
    if (!e) return -1;
    int found = PQntuples(e) == 1;
    PQclear(e);
    if (!found) return 1;
    x->r = tvsim__pg_q(c,
                       x->only_failed ? "SELECT idx, state, params, result, error FROM runs "
                                        "WHERE batch_id=$1 AND state='failed' ORDER BY idx"
                                      : "SELECT idx, state, params, result, error FROM runs "
                                        "WHERE batch_id=$1 ORDER BY idx",
                       1, v, PGRES_TUPLES_OK);
    return x->r ? 0 : -1;
}

static int tvsim__pg_results(tvsim_serve_store *base, const char *id, int only_failed,
                             tvsim_serve_store_row_fn fn, void *ctx)
{
    tvsim__results_ctx x = {id, only_failed, NULL};
    int rc = tvsim__pg_run(TVSIM__PG(base), tvsim__op_results, &x);
    if (rc == 0 && x.r) {
        /* The connection is back in the pool: the callbacks may take their time. */
        int rows = PQntuples(x.r);
        for (int i = 0; i < rows; i++)
            fn(ctx, atol(PQgetvalue(x.r, i, 0)), tvsim__pg_val(x.r, i, 1), tvsim__pg_val(x.r, i, 2),
               tvsim__pg_val(x.r, i, 3), tvsim__pg_val(x.r, i, 4));
    }
    PQclear(x.r);
    return rc;
}

static int tvsim__op_cancel(tvsim__pg_store *st, PGconn *c, void *ctx)
{
    (void)st;
    const char *v[] = {ctx};
    if (tvsim__pg_cmd(c, "BEGIN", 0, NULL)) return -1;
    PGresult *r = tvsim__pg_q(c,
                              "SELECT b.total, (SELECT count(*) FROM runs WHERE batch_id=b.id AND "
                              "state IN ('done','failed')) FROM batches b WHERE b.id=$1 FOR UPDATE",
                              1, v, PGRES_TUPLES_OK);
    if (!r) goto fail;
    int rc = 0;
    if (PQntuples(r) == 0)
        rc = 1;
    else if (atol(PQgetvalue(r, 0, 0)) == atol(PQgetvalue(r, 0, 1)))
        rc = 2;
    PQclear(r);
    if (rc) {
        tvsim__pg_rollback(c);
        return rc;
    }
    if (tvsim__pg_cmd(c, "UPDATE batches SET cancelled=1 WHERE id=$1", 1, v) ||
        tvsim__pg_cmd(c, "UPDATE runs SET state='cancelled' WHERE batch_id=$1 AND state='queued'",
                      1, v) ||
        tvsim__pg_cmd(c, "COMMIT", 0, NULL))
        goto fail;
    return 0;
fail:
    tvsim__pg_rollback(c);
    return -1;
}

static int tvsim__pg_cancel(tvsim_serve_store *base, const char *id)
{
    return tvsim__pg_run(TVSIM__PG(base), tvsim__op_cancel, (void *)id);
}

static int tvsim__op_queued(tvsim__pg_store *st, PGconn *c, void *ctx)
{
    (void)st;
    PGresult *r =
        tvsim__pg_q(c, "SELECT count(*) FROM runs WHERE state='queued'", 0, NULL, PGRES_TUPLES_OK);
    if (!r) return -1;
    *(long *)ctx = atol(PQgetvalue(r, 0, 0));
    PQclear(r);
    return 0;
}

static long tvsim__pg_queued(tvsim_serve_store *base)
{
    long n = 0;
    int rc = tvsim__pg_run(TVSIM__PG(base), tvsim__op_queued, &n);
    return rc < 0 ? rc : n;
}

typedef struct tvsim__beat_ctx {
    const tvsim_serve_beat *b;
    long requeued;
} tvsim__beat_ctx;

static int tvsim__op_heartbeat(tvsim__pg_store *st, PGconn *c, void *ctx)
{
    tvsim__beat_ctx *x = ctx;
    char lease[32], pid[32], threads[16], done[32], rate[32];
    snprintf(lease, sizeof lease, "%.3f", st->base.lease_s);
    snprintf(pid, sizeof pid, "%ld", x->b->pid);
    snprintf(threads, sizeof threads, "%d", x->b->threads);
    snprintf(done, sizeof done, "%lld", x->b->runs_done);
    snprintf(rate, sizeof rate, "%.6g", x->b->runs_per_s);
    /* The held run ids as a PostgreSQL array literal, "{1,2,3}". */
    char *held = tvsim__store_held_json(x->b->held, x->b->nheld);
    if (!held) return -1;
    held[0] = '{';
    held[strlen(held) - 1] = '}';
    const char *v1[] = {st->base.worker_id, lease, held};
    int bad = tvsim__pg_cmd(c,
                            "UPDATE runs SET lease_until=" TVSIM__PG_NOW " + $2::float8 "
                            "WHERE state='running' AND worker_id=$1 AND run_id = ANY($3::bigint[])",
                            3, v1);
    free(held);
    if (bad) return -1;
    const char *v2[] = {
        st->base.worker_id, x->b->host ? x->b->host : "", st->base.kind, pid, threads, done, rate};
    if (tvsim__pg_cmd(c,
                      "INSERT INTO workers(id, host, kind, pid, threads, started_s, last_seen_s, "
                      "runs_done, runs_per_s) VALUES($1, $2, $3, $4, $5, " TVSIM__PG_NOW
                      ", " TVSIM__PG_NOW ", $6, $7) ON CONFLICT (id) DO UPDATE SET "
                      "last_seen_s=excluded.last_seen_s, threads=excluded.threads, "
                      "runs_done=excluded.runs_done, runs_per_s=excluded.runs_per_s",
                      7, v2))
        return -1;
    return tvsim__op_requeue(st, c, &x->requeued);
}

static long tvsim__pg_heartbeat(tvsim_serve_store *base, const tvsim_serve_beat *b)
{
    tvsim__beat_ctx x = {b, 0};
    int rc = tvsim__pg_run(TVSIM__PG(base), tvsim__op_heartbeat, &x);
    return rc < 0 ? rc : x.requeued;
}

static int tvsim__op_goodbye(tvsim__pg_store *st, PGconn *c, void *ctx)
{
    (void)ctx;
    const char *v[] = {st->base.worker_id};
    return tvsim__pg_cmd(c, "DELETE FROM workers WHERE id=$1", 1, v);
}

static int tvsim__pg_goodbye(tvsim_serve_store *base)
{
    return tvsim__pg_run(TVSIM__PG(base), tvsim__op_goodbye, NULL);
}

typedef struct tvsim__workers_ctx {
    double max_age_s;
    PGresult *r;
} tvsim__workers_ctx;

static int tvsim__op_workers(tvsim__pg_store *st, PGconn *c, void *ctx)
{
    (void)st;
    tvsim__workers_ctx *x = ctx;
    char age[32];
    snprintf(age, sizeof age, "%.3f", x->max_age_s);
    const char *v[] = {age};
    x->r = tvsim__pg_q(c,
                       "SELECT id, host, kind, threads, runs_done, runs_per_s, " TVSIM__PG_NOW
                       " - last_seen_s FROM workers WHERE last_seen_s >= " TVSIM__PG_NOW
                       " - $1::float8 ORDER BY id",
                       1, v, PGRES_TUPLES_OK);
    return x->r ? 0 : -1;
}

static int tvsim__pg_workers(tvsim_serve_store *base, double max_age_s, tvsim_serve_worker_fn fn,
                             void *ctx)
{
    tvsim__workers_ctx x = {max_age_s, NULL};
    int rc = tvsim__pg_run(TVSIM__PG(base), tvsim__op_workers, &x);
    if (rc == 0 && x.r) {
        for (int i = 0; i < PQntuples(x.r); i++)
            fn(ctx, PQgetvalue(x.r, i, 0), PQgetvalue(x.r, i, 1), PQgetvalue(x.r, i, 2),
               atoi(PQgetvalue(x.r, i, 3)), atoll(PQgetvalue(x.r, i, 4)),
               atof(PQgetvalue(x.r, i, 5)), atof(PQgetvalue(x.r, i, 6)));
    }
    PQclear(x.r);
    return rc;
}

static void tvsim__sleep_ms(int ms)
{
    struct timespec ts = {ms / 1000, (long)(ms % 1000) * 1000000L};
    nanosleep(&ts, NULL);
}

static int tvsim__pg_drain_notifies(PGconn *c)
{
    int got = 0;
    PGnotify *n;
    while ((n = PQnotifies(c)) != NULL) {
        got = 1;
        PQfreemem(n);
    }
    return got;
}

static int tvsim__pg_wait(tvsim_serve_store *base, int timeout_ms)
{
    tvsim__pg_store *st = TVSIM__PG(base);
    pthread_mutex_lock(&st->listen_mu);
    int rc = 0;
    if (!st->listen || PQstatus(st->listen) != CONNECTION_OK) {
        PQfinish(st->listen);
        st->listen = NULL;
        double now = tvsim__store_wall_s();
        if (st->listen_failed_s > 0 && now - st->listen_failed_s < TVSIM__PG_RETRY_S) {
            pthread_mutex_unlock(&st->listen_mu);
            tvsim__sleep_ms(timeout_ms);
            return TVSIM_SERVE_STORE_EUNAVAIL;
        }
        st->listen = tvsim__pg_connect(st->uri, NULL, 0);
        if (st->listen && tvsim__pg_cmd(st->listen, "LISTEN tvsim_runs", 0, NULL)) {
            PQfinish(st->listen);
            st->listen = NULL;
        }
        if (!st->listen) {
            st->listen_failed_s = now;
            pthread_mutex_unlock(&st->listen_mu);
            tvsim__sleep_ms(timeout_ms);
            return TVSIM_SERVE_STORE_EUNAVAIL;
        }
        st->listen_failed_s = 0;
        /* Notifications sent while we were away are lost: look at the queue now. */
        pthread_mutex_unlock(&st->listen_mu);
        return 1;
    }
    PGconn *c = st->listen;
    if (PQconsumeInput(c) && tvsim__pg_drain_notifies(c)) {
        pthread_mutex_unlock(&st->listen_mu);
        return 1;
    }
    int fd = PQsocket(c);
    if (fd >= 0) {
        fd_set rd;
        FD_ZERO(&rd);
        FD_SET(fd, &rd);
        struct timeval tv = {timeout_ms / 1000, (timeout_ms % 1000) * 1000};
        int s = select(fd + 1, &rd, NULL, NULL, &tv);
        if (s > 0) {
            if (!PQconsumeInput(c))
                rc = TVSIM_SERVE_STORE_EUNAVAIL;
            else
                rc = tvsim__pg_drain_notifies(c);
        }
    } else {
        rc = TVSIM_SERVE_STORE_EUNAVAIL;
    }
    if (rc < 0 || PQstatus(c) != CONNECTION_OK) {
        PQfinish(st->listen);
        st->listen = NULL;
        rc = TVSIM_SERVE_STORE_EUNAVAIL;
    }
    pthread_mutex_unlock(&st->listen_mu);
    return rc;
}

static int tvsim__op_ping(tvsim__pg_store *st, PGconn *c, void *ctx)
{
    (void)st;
    (void)ctx;
    PGresult *r = tvsim__pg_q(c, "SELECT 1", 0, NULL, PGRES_TUPLES_OK);
    if (!r) return -1;
    PQclear(r);
    return 0;
}

static int tvsim__pg_ping(tvsim_serve_store *base)
{
    return tvsim__pg_run(TVSIM__PG(base), tvsim__op_ping, NULL);
}

typedef struct tvsim__queued_by_ctx {
    const char *owner;
    long n;
} tvsim__queued_by_ctx;

static int tvsim__op_queued_by(tvsim__pg_store *st, PGconn *c, void *ctx)
{
    (void)st;
    tvsim__queued_by_ctx *x = ctx;
    const char *v[] = {x->owner};
    PGresult *r = tvsim__pg_q(c,
                              "SELECT count(*) FROM runs r JOIN batches b ON b.id=r.batch_id "
                              "WHERE r.state='queued' AND b.owner=$1",
                              1, v, PGRES_TUPLES_OK);
    if (!r) return -1;
    x->n = atol(PQgetvalue(r, 0, 0));
    PQclear(r);
    return 0;
}

static long tvsim__pg_queued_by(tvsim_serve_store *base, const char *owner)
{
    tvsim__queued_by_ctx x = {owner, 0};
    int rc = tvsim__pg_run(TVSIM__PG(base), tvsim__op_queued_by, &x);
    return rc < 0 ? rc : x.n;
}

typedef struct tvsim__cpu_by_ctx {
    const char *owner;
    double since_s, cpu_s;
} tvsim__cpu_by_ctx;

static int tvsim__op_cpu_by(tvsim__pg_store *st, PGconn *c, void *ctx)
{
    (void)st;
    tvsim__cpu_by_ctx *x = ctx;
    char since[40];
    snprintf(since, sizeof since, "%.17g", x->since_s);
    const char *v[] = {x->owner, since};
    PGresult *r = tvsim__pg_q(c,
                              "SELECT COALESCE(sum(r.cpu_s), 0) FROM runs r JOIN batches b ON "
                              "b.id=r.batch_id WHERE r.finished_s >= $2::float8 AND b.owner=$1",
                              2, v, PGRES_TUPLES_OK);
    if (!r) return -1;
    x->cpu_s = atof(PQgetvalue(r, 0, 0));
    PQclear(r);
    return 0;
}

static int tvsim__pg_cpu_by(tvsim_serve_store *base, const char *owner, double since_s,
                            double *cpu_s)
{
    tvsim__cpu_by_ctx x = {owner, since_s, 0};
    int rc = tvsim__pg_run(TVSIM__PG(base), tvsim__op_cpu_by, &x);
    *cpu_s = x.cpu_s;
    return rc < 0 ? rc : 0;
}

typedef struct tvsim__key_ctx {
    const char *name, *role, *hash;
    tvsim_serve_key *out;
    long active;
    PGresult *r;
} tvsim__key_ctx;

static int tvsim__op_key_add(tvsim__pg_store *st, PGconn *c, void *ctx)
{
    (void)st;
    tvsim__key_ctx *x = ctx;
    const char *v[] = {x->name, x->role, x->hash};
    PGresult *r = PQexecParams(c,
                               "INSERT INTO api_keys(name, role, hash, created_s) VALUES($1, $2, "
                               "$3, " TVSIM__PG_NOW ")",
                               3, NULL, v, NULL, NULL, 0);
    int rc = 0;
    if (PQresultStatus(r) != PGRES_COMMAND_OK) {
        const char *state = PQresultErrorField(r, PG_DIAG_SQLSTATE);
        rc = state && !strcmp(state, "23505") ? 1 : -1; /* unique_violation: name in use */
    }
    PQclear(r);
    return rc;
}

static int tvsim__pg_key_add(tvsim_serve_store *base, const char *name, const char *role,
                             const char *hash)
{
    tvsim__key_ctx x = {name, role, hash, NULL, 0, NULL};
    return tvsim__pg_run(TVSIM__PG(base), tvsim__op_key_add, &x);
}

static int tvsim__op_key_revoke(tvsim__pg_store *st, PGconn *c, void *ctx)
{
    (void)st;
    const char *v[] = {ctx};
    long n = tvsim__pg_changes(
        c, "UPDATE api_keys SET revoked_s=" TVSIM__PG_NOW " WHERE name=$1 AND revoked_s IS NULL", 1,
        v);
    return n < 0 ? -1 : n > 0 ? 0 : 1;
}

static int tvsim__pg_key_revoke(tvsim_serve_store *base, const char *name)
{
    return tvsim__pg_run(TVSIM__PG(base), tvsim__op_key_revoke, (void *)name);
}

static void tvsim__pg_key_row(PGresult *r, int i, tvsim_serve_key *k)
{
    memset(k, 0, sizeof *k);
    snprintf(k->name, sizeof k->name, "%s", PQgetvalue(r, i, 0));
    snprintf(k->role, sizeof k->role, "%s", PQgetvalue(r, i, 1));
    k->created_s = atof(PQgetvalue(r, i, 2));
    k->revoked_s = PQgetisnull(r, i, 3) ? 0 : atof(PQgetvalue(r, i, 3));
}

static int tvsim__op_keys(tvsim__pg_store *st, PGconn *c, void *ctx)
{
    (void)st;
    tvsim__key_ctx *x = ctx;
    x->r = tvsim__pg_q(c, "SELECT name, role, created_s, revoked_s FROM api_keys ORDER BY id", 0,
                       NULL, PGRES_TUPLES_OK);
    return x->r ? 0 : -1;
}

static int tvsim__pg_keys(tvsim_serve_store *base, tvsim_serve_key_fn fn, void *ctx)
{
    tvsim__key_ctx x = {0};
    int rc = tvsim__pg_run(TVSIM__PG(base), tvsim__op_keys, &x);
    for (int i = 0; rc == 0 && x.r && i < PQntuples(x.r); i++) {
        tvsim_serve_key k;
        tvsim__pg_key_row(x.r, i, &k);
        fn(ctx, &k);
    }
    PQclear(x.r);
    return rc;
}

static int tvsim__op_key_find(tvsim__pg_store *st, PGconn *c, void *ctx)
{
    (void)st;
    tvsim__key_ctx *x = ctx;
    PGresult *r = tvsim__pg_q(c, "SELECT count(*) FROM api_keys WHERE revoked_s IS NULL", 0, NULL,
                              PGRES_TUPLES_OK);
    if (!r) return -1;
    x->active = atol(PQgetvalue(r, 0, 0));
    PQclear(r);
    if (!x->hash) return 1;
    const char *v[] = {x->hash};
    r = tvsim__pg_q(c,
                    "SELECT name, role, created_s, revoked_s FROM api_keys WHERE hash=$1 AND "
                    "revoked_s IS NULL",
                    1, v, PGRES_TUPLES_OK);
    if (!r) return -1;
    int rc = 1;
    if (PQntuples(r) == 1) {
        tvsim__pg_key_row(r, 0, x->out);
        rc = 0;
    }
    PQclear(r);
    return rc;
}

static int tvsim__pg_key_find(tvsim_serve_store *base, const char *hash, tvsim_serve_key *out,
                              long *active)
{
    tvsim__key_ctx x = {NULL, NULL, hash, out, 0, NULL};
    int rc = tvsim__pg_run(TVSIM__PG(base), tvsim__op_key_find, &x);
    *active = x.active;
    return rc;
}

static const tvsim__store_ops tvsim__pg_ops = {
    "postgresql",         tvsim__pg_close,     tvsim__pg_recover,     tvsim__pg_batch_create,
    tvsim__pg_claim_many, tvsim__pg_run_check, tvsim__pg_finish_many, tvsim__pg_unclaim,
    tvsim__pg_status,     tvsim__pg_results,   tvsim__pg_cancel,      tvsim__pg_queued,
    tvsim__pg_heartbeat,  tvsim__pg_goodbye,   tvsim__pg_workers,     tvsim__pg_wait,
    tvsim__pg_ping,       tvsim__pg_queued_by, tvsim__pg_cpu_by,      tvsim__pg_key_add,
    tvsim__pg_key_revoke, tvsim__pg_keys,      tvsim__pg_key_find,
};

int tvsim__store_pg_open(const char *uri, const tvsim_serve_store_config *cfg,
                         tvsim_serve_store **out, char *err, size_t err_cap)
{
    *out = NULL;
    if (strlen(uri) >= sizeof((tvsim__pg_store *)0)->uri) {
        snprintf(err, err_cap, "store URI: too long");
        return -1;
    }
    tvsim__pg_store *st = calloc(1, sizeof *st);
    if (!st) {
        snprintf(err, err_cap, "out of memory");
        return -1;
    }
    tvsim__store_base_init(&st->base, &tvsim__pg_ops, cfg);
    snprintf(st->uri, sizeof st->uri, "%s", uri);
    pthread_mutex_init(&st->mu, NULL);
    pthread_cond_init(&st->cv, NULL);
    pthread_mutex_init(&st->listen_mu, NULL);
    st->nslots = st->base.connections;
    st->slots = calloc((size_t)st->nslots, sizeof *st->slots);
    if (!st->slots) {
        snprintf(err, err_cap, "out of memory");
        tvsim__pg_close(&st->base);
        return -1;
    }
    char why[400];
    st->slots[0].c = tvsim__pg_connect(uri, why, sizeof why);
    if (!st->slots[0].c) {
        snprintf(err, err_cap, "cannot connect to the store: %s", why);
        tvsim__pg_close(&st->base);
        return -1;
    }
    if (tvsim__pg_migrate(st->slots[0].c, why, sizeof why)) {
        snprintf(err, err_cap, "%s", why);
        tvsim__pg_close(&st->base);
        return -1;
    }
    *out = &st->base;
    return 0;
}

#endif /* TVSIM_HAVE_LIBPQ */
