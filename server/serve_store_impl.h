/* The job store's backends (serve_store_sqlite.c, serve_store_pg.c) behind the
 * dispatch in serve_store.c. Not a public API. */
#ifndef TVSIM_SERVE_STORE_IMPL_H
#define TVSIM_SERVE_STORE_IMPL_H

#include "serve_store.h"

#include <pthread.h>

typedef struct tvsim__store_ops {
    const char *backend;
    void (*close)(tvsim_serve_store *st);
    long (*recover)(tvsim_serve_store *st);
    int (*batch_create)(tvsim_serve_store *st, const char *id, const char *options,
                        const char *owner, size_t n, char *const *scenarios, char *const *params);
    int (*claim_many)(tvsim_serve_store *st, tvsim_serve_claim *out, int max);
    int (*run_check)(tvsim_serve_store *st, const tvsim_serve_claim *c);
    int (*finish_many)(tvsim_serve_store *st, const tvsim_serve_outcome *o, int n);
    int (*unclaim)(tvsim_serve_store *st, long long run_id);
    int (*status)(tvsim_serve_store *st, const char *id, tvsim_serve_batch_status *out);
    int (*results)(tvsim_serve_store *st, const char *id, int only_failed,
                   tvsim_serve_store_row_fn fn, void *ctx);
    int (*cancel)(tvsim_serve_store *st, const char *id);
    long (*queued)(tvsim_serve_store *st);
    long (*heartbeat)(tvsim_serve_store *st, const tvsim_serve_beat *b);
    int (*goodbye)(tvsim_serve_store *st);
    int (*workers)(tvsim_serve_store *st, double max_age_s, tvsim_serve_worker_fn fn, void *ctx);
    int (*wait)(tvsim_serve_store *st, int timeout_ms);
    int (*ping)(tvsim_serve_store *st);
    long (*queued_by)(tvsim_serve_store *st, const char *owner);
    int (*cpu_by)(tvsim_serve_store *st, const char *owner, double since_s, double *cpu_s);
    int (*key_add)(tvsim_serve_store *st, const char *name, const char *role, const char *hash);
    int (*key_revoke)(tvsim_serve_store *st, const char *name);
    int (*keys)(tvsim_serve_store *st, tvsim_serve_key_fn fn, void *ctx);
    int (*key_find)(tvsim_serve_store *st, const char *hash, tvsim_serve_key *out, long *active);
} tvsim__store_ops;

/* Every backend's store starts with this. */
struct tvsim_serve_store {
    const tvsim__store_ops *ops;
    char worker_id[96];
    char kind[16];
    char shown_uri[512];
    double lease_s;
    int connections;
    /* Runs claimed by this process and not yet finished or put back (held_mu). */
    pthread_mutex_t held_mu;
    long long *held;
    int nheld, held_cap;
    /* Why the store cannot be used at all ("" = usable): set once at open when its
     * integrity check fails. Every operation then answers EUNAVAIL (REST: 503). */
    char broken[400];
};

void tvsim__store_base_init(tvsim_serve_store *st, const tvsim__store_ops *ops,
                            const tvsim_serve_store_config *cfg);

/* The held runs as a JSON array ("[1,2,3]"), malloc'd; NULL when out of memory. */
char *tvsim__store_held_json(const long long *held, int n);

/* Both backends' status state from the counts (docs/rest.md). */
void tvsim__store_state(tvsim_serve_batch_status *s, int cancelled);

/* Opens a backend; uri is what follows "sqlite:" (a path), or a libpq URI. */
int tvsim__store_sqlite_open(const char *path, const tvsim_serve_store_config *cfg,
                             tvsim_serve_store **out, char *err, size_t err_cap);
int tvsim__store_pg_open(const char *uri, const tvsim_serve_store_config *cfg,
                         tvsim_serve_store **out, char *err, size_t err_cap);
int tvsim__store_pg_available(void);

double tvsim__store_wall_s(void);

#endif /* TVSIM_SERVE_STORE_IMPL_H */
