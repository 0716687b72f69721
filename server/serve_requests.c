/* The requests of tvsim.v1 (docs/protocol.md): one handler per message type, in
 * a table from which dispatch and the "known types" message come, plus the
 * field readers they share. Service thread only. */
#include "serve_internal.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

void tvsim__serve_reply_error(const tvsim__serve_req *r, const char *session, const char *code,
                              const char *path, const char *fmt, ...)
{
    char msg[1024];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    tvsim__serve_buf b;
    tvsim__serve_buf_init(&b, 0);
    tvsim__serve_buf_str(&b, "{\"type\":\"error\"");
    if (r->id[0]) tvsim__serve_buf_printf(&b, ",\"id\":%s", r->id);
    if (r->type) {
        tvsim__serve_buf_str(&b, ",\"request\":");
        tvsim__serve_buf_json_str(&b, r->type);
    }
    if (session) tvsim__serve_buf_printf(&b, ",\"session\":\"%s\"", session);
    tvsim__serve_buf_printf(&b, ",\"code\":\"%s\",\"path\":", code);
    tvsim__serve_buf_json_str(&b, path);
    tvsim__serve_buf_str(&b, ",\"message\":");
    tvsim__serve_buf_json_str(&b, msg);
    tvsim__serve_buf_str(&b, "}");
    atomic_fetch_add(&r->c->srv->metrics.ws_errors_out, 1);
    tvsim__serve_conn_send_buf(r->c, &b);
}

static void tvsim__reply_start(tvsim__serve_buf *b, const tvsim__serve_req *r, const char *type)
{
    tvsim__serve_buf_init(b, 0);
    tvsim__serve_buf_printf(b, "{\"type\":\"%s\"", type);
    if (r->id[0]) tvsim__serve_buf_printf(b, ",\"id\":%s", r->id);
}

typedef int (*tvsim__handler)(tvsim__serve_req *r, const cJSON *msg);

/* Refuses unknown and repeated fields of obj (at JSON pointer base) with the
 * core's messages and suggestions, as REST and batches do (tvsim/json.h). */
static int tvsim__check_fields(tvsim__serve_req *r, const char *session, const cJSON *obj,
                               const char *base, const char *const *known)
{
    tvsim_error err;
    const char *code = tvsim__serve_check_fields(obj, base, known, &err);
    if (!code) return 0;
    tvsim__serve_reply_error(r, session, code, err.path, "%s", err.message);
    return -1;
}

/* The fields of a subscribe object inside create (a subscribe message's, less
 * type, id, session and token). */
static const char *const tvsim__nested_subscribe_fields[] = {"channels", "rate",     "decimate",
                                                             "policy",   "encoding", NULL};

/* Reads an optional number in [lo, hi]; returns 0 (absent: *v untouched), -1 on error. */
static int tvsim__get_number(tvsim__serve_req *r, const cJSON *obj, const char *field,
                             const char *base, double lo, double hi, double *v)
{
    const cJSON *it = cJSON_GetObjectItemCaseSensitive(obj, field);
    if (!it) return 0;
    char path[300];
    snprintf(path, sizeof path, "%s", base);
    tvsim__serve_path_push(path, sizeof path, field);
    if (!cJSON_IsNumber(it)) {
        tvsim__serve_reply_error(r, NULL, "bad_type", path, "%s: must be a number", path);
        return -1;
    }
    if (!isfinite(it->valuedouble) || it->valuedouble < lo || it->valuedouble > hi) {
        tvsim__serve_reply_error(r, NULL, "bad_value", path, "%s: must be in [%g, %g], got %g",
                                 path, lo, hi, it->valuedouble);
        return -1;
    }
    *v = it->valuedouble;
    return 0;
}

static int tvsim__get_bool(tvsim__serve_req *r, const cJSON *obj, const char *field,
                           const char *base, int *v)
{
    const cJSON *it = cJSON_GetObjectItemCaseSensitive(obj, field);
    if (!it) return 0;
    if (!cJSON_IsBool(it)) {
        char path[300];
        snprintf(path, sizeof path, "%s", base);
        tvsim__serve_path_push(path, sizeof path, field);
        tvsim__serve_reply_error(r, NULL, "bad_type", path, "%s: must be true or false", path);
        return -1;
    }
    *v = cJSON_IsTrue(it);
    return 0;
}

/* Finds the session named by "session"; replies with the error when it cannot. */
static tvsim__serve_session *tvsim__get_session(tvsim__serve_req *r, const cJSON *msg)
{
    const cJSON *id = cJSON_GetObjectItemCaseSensitive(msg, "session");
    if (!id) {
        tvsim__serve_reply_error(r, NULL, "missing_field", "/session",
                                 "/session: a \"%s\" message needs the session id", r->type);
        return NULL;
    }
    if (!cJSON_IsString(id)) {
        tvsim__serve_reply_error(r, NULL, "bad_type", "/session", "/session: must be a string");
        return NULL;
    }
    tvsim__serve_session *s = tvsim__serve_registry_find(r->c->srv, id->valuestring);
    if (s && !tvsim__serve_auth_owns(&r->c->who, s->owner_key)) s = NULL; /* another key's */
    if (!s)
        tvsim__serve_reply_error(r, NULL, "not_found", "/session", "/session: no session \"%.64s\"",
                                 id->valuestring);
    return s;
}

/* Compares a presented token with the session's in constant time (no timing oracle). */
static int tvsim__token_ok(const char *given, const char *token)
{
    size_t n = strlen(token);
    if (strlen(given) != n) return 0;
    unsigned char diff = 0;
    for (size_t i = 0; i < n; i++)
        diff |= (unsigned char)(given[i] ^ token[i]);
    return diff == 0;
}

/* 1 when the connection may control s (its owner, or the message carries its token). */
static int tvsim__may_control(tvsim__serve_req *r, const cJSON *msg, tvsim__serve_session *s)
{
    if (s->owner == r->c) return 1;
    const cJSON *tok = cJSON_GetObjectItemCaseSensitive(msg, "token");
    if (tok && !cJSON_IsString(tok)) {
        tvsim__serve_reply_error(r, s->id, "bad_type", "/token", "/token: must be a string");
        return -1;
    }
    return tok && tvsim__token_ok(tok->valuestring, s->token);
}

