/* The in-process server the WebSocket and REST harnesses share (fuzz_server.h). */
#include "fuzz_server.h"

#include <stdio.h>
#include <stdlib.h>
#include <unistd.h>

#ifndef TVSIM_FUZZ_SOURCE_DIR
#define TVSIM_FUZZ_SOURCE_DIR "."
#endif

tvsim__serve_server *fuzz_server_new(void)
{
    tvsim__serve_server *srv = calloc(1, sizeof *srv);
    if (!srv) abort();
    tvsim__serve_default_options(&srv->opt);
    tvsim_serve_options *o = &srv->opt;
    o->quiet = 1;
    snprintf(o->scenarios_dir, sizeof o->scenarios_dir, "%s/scenarios", TVSIM_FUZZ_SOURCE_DIR);
    snprintf(o->web_dir, sizeof o->web_dir, "%s/web", TVSIM_FUZZ_SOURCE_DIR);
    snprintf(o->audit_log, sizeof o->audit_log, "/dev/null");
    snprintf(o->public_url, sizeof o->public_url, "ws://127.0.0.1:8080/ws");
    return srv;
}

void fuzz_server_start(tvsim__serve_server *srv, const char *harness, int with_agent)
{
    tvsim_serve_options *o = &srv->opt;
    const char *tmp = getenv("TMPDIR");
    snprintf(o->data_dir, sizeof o->data_dir, "%s/tvsim-%s.XXXXXX", tmp && tmp[0] ? tmp : "/tmp",
             harness);
    if (!mkdtemp(o->data_dir)) abort();
    pthread_mutex_init(&srv->mail_mu, NULL);
    srv->nbuckets = 64;
    srv->buckets = calloc(srv->nbuckets, sizeof *srv->buckets);
    if (!srv->buckets) abort();
    srv->started_wall_s = tvsim__serve_wall_s();
    char *real = realpath(o->web_dir, NULL);
    if (real) {
        snprintf(srv->web_root, sizeof srv->web_root, "%s", real);
        free(real);
    }
    tvsim_serve_store_config scfg = {"", o->data_dir, NULL, "serve", o->lease_s, 1};
    char err[600];
    if (tvsim_serve_store_open_config(&scfg, &srv->store, err, sizeof err)) {
        fprintf(stderr, "%s: %s\n", harness, err);
        abort();
    }
    if (tvsim__serve_auth_start(srv)) abort();
    if (tvsim__serve_pool_start(srv, o->workers, &srv->pool)) abort();
    if (with_agent && tvsim__serve_agent_start(srv)) abort();
}

void fuzz_server_free(tvsim__serve_server *srv, int with_agent)
{
    if (!srv) return;
    tvsim__serve_pool_stop(srv->pool);
    if (with_agent) {
        tvsim__serve_agent_stop(srv);
        tvsim__serve_report_stop(srv); /* GET /api/v1/report made its state */
        tvsim__serve_ws_drain_mailbox(srv);
    }
    tvsim__serve_pool_free(srv->pool);
    tvsim__serve_auth_stop(srv);
    tvsim_serve_store_close(srv->store);
    free(srv->buckets);
    free(srv->dirty);
    pthread_mutex_destroy(&srv->mail_mu);
    char path[PATH_MAX + 32];
    static const char *const files[] = {"tvsim.db", "tvsim.db-wal", "tvsim.db-shm",
                                        "tvsim.db-journal"};
    for (size_t i = 0; i < sizeof files / sizeof files[0]; i++) {
        snprintf(path, sizeof path, "%s/%s", srv->opt.data_dir, files[i]);
        unlink(path);
    }
    rmdir(srv->opt.data_dir);
    free(srv);
}
