/* libFuzzer harness: REST routing and bodies (tvsim__serve_http_request,
 * server/serve_rest.c: the same checks, routing and handlers as the lws callback)
 * on an in-process server (tests/fuzz/README.md): a worker pool with one thread
 * (POST /runs and /batches run there), the store agent, a SQLite store in a
 * temporary directory, small budgets so a run stays fast.
 *
 * The input is a sequence of requests separated by NUL bytes, each written as
 * HTTP/1.1 is: "METHOD TARGET\n", header lines "Name: value\n", a blank line, the
 * body. Host, Origin, Content-Type, Content-Length, Transfer-Encoding and
 * Authorization are read (Content-Length defaults to the body's length); "$B0".."$B7"
 * stand for the input's first..eighth accepted batch id (random, so a fuzzer could
 * not guess them). Asserted (a trap when not): every request is answered, with a
 * status docs/api/openapi.json documents; an error (>= 400) has the JSON body
 * {"error":{"code":..,"message":..}}; a JSON answer is one JSON value; a 202 has a
 * batch Location. POST /api/v1/report (it starts the whole validation report) is
 * left out.
 *
 * The server has API keys (access control "auto" is then on): "fuzz-admin"
 * (admin) and "fuzz-runner" (runner), whose keys "$K0" and "$K1" stand for. Half
 * the inputs (by a hash of the input) carry a valid key on every request that has
 * no Authorization header, one key per input, so that the authenticated handlers
 * are fuzzed as much as the refusals of the other half; TVSIM_FUZZ_NO_KEYS=1 runs
 * the server without keys (access control off), as before. */
#include "fuzz_server.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <unistd.h>

#ifndef TVSIM_FUZZ_SOURCE_DIR
#define TVSIM_FUZZ_SOURCE_DIR "."
#endif

#define FUZZ_MAX_REQUESTS 8 /* x the run budget (0.5 s) stays under -timeout=10 */
#define FUZZ_MAX_IDS      8

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);
int LLVMFuzzerInitialize(int *argc, char ***argv);

static tvsim__serve_server *g_srv;
static int g_documented[600]; /* statuses docs/api/openapi.json names */
static char g_batches[FUZZ_MAX_IDS][TVSIM__SERVE_ID_LEN];
static int g_nbatches;
static int g_trace; /* TVSIM_FUZZ_TRACE=1: print every request and answer */
/* The server's API keys (access control on) and their Authorization headers;
 * g_nkeys 0 with TVSIM_FUZZ_NO_KEYS=1. g_key_for_input: the key the input's
 * requests without an Authorization header carry, -1 for none. */
#define FUZZ_KEYS 2
static char g_keys[FUZZ_KEYS][TVSIM__KEY_CHARS + 1];
static char g_bearer[FUZZ_KEYS][TVSIM__KEY_CHARS + 16];
static int g_nkeys;
static int g_key_for_input;

static void fuzz_fail(const char *what, const char *text, size_t len)
{
    fprintf(stderr, "fuzz_rest: %s: %.*s\n", what, (int)(len > 2000 ? 2000 : len), text);
    __builtin_trap();
}

static void fuzz_teardown(void)
{
    fuzz_server_free(g_srv, 1);
    g_srv = NULL;
}

static void fuzz_load_documented(void)
{
    char path[PATH_MAX];
    snprintf(path, sizeof path, "%s/docs/api/openapi.json", TVSIM_FUZZ_SOURCE_DIR);
    size_t len = 0;
    char *text = tvsim__serve_read_file(path, 16u << 20, &len);
    cJSON *doc = text ? cJSON_ParseWithLength(text, len) : NULL;
    free(text);
    const cJSON *paths = cJSON_GetObjectItemCaseSensitive(doc, "paths");
    if (!cJSON_IsObject(paths)) {
        fprintf(stderr, "fuzz_rest: cannot read the statuses of %s\n", path);
        abort();
    }
    const cJSON *p, *op, *st;
    cJSON_ArrayForEach(p, paths)
    {
        cJSON_ArrayForEach(op, p)
        {
            cJSON_ArrayForEach(st, cJSON_GetObjectItemCaseSensitive(op, "responses"))
            {
                int code = atoi(st->string);
                if (code > 0 && code < 600) g_documented[code] = 1;
            }
        }
    }
    cJSON_Delete(doc);
}