static tvsim__serve_session *tvsim__controlled(tvsim__serve_req *r, const cJSON *msg)
{
    tvsim__serve_session *s = tvsim__get_session(r, msg);
    if (!s) return NULL;
    int ok = tvsim__may_control(r, msg, s);
    if (ok < 0) return NULL;
    if (!ok) {
        tvsim__serve_reply_error(r, s->id, "forbidden", "/session",
                                 "/session: this connection does not control session %s (only its "
                                 "creator, or a client presenting its token, may)",
                                 s->id);
        return NULL;
    }
    return s;
}

static tvsim__serve_cmd *tvsim__cmd_new(tvsim__serve_req *r, tvsim__serve_cmd_kind kind)
{
    tvsim__serve_cmd *c = calloc(1, sizeof *c);
    if (!c) return NULL;
    c->kind = kind;
    c->conn_serial = r->c->serial;
    snprintf(c->req_id, sizeof c->req_id, "%s", r->id);
    snprintf(c->req_type, sizeof c->req_type, "%s", r->type);
    c->pacing = -1;
    return c;
}

static int tvsim__parse_subscribe(tvsim__serve_req *r, tvsim__serve_session *s, const cJSON *m,
                                  const char *base, int read_only, int dry_run);

static void tvsim__session_info(tvsim__serve_buf *b, const tvsim__serve_session *s)
{
    tvsim__serve_buf_printf(b, ",\"session\":\"%s\",\"channels\":%s,\"inputs\":[", s->id,
                            s->channels_json);
    for (size_t i = 0; i < s->ninputs; i++) {
        if (i) tvsim__serve_buf_str(b, ",");
        tvsim__serve_buf_json_str(b, s->input_names[i]);
    }
    tvsim__serve_buf_str(b, "],\"input_info\":");
    tvsim__serve_buf_str(b, s->inputs_json ? s->inputs_json : "[]");
    tvsim__serve_buf_str(b, ",\"sample_rate\":");
    tvsim__serve_buf_double(b, s->sample_rate_hz);
    tvsim__serve_buf_str(b, ",\"duration\":");
    tvsim__serve_buf_double(b, s->duration_s);
    /* The scenario's mechanism, axle and driveline label, so a dashboard can label
     * the session. */
    tvsim__serve_buf_str(b, ",\"mechanism\":");
    if (s->mechanism[0])
        tvsim__serve_buf_json_str(b, s->mechanism);
    else
        tvsim__serve_buf_str(b, "null");
    tvsim__serve_buf_str(b, ",\"axle\":");
    if (s->axle[0])
        tvsim__serve_buf_json_str(b, s->axle);
    else
        tvsim__serve_buf_str(b, "null");
    tvsim__serve_buf_str(b, ",\"driveline\":");
    if (s->driveline[0])
        tvsim__serve_buf_json_str(b, s->driveline);
    else
        tvsim__serve_buf_str(b, "null");
}

/* The labels of created and attached, from the core's reading of the scenario
 * (docs/protocol.md "created"): mechanism is the rear axle's when it is driven,
 * else the front's; axle is "front", "rear" or "both" (both driven, or the four
 * in-wheel motors), none for a rig or a custom driveline. */
static void tvsim__driveline_labels(tvsim__serve_session *s, const tvsim_scenario *sc)
{
    const char *f = tvsim_scenario_axle_mechanism(sc, 0);
    const char *r = tvsim_scenario_axle_mechanism(sc, 1);
    const char *mode = tvsim_scenario_mode(sc);
    int front = f && strcmp(f, "none"), rear = r && strcmp(r, "none");
    const char *m = rear ? r : front ? f : NULL;
    const char *axle = NULL;
    if (m && !(mode && !strcmp(mode, "rig")) && strcmp(m, "custom"))
        axle = !strcmp(m, "in_wheel") || (front && rear) ? "both" : rear ? "rear" : "front";
    snprintf(s->mechanism, sizeof s->mechanism, "%s", m ? m : "");
    snprintf(s->axle, sizeof s->axle, "%s", axle ? axle : "");
    tvsim_scenario_driveline_label(sc, s->driveline, sizeof s->driveline);
}

/* The scenario document of a create: "scenario", or "preset" plus "overrides". */
static cJSON *tvsim__resolve_scenario(tvsim__serve_req *r, const cJSON *msg, const char **base)
{
    tvsim__serve_server *srv = r->c->srv;
    const cJSON *sc = cJSON_GetObjectItemCaseSensitive(msg, "scenario");
    const cJSON *preset = cJSON_GetObjectItemCaseSensitive(msg, "preset");
    const cJSON *ov = cJSON_GetObjectItemCaseSensitive(msg, "overrides");
    if ((sc != NULL) == (preset != NULL)) {
        tvsim__serve_reply_error(r, NULL, "missing_field", "/scenario",
                                 "/scenario: give exactly one of \"scenario\" (a document) or "
                                 "\"preset\" (a name)");
        return NULL;
    }
    if (ov && !cJSON_IsObject(ov)) {
        tvsim__serve_reply_error(r, NULL, "bad_type", "/overrides",
                                 "/overrides: must be an object (a JSON merge patch)");
        return NULL;
    }
    cJSON *doc = NULL;
    if (sc) {
        if (!cJSON_IsObject(sc)) {
            tvsim__serve_reply_error(r, NULL, "bad_type", "/scenario",
                                     "/scenario: must be a scenario object");
            return NULL;
        }
        doc = cJSON_Duplicate(sc, 1);
        *base = "/scenario";
    } else {
        char why[300];
        if (!cJSON_IsString(preset)) {
            tvsim__serve_reply_error(r, NULL, "bad_type", "/preset", "/preset: must be a string");
            return NULL;
        }
        doc = tvsim__serve_load_preset(srv, preset->valuestring, why, sizeof why);
        if (!doc) {
            tvsim__serve_reply_error(r, NULL, "bad_value", "/preset", "/preset: %s", why);
            return NULL;
        }
        *base = "/overrides";
    }
    if (doc && ov) tvsim__serve_merge_patch(doc, ov);
    if (!doc) tvsim__serve_reply_error(r, NULL, "internal", "", "out of memory");
    return doc;
}

