/* The in-process server the WebSocket and REST harnesses share (tests/fuzz/README.md):
 * no sockets, a SQLite store in a temporary directory, the bundled scenarios and web/. */
#ifndef TVSIM_FUZZ_SERVER_H
#define TVSIM_FUZZ_SERVER_H

#include "serve_internal.h"

/* A server with the default options plus those every harness needs (quiet, the
 * source tree's scenarios and web, no audit log). The caller sets its own budgets
 * in ->opt, then calls fuzz_server_start. Aborts when out of memory. */
tvsim__serve_server *fuzz_server_new(void);

/* Opens the store in a new temporary directory named after the harness, starts
 * auth, a pool of opt.workers threads (0: the harness ticks sessions itself) and,
 * when with_agent, the store agent. Aborts, saying why, on failure. */
void fuzz_server_start(tvsim__serve_server *srv, const char *harness, int with_agent);

/* Stops everything fuzz_server_start started, frees srv and removes its directory. */
void fuzz_server_free(tvsim__serve_server *srv, int with_agent);

#endif
