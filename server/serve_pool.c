/* The worker pool: a min-heap of live sessions keyed by their next due time (ns,
 * CLOCK_MONOTONIC), a FIFO of REST runs, and batch runs claimed from the store.
 *
 * Priority: due session ticks first (they are short and late ticks show up as
 * frame lateness), then REST runs, then batch runs. Long runs tick due sessions
 * between slices (tvsim__serve_pool_service_due), so batch work never starves
 * live sessions even when every worker is busy with it. */
#include "serve_internal.h"

#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

struct tvsim__serve_pool {
    tvsim__serve_server *srv;
    pthread_mutex_t mu;
    pthread_cond_t cv;
    tvsim__serve_session **heap;
    size_t n, cap;
    tvsim__serve_job *jobs_head, *jobs_tail;
    int njobs;
    unsigned long batch_gen; /* bumped by every kick, so a kick is never lost */
    int batch_hint;
    int stop;
    int busy;
    int batch_busy; /* workers in a batch run (at most opt.batch_workers) */
    int parse_busy; /* workers parsing a REST body (at most tvsim__parse_cap) */
    pthread_t *threads;
    int nthreads;
};

/* ------------------------------------------------------------------- heap */

static void tvsim__heap_swap(tvsim__serve_pool *p, size_t a, size_t b)
{
    tvsim__serve_session *t = p->heap[a];
    p->heap[a] = p->heap[b];
    p->heap[b] = t;
    p->heap[a]->heap_index = (long)a;
    p->heap[b]->heap_index = (long)b;
}

static void tvsim__heap_up(tvsim__serve_pool *p, size_t i)
{
    while (i > 0) {
        size_t parent = (i - 1) / 2;
        if (p->heap[parent]->due_ns <= p->heap[i]->due_ns) break;
        tvsim__heap_swap(p, i, parent);
        i = parent;
    }
}

static void tvsim__heap_down(tvsim__serve_pool *p, size_t i)
{
    for (;;) {
        size_t l = 2 * i + 1, r = l + 1, m = i;
        if (l < p->n && p->heap[l]->due_ns < p->heap[m]->due_ns) m = l;
        if (r < p->n && p->heap[r]->due_ns < p->heap[m]->due_ns) m = r;
        if (m == i) return;
        tvsim__heap_swap(p, i, m);
        i = m;
    }
}

static int tvsim__heap_push(tvsim__serve_pool *p, tvsim__serve_session *s, int64_t due)
{
    if (p->n == p->cap) {
        size_t cap = p->cap ? p->cap * 2 : 256;
        tvsim__serve_session **h = realloc(p->heap, cap * sizeof *h);
        if (!h) return -1;
        p->heap = h;
        p->cap = cap;
    }
    s->due_ns = due;
    s->heap_index = (long)p->n;
    p->heap[p->n++] = s;
    tvsim__heap_up(p, p->n - 1);
    return 0;
}

static void tvsim__heap_remove(tvsim__serve_pool *p, tvsim__serve_session *s)
{
    size_t i = (size_t)s->heap_index;
    s->heap_index = -1;
    p->n--;
    if (i == p->n) return;
    p->heap[i] = p->heap[p->n];
    p->heap[i]->heap_index = (long)i;
    tvsim__heap_down(p, i);
    tvsim__heap_up(p, i);
}

/* ----------------------------------------------------------------- ticking */

/* Pops and ticks one due session; called with mu held, returns with mu held. */
static void tvsim__tick_one(tvsim__serve_pool *p, int64_t now)
{
    tvsim__serve_session *s = p->heap[0];
    tvsim__heap_remove(p, s);
    s->ticking = 1;
    int64_t late = now - s->due_ns;
    pthread_mutex_unlock(&p->mu);
    tvsim__serve_hist_add(&p->srv->metrics.tick_lateness, late);
    int64_t next = tvsim__serve_session_tick(s, now);
    pthread_mutex_lock(&p->mu);
    s->ticking = 0;
    if (s->detach) {
        pthread_mutex_unlock(&p->mu);
        tvsim__serve_retire(p->srv, s);
        pthread_mutex_lock(&p->mu);
    } else if (s->wake) {
        s->wake = 0;
        tvsim__heap_push(p, s, tvsim__serve_mono_ns());
    } else if (next >= 0) {
        tvsim__heap_push(p, s, next);
    }
}

