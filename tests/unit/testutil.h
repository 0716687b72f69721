/* Tiny test harness shared by the C tests: checks that count, a closing
 * "N passed, N failed" line, and a scenario runner that keeps every sample. */
#ifndef TVSIM_TESTUTIL_H
#define TVSIM_TESTUTIL_H

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "tvsim/tvsim.h"

static int tu_passed, tu_failed;

#define CHECK(cond, ...)                                                                           \
    do {                                                                                           \
        if (cond) {                                                                                \
            tu_passed++;                                                                           \
        } else {                                                                                   \
            tu_failed++;                                                                           \
            fprintf(stderr, "FAIL %s:%d: ", __FILE__, __LINE__);                                   \
            fprintf(stderr, __VA_ARGS__);                                                          \
            fputc('\n', stderr);                                                                   \
        }                                                                                          \
    } while (0)

/* |a - b| <= tol (absolute). */
#define CHECK_NEAR(a, b, tol, what)                                                                \
    CHECK(fabs((a) - (b)) <= (tol), "%s: %.12g vs %.12g (tol %.3g)", what, (double)(a),            \
          (double)(b), (double)(tol))

/* |a - b| <= rel * |b| */
#define CHECK_REL(a, b, rel, what)                                                                 \
    CHECK(fabs((a) - (b)) <= (rel)*fabs(b), "%s: %.12g vs %.12g (rel %.3g)", what, (double)(a),    \
          (double)(b), (double)(rel))

static inline int tu_finish(void)
{
    printf("%d passed, %d failed\n", tu_passed, tu_failed);
    return tu_failed ? 1 : 0;
}

/* The scenario file at path, at another output rate if rate > 0: the
 * scenario, or NULL with a failed check naming it. */
static inline tvsim_scenario *tu_load_file(const char *path, const char *name, double rate)
{
    tvsim_scenario *sc = NULL;
    tvsim_error err = {0};
    if (tvsim_scenario_load(path, &sc, &err) != TVSIM_OK) {
        CHECK(0, "%s: %s", name, err.message);
        return NULL;
    }
    if (rate > 0) tvsim_scenario_set_sample_rate(sc, rate);
    return sc;
}

/* The scenario file at path and a session of it: 0, or -1 with a failed check
 * naming it (nothing left to free). */
static inline int tu_open_file(const char *path, const char *name, tvsim_scenario **sc,
                               tvsim_session **s)
{
    tvsim_error err = {0};
    *s = NULL;
    if (!(*sc = tu_load_file(path, name, 0))) return -1;
    if (tvsim_session_create(*sc, s, &err) != TVSIM_OK) {
        CHECK(0, "%s: %s", name, err.message);
        tvsim_scenario_free(*sc);
        *sc = NULL;
        return -1;
    }
    return 0;
}

#ifdef TVSIM_SOURCE_DIR
#include <dirent.h>

/* fn(path, file name, ctx) for each .json file in the source tree's scenarios/, in
 * directory order; returns how many (-1: no scenarios/ directory). */
static inline int tu_each_bundled(void (*fn)(const char *path, const char *name, void *ctx),
                                  void *ctx)
{
    char dir[1024];
    snprintf(dir, sizeof dir, "%s/scenarios", TVSIM_SOURCE_DIR);
    DIR *d = opendir(dir);
    if (!d) return -1;
    int count = 0;
    for (struct dirent *de; (de = readdir(d));) {
        size_t n = strlen(de->d_name);
        if (n < 6 || strcmp(de->d_name + n - 5, ".json") != 0) continue;
        char path[1400];
        snprintf(path, sizeof path, "%s/%s", dir, de->d_name);
        fn(path, de->d_name, ctx);
        count++;
    }
    closedir(d);
    return count;
}
#endif

/* A finished run: every sample, row-major. */
typedef struct tu_run {
    tvsim_session *session;
    size_t n, width;
    double *data;
    int status; /* last tvsim_session_advance() result */
} tu_run;

