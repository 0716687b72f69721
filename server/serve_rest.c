/* HTTP on the shared port: REST under /api/v1 (docs/rest.md), /metrics, and the
 * dashboard's static files. Service thread only; runs go to the worker pool and
 * their replies come back through the mailbox. */
#include "out.h"
#include "serve_internal.h"
#include "serve_design.h"

#include <dirent.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <time.h>

#define TVSIM__HTTP_CHUNK 16384 /* body bytes per writeable callback */

enum {
    TVSIM__M_OTHER = 0,
    TVSIM__M_GET,
    TVSIM__M_POST,
    TVSIM__M_DELETE,
    TVSIM__M_PUT,
    TVSIM__M_PATCH,
    TVSIM__M_OPTIONS
};

typedef struct tvsim__http {
    int method;
    char path[1024];
    tvsim__serve_buf body;
    int body_too_big;
    int status;
    char *resp;
    size_t resp_len, resp_off;
    const char *ctype;
    char location[128];
    char allow[64];
    const char *csp;  /* a Content-Security-Policy for this answer (the report page), or NULL */
    int page_headers; /* the dashboard's security headers, as its static files get */
    char origin[256];
    int headers_sent;
    tvsim__serve_job *job; /* a POST /runs in the pool */
    int in_use;
    int want_body;        /* POST/PUT/PATCH: the request is routed once its body is in */
    int close_after;      /* the request was refused before its body: close once answered */
    tvsim__serve_who who; /* the API key the request came with (serve_auth.c) */
    char remote[64];      /* the client's address, for the audit log */
} tvsim__http;

#define TVSIM__MAX_URL_BYTES    8192  /* longer request targets get 414 */
#define TVSIM__MAX_HEADER_BYTES 16384 /* more header bytes get 431 */

/* RFC 9110 §15 reason phrases: lws writes none for most codes. */
static const char *tvsim__reason(int status)
{
    switch (status) {
    case 200:
        return "OK";
    case 201:
        return "Created";
    case 202:
        return "Accepted";
    case 204:
        return "No Content";
    case 206:
        return "Partial Content";
    case 304:
        return "Not Modified";
    case 400:
        return "Bad Request";
    case 401:
        return "Unauthorized";
    case 403:
        return "Forbidden";
    case 404:
        return "Not Found";
    case 405:
        return "Method Not Allowed";
    case 409:
        return "Conflict";
    case 411:
        return "Length Required";
    case 413:
        return "Content Too Large";
    case 414:
        return "URI Too Long";
    case 415:
        return "Unsupported Media Type";
    case 416:
        return "Range Not Satisfiable";
    case 421:
        return "Misdirected Request";
    case 422:
        return "Unprocessable Content";
    case 429:
        return "Too Many Requests";
    case 431:
        return "Request Header Fields Too Large";
    case 500:
        return "Internal Server Error";
    case 501:
        return "Not Implemented";
    case 503:
        return "Service Unavailable";
    default:
        return status < 300 ? "OK" : status < 500 ? "Client Error" : "Server Error";
    }
}

/* Replaces the HTTP/1.x status line lws wrote at start with one that has a reason
 * phrase; *p moves by the difference. 0, or -1 when it does not fit. */
static int tvsim__fix_status_line(unsigned char *start, unsigned char **p, unsigned char *end,
                                  int status)
{
    size_t used = (size_t)(*p - start);
    if (used < 12 || memcmp(start, "HTTP/1.", 7)) return 0; /* not HTTP/1 (h2): as is */
    unsigned char *eol = memchr(start, '\n', used);
    if (!eol) return 0;
    char line[96];
    int n = snprintf(line, sizeof line, "%.8s %d %s\r\n", (const char *)start, status,
                     tvsim__reason(status));
    size_t old_len = (size_t)(eol + 1 - start);
    size_t rest = used - old_len;
    if (n <= 0 || start + (size_t)n + rest >= end) return -1;
    memmove(start + n, eol + 1, rest);
    memcpy(start, line, (size_t)n);
    *p = start + (size_t)n + rest;
    return 0;
}

size_t tvsim__serve_http_pss_size(void)
{
    return sizeof(tvsim__http);
}

static void tvsim__http_reset(tvsim__http *h)
{
    tvsim__serve_buf_free(&h->body);
    free(h->resp);
    if (h->job) h->job->abandoned = 1;
    memset(h, 0, sizeof *h);
}

static void tvsim__respond(struct lws *wsi, tvsim__http *h, int status, const char *ctype,
                           char *body)
{
    free(h->resp);
    h->status = status;
    h->ctype = ctype;
    h->resp = body;
    h->resp_len = body ? strlen(body) : 0;
    h->resp_off = 0;
    if (wsi) lws_callback_on_writable(wsi);
}

static void tvsim__respond_error(struct lws *wsi, tvsim__http *h, int status, const char *code,
                                 const char *path, const char *fmt, ...)
    __attribute__((format(printf, 6, 7)));

static void tvsim__respond_error(struct lws *wsi, tvsim__http *h, int status, const char *code,
                                 const char *path, const char *fmt, ...)
{
    char msg[1024];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    tvsim__respond(wsi, h, status, "application/json", tvsim__serve_error_body(code, path, msg));
}

/* The request's headers and query: from lws, or for an in-process request
 * (tvsim__serve_http_request, wsi NULL) from srv->http_in. Same results as lws:
 * the length, 0 when absent, -1 when the value does not fit. */
static int tvsim__hdr_len(const tvsim__serve_server *srv, struct lws *wsi, enum lws_token_indexes t)
{
    if (wsi) return lws_hdr_total_length(wsi, t);
    const char *v = srv->http_in ? srv->http_in->hdr[t] : NULL;
    return v ? (int)strlen(v) : 0;
}

static int tvsim__hdr_copy(const tvsim__serve_server *srv, struct lws *wsi, char *buf, int cap,
                           enum lws_token_indexes t)
{
    if (wsi) return lws_hdr_copy(wsi, buf, cap, t);
    int n = tvsim__hdr_len(srv, wsi, t);
    if (n >= cap) return -1;
    if (n) memcpy(buf, srv->http_in->hdr[t], (size_t)n);
    buf[n] = '\0';
    return n;
}

/* The value of the query argument name ("a=1&b=2"), NULL when absent. */
static const char *tvsim__urlarg(const tvsim__serve_server *srv, struct lws *wsi, const char *name,
                                 char *buf, int cap)
{
    if (wsi) return lws_get_urlarg_by_name(wsi, name, buf, cap);
    const char *q = srv->http_in ? srv->http_in->hdr[WSI_TOKEN_HTTP_URI_ARGS] : NULL;
    size_t nl = strlen(name);
    for (; q && *q; q += strcspn(q, "&"), q += *q == '&') {
        size_t al = strcspn(q, "&");
        if (al > nl && !strncmp(q, name, nl) && q[nl] == '=') {
            snprintf(buf, (size_t)cap, "%.*s", (int)(al - nl - 1), q + nl + 1);
            return buf;
        }
    }
    return NULL;
}

static int tvsim__method(const tvsim__serve_server *srv, struct lws *wsi)
{
    if (tvsim__hdr_len(srv, wsi, WSI_TOKEN_GET_URI)) return TVSIM__M_GET;
    if (tvsim__hdr_len(srv, wsi, WSI_TOKEN_POST_URI)) return TVSIM__M_POST;
    if (tvsim__hdr_len(srv, wsi, WSI_TOKEN_DELETE_URI)) return TVSIM__M_DELETE;
    if (tvsim__hdr_len(srv, wsi, WSI_TOKEN_PUT_URI)) return TVSIM__M_PUT;
    if (tvsim__hdr_len(srv, wsi, WSI_TOKEN_PATCH_URI)) return TVSIM__M_PATCH;
    if (tvsim__hdr_len(srv, wsi, WSI_TOKEN_OPTIONS_URI)) return TVSIM__M_OPTIONS;
    return TVSIM__M_OTHER;
}

/* The dashboard's response headers (docs/security.md "Security headers"): its own
 * scripts only, no plugins, framed only by itself, no MIME sniffing, no referrer. */
static const char *const tvsim__dashboard_headers[][2] = {
    {"content-security-policy:",
     "default-src 'self'; script-src 'self'; style-src 'self' 'unsafe-inline'; "
     "img-src 'self' data: blob:; connect-src 'self'; frame-src 'self'; object-src 'none'; "
     "base-uri 'self'; form-action 'self'; frame-ancestors 'self'"},
    {"x-content-type-options:", "nosniff"},
    {"x-frame-options:", "SAMEORIGIN"},
    {"referrer-policy:", "no-referrer"},
};

static int tvsim__security_headers(struct lws *wsi, unsigned char **p, unsigned char *end)
{
    for (size_t i = 0; i < sizeof tvsim__dashboard_headers / sizeof tvsim__dashboard_headers[0];
         i++) {
        const char *v = tvsim__dashboard_headers[i][1];
        if (lws_add_http_header_by_name(wsi, (const unsigned char *)tvsim__dashboard_headers[i][0],
                                        (const unsigned char *)v, (int)strlen(v), p, end))
            return -1;
    }
    return 0;
}

