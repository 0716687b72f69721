/* Live sessions: creation, the command queue, the frame ring and one tick of work.
 *
 * A session's tvsim_session is only touched by the worker that popped it from the
 * pool's heap (one at a time). The service thread talks to it through the command
 * queue and reads the ring and outbound messages under the session mutex. */
#include "serve_internal.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define TVSIM__MAX_TICK_SIM_S   0.1 /* as-fast-as-read pacing: sim time per tick */
#define TVSIM__MAX_AHEAD_FRAMES 4   /* as-fast-as-read pacing: frames ahead of the reader */
#define TVSIM__RING_TICK_S      0.1 /* the core's sample ring holds two ticks of this length */
#define TVSIM__RING_MIN_SAMPLES 16  /* ... and at least this many samples */

int tvsim__serve_session_has_input(const tvsim__serve_session *s, const char *name)
{
    for (size_t i = 0; i < s->ninputs; i++)
        if (!strcmp(s->input_names[i], name)) return 1;
    return 0;
}

int tvsim__serve_session_channel(const tvsim__serve_session *s, const char *name)
{
    for (size_t i = 0; i < s->nch; i++)
        if (!strcmp(s->ch_names[i], name)) return (int)i;
    return -1;
}

void tvsim__serve_layout_release(tvsim__serve_layout *l)
{
    if (!l || atomic_fetch_sub(&l->refs, 1) != 1) return;
    for (size_t i = 0; l->ch_names && i < l->nch; i++)
        free(l->ch_names[i]);
    for (size_t i = 0; l->ch_units && i < l->nch; i++)
        free(l->ch_units[i]);
    for (size_t i = 0; l->input_names && i < l->ninputs; i++)
        free(l->input_names[i]);
    free(l->ch_names);
    free(l->ch_units);
    free(l->input_names);
    free(l->channels_json);
    free(l->inputs_json);
    free(l);
}

/* The channels and inputs of a new core session, as every session of its
 * scenario shows them; NULL when out of memory. */
static tvsim__serve_layout *tvsim__layout_new(tvsim_session *sim)
{
    tvsim__serve_layout *l = calloc(1, sizeof *l);
    if (!l) return NULL;
    atomic_init(&l->refs, 1);
    l->nch = tvsim_session_channel_count(sim);
    l->ninputs = tvsim_session_input_count(sim);
    l->input_names = calloc(l->ninputs ? l->ninputs : 1, sizeof *l->input_names);
    l->ch_names = calloc(l->nch ? l->nch : 1, sizeof *l->ch_names);
    l->ch_units = calloc(l->nch ? l->nch : 1, sizeof *l->ch_units);
    int ok = l->input_names && l->ch_names && l->ch_units;
    for (size_t i = 0; ok && i < l->nch; i++) {
        const char *n = tvsim_session_channel_name(sim, i);
        const char *u = tvsim_session_channel_unit(sim, i);
        l->ch_names[i] = strdup(n ? n : "");
        l->ch_units[i] = strdup(u ? u : "");
        ok = l->ch_names[i] && l->ch_units[i];
    }
    for (size_t i = 0; ok && i < l->ninputs; i++) {
        const char *n = tvsim_session_input_name(sim, i);
        l->input_names[i] = strdup(n ? n : "");
        ok = l->input_names[i] != NULL;
    }
    /* Input metadata, read once here (the core session is not shared yet), for
     * clients to build their controls: unit, accepted range, value at t = 0. */
    if (ok) {
        tvsim__serve_buf ib;
        tvsim__serve_buf_init(&ib, 0);
        tvsim__serve_buf_str(&ib, "[");
        for (size_t i = 0; i < l->ninputs; i++) {
            const char *unit = "";
            double lo = 0, hi = 0, v = 0;
            tvsim_session_input_info(sim, i, &unit, &lo, &hi, &v);
            if (i) tvsim__serve_buf_str(&ib, ",");
            tvsim__serve_buf_str(&ib, "{\"name\":");
            tvsim__serve_buf_json_str(&ib, l->input_names[i]);
            tvsim__serve_buf_str(&ib, ",\"unit\":");
            tvsim__serve_buf_json_str(&ib, unit ? unit : "");
            tvsim__serve_buf_str(&ib, ",\"min\":");
            tvsim__serve_buf_double(&ib, lo);
            tvsim__serve_buf_str(&ib, ",\"max\":");
            tvsim__serve_buf_double(&ib, hi);
            tvsim__serve_buf_str(&ib, ",\"value\":");
            tvsim__serve_buf_double(&ib, v);
            tvsim__serve_buf_str(&ib, "}");
        }
        tvsim__serve_buf_str(&ib, "]");
        l->inputs_json = ib.data;
        ok = !ib.oom && l->inputs_json != NULL;
    }
    if (ok) {
        tvsim__serve_buf b;
        tvsim__serve_buf_init(&b, 0);
        tvsim__serve_buf_str(&b, "[");
        for (size_t i = 0; i < l->nch; i++) {
            tvsim__serve_buf_str(&b, i ? ",{\"name\":" : "{\"name\":");
            tvsim__serve_buf_json_str(&b, l->ch_names[i]);
            tvsim__serve_buf_str(&b, ",\"unit\":");
            tvsim__serve_buf_json_str(&b, l->ch_units[i]);
            tvsim__serve_buf_str(&b, "}");
        }
        tvsim__serve_buf_str(&b, "]");
        l->channels_json = b.data;
        ok = !b.oom && l->channels_json != NULL;
    }
    if (!ok) {
        tvsim__serve_layout_release(l);
        return NULL;
    }
    return l;
}

