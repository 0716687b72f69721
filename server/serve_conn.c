/* WebSocket connections of tvsim.v1 (docs/protocol.md): their lifetime (the lws
 * callback, close, orphaning the sessions they own) and the write queue (replies,
 * then the ready subscriptions' frames). Service thread only. */
#include "serve_internal.h"

#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

void tvsim__serve_conn_key_limit(tvsim__serve_conn *c)
{
    tvsim__serve_server *srv = c->srv;
    int same = 0;
    for (tvsim__serve_conn *o = srv->conns; o; o = o->next)
        if (o != c && !o->close_code && o->authed && o->who.checked &&
            !strcmp(o->who.key, c->who.key))
            same++;
    if (same >= srv->opt.key_max_conns) {
        char msg[300];
        snprintf(msg, sizeof msg,
                 "the key \"%s\" already has %d connections, its limit (--key-max-conns)",
                 c->who.key, same);
        tvsim__serve_req r = {c, "", NULL};
        tvsim__serve_reply_error(&r, NULL, "too_many_connections", "", "%s", msg);
        c->flush_before_close = 1;
        tvsim__serve_conn_kill(c, LWS_CLOSE_STATUS_POLICY_VIOLATION, "too_many_connections");
    }
}

void tvsim__serve_conn_recheck_keys(tvsim__serve_server *srv, const tvsim__serve_active_key *keys,
                                    size_t n)
{
    for (tvsim__serve_conn *c = srv->conns; c; c = c->next) {
        if (c->close_code || !c->authed || !c->who.checked) continue;
        int active = 0;
        for (size_t i = 0; i < n && !active; i++)
            active = !strcmp(keys[i].name, c->who.key) && keys[i].created_s == c->who.key_created_s;
        if (active) continue;
        /* Its sessions become orphans like on any close (docs/security.md). */
        tvsim__serve_req r = {c, "", NULL};
        tvsim__serve_reply_error(&r, NULL, "unauthorized", "",
                                 "the API key \"%s\" was revoked: this connection is closed",
                                 c->who.key);
        c->flush_before_close = 1;
        tvsim__serve_conn_kill(c, LWS_CLOSE_STATUS_POLICY_VIOLATION, "key revoked");
        if (!srv->opt.quiet)
            fprintf(stderr, "tvsim serve: closed a WebSocket from %s: its key \"%s\" was revoked\n",
                    c->remote, c->who.key);
    }
}

void tvsim__serve_conn_check_masks(tvsim__serve_server *srv)
{
    /* An unmasked control frame (ping, close) reaches no callback: close here. */
    for (tvsim__serve_conn *c = srv->conns; c; c = c->next)
        if (c->wsi && !c->close_code && tvsim__serve_wsmask_unmasked(lws_get_socket_fd(c->wsi)))
            tvsim__serve_conn_kill(c, LWS_CLOSE_STATUS_PROTOCOL_ERR,
                                   "client frames must be masked (RFC 6455 5.1)");
}

void tvsim__serve_conn_kill(tvsim__serve_conn *c, int code, const char *reason)
{
    if (c->close_code) return;
    c->close_code = code;
    snprintf(c->close_reason, sizeof c->close_reason, "%s", reason);
    if (!c->wsi) return; /* an in-process connection (the fuzz harnesses) */
    lws_callback_on_writable(c->wsi);
    /* A client that does not read never gets the close frame: cut it off soon. */
    lws_set_timeout(c->wsi, PENDING_TIMEOUT_USER_OK, 2);
}

void tvsim__serve_conn_wake(tvsim__serve_conn *c)
{
    if (c->wsi) lws_callback_on_writable(c->wsi);
}

void tvsim__serve_conn_queue(tvsim__serve_conn *c, tvsim__serve_msg *m)
{
    if (!m) return;
    if (c->close_code) {
        free(m);
        return;
    }
    if (c->nout >= c->srv->opt.max_out_messages) {
        free(m);
        atomic_fetch_add(&c->srv->metrics.ws_slow_disconnects, 1);
        tvsim__serve_conn_kill(c, LWS_CLOSE_STATUS_POLICY_VIOLATION, "too many unread replies");
        return;
    }
    m->next = NULL;
    if (c->out_tail)
        c->out_tail->next = m;
    else
        c->out_head = m;
    c->out_tail = m;
    c->nout++;
    tvsim__serve_conn_wake(c);
}