static inline char *tu_read_file(const char *path, size_t *len)
{
    FILE *f = fopen(path, "rb");
    if (!f) return NULL;
    fseek(f, 0, SEEK_END);
    long n = ftell(f);
    fseek(f, 0, SEEK_SET);
    char *buf = malloc((size_t)n + 1);
    if (buf && fread(buf, 1, (size_t)n, f) != (size_t)n) {
        free(buf);
        buf = NULL;
    }
    fclose(f);
    if (buf) {
        buf[n] = '\0';
        if (len) *len = (size_t)n;
    }
    return buf;
}

/* Run the session to t_end, keeping every sample. */
static inline void tu_run_session(tu_run *r, double t_end)
{
    r->width = tvsim_session_channel_count(r->session);
    double *chunk = malloc(sizeof(double) * r->width * TVSIM_SAMPLE_BUFFER);
    for (;;) {
        r->status = tvsim_session_advance(r->session, t_end);
        size_t got = tvsim_session_read(r->session, chunk, TVSIM_SAMPLE_BUFFER);
        if (got) {
            r->data = realloc(r->data, sizeof(double) * r->width * (r->n + got));
            memcpy(&r->data[r->n * r->width], chunk, sizeof(double) * r->width * got);
            r->n += got;
        }
        if (r->status != TVSIM_OK ||
            (tvsim_session_time(r->session) >= t_end && !tvsim_session_pending(r->session)))
            break;
    }
    free(chunk);
}

/* Parse a JSON text and run it for its duration; aborts the test on a bad scenario. */
static inline tu_run tu_run_json(const char *json)
{
    tu_run r = {0};
    tvsim_scenario *sc = NULL;
    tvsim_error err = {0};
    if (tvsim_scenario_parse(json, strlen(json), &sc, &err) != TVSIM_OK ||
        tvsim_session_create(sc, &r.session, &err) != TVSIM_OK) {
        fprintf(stderr, "scenario rejected: %s\n%s\n", err.message, json);
        exit(2);
    }
    tu_run_session(&r, tvsim_scenario_duration(sc));
    tvsim_scenario_free(sc);
    return r;
}

/* tu_run_json() of a printf-formatted document. */
static inline tu_run tu_run_jsonf(const char *fmt, ...) __attribute__((format(printf, 1, 2)));
static inline tu_run tu_run_jsonf(const char *fmt, ...)
{
    char json[4096];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(json, sizeof json, fmt, ap);
    va_end(ap);
    return tu_run_json(json);
}

static inline tu_run tu_run_file(const char *relative)
{
    char path[1024];
    snprintf(path, sizeof path, "%s/%s", TVSIM_SOURCE_DIR, relative);
    char *text = tu_read_file(path, NULL);
    if (!text) {
        fprintf(stderr, "cannot read %s\n", path);
        exit(2);
    }
    tu_run r = tu_run_json(text);
    free(text);
    return r;
}

static inline int tu_channel(const tu_run *r, const char *name)
{
    int c = tvsim_session_channel_index(r->session, name);
    if (c < 0) {
        fprintf(stderr, "no channel %s\n", name);
        exit(2);
    }
    return c;
}

/* Channel value at the sample nearest to t. */
static inline double tu_at(const tu_run *r, const char *name, double t)
{
    int c = tu_channel(r, name);
    size_t best = 0;
    for (size_t i = 0; i < r->n; i++)
        if (fabs(r->data[i * r->width] - t) < fabs(r->data[best * r->width] - t)) best = i;
    return r->data[best * r->width + (size_t)c];
}

static inline double tu_last(const tu_run *r, const char *name)
{
    return r->data[(r->n - 1) * r->width + (size_t)tu_channel(r, name)];
}

static inline void tu_free(tu_run *r)
{
    tvsim_session_free(r->session);
    free(r->data);
    memset(r, 0, sizeof *r);
}

#endif