static int tvsim__parse_pacing(tvsim__serve_req *r, const cJSON *msg, int *pacing)
{
    const cJSON *p = cJSON_GetObjectItemCaseSensitive(msg, "pacing");
    if (!p) return 0;
    if (cJSON_IsString(p) && !strcmp(p->valuestring, "realtime")) {
        *pacing = TVSIM__PACE_REALTIME;
        return 0;
    }
    if (cJSON_IsString(p) && !strcmp(p->valuestring, "max")) {
        *pacing = TVSIM__PACE_MAX;
        return 0;
    }
    tvsim__serve_reply_error(r, NULL, "bad_value", "/pacing",
                             "/pacing: must be \"realtime\" or \"max\"");
    return -1;
}

/* A live session shares the workers with every other: its solver may take at most
 * max_steps internal steps per output interval (--max-tick-steps), so a scenario
 * the integrator cannot get through (road mu 0 under an AYC axle) ends with an
 * error event instead of holding a worker for seconds. A smaller value given by
 * the scenario stays. */
static void tvsim__cap_solver_steps(cJSON *doc, long cap)
{
    if (!cJSON_IsObject(doc)) return;
    cJSON *solver = cJSON_GetObjectItemCaseSensitive(doc, "solver");
    if (!solver) solver = cJSON_AddObjectToObject(doc, "solver");
    if (!cJSON_IsObject(solver)) return; /* the parser reports it */
    cJSON *ms = cJSON_GetObjectItemCaseSensitive(solver, "max_steps");
    if (!ms)
        cJSON_AddNumberToObject(solver, "max_steps", (double)cap);
    else if (cJSON_IsNumber(ms) && ms->valuedouble > (double)cap)
        cJSON_SetNumberValue(ms, (double)cap);
}

/* Sessions per remote address and per key (docs/security.md): one client cannot
 * take every slot. 1 when refused (the reply is sent). */
static int tvsim__session_quota(tvsim__serve_req *r)
{
    tvsim__serve_server *srv = r->c->srv;
    int by_addr = 0, by_key = 0;
    for (size_t b = 0; b < srv->nbuckets; b++)
        for (tvsim__serve_session *s = srv->buckets[b]; s; s = s->hash_next) {
            if (!strcmp(s->owner_addr, r->c->remote)) by_addr++;
            if (r->c->who.checked && !strcmp(s->owner_key, r->c->who.key)) by_key++;
        }
    if (by_addr >= srv->opt.max_sessions_per_addr) {
        tvsim__serve_reply_error(r, NULL, "too_many_sessions", "",
                                 "%s owns %d live sessions, the limit per address "
                                 "(--max-sessions-per-addr); close one first",
                                 r->c->remote, by_addr);
        return 1;
    }
    if (r->c->who.checked && by_key >= srv->opt.key_max_sessions) {
        tvsim__serve_reply_error(r, NULL, "quota_exceeded", "",
                                 "quota key-max-sessions: the key \"%s\" owns %d live sessions, "
                                 "its limit; close one first",
                                 r->c->who.key, by_key);
        return 1;
    }
    return 0;
}