void tvsim__serve_pool_service_due(tvsim__serve_pool *p)
{
    pthread_mutex_lock(&p->mu);
    int64_t now = tvsim__serve_mono_ns();
    for (int guard = 0; guard < 4096 && !p->stop && p->n && p->heap[0]->due_ns <= now; guard++) {
        tvsim__tick_one(p, now);
        now = tvsim__serve_mono_ns();
    }
    pthread_mutex_unlock(&p->mu);
}

/* A REST body (POST /runs, /validate, /batches) is parsed in one go, which for a
 * body near the limit takes seconds; with more than one worker, one is always left
 * for the live sessions' ticks (docs/security.md). */
static int tvsim__parse_cap(const tvsim__serve_pool *p)
{
    return p->nthreads > 1 ? p->nthreads - 1 : 1;
}

static int tvsim__job_parses(const tvsim__serve_job *job)
{
    return job->submit_batch || job->kind == TVSIM__JOB_RUN || job->kind == TVSIM__JOB_VALIDATE;
}

typedef struct tvsim__parse_slot {
    tvsim__serve_pool *p;
    tvsim__serve_job *job;
} tvsim__parse_slot;

/* Gives the job's parse slot back (before the job is handed on: it is freed then). */
static void tvsim__parse_release(void *ctx)
{
    tvsim__parse_slot *ps = ctx;
    if (!ps->job->holds_parse) return;
    pthread_mutex_lock(&ps->p->mu);
    ps->job->holds_parse = 0;
    ps->p->parse_busy--;
    pthread_cond_broadcast(&ps->p->cv);
    pthread_mutex_unlock(&ps->p->mu);
}

static void tvsim__job_done(tvsim__parse_slot *ps)
{
    tvsim__parse_release(ps);
    tvsim__serve_job_done(ps->p->srv, ps->job);
}

/* A scenario error of a run made from a preset points at what the client sent
 * (base: "/overrides" or "/preset"), not at "/scenario", which it did not send. */
static void tvsim__rebase_error(tvsim_error *e, const char *base)
{
    static const char pre[] = "/scenario";
    size_t n = sizeof pre - 1;
    if (strncmp(e->path, pre, n) || (e->path[n] && e->path[n] != '/')) return;
    char path[sizeof e->path], msg[sizeof e->message];
    snprintf(path, sizeof path, "%s%s", base, e->path + n);
    if (!strncmp(e->message, pre, n))
        snprintf(msg, sizeof msg, "%s%.480s", base, e->message + n);
    else
        snprintf(msg, sizeof msg, "%s", e->message);
    snprintf(e->path, sizeof e->path, "%s", path);
    snprintf(e->message, sizeof e->message, "%s", msg);
}

static void tvsim__run_job(tvsim__serve_pool *p, tvsim__serve_job *job)
{
    tvsim__parse_slot ps = {p, job};
    if (job->submit_batch) {
        tvsim__serve_rest_batch_job(p->srv, job);
        tvsim__job_done(&ps);
        return;
    }
    if (job->kind == TVSIM__JOB_VALIDATE) {
        tvsim__serve_rest_validate_job(p->srv, job);
        tvsim__job_done(&ps);
        return;
    }
    if (job->kind == TVSIM__JOB_RUN && tvsim__serve_rest_run_parse(p->srv, job)) {
        tvsim__job_done(&ps);
        return;
    }
    cJSON *o = job->options_json ? cJSON_Parse(job->options_json) : NULL;
    tvsim__serve_run_opts opts;
    tvsim__serve_run_opts_parse(o, &opts);
    cJSON_Delete(o);
    opts.cancel = &job->abandoned; /* the client hung up: stop at the next slice */
    opts.owner = job->owner;
    opts.parsed = tvsim__parse_release; /* the run itself ticks due sessions between slices */
    opts.parsed_ctx = &ps;
    char *result = NULL;
    tvsim_error err;
    int rc = tvsim__serve_run_scenario(p->srv, job->scenario_json, job->scenario_len, &opts,
                                       &result, &err);
    tvsim__serve_run_opts_free(&opts);
    if (rc != 0 && job->scenario_base) tvsim__rebase_error(&err, job->scenario_base);
    if (rc == 0) {
        job->http_status = 200;
        job->body = result;
    } else if (rc == TVSIM_ESCENARIO || rc == TVSIM_ERANGE || rc == TVSIM_EINVAL) {
        job->http_status = 400;
        job->body = tvsim__serve_error_body("bad_scenario", err.path, err.message);
    } else if (rc == TVSIM__SERVE_EBUDGET) {
        job->http_status = 422;
        job->body = tvsim__serve_error_body("budget_exceeded", err.path, err.message);
    } else if (rc == TVSIM__SERVE_ECANCELLED) {
        job->http_status = 503;
        job->body = tvsim__serve_error_body("cancelled", "", err.message);
    } else {
        job->http_status = 422; /* the scenario is valid but the simulation failed */
        job->body = tvsim__serve_error_body("simulation_failed", "", err.message);
    }
    tvsim__job_done(&ps);
}

