/* The batch job store: accepted batches, their runs and results.
 *
 * One interface, two backends with the same schema and semantics (docs/deploy.md):
 * embedded SQLite (serve_store_sqlite.c, the default: DATA_DIR/tvsim.db) and a shared
 * PostgreSQL (serve_store_pg.c, when the build found libpq). A store URI picks one:
 * "sqlite:PATH" or "postgresql://user@host:port/db".
 *
 * Claims lease runs to a worker id (this process) until now + lease; the process
 * extends its leases with heartbeat(), and heartbeat() also puts runs whose lease
 * expired (a worker that died) back in the queue. A run's result is a pure function
 * of its scenario, and finish() only writes a run that is still 'running', so a
 * result is stored once whoever computed it. Every function is thread-safe.
 *
 * Return codes: 0 (or a count) on success, TVSIM_SERVE_STORE_EUNAVAIL when the store
 * cannot be reached (REST answers 503), another negative value on other errors.
 */
#ifndef TVSIM_SERVE_STORE_H
#define TVSIM_SERVE_STORE_H

#include <stddef.h>

#define TVSIM_SERVE_STORE_EFAIL    (-1) /* the store refused or failed the operation */
#define TVSIM_SERVE_STORE_EUNAVAIL (-2) /* the store is unreachable (try again later) */

#define TVSIM_SERVE_STORE_SCHEMA_VERSION 5

typedef struct tvsim_serve_store tvsim_serve_store;

typedef struct tvsim_serve_store_config {
    const char *uri;       /* "sqlite:PATH", "postgresql://..."; NULL or "": data_dir's file */
    const char *data_dir;  /* for the default SQLite file (DATA_DIR/tvsim.db) */
    const char *worker_id; /* who holds this process's leases (unique per process) */
    const char *kind;      /* "serve" or "worker", shown in the worker list */
    double lease_s;        /* a claim is held this long without a heartbeat */
    int connections;       /* PostgreSQL: connections kept open (>= 1) */
} tvsim_serve_store_config;

/* Opens the store named by cfg and runs its migrations (to SCHEMA_VERSION). On failure
 * writes a sentence into err. */
int tvsim_serve_store_open_config(const tvsim_serve_store_config *cfg, tvsim_serve_store **out,
                                  char *err, size_t err_cap);
/* Opens (creating) dir/tvsim.db, with this process's defaults. */
int tvsim_serve_store_open(const char *dir, tvsim_serve_store **out, char *err, size_t err_cap);
void tvsim_serve_store_close(tvsim_serve_store *st);
/* "sqlite" or "postgresql". */
const char *tvsim_serve_store_backend(const tvsim_serve_store *st);
/* 1 when the backend was built in ("postgresql" needs libpq). */
int tvsim_serve_store_backend_available(const char *backend);
/* This process's id in the store (who holds its leases). */
const char *tvsim_serve_store_worker_id(const tvsim_serve_store *st);
/* The URI shown to people: the password, if any, replaced by "***". */
void tvsim_serve_store_describe(const tvsim_serve_store *st, char *out, size_t cap);

/* At the start of the one process of an embedded store: runs left 'running' go back
 * to 'queued' (a shared store leaves that to the leases). Returns how many, or < 0. */
long tvsim_serve_store_recover(tvsim_serve_store *st);

/* Stores a batch and its n runs (scenario JSON and the varied parameters as JSON
 * per run) in one transaction, and wakes the workers. options is the run-options
 * JSON; owner the name of the API key that created it (NULL or "": none). 0 on
 * success. */
int tvsim_serve_store_batch_create(tvsim_serve_store *st, const char *id, const char *options,
                                   const char *owner, size_t n, char *const *scenarios,
                                   char *const *params);

typedef struct tvsim_serve_claim {
    long long run_id;
    char batch_id[48];
    long idx;
    char *scenario; /* malloc'd */
    char *options;  /* malloc'd */
} tvsim_serve_claim;

/* Claims (leases) up to max of the oldest queued runs in one transaction. Returns how
 * many, or < 0 on error. */
int tvsim_serve_store_claim_many(tvsim_serve_store *st, tvsim_serve_claim *out, int max);
/* Claims one run: 1 when claimed, 0 when none, < 0 on error. */
int tvsim_serve_store_claim(tvsim_serve_store *st, tvsim_serve_claim *out);
void tvsim_serve_claim_free(tvsim_serve_claim *c);

/* Just before a claimed run starts: 1 to run it; 0 when its batch was cancelled (the
 * run is then marked cancelled) or the lease was lost; < 0 on error. */
int tvsim_serve_store_run_check(tvsim_serve_store *st, const tvsim_serve_claim *c);

typedef struct tvsim_serve_outcome {
    long long run_id;
    int ok;
    const char *result; /* JSON, when ok */
    const char *error;  /* sentence, when not */
    double cpu_s;       /* CPU seconds the run took (charged to its batch's owner) */
} tvsim_serve_outcome;

/* Records several outcomes in one transaction; a run no longer 'running' keeps what
 * it has (stored once). */
int tvsim_serve_store_finish_many(tvsim_serve_store *st, const tvsim_serve_outcome *o, int n);
/* Records a claimed run's outcome (ok: result JSON; else error sentence). */
int tvsim_serve_store_finish(tvsim_serve_store *st, long long run_id, int ok, const char *result,
                             const char *error);
/* Puts a claimed run back (shutdown before it started) and wakes the workers. */
int tvsim_serve_store_unclaim(tvsim_serve_store *st, long long run_id);
/* Stops holding a claimed run whose result could not be stored: its lease expires. */
void tvsim_serve_store_release(tvsim_serve_store *st, long long run_id);

