/* Subscriptions and frames of tvsim.v1 (docs/protocol.md): who watches which
 * session at what rate, building frame messages from a session's ring, and the
 * mailbox that delivers the workers' output to the watchers. Service thread only. */
#include "serve_internal.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define TVSIM__MAX_FRAME_ROWS 2000    /* samples per frame message; the rest go next */
#define TVSIM__MIN_TICK_NS    5000000 /* sessions tick at most at 200 Hz */
#define TVSIM__MAIL_QUIET_NS  1000000 /* 1 ms: batch worker wake-ups of the service thread */
#define TVSIM__BIN_FIXED      59      /* bytes of a binary frame's header before the session id */

void tvsim__serve_sub_changed(tvsim__serve_session *s)
{
    int64_t period = 20000000;
    int any = 0;
    for (tvsim__serve_sub *u = s->subs; u; u = u->next_in_session) {
        if (!any || u->period_ns < period) period = u->period_ns;
        any = 1;
    }
    if (period < TVSIM__MIN_TICK_NS) period = TVSIM__MIN_TICK_NS;
    pthread_mutex_lock(&s->mu);
    s->tick_period_ns = period;
    s->has_subs = any;
    pthread_mutex_unlock(&s->mu);
}

static void tvsim__sub_unready(tvsim__serve_sub *u);

void tvsim__serve_sub_release_held(tvsim__serve_sub *u, int how)
{
    while (u->held_head && (how != TVSIM__HELD_DUE || u->held_head->after_seq <= u->cursor)) {
        tvsim__serve_msg *m = u->held_head;
        u->held_head = m->next;
        if (!u->held_head) u->held_tail = NULL;
        m->next = NULL;
        if (how == TVSIM__HELD_FREE)
            free(m);
        else
            tvsim__serve_conn_queue(u->c, m);
    }
}

void tvsim__serve_sub_free(tvsim__serve_sub *u)
{
    tvsim__serve_sub_release_held(u, TVSIM__HELD_ALL);
    tvsim__sub_unready(u);
    /* Unlink from both lists. */
    tvsim__serve_sub **pp = &u->s->subs;
    while (*pp && *pp != u)
        pp = &(*pp)->next_in_session;
    if (*pp) *pp = u->next_in_session;
    pp = &u->c->subs;
    while (*pp && *pp != u)
        pp = &(*pp)->next_in_conn;
    if (*pp) *pp = u->next_in_conn;
    tvsim__serve_sub_changed(u->s);
    free(u->idx);
    free(u);
}

/* The ready FIFO makes a writeable callback O(1) per frame, however many
 * subscriptions share the connection. */
void tvsim__serve_sub_ready(tvsim__serve_sub *u)
{
    if (u->ready) return;
    tvsim__serve_conn *c = u->c;
    u->ready = 1;
    u->ready_next = NULL;
    if (c->ready_tail)
        c->ready_tail->ready_next = u;
    else
        c->ready_head = u;
    c->ready_tail = u;
    c->nready++;
}

tvsim__serve_sub *tvsim__serve_sub_pop_ready(tvsim__serve_conn *c)
{
    tvsim__serve_sub *u = c->ready_head;
    if (!u) return NULL;
    c->ready_head = u->ready_next;
    if (!c->ready_head) c->ready_tail = NULL;
    u->ready = 0;
    u->ready_next = NULL;
    c->nready--;
    return u;
}

static void tvsim__sub_unready(tvsim__serve_sub *u)
{
    if (!u->ready) return;
    tvsim__serve_conn *c = u->c;
    tvsim__serve_sub *prev = NULL;
    for (tvsim__serve_sub *x = c->ready_head; x; prev = x, x = x->ready_next) {
        if (x != u) continue;
        if (prev)
            prev->ready_next = u->ready_next;
        else
            c->ready_head = u->ready_next;
        if (c->ready_tail == u) c->ready_tail = prev;
        break;
    }
    u->ready = 0;
    c->nready--;
}

tvsim__serve_sub *tvsim__serve_sub_find(tvsim__serve_conn *c, tvsim__serve_session *s)
{
    for (tvsim__serve_sub *u = c->subs; u; u = u->next_in_conn)
        if (u->s == s) return u;
    return NULL;
}

