/* libFuzzer harness: the WebSocket message handler of tvsim.v1
 * (tvsim__serve_ws_handle_message, server/serve_requests.c) on an in-process server
 * (tests/fuzz/README.md): the registry, a pool without threads (the harness ticks
 * due sessions itself), a SQLite store in a temporary directory, and two
 * connections without sockets whose replies stay queued for the harness to read.
 *
 * The input is a sequence of messages separated by NUL bytes (JSON text never
 * holds one); a message starting with "B:" goes to the second connection, so
 * attach, share, tokens and watchers get explored across connections. Session ids
 * and tokens are random, so "$S0".."$S7" in a message stand for the id of the
 * input's first..eighth created session and "$T0".."$T7" for its token. After each
 * message the due sessions tick, the workers' mailbox is drained and the
 * subscriptions' frames are built, as the service thread would. Asserted (a trap
 * when not): every reply and frame is one JSON object with a string "type"; every
 * reply to a message whose "id" the protocol accepts carries that id. Sessions are
 * bounded (4 on the server, 3 per connection, 500 solver steps a tick) so a run
 * stays fast; everything is freed after each input (LeakSanitizer checks it). */
#include "fuzz_server.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#ifndef TVSIM_FUZZ_SOURCE_DIR
#define TVSIM_FUZZ_SOURCE_DIR "."
#endif

#define FUZZ_MAX_MESSAGES 64 /* messages per input (the rest is ignored) */

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);
int LLVMFuzzerInitialize(int *argc, char ***argv);

#define FUZZ_MAX_IDS 8 /* sessions whose id and token $Sn and $Tn name */

static tvsim__serve_server *g_srv;
/* This input's created sessions, in order (for $Sn and $Tn). */
static char g_ids[FUZZ_MAX_IDS][TVSIM__SERVE_ID_LEN], g_tokens[FUZZ_MAX_IDS][TVSIM__SERVE_ID_LEN];
static int g_nids;
/* The ids of the requests each connection sent. An ack applied at the next
 * tick comes after the frames before it (docs/protocol.md), so it may come
 * with a later request's reply: it must echo an id its connection sent. */
static cJSON *g_sent[2][FUZZ_MAX_MESSAGES];
static int g_nsent[2];
static int g_trace; /* TVSIM_FUZZ_TRACE=1: print every message and reply */

static void fuzz_fail(const char *what, const char *text, size_t len)
{
    fprintf(stderr, "fuzz_ws: %s: %.*s\n", what, (int)(len > 2000 ? 2000 : len), text);
    __builtin_trap();
}

static void fuzz_teardown(void)
{
    fuzz_server_free(g_srv, 0);
    g_srv = NULL;
}

int LLVMFuzzerInitialize(int *argc, char ***argv)
{
    (void)argc;
    (void)argv;
    tvsim__serve_server *srv = fuzz_server_new();
    tvsim_serve_options *o = &srv->opt;
    o->workers = 0;
    o->batch_workers = 0;
    o->max_sessions = 4;
    o->max_conn_sessions = 3;
    o->max_sessions_per_addr = 4;
    o->key_max_sessions = 4;
    o->ring_frames = 8;
    o->ring_samples = 512;
    o->max_tick_steps = 500;
    o->max_out_messages = 256;
    o->max_msg_rate_hz = 1e9; /* the rate limit is time-dependent: out of the way */
    o->msg_burst = 1e9;
    o->grace_s = 0; /* orphans go at the housekeeping after each input */
    fuzz_server_start(srv, "fuzz-ws", 0);
    g_trace = getenv("TVSIM_FUZZ_TRACE") != NULL;
    g_srv = srv;
    atexit(fuzz_teardown);
    return 0;
}

/* The id a reply to this message must carry, as the protocol accepts it
 * (docs/protocol.md: a finite number, or a string of at most 64 characters), or
 * NULL when it has none (then no reply need carry one). */
static cJSON *fuzz_request_id(const char *text, size_t len, cJSON **doc)
{
    *doc = NULL;
    if (!tvsim__serve_utf8_valid((const unsigned char *)text, len)) return NULL;
    cJSON *m = tvsim__serve_parse_one(text, len);
    if (!cJSON_IsObject(m)) {
        cJSON_Delete(m);
        return NULL;
    }
    *doc = m;
    cJSON *id = cJSON_GetObjectItemCaseSensitive(m, "id");
    if (cJSON_IsNumber(id) && isfinite(id->valuedouble)) return id;
    if (cJSON_IsString(id) && strlen(id->valuestring) <= 64) return id;
    return NULL;
}

