/* The validation report from the server (docs/rest.md "Validation report"):
 * POST /api/v1/report starts `tvsim report`'s generation (cmd_report.c,
 * tvsim__report_build) on a thread of its own, GET /api/v1/report says how far
 * it got, GET /api/v1/report/index.html serves the page once done. One
 * generation per server start, cached; the service thread never waits for it
 * (it only reads the state under a mutex), so sessions and other requests
 * carry on. The scenarios are the server's own --scenarios-dir. */
#include <pthread.h>
#include <stdatomic.h>
#include <stdlib.h>
#include <string.h>

#include "cmd_report.h"
#include "serve_internal.h"

typedef enum {
    TVSIM__REPORT_IDLE = 0,
    TVSIM__REPORT_RUNNING,
    TVSIM__REPORT_DONE,
    TVSIM__REPORT_FAILED
} tvsim__report_state;

static const char *const STATE_NAMES[] = {"idle", "running", "done", "failed"};

struct tvsim__serve_report {
    pthread_mutex_t mu;
    pthread_t thread;
    int have_thread;
    atomic_int cancel; /* shutdown: the generation stops at its next slice */
    /* Under mu: */
    tvsim__report_state state;
    int done, total; /* scenarios run so far, of total */
    double started_s, finished_s;
    char message[512];
    tvsim__report_result result; /* state DONE: the page and the verdicts */
    char scenarios_dir[PATH_MAX];
};

static void tvsim__report_progress(void *ctx, int done, int total)
{
    struct tvsim__serve_report *r = ctx;
    pthread_mutex_lock(&r->mu);
    r->done = done;
    r->total = total;
    pthread_mutex_unlock(&r->mu);
}

static int tvsim__report_cancelled(void *ctx)
{
    struct tvsim__serve_report *r = ctx;
    return atomic_load(&r->cancel);
}

static void *tvsim__report_thread(void *arg)
{
    struct tvsim__serve_report *r = arg;
    tvsim__report_hooks hooks = {tvsim__report_progress, tvsim__report_cancelled, r, 1};
    tvsim__report_result res;
    char msg[512];
    int rc = tvsim__report_build(r->scenarios_dir, &hooks, &res, msg, sizeof msg);
    pthread_mutex_lock(&r->mu);
    r->finished_s = tvsim__serve_wall_s();
    snprintf(r->message, sizeof r->message, "%s", msg);
    if (rc >= 0) {
        r->result = res;
        r->state = TVSIM__REPORT_DONE;
    } else {
        r->state = TVSIM__REPORT_FAILED;
    }
    pthread_mutex_unlock(&r->mu);
    return NULL;
}

static struct tvsim__serve_report *tvsim__report_get(tvsim__serve_server *srv)
{
    if (!srv->report) { /* service thread only: no race on creation */
        struct tvsim__serve_report *r = calloc(1, sizeof *r);
        if (!r) return NULL;
        pthread_mutex_init(&r->mu, NULL);
        atomic_init(&r->cancel, 0);
        snprintf(r->scenarios_dir, sizeof r->scenarios_dir, "%s", srv->opt.scenarios_dir);
        srv->report = r;
    }
    return srv->report;
}

/* The status document (under r->mu). */
static char *tvsim__report_status(struct tvsim__serve_report *r)
{
    tvsim__serve_buf b;
    tvsim__serve_buf_init(&b, 0);
    tvsim__serve_buf_printf(&b, "{\"state\":\"%s\",\"done\":%d,\"total\":%d", STATE_NAMES[r->state],
                            r->done, r->total);
    if (r->state != TVSIM__REPORT_IDLE) {
        tvsim__serve_buf_str(&b, ",\"elapsed_s\":");
        tvsim__serve_buf_double(
            &b, (r->state == TVSIM__REPORT_RUNNING ? tvsim__serve_wall_s() : r->finished_s) -
                    r->started_s);
    }
    if (r->state == TVSIM__REPORT_DONE) {
        const tvsim__report_result *res = &r->result;
        tvsim__serve_buf_printf(&b,
                                ",\"pass\":%s,\"figures_pass\":%d,\"figures_fail\":%d,"
                                "\"not_run\":%d,\"html\":\"/api/v1/report/index.html\","
                                "\"cases\":[",
                                res->n_fail ? "false" : "true", res->n_pass, res->n_fail,
                                res->n_not_run);
        for (int i = 0; i < res->n_cases; i++) {
            tvsim__serve_buf_str(&b, i ? ",{\"id\":" : "{\"id\":");
            tvsim__serve_buf_json_str(&b, res->cases[i].id);
            tvsim__serve_buf_str(&b, ",\"title\":");
            tvsim__serve_buf_json_str(&b, res->cases[i].title);
            tvsim__serve_buf_printf(&b, ",\"pass\":%s}", res->cases[i].pass ? "true" : "false");
        }
        tvsim__serve_buf_str(&b, "]");
    }
    if (r->message[0]) {
        tvsim__serve_buf_str(&b, ",\"message\":");
        tvsim__serve_buf_json_str(&b, r->message);
    }
    tvsim__serve_buf_str(&b, "}");
    return b.data;
}

char *tvsim__serve_report_request(tvsim__serve_server *srv, int post, const char *what, int *status,
                                  const char **ctype)
{
    *ctype = "application/json";
    struct tvsim__serve_report *r = tvsim__report_get(srv);
    if (!r) {
        *status = 500;
        return tvsim__serve_error_body("internal", "", "out of memory");
    }
    char *out = NULL;
    pthread_mutex_lock(&r->mu);
    if (!strcmp(what, "html")) {
        if (r->state == TVSIM__REPORT_DONE) {
            out = malloc(r->result.len + 1);
            if (out) {
                memcpy(out, r->result.html, r->result.len);
                out[r->result.len] = '\0';
                *status = 200;
                *ctype = "text/html; charset=utf-8";
            } else {
                *status = 500;
                out = tvsim__serve_error_body("internal", "", "out of memory");
            }
        } else {
            *status = 409;
            char msg[160];
            snprintf(msg, sizeof msg, "the report is %s; POST /api/v1/report starts it",
                     r->state == TVSIM__REPORT_RUNNING  ? "still being generated"
                     : r->state == TVSIM__REPORT_FAILED ? "not available (its generation failed)"
                                                        : "not generated yet");
            out = tvsim__serve_error_body("not_ready", "", msg);
        }
    } else {
        if (post && (r->state == TVSIM__REPORT_IDLE || r->state == TVSIM__REPORT_FAILED)) {
            r->state = TVSIM__REPORT_RUNNING;
            r->done = 0;
            r->total = 0;
            r->message[0] = '\0';
            r->started_s = tvsim__serve_wall_s();
            if (r->have_thread) pthread_join(r->thread, NULL); /* the failed one has ended */
            r->have_thread = pthread_create(&r->thread, NULL, tvsim__report_thread, r) == 0;
            if (!r->have_thread) {
                r->state = TVSIM__REPORT_FAILED;
                snprintf(r->message, sizeof r->message, "could not start a thread");
            }
        }
        *status = r->state == TVSIM__REPORT_RUNNING && post ? 202 : 200;
        out = tvsim__report_status(r);
    }
    pthread_mutex_unlock(&r->mu);
    return out;
}

void tvsim__serve_report_stop(tvsim__serve_server *srv)
{
    struct tvsim__serve_report *r = srv->report;
    if (!r) return;
    atomic_store(&r->cancel, 1);
    if (r->have_thread) pthread_join(r->thread, NULL);
    tvsim__report_result_free(&r->result);
    pthread_mutex_destroy(&r->mu);
    free(r);
    srv->report = NULL;
}
