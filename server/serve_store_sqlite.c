/* The batch job store on embedded SQLite (see serve_store.h for the contract).
 *
 * WAL journal with synchronous=NORMAL: a crash or kill of the process loses no
 * committed transaction; only a power cut may lose the last few (documented in
 * docs/rest.md). One connection behind a mutex: SQLite serialises writers anyway
 * and every statement here is short. The schema and its migrations are the same as
 * PostgreSQL's (serve_store_pg.c), in SQLite's types. */
#include "serve_store_impl.h"

#include <sqlite3.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <errno.h>

typedef struct tvsim__sqlite_store {
    tvsim_serve_store base;
    sqlite3 *db;
    pthread_mutex_t mu;
    sqlite3_stmt *claim_many, *finish, *unclaim, *opts, *queued, *check;
} tvsim__sqlite_store;

#define TVSIM__SQ(st) ((tvsim__sqlite_store *)(st))

/* Migration N brings the schema from version N-1 to N. Version 1 is the schema of
 * the first server (no version table yet), hence IF NOT EXISTS. */
static const char *const tvsim__sqlite_migrations[TVSIM_SERVE_STORE_SCHEMA_VERSION] = {
    "CREATE TABLE IF NOT EXISTS batches ("
    "  id TEXT PRIMARY KEY,"
    "  created_s REAL NOT NULL,"
    "  options TEXT NOT NULL,"
    "  total INTEGER NOT NULL,"
    "  cancelled INTEGER NOT NULL DEFAULT 0);"
    "CREATE TABLE IF NOT EXISTS runs ("
    "  run_id INTEGER PRIMARY KEY,"
    "  batch_id TEXT NOT NULL REFERENCES batches(id),"
    "  idx INTEGER NOT NULL,"
    "  state TEXT NOT NULL,"
    "  scenario TEXT NOT NULL,"
    "  params TEXT,"
    "  result TEXT,"
    "  error TEXT,"
    "  UNIQUE (batch_id, idx));"
    "CREATE INDEX IF NOT EXISTS runs_state ON runs(state, run_id);",
    /* 2: leases (who holds a run, until when) and the worker list. */
    "ALTER TABLE runs ADD COLUMN worker_id TEXT;"
    "ALTER TABLE runs ADD COLUMN lease_until REAL;"
    "ALTER TABLE runs ADD COLUMN attempts INTEGER NOT NULL DEFAULT 0;"
    "CREATE INDEX runs_lease ON runs(lease_until) WHERE state='running';"
    "CREATE TABLE workers ("
    "  id TEXT PRIMARY KEY,"
    "  host TEXT NOT NULL,"
    "  kind TEXT NOT NULL,"
    "  pid INTEGER NOT NULL,"
    "  threads INTEGER NOT NULL,"
    "  started_s REAL NOT NULL,"
    "  last_seen_s REAL NOT NULL,"
    "  runs_done INTEGER NOT NULL,"
    "  runs_per_s REAL NOT NULL);",
    /* 3: API keys (only their SHA-256) and who owns a batch (docs/security.md). */
    "CREATE TABLE api_keys ("
    "  id INTEGER PRIMARY KEY,"
    "  name TEXT NOT NULL,"
    "  role TEXT NOT NULL,"
    "  hash TEXT NOT NULL UNIQUE,"
    "  created_s REAL NOT NULL,"
    "  revoked_s REAL);"
    "CREATE UNIQUE INDEX api_keys_active ON api_keys(name) WHERE revoked_s IS NULL;"
    "ALTER TABLE batches ADD COLUMN owner TEXT;"
    "CREATE INDEX batches_owner ON batches(owner);",
    /* 4: a batch's progress (GET /batches/ID: counts by state, the failed runs)
     * from the index alone, not by reading every run's scenario and result. */
    "CREATE INDEX runs_batch_state ON runs(batch_id, state, idx);",
    /* 5: each finished run's CPU seconds and when it finished, for the per-key CPU
     * quota across processes (docs/security.md). */
    "ALTER TABLE runs ADD COLUMN cpu_s REAL;"
    "ALTER TABLE runs ADD COLUMN finished_s REAL;"
    "CREATE INDEX runs_finished ON runs(finished_s) WHERE finished_s IS NOT NULL;",
};