static int tvsim__write_headers(struct lws *wsi, tvsim__serve_server *srv, tvsim__http *h)
{
    unsigned char buf[LWS_PRE + 4096];
    unsigned char *start = buf + LWS_PRE, *p = start, *end = buf + sizeof buf - 1;
    if (lws_add_http_common_headers(wsi, (unsigned int)h->status,
                                    h->ctype ? h->ctype : "text/plain", h->resp_len, &p, end))
        return -1;
    if (tvsim__fix_status_line(start, &p, end, h->status)) return -1;
    if (h->location[0] && lws_add_http_header_by_name(wsi, (const unsigned char *)"location:",
                                                      (const unsigned char *)h->location,
                                                      (int)strlen(h->location), &p, end))
        return -1;
    if (h->allow[0] && lws_add_http_header_by_name(
                           wsi, (const unsigned char *)"allow:", (const unsigned char *)h->allow,
                           (int)strlen(h->allow), &p, end))
        return -1;
    if (lws_add_http_header_by_name(wsi, (const unsigned char *)"cache-control:",
                                    (const unsigned char *)"no-store", 8, &p, end) ||
        lws_add_http_header_by_name(wsi, (const unsigned char *)"x-content-type-options:",
                                    (const unsigned char *)"nosniff", 7, &p, end))
        return -1;
    for (size_t i = 0; h->page_headers &&
                       i < sizeof tvsim__dashboard_headers / sizeof tvsim__dashboard_headers[0];
         i++) {
        const char *k = tvsim__dashboard_headers[i][0], *v = tvsim__dashboard_headers[i][1];
        if (strcmp(k, "x-content-type-options:") && /* added above, for every answer */
            lws_add_http_header_by_name(wsi, (const unsigned char *)k, (const unsigned char *)v,
                                        (int)strlen(v), &p, end))
            return -1;
    }
    if (h->csp &&
        lws_add_http_header_by_name(wsi, (const unsigned char *)"content-security-policy:",
                                    (const unsigned char *)h->csp, (int)strlen(h->csp), &p, end))
        return -1;
    if (h->status == 401) { /* RFC 6750 §3: the scheme the client must use */
        static const char wa[] = "Bearer realm=\"tvsim\"";
        if (lws_add_http_header_by_name(wsi, (const unsigned char *)"www-authenticate:",
                                        (const unsigned char *)wa, (int)strlen(wa), &p, end))
            return -1;
    }
    /* CORS only when configured, and only for the configured origin (or any). */
    const char *co = srv->opt.cors_origin;
    if (co[0] && h->origin[0] && (!strcmp(co, "*") || !strcmp(co, h->origin))) {
        const char *val = !strcmp(co, "*") ? "*" : h->origin;
        if (lws_add_http_header_by_name(wsi, (const unsigned char *)"access-control-allow-origin:",
                                        (const unsigned char *)val, (int)strlen(val), &p, end) ||
            lws_add_http_header_by_name(
                wsi, (const unsigned char *)"vary:", (const unsigned char *)"Origin", 6, &p, end))
            return -1;
        if (h->method == TVSIM__M_OPTIONS) {
            static const char m[] = "GET, POST, DELETE, OPTIONS";
            static const char hd[] = "Content-Type";
            if (lws_add_http_header_by_name(wsi,
                                            (const unsigned char *)"access-control-allow-methods:",
                                            (const unsigned char *)m, (int)strlen(m), &p, end) ||
                lws_add_http_header_by_name(wsi,
                                            (const unsigned char *)"access-control-allow-headers:",
                                            (const unsigned char *)hd, (int)strlen(hd), &p, end) ||
                lws_add_http_header_by_name(wsi, (const unsigned char *)"access-control-max-age:",
                                            (const unsigned char *)"600", 3, &p, end))
                return -1;
        }
    }
    return lws_finalize_write_http_header(wsi, start, &p, end) ? -1 : 0;
}

static int tvsim__http_writeable(struct lws *wsi, tvsim__serve_server *srv, tvsim__http *h)
{
    if (!h->status) return 0; /* still waiting for a worker */
    if (!h->headers_sent) {
        if (tvsim__write_headers(wsi, srv, h)) return -1;
        h->headers_sent = 1;
        if (h->resp_len) {
            lws_callback_on_writable(wsi);
            return 0;
        }
    } else {
        size_t n = h->resp_len - h->resp_off;
        if (n > TVSIM__HTTP_CHUNK) n = TVSIM__HTTP_CHUNK;
        unsigned char buf[LWS_PRE + TVSIM__HTTP_CHUNK];
        memcpy(buf + LWS_PRE, h->resp + h->resp_off, n);
        int last = h->resp_off + n >= h->resp_len;
        if (lws_write(wsi, buf + LWS_PRE, n, last ? LWS_WRITE_HTTP_FINAL : LWS_WRITE_HTTP) < (int)n)
            return -1;
        h->resp_off += n;
        if (!last) {
            lws_callback_on_writable(wsi);
            return 0;
        }
    }
    free(h->resp);
    h->resp = NULL;
    h->status = 0;
    if (h->close_after) return -1; /* the unread body must not be taken for a request */
    return lws_http_transaction_completed(wsi) ? -1 : 0;
}

/* ------------------------------------------------------------- handlers */

static void tvsim__on_health(struct lws *wsi, tvsim__serve_server *srv, tvsim__http *h)
{
    tvsim__serve_buf b;
    tvsim__serve_buf_init(&b, 0);
    tvsim__serve_buf_printf(&b,
                            "{\"status\":\"%s\",\"version\":\"%s\",\"protocol\":\"%s\","
                            "\"sessions\":%zu,\"connections\":%zu,\"workers\":%d,"
                            "\"batch_runs_queued\":%ld,\"uptime_s\":",
                            srv->stopping                       ? "stopping"
                            : !tvsim__serve_agent_store_up(srv) ? "degraded"
                                                                : "ok",
                            tvsim_version(), TVSIM__SERVE_PROTOCOL, srv->nsessions, srv->nconns,
                            srv->opt.workers, atomic_load(&srv->batch_queued));
    tvsim__serve_buf_double(&b, tvsim__serve_wall_s() - srv->started_wall_s);
    /* Whether requests need a key: the dashboard asks for one when they do. */
    int auth = tvsim__serve_auth_on(srv);
    tvsim__serve_buf_printf(&b, ",\"auth\":{\"mode\":\"%s\",\"required\":%s}", srv->opt.auth,
                            auth != 0 ? "true" : "false");
    tvsim__serve_agent_health(srv, &b);
    tvsim__serve_buf_str(&b, "}");
    tvsim__respond(wsi, h, 200, "application/json", b.data);
}

/* Worker side of POST /validate: a multi-megabyte scenario takes a while to parse
 * and check, so it never runs on the service thread (docs/security.md). */
void tvsim__serve_rest_validate_job(tvsim__serve_server *srv, tvsim__serve_job *job)
{
    (void)srv;
    const char *body = job->scenario_json ? job->scenario_json : "";
    if (!tvsim__serve_utf8_valid((const unsigned char *)body, job->scenario_len)) {
        job->http_status = 400;
        job->body = tvsim__serve_error_body("bad_utf8", "", "the body is not valid UTF-8");
        return;
    }
    tvsim_scenario *sc = NULL;
    tvsim_error err;
    memset(&err, 0, sizeof err);
    int rc = tvsim_scenario_parse(body, job->scenario_len, &sc, &err);
    if (rc < 0) {
        job->http_status = 400;
        job->body = tvsim__serve_error_body("bad_scenario", err.path, err.message);
        return;
    }
    tvsim__serve_buf b;
    tvsim__serve_buf_init(&b, 0);
    tvsim__serve_buf_str(&b, "{\"valid\":true,\"name\":");
    tvsim__serve_buf_json_str(&b, tvsim_scenario_name(sc) ? tvsim_scenario_name(sc) : "");
    tvsim__serve_buf_str(&b, ",\"mode\":");
    tvsim__serve_buf_json_str(&b, tvsim_scenario_mode(sc) ? tvsim_scenario_mode(sc) : "");
    tvsim__serve_buf_str(&b, ",\"duration\":");
    tvsim__serve_buf_double(&b, tvsim_scenario_duration(sc));
    tvsim__serve_buf_str(&b, "}");
    tvsim_scenario_free(sc);
    if (b.oom) {
        tvsim__serve_buf_free(&b);
        job->http_status = 500;
        job->body = tvsim__serve_error_body("internal", "", "out of memory");
        return;
    }
    job->http_status = 200;
    job->body = b.data;
}

/* The job's reply when the body is refused: status and error body. Returns 1. */
static int tvsim__job_error(tvsim__serve_job *job, int status, const char *code, const char *path,
                            const char *fmt, ...) __attribute__((format(printf, 5, 6)));
static int tvsim__job_error(tvsim__serve_job *job, int status, const char *code, const char *path,
                            const char *fmt, ...)
{
    char msg[1024];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    job->http_status = status;
    job->body = tvsim__serve_error_body(code, path, msg);
    return 1;
}

/* Worker side of POST /runs, before the run: the body (job->scenario_json) is
 * parsed and checked, and replaced by the scenario to run and its options. 0 when
 * the run can start; 1 with job->http_status and job->body set when refused. */