void tvsim__serve_conn_send_buf(tvsim__serve_conn *c, tvsim__serve_buf *b)
{
    if (!b->oom && b->data) tvsim__serve_conn_queue(c, tvsim__serve_msg_new(b->data, b->len, 0));
    tvsim__serve_buf_free(b);
}

static int tvsim__write(tvsim__serve_conn *c, unsigned char *payload, size_t len, int binary)
{
    int n = lws_write(c->wsi, payload, len, binary ? LWS_WRITE_BINARY : LWS_WRITE_TEXT);
    return n < (int)len ? -1 : 0;
}

static int tvsim__writeable_one(tvsim__serve_conn *c, int *wrote)
{
    *wrote = 0;
    if (c->close_code && !(c->flush_before_close && c->out_head)) {
        lws_close_reason(c->wsi, (enum lws_close_status)c->close_code,
                         (unsigned char *)c->close_reason, strlen(c->close_reason));
        return -1;
    }
    if (c->out_head) {
        tvsim__serve_msg *m = c->out_head;
        c->out_head = m->next;
        if (!c->out_head) c->out_tail = NULL;
        c->nout--;
        int rc = tvsim__write(c, m->data + LWS_PRE, m->len, 0);
        free(m);
        if (rc) return -1;
        *wrote = 1;
        return 0;
    }
    int64_t now = tvsim__serve_mono_ns();
    int64_t wait = -1;
    int passes = c->nready;
    for (int i = 0; i < passes && c->ready_head; i++) {
        tvsim__serve_sub *u = tvsim__serve_sub_pop_ready(c);
        tvsim__serve_buf b;
        int64_t w = -1;
        int r = tvsim__serve_frame_build(u, &b, now, &w);
        if (r == TVSIM__FRAME_CUT) {
            atomic_fetch_add(&c->srv->metrics.ws_slow_disconnects, 1);
            c->close_code = LWS_CLOSE_STATUS_POLICY_VIOLATION;
            snprintf(c->close_reason, sizeof c->close_reason, "client too slow for %s", u->s->id);
            lws_close_reason(c->wsi, LWS_CLOSE_STATUS_POLICY_VIOLATION,
                             (unsigned char *)c->close_reason, strlen(c->close_reason));
            return -1;
        }
        if (r == TVSIM__FRAME_READY) {
            if (w == 0) tvsim__serve_sub_ready(u); /* more to send: back of the queue (fairness) */
            int rc = b.oom ? 0
                           : tvsim__write(c, (unsigned char *)b.data + LWS_PRE, b.len - LWS_PRE,
                                          u->encoding != TVSIM__ENC_JSON);
            tvsim__serve_buf_free(&b);
            if (rc) return -1;
            *wrote = 1;
            tvsim__serve_sub_release_held(u, TVSIM__HELD_DUE); /* they follow this frame */
            return 0;
        }
        tvsim__serve_sub_release_held(u, TVSIM__HELD_DUE); /* nothing (more) for them to follow */
        if (r == TVSIM__FRAME_LATER) {
            tvsim__serve_sub_ready(u); /* rate-gated: try again when its period is up */
            if (w >= 0 && (wait < 0 || w < wait)) wait = w;
        }
    }
    if (wait == 0) {
        lws_callback_on_writable(c->wsi);
    } else if (wait > 0) {
        lws_set_timer_usecs(c->wsi, wait / 1000 + 1);
        c->timer_armed = 1;
    }
    return 0;
}

/* Writes while the socket takes more (lws_send_pipe_choked), up to 64 messages per
 * callback: one poll() round then serves many frames. */
static int tvsim__writeable(tvsim__serve_conn *c)
{
    for (int n = 0; n < 64; n++) {
        int wrote = 0;
        if (tvsim__writeable_one(c, &wrote)) return -1;
        if (!wrote) return 0;
        if (lws_send_pipe_choked(c->wsi)) break;
    }
    if (c->ready_head || c->out_head) lws_callback_on_writable(c->wsi);
    return 0;
}