static int tvsim__sqlite_migrate(tvsim__sqlite_store *st, char *err, size_t err_cap)
{
    char *msg = NULL;
    if (sqlite3_exec(st->db,
                     "BEGIN IMMEDIATE;"
                     "CREATE TABLE IF NOT EXISTS tvsim_schema (version INTEGER NOT NULL);",
                     NULL, NULL, &msg) != SQLITE_OK)
        goto fail;
    sqlite3_stmt *q = NULL;
    int version = 0;
    if (sqlite3_prepare_v2(st->db, "SELECT coalesce(max(version), 0) FROM tvsim_schema", -1, &q,
                           NULL) == SQLITE_OK &&
        sqlite3_step(q) == SQLITE_ROW)
        version = sqlite3_column_int(q, 0);
    sqlite3_finalize(q);
    if (version > TVSIM_SERVE_STORE_SCHEMA_VERSION) {
        snprintf(err, err_cap,
                 "the store's schema is version %d, newer than this build's %d: upgrade tvsim",
                 version, TVSIM_SERVE_STORE_SCHEMA_VERSION);
        sqlite3_exec(st->db, "ROLLBACK", NULL, NULL, NULL);
        return -1;
    }
    for (int v = version; v < TVSIM_SERVE_STORE_SCHEMA_VERSION; v++) {
        if (sqlite3_exec(st->db, tvsim__sqlite_migrations[v], NULL, NULL, &msg) != SQLITE_OK)
            goto fail;
        char set[96];
        snprintf(set, sizeof set, "DELETE FROM tvsim_schema; INSERT INTO tvsim_schema VALUES(%d);",
                 v + 1);
        if (sqlite3_exec(st->db, set, NULL, NULL, &msg) != SQLITE_OK) goto fail;
    }
    if (sqlite3_exec(st->db, "COMMIT", NULL, NULL, &msg) != SQLITE_OK) goto fail;
    return 0;
fail:
    snprintf(err, err_cap, "cannot migrate the schema: %s", msg ? msg : sqlite3_errmsg(st->db));
    sqlite3_free(msg);
    sqlite3_exec(st->db, "ROLLBACK", NULL, NULL, NULL);
    return -1;
}

static int tvsim__store_prepare(tvsim__sqlite_store *st, const char *sql, sqlite3_stmt **out)
{
    return sqlite3_prepare_v2(st->db, sql, -1, out, NULL) == SQLITE_OK ? 0 : -1;
}

static void tvsim__sqlite_close(tvsim_serve_store *base)
{
    tvsim__sqlite_store *st = TVSIM__SQ(base);
    sqlite3_finalize(st->claim_many);
    sqlite3_finalize(st->finish);
    sqlite3_finalize(st->unclaim);
    sqlite3_finalize(st->opts);
    sqlite3_finalize(st->queued);
    sqlite3_finalize(st->check);
    sqlite3_close(st->db);
    pthread_mutex_destroy(&st->mu);
    free(st);
}

static long tvsim__sqlite_recover(tvsim_serve_store *base)
{
    tvsim__sqlite_store *st = TVSIM__SQ(base);
    pthread_mutex_lock(&st->mu);
    long n = -1;
    if (sqlite3_exec(st->db,
                     "UPDATE runs SET state='queued', worker_id=NULL, lease_until=NULL "
                     "WHERE state='running'",
                     NULL, NULL, NULL) == SQLITE_OK)
        n = (long)sqlite3_changes(st->db);
    pthread_mutex_unlock(&st->mu);
    return n;
}

static int tvsim__sqlite_batch_create(tvsim_serve_store *base, const char *id, const char *options,
                                      const char *owner, size_t n, char *const *scenarios,
                                      char *const *params)
{
    tvsim__sqlite_store *st = TVSIM__SQ(base);
    int rc = -1;
    sqlite3_stmt *b = NULL, *r = NULL;
    pthread_mutex_lock(&st->mu);
    if (sqlite3_exec(st->db, "BEGIN IMMEDIATE", NULL, NULL, NULL) != SQLITE_OK) goto out;
    if (sqlite3_prepare_v2(st->db,
                           "INSERT INTO batches(id, created_s, options, total, owner) "
                           "VALUES(?1, ?2, ?3, ?4, ?5)",
                           -1, &b, NULL) != SQLITE_OK)
        goto rollback;
    sqlite3_bind_text(b, 1, id, -1, SQLITE_STATIC);
    sqlite3_bind_double(b, 2, tvsim__store_wall_s());
    sqlite3_bind_text(b, 3, options, -1, SQLITE_STATIC);
    sqlite3_bind_int64(b, 4, (sqlite3_int64)n);
    if (owner)
        sqlite3_bind_text(b, 5, owner, -1, SQLITE_STATIC);
    else
        sqlite3_bind_null(b, 5);
    if (sqlite3_step(b) != SQLITE_DONE) goto rollback;
    if (sqlite3_prepare_v2(st->db,
                           "INSERT INTO runs(batch_id, idx, state, scenario, params) "
                           "VALUES(?1, ?2, 'queued', ?3, ?4)",
                           -1, &r, NULL) != SQLITE_OK)
        goto rollback;
    for (size_t i = 0; i < n; i++) {
        sqlite3_reset(r);
        sqlite3_bind_text(r, 1, id, -1, SQLITE_STATIC);
        sqlite3_bind_int64(r, 2, (sqlite3_int64)i);
        sqlite3_bind_text(r, 3, scenarios[i], -1, SQLITE_STATIC);
        if (params && params[i])
            sqlite3_bind_text(r, 4, params[i], -1, SQLITE_STATIC);
        else
            sqlite3_bind_null(r, 4);
        if (sqlite3_step(r) != SQLITE_DONE) goto rollback;
    }
    if (sqlite3_exec(st->db, "COMMIT", NULL, NULL, NULL) == SQLITE_OK) rc = 0;
    if (rc == 0) goto out;
rollback:
    sqlite3_exec(st->db, "ROLLBACK", NULL, NULL, NULL);
out:
    sqlite3_finalize(b);
    sqlite3_finalize(r);
    pthread_mutex_unlock(&st->mu);
    return rc;
}

static char *tvsim__store_dup(const unsigned char *s)
{
    return s ? strdup((const char *)s) : NULL;
}

