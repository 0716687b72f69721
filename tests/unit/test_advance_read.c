/* tvsim_session_advance_read(): the samples written straight into the
 * caller's buffer are those of tvsim_session_advance() + tvsim_session_read(),
 * bit for bit, with the same events and state: buffers smaller and larger than
 * the session's own, samples pending before the call, inputs set between
 * calls, both output paths; bad arguments are refused and a failed session
 * keeps the samples it made. */
#include "internal.h"
#include "testutil.h"

typedef struct trace {
    double *data;
    size_t n, width;
    int kinds[512];
    double ev_t[512];
    size_t n_ev;
    double t_end_state[64]; /* the outputs at the end, from tvsim_session_outputs */
    int status;
} trace;

static tvsim_scenario *parse(const char *json, double rate, int exact)
{
    tvsim_error err = {0};
    tvsim_scenario *sc = NULL;
    if (tvsim_scenario_parse(json, strlen(json), &sc, &err) != TVSIM_OK) {
        fprintf(stderr, "scenario rejected: %s\n", err.message);
        exit(2);
    }
    tvsim_scenario_set_sample_rate(sc, rate);
    sc->solver.exact_output = exact;
    return sc;
}

static void keep(trace *tr, const double *rows, size_t n)
{
    if (!n) return;
    tr->data = realloc(tr->data, sizeof(double) * tr->width * (tr->n + n));
    memcpy(&tr->data[tr->n * tr->width], rows, sizeof(double) * tr->width * n);
    tr->n += n;
}

static void keep_events(tvsim_session *s, trace *tr)
{
    tvsim_event ev[64];
    size_t got;
    while ((got = tvsim_session_read_events(s, ev, 64)) > 0)
        for (size_t i = 0; i < got && tr->n_ev < 512; i++, tr->n_ev++) {
            tr->kinds[tr->n_ev] = ev[i].kind;
            tr->ev_t[tr->n_ev] = ev[i].t;
        }
}

/* Advance in ticks of tick_s to t_end, setting "steer" every 7th tick; with
 * rows > 0 through advance_read into a buffer of that many rows, else through
 * advance + read. pre > 0: that many samples are left pending (advance alone)
 * before the first tick's call (the ticks up to pre then only read them). */
static void run(const tvsim_scenario *sc, double t_end, double tick_s, size_t rows, double pre,
                trace *tr)
{
    tvsim_error err = {0};
    tvsim_session *s = NULL;
    memset(tr, 0, sizeof *tr);
    if (tvsim_session_create(sc, &s, &err) != TVSIM_OK) {
        fprintf(stderr, "session: %s\n", err.message);
        exit(2);
    }
    tr->width = tvsim_session_channel_count(s);
    size_t cap = rows ? rows : TVSIM_SAMPLE_BUFFER;
    double *buf = malloc(sizeof(double) * tr->width * cap);
    if (pre > 0) tr->status = tvsim_session_advance(s, pre);
    int tick = 0;
    for (double t = tick_s; tr->status == TVSIM_OK && t <= t_end + 1e-9; t += tick_s, tick++) {
        if (tick % 7 == 3)
            CHECK(tvsim_session_set_input(s, "steer", 0.002 * (tick % 5)) == TVSIM_OK, "steer");
        for (int guard = 0; guard < 100000; guard++) {
            size_t n = 0;
            int rc;
            if (rows) {
                rc = tvsim_session_advance_read(s, t, buf, rows, &n);
                CHECK(n <= rows, "%zu rows written into %zu", n, rows);
                CHECK(n == rows || tvsim_session_pending(s) == 0,
                      "%zu rows written, %zu samples left pending", n, tvsim_session_pending(s));
            } else {
                rc = tvsim_session_advance(s, t);
                n = tvsim_session_read(s, buf, cap);
            }
            keep(tr, buf, n);
            keep_events(s, tr);
            tr->status = rc;
            if (rc != TVSIM_OK ||
                (tvsim_session_time(s) >= t - 1e-12 && tvsim_session_pending(s) == 0))
                break;
        }
    }
    if (tr->status == TVSIM_OK && tr->width <= 64) tvsim_session_outputs(s, tr->t_end_state);
    free(buf);
    tvsim_session_free(s);
}

static void same(const char *what, const trace *a, const trace *b)
{
    CHECK(a->status == b->status, "%s: status %d vs %d", what, a->status, b->status);
    CHECK(a->n == b->n && a->width == b->width, "%s: %zu vs %zu samples", what, a->n, b->n);
    size_t differ = 0;
    for (size_t i = 0; a->n == b->n && i < a->n * a->width; i++)
        differ += memcmp(&a->data[i], &b->data[i], sizeof(double)) != 0;
    CHECK(differ == 0, "%s: %zu values differ", what, differ);
    CHECK(a->n_ev == b->n_ev, "%s: %zu vs %zu events", what, a->n_ev, b->n_ev);
    for (size_t i = 0; i < a->n_ev && i < b->n_ev; i++)
        CHECK(a->kinds[i] == b->kinds[i] && a->ev_t[i] == b->ev_t[i],
              "%s: event %zu: %d at %.12g vs %d at %.12g", what, i, a->kinds[i], a->ev_t[i],
              b->kinds[i], b->ev_t[i]);
    CHECK(memcmp(a->t_end_state, b->t_end_state, sizeof a->t_end_state) == 0,
          "%s: the outputs at the end differ", what);
    printf("%-48s %6zu samples %3zu events: identical\n", what, a->n, a->n_ev);
}