static int tvsim__on_create(tvsim__serve_req *r, const cJSON *msg)
{
    tvsim__serve_server *srv = r->c->srv;
    if (srv->stopping) {
        tvsim__serve_reply_error(r, NULL, "shutting_down", "", "the server is shutting down");
        return 0;
    }
    if ((int)srv->nsessions >= srv->opt.max_sessions) {
        tvsim__serve_reply_error(r, NULL, "too_many_sessions", "",
                                 "the server runs its limit of %d sessions", srv->opt.max_sessions);
        return 0;
    }
    if (r->c->owned >= srv->opt.max_conn_sessions) {
        tvsim__serve_reply_error(r, NULL, "too_many_sessions", "",
                                 "this connection owns its limit of %d sessions; close one first",
                                 srv->opt.max_conn_sessions);
        return 0;
    }
    if (tvsim__session_quota(r)) return 0;
    tvsim__serve_create_opts o = {0};
    o.speed = 1.0;
    int pacing = TVSIM__PACE_REALTIME;
    if (tvsim__get_number(r, msg, "sample_rate", "", 1e-3, 100000, &o.sample_rate_hz) ||
        tvsim__get_number(r, msg, "speed", "", 1e-3, 1000, &o.speed) ||
        tvsim__get_bool(r, msg, "paused", "", &o.paused) ||
        tvsim__get_bool(r, msg, "watchable", "", &o.watchable) ||
        tvsim__parse_pacing(r, msg, &pacing))
        return 0;
    o.pacing = (tvsim__serve_pacing)pacing;
    const cJSON *sub = cJSON_GetObjectItemCaseSensitive(msg, "subscribe");
    if (sub && !cJSON_IsObject(sub) && !cJSON_IsTrue(sub)) {
        tvsim__serve_reply_error(r, NULL, "bad_type", "/subscribe",
                                 "/subscribe: must be true or a subscribe object");
        return 0;
    }
    const char *base = "/scenario";
    cJSON *doc = tvsim__resolve_scenario(r, msg, &base);
    if (!doc) return 0;
    tvsim__cap_solver_steps(doc, r->c->srv->opt.max_tick_steps);
    char *text = tvsim_json_print(doc, 0);
    cJSON_Delete(doc);
    if (!text) {
        tvsim__serve_reply_error(r, NULL, "internal", "", "out of memory");
        return 0;
    }
    tvsim_scenario *sc = NULL;
    tvsim_error err;
    memset(&err, 0, sizeof err);
    size_t len = strlen(text);
    /* The same document as an earlier create: its parsed scenario, so the sessions
     * share the core's copy and their layout (memory per session). */
    tvsim__serve_scn *cached = tvsim__serve_scn_find(srv, text, len, o.sample_rate_hz);
    int rc = cached ? TVSIM_OK : tvsim_scenario_parse(text, len, &sc, &err);
    if (rc < 0) {
        free(text);
        char path[400];
        snprintf(path, sizeof path, "%s%s", base, err.path);
        tvsim__serve_reply_error(r, NULL, "bad_scenario", path, "%s%s%s", base,
                                 err.path[0] ? "" : ": ", err.message);
        return 0;
    }
    if (cached) {
        sc = cached->sc;
        atomic_fetch_add(&srv->metrics.scenario_cache_hits, 1);
    }
    tvsim__serve_layout *layout = cached ? cached->layout : NULL;
    tvsim__serve_session *s = NULL;
    rc = tvsim__serve_session_create(srv, sc, &o, &layout, &s, &err);
    if (rc == 0) tvsim__driveline_labels(s, sc);
    if (cached && !cached->layout && rc == 0) {
        atomic_fetch_add(&layout->refs, 1); /* the cache's hold */
        cached->layout = layout;
    }
    if (!cached && (rc < 0 || !tvsim__serve_scn_add(srv, text, len, o.sample_rate_hz, sc,
                                                    rc == 0 ? layout : NULL)))
        tvsim_scenario_free(sc);
    free(text);
    if (rc < 0) {
        char path[400];
        snprintf(path, sizeof path, "%s",
                 err.path[0] == '/' && !strcmp(err.path, "/sample_rate") ? err.path : base);
        tvsim__serve_reply_error(r, NULL, rc == TVSIM_ENOMEM ? "internal" : "bad_scenario", path,
                                 "%s", err.message[0] ? err.message : tvsim_strerror(rc));
        return 0;
    }
    if (sub) {
        cJSON *empty = cJSON_CreateObject();
        int bad =
            tvsim__parse_subscribe(r, s, cJSON_IsObject(sub) ? sub : empty, "/subscribe", 0, 1);
        cJSON_Delete(empty);
        if (bad) {
            tvsim__serve_session_free(s); /* never registered nor scheduled */
            return 0;
        }
    }
    s->owner = r->c;
    s->owner_serial = r->c->serial;
    snprintf(s->owner_key, sizeof s->owner_key, "%s", r->c->who.key);
    snprintf(s->owner_addr, sizeof s->owner_addr, "%s", r->c->remote);
    r->c->owned++;
    tvsim__serve_registry_add(srv, s);
    tvsim__serve_audit(srv, r->c->who.key, r->c->remote, "session.create", s->id, "ok");
    atomic_fetch_add(&srv->metrics.sessions_created, 1);
    tvsim__serve_buf b;
    tvsim__reply_start(&b, r, "created");
    tvsim__session_info(&b, s);
    tvsim__serve_buf_printf(
        &b, ",\"token\":\"%s\",\"state\":\"%s\",\"pacing\":\"%s\",\"speed\":", s->token,
        o.paused ? "paused" : "running", pacing == TVSIM__PACE_MAX ? "max" : "realtime");
    tvsim__serve_buf_double(&b, s->speed);
    tvsim__serve_buf_printf(&b, ",\"watchable\":%s", s->watchable ? "true" : "false");
    /* Where to reconnect and attach: this node, through the proxy (docs/deploy.md). */
    tvsim__serve_buf_str(&b, ",\"node\":");
    tvsim__serve_buf_json_str(&b, srv->opt.node_id);
    char url[sizeof srv->opt.public_url + 48];
    snprintf(url, sizeof url, "%s%s%s", srv->opt.public_url, srv->opt.node_id[0] ? "?node=" : "",
             srv->opt.node_id);
    tvsim__serve_buf_str(&b, ",\"reconnect\":");
    tvsim__serve_buf_json_str(&b, url);
    tvsim__serve_buf_str(&b, "}");
    tvsim__serve_conn_send_buf(r->c, &b);
    if (sub) {
        tvsim__serve_req r2 = *r;
        r2.type = "subscribe";
        cJSON *empty = cJSON_CreateObject();
        tvsim__parse_subscribe(&r2, s, cJSON_IsObject(sub) ? sub : empty, "/subscribe", 0, 0);
        cJSON_Delete(empty);
    }
    tvsim__serve_pool_add(srv->pool, s);
    return 0;
}