int LLVMFuzzerInitialize(int *argc, char ***argv)
{
    (void)argc;
    (void)argv;
    fuzz_load_documented();
    tvsim__serve_server *srv = fuzz_server_new();
    tvsim_serve_options *o = &srv->opt;
    o->workers = 1;
    o->batch_workers = 1;
    o->max_body_bytes = 1u << 20;
    o->max_batch_runs = 50;
    o->max_queued_runs = 500;
    o->max_pending_runs = 4;
    o->max_trace_runs = 10;
    o->max_run_samples = 2e5;
    o->max_trace_bytes = 8u << 20;
    o->max_run_wall_s = 0.5;
    o->max_run_cpu_s = 0.5;
    o->max_tick_steps = 500;
    fuzz_server_start(srv, "fuzz-rest", 1);
    g_trace = getenv("TVSIM_FUZZ_TRACE") != NULL;
    if (!getenv("TVSIM_FUZZ_NO_KEYS")) {
        static const char *const names[FUZZ_KEYS] = {"fuzz-admin", "fuzz-runner"};
        static const char *const roles[FUZZ_KEYS] = {"admin", "runner"};
        for (int i = 0; i < FUZZ_KEYS; i++) {
            char hash[TVSIM__KEY_HASH_HEX + 1];
            if (tvsim__auth_new_key(g_keys[i], sizeof g_keys[i]) ||
                tvsim__auth_hash(g_keys[i], strlen(g_keys[i]), hash) ||
                tvsim_serve_store_key_add(srv->store, names[i], roles[i], hash) != 0) {
                fprintf(stderr, "fuzz_rest: cannot add the API key %s\n", names[i]);
                abort();
            }
            snprintf(g_bearer[i], sizeof g_bearer[i], "Bearer %s", g_keys[i]);
        }
        g_nkeys = FUZZ_KEYS;
        if (tvsim__serve_auth_on(srv) != 1) {
            fprintf(stderr, "fuzz_rest: access control is not on with keys in the store\n");
            abort();
        }
    }
    g_srv = srv;
    atexit(fuzz_teardown);
    return 0;
}

/* A copy of text with $Bn replaced by the batch ids and $Kn by the API keys
 * (NUL-terminated; *out_len). */
static char *fuzz_substitute(const char *text, size_t len, size_t *out_len)
{
    size_t grow = TVSIM__SERVE_ID_LEN > TVSIM__KEY_CHARS ? TVSIM__SERVE_ID_LEN : TVSIM__KEY_CHARS;
    char *out = malloc(len * (grow / 3 + 1) + 1);
    if (!out) abort();
    size_t n = 0;
    for (size_t i = 0; i < len; i++) {
        const char *v = NULL;
        if (text[i] == '$' && i + 2 < len && text[i + 2] >= '0') {
            int k = text[i + 2] - '0';
            if (text[i + 1] == 'B' && k < g_nbatches) v = g_batches[k];
            if (text[i + 1] == 'K' && k < g_nkeys) v = g_keys[k];
        }
        if (v) {
            memcpy(out + n, v, strlen(v));
            n += strlen(v);
            i += 2;
        } else {
            out[n++] = text[i];
        }
    }
    out[n] = '\0';
    *out_len = n;
    return out;
}

static const struct {
    const char *name;
    enum lws_token_indexes token;
} fuzz_headers[] = {
    {"host", WSI_TOKEN_HOST},
    {"origin", WSI_TOKEN_ORIGIN},
    {"content-type", WSI_TOKEN_HTTP_CONTENT_TYPE},
    {"content-length", WSI_TOKEN_HTTP_CONTENT_LENGTH},
    {"transfer-encoding", WSI_TOKEN_HTTP_TRANSFER_ENCODING},
    {"authorization", WSI_TOKEN_HTTP_AUTHORIZATION},
};

static const struct {
    const char *name;
    enum lws_token_indexes token;
} fuzz_methods[] = {
    {"GET", WSI_TOKEN_GET_URI}, {"POST", WSI_TOKEN_POST_URI},   {"DELETE", WSI_TOKEN_DELETE_URI},
    {"PUT", WSI_TOKEN_PUT_URI}, {"PATCH", WSI_TOKEN_PATCH_URI}, {"OPTIONS", WSI_TOKEN_OPTIONS_URI},
};

/* Checks one answer (see the file comment). */
static void fuzz_check(const tvsim__serve_http_out *out, const char *req, size_t req_len)
{
    char what[160];
    if (out->status <= 0 || out->status >= 600 || !g_documented[out->status]) {
        if (out->status != 200) { /* 200: static files and /metrics too */
            snprintf(what, sizeof what, "status %d is not documented (or no answer)", out->status);
            fuzz_fail(what, req, req_len);
        }
    }
    const char *body = out->body ? out->body : "";
    int json = out->ctype && strstr(out->ctype, "json") != NULL;
    if (out->status >= 400) {
        cJSON *e = tvsim__serve_parse_one(body, out->body_len);
        const cJSON *err = cJSON_GetObjectItemCaseSensitive(e, "error");
        if (!json || !cJSON_IsString(cJSON_GetObjectItemCaseSensitive(err, "code")) ||
            !cJSON_IsString(cJSON_GetObjectItemCaseSensitive(err, "message")))
            fuzz_fail("an error without a JSON {error:{code,message}} body", body, out->body_len);
        cJSON_Delete(e);
    } else if (json && out->body_len) {
        cJSON *v = tvsim__serve_parse_one(body, out->body_len);
        if (!v) fuzz_fail("a JSON answer that is not one JSON value", body, out->body_len);
        cJSON_Delete(v);
    }
    if (out->status == 202) {
        if (strncmp(out->location, "/api/v1/batches/", 16))
            fuzz_fail("a 202 without a batch Location", out->location, strlen(out->location));
        if (g_nbatches < FUZZ_MAX_IDS)
            snprintf(g_batches[g_nbatches++], sizeof g_batches[0], "%s", out->location + 16);
    }
}