static const char ntu[] =
    "{\"vehicle\":\"toyota_new_ev\",\"duration\":4,\"driveline\":{\"mechanism\":\"ntu\","
    "\"params\":{\"brake_model\":\"friction\",\"case_inertia\":0.1}},"
    "\"driver\":{\"initial_speed\":16.7,\"steer\":[[0,0],[1.0037,0],[1.1037,0.03]],"
    "\"drive_torque\":8},\"actuators\":{\"tv_brake\":[[0,0],[2.00311,0],[2.1071,20]]}}";

static void compare_paths(void)
{
    static const struct {
        const char *what;
        double rate;
        int exact;
        double tick;
        size_t rows;
        double pre;
    } cases[] = {
        {"1 kHz, 0.5 s ticks, 7-row buffer", 1000, 0, 0.5, 7, 0},
        {"1 kHz, one advance, 5000-row buffer (> 4096)", 1000, 0, 4.0, 5000, 0},
        {"1 kHz, 0.25 s ticks, 1-row buffer, 0.3 s pending", 1000, 0, 0.25, 1, 0.3},
        {"100 Hz, 20 ms ticks, 3-row buffer, 0.1 s pending", 100, 0, 0.02, 3, 0.1},
        {"exact output, 100 Hz, 0.1 s ticks, 16 rows", 100, 1, 0.1, 16, 0},
        {"7 Hz, 1 s ticks, 2-row buffer", 7, 0, 1.0, 2, 0},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        tvsim_scenario *sc = parse(ntu, cases[i].rate, cases[i].exact);
        trace a, b;
        run(sc, 4.0, cases[i].tick, 0, cases[i].pre, &a);
        run(sc, 4.0, cases[i].tick, cases[i].rows, cases[i].pre, &b);
        same(cases[i].what, &a, &b);
        free(a.data);
        free(b.data);
        tvsim_scenario_free(sc);
    }
}

static void bad_arguments(void)
{
    tvsim_scenario *sc = parse(ntu, 100, 0);
    tvsim_error err = {0};
    tvsim_session *s = NULL;
    CHECK(tvsim_session_create(sc, &s, &err) == TVSIM_OK, "session");
    size_t width = tvsim_session_channel_count(s), n = 99;
    double *buf = malloc(sizeof(double) * width * 8);
    CHECK(tvsim_session_advance_read(NULL, 1, buf, 8, &n) == TVSIM_EINVAL && n == 0,
          "NULL session accepted");
    CHECK(tvsim_session_advance_read(s, 1, NULL, 8, &n) == TVSIM_EINVAL && n == 0,
          "NULL buffer accepted");
    CHECK(tvsim_session_advance_read(s, 1, buf, 0, &n) == TVSIM_EINVAL, "0 rows accepted");
    CHECK(tvsim_session_advance_read(s, 1, buf, 8, NULL) == TVSIM_EINVAL, "NULL n_read accepted");
    CHECK(tvsim_session_advance_read(s, NAN, buf, 8, &n) == TVSIM_EINVAL, "NaN t_end accepted");
    CHECK(tvsim_session_pending(s) == 1 && tvsim_session_time(s) == 0.0,
          "a refused call changed the session");
    /* A full buffer stops the advance early; the session's own buffer stays empty. */
    CHECK(tvsim_session_advance_read(s, 1, buf, 8, &n) == TVSIM_OK && n == 8, "8 rows (%zu)", n);
    CHECK(buf[7 * width] > 0.069 && buf[7 * width] < 0.071, "row 8 is t = 0.07 s (%g)",
          buf[7 * width]);
    CHECK(tvsim_session_time(s) < 1.0 && tvsim_session_pending(s) == 0, "stopped at t = %g",
          tvsim_session_time(s));
    free(buf);
    tvsim_session_free(s);
    tvsim_scenario_free(sc);
}

/* A run that fails (too few steps allowed between samples) keeps its samples. */
static void failure(void)
{
    static const char json[] =
        "{\"vehicle\":\"toyota_new_ev\",\"duration\":20,\"solver\":{\"max_steps\":10},"
        "\"driver\":{\"initial_speed\":16.7,\"steer\":[[0,0],[0.5,0],[0.6,0.02]]}}";
    tvsim_scenario *sc = parse(json, 0.2, 0);
    trace a, b;
    run(sc, 20.0, 20.0, 0, 0, &a);
    run(sc, 20.0, 20.0, 4, 0, &b);
    CHECK(a.status == TVSIM_ESOLVER, "the run fails (%d)", a.status);
    same("a failing run (max_steps 10, 0.2 Hz)", &a, &b);
    free(a.data);
    free(b.data);
    tvsim_scenario_free(sc);
}

int main(void)
{
    compare_paths();
    bad_arguments();
    failure();
    return tu_finish();
}