static int tvsim__parse_subscribe(tvsim__serve_req *r, tvsim__serve_session *s, const cJSON *m,
                                  const char *base, int read_only, int dry_run)
{
    /* dry_run: validate only (create checks its nested subscribe before it commits). */
    const char *sid = dry_run ? NULL : s->id;
    /* The nested form inside create: its fields are subscribe's. */
    if (strcmp(base, "") && tvsim__check_fields(r, sid, m, base, tvsim__nested_subscribe_fields))
        return -1;
    double rate = 50, dec = 1;
    if (tvsim__get_number(r, m, "rate", base, 0.1, 1000, &rate) ||
        tvsim__get_number(r, m, "decimate", base, 1, 100000, &dec))
        return -1;
    if (dec != floor(dec)) {
        char path[300];
        snprintf(path, sizeof path, "%s/decimate", base);
        tvsim__serve_reply_error(r, sid, "bad_value", path, "%s: must be a whole number, got %g",
                                 path, dec);
        return -1;
    }
    tvsim__serve_policy policy = TVSIM__POLICY_DROP;
    const cJSON *pol = cJSON_GetObjectItemCaseSensitive(m, "policy");
    if (pol) {
        if (cJSON_IsString(pol) && !strcmp(pol->valuestring, "drop"))
            policy = TVSIM__POLICY_DROP;
        else if (cJSON_IsString(pol) && !strcmp(pol->valuestring, "disconnect"))
            policy = TVSIM__POLICY_DISCONNECT;
        else {
            char path[300];
            snprintf(path, sizeof path, "%s/policy", base);
            tvsim__serve_reply_error(r, sid, "bad_value", path,
                                     "%s: must be \"drop\" or \"disconnect\"", path);
            return -1;
        }
    }
    tvsim__serve_encoding encoding = TVSIM__ENC_JSON;
    const cJSON *enc = cJSON_GetObjectItemCaseSensitive(m, "encoding");
    if (enc) {
        char path[300];
        snprintf(path, sizeof path, "%s/encoding", base);
        if (!cJSON_IsString(enc)) {
            tvsim__serve_reply_error(r, sid, "bad_type", path,
                                     "%s: must be a string: \"json\", \"f32\" or \"f64\"", path);
            return -1;
        }
        if (!strcmp(enc->valuestring, "json"))
            encoding = TVSIM__ENC_JSON;
        else if (!strcmp(enc->valuestring, "f32"))
            encoding = TVSIM__ENC_F32;
        else if (!strcmp(enc->valuestring, "f64"))
            encoding = TVSIM__ENC_F64;
        else {
            tvsim__serve_reply_error(r, sid, "bad_value", path,
                                     "%s: must be \"json\", \"f32\" or \"f64\", got \"%.32s\"",
                                     path, enc->valuestring);
            return -1;
        }
    }
    const cJSON *ch = cJSON_GetObjectItemCaseSensitive(m, "channels");
    size_t n = s->nch;
    int *idx = NULL;
    if (ch) {
        if (!cJSON_IsArray(ch) || cJSON_GetArraySize(ch) == 0) {
            char path[300];
            snprintf(path, sizeof path, "%s/channels", base);
            tvsim__serve_reply_error(r, sid, "bad_type", path,
                                     "%s: must be a non-empty array of channel names", path);
            return -1;
        }
        n = (size_t)cJSON_GetArraySize(ch);
        idx = calloc(n, sizeof *idx);
        size_t i = 0;
        const cJSON *c;
        cJSON_ArrayForEach(c, ch)
        {
            int k = cJSON_IsString(c) ? tvsim__serve_session_channel(s, c->valuestring) : -1;
            if (k < 0) {
                char path[300];
                snprintf(path, sizeof path, "%s/channels/%zu", base, i);
                if (cJSON_IsString(c))
                    tvsim__serve_reply_error(r, sid, "bad_value", path,
                                             "%s: no channel named \"%.64s\" (see the channel list "
                                             "in \"created\")",
                                             path, c->valuestring);
                else
                    tvsim__serve_reply_error(r, sid, "bad_type", path, "%s: must be a string",
                                             path);
                free(idx);
                return -1;
            }
            if (idx) idx[i] = k;
            i++;
        }
    } else {
        idx = calloc(n ? n : 1, sizeof *idx);
        for (size_t i = 0; idx && i < n; i++)
            idx[i] = (int)i;
    }
    if (!idx) {
        tvsim__serve_reply_error(r, sid, "internal", "", "out of memory");
        return -1;
    }
    if (dry_run) {
        free(idx);
        return 0;
    }
    tvsim__serve_sub *u = tvsim__serve_sub_attach(r->c, s);
    if (!u) {
        free(idx);
        tvsim__serve_reply_error(r, s->id, "internal", "", "out of memory");
        return -1;
    }
    free(u->idx);
    u->idx = idx;
    u->n = n;
    u->rate_hz = rate;
    u->period_ns = (int64_t)(1e9 / rate);
    u->decimate = (int)dec;
    u->policy = policy;
    u->encoding = encoding;
    u->next_send_ns = 0;
    tvsim__serve_sub_changed(s);
    tvsim__serve_buf b;
    tvsim__reply_start(&b, r, "subscribed");
    tvsim__serve_buf_printf(&b, ",\"session\":\"%s\",\"channels\":[", s->id);
    for (size_t i = 0; i < n; i++) {
        if (i) tvsim__serve_buf_str(&b, ",");
        tvsim__serve_buf_json_str(&b, s->ch_names[idx[i]]);
    }
    tvsim__serve_buf_str(&b, "],\"units\":[");
    for (size_t i = 0; i < n; i++) {
        if (i) tvsim__serve_buf_str(&b, ",");
        tvsim__serve_buf_json_str(&b, s->ch_units[idx[i]]);
    }
    tvsim__serve_buf_str(&b, "],\"rate\":");
    tvsim__serve_buf_double(&b, rate);
    tvsim__serve_buf_printf(&b, ",\"decimate\":%d,\"policy\":\"%s\",\"dt\":", u->decimate,
                            policy == TVSIM__POLICY_DROP ? "drop" : "disconnect");
    tvsim__serve_buf_double(&b, u->decimate / s->sample_rate_hz);
    tvsim__serve_buf_printf(&b, ",\"encoding\":\"%s\"",
                            encoding == TVSIM__ENC_F32   ? "f32"
                            : encoding == TVSIM__ENC_F64 ? "f64"
                                                         : "json");
    tvsim__serve_buf_printf(&b, ",\"read_only\":%s}", read_only ? "true" : "false");
    tvsim__serve_conn_send_buf(r->c, &b);
    tvsim__serve_sub_ready(u);
    tvsim__serve_conn_wake(r->c);
    tvsim__serve_pool_wake(r->c->srv->pool, s);
    return 0;
}

static int tvsim__on_subscribe(tvsim__serve_req *r, const cJSON *msg)
{
    tvsim__serve_session *s = tvsim__get_session(r, msg);
    if (!s) return 0;
    int ctl = tvsim__may_control(r, msg, s);
    if (ctl < 0) return 0;
    if (!ctl && !s->watchable) {
        tvsim__serve_reply_error(r, s->id, "forbidden", "/session",
                                 "/session: session %s is not watchable; its owner did not allow "
                                 "read-only watchers",
                                 s->id);
        return 0;
    }
    tvsim__parse_subscribe(r, s, msg, "", !ctl, 0);
    return 0;
}

static int tvsim__on_unsubscribe(tvsim__serve_req *r, const cJSON *msg)
{
    tvsim__serve_session *s = tvsim__get_session(r, msg);
    if (!s) return 0;
    tvsim__serve_sub *u = tvsim__serve_sub_find(r->c, s);
    if (!u) {
        tvsim__serve_reply_error(r, s->id, "not_subscribed", "/session",
                                 "/session: this connection is not subscribed to %s", s->id);
        return 0;
    }
    tvsim__serve_sub_free(u);
    tvsim__serve_buf b;
    tvsim__reply_start(&b, r, "unsubscribed");
    tvsim__serve_buf_printf(&b, ",\"session\":\"%s\"}", s->id);
    tvsim__serve_conn_send_buf(r->c, &b);
    return 0;
}