/* Parses and answers one request of the input. */
static void fuzz_request(tvsim__serve_server *srv, char *text, size_t len)
{
    char *end = text + len;
    char *eol = memchr(text, '\n', len);
    char *line_end = eol ? eol : end;
    *line_end = '\0';
    char *sp = strchr(text, ' ');
    if (!sp) return;
    *sp = '\0';
    char *target = sp + 1;
    target[strcspn(target, " \r")] = '\0'; /* "GET /x HTTP/1.1" */
    tvsim__serve_http_in in;
    memset(&in, 0, sizeof in);
    char *query = strchr(target, '?');
    if (query) {
        *query++ = '\0';
        in.hdr[WSI_TOKEN_HTTP_URI_ARGS] = query;
    }
    if (!target[0]) return;
    /* POST /api/v1/report starts the whole validation report: not here. */
    if (!strcmp(text, "POST") && !strncmp(target, "/api/v1/report", 14)) return;
    for (size_t i = 0; i < sizeof fuzz_methods / sizeof fuzz_methods[0]; i++)
        if (!strcmp(text, fuzz_methods[i].name)) in.hdr[fuzz_methods[i].token] = target;
    char *p = eol ? eol + 1 : end;
    const char *body = "";
    size_t body_len = 0;
    while (p < end) {
        char *nl = memchr(p, '\n', (size_t)(end - p));
        char *le = nl ? nl : end;
        if (le > p && le[-1] == '\r') le[-1] = '\0';
        *le = '\0';
        if (!*p) { /* the blank line: the body follows */
            body = nl ? nl + 1 : end;
            body_len = (size_t)(end - body);
            break;
        }
        char *colon = strchr(p, ':');
        if (colon) {
            *colon = '\0';
            char *v = colon + 1 + strspn(colon + 1, " \t");
            for (size_t i = 0; i < sizeof fuzz_headers / sizeof fuzz_headers[0]; i++)
                if (!strcasecmp(p, fuzz_headers[i].name)) in.hdr[fuzz_headers[i].token] = v;
        }
        p = nl ? nl + 1 : end;
    }
    if (!in.hdr[WSI_TOKEN_HTTP_AUTHORIZATION] && g_key_for_input >= 0)
        in.hdr[WSI_TOKEN_HTTP_AUTHORIZATION] = g_bearer[g_key_for_input];
    char cl[32];
    if (!in.hdr[WSI_TOKEN_HTTP_CONTENT_LENGTH] && body_len) {
        snprintf(cl, sizeof cl, "%zu", body_len);
        in.hdr[WSI_TOKEN_HTTP_CONTENT_LENGTH] = cl;
    }
    if (g_trace)
        fprintf(stderr, "-> %s %s%s%s (%zu body bytes%s)\n", text, target, query ? "?" : "",
                query ? query : "", body_len,
                in.hdr[WSI_TOKEN_HTTP_AUTHORIZATION] ? ", Authorization" : "");
    tvsim__serve_http_out out;
    if (tvsim__serve_http_request(srv, &in, target, body, body_len, &out)) abort();
    if (g_trace)
        fprintf(stderr, "<- %d %s %.*s\n", out.status, out.ctype ? out.ctype : "-",
                (int)(out.body_len > 300 ? 300 : out.body_len), out.body ? out.body : "");
    fuzz_check(&out, text, (size_t)(line_end - text));
    free(out.body);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    tvsim__serve_server *srv = g_srv;
    g_nbatches = 0;
    /* Half the inputs carry a key (FNV-1a of the input: a mutation anywhere may
     * flip it), the admin's or the runner's. */
    uint32_t h = 2166136261u;
    for (size_t i = 0; i < size; i++)
        h = (h ^ data[i]) * 16777619u;
    g_key_for_input = g_nkeys && (h & 1) ? (int)((h >> 1) % (uint32_t)g_nkeys) : -1;
    const char *p = (const char *)data, *end = p + size;
    for (int k = 0; k < FUZZ_MAX_REQUESTS && p <= end; k++) {
        const char *nul = memchr(p, '\0', (size_t)(end - p));
        size_t len = nul ? (size_t)(nul - p) : (size_t)(end - p);
        size_t n;
        char *text = fuzz_substitute(p, len, &n);
        fuzz_request(srv, text, n);
        free(text);
        tvsim__serve_ws_drain_mailbox(srv);
        if (!nul) break;
        p = nul + 1;
    }
    return 0;
}