static int tvsim__sqlite_claim_many(tvsim_serve_store *base, tvsim_serve_claim *out, int max)
{
    tvsim__sqlite_store *st = TVSIM__SQ(base);
    int n = 0, rc = 0;
    pthread_mutex_lock(&st->mu);
    sqlite3_reset(st->claim_many);
    sqlite3_bind_int(st->claim_many, 1, max);
    sqlite3_bind_text(st->claim_many, 2, base->worker_id, -1, SQLITE_STATIC);
    sqlite3_bind_double(st->claim_many, 3, tvsim__store_wall_s() + base->lease_s);
    int s;
    while ((s = sqlite3_step(st->claim_many)) == SQLITE_ROW) {
        if (n >= max) continue;
        tvsim_serve_claim *c = &out[n];
        memset(c, 0, sizeof *c);
        c->run_id = sqlite3_column_int64(st->claim_many, 0);
        snprintf(c->batch_id, sizeof c->batch_id, "%s",
                 (const char *)sqlite3_column_text(st->claim_many, 1));
        c->idx = (long)sqlite3_column_int64(st->claim_many, 2);
        c->scenario = tvsim__store_dup(sqlite3_column_text(st->claim_many, 3));
        n++;
    }
    if (s != SQLITE_DONE) rc = -1;
    sqlite3_reset(st->claim_many);
    /* Options per batch: claims are mostly from one batch, so look each up once. */
    for (int i = 0; i < n; i++) {
        for (int j = 0; j < i && !out[i].options; j++)
            if (!strcmp(out[j].batch_id, out[i].batch_id) && out[j].options)
                out[i].options = strdup(out[j].options);
        if (out[i].options) continue;
        sqlite3_reset(st->opts);
        sqlite3_bind_text(st->opts, 1, out[i].batch_id, -1, SQLITE_TRANSIENT);
        if (sqlite3_step(st->opts) == SQLITE_ROW)
            out[i].options = tvsim__store_dup(sqlite3_column_text(st->opts, 0));
        sqlite3_reset(st->opts);
    }
    pthread_mutex_unlock(&st->mu);
    return rc < 0 && n == 0 ? -1 : n;
}

static int tvsim__sqlite_run_check(tvsim_serve_store *base, const tvsim_serve_claim *c)
{
    tvsim__sqlite_store *st = TVSIM__SQ(base);
    pthread_mutex_lock(&st->mu);
    int rc = -1;
    sqlite3_reset(st->check);
    sqlite3_bind_int64(st->check, 1, c->run_id);
    if (sqlite3_step(st->check) == SQLITE_ROW) {
        const char *state = (const char *)sqlite3_column_text(st->check, 0);
        const char *holder = (const char *)sqlite3_column_text(st->check, 1);
        int cancelled = sqlite3_column_int(st->check, 2);
        rc = state && !strcmp(state, "running") && holder && !strcmp(holder, base->worker_id);
        sqlite3_reset(st->check);
        if (rc == 1 && cancelled) {
            char sql[160];
            snprintf(sql, sizeof sql,
                     "UPDATE runs SET state='cancelled', worker_id=NULL WHERE run_id=%lld AND "
                     "state='running'",
                     c->run_id);
            rc = sqlite3_exec(st->db, sql, NULL, NULL, NULL) == SQLITE_OK ? 0 : -1;
        }
    }
    sqlite3_reset(st->check);
    pthread_mutex_unlock(&st->mu);
    return rc;
}

static int tvsim__sqlite_finish_many(tvsim_serve_store *base, const tvsim_serve_outcome *o, int n)
{
    tvsim__sqlite_store *st = TVSIM__SQ(base);
    int rc = 0;
    pthread_mutex_lock(&st->mu);
    int tx = sqlite3_exec(st->db, "BEGIN IMMEDIATE", NULL, NULL, NULL) == SQLITE_OK;
    for (int i = 0; i < n; i++) {
        sqlite3_reset(st->finish);
        sqlite3_bind_int64(st->finish, 1, o[i].run_id);
        sqlite3_bind_text(st->finish, 2, o[i].ok ? "done" : "failed", -1, SQLITE_STATIC);
        if (o[i].ok && o[i].result)
            sqlite3_bind_text(st->finish, 3, o[i].result, -1, SQLITE_STATIC);
        else
            sqlite3_bind_null(st->finish, 3);
        if (!o[i].ok && o[i].error)
            sqlite3_bind_text(st->finish, 4, o[i].error, -1, SQLITE_STATIC);
        else
            sqlite3_bind_null(st->finish, 4);
        sqlite3_bind_double(st->finish, 5, o[i].cpu_s > 0 ? o[i].cpu_s : 0);
        sqlite3_bind_double(st->finish, 6, tvsim__store_wall_s());
        if (sqlite3_step(st->finish) != SQLITE_DONE) rc = -1;
        sqlite3_reset(st->finish);
        sqlite3_clear_bindings(st->finish);
    }
    if (tx && sqlite3_exec(st->db, "COMMIT", NULL, NULL, NULL) != SQLITE_OK) {
        sqlite3_exec(st->db, "ROLLBACK", NULL, NULL, NULL);
        rc = -1;
    }
    pthread_mutex_unlock(&st->mu);
    return rc;
}