/* Every message to a client is one JSON object with a string type. */
static cJSON *fuzz_check_json(const char *text, size_t len)
{
    cJSON *m = tvsim__serve_parse_one(text, len);
    if (!cJSON_IsObject(m)) fuzz_fail("a reply that is not one JSON object", text, len);
    if (!cJSON_IsString(cJSON_GetObjectItemCaseSensitive(m, "type")))
        fuzz_fail("a reply without a string type", text, len);
    return m;
}

/* Whether id is one that connection `which` sent. */
static int fuzz_sent_id(int which, const cJSON *id)
{
    for (int k = 0; k < g_nsent[which]; k++)
        if (cJSON_Compare(id, g_sent[which][k], 1)) return 1;
    return 0;
}

/* Takes every queued reply of c (connection `which`); with want_id, each must
 * echo it or an earlier request's id (a deferred ack). */
static void fuzz_take_replies(tvsim__serve_conn *c, int which, const cJSON *want_id)
{
    while (c->out_head) {
        tvsim__serve_msg *m = c->out_head;
        c->out_head = m->next;
        if (!c->out_head) c->out_tail = NULL;
        c->nout--;
        const char *text = (const char *)m->data + LWS_PRE;
        if (g_trace) fprintf(stderr, "  <- %.*s\n", (int)(m->len > 300 ? 300 : m->len), text);
        cJSON *reply = fuzz_check_json(text, m->len);
        const cJSON *type = cJSON_GetObjectItemCaseSensitive(reply, "type");
        if (!strcmp(type->valuestring, "created") && g_nids < FUZZ_MAX_IDS) {
            const cJSON *sid = cJSON_GetObjectItemCaseSensitive(reply, "session");
            const cJSON *tok = cJSON_GetObjectItemCaseSensitive(reply, "token");
            if (!cJSON_IsString(sid) || !cJSON_IsString(tok))
                fuzz_fail("a created reply without session and token", text, m->len);
            snprintf(g_ids[g_nids], sizeof g_ids[0], "%s", sid->valuestring);
            snprintf(g_tokens[g_nids], sizeof g_tokens[0], "%s", tok->valuestring);
            g_nids++;
        }
        /* Messages of the session's own (its events, and a close the server
         * makes) carry no id; held until the frames before them are sent,
         * they may come after any request. */
        const cJSON *id = cJSON_GetObjectItemCaseSensitive(reply, "id");
        int unasked =
            !id && (!strcmp(type->valuestring, "event") || !strcmp(type->valuestring, "closed"));
        if (want_id && !unasked) {
            if (!id || !(cJSON_Compare(id, want_id, 1) || fuzz_sent_id(which, id)))
                fuzz_fail("a reply without the request's id", text, m->len);
        }
        cJSON_Delete(reply);
        free(m);
    }
}

/* Builds the frames that are ready, as the writeable callback would; 1 when the
 * connection is cut off (a "disconnect" subscriber fell behind). */
static int fuzz_take_frames(tvsim__serve_conn *c)
{
    int64_t now = tvsim__serve_mono_ns();
    int passes = c->nready;
    for (int i = 0; i < passes && c->ready_head; i++) {
        tvsim__serve_sub *u = tvsim__serve_sub_pop_ready(c);
        tvsim__serve_buf b;
        int64_t w = -1;
        int r = tvsim__serve_frame_build(u, &b, now, &w);
        if (r == TVSIM__FRAME_CUT) return 1;
        if (r == TVSIM__FRAME_READY) {
            if (w == 0) tvsim__serve_sub_ready(u);
            if (g_trace && u->encoding == TVSIM__ENC_JSON)
                fprintf(stderr, "  <- %.*s\n", (int)(b.len - LWS_PRE > 200 ? 200 : b.len - LWS_PRE),
                        b.data + LWS_PRE);
            /* Binary frames (encoding f32/f64) are rows of numbers, not JSON. */
            if (!b.oom && u->encoding == TVSIM__ENC_JSON)
                cJSON_Delete(fuzz_check_json(b.data + LWS_PRE, b.len - LWS_PRE));
            tvsim__serve_buf_free(&b);
        } else if (r == TVSIM__FRAME_LATER) {
            tvsim__serve_sub_ready(u);
        }
    }
    return 0;
}