int tvsim__serve_rest_run_parse(tvsim__serve_server *srv, tvsim__serve_job *job)
{
    char quota[300];
    if (tvsim__serve_cpu_quota(srv, job->owner, quota, sizeof quota))
        return tvsim__job_error(job, 429, "quota_exceeded", "", "%s", quota);
    char *body = job->scenario_json ? job->scenario_json : "";
    size_t len = job->scenario_json ? job->scenario_len : 0;
    if (!tvsim__serve_utf8_valid((const unsigned char *)body, len))
        return tvsim__job_error(job, 400, "bad_utf8", "", "the body is not valid UTF-8");
    cJSON *root = tvsim__serve_parse_one(body, len);
    if (!cJSON_IsObject(root)) {
        cJSON_Delete(root);
        return tvsim__job_error(job, 400, root ? "bad_request" : "bad_json", "", "%s",
                                root ? "the body must be a JSON object"
                                     : "the body is not one valid JSON value");
    }
    static const char *const fields[] = {"scenario", "preset",      "overrides", "traces",
                                         "channels", "sample_rate", NULL};
    char path[400], msg[900];
    tvsim_error ferr;
    const char *fcode = tvsim__serve_check_fields(root, "", fields, &ferr);
    if (fcode) {
        cJSON_Delete(root);
        return tvsim__job_error(job, 400, fcode, ferr.path, "%s", ferr.message);
    }
    if (tvsim__serve_check_run_opts(root, "", path, sizeof path, msg, sizeof msg)) {
        cJSON_Delete(root);
        return tvsim__job_error(job, 400, "bad_value", path, "%s", msg);
    }
    const cJSON *sc = cJSON_GetObjectItemCaseSensitive(root, "scenario");
    const cJSON *preset = cJSON_GetObjectItemCaseSensitive(root, "preset");
    const cJSON *ov = cJSON_GetObjectItemCaseSensitive(root, "overrides");
    cJSON *doc = NULL;
    if ((sc != NULL) == (preset != NULL)) {
        tvsim__job_error(job, 400, "missing_field", "/scenario",
                         "/scenario: give exactly one of \"scenario\" or \"preset\"");
    } else if (ov && !cJSON_IsObject(ov)) {
        tvsim__job_error(job, 400, "bad_type", "/overrides",
                         "/overrides: must be an object (a JSON merge patch)");
    } else if (sc && !cJSON_IsObject(sc)) {
        tvsim__job_error(job, 400, "bad_type", "/scenario", "/scenario: must be a scenario object");
    } else if (preset && !cJSON_IsString(preset)) {
        tvsim__job_error(job, 400, "bad_type", "/preset", "/preset: must be a string");
    } else if (sc) {
        doc = cJSON_Duplicate(sc, 1);
        if (!doc) tvsim__job_error(job, 500, "internal", "", "out of memory");
    } else {
        char why[300];
        doc = tvsim__serve_load_preset(srv, preset->valuestring, why, sizeof why);
        if (!doc) tvsim__job_error(job, 400, "bad_value", "/preset", "/preset: %s", why);
        job->scenario_base = ov ? "/overrides" : "/preset"; /* where a client can fix it */
    }
    if (!doc) {
        cJSON_Delete(root);
        return 1;
    }
    if (ov) tvsim__serve_merge_patch(doc, ov);
    cJSON *opts = cJSON_CreateObject();
    static const char *const okeys[] = {"traces", "channels", "sample_rate", NULL};
    for (int i = 0; opts && okeys[i]; i++) {
        const cJSON *o = cJSON_GetObjectItemCaseSensitive(root, okeys[i]);
        if (o) cJSON_AddItemToObject(opts, okeys[i], cJSON_Duplicate(o, 1));
    }
    char *scenario = tvsim_json_print(doc, 0);
    char *options = opts ? tvsim_json_print(opts, 0) : NULL;
    cJSON_Delete(doc);
    cJSON_Delete(opts);
    cJSON_Delete(root);
    if (!scenario || !options) {
        free(scenario);
        free(options);
        return tvsim__job_error(job, 500, "internal", "", "out of memory");
    }
    free(job->scenario_json);
    job->scenario_json = scenario;
    job->scenario_len = strlen(scenario);
    free(job->options_json);
    job->options_json = options;
    return 0;
}

/* POST /runs and POST /validate: the body moves to a job, parsed and checked on a
 * worker (kind says what for); the reply comes when the worker is done. */
static void tvsim__submit_body(struct lws *wsi, tvsim__serve_server *srv, tvsim__http *h, int kind)
{
    tvsim__serve_job *job = calloc(1, sizeof *job);
    if (!job) {
        tvsim__respond_error(wsi, h, 500, "internal", "", "out of memory");
        return;
    }
    job->kind = kind;
    job->scenario_json = h->body.data; /* the body moves to the job */
    job->scenario_len = h->body.len;
    memset(&h->body, 0, sizeof h->body);
    job->wsi = wsi;
    snprintf(job->owner, sizeof job->owner, "%s", h->who.key);
    snprintf(job->remote, sizeof job->remote, "%s", h->remote);
    if (tvsim__serve_pool_submit(srv->pool, job)) {
        free(job->scenario_json);
        free(job);
        tvsim__respond_error(wsi, h, 429, "queue_full", "",
                             "%d requests are already waiting for a worker; retry later",
                             srv->opt.max_pending_runs);
        if (kind == TVSIM__JOB_RUN)
            tvsim__serve_audit(srv, h->who.key, h->remote, "run", NULL, "error:429");
        return;
    }
    h->job = job; /* the reply comes with the finished job */
    if (wsi) lws_set_timeout(wsi, NO_PENDING_TIMEOUT, 0); /* a long run must not time out */
}

static void tvsim__on_validate(struct lws *wsi, tvsim__serve_server *srv, tvsim__http *h)
{
    tvsim__submit_body(wsi, srv, h, TVSIM__JOB_VALIDATE);
}

static void tvsim__on_run(struct lws *wsi, tvsim__serve_server *srv, tvsim__http *h)
{
    tvsim__submit_body(wsi, srv, h, TVSIM__JOB_RUN); /* the CPU quota is checked there */
}

void tvsim__serve_rest_job_delivered(tvsim__serve_server *srv, tvsim__serve_job *job)
{
    char result[24];
    snprintf(result, sizeof result, job->http_status < 300 ? "ok" : "error:%d", job->http_status);
    const char *slash = strrchr(job->location, '/');
    if (job->kind != TVSIM__JOB_VALIDATE) /* validation creates nothing to audit */
        tvsim__serve_audit(srv, job->owner, job->remote, job->submit_batch ? "batch.create" : "run",
                           job->submit_batch && slash ? slash + 1 : NULL,
                           job->abandoned && job->http_status < 300 ? "abandoned" : result);
    if (!job->abandoned) {
        tvsim__http *h = job->wsi ? lws_wsi_user(job->wsi) : srv->http_in_state;
        if (h && h->job == job) {
            h->job = NULL;
            snprintf(h->location, sizeof h->location, "%s", job->location);
            tvsim__respond(job->wsi, h, job->http_status, "application/json", job->body);
            job->body = NULL;
        }
    }
    free(job->scenario_json);
    free(job->options_json);
    free(job->body);
    free(job);
}

/* A store failure: 503 while the store cannot be reached (never a wrong 404), else 500. */
static void tvsim__store_failed(struct lws *wsi, tvsim__serve_server *srv, tvsim__http *h, int rc)
{
    const char *broken = tvsim_serve_store_broken(srv->store);
    if (broken)
        tvsim__respond_error(wsi, h, 503, "store_unavailable", "", "the job store %.380s", broken);
    else if (rc == TVSIM_SERVE_STORE_EUNAVAIL)
        tvsim__respond_error(wsi, h, 503, "store_unavailable", "",
                             "the job store cannot be reached; retry later");
    else
        tvsim__respond_error(wsi, h, 500, "store_error", "", "the job store failed");
}

static void tvsim__status_json(tvsim__serve_buf *b, const char *id,
                               const tvsim_serve_batch_status *st)
{
    tvsim__serve_buf_printf(b,
                            "\"id\":\"%s\",\"state\":\"%s\",\"total\":%ld,\"done\":%ld,"
                            "\"failed\":%ld,\"running\":%ld,\"queued\":%ld,\"cancelled\":%ld,"
                            "\"progress\":",
                            id, st->state, st->total, st->done + st->failed, st->failed,
                            st->running, st->queued, st->cancelled);
    tvsim__serve_buf_double(b, st->total ? (double)(st->done + st->failed) / st->total : 1.0);
    tvsim__serve_buf_str(b, ",\"created\":");
    tvsim__serve_buf_double(b, st->created_s);
}

typedef struct tvsim__errs_ctx {
    tvsim__serve_buf *b;
    int n;
} tvsim__errs_ctx;

static void tvsim__err_row(void *ctx, long idx, const char *state, const char *params,
                           const char *result, const char *error)
{
    tvsim__errs_ctx *e = ctx;
    if (e->n >= 100) return; /* the first hundred say enough; results have all */
    tvsim__serve_buf_printf(e->b, "%s{\"index\":%ld,\"message\":", e->n ? "," : "", idx);
    tvsim__serve_buf_json_str(e->b, error ? error : "");
    tvsim__serve_buf_str(e->b, "}");
    e->n++;
}

static void tvsim__on_batch_get(struct lws *wsi, tvsim__serve_server *srv, tvsim__http *h,
                                const char *id)
{
    tvsim_serve_batch_status st;
    int rc = tvsim_serve_store_status(srv->store, id, &st);
    if (rc == 1 || (rc == 0 && !tvsim__serve_auth_owns(&h->who, st.owner))) {
        tvsim__respond_error(wsi, h, 404, "not_found", "", "no batch \"%.64s\"", id);
        return;
    }
    if (rc < 0) {
        tvsim__store_failed(wsi, srv, h, rc);
        return;
    }
    tvsim__serve_buf b;
    tvsim__serve_buf_init(&b, 0);
    tvsim__serve_buf_str(&b, "{");
    tvsim__status_json(&b, id, &st);
    tvsim__serve_buf_str(&b, ",\"errors\":[");
    tvsim__errs_ctx e = {&b, 0};
    rc = tvsim_serve_store_results(srv->store, id, 1, tvsim__err_row, &e);
    if (rc < 0) {
        tvsim__serve_buf_free(&b);
        tvsim__store_failed(wsi, srv, h, rc);
        return;
    }
    tvsim__serve_buf_printf(&b, "],\"results\":\"/api/v1/batches/%s/results\"}", id);
    tvsim__respond(wsi, h, 200, "application/json", b.data);
}