static int tvsim__sqlite_unclaim(tvsim_serve_store *base, long long run_id)
{
    tvsim__sqlite_store *st = TVSIM__SQ(base);
    pthread_mutex_lock(&st->mu);
    sqlite3_reset(st->unclaim);
    sqlite3_bind_int64(st->unclaim, 1, run_id);
    int rc = sqlite3_step(st->unclaim) == SQLITE_DONE ? 0 : -1;
    sqlite3_reset(st->unclaim);
    pthread_mutex_unlock(&st->mu);
    return rc;
}

static int tvsim__sqlite_status(tvsim_serve_store *base, const char *id,
                                tvsim_serve_batch_status *out)
{
    tvsim__sqlite_store *st = TVSIM__SQ(base);
    int rc = 1, cancelled = 0;
    sqlite3_stmt *q = NULL;
    pthread_mutex_lock(&st->mu);
    if (sqlite3_prepare_v2(st->db,
                           "SELECT created_s, total, cancelled, owner FROM batches WHERE id=?1", -1,
                           &q, NULL) != SQLITE_OK) {
        rc = -1;
        goto out;
    }
    sqlite3_bind_text(q, 1, id, -1, SQLITE_TRANSIENT);
    if (sqlite3_step(q) != SQLITE_ROW) goto out;
    out->created_s = sqlite3_column_double(q, 0);
    out->total = (long)sqlite3_column_int64(q, 1);
    cancelled = sqlite3_column_int(q, 2);
    const unsigned char *owner = sqlite3_column_text(q, 3);
    snprintf(out->owner, sizeof out->owner, "%s", owner ? (const char *)owner : "");
    sqlite3_finalize(q);
    q = NULL;
    if (sqlite3_prepare_v2(st->db,
                           "SELECT state, count(*) FROM runs WHERE batch_id=?1 GROUP BY state", -1,
                           &q, NULL) != SQLITE_OK) {
        rc = -1;
        goto out;
    }
    sqlite3_bind_text(q, 1, id, -1, SQLITE_TRANSIENT);
    while (sqlite3_step(q) == SQLITE_ROW) {
        const char *s = (const char *)sqlite3_column_text(q, 0);
        long c = (long)sqlite3_column_int64(q, 1);
        if (!strcmp(s, "queued"))
            out->queued = c;
        else if (!strcmp(s, "running"))
            out->running = c;
        else if (!strcmp(s, "done"))
            out->done = c;
        else if (!strcmp(s, "failed"))
            out->failed = c;
        else if (!strcmp(s, "cancelled"))
            out->cancelled = c;
    }
    rc = 0;
    tvsim__store_state(out, cancelled);
out:
    sqlite3_finalize(q);
    pthread_mutex_unlock(&st->mu);
    return rc;
}

static int tvsim__sqlite_results(tvsim_serve_store *base, const char *id, int only_failed,
                                 tvsim_serve_store_row_fn fn, void *ctx)
{
    tvsim__sqlite_store *st = TVSIM__SQ(base);
    int rc = 1;
    sqlite3_stmt *q = NULL;
    pthread_mutex_lock(&st->mu);
    if (sqlite3_prepare_v2(st->db, "SELECT 1 FROM batches WHERE id=?1", -1, &q, NULL) !=
        SQLITE_OK) {
        rc = -1;
        goto out;
    }
    sqlite3_bind_text(q, 1, id, -1, SQLITE_TRANSIENT);
    int found = sqlite3_step(q) == SQLITE_ROW;
    sqlite3_finalize(q);
    q = NULL;
    if (!found) goto out;
    const char *sql = only_failed ? "SELECT idx, state, params, result, error FROM runs WHERE "
                                    "batch_id=?1 AND state='failed' ORDER BY idx"
                                  : "SELECT idx, state, params, result, error FROM runs WHERE "
                                    "batch_id=?1 ORDER BY idx";
    if (sqlite3_prepare_v2(st->db, sql, -1, &q, NULL) != SQLITE_OK) {
        rc = -1;
        goto out;
    }
    sqlite3_bind_text(q, 1, id, -1, SQLITE_TRANSIENT);
    while (sqlite3_step(q) == SQLITE_ROW)
        fn(ctx, (long)sqlite3_column_int64(q, 0), (const char *)sqlite3_column_text(q, 1),
           (const char *)sqlite3_column_text(q, 2), (const char *)sqlite3_column_text(q, 3),
           (const char *)sqlite3_column_text(q, 4));
    rc = 0;
out:
    sqlite3_finalize(q);
    pthread_mutex_unlock(&st->mu);
    return rc;
}