int tvsim__serve_session_create(tvsim__serve_server *srv, tvsim_scenario *sc,
                                const tvsim__serve_create_opts *o, tvsim__serve_layout **layout,
                                tvsim__serve_session **out, tvsim_error *err)
{
    *out = NULL;
    memset(err, 0, sizeof *err);
    if (o->sample_rate_hz > 0) {
        /* The same rate again (a cached scenario) keeps the core's shared copy. */
        int rc = tvsim_scenario_set_sample_rate(sc, o->sample_rate_hz);
        if (rc < 0) {
            err->code = rc;
            snprintf(err->path, sizeof err->path, "/sample_rate");
            snprintf(err->message, sizeof err->message, "/sample_rate: %s, got %g",
                     tvsim_strerror(rc), o->sample_rate_hz);
            return rc;
        }
    }
    tvsim_session *sim = NULL;
    int rc = tvsim_session_create(sc, &sim, err);
    if (rc < 0) return rc;
    tvsim__serve_session *s = calloc(1, sizeof *s);
    tvsim__serve_layout *l = *layout;
    if (l)
        atomic_fetch_add(&l->refs, 1);
    else
        l = tvsim__layout_new(sim);
    if (!s || !l) {
        tvsim_session_free(sim);
        tvsim__serve_layout_release(l);
        free(s);
        return TVSIM_ENOMEM;
    }
    *layout = l;
    s->srv = srv;
    s->sim = sim;
    s->layout = l;
    s->nch = l->nch;
    s->ninputs = l->ninputs;
    s->ch_names = l->ch_names;
    s->ch_units = l->ch_units;
    s->input_names = l->input_names;
    s->inputs_json = l->inputs_json;
    s->channels_json = l->channels_json;
    s->sample_rate_hz = tvsim_session_sample_rate(sim);
    s->duration_s = tvsim_scenario_duration(sc);
    s->ring_cap = (size_t)srv->opt.ring_frames;
    s->ring = calloc(s->ring_cap, sizeof *s->ring);
    /* The core keeps only what one tick makes (the worker reads after every advance):
     * two of the longest ticks (as-fast-as-read pacing), so a real-time tick is one
     * advance; a longer catch-up tick reads and advances again. */
    double tick_samples = ceil(2.0 * TVSIM__RING_TICK_S * s->sample_rate_hz);
    s->core_samples = tick_samples < TVSIM__RING_MIN_SAMPLES ? TVSIM__RING_MIN_SAMPLES
                      : tick_samples > TVSIM_SAMPLE_BUFFER   ? TVSIM_SAMPLE_BUFFER
                                                             : (size_t)tick_samples;
    if (tvsim_session_set_sample_capacity(sim, s->core_samples) != TVSIM_OK)
        s->core_samples = tvsim_session_sample_capacity(sim);
    int ok = s->ring != NULL;
    if (!ok || tvsim__serve_random_hex(s->id + 2, 32) || tvsim__serve_random_hex(s->token, 32)) {
        s->mu = (pthread_mutex_t)PTHREAD_MUTEX_INITIALIZER;
        tvsim__serve_session_free(s);
        return TVSIM_ENOMEM;
    }
    s->id[0] = 's';
    s->id[1] = '_';
    if (srv->opt.node_id[0]) {
        /* s_<node>_<hex>: a proxy can tell which node holds the session (deploy/). */
        char hex[33];
        snprintf(hex, sizeof hex, "%.32s", s->id + 2);
        snprintf(s->id, sizeof s->id, "s_%.32s_%.32s", srv->opt.node_id, hex);
    }
    pthread_mutex_init(&s->mu, NULL);
    s->heap_index = -1;
    s->state = o->paused ? TVSIM__SESSION_PAUSED : TVSIM__SESSION_RUNNING;
    s->pacing = o->pacing;
    s->speed = o->speed > 0 ? o->speed : 1.0;
    s->watchable = o->watchable;
    s->pacing_max = o->pacing == TVSIM__PACE_MAX;
    s->tick_period_ns = 20000000; /* 50 frames/s until someone subscribes */
    s->wall_anchor_ns = tvsim__serve_mono_ns();
    s->sim_anchor_s = 0.0;
    s->step_target_s = -1.0;
    *out = s;
    return 0;
}

