/* The session registry of the WebSocket protocol (docs/protocol.md): the id
 * hash table, closing a session (telling its watchers, unscheduling, freeing),
 * expiring orphans, and freeing all at shutdown. Service thread only. */
#include "serve_internal.h"

#include <stdlib.h>
#include <string.h>

static size_t tvsim__hash(const char *s)
{
    size_t h = 1469598103934665603ull;
    while (*s)
        h = (h ^ (unsigned char)*s++) * 1099511628211ull;
    return h;
}

tvsim__serve_session *tvsim__serve_registry_find(tvsim__serve_server *srv, const char *id)
{
    if (!srv->nbuckets) return NULL;
    for (tvsim__serve_session *s = srv->buckets[tvsim__hash(id) % srv->nbuckets]; s;
         s = s->hash_next)
        if (!strcmp(s->id, id)) return s;
    return NULL;
}

void tvsim__serve_registry_add(tvsim__serve_server *srv, tvsim__serve_session *s)
{
    size_t b = tvsim__hash(s->id) % srv->nbuckets;
    s->hash_next = srv->buckets[b];
    srv->buckets[b] = s;
    srv->nsessions++;
}

void tvsim__serve_registry_remove(tvsim__serve_server *srv, tvsim__serve_session *s)
{
    tvsim__serve_session **pp = &srv->buckets[tvsim__hash(s->id) % srv->nbuckets];
    while (*pp && *pp != s)
        pp = &(*pp)->hash_next;
    if (*pp) {
        *pp = s->hash_next;
        srv->nsessions--;
    }
    s->hash_next = NULL;
}

static void tvsim__closed_msg(tvsim__serve_buf *b, const tvsim__serve_session *s, const char *id,
                              const char *reason, const char *message)
{
    tvsim__serve_buf_init(b, 0);
    tvsim__serve_buf_str(b, "{\"type\":\"closed\"");
    if (id && id[0]) tvsim__serve_buf_printf(b, ",\"id\":%s", id);
    tvsim__serve_buf_printf(b, ",\"session\":\"%s\",\"reason\":\"%s\",\"message\":", s->id, reason);
    tvsim__serve_buf_json_str(b, message);
    tvsim__serve_buf_str(b, "}");
}

void tvsim__serve_mailbox_forget(tvsim__serve_server *srv, tvsim__serve_session *s)
{
    pthread_mutex_lock(&srv->mail_mu);
    if (s->in_mailbox) {
        for (size_t i = 0; i < srv->ndirty; i++)
            if (srv->dirty[i] == s) srv->dirty[i] = NULL;
        s->in_mailbox = 0;
    }
    pthread_mutex_unlock(&srv->mail_mu);
}

/* Removes a session: tells its watchers, unschedules it, frees it (now or once the
 * worker holding it lets go). requester gets the reply with its request id. */
void tvsim__serve_session_close(tvsim__serve_server *srv, tvsim__serve_session *s,
                                const tvsim__serve_req *requester, const char *reason,
                                const char *message)
{
    if (s->closing) return;
    s->closing = 1;
    tvsim__serve_registry_remove(srv, s);
    int owner_told = 0;
    while (s->subs) {
        tvsim__serve_sub *u = s->subs;
        tvsim__serve_buf b;
        int is_req = requester && requester->c == u->c;
        tvsim__closed_msg(&b, s, is_req ? requester->id : NULL, reason, message);
        if (u->c == s->owner) owner_told = 1;
        if (is_req) requester = NULL;
        tvsim__serve_conn_send_buf(u->c, &b);
        tvsim__serve_sub_free(u);
    }
    if (s->owner) {
        if (!owner_told || (requester && requester->c == s->owner)) {
            tvsim__serve_buf b;
            int is_req = requester && requester->c == s->owner;
            tvsim__closed_msg(&b, s, is_req ? requester->id : NULL, reason, message);
            if (is_req) requester = NULL;
            tvsim__serve_conn_send_buf(s->owner, &b);
        }
        s->owner->owned--;
        s->owner = NULL;
    }
    if (requester) {
        tvsim__serve_buf b;
        tvsim__closed_msg(&b, s, requester->id, reason, message);
        tvsim__serve_conn_send_buf(requester->c, &b);
    }
    atomic_fetch_add(&srv->metrics.sessions_closed, 1);
    if (tvsim__serve_pool_detach(srv->pool, s)) {
        tvsim__serve_mailbox_forget(srv, s);
        tvsim__serve_session_free(s);
    }
}