static int tvsim__on_control(tvsim__serve_req *r, const cJSON *msg)
{
    tvsim__serve_session *s = tvsim__controlled(r, msg);
    if (!s) return 0;
    const cJSON *set = cJSON_GetObjectItemCaseSensitive(msg, "set");
    if (!cJSON_IsObject(set) || cJSON_GetArraySize(set) == 0 || cJSON_GetArraySize(set) > 64) {
        tvsim__serve_reply_error(r, s->id, set ? "bad_type" : "missing_field", "/set",
                                 "/set: must be an object of 1..64 input names and values, like "
                                 "{\"steer\": 0.02}");
        return 0;
    }
    int n = cJSON_GetArraySize(set);
    tvsim__serve_cmd *c = tvsim__cmd_new(r, TVSIM__CMD_SET);
    if (c) {
        c->names = calloc((size_t)n, sizeof *c->names);
        c->values = calloc((size_t)n, sizeof *c->values);
    }
    if (!c || !c->names || !c->values) {
        if (c) {
            free(c->names);
            free(c->values);
            free(c);
        }
        tvsim__serve_reply_error(r, s->id, "internal", "", "out of memory");
        return 0;
    }
    const cJSON *it;
    cJSON_ArrayForEach(it, set)
    {
        char path[300] = "/set";
        tvsim__serve_path_push(path, sizeof path, it->string);
        const char *err = NULL;
        double v = 0;
        if (!tvsim__serve_session_has_input(s, it->string))
            err = "unknown";
        else if (cJSON_IsBool(it))
            v = cJSON_IsTrue(it) ? 1.0 : 0.0; /* on/off switches are inputs 0/1 */
        else if (!cJSON_IsNumber(it))
            err = "type";
        else if (!isfinite(it->valuedouble))
            err = "finite";
        else
            v = it->valuedouble;
        if (err) {
            if (!strcmp(err, "unknown")) {
                char list[600] = "";
                for (size_t i = 0; i < s->ninputs && strlen(list) < 500; i++)
                    snprintf(list + strlen(list), sizeof list - strlen(list), "%s%s", i ? ", " : "",
                             s->input_names[i]);
                tvsim__serve_reply_error(r, s->id, "unknown_input", path,
                                         "%s: session %s has no input \"%.64s\" (inputs: %s)", path,
                                         s->id, it->string, list);
            } else if (!strcmp(err, "type")) {
                tvsim__serve_reply_error(r, s->id, "bad_type", path,
                                         "%s: must be a number or a boolean", path);
            } else {
                tvsim__serve_reply_error(r, s->id, "bad_value", path, "%s: must be finite", path);
            }
            free(c->names);
            free(c->values);
            free(c);
            return 0;
        }
        snprintf(c->names[c->nset], sizeof c->names[0], "%s", it->string);
        c->values[c->nset++] = v;
    }
    tvsim__serve_session_command(s, c);
    return 0;
}

static int tvsim__on_simple(tvsim__serve_req *r, const cJSON *msg, tvsim__serve_cmd_kind kind)
{
    tvsim__serve_session *s = tvsim__controlled(r, msg);
    if (!s) return 0;
    tvsim__serve_cmd *c = tvsim__cmd_new(r, kind);
    if (!c) {
        tvsim__serve_reply_error(r, s->id, "internal", "", "out of memory");
        return 0;
    }
    tvsim__serve_session_command(s, c);
    return 0;
}

static int tvsim__on_pause(tvsim__serve_req *r, const cJSON *msg)
{
    return tvsim__on_simple(r, msg, TVSIM__CMD_PAUSE);
}

static int tvsim__on_resume(tvsim__serve_req *r, const cJSON *msg)
{
    return tvsim__on_simple(r, msg, TVSIM__CMD_RESUME);
}

static int tvsim__on_reset(tvsim__serve_req *r, const cJSON *msg)
{
    return tvsim__on_simple(r, msg, TVSIM__CMD_RESET);
}

static int tvsim__on_step(tvsim__serve_req *r, const cJSON *msg)
{
    tvsim__serve_session *s = tvsim__controlled(r, msg);
    if (!s) return 0;
    double dt = 1.0 / s->sample_rate_hz;
    if (tvsim__get_number(r, msg, "dt", "", 1e-6, 60, &dt)) return 0;
    tvsim__serve_cmd *c = tvsim__cmd_new(r, TVSIM__CMD_STEP);
    if (!c) return 0;
    c->value = dt;
    tvsim__serve_session_command(s, c);
    return 0;
}

static int tvsim__on_speed(tvsim__serve_req *r, const cJSON *msg)
{
    tvsim__serve_session *s = tvsim__controlled(r, msg);
    if (!s) return 0;
    double factor = -1;
    int pacing = -1;
    if (tvsim__get_number(r, msg, "factor", "", 1e-3, 1000, &factor) ||
        tvsim__parse_pacing(r, msg, &pacing))
        return 0;
    if (factor < 0 && pacing < 0) {
        tvsim__serve_reply_error(
            r, s->id, "missing_field", "/factor",
            "/factor: give a speed factor, a pacing (\"realtime\" or \"max\"), "
            "or both");
        return 0;
    }
    tvsim__serve_cmd *c = tvsim__cmd_new(r, TVSIM__CMD_SPEED);
    if (!c) return 0;
    c->value = factor;
    c->pacing = pacing;
    pthread_mutex_lock(&s->mu);
    if (pacing >= 0) s->pacing_max = pacing == TVSIM__PACE_MAX;
    pthread_mutex_unlock(&s->mu);
    tvsim__serve_session_command(s, c);
    return 0;
}

static int tvsim__on_close(tvsim__serve_req *r, const cJSON *msg)
{
    tvsim__serve_session *s = tvsim__controlled(r, msg);
    if (!s) return 0;
    tvsim__serve_audit(r->c->srv, r->c->who.key, r->c->remote, "session.close", s->id, "ok");
    tvsim__serve_session_close(r->c->srv, s, r, "closed", "closed by the client");
    return 0;
}

/* share: the owner allows (or stops allowing) read-only watchers. Watchers already
 * subscribed keep their stream when sharing stops; new ones are refused. */
static int tvsim__on_share(tvsim__serve_req *r, const cJSON *msg)
{
    tvsim__serve_session *s = tvsim__controlled(r, msg);
    if (!s) return 0;
    const cJSON *w = cJSON_GetObjectItemCaseSensitive(msg, "watchable");
    if (!cJSON_IsBool(w)) {
        tvsim__serve_reply_error(r, s->id, w ? "bad_type" : "missing_field", "/watchable",
                                 "/watchable: must be true or false");
        return 0;
    }
    s->watchable = cJSON_IsTrue(w);
    tvsim__serve_buf b;
    tvsim__reply_start(&b, r, "shared");
    tvsim__serve_buf_printf(&b, ",\"session\":\"%s\",\"watchable\":%s}", s->id,
                            s->watchable ? "true" : "false");
    tvsim__serve_conn_send_buf(r->c, &b);
    return 0;
}