static int tvsim__sqlite_cancel(tvsim_serve_store *base, const char *id)
{
    tvsim__sqlite_store *st = TVSIM__SQ(base);
    tvsim_serve_batch_status s;
    memset(&s, 0, sizeof s);
    int rc = tvsim__sqlite_status(base, id, &s);
    if (rc != 0) return rc;
    if (!strcmp(s.state, "done")) return 2;
    sqlite3_stmt *q = NULL;
    pthread_mutex_lock(&st->mu);
    rc = -1;
    if (sqlite3_exec(st->db, "BEGIN IMMEDIATE", NULL, NULL, NULL) != SQLITE_OK) goto out;
    if (sqlite3_prepare_v2(st->db, "UPDATE batches SET cancelled=1 WHERE id=?1", -1, &q, NULL) ==
        SQLITE_OK) {
        sqlite3_bind_text(q, 1, id, -1, SQLITE_TRANSIENT);
        sqlite3_step(q);
        sqlite3_finalize(q);
        q = NULL;
    }
    if (sqlite3_prepare_v2(st->db,
                           "UPDATE runs SET state='cancelled' WHERE batch_id=?1 AND state='queued'",
                           -1, &q, NULL) == SQLITE_OK) {
        sqlite3_bind_text(q, 1, id, -1, SQLITE_TRANSIENT);
        sqlite3_step(q);
    }
    rc = sqlite3_exec(st->db, "COMMIT", NULL, NULL, NULL) == SQLITE_OK ? 0 : -1;
out:
    sqlite3_finalize(q);
    pthread_mutex_unlock(&st->mu);
    return rc;
}

static long tvsim__sqlite_queued(tvsim_serve_store *base)
{
    tvsim__sqlite_store *st = TVSIM__SQ(base);
    long n = -1;
    pthread_mutex_lock(&st->mu);
    sqlite3_reset(st->queued);
    if (sqlite3_step(st->queued) == SQLITE_ROW) n = (long)sqlite3_column_int64(st->queued, 0);
    sqlite3_reset(st->queued);
    pthread_mutex_unlock(&st->mu);
    return n;
}

static long tvsim__sqlite_heartbeat(tvsim_serve_store *base, const tvsim_serve_beat *b)
{
    tvsim__sqlite_store *st = TVSIM__SQ(base);
    double now = tvsim__store_wall_s();
    long requeued = -1;
    sqlite3_stmt *q = NULL;
    pthread_mutex_lock(&st->mu);
    char *held = tvsim__store_held_json(b->held, b->nheld);
    if (!held) goto out;
    if (sqlite3_prepare_v2(st->db,
                           "UPDATE runs SET lease_until=?2 WHERE state='running' AND worker_id=?1 "
                           "AND run_id IN (SELECT value FROM json_each(?3))",
                           -1, &q, NULL) != SQLITE_OK) {
        free(held);
        goto out;
    }
    sqlite3_bind_text(q, 1, base->worker_id, -1, SQLITE_STATIC);
    sqlite3_bind_double(q, 2, now + base->lease_s);
    sqlite3_bind_text(q, 3, held, -1, SQLITE_TRANSIENT);
    free(held);
    if (sqlite3_step(q) != SQLITE_DONE) goto out;
    sqlite3_finalize(q);
    q = NULL;
    if (sqlite3_prepare_v2(
            st->db,
            "INSERT INTO workers(id, host, kind, pid, threads, started_s, last_seen_s, runs_done, "
            "runs_per_s) VALUES(?1, ?2, ?3, ?4, ?5, ?6, ?6, ?7, ?8) ON CONFLICT(id) DO UPDATE SET "
            "last_seen_s=excluded.last_seen_s, threads=excluded.threads, "
            "runs_done=excluded.runs_done, runs_per_s=excluded.runs_per_s",
            -1, &q, NULL) != SQLITE_OK)
        goto out;
    sqlite3_bind_text(q, 1, base->worker_id, -1, SQLITE_STATIC);
    sqlite3_bind_text(q, 2, b->host ? b->host : "", -1, SQLITE_STATIC);
    sqlite3_bind_text(q, 3, base->kind, -1, SQLITE_STATIC);
    sqlite3_bind_int64(q, 4, b->pid);
    sqlite3_bind_int(q, 5, b->threads);
    sqlite3_bind_double(q, 6, now);
    sqlite3_bind_int64(q, 7, b->runs_done);
    sqlite3_bind_double(q, 8, b->runs_per_s);
    if (sqlite3_step(q) != SQLITE_DONE) goto out;
    sqlite3_finalize(q);
    q = NULL;
    if (sqlite3_prepare_v2(st->db,
                           "UPDATE runs SET state='queued', worker_id=NULL, lease_until=NULL "
                           "WHERE state='running' AND lease_until < ?1",
                           -1, &q, NULL) != SQLITE_OK)
        goto out;
    sqlite3_bind_double(q, 1, now);
    if (sqlite3_step(q) == SQLITE_DONE) requeued = (long)sqlite3_changes(st->db);
out:
    sqlite3_finalize(q);
    pthread_mutex_unlock(&st->mu);
    return requeued;
}

static int tvsim__sqlite_goodbye(tvsim_serve_store *base)
{
    tvsim__sqlite_store *st = TVSIM__SQ(base);
    sqlite3_stmt *q = NULL;
    int rc = -1;
    pthread_mutex_lock(&st->mu);
    if (sqlite3_prepare_v2(st->db, "DELETE FROM workers WHERE id=?1", -1, &q, NULL) == SQLITE_OK) {
        sqlite3_bind_text(q, 1, base->worker_id, -1, SQLITE_STATIC);
        rc = sqlite3_step(q) == SQLITE_DONE ? 0 : -1;
    }
    sqlite3_finalize(q);
    pthread_mutex_unlock(&st->mu);
    return rc;
}