static void *tvsim__worker(void *arg)
{
    tvsim__serve_pool *p = arg;
    pthread_mutex_lock(&p->mu);
    while (!p->stop) {
        int64_t now = tvsim__serve_mono_ns();
        if (p->n && p->heap[0]->due_ns <= now) {
            tvsim__tick_one(p, now);
            continue;
        }
        if (p->jobs_head &&
            (!tvsim__job_parses(p->jobs_head) || p->parse_busy < tvsim__parse_cap(p))) {
            tvsim__serve_job *job = p->jobs_head;
            p->jobs_head = job->next;
            if (!p->jobs_head) p->jobs_tail = NULL;
            p->njobs--;
            p->busy++;
            if (tvsim__job_parses(job)) {
                p->parse_busy++;
                job->holds_parse = 1;
            }
            pthread_mutex_unlock(&p->mu);
            tvsim__run_job(p, job);
            pthread_mutex_lock(&p->mu);
            p->busy--;
            continue;
        }
        if (p->batch_hint && p->batch_busy < p->srv->opt.batch_workers) {
            unsigned long gen = p->batch_gen;
            p->busy++;
            p->batch_busy++;
            pthread_mutex_unlock(&p->mu);
            int ran = tvsim__serve_batch_work_one(p->srv);
            pthread_mutex_lock(&p->mu);
            p->busy--;
            p->batch_busy--;
            if (!ran && gen == p->batch_gen) p->batch_hint = 0;
            continue;
        }
        if (p->n) {
            int64_t due = p->heap[0]->due_ns;
            struct timespec ts = {(time_t)(due / 1000000000), (long)(due % 1000000000)};
            pthread_cond_timedwait(&p->cv, &p->mu, &ts);
        } else {
            pthread_cond_wait(&p->cv, &p->mu);
        }
    }
    pthread_mutex_unlock(&p->mu);
    return NULL;
}

/* ------------------------------------------------------------------ public */

int tvsim__serve_pool_start(tvsim__serve_server *srv, int workers, tvsim__serve_pool **out)
{
    *out = NULL;
    tvsim__serve_pool *p = calloc(1, sizeof *p);
    if (!p) return -1;
    p->srv = srv;
    pthread_mutex_init(&p->mu, NULL);
    pthread_condattr_t ca;
    pthread_condattr_init(&ca);
    pthread_condattr_setclock(&ca, CLOCK_MONOTONIC); /* due times are monotonic */
    pthread_cond_init(&p->cv, &ca);
    pthread_condattr_destroy(&ca);
    p->batch_hint = 1; /* recovered batches may be waiting */
    p->threads = calloc(workers > 0 ? (size_t)workers : 1, sizeof *p->threads);
    if (!p->threads) {
        tvsim__serve_pool_free(p);
        return -1;
    }
    *out = p; /* published before the workers start: they read srv->pool */
    for (int i = 0; i < workers; i++) {
        if (pthread_create(&p->threads[i], NULL, tvsim__worker, p) != 0) break;
        p->nthreads++;
    }
    if (p->nthreads == 0 && workers > 0) {
        *out = NULL;
        tvsim__serve_pool_free(p);
        return -1;
    }
    return 0;
}

