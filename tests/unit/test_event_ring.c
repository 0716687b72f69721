/* The event ring starts small and grows on demand (memory per session,
 * session.c): every event up to TVSIM_EVENT_BUFFER unread is kept, in order,
 * however many arrive between reads; past that the oldest are dropped. */
#include "session.h"
#include "testutil.h"

/* Input events, one per set_input: "steer = 0.00k rad". */
static void set_many(tvsim_session *s, int from, int n)
{
    for (int k = from; k < from + n; k++)
        tvsim_session_set_input(s, "steer", 1e-4 * k);
}

static int is_event(const tvsim_event *e, int k)
{
    char want[64];
    snprintf(want, sizeof want, "steer = %g rad", 1e-4 * k);
    return e->kind == TVSIM_EVENT_INPUT && !strcmp(e->text, want);
}

int main(void)
{
    tvsim_scenario *sc = NULL;
    tvsim_session *s = NULL;
    tvsim_error err = {0};
    const char *doc = "{\"mode\":\"vehicle\",\"duration\":10}";
    if (tvsim_scenario_parse(doc, strlen(doc), &sc, &err) != TVSIM_OK ||
        tvsim_session_create(sc, &s, &err) != TVSIM_OK) {
        fprintf(stderr, "%s\n", err.message);
        return 2;
    }
    static tvsim_event ev[TVSIM_EVENT_BUFFER + 8];
    const size_t max = sizeof ev / sizeof ev[0];
    tvsim_session_read_events(s, ev, max); /* whatever set-up said */
    CHECK(s->event_cap == TVSIM__EVENTS_FIRST, "a new session's ring: %zu slots", s->event_cap);

    /* Counts around each doubling, read in two parts with the ring wrapped. */
    static const int counts[] = {1, 7, 8, 9, 17, 100, 255, 256};
    int next = 1;
    for (size_t c = 0; c < sizeof counts / sizeof counts[0]; c++) {
        int n = counts[c];
        set_many(s, next, 3);
        size_t got = tvsim_session_read_events(s, ev, 2); /* leave one: the head moves */
        set_many(s, next + 3, n - 1);
        got += tvsim_session_read_events(s, ev + 2, max - 2);
        int in_order = got == (size_t)n + 2;
        for (size_t i = 0; in_order && i < got; i++)
            in_order = is_event(&ev[i], next + (int)i);
        CHECK(in_order, "%d + 2 events, %zu read, all in order", n, got);
        next += n + 2;
    }

    CHECK(s->event_cap == TVSIM_EVENT_BUFFER, "grown to %zu slots", s->event_cap);

    /* More than TVSIM_EVENT_BUFFER unread: the newest TVSIM_EVENT_BUFFER stay. */
    set_many(s, next, (int)TVSIM_EVENT_BUFFER + 5);
    size_t got = tvsim_session_read_events(s, ev, max);
    CHECK(got == TVSIM_EVENT_BUFFER, "a full ring holds %u, read %zu", TVSIM_EVENT_BUFFER, got);
    CHECK(got && is_event(&ev[0], next + 5) && is_event(&ev[got - 1], next + 260),
          "the oldest 5 dropped: first %s, last %s", ev[0].text, got ? ev[got - 1].text : "");
    CHECK(tvsim_session_read_events(s, ev, max) == 0, "nothing left");

    /* The session runs on after it all. */
    CHECK(tvsim_session_advance(s, 1.0) == TVSIM_OK, "advance after the events");
    tvsim_session_free(s);
    tvsim_scenario_free(sc);
    return tu_finish();
}