static void tvsim__collect(void *ctx, long idx, const char *state, const char *params,
                           const char *result, const char *error)
{
    tvsim__rows *r = ctx;
    if (r->oom) return;
    if (r->n == r->cap) {
        size_t cap = r->cap ? r->cap * 2 : 256;
        tvsim__row *v = realloc(r->v, cap * sizeof *v);
        if (!v) {
            r->oom = 1;
            return;
        }
        r->v = v;
        r->cap = cap;
    }
    tvsim__row *w = &r->v[r->n++];
    w->idx = idx;
    snprintf(w->state, sizeof w->state, "%s", state ? state : "");
    w->params = params ? strdup(params) : NULL;
    w->result = result ? strdup(result) : NULL;
    w->error = error ? strdup(error) : NULL;
}

void tvsim__serve_rows_free(tvsim__rows *r)
{
    for (size_t i = 0; i < r->n; i++) {
        free(r->v[i].params);
        free(r->v[i].result);
        free(r->v[i].error);
    }
    free(r->v);
}

static void tvsim__csv_cell(tvsim__serve_buf *b, const char *s)
{
    int formula = tvsim__csv_formula(s); /* out.h: OWASP's rule */
    if (!formula && !strpbrk(s, ",\"\n\r")) {
        tvsim__serve_buf_str(b, s);
        return;
    }
    tvsim__serve_buf_str(b, formula ? "\"'" : "\"");
    for (const char *p = s; *p; p++) {
        if (*p == '"') tvsim__serve_buf_add(b, "\"", 1);
        tvsim__serve_buf_add(b, p, 1);
    }
    tvsim__serve_buf_add(b, "\"", 1);
}

static void tvsim__csv_value(tvsim__serve_buf *b, const cJSON *v)
{
    if (cJSON_IsNumber(v)) {
        tvsim__serve_buf_double(b, v->valuedouble);
    } else if (cJSON_IsString(v)) {
        tvsim__csv_cell(b, v->valuestring);
    } else if (cJSON_IsBool(v)) {
        tvsim__serve_buf_str(b, cJSON_IsTrue(v) ? "true" : "false");
    } else if (v && !cJSON_IsNull(v)) {
        char *t = tvsim_json_print(v, 0);
        if (t) tvsim__csv_cell(b, t);
        free(t);
    }
}

void tvsim__serve_results_rows_json(tvsim__serve_buf *b, const tvsim__rows *rows)
{
    tvsim__serve_buf_str(b, "[");
    for (size_t i = 0; i < rows->n; i++) {
        const tvsim__row *w = &rows->v[i];
        tvsim__serve_buf_printf(b, "%s{\"index\":%ld,\"status\":\"%s\",\"params\":%s", i ? "," : "",
                                w->idx, w->state, w->params ? w->params : "null");
        if (w->result) {
            /* The stored result is an object: splice its members in. */
            const char *r = w->result;
            size_t rl = strlen(r);
            if (rl > 2) {
                tvsim__serve_buf_str(b, ",");
                tvsim__serve_buf_add(b, r + 1, rl - 2);
            }
        }
        if (w->error) {
            tvsim__serve_buf_str(b, ",\"error\":");
            tvsim__serve_buf_json_str(b, w->error);
        }
        tvsim__serve_buf_str(b, "}");
    }
    tvsim__serve_buf_str(b, "]");
}

char *tvsim__serve_results_csv(const tvsim__rows *rows)
{
    /* Columns: index, status, every varied parameter, every KPI (unit in brackets), error. */
    cJSON *pcols = NULL, *kcols = NULL;
    for (size_t i = 0; i < rows->n && (!pcols || !kcols); i++) {
        if (!pcols && rows->v[i].params) pcols = cJSON_Parse(rows->v[i].params);
        if (!kcols && rows->v[i].result) {
            cJSON *r = cJSON_Parse(rows->v[i].result);
            cJSON *k = cJSON_DetachItemFromObjectCaseSensitive(r, "kpis");
            cJSON_Delete(r);
            kcols = k;
        }
    }
    tvsim__serve_buf b;
    tvsim__serve_buf_init(&b, 0);
    tvsim__serve_buf_str(&b, "index,status");
    const cJSON *c;
    cJSON_ArrayForEach(c, pcols)
    {
        tvsim__serve_buf_str(&b, ",");
        tvsim__csv_cell(&b, c->string);
    }
    cJSON_ArrayForEach(c, kcols)
    {
        tvsim__serve_buf_str(&b, ",");
        const cJSON *u = cJSON_GetObjectItemCaseSensitive(c, "unit");
        char name[300];
        snprintf(name, sizeof name, "%s%s%s%s", c->string, cJSON_IsString(u) ? " [" : "",
                 cJSON_IsString(u) ? u->valuestring : "", cJSON_IsString(u) ? "]" : "");
        tvsim__csv_cell(&b, name);
    }
    tvsim__serve_buf_str(&b, ",error\n");
    for (size_t i = 0; i < rows->n; i++) {
        const tvsim__row *w = &rows->v[i];
        tvsim__serve_buf_printf(&b, "%ld,%s", w->idx, w->state);
        cJSON *p = w->params ? cJSON_Parse(w->params) : NULL;
        cJSON_ArrayForEach(c, pcols)
        {
            tvsim__serve_buf_str(&b, ",");
            tvsim__csv_value(&b, cJSON_GetObjectItemCaseSensitive(p, c->string));
        }
        cJSON_Delete(p);
        cJSON *r = w->result ? cJSON_Parse(w->result) : NULL;
        const cJSON *k = cJSON_GetObjectItemCaseSensitive(r, "kpis");
        cJSON_ArrayForEach(c, kcols)
        {
            tvsim__serve_buf_str(&b, ",");
            const cJSON *kv = cJSON_GetObjectItemCaseSensitive(k, c->string);
            const cJSON *v =
                cJSON_IsObject(kv) ? cJSON_GetObjectItemCaseSensitive(kv, "value") : kv;
            tvsim__csv_value(&b, v);
        }
        cJSON_Delete(r);
        tvsim__serve_buf_str(&b, ",");
        if (w->error) tvsim__csv_cell(&b, w->error);
        tvsim__serve_buf_str(&b, "\n");
    }
    cJSON_Delete(pcols);
    cJSON_Delete(kcols);
    if (b.oom) {
        tvsim__serve_buf_free(&b);
        return NULL;
    }
    return b.data;
}

/* GET /api/v1/batches/{id}/sensitivity?kpi=NAME: each varied parameter's
 * first-order effect on the KPI over the runs done so far (serve_design.c). */
static void tvsim__on_sensitivity(struct lws *wsi, tvsim__serve_server *srv, tvsim__http *h,
                                  const char *id)
{
    char arg[96] = "";
    if (tvsim__urlarg(srv, wsi, "kpi", arg, sizeof arg) == NULL) arg[0] = '\0';
    const char *kpi = strncmp(arg, "kpi=", 4) ? arg : arg + 4;
    if (!kpi[0]) {
        tvsim__respond_error(wsi, h, 400, "bad_value", "kpi",
                             "kpi: is required: ?kpi=NAME, a KPI of the batch's results");
        return;
    }
    tvsim_serve_batch_status st;
    int rc = tvsim_serve_store_status(srv->store, id, &st);
    if (rc == 1 || (rc == 0 && !tvsim__serve_auth_owns(&h->who, st.owner))) {
        tvsim__respond_error(wsi, h, 404, "not_found", "", "no batch \"%.64s\"", id);
        return;
    }
    tvsim__rows rows = {0};
    char **params = NULL, **results = NULL;
    if (rc < 0 || tvsim_serve_store_results(srv->store, id, 0, tvsim__collect, &rows) < 0 ||
        rows.oom || !(params = calloc(rows.n + 1, sizeof *params)) ||
        !(results = calloc(rows.n + 1, sizeof *results))) {
        tvsim__respond_error(wsi, h, 500, "store_error", "", "the job store failed");
        goto out;
    }
    for (size_t i = 0; i < rows.n; i++) {
        params[i] = rows.v[i].params;
        results[i] = rows.v[i].result;
    }
    int status = 500;
    char msg[1200];
    char *json = tvsim__sensitivity_json(rows.n, params, results, kpi, &status, msg, sizeof msg);
    if (json)
        tvsim__respond(wsi, h, 200, "application/json", json);
    else
        tvsim__respond_error(wsi, h, status,
                             status == 409   ? "not_ready"
                             : status == 400 ? "bad_value"
                                             : "internal",
                             "kpi", "%s", msg);
out:
    free(params);
    free(results);
    tvsim__serve_rows_free(&rows);
}