static int tvsim__on_attach(tvsim__serve_req *r, const cJSON *msg)
{
    tvsim__serve_session *s = tvsim__get_session(r, msg);
    if (!s) return 0;
    const cJSON *tok = cJSON_GetObjectItemCaseSensitive(msg, "token");
    if (!cJSON_IsString(tok) || !tvsim__token_ok(tok->valuestring, s->token)) {
        tvsim__serve_reply_error(r, s->id, tok ? "forbidden" : "missing_field", "/token",
                                 "/token: attaching to session %s needs its control token", s->id);
        return 0;
    }
    if (s->owner != r->c) {
        if (r->c->owned >= r->c->srv->opt.max_conn_sessions) {
            tvsim__serve_reply_error(r, s->id, "too_many_sessions", "",
                                     "this connection owns its limit of %d sessions",
                                     r->c->srv->opt.max_conn_sessions);
            return 0;
        }
        if (s->owner) s->owner->owned--;
        s->owner = r->c;
        s->owner_serial = r->c->serial;
        r->c->owned++;
    }
    int was_orphan = s->orphan_since_ns != 0;
    s->orphan_since_ns = 0;
    tvsim__serve_buf b;
    tvsim__reply_start(&b, r, "attached");
    tvsim__session_info(&b, s);
    pthread_mutex_lock(&s->mu);
    double t = s->t_now;
    pthread_mutex_unlock(&s->mu);
    tvsim__serve_buf_str(&b, ",\"t\":");
    tvsim__serve_buf_double(&b, t);
    tvsim__serve_buf_str(&b, "}");
    tvsim__serve_conn_send_buf(r->c, &b);
    if (was_orphan) {
        tvsim__serve_cmd *c = tvsim__cmd_new(r, TVSIM__CMD_ADOPT);
        if (c) {
            c->conn_serial = 0;
            tvsim__serve_session_command(s, c);
        }
    }
    return 0;
}

static int tvsim__on_ping(tvsim__serve_req *r, const cJSON *msg)
{
    tvsim__serve_buf b;
    tvsim__reply_start(&b, r, "pong");
    tvsim__serve_buf_printf(&b, ",\"sessions\":%zu}", r->c->srv->nsessions);
    tvsim__serve_conn_send_buf(r->c, &b);
    return 0;
}

/* hello: the connection's API key, when the handshake carried none (docs/protocol.md). */
static int tvsim__on_hello(tvsim__serve_req *r, const cJSON *msg)
{
    tvsim__serve_conn *c = r->c;
    const cJSON *key = cJSON_GetObjectItemCaseSensitive(msg, "key");
    if (key && !cJSON_IsString(key)) {
        tvsim__serve_conn_refuse(c, "unauthorized", "/key: must be a string (an API key)");
        return 0;
    }
    char why[300];
    tvsim__serve_who who;
    int rc = tvsim__serve_auth_key(c->srv, key ? key->valuestring : NULL, &who, why, sizeof why);
    if (rc) {
        tvsim__serve_conn_refuse(c, rc == 503 ? "store_unavailable" : "unauthorized", "%s%s",
                                 rc == 401 && !key ? "/key: " : "", why);
        return 0;
    }
    int was = c->authed && c->who.checked;
    c->who = who;
    c->authed = 1;
    tvsim__serve_buf b;
    tvsim__reply_start(&b, r, "welcome");
    tvsim__serve_buf_printf(&b, ",\"auth\":%s,\"key\":", who.checked ? "true" : "false");
    if (who.checked)
        tvsim__serve_buf_json_str(&b, who.key);
    else
        tvsim__serve_buf_str(&b, "null");
    tvsim__serve_buf_printf(&b, ",\"role\":\"%s\"}", tvsim__auth_role_name(who.role));
    tvsim__serve_conn_send_buf(c, &b);
    if (who.checked && !was) tvsim__serve_conn_key_limit(c);
    return 0;
}

/* Each message type's fields (docs/protocol.md "Client to server"). */
static const char *const tvsim__f_create[] = {"type",      "id",          "scenario",  "preset",
                                              "overrides", "sample_rate", "pacing",    "speed",
                                              "paused",    "watchable",   "subscribe", NULL};
static const char *const tvsim__f_attach[] = {"type", "id", "session", "token", NULL};
static const char *const tvsim__f_subscribe[] = {
    "type", "id", "session", "token", "channels", "rate", "decimate", "policy", "encoding", NULL};
static const char *const tvsim__f_unsubscribe[] = {"type", "id", "session", NULL};
static const char *const tvsim__f_control[] = {"type", "id", "session", "token", "set", NULL};
static const char *const tvsim__f_session[] = {"type", "id", "session", "token", NULL};
static const char *const tvsim__f_step[] = {"type", "id", "session", "token", "dt", NULL};
static const char *const tvsim__f_speed[] = {"type",   "id",     "session", "token",
                                             "factor", "pacing", NULL};
static const char *const tvsim__f_share[] = {"type", "id", "session", "token", "watchable", NULL};
static const char *const tvsim__f_ping[] = {"type", "id", NULL};
static const char *const tvsim__f_hello[] = {"type", "id", "key", NULL};

/* Every message type the protocol has: its handler and its fields, which are
 * checked before the handler runs. The "known" list of an unknown type's error
 * is read from here. */