/* The connection's subscription to s, made (at the ring's oldest frame) when it has none. */
tvsim__serve_sub *tvsim__serve_sub_attach(tvsim__serve_conn *c, tvsim__serve_session *s)
{
    tvsim__serve_sub *u = tvsim__serve_sub_find(c, s);
    if (!u) {
        u = calloc(1, sizeof *u);
        if (!u) return NULL;
        u->s = s;
        u->c = c;
        u->next_in_conn = c->subs;
        c->subs = u;
        u->next_in_session = s->subs;
        s->subs = u;
        pthread_mutex_lock(&s->mu);
        u->cursor = s->tail_seq; /* start with what the ring still holds */
        pthread_mutex_unlock(&s->mu);
    }
    return u;
}

/* Bookkeeping of a frame that is ready to go. */
static int tvsim__frame_sent(tvsim__serve_sub *u, int64_t now, size_t rows, int more,
                             int64_t *wait_ns)
{
    tvsim__serve_session *s = u->s;
    u->dropped = 0;
    u->frames++;
    u->next_send_ns = (u->next_send_ns && now - u->next_send_ns < u->period_ns)
                          ? u->next_send_ns + u->period_ns
                          : now + u->period_ns;
    atomic_fetch_add(&s->srv->metrics.frames_sent, 1);
    atomic_fetch_add(&s->srv->metrics.samples_sent, rows);
    if (more) *wait_ns = 0;
    return TVSIM__FRAME_READY;
}

/* Little-endian stores, whatever the host's byte order (docs/protocol.md, binary frames). */
static void tvsim__le(unsigned char *p, uint64_t v, int bytes)
{
    for (int i = 0; i < bytes; i++)
        p[i] = (unsigned char)(v >> (8 * i));
}

static void tvsim__le_f64(unsigned char *p, double v)
{
    uint64_t bits;
    memcpy(&bits, &v, sizeof bits);
    tvsim__le(p, bits, 8);
}

static void tvsim__le_f32(unsigned char *p, float v)
{
    uint32_t bits;
    memcpy(&bits, &v, sizeof bits);
    tvsim__le(p, bits, 4);
}

/* After a frame's rows are gathered (s->mu held): records what was consumed,
 * releases the lock and wakes a paced session. READY when there are rows; else
 * NONE, or LATER at once (decimated away, or an epoch boundary). */
static int tvsim__frame_release(tvsim__serve_sub *u, tvsim__serve_buf *b, size_t rows, int *more,
                                double *rate, int64_t *wait_ns)
{
    tvsim__serve_session *s = u->s;
    if (u->cursor > s->consumed_seq) s->consumed_seq = u->cursor;
    *more = u->cursor < s->head_seq;
    int wake = s->pacing_max;
    *rate = s->sample_rate_hz;
    pthread_mutex_unlock(&s->mu);
    if (wake) tvsim__serve_pool_wake(s->srv->pool, s);
    if (rows) return TVSIM__FRAME_READY;
    tvsim__serve_buf_free(b);
    if (!*more) return TVSIM__FRAME_NONE;
    *wait_ns = 0;
    return TVSIM__FRAME_LATER;
}

/* The binary form of a frame: a header (TVSIM__BIN_FIXED bytes, then the session
 * id, padded to a multiple of 8 so a Float64Array can view the rows in place), then
 * n_samples rows of n_channels little-endian float32 or float64 values. Called with
 * s->mu held; releases it. */