static void tvsim__on_results(struct lws *wsi, tvsim__serve_server *srv, tvsim__http *h,
                              const char *id)
{
    char fmt[16] = "";
    if (tvsim__urlarg(srv, wsi, "format", fmt, sizeof fmt) == NULL) fmt[0] = '\0';
    /* lws returns the value after "format="; older builds include the name. */
    const char *f = strncmp(fmt, "format=", 7) ? fmt : fmt + 7;
    if (f[0] && strcmp(f, "json") && strcmp(f, "csv") && strcmp(f, "mat") && strcmp(f, "mat73")) {
        tvsim__respond_error(wsi, h, 400, "bad_value", "format",
                             "format: must be json, csv, mat or mat73, got \"%.10s\"", f);
        return;
    }
    char trq[16] = "";
    if (tvsim__urlarg(srv, wsi, "traces", trq, sizeof trq) == NULL) trq[0] = '\0';
    const char *tq = strncmp(trq, "traces=", 7) ? trq : trq + 7;
    int long_traces = !strcmp(tq, "1") || !strcmp(tq, "true");
    if (tq[0] && !long_traces && strcmp(tq, "0") && strcmp(tq, "false")) {
        tvsim__respond_error(wsi, h, 400, "bad_value", "traces",
                             "traces: must be true or false, got \"%.10s\"", tq);
        return;
    }
    tvsim_serve_batch_status st;
    int rc = tvsim_serve_store_status(srv->store, id, &st);
    if (rc == 1 || (rc == 0 && !tvsim__serve_auth_owns(&h->who, st.owner))) {
        tvsim__respond_error(wsi, h, 404, "not_found", "", "no batch \"%.64s\"", id);
        return;
    }
    tvsim__rows rows = {0};
    if (rc >= 0) rc = tvsim_serve_store_results(srv->store, id, 0, tvsim__collect, &rows);
    if (rc == 1) {
        tvsim__respond_error(wsi, h, 404, "not_found", "", "no batch \"%.64s\"", id);
        goto out;
    }
    if (rc < 0 || rows.oom) {
        tvsim__store_failed(wsi, srv, h, rc < 0 ? rc : TVSIM_SERVE_STORE_EFAIL);
        goto out;
    }
    if (!strcmp(f, "csv") && long_traces) { /* server/serve_results.c */
        long *index = malloc(sizeof(long) * (rows.n + 1));
        const char **res = malloc(sizeof(char *) * (rows.n + 1));
        char *csv = NULL;
        for (size_t i = 0; index && res && i < rows.n; i++) {
            index[i] = rows.v[i].idx;
            res[i] = rows.v[i].result;
        }
        if (index && res) csv = tvsim__results_traces_csv(rows.n, index, res);
        free(index);
        free(res);
        if (!csv)
            tvsim__respond_error(wsi, h, 500, "internal", "", "out of memory");
        else
            tvsim__respond(wsi, h, 200, "text/csv", csv);
        goto out;
    }
    if (!strcmp(f, "csv")) {
        char *csv = tvsim__serve_results_csv(&rows);
        if (!csv)
            tvsim__respond_error(wsi, h, 500, "internal", "", "out of memory");
        else
            tvsim__respond(wsi, h, 200, "text/csv", csv);
        goto out;
    }
    tvsim__serve_buf b;
    tvsim__serve_buf_init(&b, 0);
    tvsim__serve_buf_str(&b, "{");
    tvsim__status_json(&b, id, &st);
    tvsim__serve_buf_str(&b, ",\"results\":");
    tvsim__serve_results_rows_json(&b, &rows);
    tvsim__serve_buf_str(&b, "}");
    if (b.oom) {
        tvsim__serve_buf_free(&b);
        tvsim__respond_error(wsi, h, 500, "internal", "", "out of memory");
    } else if (!strncmp(f, "mat", 3)) { /* the same document as a MAT-file */
        char *mat = NULL, msg[300];
        size_t len = 0;
        int m =
            tvsim__results_mat(b.data, strcmp(f, "mat73") ? 5 : 73, &mat, &len, msg, sizeof msg);
        tvsim__serve_buf_free(&b);
        if (m == TVSIM__MAT_ENOTBUILT || m == TVSIM__MAT_ENOVER)
            tvsim__respond_error(wsi, h, 400, "bad_value", "format", "format: %s", msg);
        else if (m != TVSIM_OK)
            tvsim__respond_error(wsi, h, 500, "internal", "", "%s", msg);
        else {
            tvsim__respond(wsi, h, 200, "application/x-matlab-data", mat);
            h->resp_len = len; /* binary: not a NUL-terminated string */
        }
    } else {
        tvsim__respond(wsi, h, 200, "application/json", b.data);
    }
out:
    tvsim__serve_rows_free(&rows);
}

static void tvsim__on_batch_delete(struct lws *wsi, tvsim__serve_server *srv, tvsim__http *h,
                                   const char *id)
{
    tvsim_serve_batch_status st;
    int rc = tvsim_serve_store_status(srv->store, id, &st);
    if (rc == 0 && !tvsim__serve_auth_owns(&h->who, st.owner)) rc = 1; /* others': not seen */
    if (rc == 0) rc = tvsim_serve_store_cancel(srv->store, id);
    char result[24];
    snprintf(result, sizeof result,
             rc == 0   ? "ok"
             : rc == 1 ? "error:404"
             : rc == 2 ? "error:409"
                       : "error:503");
    tvsim__serve_audit(srv, h->who.key, h->remote, "batch.cancel", id, result);
    if (rc == 1) {
        tvsim__respond_error(wsi, h, 404, "not_found", "", "no batch \"%.64s\"", id);
        return;
    }
    if (rc == 2) {
        tvsim__respond_error(wsi, h, 409, "already_done", "",
                             "batch %.64s already finished; its results stay available", id);
        return;
    }
    if (rc < 0) {
        tvsim__store_failed(wsi, srv, h, rc);
        return;
    }
    long queued = tvsim_serve_store_queued(srv->store);
    if (queued >= 0) atomic_store(&srv->batch_queued, queued);
    tvsim__on_batch_get(wsi, srv, h, id);
}

/* Worker side of POST /batches: validation, expansion and the store write can take
 * seconds for a large sweep, so they never run on the service thread. */
void tvsim__serve_rest_batch_job(tvsim__serve_server *srv, tvsim__serve_job *job)
{
    char id[TVSIM__SERVE_ID_LEN];
    char *err = NULL;
    char quota[300];
    if (tvsim__serve_cpu_quota(srv, job->owner, quota, sizeof quota)) {
        job->http_status = 429;
        job->body = tvsim__serve_error_body("quota_exceeded", "", quota);
        return;
    }
    int status = tvsim__serve_batch_submit(srv, job->scenario_json ? job->scenario_json : "",
                                           job->scenario_len, job->owner, id, sizeof id, &err);
    job->http_status = status;
    if (status != 202) {
        job->body = err;
        return;
    }
    tvsim_serve_batch_status st;
    if (tvsim_serve_store_status(srv->store, id, &st) != 0) {
        /* Stored, but the store went away since: the client still gets its id. */
        memset(&st, 0, sizeof st);
        snprintf(st.state, sizeof st.state, "queued");
    }
    snprintf(job->location, sizeof job->location, "/api/v1/batches/%s", id);
    tvsim__serve_buf b;
    tvsim__serve_buf_init(&b, 0);
    tvsim__serve_buf_str(&b, "{");
    tvsim__status_json(&b, id, &st);
    tvsim__serve_buf_printf(&b, ",\"location\":\"%s\"}", job->location);
    job->body = b.data;
}

static void tvsim__on_batch_post(struct lws *wsi, tvsim__serve_server *srv, tvsim__http *h)
{
    /* While the store is known to be away, the workers are busy retrying their
     * writes: answer at once rather than queue the batch behind them. */
    if (!tvsim__serve_agent_store_up(srv)) {
        tvsim__store_failed(wsi, srv, h, TVSIM_SERVE_STORE_EUNAVAIL);
        return;
    }
    tvsim__serve_job *job = calloc(1, sizeof *job);
    if (!job) {
        tvsim__respond_error(wsi, h, 500, "internal", "", "out of memory");
        return;
    }
    job->submit_batch = 1;
    job->scenario_json = h->body.data; /* the body moves to the job */
    job->scenario_len = h->body.len;
    memset(&h->body, 0, sizeof h->body);
    job->wsi = wsi;
    snprintf(job->owner, sizeof job->owner, "%s", h->who.key);
    snprintf(job->remote, sizeof job->remote, "%s", h->remote);
    if (tvsim__serve_pool_submit(srv->pool, job)) {
        free(job->scenario_json);
        free(job);
        tvsim__respond_error(wsi, h, 429, "queue_full", "",
                             "%d requests are already waiting for a worker; retry later",
                             srv->opt.max_pending_runs);
        tvsim__serve_audit(srv, h->who.key, h->remote, "batch.create", NULL, "error:429");
        return;
    }
    h->job = job;
    if (wsi) lws_set_timeout(wsi, NO_PENDING_TIMEOUT, 0);
}

static int tvsim__cmp_str(const void *a, const void *b)
{
    return strcmp(*(char *const *)a, *(char *const *)b);
}

static int tvsim__scenario_name_ok(const char *name)
{
    size_t n = strlen(name);
    return n && n <= 100 && name[0] != '.' &&
           strspn(name, "abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_-.") == n;
}