static const struct {
    const char *type;
    tvsim__handler fn;
    const char *const *fields;
    int role; /* the least role that may send it (viewer: watch only) */
} tvsim__handlers[] = {
    {"create", tvsim__on_create, tvsim__f_create, TVSIM__ROLE_RUNNER},
    {"attach", tvsim__on_attach, tvsim__f_attach, TVSIM__ROLE_RUNNER},
    {"subscribe", tvsim__on_subscribe, tvsim__f_subscribe, TVSIM__ROLE_VIEWER},
    {"unsubscribe", tvsim__on_unsubscribe, tvsim__f_unsubscribe, TVSIM__ROLE_VIEWER},
    {"control", tvsim__on_control, tvsim__f_control, TVSIM__ROLE_RUNNER},
    {"pause", tvsim__on_pause, tvsim__f_session, TVSIM__ROLE_RUNNER},
    {"resume", tvsim__on_resume, tvsim__f_session, TVSIM__ROLE_RUNNER},
    {"reset", tvsim__on_reset, tvsim__f_session, TVSIM__ROLE_RUNNER},
    {"step", tvsim__on_step, tvsim__f_step, TVSIM__ROLE_RUNNER},
    {"speed", tvsim__on_speed, tvsim__f_speed, TVSIM__ROLE_RUNNER},
    {"share", tvsim__on_share, tvsim__f_share, TVSIM__ROLE_RUNNER},
    {"close", tvsim__on_close, tvsim__f_session, TVSIM__ROLE_RUNNER},
    {"ping", tvsim__on_ping, tvsim__f_ping, TVSIM__ROLE_VIEWER},
    {"hello", tvsim__on_hello, tvsim__f_hello, TVSIM__ROLE_NONE},
};

#define TVSIM__NHANDLERS (sizeof tvsim__handlers / sizeof tvsim__handlers[0])

void tvsim__serve_ws_handle_message(tvsim__serve_conn *c, const char *data, size_t len)
{
    tvsim__serve_req r = {c, "", NULL};
    atomic_fetch_add(&c->srv->metrics.ws_messages_in, 1);
    /* Token bucket: a sustained rate with a burst allowance. */
    int64_t now = tvsim__serve_mono_ns();
    c->tokens += (double)(now - c->tokens_ns) * 1e-9 * c->srv->opt.max_msg_rate_hz;
    if (c->tokens > c->srv->opt.msg_burst) c->tokens = c->srv->opt.msg_burst;
    c->tokens_ns = now;
    if (c->tokens < 1.0) {
        tvsim__serve_reply_error(&r, NULL, "rate_limited", "",
                                 "more than %g messages per second on this connection; message "
                                 "dropped",
                                 c->srv->opt.max_msg_rate_hz);
        return;
    }
    c->tokens -= 1.0;
    if (!tvsim__serve_utf8_valid((const unsigned char *)data, len)) {
        tvsim__serve_reply_error(&r, NULL, "bad_utf8", "", "the message is not valid UTF-8");
        return;
    }
    cJSON *msg = tvsim__serve_parse_one(data, len);
    if (!c->authed) {
        /* Access control is on and the handshake had no key: hello comes first. */
        const cJSON *t = cJSON_GetObjectItemCaseSensitive(msg, "type");
        if (!cJSON_IsString(t) || strcmp(t->valuestring, "hello")) {
            tvsim__serve_conn_refuse(c, "unauthorized",
                                     "this server needs an API key: send {\"type\":\"hello\","
                                     "\"key\":\"KEY\"} first, or the header \"Authorization: "
                                     "Bearer KEY\" with the handshake");
            cJSON_Delete(msg);
            return;
        }
    }
    if (!msg) {
        tvsim__serve_reply_error(&r, NULL, "bad_json", "",
                                 "the message is not one valid JSON value");
        return;
    }
    if (!cJSON_IsObject(msg)) {
        tvsim__serve_reply_error(&r, NULL, "bad_message", "", "a message must be a JSON object");
        goto out;
    }
    const cJSON *id = cJSON_GetObjectItemCaseSensitive(msg, "id");
    if (id) {
        if (cJSON_IsNumber(id) && isfinite(id->valuedouble)) {
            if (id->valuedouble == floor(id->valuedouble) && fabs(id->valuedouble) < 9e15)
                snprintf(r.id, sizeof r.id, "%.0f", id->valuedouble);
            else
                snprintf(r.id, sizeof r.id, "%.17g", id->valuedouble);
        } else if (cJSON_IsString(id) && strlen(id->valuestring) <= 64) {
            tvsim__serve_buf b;
            tvsim__serve_buf_init(&b, 0);
            tvsim__serve_buf_json_str(&b, id->valuestring);
            if (!b.oom && b.len < sizeof r.id) snprintf(r.id, sizeof r.id, "%s", b.data);
            tvsim__serve_buf_free(&b);
        } else {
            tvsim__serve_reply_error(&r, NULL, "bad_value", "/id",
                                     "/id: must be a number or a string of at most 64 characters");
            goto out;
        }
    }
    const cJSON *type = cJSON_GetObjectItemCaseSensitive(msg, "type");
    if (!type) {
        tvsim__serve_reply_error(&r, NULL, "missing_field", "/type",
                                 "/type: every message needs a type");
        goto out;
    }
    if (!cJSON_IsString(type)) {
        tvsim__serve_reply_error(&r, NULL, "bad_type", "/type", "/type: must be a string");
        goto out;
    }
    for (size_t i = 0; i < TVSIM__NHANDLERS; i++) {
        if (!strcmp(type->valuestring, tvsim__handlers[i].type)) {
            r.type = tvsim__handlers[i].type;
            if (c->who.role < tvsim__handlers[i].role) {
                tvsim__serve_reply_error(&r, NULL, "forbidden", "/type",
                                         "/type: the key \"%s\" has the role %s, which may only "
                                         "watch; \"%s\" needs the role %s",
                                         c->who.key, tvsim__auth_role_name(c->who.role), r.type,
                                         tvsim__auth_role_name(tvsim__handlers[i].role));
                goto out;
            }
            if (!tvsim__check_fields(&r, NULL, msg, "", tvsim__handlers[i].fields))
                tvsim__handlers[i].fn(&r, msg);
            goto out;
        }
    }
    char known[400] = "";
    for (size_t i = 0; i < TVSIM__NHANDLERS; i++)
        snprintf(known + strlen(known), sizeof known - strlen(known), "%s%s", i ? ", " : "",
                 tvsim__handlers[i].type);
    tvsim__serve_reply_error(&r, NULL, "unknown_type", "/type",
                             "/type: unknown message type \"%.64s\" (known: %s)", type->valuestring,
                             known);
out:
    cJSON_Delete(msg);
}