static int tvsim__sqlite_workers(tvsim_serve_store *base, double max_age_s,
                                 tvsim_serve_worker_fn fn, void *ctx)
{
    tvsim__sqlite_store *st = TVSIM__SQ(base);
    sqlite3_stmt *q = NULL;
    int rc = -1;
    double now = tvsim__store_wall_s();
    pthread_mutex_lock(&st->mu);
    if (sqlite3_prepare_v2(st->db,
                           "SELECT id, host, kind, threads, runs_done, runs_per_s, last_seen_s "
                           "FROM workers WHERE last_seen_s >= ?1 ORDER BY id",
                           -1, &q, NULL) == SQLITE_OK) {
        sqlite3_bind_double(q, 1, now - max_age_s);
        while (sqlite3_step(q) == SQLITE_ROW)
            fn(ctx, (const char *)sqlite3_column_text(q, 0),
               (const char *)sqlite3_column_text(q, 1), (const char *)sqlite3_column_text(q, 2),
               sqlite3_column_int(q, 3), (long long)sqlite3_column_int64(q, 4),
               sqlite3_column_double(q, 5), now - sqlite3_column_double(q, 6));
        rc = 0;
    }
    sqlite3_finalize(q);
    pthread_mutex_unlock(&st->mu);
    return rc;
}

static int tvsim__sqlite_wait(tvsim_serve_store *base, int timeout_ms)
{
    /* One machine: the process that stores a batch kicks its own workers; another
     * process on the same file (tvsim worker --store sqlite:...) looks every timeout. */
    struct timespec ts = {timeout_ms / 1000, (long)(timeout_ms % 1000) * 1000000L};
    nanosleep(&ts, NULL);
    return tvsim__sqlite_queued(base) > 0;
}

static int tvsim__sqlite_ping(tvsim_serve_store *base)
{
    return tvsim__sqlite_queued(base) >= 0 ? 0 : -1;
}

static long tvsim__sqlite_queued_by(tvsim_serve_store *base, const char *owner)
{
    tvsim__sqlite_store *st = TVSIM__SQ(base);
    long n = -1;
    sqlite3_stmt *q = NULL;
    pthread_mutex_lock(&st->mu);
    if (sqlite3_prepare_v2(st->db,
                           "SELECT count(*) FROM runs r JOIN batches b ON b.id=r.batch_id "
                           "WHERE r.state='queued' AND b.owner=?1",
                           -1, &q, NULL) == SQLITE_OK) {
        sqlite3_bind_text(q, 1, owner, -1, SQLITE_STATIC);
        if (sqlite3_step(q) == SQLITE_ROW) n = (long)sqlite3_column_int64(q, 0);
    }
    sqlite3_finalize(q);
    pthread_mutex_unlock(&st->mu);
    return n;
}

static int tvsim__sqlite_cpu_by(tvsim_serve_store *base, const char *owner, double since_s,
                                double *cpu_s)
{
    tvsim__sqlite_store *st = TVSIM__SQ(base);
    int rc = -1;
    sqlite3_stmt *q = NULL;
    pthread_mutex_lock(&st->mu);
    if (sqlite3_prepare_v2(st->db,
                           "SELECT COALESCE(sum(r.cpu_s), 0) FROM runs r JOIN batches b ON "
                           "b.id=r.batch_id WHERE r.finished_s >= ?2 AND b.owner=?1",
                           -1, &q, NULL) == SQLITE_OK) {
        sqlite3_bind_text(q, 1, owner, -1, SQLITE_STATIC);
        sqlite3_bind_double(q, 2, since_s);
        if (sqlite3_step(q) == SQLITE_ROW) {
            *cpu_s = sqlite3_column_double(q, 0);
            rc = 0;
        }
    }
    sqlite3_finalize(q);
    pthread_mutex_unlock(&st->mu);
    return rc;
}

static int tvsim__sqlite_key_add(tvsim_serve_store *base, const char *name, const char *role,
                                 const char *hash)
{
    tvsim__sqlite_store *st = TVSIM__SQ(base);
    int rc = -1;
    sqlite3_stmt *q = NULL;
    pthread_mutex_lock(&st->mu);
    if (sqlite3_prepare_v2(st->db,
                           "INSERT INTO api_keys(name, role, hash, created_s) VALUES(?1, ?2, ?3, "
                           "?4)",
                           -1, &q, NULL) == SQLITE_OK) {
        sqlite3_bind_text(q, 1, name, -1, SQLITE_STATIC);
        sqlite3_bind_text(q, 2, role, -1, SQLITE_STATIC);
        sqlite3_bind_text(q, 3, hash, -1, SQLITE_STATIC);
        sqlite3_bind_double(q, 4, tvsim__store_wall_s());
        int s = sqlite3_step(q);
        rc = s == SQLITE_DONE ? 0 : s == SQLITE_CONSTRAINT ? 1 : -1;
    }
    sqlite3_finalize(q);
    pthread_mutex_unlock(&st->mu);
    return rc;
}