/* GET /api/v1/scenarios: every bundled scenario (the presets `create` accepts). */
static void tvsim__on_scenarios(struct lws *wsi, tvsim__serve_server *srv, tvsim__http *h)
{
    DIR *d = opendir(srv->opt.scenarios_dir);
    char **names = NULL;
    size_t n = 0, cap = 0;
    struct dirent *e;
    while (d && (e = readdir(d)) != NULL) {
        size_t l = strlen(e->d_name);
        if (l <= 5 || strcmp(e->d_name + l - 5, ".json")) continue;
        char *name = strndup(e->d_name, l - 5);
        if (!name || !tvsim__scenario_name_ok(name)) {
            free(name);
            continue;
        }
        if (n == cap) {
            cap = cap ? cap * 2 : 32;
            char **nn = realloc(names, cap * sizeof *nn);
            if (!nn) {
                free(name);
                break;
            }
            names = nn;
        }
        names[n++] = name;
    }
    if (d) closedir(d);
    if (n) qsort(names, n, sizeof *names, tvsim__cmp_str);
    tvsim__serve_buf b;
    tvsim__serve_buf_init(&b, 0);
    tvsim__serve_buf_str(&b, "{\"scenarios\":[");
    for (size_t i = 0; i < n; i++) {
        char file[PATH_MAX + 128];
        snprintf(file, sizeof file, "%s/%s.json", srv->opt.scenarios_dir, names[i]);
        size_t len = 0;
        char *text = tvsim__serve_read_file(file, TVSIM_MAX_DOCUMENT_BYTES, &len);
        cJSON *doc = text ? cJSON_ParseWithLength(text, len) : NULL;
        free(text);
        tvsim__serve_buf_str(&b, i ? ",{\"name\":" : "{\"name\":");
        tvsim__serve_buf_json_str(&b, names[i]);
        if (!cJSON_IsObject(doc)) {
            tvsim__serve_buf_str(&b, ",\"error\":\"not a valid JSON scenario object\"}");
        } else {
            const cJSON *desc = cJSON_GetObjectItemCaseSensitive(doc, "description");
            const cJSON *mode = cJSON_GetObjectItemCaseSensitive(doc, "mode");
            const cJSON *dur = cJSON_GetObjectItemCaseSensitive(doc, "duration");
            if (cJSON_IsString(desc)) {
                tvsim__serve_buf_str(&b, ",\"description\":");
                tvsim__serve_buf_json_str(&b, desc->valuestring);
            }
            if (cJSON_IsString(mode)) {
                tvsim__serve_buf_str(&b, ",\"mode\":");
                tvsim__serve_buf_json_str(&b, mode->valuestring);
            }
            if (cJSON_IsNumber(dur)) {
                tvsim__serve_buf_str(&b, ",\"duration\":");
                tvsim__serve_buf_double(&b, dur->valuedouble);
            }
            tvsim__serve_buf_str(&b, "}");
        }
        cJSON_Delete(doc);
        free(names[i]);
    }
    free(names);
    tvsim__serve_buf_str(&b, "]}");
    tvsim__respond(wsi, h, 200, "application/json", b.data);
}

/* GET /api/v1/scenarios/{name}: the bundled document as stored. */
static void tvsim__on_scenario(struct lws *wsi, tvsim__serve_server *srv, tvsim__http *h,
                               const char *name)
{
    if (!tvsim__scenario_name_ok(name)) {
        tvsim__respond_error(wsi, h, 404, "not_found", "",
                             "no bundled scenario \"%.100s\" (names: letters, digits, _ - .)",
                             name);
        return;
    }
    char file[PATH_MAX + 128];
    snprintf(file, sizeof file, "%s/%s.json", srv->opt.scenarios_dir, name);
    char *text = tvsim__serve_read_file(file, TVSIM_MAX_DOCUMENT_BYTES, NULL);
    if (!text) {
        tvsim__respond_error(wsi, h, 404, "not_found", "", "no bundled scenario \"%.100s\"", name);
        return;
    }
    tvsim__respond(wsi, h, 200, "application/json", text);
}

/* ---------------------------------------------------------------- routing */

static void tvsim__not_allowed(struct lws *wsi, tvsim__http *h, const char *allow)
{
    snprintf(h->allow, sizeof h->allow, "%s", allow);
    tvsim__respond_error(wsi, h, 405, "method_not_allowed", "",
                         "%s does not accept this method (allowed: %s)", h->path, allow);
}

/* GET of an API document (docs/api/): the compiled-in bytes, copied because a
 * response body is freed when sent. */
static void tvsim__on_api_doc(struct lws *wsi, tvsim__http *h, const unsigned char *doc, size_t len)
{
    char *body = malloc(len + 1);
    if (!body) {
        tvsim__respond_error(wsi, h, 500, "internal", "", "out of memory");
        return;
    }
    memcpy(body, doc, len + 1);
    tvsim__respond(wsi, h, 200, "application/json", body);
}

/* /api/v1/openapi.json, /api/v1/asyncapi.json and their aliases at the root: 1 if
 * p is one of them (and was answered). */
static int tvsim__route_api_doc(struct lws *wsi, tvsim__http *h, const char *p, int m)
{
    const char *r = !strncmp(p, "/api/v1/", 8) ? p + 7 : p;
    int open = !strcmp(r, "/openapi.json"), async = !strcmp(r, "/asyncapi.json");
    if (!open && !async) return 0;
    if (m != TVSIM__M_GET)
        tvsim__not_allowed(wsi, h, "GET");
    else if (open)
        tvsim__on_api_doc(wsi, h, tvsim__api_openapi, tvsim__api_openapi_len);
    else
        tvsim__on_api_doc(wsi, h, tvsim__api_asyncapi, tvsim__api_asyncapi_len);
    return 1;
}

static int tvsim__valid_batch_id(const char *id, size_t n)
{
    if (n != 34 || id[0] != 'b' || id[1] != '_') return 0;
    for (size_t i = 2; i < n; i++)
        if (!((id[i] >= '0' && id[i] <= '9') || (id[i] >= 'a' && id[i] <= 'f'))) return 0;
    return 1;
}

/* Dispatches a complete request (body read, if any). */
static void tvsim__route(struct lws *wsi, tvsim__serve_server *srv, tvsim__http *h)
{
    const char *p = h->path;
    int m = h->method;
    atomic_fetch_add(&srv->metrics.http_requests, 1);
    if (srv->stopping) {
        tvsim__respond_error(wsi, h, 503, "shutting_down", "", "the server is shutting down");
        return;
    }
    if (m == TVSIM__M_OPTIONS && srv->opt.cors_origin[0]) {
        tvsim__respond(wsi, h, 204, "text/plain", NULL);
        return;
    }
    if (!strcmp(p, "/metrics") || !strcmp(p, "/api/v1/metrics")) {
        if (m != TVSIM__M_GET) return tvsim__not_allowed(wsi, h, "GET");
        tvsim__respond(wsi, h, 200, "text/plain; version=0.0.4", tvsim__serve_metrics_text(srv));
        return;
    }
    if (tvsim__route_api_doc(wsi, h, p, m)) return;
    if (!strcmp(p, "/docs") || !strncmp(p, "/docs/", 6)) {
        /* The compiled-in documentation (docs/rest.md "Documentation"): GET only. */
        if (m != TVSIM__M_GET) return tvsim__not_allowed(wsi, h, "GET");
        const unsigned char *text = NULL;
        size_t len = 0;
        if (tvsim__serve_doc_lookup(p, &text, &len) != 200) {
            tvsim__respond_error(wsi, h, 404, "not_found", "",
                                 "no document %.200s; the documents are /docs/NAME.md, "
                                 "listed in /docs/README.md",
                                 p);
            return;
        }
        char *body = malloc(len + 1);
        if (!body) {
            tvsim__respond_error(wsi, h, 500, "internal", "", "out of memory");
            return;
        }
        memcpy(body, text, len + 1);
        h->page_headers = 1;
        tvsim__respond(wsi, h, 200, "text/markdown; charset=utf-8", body);
        return;
    }
    if (strncmp(p, "/api/", 5) && strcmp(p, "/api")) {
        /* Static files: GET only. */
        if (m != TVSIM__M_GET) return tvsim__not_allowed(wsi, h, "GET");
        char file[PATH_MAX];
        int st = tvsim__serve_static_resolve(srv, p, file, sizeof file);
        if (st == 403) {
            tvsim__respond_error(wsi, h, 403, "forbidden", "", "this path leaves the web root");
            return;
        }
        if (st != 200) {
            tvsim__respond_error(wsi, h, 404, "not_found", "", "no file %.200s", p);
            return;
        }
        if (!wsi) { /* in-process: lws would send the file */
            tvsim__respond(wsi, h, 200, tvsim__serve_static_mime(file), NULL);
            return;
        }
        unsigned char hdr[1024], *hp = hdr;
        if (tvsim__security_headers(wsi, &hp, hdr + sizeof hdr)) {
            tvsim__respond_error(wsi, h, 500, "internal", "", "response headers too long");
            return;
        }
        int n = lws_serve_http_file(wsi, file, tvsim__serve_static_mime(file), (const char *)hdr,
                                    (int)(hp - hdr));
        if (n < 0) {
            /* lws already answered (and will close); nothing more to send from here. */
            h->status = 0;
            return;
        }
        h->status = -1; /* lws is sending the file */
        return;
    }
    if (strncmp(p, "/api/v1/", 8) && strcmp(p, "/api/v1")) {
        tvsim__respond_error(wsi, h, 404, "not_found", "",
                             "no such API version; this server speaks /api/v1");
        return;
    }
    const char *r = p + 7; /* "/health", "/batches/ID", ... */
    if (!strcmp(r, "/health")) {
        if (m != TVSIM__M_GET) return tvsim__not_allowed(wsi, h, "GET");
        return tvsim__on_health(wsi, srv, h);
    }
    if (!strcmp(r, "/schemas/scenario.json")) {
        if (m != TVSIM__M_GET) return tvsim__not_allowed(wsi, h, "GET");
        char *json = tvsim_scenario_schema_json();
        if (!json) {
            tvsim__respond_error(wsi, h, 500, "internal", "", "out of memory");
            return;
        }
        tvsim__respond(wsi, h, 200, "application/schema+json", json);
        return;
    }
    if (!strcmp(r, "/presets")) {
        if (m != TVSIM__M_GET) return tvsim__not_allowed(wsi, h, "GET");
        char *json = tvsim_presets_json();
        if (!json) {
            tvsim__respond_error(wsi, h, 500, "internal", "", "the core listed no presets");
            return;
        }
        tvsim__respond(wsi, h, 200, "application/json", json);
        return;
    }
    if (!strcmp(r, "/scenarios")) {
        if (m != TVSIM__M_GET) return tvsim__not_allowed(wsi, h, "GET");
        return tvsim__on_scenarios(wsi, srv, h);
    }
    if (!strncmp(r, "/scenarios/", 11)) {
        if (m != TVSIM__M_GET) return tvsim__not_allowed(wsi, h, "GET");
        return tvsim__on_scenario(wsi, srv, h, r + 11);
    }
    if (!strcmp(r, "/validate")) {
        if (m != TVSIM__M_POST) return tvsim__not_allowed(wsi, h, "POST");
        return tvsim__on_validate(wsi, srv, h);
    }
    if (!strcmp(r, "/report") || !strcmp(r, "/report/index.html")) {
        int page = r[7] != '\0';
        if (page ? m != TVSIM__M_GET : m != TVSIM__M_GET && m != TVSIM__M_POST)
            return tvsim__not_allowed(wsi, h, page ? "GET" : "GET, POST");
        int status = 500;
        const char *ctype = "application/json";
        char *out = tvsim__serve_report_request(srv, m == TVSIM__M_POST, page ? "html" : "status",
                                                &status, &ctype);
        /* The page is self-contained: nothing may load or run from it. */
        if (page && status == 200)
            h->csp = "default-src 'none'; style-src 'unsafe-inline'; img-src data:; sandbox";
        tvsim__respond(wsi, h, status, ctype, out);
        return;
    }
    if (!strcmp(r, "/tyres/curves")) {
        if (m != TVSIM__M_POST) return tvsim__not_allowed(wsi, h, "POST");
        int status = 500;
        char *out =
            tvsim__serve_tyre_curves(srv, h->body.data ? h->body.data : "", h->body.len, &status);
        tvsim__respond(wsi, h, status, "application/json", out);
        return;
    }
    if (!strcmp(r, "/runs")) {
        if (m != TVSIM__M_POST) return tvsim__not_allowed(wsi, h, "POST");
        return tvsim__on_run(wsi, srv, h);
    }
    if (!strcmp(r, "/batches")) {
        if (m != TVSIM__M_POST) return tvsim__not_allowed(wsi, h, "POST");
        return tvsim__on_batch_post(wsi, srv, h);
    }
    if (!strncmp(r, "/batches/", 9)) {
        const char *id = r + 9;
        const char *slash = strchr(id, '/');
        size_t n = slash ? (size_t)(slash - id) : strlen(id);
        char bid[TVSIM__SERVE_ID_LEN];
        if (!tvsim__valid_batch_id(id, n)) {
            tvsim__respond_error(wsi, h, 404, "not_found", "", "no batch \"%.64s\"", id);
            return;
        }
        memcpy(bid, id, n);
        bid[n] = '\0';
        if (!slash) {
            if (m == TVSIM__M_GET) return tvsim__on_batch_get(wsi, srv, h, bid);
            if (m == TVSIM__M_DELETE) return tvsim__on_batch_delete(wsi, srv, h, bid);
            return tvsim__not_allowed(wsi, h, "GET, DELETE");
        }
        if (!strcmp(slash, "/results")) {
            if (m != TVSIM__M_GET) return tvsim__not_allowed(wsi, h, "GET");
            return tvsim__on_results(wsi, srv, h, bid);
        }
        if (!strcmp(slash, "/sensitivity")) {
            if (m != TVSIM__M_GET) return tvsim__not_allowed(wsi, h, "GET");
            return tvsim__on_sensitivity(wsi, srv, h, bid);
        }
    }
    tvsim__respond_error(wsi, h, 404, "not_found", "", "no endpoint %.200s", p);
}