tvsim__serve_conn *tvsim__serve_conn_by_serial(tvsim__serve_server *srv, tvsim__serve_session *s,
                                               uint64_t serial)
{
    if (s->owner && s->owner->serial == serial) return s->owner;
    for (tvsim__serve_sub *u = s->subs; u; u = u->next_in_session)
        if (u->c->serial == serial) return u->c;
    for (tvsim__serve_conn *c = srv->conns; c; c = c->next)
        if (c->serial == serial) return c;
    return NULL;
}

void tvsim__serve_conn_closed(tvsim__serve_server *srv, tvsim__serve_conn *c)
{
    for (tvsim__serve_sub *u = c->subs; u; u = u->next_in_conn)
        tvsim__serve_sub_release_held(u, TVSIM__HELD_FREE); /* nobody to read them */
    while (c->subs)
        tvsim__serve_sub_free(c->subs);
    int64_t now = tvsim__serve_mono_ns();
    for (size_t b = 0; c->owned > 0 && b < srv->nbuckets; b++) {
        for (tvsim__serve_session *s = srv->buckets[b]; s; s = s->hash_next) {
            if (s->owner != c) continue;
            s->owner = NULL;
            c->owned--;
            s->orphan_since_ns = now ? now : 1;
            tvsim__serve_cmd *cmd = calloc(1, sizeof *cmd);
            if (cmd) {
                cmd->kind = TVSIM__CMD_ORPHAN;
                cmd->pacing = -1;
                tvsim__serve_session_command(s, cmd);
            }
        }
    }
    for (tvsim__serve_msg *m = c->out_head, *n; m; m = n) {
        n = m->next;
        free(m);
    }
    tvsim__serve_buf_free(&c->rx);
    if (c->prev)
        c->prev->next = c->next;
    else
        srv->conns = c->next;
    if (c->next) c->next->prev = c->prev;
    srv->nconns--;
    free(c);
}

void tvsim__serve_conn_refuse(tvsim__serve_conn *c, const char *code, const char *fmt, ...)
{
    char msg[400];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    tvsim__serve_req r = {c, "", NULL};
    tvsim__serve_reply_error(&r, NULL, code, "", "%s", msg);
    c->flush_before_close = 1; /* the error goes out before the close frame */
    tvsim__serve_conn_kill(c, LWS_CLOSE_STATUS_POLICY_VIOLATION, code);
}

tvsim__serve_conn *tvsim__serve_conn_open(tvsim__serve_server *srv, struct lws *wsi)
{
    tvsim__serve_conn *c = calloc(1, sizeof *c);
    if (!c) return NULL;
    c->wsi = wsi;
    c->srv = srv;
    c->serial = ++srv->next_serial;
    c->tokens = srv->opt.msg_burst;
    c->tokens_ns = tvsim__serve_mono_ns();
    c->next = srv->conns;
    if (srv->conns) srv->conns->prev = c;
    srv->conns = c;
    srv->nconns++;
    atomic_fetch_add(&srv->metrics.ws_connections_total, 1);
    return c;
}

/* A new connection: its address's connection limit, and its key when the handshake
 * carried one (docs/security.md); without one, its first message must be hello. */
static void tvsim__conn_admit(tvsim__serve_server *srv, tvsim__serve_conn *c)
{
    tvsim__serve_peer(c->wsi, c->remote, sizeof c->remote);
    int same = 0;
    for (tvsim__serve_conn *o = srv->conns; o; o = o->next)
        if (o != c && !o->close_code && !strcmp(o->remote, c->remote)) same++;
    if (same >= srv->opt.max_conns_per_addr) {
        tvsim__serve_conn_refuse(c, "too_many_connections",
                                 "%s already has %d connections, the limit per address "
                                 "(--max-conns-per-addr)",
                                 c->remote, same);
        return;
    }
    char why[300];
    int has_header = lws_hdr_total_length(c->wsi, WSI_TOKEN_HTTP_AUTHORIZATION) > 0;
    int rc = tvsim__serve_auth_request(srv, c->wsi, &c->who, why, sizeof why);
    if (rc == 0) {
        c->authed = 1;
        if (c->who.checked) tvsim__serve_conn_key_limit(c);
    } else if (rc == 503 || has_header) {
        tvsim__serve_conn_refuse(c, rc == 503 ? "store_unavailable" : "unauthorized", "%s", why);
    }
    /* else: no key yet; hello must come first (serve_requests.c). */
}

