/* GET /metrics: Prometheus text exposition format 0.0.4. */
#include "serve_internal.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static void tvsim__counter(tvsim__serve_buf *b, const char *name, const char *help, uint64_t v)
{
    tvsim__serve_buf_printf(b, "# HELP %s %s\n# TYPE %s counter\n%s %llu\n", name, help, name, name,
                            (unsigned long long)v);
}

static void tvsim__gauge(tvsim__serve_buf *b, const char *name, const char *help, double v)
{
    tvsim__serve_buf_printf(b, "# HELP %s %s\n# TYPE %s gauge\n%s ", name, help, name, name);
    tvsim__serve_buf_double(b, v);
    tvsim__serve_buf_str(b, "\n");
}

static void tvsim__hist(tvsim__serve_buf *b, const char *name, const char *help,
                        tvsim__serve_hist *h)
{
    static const char *const le[TVSIM__SERVE_HIST_BUCKETS] = {
        "0.0001", "0.00025", "0.0005", "0.001", "0.0025", "0.005",
        "0.01",   "0.025",   "0.05",   "0.1",   "0.25",   "1"};
    tvsim__serve_buf_printf(b, "# HELP %s %s\n# TYPE %s histogram\n", name, help, name);
    uint64_t cum = 0;
    for (int i = 0; i <= TVSIM__SERVE_HIST_BUCKETS; i++) {
        cum += atomic_load(&h->count[i]);
        tvsim__serve_buf_printf(b, "%s_bucket{le=\"%s\"} %llu\n", name,
                                i < TVSIM__SERVE_HIST_BUCKETS ? le[i] : "+Inf",
                                (unsigned long long)cum);
    }
    tvsim__serve_buf_printf(b, "%s_sum ", name);
    tvsim__serve_buf_double(b, (double)atomic_load(&h->sum_ns) * 1e-9);
    tvsim__serve_buf_printf(b, "\n%s_count %llu\n", name, (unsigned long long)cum);
}

void tvsim__serve_metrics_sample_rtf(tvsim__serve_server *srv)
{
    tvsim__serve_metrics *m = &srv->metrics;
    int64_t now = tvsim__serve_mono_ns();
    uint64_t sim = atomic_load(&m->sim_us_live);
    if (m->rtf_last_ns && now > m->rtf_last_ns) {
        /* Simulated seconds per wall second over the last interval, all live sessions. */
        m->rtf_live = (double)(sim - m->rtf_last_sim_us) * 1e3 / (double)(now - m->rtf_last_ns);
    }
    m->rtf_last_ns = now;
    m->rtf_last_sim_us = sim;
}