cJSON *tvsim__serve_parse_one(const char *data, size_t len)
{
    /* RFC 8259: a raw control character is JSON nowhere (whitespace is only space,
     * tab, LF and CR; strings escape the rest), but cJSON skips any of them as
     * whitespace: refuse them here (found by the contract checks, docs/api.md). */
    for (size_t i = 0; i < len; i++) {
        unsigned char ch = (unsigned char)data[i];
        if (ch < 0x20 && ch != '\t' && ch != '\n' && ch != '\r') return NULL;
    }
    const char *end = NULL;
    cJSON *v = cJSON_ParseWithLengthOpts(data, len, &end, 0);
    if (!v) return NULL;
    for (const char *q = end; q && q < data + len; q++) {
        if (*q != ' ' && *q != '\t' && *q != '\n' && *q != '\r') {
            cJSON_Delete(v); /* trailing bytes after the value */
            return NULL;
        }
    }
    return v;
}

/* Is name (len bytes) in the comma-separated list? "*" matches anything. */
static int tvsim__in_list(const char *list, const char *name, size_t len)
{
    for (const char *p = list; *p;) {
        p += strspn(p, " ,");
        size_t n = strcspn(p, ",");
        size_t m = n;
        while (m && p[m - 1] == ' ')
            m--;
        if ((m == 1 && *p == '*') || (m == len && m && !strncasecmp(p, name, len))) return 1;
        p += n;
    }
    return 0;
}

static int tvsim__is_loopback_name(const char *h, size_t n)
{
    return (n == 9 && !strncasecmp(h, "localhost", 9)) || (n == 9 && !strncmp(h, "127.0.0.1", 9)) ||
           (n == 3 && !strncmp(h, "::1", 3)) ||
           (n > 10 && !strncasecmp(h + n - 10, ".localhost", 10));
}

int tvsim__serve_host_allowed(const tvsim__serve_server *srv, struct lws *wsi)
{
    char host[300] = "";
    if (tvsim__hdr_copy(srv, wsi, host, sizeof host, WSI_TOKEN_HOST) <= 0) return 1; /* HTTP/1.0 */
    /* The name without its port: "[::1]:8080" -> "::1", "a.b:80" -> "a.b". */
    const char *h = host;
    size_t n;
    if (host[0] == '[') {
        h = host + 1;
        n = strcspn(h, "]");
    } else {
        n = strcspn(host, ":");
    }
    if (tvsim__is_loopback_name(h, n)) return 1;
    if (tvsim__in_list(srv->opt.allowed_hosts, h, n)) return 1;
    const char *b = srv->opt.host;
    int wildcard = !b[0] || !strcmp(b, "0.0.0.0") || !strcmp(b, "::");
    if (wildcard) return srv->opt.allowed_hosts[0] == '\0'; /* any name, unless listed */
    return strlen(b) == n && !strncasecmp(b, h, n);
}

int tvsim__serve_origin_allowed(const tvsim__serve_server *srv, struct lws *wsi)
{
    char origin[300] = "", host[300] = "";
    if (tvsim__hdr_copy(srv, wsi, origin, sizeof origin, WSI_TOKEN_ORIGIN) <= 0)
        return 1; /* not a browser: Origin is what browsers add */
    if (tvsim__in_list(srv->opt.allowed_origins, origin, strlen(origin))) return 1;
    if (tvsim__hdr_copy(srv, wsi, host, sizeof host, WSI_TOKEN_HOST) <= 0) return 0;
    /* The server's own origin: the page came from this Host. */
    const char *rest = !strncasecmp(origin, "http://", 7)    ? origin + 7
                       : !strncasecmp(origin, "https://", 8) ? origin + 8
                                                             : NULL;
    return rest && !strcasecmp(rest, host);
}

static int tvsim__is_json_type(const tvsim__serve_server *srv, struct lws *wsi)
{
    char ct[128] = "";
    if (tvsim__hdr_copy(srv, wsi, ct, sizeof ct, WSI_TOKEN_HTTP_CONTENT_TYPE) <= 0) return 0;
    size_t n = strcspn(ct, "; \t");
    return n == 16 && !strncasecmp(ct, "application/json", 16);
}

/* Refusals before routing: 414, 431, and a Host the server does not answer to. */
static int tvsim__http_refuse(struct lws *wsi, tvsim__serve_server *srv, tvsim__http *h,
                              size_t url_len)
{
    if (!tvsim__serve_host_allowed(srv, wsi)) {
        h->close_after = h->body_too_big = 1;
        tvsim__respond_error(wsi, h, 421, "bad_host", "",
                             "this server does not answer to that Host name (see "
                             "--allowed-hosts)");
        return 1;
    }
    if (url_len > TVSIM__MAX_URL_BYTES) {
        h->close_after = h->body_too_big = 1;
        tvsim__respond_error(wsi, h, 414, "uri_too_long", "",
                             "the request target has %zu bytes; the limit is %d", url_len,
                             TVSIM__MAX_URL_BYTES);
        return 1;
    }
    size_t hbytes = 0;
    for (int t = 0; t < (int)WSI_TOKEN_COUNT; t++)
        hbytes += (size_t)tvsim__hdr_len(srv, wsi, (enum lws_token_indexes)t);
    if (hbytes > TVSIM__MAX_HEADER_BYTES + url_len) {
        h->close_after = h->body_too_big = 1;
        tvsim__respond_error(wsi, h, 431, "headers_too_large", "",
                             "the request headers have %zu bytes; the limit is %d", hbytes,
                             TVSIM__MAX_HEADER_BYTES);
        return 1;
    }
    return 0;
}

/* The audit action of a request that changes something, NULL for others. */
static const char *tvsim__audit_action(const tvsim__http *h)
{
    if (h->method == TVSIM__M_POST && !strcmp(h->path, "/api/v1/runs")) return "run";
    if (h->method == TVSIM__M_POST && !strcmp(h->path, "/api/v1/batches")) return "batch.create";
    if (h->method == TVSIM__M_DELETE && !strncmp(h->path, "/api/v1/batches/", 16))
        return "batch.cancel";
    return NULL;
}

/* Access control before the body is read (docs/security.md): the dashboard's files
 * and /api/v1/health are public; every other request needs a key once access
 * control is on (401), and a role that may do it (403). 1 when answered. */