static int tvsim__frame_build_binary(tvsim__serve_sub *u, tvsim__serve_buf *b, int64_t now,
                                     int64_t *wait_ns, uint32_t epoch)
{
    tvsim__serve_session *s = u->s;
    size_t idlen = strlen(s->id);
    size_t head = (TVSIM__BIN_FIXED + idlen + 7) / 8 * 8;
    size_t vsize = (size_t)u->encoding;
    size_t rows = 0;
    int64_t k_first = -1;
    tvsim__serve_buf_init(b, LWS_PRE);
    static const unsigned char zeros[TVSIM__BIN_FIXED + TVSIM__SERVE_ID_LEN + 8];
    tvsim__serve_buf_add(b, (const char *)zeros, head); /* filled in below */
    unsigned char row_bytes[8 * 256];
    while (u->cursor < s->head_seq && rows < TVSIM__MAX_FRAME_ROWS) {
        const tvsim__serve_chunk *ck = &s->ring[u->cursor % s->ring_cap];
        if (ck->epoch != epoch) break;
        for (size_t i = 0; i < ck->n; i++) {
            int64_t k = ck->k0 + (int64_t)i;
            if (u->decimate > 1 && k % u->decimate) continue;
            if (k_first < 0) k_first = k;
            const double *row = ck->data + i * s->nch;
            for (size_t j0 = 0; j0 < u->n; j0 += 256) {
                size_t nj = u->n - j0 < 256 ? u->n - j0 : 256;
                for (size_t j = 0; j < nj; j++) {
                    double v = row[u->idx[j0 + j]];
                    if (vsize == 8)
                        tvsim__le_f64(row_bytes + 8 * j, v);
                    else
                        tvsim__le_f32(row_bytes + 4 * j, (float)v);
                }
                tvsim__serve_buf_add(b, (const char *)row_bytes, nj * vsize);
            }
            rows++;
        }
        u->cursor++;
    }
    int more;
    double rate;
    int rc = tvsim__frame_release(u, b, rows, &more, &rate, wait_ns);
    if (rc != TVSIM__FRAME_READY) return rc;
    if (!b->oom) {
        unsigned char *h = (unsigned char *)b->data + LWS_PRE;
        memcpy(h, "TVSF", 4);
        h[4] = 1; /* version */
        h[5] = (unsigned char)vsize;
        tvsim__le(h + 6, head, 2);
        tvsim__le(h + 8, u->frames, 8);
        tvsim__le(h + 16, (uint64_t)k_first, 8);
        tvsim__le_f64(h + 24, u->decimate / rate);
        tvsim__le_f64(h + 32, (double)k_first / rate);
        tvsim__le(h + 40, u->dropped, 8);
        tvsim__le(h + 48, epoch, 4);
        tvsim__le(h + 52, rows, 4);
        tvsim__le(h + 56, u->n, 2);
        h[58] = (unsigned char)idlen;
        memcpy(h + TVSIM__BIN_FIXED, s->id, idlen);
    }
    return tvsim__frame_sent(u, now, rows, more, wait_ns);
}