static void tvsim__cmd_free(tvsim__serve_cmd *c)
{
    if (!c) return;
    free(c->names);
    free(c->values);
    free(c);
}

void tvsim__serve_session_free(tvsim__serve_session *s)
{
    if (!s) return;
    tvsim_session_free(s->sim);
    tvsim__serve_layout_release(s->layout);
    if (s->ring)
        for (uint64_t q = s->tail_seq; q < s->head_seq; q++)
            free(s->ring[q % s->ring_cap].data);
    free(s->ring);
    for (tvsim__serve_cmd *c = s->cmd_head, *n; c; c = n) {
        n = c->next;
        tvsim__cmd_free(c);
    }
    tvsim__cmd_free(s->step_cmd);
    for (tvsim__serve_msg *m = s->out_head, *n; m; m = n) {
        n = m->next;
        free(m);
    }
    pthread_mutex_destroy(&s->mu);
    free(s);
}

void tvsim__serve_session_command(tvsim__serve_session *s, tvsim__serve_cmd *cmd)
{
    cmd->next = NULL;
    pthread_mutex_lock(&s->mu);
    if (s->cmd_tail)
        s->cmd_tail->next = cmd;
    else
        s->cmd_head = cmd;
    s->cmd_tail = cmd;
    s->ncmd++;
    pthread_mutex_unlock(&s->mu);
    tvsim__serve_pool_wake(s->srv->pool, s);
}

/* ------------------------------------------------------------ worker side */

typedef struct tvsim__outbox {
    tvsim__serve_msg *head, *tail;
} tvsim__outbox;

static void tvsim__outbox_push(tvsim__outbox *ob, tvsim__serve_buf *b, uint64_t serial)
{
    if (b->oom || !b->data) return;
    tvsim__serve_msg *m = tvsim__serve_msg_new(b->data, b->len, serial);
    if (!m) return;
    if (ob->tail)
        ob->tail->next = m;
    else
        ob->head = m;
    ob->tail = m;
}

/* The message just pushed goes to a subscriber only after this tick's frames
 * (docs/protocol.md "event": `finished` comes after the last frame). The tick
 * sets after_seq to the ring's head when it publishes. */
#define TVSIM__AFTER_THIS_TICK UINT64_MAX
static void tvsim__outbox_after_frames(tvsim__outbox *ob)
{
    if (ob->tail) ob->tail->after_seq = TVSIM__AFTER_THIS_TICK;
}

static const char *tvsim__state_name(tvsim__serve_run_state st)
{
    switch (st) {
    case TVSIM__SESSION_RUNNING:
        return "running";
    case TVSIM__SESSION_PAUSED:
        return "paused";
    case TVSIM__SESSION_FINISHED:
        return "finished";
    default:
        return "error";
    }
}

