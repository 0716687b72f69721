/* The sessions of one scenario share one immutable copy of it (scenario.c,
 * tvsim__scenario_share; memory per live session, docs/design.md): they differ
 * only in state, the copy outlives the scenario and the session that made it,
 * and changing the scenario leaves its sessions as they were. */
#include "session.h"
#include "testutil.h"

/* A manoeuvre whose amplitude the session resolves (FMVSS 126: from the steer at
 * 0.3 g) and a time table (the drive torque). */
static const char *const file = "scenarios/fmvss126_sine_with_dwell.json";
static const double t_end = 3.0;

static tvsim_scenario *parse_file(void)
{
    char path[1024];
    snprintf(path, sizeof path, "%s/%s", TVSIM_SOURCE_DIR, file);
    size_t len = 0;
    char *text = tu_read_file(path, &len);
    tvsim_scenario *sc = NULL;
    tvsim_error err = {0};
    if (!text || tvsim_scenario_parse(text, len, &sc, &err) != TVSIM_OK) {
        fprintf(stderr, "%s: %s\n", path, err.message);
        exit(2);
    }
    free(text);
    return sc;
}

static tvsim_session *make(const tvsim_scenario *sc)
{
    tvsim_session *s = NULL;
    tvsim_error err = {0};
    if (tvsim_session_create(sc, &s, &err) != TVSIM_OK) {
        fprintf(stderr, "session: %s\n", err.message);
        exit(2);
    }
    return s;
}

/* Every sample of s up to t_end (the run takes the session; r.session = s). */
static tu_run run(tvsim_session *s)
{
    tu_run r = {0};
    r.session = s;
    tu_run_session(&r, t_end);
    return r;
}

static int same(const tu_run *a, const tu_run *b)
{
    return a->n == b->n && a->width == b->width && a->n > 0 &&
           memcmp(a->data, b->data, sizeof(double) * a->n * a->width) == 0;
}

/* The KPIs of a run, as JSON (kpi.c reads the resolved manoeuvre). */
static char *kpis(const tu_run *r)
{
    tvsim_kpi *k = tvsim_kpi_create(r->session);
    tvsim_kpi_add(k, r->data, r->n);
    char *json = tvsim_kpi_json(k, r->session);
    tvsim_kpi_free(k);
    return json;
}

int main(void)
{
    /* Alone: a scenario of its own, one session. */
    tvsim_scenario *ref_sc = parse_file();
    tu_run ref = run(make(ref_sc));
    char *ref_kpi = kpis(&ref);
    double rate = tvsim_session_sample_rate(ref.session);
    tvsim_scenario_free(ref_sc);
    CHECK(rate > 50.0 && ref.n == (size_t)(t_end * rate) + 1, "reference run: %zu samples", ref.n);

    /* Two sessions of one scenario hold the same copy, not the scenario itself. */
    tvsim_scenario *sc = parse_file();
    tvsim_session *a = make(sc), *b = make(sc);
    CHECK(a->sc == b->sc, "one shared copy for both sessions");
    CHECK(a->sc != sc, "the copy is not the caller's scenario");
    CHECK(a->sc->refs == 3, "holders: the scenario and two sessions, got %ld", a->sc->refs);
    CHECK(tvsim_session_sample_rate(a) == rate, "sample rate %g", tvsim_session_sample_rate(a));

    /* The copy outlives the scenario and the first session. */
    tvsim_scenario_free(sc);
    tvsim_session_free(a);
    CHECK(b->sc->refs == 1, "holders after both went: %ld", b->sc->refs);
    tu_run rb = run(b);
    CHECK(same(&rb, &ref), "the last session runs as one alone (%zu samples)", rb.n);
    char *kb = kpis(&rb);
    CHECK(kb && ref_kpi && !strcmp(kb, ref_kpi), "its KPIs as alone");
    free(kb);
    tu_free(&rb);

    /* Sessions of one scenario differ only in state: an input changed in one
     * leaves the other as alone; reset brings the first back. */
    sc = parse_file();
    tvsim_session *c = make(sc), *d = make(sc);
    CHECK(tvsim_session_set_input(c, "drive_torque", 150.0) == TVSIM_OK, "set drive_torque");
    tu_run rc = run(c), rd = run(d);
    CHECK(!same(&rc, &ref), "the session with its own input runs its own way");
    CHECK(same(&rd, &ref), "its sibling runs as alone");
    CHECK(tvsim_session_reset(c) == TVSIM_OK, "reset");
    tu_run rc2 = {0};
    rc2.session = c;
    tu_run_session(&rc2, t_end);
    CHECK(same(&rc2, &ref), "after reset, as alone");
    rc2.session = NULL;
    tu_free(&rc2);
    tu_free(&rc);
    tu_free(&rd);

    /* Changing the scenario leaves its sessions as they were; the next session
     * gets the new values in a copy of its own. */
    tvsim_session *e = make(sc);
    const tvsim_scenario *before = e->sc;
    CHECK(tvsim_scenario_set_sample_rate(sc, 50.0) == TVSIM_OK, "set the sample rate");
    tvsim_session *f = make(sc);
    CHECK(f->sc != before, "a new copy after the change");
    CHECK(tvsim_session_sample_rate(f) == 50.0, "new session at 50 Hz, got %g",
          tvsim_session_sample_rate(f));
    CHECK(tvsim_session_sample_rate(e) == rate, "old session still at its rate, got %g",
          tvsim_session_sample_rate(e));
    tvsim_scenario_free(sc);
    tu_run re = run(e), rf = run(f);
    CHECK(same(&re, &ref), "the old session runs as alone");
    CHECK(rf.n == (size_t)(t_end * 50) + 1, "the new one at 50 Hz: %zu samples", rf.n);
    tu_free(&re);
    tu_free(&rf);

    free(ref_kpi);
    tu_free(&ref);
    return tu_finish();
}