void tvsim__serve_pool_stop(tvsim__serve_pool *p)
{
    if (!p) return;
    pthread_mutex_lock(&p->mu);
    p->stop = 1;
    pthread_cond_broadcast(&p->cv);
    pthread_mutex_unlock(&p->mu);
    for (int i = 0; i < p->nthreads; i++)
        pthread_join(p->threads[i], NULL);
    p->nthreads = 0;
}

void tvsim__serve_pool_free(tvsim__serve_pool *p)
{
    if (!p) return;
    for (tvsim__serve_job *j = p->jobs_head, *n; j; j = n) {
        n = j->next;
        /* Unstarted REST runs: hand them back so the HTTP side frees them. */
        j->http_status = 503;
        j->body = tvsim__serve_error_body("shutting_down", "", "the server is shutting down");
        tvsim__serve_job_done(p->srv, j);
    }
    for (size_t i = 0; i < p->n; i++)
        p->heap[i]->heap_index = -1;
    free(p->heap);
    free(p->threads);
    pthread_cond_destroy(&p->cv);
    pthread_mutex_destroy(&p->mu);
    free(p);
}

void tvsim__serve_pool_add(tvsim__serve_pool *p, tvsim__serve_session *s)
{
    tvsim__serve_pool_wake(p, s);
}

void tvsim__serve_pool_wake(tvsim__serve_pool *p, tvsim__serve_session *s)
{
    pthread_mutex_lock(&p->mu);
    if (!s->detach) {
        int64_t now = tvsim__serve_mono_ns();
        if (s->ticking) {
            s->wake = 1;
        } else if (s->heap_index >= 0) {
            if (s->due_ns > now) {
                s->due_ns = now;
                tvsim__heap_up(p, (size_t)s->heap_index);
            }
        } else {
            tvsim__heap_push(p, s, now);
        }
        pthread_cond_signal(&p->cv);
    }
    pthread_mutex_unlock(&p->mu);
}

int tvsim__serve_pool_detach(tvsim__serve_pool *p, tvsim__serve_session *s)
{
    pthread_mutex_lock(&p->mu);
    int now_free = 1;
    if (s->ticking) {
        s->detach = 1;
        now_free = 0;
    } else {
        s->detach = 1;
        if (s->heap_index >= 0) tvsim__heap_remove(p, s);
    }
    pthread_mutex_unlock(&p->mu);
    return now_free;
}

int tvsim__serve_pool_submit(tvsim__serve_pool *p, tvsim__serve_job *job)
{
    pthread_mutex_lock(&p->mu);
    if (p->stop || p->njobs >= p->srv->opt.max_pending_runs) {
        pthread_mutex_unlock(&p->mu);
        return -1;
    }
    job->next = NULL;
    if (p->jobs_tail)
        p->jobs_tail->next = job;
    else
        p->jobs_head = job;
    p->jobs_tail = job;
    p->njobs++;
    pthread_cond_signal(&p->cv);
    pthread_mutex_unlock(&p->mu);
    return 0;
}

void tvsim__serve_pool_batch_kick(tvsim__serve_pool *p)
{
    pthread_mutex_lock(&p->mu);
    p->batch_gen++;
    p->batch_hint = 1;
    pthread_cond_broadcast(&p->cv);
    pthread_mutex_unlock(&p->mu);
}

int tvsim__serve_pool_busy_workers(tvsim__serve_pool *p)
{
    pthread_mutex_lock(&p->mu);
    int b = p->busy;
    pthread_mutex_unlock(&p->mu);
    return b;
}

int tvsim__serve_pool_queued_jobs(tvsim__serve_pool *p)
{
    pthread_mutex_lock(&p->mu);
    int n = p->njobs;
    pthread_mutex_unlock(&p->mu);
    return n;
}

int tvsim__serve_pool_stopping(tvsim__serve_pool *p)
{
    pthread_mutex_lock(&p->mu);
    int s = p->stop;
    pthread_mutex_unlock(&p->mu);
    return s;
}