static void tvsim__ack(tvsim__outbox *ob, const tvsim__serve_session *s, const tvsim__serve_cmd *c,
                       tvsim__serve_run_state st)
{
    if (!c->conn_serial) return; /* internal commands (orphan/adopt) are not answered */
    tvsim__serve_buf b;
    tvsim__serve_buf_init(&b, 0);
    tvsim__serve_buf_str(&b, "{\"type\":\"ack\"");
    if (c->req_id[0]) tvsim__serve_buf_printf(&b, ",\"id\":%s", c->req_id);
    tvsim__serve_buf_printf(&b, ",\"request\":\"%s\",\"session\":\"%s\",\"t\":", c->req_type,
                            s->id);
    tvsim__serve_buf_double(&b, tvsim_session_time(s->sim));
    tvsim__serve_buf_printf(&b, ",\"state\":\"%s\",\"speed\":", tvsim__state_name(st));
    tvsim__serve_buf_double(&b, s->speed);
    tvsim__serve_buf_printf(&b, ",\"pacing\":\"%s\"}",
                            s->pacing == TVSIM__PACE_MAX ? "max" : "realtime");
    tvsim__outbox_push(ob, &b, c->conn_serial);
    tvsim__serve_buf_free(&b);
}

static void tvsim__cmd_error(tvsim__outbox *ob, const tvsim__serve_session *s,
                             const tvsim__serve_cmd *c, const char *code, const char *path,
                             const char *message)
{
    if (!c->conn_serial) return;
    tvsim__serve_buf b;
    tvsim__serve_buf_init(&b, 0);
    tvsim__serve_buf_str(&b, "{\"type\":\"error\"");
    if (c->req_id[0]) tvsim__serve_buf_printf(&b, ",\"id\":%s", c->req_id);
    /* Like every error of a request: its type too, not only its id (docs/protocol.md). */
    if (c->req_type[0]) tvsim__serve_buf_printf(&b, ",\"request\":\"%s\"", c->req_type);
    tvsim__serve_buf_printf(&b, ",\"session\":\"%s\",\"code\":\"%s\",\"path\":", s->id, code);
    tvsim__serve_buf_json_str(&b, path);
    tvsim__serve_buf_str(&b, ",\"message\":");
    tvsim__serve_buf_json_str(&b, message);
    tvsim__serve_buf_str(&b, "}");
    tvsim__outbox_push(ob, &b, c->conn_serial);
    tvsim__serve_buf_free(&b);
}

static void tvsim__event(tvsim__outbox *ob, const tvsim__serve_session *s, double t,
                         const char *kind, const char *text)
{
    tvsim__serve_buf b;
    tvsim__serve_buf_init(&b, 0);
    tvsim__serve_buf_printf(&b, "{\"type\":\"event\",\"session\":\"%s\",\"t\":", s->id);
    tvsim__serve_buf_double(&b, t);
    tvsim__serve_buf_printf(&b, ",\"kind\":\"%s\",\"text\":", kind);
    tvsim__serve_buf_json_str(&b, text);
    tvsim__serve_buf_str(&b, "}");
    tvsim__outbox_push(ob, &b, 0);
    tvsim__serve_buf_free(&b);
}

static void tvsim__anchor(tvsim__serve_session *s, int64_t now_ns)
{
    s->wall_anchor_ns = now_ns;
    s->sim_anchor_s = tvsim_session_time(s->sim);
}

/* The step under way is answered: its ack carries the time it reached and
 * follows its frames (docs/protocol.md "step"). Also when a later command
 * (step, resume, reset) ends it early. */
static void tvsim__step_done(tvsim__serve_session *s, tvsim__outbox *ob, tvsim__serve_run_state st)
{
    if (!s->step_cmd) return;
    tvsim__ack(ob, s, s->step_cmd, st);
    tvsim__outbox_after_frames(ob);
    tvsim__cmd_free(s->step_cmd);
    s->step_cmd = NULL;
    s->step_target_s = -1.0;
}