void tvsim__serve_ws_housekeep(tvsim__serve_server *srv)
{
    int64_t now = tvsim__serve_mono_ns();
    int64_t grace = (int64_t)(srv->opt.grace_s * 1e9);
    /* Near the session limit (over 80 %), orphans make room sooner: a tenth of the
     * grace period (docs/security.md, limits per client). */
    if (srv->nsessions * 10 > (size_t)srv->opt.max_sessions * 8) grace /= 10;
    for (size_t b = 0; b < srv->nbuckets; b++) {
        for (tvsim__serve_session *s = srv->buckets[b], *n; s; s = n) {
            n = s->hash_next;
            if (s->orphan_since_ns && now - s->orphan_since_ns > grace)
                tvsim__serve_session_close(srv, s, NULL, "expired",
                                           "the owner did not reconnect within the grace period");
        }
    }
}

/* ---------------------------------------------------- the scenario cache */

static uint64_t tvsim__text_hash(const char *s, size_t len)
{
    uint64_t h = 1469598103934665603ull;
    for (size_t i = 0; i < len; i++)
        h = (h ^ (unsigned char)s[i]) * 1099511628211ull;
    return h;
}

tvsim__serve_scn *tvsim__serve_scn_find(tvsim__serve_server *srv, const char *text, size_t len,
                                        double rate_hz)
{
    uint64_t h = tvsim__text_hash(text, len);
    for (size_t i = 0; i < TVSIM__SCN_CACHE; i++) {
        tvsim__serve_scn *e = &srv->scn[i];
        if (e->text && e->hash == h && e->len == len && e->rate_hz == rate_hz &&
            !memcmp(e->text, text, len)) {
            e->used = ++srv->scn_clock;
            return e;
        }
    }
    return NULL;
}

static void tvsim__scn_clear(tvsim__serve_scn *e)
{
    free(e->text);
    tvsim_scenario_free(e->sc); /* its sessions keep the core's copy they share */
    tvsim__serve_layout_release(e->layout);
    memset(e, 0, sizeof *e);
}

tvsim__serve_scn *tvsim__serve_scn_add(tvsim__serve_server *srv, const char *text, size_t len,
                                       double rate_hz, tvsim_scenario *sc,
                                       tvsim__serve_layout *layout)
{
    if (len > TVSIM__SCN_MAX_TEXT) return NULL;
    tvsim__serve_scn *e = &srv->scn[0];
    for (size_t i = 0; i < TVSIM__SCN_CACHE && e->text; i++) /* a free slot, or the oldest */
        if (!srv->scn[i].text || srv->scn[i].used < e->used) e = &srv->scn[i];
    char *copy = malloc(len + 1);
    if (!copy) return NULL;
    memcpy(copy, text, len);
    copy[len] = '\0';
    if (e->text) tvsim__scn_clear(e);
    e->text = copy;
    e->len = len;
    e->hash = tvsim__text_hash(text, len);
    e->rate_hz = rate_hz;
    e->sc = sc;
    if (layout) atomic_fetch_add(&layout->refs, 1);
    e->layout = layout;
    e->used = ++srv->scn_clock;
    return e;
}

void tvsim__serve_scn_free_all(tvsim__serve_server *srv)
{
    for (size_t i = 0; i < TVSIM__SCN_CACHE; i++)
        if (srv->scn[i].text) tvsim__scn_clear(&srv->scn[i]);
}

void tvsim__serve_ws_free_all(tvsim__serve_server *srv)
{
    for (size_t b = 0; b < srv->nbuckets; b++) {
        while (srv->buckets[b]) {
            tvsim__serve_session *s = srv->buckets[b];
            tvsim__serve_registry_remove(srv, s);
            while (s->subs)
                tvsim__serve_sub_free(s->subs);
            if (s->owner) s->owner->owned--;
            s->owner = NULL;
            tvsim__serve_mailbox_forget(srv, s);
            /* The workers are joined: detach always frees at once (out of the heap). */
            if (tvsim__serve_pool_detach(srv->pool, s)) tvsim__serve_session_free(s);
        }
    }
    tvsim__serve_scn_free_all(srv);
}