int tvsim__serve_ws_callback(struct lws *wsi, enum lws_callback_reasons reason, void *user,
                             void *in, size_t len)
{
    tvsim__serve_server *srv = lws_context_user(lws_get_context(wsi));
    tvsim__serve_conn **pc = user;
    tvsim__serve_conn *c = pc ? *pc : NULL;
    switch (reason) {
    case LWS_CALLBACK_FILTER_PROTOCOL_CONNECTION:
        if (srv->stopping) return 1; /* refuse new sockets while shutting down */
        /* Another site's page may not drive sessions (issue 11, finding 5). */
        if (!tvsim__serve_host_allowed(srv, wsi) || !tvsim__serve_origin_allowed(srv, wsi))
            return 1;
        return 0;
    case LWS_CALLBACK_ESTABLISHED:
        c = tvsim__serve_conn_open(srv, wsi);
        if (!c) return -1;
        *pc = c;
        tvsim__serve_wsmask_track(lws_get_socket_fd(wsi), 1);
        tvsim__conn_admit(srv, c);
        return 0;
    case LWS_CALLBACK_RECEIVE:
        if (!c) return -1;
        if (tvsim__serve_wsmask_unmasked(lws_get_socket_fd(wsi))) {
            /* RFC 6455 §5.1: the message is not read; 1002 protocol error. */
            static const char why[] = "client frames must be masked (RFC 6455 5.1)";
            lws_close_reason(wsi, LWS_CLOSE_STATUS_PROTOCOL_ERR, (unsigned char *)why,
                             sizeof why - 1);
            return -1;
        }
        if (lws_frame_is_binary(wsi)) {
            if (lws_is_final_fragment(wsi)) {
                tvsim__serve_req r = {c, "", NULL};
                tvsim__serve_reply_error(
                    &r, NULL, "bad_message", "",
                    "binary messages are not part of tvsim.v1; send JSON text");
            }
            return 0;
        }
        if (c->rx.len + len > srv->opt.max_message_bytes) {
            char why[80];
            snprintf(why, sizeof why, "message exceeds %zu bytes", srv->opt.max_message_bytes);
            atomic_fetch_add(&srv->metrics.ws_oversize_closes, 1);
            lws_close_reason(wsi, LWS_CLOSE_STATUS_MESSAGE_TOO_LARGE, (unsigned char *)why,
                             strlen(why));
            return -1;
        }
        tvsim__serve_buf_add(&c->rx, in, len);
        if (c->rx.oom) return -1;
        if (lws_is_final_fragment(wsi) && !lws_remaining_packet_payload(wsi)) {
            tvsim__serve_ws_handle_message(c, c->rx.data ? c->rx.data : "", c->rx.len);
            c->rx.len = 0;
            if (c->rx.cap > 65536) tvsim__serve_buf_free(&c->rx); /* keep idle memory small */
        }
        return 0;
    case LWS_CALLBACK_SERVER_WRITEABLE:
        if (!c) return -1;
        return tvsim__writeable(c);
    case LWS_CALLBACK_TIMER:
        if (c) {
            c->timer_armed = 0;
            lws_callback_on_writable(wsi);
        }
        return 0;
    case LWS_CALLBACK_CLOSED:
        tvsim__serve_wsmask_track(lws_get_socket_fd(wsi), 0);
        if (c) {
            tvsim__serve_conn_closed(srv, c);
            *pc = NULL;
        }
        return 0;
    default:
        return 0;
    }
}

void tvsim__serve_ws_close_all(tvsim__serve_server *srv, int code, const char *reason)
{
    for (tvsim__serve_conn *c = srv->conns; c; c = c->next)
        tvsim__serve_conn_kill(c, code, reason);
}