/* Applies c; returns 1 when the session keeps c (a step, answered when done). */
static int tvsim__apply(tvsim__serve_session *s, tvsim__serve_cmd *c, tvsim__serve_run_state *st,
                        tvsim__outbox *ob, int64_t now_ns)
{
    char path[128], msg[300];
    switch (c->kind) {
    case TVSIM__CMD_SET:
        for (int i = 0; i < c->nset; i++) {
            int rc = tvsim_session_set_input(s->sim, c->names[i], c->values[i]);
            if (rc < 0) {
                snprintf(path, sizeof path, "/set/%s", c->names[i]);
                snprintf(msg, sizeof msg, "%s: %s, got %g", path, tvsim_strerror(rc), c->values[i]);
                tvsim__cmd_error(ob, s, c, "bad_value", path, msg);
                return 0;
            }
        }
        tvsim__ack(ob, s, c, *st);
        return 0;
    case TVSIM__CMD_PAUSE:
        if (*st == TVSIM__SESSION_RUNNING) *st = TVSIM__SESSION_PAUSED;
        s->orphan_paused = 0;
        tvsim__ack(ob, s, c, *st);
        return 0;
    case TVSIM__CMD_RESUME:
        if (*st == TVSIM__SESSION_FINISHED) {
            tvsim__cmd_error(ob, s, c, "bad_state", "/type",
                             "/type: the session reached its duration; reset it to run again");
            return 0;
        }
        tvsim__step_done(s, ob, *st); /* resuming ends a step under way */
        if (*st == TVSIM__SESSION_PAUSED) {
            *st = TVSIM__SESSION_RUNNING;
            tvsim__anchor(s, now_ns);
        }
        tvsim__ack(ob, s, c, *st);
        return 0;
    case TVSIM__CMD_RESET: {
        tvsim__step_done(s, ob, *st); /* answered where it got to, before t = 0 */
        int rc = tvsim_session_reset(s->sim);
        if (rc < 0) {
            snprintf(msg, sizeof msg, "reset failed: %s", tvsim_strerror(rc));
            tvsim__cmd_error(ob, s, c, "internal", "", msg);
            return 0;
        }
        s->epoch++;
        s->step_target_s = -1.0;
        if (*st != TVSIM__SESSION_PAUSED) *st = TVSIM__SESSION_RUNNING;
        tvsim__anchor(s, now_ns);
        tvsim__ack(ob, s, c, *st);
        return 0;
    }
    case TVSIM__CMD_STEP:
        if (*st != TVSIM__SESSION_PAUSED) {
            tvsim__cmd_error(ob, s, c, "bad_state", "/type",
                             "/type: step needs a paused session (send pause first)");
            return 0;
        }
        tvsim__step_done(s, ob, *st); /* a step under way ends where it got to */
        s->step_target_s = tvsim_session_time(s->sim) + c->value;
        s->step_cmd = c;
        return 1;
    case TVSIM__CMD_SPEED:
        if (c->value > 0) s->speed = c->value;
        if (c->pacing >= 0) s->pacing = (tvsim__serve_pacing)c->pacing;
        tvsim__anchor(s, now_ns);
        tvsim__ack(ob, s, c, *st);
        return 0;
    case TVSIM__CMD_ORPHAN:
        if (*st == TVSIM__SESSION_RUNNING) {
            *st = TVSIM__SESSION_PAUSED;
            s->orphan_paused = 1;
        }
        return 0;
    case TVSIM__CMD_ADOPT:
        if (s->orphan_paused && *st == TVSIM__SESSION_PAUSED) {
            *st = TVSIM__SESSION_RUNNING;
            tvsim__anchor(s, now_ns);
        }
        s->orphan_paused = 0;
        return 0;
    }
    return 0;
}

static void tvsim__ring_push(tvsim__serve_session *s, tvsim__serve_chunk *c, size_t max_samples)
{
    while (s->head_seq - s->tail_seq >= s->ring_cap ||
           (s->tail_seq < s->head_seq && s->ring_samples_used + c->n > max_samples)) {
        tvsim__serve_chunk *old = &s->ring[s->tail_seq % s->ring_cap];
        s->ring_samples_used -= old->n;
        free(old->data);
        old->data = NULL;
        s->tail_seq++;
    }
    c->seq = s->head_seq;
    s->ring[s->head_seq % s->ring_cap] = *c;
    s->head_seq++;
    s->ring_samples_used += c->n;
}