static int tvsim__http_authorize(struct lws *wsi, tvsim__serve_server *srv, tvsim__http *h)
{
    const char *p = h->path;
    int is_api = !strncmp(p, "/api/", 5) || !strcmp(p, "/api") || !strcmp(p, "/metrics");
    /* Public: health, and the API documents (they describe, they hold no data). */
    if (!is_api || !strcmp(p, "/api/v1/health") || !strcmp(p, "/api/v1/openapi.json") ||
        !strcmp(p, "/api/v1/asyncapi.json") || !strcmp(p, "/api/v1/schemas/scenario.json") ||
        h->method == TVSIM__M_OPTIONS)
        return 0;
    char why[300];
    /* An in-process request (the fuzz harness) has its headers in srv->http_in. */
    int rc = wsi ? tvsim__serve_auth_request(srv, wsi, &h->who, why, sizeof why)
                 : tvsim__serve_auth_header(
                       srv, srv->http_in ? srv->http_in->hdr[WSI_TOKEN_HTTP_AUTHORIZATION] : NULL,
                       &h->who, why, sizeof why);
    int has_body =
        h->method == TVSIM__M_POST || h->method == TVSIM__M_PUT || h->method == TVSIM__M_PATCH;
    const char *action = tvsim__audit_action(h);
    if (rc == 503) {
        h->close_after = h->body_too_big = has_body;
        tvsim__respond_error(wsi, h, 503, "store_unavailable", "", "%s; retry later", why);
        return 1;
    }
    if (rc == 401) {
        h->close_after = h->body_too_big = has_body;
        tvsim__respond_error(wsi, h, 401, "unauthorized", "", "%s", why);
        if (action) tvsim__serve_audit(srv, NULL, h->remote, action, NULL, "error:401");
        return 1;
    }
    /* viewer: reads only; runner: also creates and cancels its own; admin: all. */
    int need = h->method == TVSIM__M_GET ? TVSIM__ROLE_VIEWER : TVSIM__ROLE_RUNNER;
    if (h->who.role < need) {
        h->close_after = h->body_too_big = has_body;
        tvsim__respond_error(wsi, h, 403, "forbidden", "",
                             "the key \"%s\" has the role %s, which may only read (GET); this "
                             "request needs the role %s",
                             h->who.key, tvsim__auth_role_name(h->who.role),
                             tvsim__auth_role_name(need));
        if (action) tvsim__serve_audit(srv, h->who.key, h->remote, action, NULL, "error:403");
        return 1;
    }
    return 0;
}

/* One event of an HTTP request: the lws callback's, or an in-process request's
 * (wsi NULL: only HTTP, HTTP_BODY and HTTP_BODY_COMPLETION). */
static int tvsim__http_event(tvsim__serve_server *srv, struct lws *wsi,
                             enum lws_callback_reasons reason, tvsim__http *h, void *in, size_t len)
{
    switch (reason) {
    case LWS_CALLBACK_EVENT_WAIT_CANCELLED:
        tvsim__serve_ws_drain_mailbox(srv);
        return 0;
    case LWS_CALLBACK_FILTER_PROTOCOL_CONNECTION:
        return 1; /* WebSockets must ask for tvsim.v1 */
    case LWS_CALLBACK_HTTP: {
        tvsim__http_reset(h);
        h->in_use = 1;
        h->method = tvsim__method(srv, wsi);
        size_t url_len = (in ? strlen((const char *)in) : 0) +
                         (size_t)tvsim__hdr_len(srv, wsi, WSI_TOKEN_HTTP_URI_ARGS);
        snprintf(h->path, sizeof h->path, "%s", in ? (const char *)in : "/");
        if (tvsim__hdr_copy(srv, wsi, h->origin, sizeof h->origin, WSI_TOKEN_ORIGIN) < 0)
            h->origin[0] = '\0';
        if (tvsim__http_refuse(wsi, srv, h, url_len)) return 0;
        if (wsi)
            tvsim__serve_peer(wsi, h->remote, sizeof h->remote);
        else
            snprintf(h->remote, sizeof h->remote, "in-process");
        if (tvsim__http_authorize(wsi, srv, h)) return 0;
        if (h->method == TVSIM__M_POST || h->method == TVSIM__M_PUT ||
            h->method == TVSIM__M_PATCH) {
            char cl[32] = "";
            int has_len =
                tvsim__hdr_copy(srv, wsi, cl, sizeof cl, WSI_TOKEN_HTTP_CONTENT_LENGTH) > 0;
            if (tvsim__hdr_len(srv, wsi, WSI_TOKEN_HTTP_TRANSFER_ENCODING) > 0) {
                /* A chunked body is not read: say so instead of waiting for it. */
                h->close_after = h->body_too_big = 1;
                tvsim__respond_error(wsi, h, 411, "length_required", "",
                                     "send the body with a Content-Length, not chunked");
                return 0;
            }
            if (has_len && (strspn(cl, "0123456789") != strlen(cl) || strlen(cl) > 15)) {
                h->close_after = h->body_too_big = 1;
                tvsim__respond_error(wsi, h, 400, "bad_request", "",
                                     "Content-Length must be a whole number of bytes, got "
                                     "\"%.20s\"",
                                     cl);
                return 0;
            }
            if (!has_len || strtod(cl, NULL) <= 0) {
                /* No body coming: lws will not send BODY_COMPLETION, route now. */
                tvsim__route(wsi, srv, h);
                return 0;
            }
            {
                double n = strtod(cl, NULL);
                if (n > (double)srv->opt.max_body_bytes) {
                    tvsim__respond_error(wsi, h, 413, "body_too_large", "",
                                         "the body has %.0f bytes; the limit is %zu", n,
                                         srv->opt.max_body_bytes);
                    h->close_after = h->body_too_big = 1;
                    return 0;
                }
            }
            if (!strncmp(h->path, "/api/", 5) && !tvsim__is_json_type(srv, wsi)) {
                /* A cross-site form or text/plain POST cannot send application/json. */
                h->close_after = h->body_too_big = 1;
                tvsim__respond_error(wsi, h, 415, "unsupported_media_type", "",
                                     "request bodies must be sent as Content-Type: "
                                     "application/json");
                return 0;
            }
            tvsim__serve_buf_init(&h->body, 0);
            h->want_body = 1;
            return 0; /* wait for the body */
        }
        tvsim__route(wsi, srv, h);
        return 0;
    }
    case LWS_CALLBACK_HTTP_BODY:
        if (!h->want_body || h->body_too_big) return 0; /* a body on GET/DELETE is ignored */
        if (h->body.len + len > srv->opt.max_body_bytes) {
            h->body_too_big = 1;
            tvsim__serve_buf_free(&h->body);
            tvsim__respond_error(wsi, h, 413, "body_too_large", "",
                                 "the body exceeds the limit of %zu bytes",
                                 srv->opt.max_body_bytes);
            return 0;
        }
        tvsim__serve_buf_add(&h->body, in, len);
        return h->body.oom ? -1 : 0;
    case LWS_CALLBACK_HTTP_BODY_COMPLETION:
        if (!h->want_body || h->body_too_big) return 0;
        h->want_body = 0;
        tvsim__route(wsi, srv, h);
        tvsim__serve_buf_free(&h->body); /* every handler has copied what it needs */
        return 0;
    case LWS_CALLBACK_HTTP_WRITEABLE:
        if (!h || h->status <= 0) return 0;
        return tvsim__http_writeable(wsi, srv, h);
    case LWS_CALLBACK_HTTP_FILE_COMPLETION:
        if (h) h->status = 0;
        return lws_http_transaction_completed(wsi) ? -1 : 0;
    case LWS_CALLBACK_HTTP_DROP_PROTOCOL: /* lws frees the pss after this */
    case LWS_CALLBACK_CLOSED_HTTP:
        if (h && h->in_use) tvsim__http_reset(h);
        return 0;
    default:
        return lws_callback_http_dummy(wsi, reason, h, in, len);
    }
}

int tvsim__serve_http_callback(struct lws *wsi, enum lws_callback_reasons reason, void *user,
                               void *in, size_t len)
{
    tvsim__serve_server *srv = lws_context_user(lws_get_context(wsi));
    return tvsim__http_event(srv, wsi, reason, user, in, len);
}

int tvsim__serve_http_request(tvsim__serve_server *srv, const tvsim__serve_http_in *in,
                              const char *path, const char *body, size_t len,
                              tvsim__serve_http_out *out)
{
    memset(out, 0, sizeof *out);
    tvsim__http *h = calloc(1, sizeof *h);
    if (!h) return -1;
    srv->http_in = in;
    srv->http_in_state = h;
    tvsim__http_event(srv, NULL, LWS_CALLBACK_HTTP, h, (void *)path, strlen(path));
    for (size_t off = 0; h->want_body && !h->body_too_big && off < len; off += 4096) {
        /* lws hands the body over in pieces of its receive buffer. */
        size_t n = len - off < 4096 ? len - off : 4096;
        if (tvsim__http_event(srv, NULL, LWS_CALLBACK_HTTP_BODY, h, (void *)(body + off), n)) break;
    }
    if (h->want_body) tvsim__http_event(srv, NULL, LWS_CALLBACK_HTTP_BODY_COMPLETION, h, NULL, 0);
    /* A run or batch on a worker: its reply comes through the mailbox. */
    while (h->job) {
        tvsim__serve_ws_drain_mailbox(srv);
        if (h->job) {
            struct timespec ts = {0, 1000000};
            nanosleep(&ts, NULL);
        }
    }
    out->status = h->status;
    out->ctype = h->ctype;
    out->body = h->resp;
    out->body_len = h->resp_len;
    snprintf(out->location, sizeof out->location, "%s", h->location);
    snprintf(out->allow, sizeof out->allow, "%s", h->allow);
    h->resp = NULL;
    tvsim__http_reset(h);
    free(h);
    srv->http_in = NULL;
    srv->http_in_state = NULL;
    return 0;
}