/* Builds the next frame for u into b, if one is due. */
int tvsim__serve_frame_build(tvsim__serve_sub *u, tvsim__serve_buf *b, int64_t now,
                             int64_t *wait_ns)
{
    tvsim__serve_session *s = u->s;
    pthread_mutex_lock(&s->mu);
    if (u->cursor < s->tail_seq) {
        if (u->policy == TVSIM__POLICY_DISCONNECT) {
            pthread_mutex_unlock(&s->mu);
            return TVSIM__FRAME_CUT;
        }
        u->dropped += s->tail_seq - u->cursor;
        atomic_fetch_add(&s->srv->metrics.frames_dropped, s->tail_seq - u->cursor);
        u->cursor = s->tail_seq;
    }
    if (u->cursor >= s->head_seq) {
        pthread_mutex_unlock(&s->mu);
        return TVSIM__FRAME_NONE;
    }
    /* Rate gate, only for subscribers slower than the session's ticks: the fastest
     * one is paced by the ticks themselves (no timers, no extra poll rounds). */
    int gated = u->period_ns > s->tick_period_ns + s->tick_period_ns / 8;
    if (gated && u->next_send_ns && now < u->next_send_ns - u->period_ns / 4) {
        pthread_mutex_unlock(&s->mu);
        *wait_ns = u->next_send_ns - u->period_ns / 4 - now;
        return TVSIM__FRAME_LATER;
    }
    const tvsim__serve_chunk *first = &s->ring[u->cursor % s->ring_cap];
    uint32_t epoch = first->epoch;
    size_t rows = 0;
    int64_t k_first = -1;
    if (u->encoding != TVSIM__ENC_JSON)
        return tvsim__frame_build_binary(u, b, now, wait_ns, epoch); /* unlocks s->mu */
    tvsim__serve_buf_init(b, LWS_PRE);
    tvsim__serve_buf_printf(b, "{\"type\":\"frame\",\"session\":\"%s\",\"seq\":%llu,\"epoch\":%u",
                            s->id, (unsigned long long)u->frames, epoch);
    size_t k0_pos = b->len;
    tvsim__serve_buf_str(b, ",\"samples\":[");
    while (u->cursor < s->head_seq && rows < TVSIM__MAX_FRAME_ROWS) {
        const tvsim__serve_chunk *ck = &s->ring[u->cursor % s->ring_cap];
        if (ck->epoch != epoch) break;
        for (size_t i = 0; i < ck->n; i++) {
            int64_t k = ck->k0 + (int64_t)i;
            if (u->decimate > 1 && k % u->decimate) continue;
            if (k_first < 0) k_first = k;
            const double *row = ck->data + i * s->nch;
            tvsim__serve_buf_str(b, rows ? ",[" : "[");
            for (size_t j = 0; j < u->n; j++) {
                if (j) tvsim__serve_buf_add(b, ",", 1);
                tvsim__serve_buf_double9(b, row[u->idx[j]]);
            }
            tvsim__serve_buf_add(b, "]", 1);
            rows++;
        }
        u->cursor++;
    }
    int more;
    double rate;
    int rc = tvsim__frame_release(u, b, rows, &more, &rate, wait_ns);
    if (rc != TVSIM__FRAME_READY) return rc;
    char head[160];
    int hn = snprintf(head, sizeof head, ",\"k0\":%lld,\"dt\":%.9g,\"dropped\":%llu",
                      (long long)k_first, u->decimate / rate, (unsigned long long)u->dropped);
    /* Insert the header fields known only now in front of the samples. */
    tvsim__serve_buf_add(b, head, (size_t)hn); /* grow first */
    if (!b->oom) {
        memmove(b->data + k0_pos + hn, b->data + k0_pos, b->len - hn - k0_pos);
        memcpy(b->data + k0_pos, head, (size_t)hn);
    }
    tvsim__serve_buf_str(b, "]}");
    return tvsim__frame_sent(u, now, rows, more, wait_ns);
}

/* m to connection c, whose subscription to s (u, may be NULL) it must not
 * overtake: held until u's frames reach m->after_seq, or behind messages held
 * before it. */
static void tvsim__deliver_to(tvsim__serve_conn *c, tvsim__serve_sub *u, tvsim__serve_msg *m)
{
    if (u && (u->held_head || (m->after_seq && u->cursor < m->after_seq))) {
        m->next = NULL;
        if (u->held_tail)
            u->held_tail->next = m;
        else
            u->held_head = m;
        u->held_tail = m;
        return;
    }
    tvsim__serve_conn_queue(c, m);
}

static tvsim__serve_msg *tvsim__msg_copy(const tvsim__serve_msg *m)
{
    tvsim__serve_msg *n = tvsim__serve_msg_new((const char *)m->data + LWS_PRE, m->len, 0);
    if (n) n->after_seq = m->after_seq;
    return n;
}