int64_t tvsim__serve_session_tick(tvsim__serve_session *s, int64_t now_ns)
{
    tvsim__serve_server *srv = s->srv;
    pthread_mutex_lock(&s->mu);
    tvsim__serve_cmd *cmds = s->cmd_head;
    s->cmd_head = s->cmd_tail = NULL;
    s->ncmd = 0;
    tvsim__serve_run_state st = s->state;
    int64_t period = s->tick_period_ns;
    uint64_t ahead = s->head_seq - s->consumed_seq;
    int has_subs = s->has_subs;
    pthread_mutex_unlock(&s->mu);

    tvsim__outbox ob = {NULL, NULL};
    for (tvsim__serve_cmd *c = cmds, *n; c; c = n) {
        n = c->next;
        if (st == TVSIM__SESSION_ERROR || !tvsim__apply(s, c, &st, &ob, now_ns)) tvsim__cmd_free(c);
    }

    /* How far to integrate in this tick. */
    double t0 = tvsim_session_time(s->sim);
    double target = t0;
    int stepping = s->step_target_s >= 0.0 && st == TVSIM__SESSION_PAUSED;
    if (stepping) {
        target = s->step_target_s;
    } else if (st == TVSIM__SESSION_RUNNING) {
        if (s->pacing == TVSIM__PACE_REALTIME)
            target = s->sim_anchor_s + (double)(now_ns - s->wall_anchor_ns) * 1e-9 * s->speed;
        else if (has_subs && ahead < TVSIM__MAX_AHEAD_FRAMES)
            target = t0 + TVSIM__MAX_TICK_SIM_S;
    }
    if (!stepping && target < s->duration_s) {
        /* Stop on a sample instant: one integrator call per tick instead of two (the
         * core integrates to t_end, which need not be a sample time). */
        double k = floor(target * s->sample_rate_hz + 1e-9);
        target = k / s->sample_rate_hz;
        if (target < t0) target = t0;
    }
    if (target > s->duration_s) target = s->duration_s;
    /* Keep one tick within half the ring; a session that cannot keep up falls behind
     * real time (re-anchored) instead of growing a backlog. */
    double max_span = 0.5 * (double)srv->opt.ring_samples / s->sample_rate_hz;
    if (target - t0 > max_span) {
        target = t0 + max_span;
        if (!stepping && s->pacing == TVSIM__PACE_REALTIME) {
            s->wall_anchor_ns = now_ns;
            s->sim_anchor_s = target;
        }
    }

    tvsim__serve_chunk chunk = {0};
    chunk.epoch = s->epoch;
    size_t cap = 0;
    int rc = 0;
    double t = t0;
    if (st != TVSIM__SESSION_ERROR && target > t0) {
        /* Each advance stops when the core's ring is full: at most max_span of samples
         * (half the server's ring) in core_samples at a time. */
        size_t max_calls = 4 + (size_t)(max_span * s->sample_rate_hz) / s->core_samples;
        for (size_t call = 0; call < max_calls; call++) {
            rc = tvsim_session_advance(s->sim, target);
            size_t got = tvsim_session_pending(s->sim);
            if (got && chunk.n + got > cap) {
                /* Exact on the first read (the usual case: one read per tick), so
                 * ring memory is what the samples need. */
                size_t ncap = cap ? cap * 2 : got;
                while (ncap < chunk.n + got)
                    ncap *= 2;
                double *d = realloc(chunk.data, ncap * s->nch * sizeof(double));
                if (d) {
                    chunk.data = d;
                    cap = ncap;
                }
            }
            /* Straight into the ring's chunk, no read buffer per session; out of
             * memory, they stay in the core (whose full ring stops the advance). */
            if (got && chunk.n + got <= cap)
                chunk.n += tvsim_session_read(s->sim, chunk.data + chunk.n * s->nch, got);
            double tn = tvsim_session_time(s->sim);
            if (rc < 0 || tn >= target - 1e-12 || tn <= t) {
                t = tn;
                break;
            }
            t = tn;
        }
        if (chunk.n) chunk.k0 = llround(chunk.data[0] * s->sample_rate_hz);
        if (t > t0) atomic_fetch_add(&srv->metrics.sim_us_live, (uint64_t)llround((t - t0) * 1e6));
    }
    /* A step is done at its target, or at the duration if that comes first. */
    int step_done =
        stepping && (t >= s->step_target_s - 1e-12 || t >= s->duration_s - 1e-12 || rc < 0);
    if (step_done) s->step_target_s = -1.0;

    tvsim_event ev[32];
    size_t nev;
    char errtext[600] = "";
    while ((nev = tvsim_session_read_events(s->sim, ev, 32)) > 0) {
        for (size_t i = 0; i < nev; i++) {
            const char *kind = ev[i].kind == TVSIM_EVENT_STICK        ? "stick"
                               : ev[i].kind == TVSIM_EVENT_SLIP       ? "slip"
                               : ev[i].kind == TVSIM_EVENT_INPUT      ? "input"
                               : ev[i].kind == TVSIM_EVENT_ERROR      ? "error"
                               : ev[i].kind == TVSIM_EVENT_SATURATION ? "saturation"
                               : ev[i].kind == TVSIM_EVENT_PHASE      ? "phase"
                                                                      : "other";
            if (ev[i].kind == TVSIM_EVENT_ERROR) continue; /* reported once, below */
            tvsim__event(&ob, s, ev[i].t, kind, ev[i].text);
        }
        if (nev < 32) break;
    }
    if (rc == TVSIM_ESOLVER || (rc < 0 && rc != TVSIM_ESTATE) ||
        (rc == TVSIM_ESTATE && st != TVSIM__SESSION_ERROR)) {
        const char *why = tvsim_session_error(s->sim);
        snprintf(errtext, sizeof errtext, "%s", why ? why : tvsim_strerror(rc));
        tvsim_solver_stats ss;
        tvsim_session_stats(s->sim, &ss);
        if (rc == TVSIM_ESOLVER && ss.steps >= srv->opt.max_tick_steps)
            snprintf(errtext + strlen(errtext), sizeof errtext - strlen(errtext),
                     " (a live session may take at most %ld solver steps per output "
                     "interval: --max-tick-steps)",
                     srv->opt.max_tick_steps);
        tvsim__event(&ob, s, t, "error", errtext);
        st = TVSIM__SESSION_ERROR;
        atomic_fetch_add(&srv->metrics.sessions_errored, 1);
    } else if (st == TVSIM__SESSION_RUNNING && t >= s->duration_s - 1e-9) {
        st = TVSIM__SESSION_FINISHED;
        tvsim__event(&ob, s, t, "finished", "the session reached its duration");
        tvsim__outbox_after_frames(&ob);
    }
    if (step_done || st == TVSIM__SESSION_ERROR) tvsim__step_done(s, &ob, st);

    int notify = 0;
    pthread_mutex_lock(&s->mu);
    if (chunk.n) {
        tvsim__ring_push(s, &chunk, (size_t)srv->opt.ring_samples);
        notify = 1;
    } else {
        free(chunk.data);
    }
    for (tvsim__serve_msg *m = ob.head; m; m = m->next)
        if (m->after_seq == TVSIM__AFTER_THIS_TICK) m->after_seq = s->head_seq;
    if (ob.head) {
        if (s->out_tail)
            s->out_tail->next = ob.head;
        else
            s->out_head = ob.head;
        s->out_tail = ob.tail;
        notify = 1;
    }
    if (st != s->state) notify = 1;
    if (st == TVSIM__SESSION_ERROR && s->state != TVSIM__SESSION_ERROR)
        snprintf(s->error_text, sizeof s->error_text, "%s", errtext);
    s->state = st;
    s->t_now = t;
    s->pacing_max = s->pacing == TVSIM__PACE_MAX;
    ahead = s->head_seq - s->consumed_seq;
    has_subs = s->has_subs;
    period = s->tick_period_ns;
    pthread_mutex_unlock(&s->mu);
    if (notify) tvsim__serve_mark_dirty(srv, s);
    atomic_fetch_add(&srv->metrics.ticks, 1);

    /* When to come back. */
    int64_t next = -1;
    if (st == TVSIM__SESSION_RUNNING && s->pacing == TVSIM__PACE_REALTIME) {
        /* Ticks fall on a common grid (multiples of the period on the monotonic
         * clock): sessions with the same rate tick together, so the service thread
         * wakes once per batch and writes many frames per poll round. */
        next = (now_ns / period + 1) * period;
        if (next - now_ns < period / 4) next += period; /* just ticked late: skip a slot */
    } else if (st == TVSIM__SESSION_RUNNING && has_subs && ahead < TVSIM__MAX_AHEAD_FRAMES) {
        next = now_ns;
    } else if (s->step_target_s >= 0.0) {
        next = now_ns;
    }
    s->next_due_ns = next > 0 ? next : 0;
    return next;
}
