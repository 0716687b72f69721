/* tvsim_session_set_sample_capacity(): a small sample ring gives the same samples
 * as the default one, advance stops early when it is full, and bad capacities are
 * refused. */
#include "testutil.h"

static tvsim_scenario *make_scenario(void)
{
    const char *json = "{\"mode\":\"vehicle\",\"vehicle\":\"toyota_new_ev\",\"duration\":2,"
                       "\"driver\":{\"initial_speed\":16.7,\"steer\":[[0,0],[0.5,0],[0.6,0.02]]}}";
    tvsim_error err = {0};
    tvsim_scenario *sc = NULL;
    if (tvsim_scenario_parse(json, strlen(json), &sc, &err) != TVSIM_OK) {
        fprintf(stderr, "scenario rejected: %s\n", err.message);
        exit(2);
    }
    tvsim_scenario_set_sample_rate(sc, 100.0);
    return sc;
}

static tvsim_session *make_session(const tvsim_scenario *sc)
{
    tvsim_error err = {0};
    tvsim_session *s = NULL;
    if (tvsim_session_create(sc, &s, &err) != TVSIM_OK) {
        fprintf(stderr, "scenario rejected: %s\n", err.message);
        exit(2);
    }
    return s;
}

/* Advances in ticks of tick_s, reading after every advance (as the server does), and
 * keeps every sample. Checks that the ring never holds more than its capacity. */
static size_t run_ticks(tvsim_session *s, double t_end, double tick_s, double *out, size_t max)
{
    size_t width = tvsim_session_channel_count(s), n = 0, cap = tvsim_session_sample_capacity(s);
    double *buf = malloc(sizeof(double) * width * cap);
    int full_stops = 0;
    for (double t = tick_s; t <= t_end + 1e-9; t += tick_s) {
        for (int guard = 0; guard < 10000; guard++) {
            int rc = tvsim_session_advance(s, t);
            CHECK(rc == TVSIM_OK, "advance to %g: %d", t, rc);
            CHECK(tvsim_session_pending(s) <= cap, "pending %zu > capacity %zu",
                  tvsim_session_pending(s), cap);
            if (tvsim_session_pending(s) == cap && tvsim_session_time(s) < t - 1e-12) full_stops++;
            size_t got = tvsim_session_read(s, buf, cap);
            for (size_t i = 0; i < got && n < max; i++, n++)
                memcpy(&out[n * width], &buf[i * width], sizeof(double) * width);
            if (rc != TVSIM_OK || tvsim_session_time(s) >= t - 1e-12) break;
        }
    }
    if (cap < 4) CHECK(full_stops > 0, "a ring of %zu samples never filled up", cap);
    free(buf);
    return n;
}

int main(void)
{
    tvsim_scenario *sc = make_scenario();
    tvsim_session *ref = make_session(sc);
    tvsim_session *small = make_session(sc);
    size_t width = tvsim_session_channel_count(ref);
    CHECK(tvsim_session_sample_capacity(ref) == TVSIM_SAMPLE_BUFFER, "default capacity %zu",
          tvsim_session_sample_capacity(ref));

    /* Bad values: named by their code, the session unchanged. */
    CHECK(tvsim_session_set_sample_capacity(small, 0) == TVSIM_EINVAL, "capacity 0 accepted");
    CHECK(tvsim_session_set_sample_capacity(small, TVSIM_SAMPLE_BUFFER + 1) == TVSIM_EINVAL,
          "capacity above TVSIM_SAMPLE_BUFFER accepted");
    CHECK(tvsim_session_set_sample_capacity(NULL, 8) == TVSIM_EINVAL, "NULL session accepted");
    CHECK(tvsim_session_sample_capacity(small) == TVSIM_SAMPLE_BUFFER, "capacity changed");

    /* Pending samples are kept, and a capacity below them is refused. */
    CHECK(tvsim_session_advance(small, 0.05) == TVSIM_OK, "advance");
    size_t pending = tvsim_session_pending(small);
    CHECK(pending == 6, "6 samples by t = 0.05 s at 100 Hz, got %zu", pending);
    CHECK(tvsim_session_set_sample_capacity(small, pending - 1) == TVSIM_ESTATE,
          "a capacity below the pending samples accepted");
    CHECK(tvsim_session_set_sample_capacity(small, pending) == TVSIM_OK, "capacity = pending");
    CHECK(tvsim_session_pending(small) == pending, "pending samples lost");
    CHECK(tvsim_session_advance(small, 0.1) == TVSIM_OK, "advance on a full ring");
    CHECK(tvsim_session_time(small) < 0.1, "advance went on with a full ring (t = %g)",
          tvsim_session_time(small));

    /* Three samples: advance stops early and the server-style loop reads and calls again. */
    enum { MAX = 400 };
    double *a = malloc(sizeof(double) * width * MAX), *b = malloc(sizeof(double) * width * MAX);
    double *head = malloc(sizeof(double) * width * pending);
    CHECK(tvsim_session_read(small, head, pending) == pending, "read the pending samples");
    CHECK(tvsim_session_set_sample_capacity(small, 3) == TVSIM_OK, "capacity 3");
    CHECK(tvsim_session_sample_capacity(small) == 3, "capacity reads back");
    CHECK(tvsim_session_reset(small) == TVSIM_OK, "reset");
    size_t na = run_ticks(ref, 2.0, 0.1, a, MAX);
    size_t nb = run_ticks(small, 2.0, 0.1, b, MAX);
    CHECK(na == 201 && nb == na, "samples: %zu with 4096, %zu with 3 (want 201)", na, nb);
    size_t differ = 0;
    for (size_t i = 0; i < na * width && i < nb * width; i++)
        if (a[i] != b[i]) differ++;
    CHECK(differ == 0, "%zu values differ between the capacities", differ);
    free(a);
    free(b);
    free(head);
    tvsim_session_free(ref);
    tvsim_session_free(small);
    tvsim_scenario_free(sc);
    return tu_finish();
}