static int tvsim__sqlite_key_revoke(tvsim_serve_store *base, const char *name)
{
    tvsim__sqlite_store *st = TVSIM__SQ(base);
    int rc = -1;
    sqlite3_stmt *q = NULL;
    pthread_mutex_lock(&st->mu);
    if (sqlite3_prepare_v2(st->db,
                           "UPDATE api_keys SET revoked_s=?2 WHERE name=?1 AND revoked_s IS NULL",
                           -1, &q, NULL) == SQLITE_OK) {
        sqlite3_bind_text(q, 1, name, -1, SQLITE_STATIC);
        sqlite3_bind_double(q, 2, tvsim__store_wall_s());
        if (sqlite3_step(q) == SQLITE_DONE) rc = sqlite3_changes(st->db) > 0 ? 0 : 1;
    }
    sqlite3_finalize(q);
    pthread_mutex_unlock(&st->mu);
    return rc;
}

static void tvsim__sqlite_key_row(sqlite3_stmt *q, tvsim_serve_key *k)
{
    memset(k, 0, sizeof *k);
    const unsigned char *name = sqlite3_column_text(q, 0), *role = sqlite3_column_text(q, 1);
    snprintf(k->name, sizeof k->name, "%s", name ? (const char *)name : "");
    snprintf(k->role, sizeof k->role, "%s", role ? (const char *)role : "");
    k->created_s = sqlite3_column_double(q, 2);
    k->revoked_s = sqlite3_column_type(q, 3) == SQLITE_NULL ? 0 : sqlite3_column_double(q, 3);
}

static int tvsim__sqlite_keys(tvsim_serve_store *base, tvsim_serve_key_fn fn, void *ctx)
{
    tvsim__sqlite_store *st = TVSIM__SQ(base);
    int rc = -1;
    sqlite3_stmt *q = NULL;
    tvsim_serve_key *keys = NULL;
    size_t n = 0, cap = 0;
    pthread_mutex_lock(&st->mu);
    if (sqlite3_prepare_v2(st->db,
                           "SELECT name, role, created_s, revoked_s FROM api_keys ORDER BY id", -1,
                           &q, NULL) == SQLITE_OK) {
        int s;
        rc = 0;
        while ((s = sqlite3_step(q)) == SQLITE_ROW) {
            if (n == cap) {
                size_t nc = cap ? cap * 2 : 16;
                tvsim_serve_key *k = realloc(keys, nc * sizeof *k);
                if (!k) {
                    rc = -1;
                    break;
                }
                keys = k;
                cap = nc;
            }
            tvsim__sqlite_key_row(q, &keys[n++]);
        }
        if (rc == 0 && s != SQLITE_DONE) rc = -1;
    }
    sqlite3_finalize(q);
    pthread_mutex_unlock(&st->mu);
    /* Outside the lock: the callback may call the store. */
    for (size_t i = 0; rc == 0 && i < n; i++)
        fn(ctx, &keys[i]);
    free(keys);
    return rc;
}

static int tvsim__sqlite_key_find(tvsim_serve_store *base, const char *hash, tvsim_serve_key *out,
                                  long *active)
{
    tvsim__sqlite_store *st = TVSIM__SQ(base);
    int rc = -1;
    sqlite3_stmt *q = NULL;
    pthread_mutex_lock(&st->mu);
    if (sqlite3_prepare_v2(st->db, "SELECT count(*) FROM api_keys WHERE revoked_s IS NULL", -1, &q,
                           NULL) != SQLITE_OK ||
        sqlite3_step(q) != SQLITE_ROW)
        goto out;
    *active = (long)sqlite3_column_int64(q, 0);
    sqlite3_finalize(q);
    q = NULL;
    rc = 1;
    if (!hash) goto out;
    if (sqlite3_prepare_v2(st->db,
                           "SELECT name, role, created_s, revoked_s FROM api_keys WHERE hash=?1 "
                           "AND revoked_s IS NULL",
                           -1, &q, NULL) != SQLITE_OK) {
        rc = -1;
        goto out;
    }
    sqlite3_bind_text(q, 1, hash, -1, SQLITE_STATIC);
    int s = sqlite3_step(q);
    if (s == SQLITE_ROW) {
        tvsim__sqlite_key_row(q, out);
        rc = 0;
    } else if (s != SQLITE_DONE) {
        rc = -1;
    }
out:
    sqlite3_finalize(q);
    pthread_mutex_unlock(&st->mu);
    return rc;
}

static const tvsim__store_ops tvsim__sqlite_ops = {
    "sqlite",
    tvsim__sqlite_close,
    tvsim__sqlite_recover,
    tvsim__sqlite_batch_create,
    tvsim__sqlite_claim_many,
    tvsim__sqlite_run_check,
    tvsim__sqlite_finish_many,
    tvsim__sqlite_unclaim,
    tvsim__sqlite_status,
    tvsim__sqlite_results,
    tvsim__sqlite_cancel,
    tvsim__sqlite_queued,
    tvsim__sqlite_heartbeat,
    tvsim__sqlite_goodbye,
    tvsim__sqlite_workers,
    tvsim__sqlite_wait,
    tvsim__sqlite_ping,
    tvsim__sqlite_queued_by,
    tvsim__sqlite_cpu_by,
    tvsim__sqlite_key_add,
    tvsim__sqlite_key_revoke,
    tvsim__sqlite_keys,
    tvsim__sqlite_key_find,
};