char *tvsim__serve_metrics_text(tvsim__serve_server *srv)
{
    tvsim__serve_metrics *m = &srv->metrics;
    tvsim__serve_buf b;
    tvsim__serve_buf_init(&b, 0);
    size_t running = 0, paused = 0, orphaned = 0, ring_frames = 0, ring_samples = 0;
    for (size_t i = 0; i < srv->nbuckets; i++) {
        for (tvsim__serve_session *s = srv->buckets[i]; s; s = s->hash_next) {
            pthread_mutex_lock(&s->mu);
            if (s->state == TVSIM__SESSION_RUNNING)
                running++;
            else
                paused++;
            ring_frames += (size_t)(s->head_seq - s->tail_seq);
            ring_samples += s->ring_samples_used;
            pthread_mutex_unlock(&s->mu);
            if (s->orphan_since_ns) orphaned++;
        }
    }
    tvsim__serve_buf_printf(&b,
                            "# HELP tvsim_build_info The running tvsim's version.\n"
                            "# TYPE tvsim_build_info gauge\n"
                            "tvsim_build_info{version=\"%s\"} 1\n",
                            tvsim_version());
    tvsim__serve_buf_printf(&b,
                            "# HELP tvsim_sessions Live sessions by state.\n"
                            "# TYPE tvsim_sessions gauge\n"
                            "tvsim_sessions{state=\"running\"} %zu\n"
                            "tvsim_sessions{state=\"stopped\"} %zu\n",
                            running, paused);
    tvsim__gauge(&b, "tvsim_sessions_orphaned", "Sessions whose owner disconnected (in grace).",
                 (double)orphaned);
    tvsim__gauge(&b, "tvsim_ring_frames", "Frames held in all session rings.", (double)ring_frames);
    tvsim__gauge(&b, "tvsim_ring_samples", "Samples held in all session rings.",
                 (double)ring_samples);
    tvsim__gauge(&b, "tvsim_connections", "Open WebSocket connections.", (double)srv->nconns);
    size_t cached = 0;
    for (size_t i = 0; i < TVSIM__SCN_CACHE; i++)
        cached += srv->scn[i].text != NULL;
    tvsim__gauge(&b, "tvsim_scenarios_cached",
                 "Parsed scenarios kept for creates of the same document.", (double)cached);
    tvsim__counter(&b, "tvsim_scenario_cache_hits_total",
                   "Session creates that reused a parsed scenario (one copy shared).",
                   atomic_load(&m->scenario_cache_hits));
    tvsim__counter(&b, "tvsim_heap_trims_total",
                   "Passes that returned freed heap memory to the system (--heap-trim).",
                   atomic_load(&m->heap_trims));
    tvsim__gauge(&b, "tvsim_heap_trim_seconds_total", "Wall time spent in those passes.",
                 (double)atomic_load(&m->heap_trim_ns) * 1e-9);
    tvsim__counter(&b, "tvsim_heap_released_bytes_total",
                   "Resident memory those passes gave back to the system.",
                   atomic_load(&m->heap_released));
    tvsim__gauge(&b, "tvsim_heap_in_use_bytes", "Heap bytes in use at the last pass.",
                 (double)atomic_load(&m->heap_in_use));
    tvsim__counter(&b, "tvsim_sessions_created_total", "Sessions created.",
                   atomic_load(&m->sessions_created));
    tvsim__counter(&b, "tvsim_sessions_closed_total", "Sessions closed.",
                   atomic_load(&m->sessions_closed));
    tvsim__counter(&b, "tvsim_sessions_errored_total", "Sessions ended by a simulation error.",
                   atomic_load(&m->sessions_errored));
    tvsim__counter(&b, "tvsim_frames_sent_total", "Frames sent to subscribers.",
                   atomic_load(&m->frames_sent));
    tvsim__counter(&b, "tvsim_frames_dropped_total", "Frames dropped for slow subscribers.",
                   atomic_load(&m->frames_dropped));
    tvsim__counter(&b, "tvsim_samples_sent_total", "Samples sent in frames.",
                   atomic_load(&m->samples_sent));
    tvsim__counter(&b, "tvsim_ws_messages_received_total", "Client messages received.",
                   atomic_load(&m->ws_messages_in));
    tvsim__counter(&b, "tvsim_ws_errors_sent_total", "Error replies sent.",
                   atomic_load(&m->ws_errors_out));
    tvsim__counter(&b, "tvsim_ws_connections_total", "WebSocket connections accepted.",
                   atomic_load(&m->ws_connections_total));
    tvsim__counter(&b, "tvsim_ws_slow_disconnects_total", "Clients cut off for being too slow.",
                   atomic_load(&m->ws_slow_disconnects));
    tvsim__counter(&b, "tvsim_ws_oversize_closes_total", "Connections closed with 1009.",
                   atomic_load(&m->ws_oversize_closes));
    tvsim__counter(&b, "tvsim_http_requests_total", "HTTP requests handled.",
                   atomic_load(&m->http_requests));
    tvsim__counter(&b, "tvsim_ticks_total", "Live session ticks.", atomic_load(&m->ticks));
    tvsim__gauge(&b, "tvsim_batch_queue_runs", "Batch runs waiting in the store.",
                 (double)atomic_load(&srv->batch_queued));
    tvsim__gauge(&b, "tvsim_rest_runs_waiting", "POST /runs waiting for a worker.",
                 srv->pool ? (double)tvsim__serve_pool_queued_jobs(srv->pool) : 0.0);
    tvsim__gauge(&b, "tvsim_workers_busy", "Workers running a REST or batch run.",
                 srv->pool ? (double)tvsim__serve_pool_busy_workers(srv->pool) : 0.0);
    tvsim__counter(&b, "tvsim_batches_accepted_total", "Batches accepted.",
                   atomic_load(&m->batches_accepted));
    tvsim__serve_buf_printf(&b,
                            "# HELP tvsim_runs_total Runs (REST and batch) by outcome.\n"
                            "# TYPE tvsim_runs_total counter\n"
                            "tvsim_runs_total{outcome=\"ok\"} %llu\n"
                            "tvsim_runs_total{outcome=\"failed\"} %llu\n"
                            "tvsim_runs_total{outcome=\"cancelled\"} %llu\n",
                            (unsigned long long)atomic_load(&m->runs_ok),
                            (unsigned long long)atomic_load(&m->runs_failed),
                            (unsigned long long)atomic_load(&m->runs_cancelled));
    tvsim__hist(&b, "tvsim_run_duration_seconds", "Wall time of one run.", &m->run_duration);
    tvsim__hist(&b, "tvsim_tick_lateness_seconds",
                "How late live ticks started after their due time.", &m->tick_lateness);
    tvsim__gauge(&b, "tvsim_realtime_factor",
                 "Simulated seconds per wall second, summed over live sessions.", m->rtf_live);
    uint64_t cpu = atomic_load(&m->run_cpu_ns);
    tvsim__gauge(&b, "tvsim_run_realtime_factor",
                 "Simulated seconds per wall second of run time, batch and REST runs.",
                 cpu ? (double)atomic_load(&m->sim_us_runs) * 1e3 / (double)cpu : 0.0);
    tvsim__serve_agent_metrics(srv, &b);
    if (b.oom) {
        tvsim__serve_buf_free(&b);
        return NULL;
    }
    return b.data;
}