static void tvsim__deliver(tvsim__serve_server *srv, tvsim__serve_session *s)
{
    pthread_mutex_lock(&s->mu);
    tvsim__serve_msg *msgs = s->out_head;
    s->out_head = s->out_tail = NULL;
    tvsim__serve_run_state st = s->state;
    uint64_t tail = s->tail_seq;
    pthread_mutex_unlock(&s->mu);
    for (tvsim__serve_msg *m = msgs, *n; m; m = n) {
        n = m->next;
        if (m->conn_serial) {
            tvsim__serve_conn *c = tvsim__serve_conn_by_serial(srv, s, m->conn_serial);
            if (c)
                tvsim__deliver_to(c, tvsim__serve_sub_find(c, s), m);
            else
                free(m);
            continue;
        }
        /* Broadcast: every watcher, and the owner once. */
        int owner_done = 0;
        for (tvsim__serve_sub *u = s->subs; u; u = u->next_in_session) {
            if (u->c == s->owner) owner_done = 1;
            tvsim__serve_msg *copy = tvsim__msg_copy(m);
            if (copy) tvsim__deliver_to(u->c, u, copy);
        }
        if (s->owner && !owner_done) tvsim__serve_conn_queue(s->owner, tvsim__msg_copy(m));
        free(m);
    }
    if (st == TVSIM__SESSION_ERROR) {
        char why[600];
        pthread_mutex_lock(&s->mu);
        snprintf(why, sizeof why, "%s", s->error_text[0] ? s->error_text : "the simulation failed");
        pthread_mutex_unlock(&s->mu);
        tvsim__serve_session_close(srv, s, NULL, "error", why);
        return;
    }
    for (tvsim__serve_sub *u = s->subs, *n; u; u = n) {
        n = u->next_in_session;
        if (u->policy == TVSIM__POLICY_DISCONNECT && u->cursor < tail) {
            atomic_fetch_add(&srv->metrics.ws_slow_disconnects, 1);
            tvsim__serve_conn_kill(u->c, LWS_CLOSE_STATUS_POLICY_VIOLATION, "client too slow");
            continue;
        }
        if (u->cursor < tail) {
            /* Count drops as they happen, not when the reader finally gets a frame. */
            u->dropped += tail - u->cursor;
            atomic_fetch_add(&srv->metrics.frames_dropped, tail - u->cursor);
            u->cursor = tail;
        }
        tvsim__serve_sub_ready(u);
        tvsim__serve_conn_wake(u->c);
    }
}

static void tvsim__mail_timer(lws_sorted_usec_list_t *sul)
{
    tvsim__serve_server *srv = lws_container_of(sul, tvsim__serve_server, sul_mail);
    tvsim__serve_ws_drain_mailbox(srv);
}

void tvsim__serve_ws_drain_mailbox(tvsim__serve_server *srv)
{
    pthread_mutex_lock(&srv->mail_mu);
    size_t n = srv->ndirty;
    tvsim__serve_session **dirty = srv->dirty;
    srv->dirty = NULL;
    srv->ndirty = srv->dirty_cap = 0;
    for (size_t i = 0; i < n; i++)
        if (dirty[i]) dirty[i]->in_mailbox = 0;
    tvsim__serve_session *retired = srv->retired;
    srv->retired = NULL;
    tvsim__serve_job *jobs = srv->done_jobs;
    srv->done_jobs = NULL;
    tvsim__serve_active_key *keys = NULL;
    size_t nkeys = 0;
    int keys_fresh = srv->active_keys_fresh;
    if (keys_fresh) {
        keys = srv->active_keys;
        nkeys = srv->nactive_keys;
        srv->active_keys = NULL;
        srv->nactive_keys = 0;
        srv->active_keys_fresh = 0;
    }
    int had = srv->mail_signalled;
    srv->mail_signalled = 0;
    /* Work came in: hold further wake-ups for 1 ms and drain again then. */
    srv->mail_quiet_until_ns = had ? tvsim__serve_mono_ns() + TVSIM__MAIL_QUIET_NS : 0;
    pthread_mutex_unlock(&srv->mail_mu);
    if (had && srv->ctx && !srv->stopping)
        lws_sul_schedule(srv->ctx, 0, &srv->sul_mail, tvsim__mail_timer,
                         TVSIM__MAIL_QUIET_NS / 1000);
    for (size_t i = 0; i < n; i++)
        if (dirty[i] && !dirty[i]->closing) tvsim__deliver(srv, dirty[i]);
    free(dirty);
    for (tvsim__serve_session *s = retired, *nx; s; s = nx) {
        nx = s->hash_next;
        tvsim__serve_mailbox_forget(srv, s);
        tvsim__serve_session_free(s);
    }
    for (tvsim__serve_job *j = jobs, *nx; j; j = nx) {
        nx = j->next;
        tvsim__serve_rest_job_delivered(srv, j);
    }
    if (keys_fresh && !srv->stopping) tvsim__serve_conn_recheck_keys(srv, keys, nkeys);
    free(keys);
}