typedef struct tvsim_serve_batch_status {
    char state[16]; /* queued, running, done, cancelling, cancelled */
    long total, queued, running, done, failed, cancelled;
    double created_s; /* Unix time */
    char owner[72];   /* the API key name that created it, "" when none */
} tvsim_serve_batch_status;

/* 0 when found, 1 when no such batch, < 0 on error. */
int tvsim_serve_store_status(tvsim_serve_store *st, const char *id, tvsim_serve_batch_status *out);

/* Calls fn for each run of a batch in index order; state is queued/running/done/
 * failed/cancelled; result or error may be NULL. Returns 0, 1 if no batch, < 0. */
typedef void (*tvsim_serve_store_row_fn)(void *ctx, long idx, const char *state, const char *params,
                                         const char *result, const char *error);
int tvsim_serve_store_results(tvsim_serve_store *st, const char *id, int only_failed,
                              tvsim_serve_store_row_fn fn, void *ctx);

/* Cancels the queued runs of a batch (claimed ones are cancelled by run_check).
 * 0 ok, 1 no such batch, 2 already finished, < 0 on error. */
int tvsim_serve_store_cancel(tvsim_serve_store *st, const char *id);

/* Runs waiting to be claimed, store-wide; < 0 on error. */
long tvsim_serve_store_queued(tvsim_serve_store *st);

typedef struct tvsim_serve_beat {
    const char *host;
    long pid;
    int threads;
    long long runs_done; /* since the process started */
    double runs_per_s;   /* over the last minute (or since start, when shorter) */
    /* Filled in by the store: the runs this process holds (claimed, not yet finished
     * or put back). Only their leases are extended: a claim whose answer was lost
     * with the connection expires instead of being held forever. */
    const long long *held;
    int nheld;
} tvsim_serve_beat;

/* Extends this process's leases, records it in the worker list, and puts runs whose
 * lease expired back in the queue (returns how many, or < 0). */
long tvsim_serve_store_heartbeat(tvsim_serve_store *st, const tvsim_serve_beat *b);
/* Removes this process from the worker list (clean exit). */
int tvsim_serve_store_goodbye(tvsim_serve_store *st);

typedef void (*tvsim_serve_worker_fn)(void *ctx, const char *id, const char *host, const char *kind,
                                      int threads, long long runs_done, double runs_per_s,
                                      double age_s);
/* The processes seen within max_age_s (age_s: since their last heartbeat). */
int tvsim_serve_store_workers(tvsim_serve_store *st, double max_age_s, tvsim_serve_worker_fn fn,
                              void *ctx);

/* Waits up to timeout_ms for new work (a batch created, a run put back: LISTEN/NOTIFY
 * on PostgreSQL; the embedded store has one process, which is told directly).
 * 1 when woken, 0 on timeout, < 0 when the store is unreachable. */
int tvsim_serve_store_wait(tvsim_serve_store *st, int timeout_ms);

/* Why the store cannot be used at all, or NULL when it can: a file whose integrity
 * check (SQLite's PRAGMA quick_check) failed at open. The server still starts (live
 * sessions need no store); every store operation then answers
 * TVSIM_SERVE_STORE_EUNAVAIL, REST answers 503 with this reason, and
 * /api/v1/health reports it. */
const char *tvsim_serve_store_broken(const tvsim_serve_store *st);

/* 0 when the store answers, < 0 otherwise. */
int tvsim_serve_store_ping(tvsim_serve_store *st);

/* Runs waiting to be claimed in the batches of one owner (an API key name). */
long tvsim_serve_store_queued_by(tvsim_serve_store *st, const char *owner);
/* CPU seconds of the batch runs of one owner that finished at or after since_s (Unix
 * time), whichever process ran them: 0 with *cpu_s set, < 0 on error. */
int tvsim_serve_store_cpu_by(tvsim_serve_store *st, const char *owner, double since_s,
                             double *cpu_s);

/* API keys (docs/security.md): only the SHA-256 of a key is stored, as 64 lowercase
 * hex digits. A name has at most one active key; revoked keys stay listed. */
#define TVSIM_SERVE_KEY_NAME_MAX 64

typedef struct tvsim_serve_key {
    char name[TVSIM_SERVE_KEY_NAME_MAX + 1];
    char role[16];    /* viewer, runner or admin */
    double created_s; /* Unix time */
    double revoked_s; /* Unix time, 0 while active */
} tvsim_serve_key;

/* Adds a key: 0 on success, 1 when name already has an active key, < 0 on error. */
int tvsim_serve_store_key_add(tvsim_serve_store *st, const char *name, const char *role,
                              const char *hash_hex);
/* Revokes name's active key: 0 on success, 1 when it has none, < 0 on error. */
int tvsim_serve_store_key_revoke(tvsim_serve_store *st, const char *name);
/* Calls fn for every key, oldest first. 0, or < 0 on error. */
typedef void (*tvsim_serve_key_fn)(void *ctx, const tvsim_serve_key *k);
int tvsim_serve_store_keys(tvsim_serve_store *st, tvsim_serve_key_fn fn, void *ctx);
/* The active key with this hash (hash_hex NULL: none looked up): 0 found (out filled),
 * 1 not found or revoked, < 0 on error. *active gets how many keys are active. */
int tvsim_serve_store_key_find(tvsim_serve_store *st, const char *hash_hex, tvsim_serve_key *out,
                               long *active);

#endif /* TVSIM_SERVE_STORE_H */