/* A copy of the message with $Sn and $Tn replaced (NUL-terminated; *out_len). */
static char *fuzz_substitute(const char *msg, size_t len, size_t *out_len)
{
    char *out = malloc(len * (TVSIM__SERVE_ID_LEN / 3 + 1) + 1); /* "$S0" -> at most an id */
    if (!out) abort();
    size_t n = 0;
    for (size_t i = 0; i < len; i++) {
        if (msg[i] == '$' && i + 2 < len && (msg[i + 1] == 'S' || msg[i + 1] == 'T') &&
            msg[i + 2] >= '0' && msg[i + 2] < '0' + FUZZ_MAX_IDS && msg[i + 2] - '0' < g_nids) {
            int k = msg[i + 2] - '0';
            const char *v = msg[i + 1] == 'S' ? g_ids[k] : g_tokens[k];
            size_t vl = strlen(v);
            memcpy(out + n, v, vl);
            n += vl;
            i += 2;
        } else {
            out[n++] = msg[i];
        }
    }
    out[n] = '\0';
    *out_len = n;
    return out;
}

static tvsim__serve_conn *fuzz_conn(tvsim__serve_server *srv, const char *remote)
{
    tvsim__serve_conn *c = tvsim__serve_conn_open(srv, NULL);
    if (!c) abort();
    snprintf(c->remote, sizeof c->remote, "%s", remote);
    char why[300];
    /* As the handshake without a key does (access control is off: no key exists). */
    if (tvsim__serve_auth_key(srv, NULL, &c->who, why, sizeof why) == 0) c->authed = 1;
    return c;
}

/* The service thread's work after a message: due ticks, the mailbox, writes. */
static void fuzz_service(tvsim__serve_server *srv, tvsim__serve_conn **conns, int n)
{
    tvsim__serve_pool_service_due(srv->pool);
    tvsim__serve_ws_drain_mailbox(srv);
    for (int i = 0; i < n; i++) {
        if (!conns[i]) continue;
        fuzz_take_replies(conns[i], i, NULL);
        int cut = fuzz_take_frames(conns[i]);
        fuzz_take_replies(conns[i], i, NULL);
        if (cut || conns[i]->close_code) {
            /* The server closes it; lws then reports it closed. */
            tvsim__serve_conn_closed(srv, conns[i]);
            conns[i] = NULL;
        }
    }
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    tvsim__serve_server *srv = g_srv;
    g_nids = 0;
    tvsim__serve_conn *conns[2] = {fuzz_conn(srv, "127.0.0.1"), fuzz_conn(srv, "127.0.0.2")};
    const char *p = (const char *)data, *end = p + size;
    for (int k = 0; k < FUZZ_MAX_MESSAGES && p <= end; k++) {
        const char *nul = memchr(p, '\0', (size_t)(end - p));
        size_t len = nul ? (size_t)(nul - p) : (size_t)(end - p);
        int which = 0;
        const char *msg = p;
        if (len >= 2 && msg[0] == 'B' && msg[1] == ':') {
            which = 1;
            msg += 2;
            len -= 2;
        }
        p += (size_t)(msg - p) + len + 1;
        tvsim__serve_conn *c = conns[which];
        if (c) {
            /* The handler reads a copy, as lws's receive buffer is one. */
            char *copy = fuzz_substitute(msg, len, &len);
            cJSON *doc;
            const cJSON *want = fuzz_request_id(copy, len, &doc);
            if (g_trace) fprintf(stderr, "%c -> %.*s\n", "AB"[which], (int)len, copy);
            tvsim__serve_ws_handle_message(c, copy, len);
            fuzz_take_replies(c, which, want);
            if (want && g_nsent[which] < FUZZ_MAX_MESSAGES)
                g_sent[which][g_nsent[which]++] = cJSON_Duplicate(want, 1);
            cJSON_Delete(doc);
            free(copy);
        }
        fuzz_service(srv, conns, 2);
        if (!nul) break;
    }
    for (int i = 0; i < 2; i++)
        if (conns[i]) tvsim__serve_conn_closed(srv, conns[i]);
    for (int i = 0; i < 2; i++)
        while (g_nsent[i] > 0)
            cJSON_Delete(g_sent[i][--g_nsent[i]]);
    /* The orphans' grace period (0) is over: housekeeping closes them. */
    tvsim__serve_ws_housekeep(srv);
    tvsim__serve_ws_free_all(srv);
    tvsim__serve_ws_drain_mailbox(srv);
    if (srv->nsessions || srv->nconns) {
        fprintf(stderr, "fuzz_ws: %zu sessions and %zu connections left\n", srv->nsessions,
                srv->nconns);
        __builtin_trap();
    }
    return 0;
}