/* PRAGMA quick_check (SQLite's O(N) check of pages, records and indexes, without
 * the index-to-table cross-check of integrity_check). A file that fails it is not
 * trusted for anything: a damaged page can make a stored batch look absent, so the
 * store reports itself broken instead of answering 404 (issue 11, finding 7).
 * Returns 1 and fills base.broken when the file is damaged or not a database. */
static int tvsim__sqlite_integrity(tvsim__sqlite_store *st, const char *path)
{
    sqlite3_stmt *q = NULL;
    char first[200] = "";
    int rows = 0, rc = sqlite3_prepare_v2(st->db, "PRAGMA quick_check(5)", -1, &q, NULL);
    if (rc == SQLITE_OK) {
        while ((rc = sqlite3_step(q)) == SQLITE_ROW) {
            const char *line = (const char *)sqlite3_column_text(q, 0);
            if (rows++ == 0) snprintf(first, sizeof first, "%s", line ? line : "?");
        }
        if (rc == SQLITE_DONE) rc = SQLITE_OK;
    }
    const char *why = rc != SQLITE_OK ? sqlite3_errmsg(st->db) : NULL;
    if (rc == SQLITE_OK && rows == 1 && !strcmp(first, "ok")) {
        sqlite3_finalize(q);
        return 0;
    }
    snprintf(st->base.broken, sizeof st->base.broken,
             "%.160s failed its integrity check (%.120s); restore it from a backup "
             "(docs/deploy.md) or move it away to start a new one",
             path, why ? why : first);
    sqlite3_finalize(q);
    return 1;
}

int tvsim__store_sqlite_open(const char *path, const tvsim_serve_store_config *cfg,
                             tvsim_serve_store **out, char *err, size_t err_cap)
{
    *out = NULL;
    /* The default file lives in the data directory, which is created on demand. */
    if (!cfg->uri || !cfg->uri[0]) {
        const char *dir = cfg->data_dir ? cfg->data_dir : ".";
        if (mkdir(dir, 0755) != 0 && errno != EEXIST) {
            snprintf(err, err_cap, "cannot create data directory %s: %s", dir, strerror(errno));
            return -1;
        }
    }
    tvsim__sqlite_store *st = calloc(1, sizeof *st);
    if (!st) {
        snprintf(err, err_cap, "out of memory");
        return -1;
    }
    tvsim__store_base_init(&st->base, &tvsim__sqlite_ops, cfg);
    pthread_mutex_init(&st->mu, NULL);
    int flags = SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE | SQLITE_OPEN_FULLMUTEX;
    if (sqlite3_open_v2(path, &st->db, flags, NULL) != SQLITE_OK) {
        snprintf(err, err_cap, "cannot open %s: %s", path, sqlite3_errmsg(st->db));
        tvsim__sqlite_close(&st->base);
        return -1;
    }
    sqlite3_busy_timeout(st->db, 5000);
    if (tvsim__sqlite_integrity(st, path)) {
        /* Opened but unusable: the server runs its live sessions and answers 503. */
        fprintf(stderr, "tvsim: job store %s\n", st->base.broken);
        *out = &st->base;
        return 0;
    }
    char *msg = NULL;
    if (sqlite3_exec(st->db, "PRAGMA journal_mode=WAL; PRAGMA synchronous=NORMAL;", NULL, NULL,
                     &msg) != SQLITE_OK) {
        snprintf(err, err_cap, "cannot set up %s: %s", path, msg ? msg : "?");
        sqlite3_free(msg);
        tvsim__sqlite_close(&st->base);
        return -1;
    }
    char why[400];
    if (tvsim__sqlite_migrate(st, why, sizeof why)) {
        snprintf(err, err_cap, "%s: %s", path, why);
        tvsim__sqlite_close(&st->base);
        return -1;
    }
    if (tvsim__store_prepare(st,
                             "UPDATE runs SET state='running', worker_id=?2, lease_until=?3, "
                             "attempts=attempts+1 WHERE run_id IN (SELECT run_id FROM runs WHERE "
                             "state='queued' ORDER BY run_id LIMIT ?1) "
                             "RETURNING run_id, batch_id, idx, scenario",
                             &st->claim_many) ||
        tvsim__store_prepare(
            st,
            "UPDATE runs SET state=?2, result=?3, error=?4, lease_until=NULL, cpu_s=?5, "
            "finished_s=?6 "
            "WHERE run_id=?1 AND state='running'",
            &st->finish) ||
        tvsim__store_prepare(st,
                             "UPDATE runs SET state='queued', worker_id=NULL, lease_until=NULL "
                             "WHERE run_id=?1 AND state='running'",
                             &st->unclaim) ||
        tvsim__store_prepare(st, "SELECT options FROM batches WHERE id=?1", &st->opts) ||
        tvsim__store_prepare(st, "SELECT count(*) FROM runs WHERE state='queued'", &st->queued) ||
        tvsim__store_prepare(st,
                             "SELECT r.state, r.worker_id, b.cancelled FROM runs r JOIN batches "
                             "b ON b.id=r.batch_id WHERE r.run_id=?1",
                             &st->check)) {
        snprintf(err, err_cap, "cannot prepare statements: %s", sqlite3_errmsg(st->db));
        tvsim__sqlite_close(&st->base);
        return -1;
    }
    *out = &st->base;
    return 0;
}
