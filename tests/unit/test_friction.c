/* Stick/slip of clutches and brakes (physics.md §1): the torque never exceeds
 * the capacity, and a stuck element breaks away at the instant its holding
 * torque reaches the capacity, between table points too. Data-driven: each
 * file in tests/data/friction holds a scenario and its expected figures; every
 * bundled scenario is checked for the capacity invariant.
 *
 * A case file: {"description": ..., "scenario": {...}, "expect": {"element":
 * name as in its events, "break_away": s, "break_away_tol": s, "samples": [{"t",
 * "channel", "value", "tol"} or {"t", "channel", "min"}]}}; "closed_form":
 * "ntu_r3_003" instead checks the NTU rig against ntu_closed_form() below. */
#include <dirent.h>

#include <cjson/cJSON.h>

#include "session.h"
#include "testutil.h"

/* The invariant's tolerance, relative to the capacity. */
#define EXCESS_TOL 1e-6

typedef struct run {
    tu_run r;
    double slip_t[64]; /* times of "<element> slipping" events */
    char slip_name[64][TVSIM__NAME_MAX];
    int n_slip;
    double stick_t[64];
    char stick_name[64][TVSIM__NAME_MAX];
    int n_stick;
} run;

static void collect_events(run *out)
{
    tvsim_event ev[TVSIM_EVENT_BUFFER];
    size_t n = tvsim_session_read_events(out->r.session, ev, TVSIM_EVENT_BUFFER);
    for (size_t i = 0; i < n; i++) {
        char name[TVSIM__NAME_MAX] = "";
        if (ev[i].kind == TVSIM_EVENT_SLIP && out->n_slip < 64 &&
            sscanf(ev[i].text, "%31s slipping", name) == 1) {
            out->slip_t[out->n_slip] = ev[i].t;
            snprintf(out->slip_name[out->n_slip++], TVSIM__NAME_MAX, "%s", name);
        }
        if (ev[i].kind == TVSIM_EVENT_STICK && out->n_stick < 64 &&
            sscanf(ev[i].text, "%31s stuck", name) == 1) {
            out->stick_t[out->n_stick] = ev[i].t;
            snprintf(out->stick_name[out->n_stick++], TVSIM__NAME_MAX, "%s", name);
        }
    }
}

/* Run a scenario document for its duration, keeping samples and events. */
static int run_scenario(const char *json, const char *what, run *out)
{
    memset(out, 0, sizeof *out);
    tvsim_scenario *sc = NULL;
    tvsim_error err = {0};
    if (tvsim_scenario_parse(json, strlen(json), &sc, &err) != TVSIM_OK ||
        tvsim_session_create(sc, &out->r.session, &err) != TVSIM_OK) {
        CHECK(0, "%s: scenario rejected: %s", what, err.message);
        tvsim_scenario_free(sc);
        return -1;
    }
    double t_end = tvsim_scenario_duration(sc);
    tvsim_scenario_free(sc);
    tu_run *r = &out->r;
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
        collect_events(out);
        if (r->status != TVSIM_OK ||
            (tvsim_session_time(r->session) >= t_end && !tvsim_session_pending(r->session)))
            break;
    }
    free(chunk);
    CHECK(r->status == TVSIM_OK, "%s: run failed: %s", what,
          tvsim_session_error(r->session) ? tvsim_session_error(r->session) : "?");
    /* |T| <= capacity at every output sample (model.c keeps the worst). */
    CHECK(r->session->friction_excess <= EXCESS_TOL,
          "%s: a clutch or brake carried %.3g of its capacity too much", what,
          r->session->friction_excess);
    return r->status == TVSIM_OK ? 0 : -1;
}

static void free_run(run *r)
{
    tu_free(&r->r);
}

/* The first break-away of element after t0, or NAN. */
static double first_slip(const run *r, const char *element, double t0)
{
    for (int i = 0; i < r->n_slip; i++)
        if (strcmp(r->slip_name[i], element) == 0 && r->slip_t[i] > t0) return r->slip_t[i];
    return NAN;
}

static double first_stick(const run *r, const char *element, double t0)
{
    for (int i = 0; i < r->n_stick; i++)
        if (strcmp(r->stick_name[i], element) == 0 && r->stick_t[i] > t0) return r->stick_t[i];
    return NAN;
}

/* No table point or manoeuvre phase within 1e-6 s of t: a mid-segment event. */
static int mid_segment(const tvsim_session *s, double t)
{
    for (size_t i = 0; i < s->n_breakpoints; i++)
        if (fabs(s->breakpoints[i] - t) < 1e-6) return 0;
    return 1;
}

static double num(const cJSON *o, const char *key, double fallback)
{
    const cJSON *v = cJSON_GetObjectItem(o, key);
    return cJSON_IsNumber(v) ? v->valuedouble : fallback;
}

/* The NTU rig with R3 = 0.03 m and a 20 N*m friction brake from 0.1 s, in
 * closed form from the reduced model of physics.md §3.3: q = (w_case, w_pin),
 * M = diag(M11, M22) for equal wheels, generalised forces Q = (T - T1 - T2 -
 * Tb, b Tb) while the left TV gear slips forwards. Stuck (w_TL = w_c - b w_p
 * = 0), w_c = b w_p and the brake holds M22 (T - 2 T_load) / (M11 b^2 + M22).
 * T(t) = 1000 t N*m to 0.3 s, then 300 N*m; loads 10 N*m. */
typedef struct ntu_closed {
    double a, b, m11, m22, lock, breakaway, wp_break, wc_break;
} ntu_closed;

static ntu_closed ntu_closed_form(void)
{
    const double inertia = 2.0, i1 = 0.1, i2 = 0.1, i3 = 0.01, i4 = 0.01; /* Table 2 */
    const double r = 0.032, r3 = 0.025, big_r3 = 0.03, big_r4 = 0.041, tb = 20.0, load = 10.0;
    ntu_closed c;
    c.a = r3 / r;
    c.b = big_r3 / big_r4;
    c.m11 = inertia + i1 + i2 + 2 * i4;
    c.m22 = c.a * c.a * (i1 + i2) + i3 + 2 * c.b * c.b * i4;
    /* 0..0.1 s: no brake, w_p = 0, w_c = (500 t^2 - 2 T_load t) / M11. */
    double wc1 = (500 * 0.01 - 2 * load * 0.1) / c.m11;
    /* Slipping: w_p = b Tb/M22 (t - 0.1); w_TL(t) = 0 is a quadratic in t. */
    double kp = c.b * tb / c.m22;
    double qa = 500 / c.m11, qb = -(2 * load + tb) / c.m11 - c.b * kp;
    double qc = wc1 - 500 * 0.01 / c.m11 + (2 * load + tb) * 0.1 / c.m11 + c.b * kp * 0.1;
    c.lock = (-qb - sqrt(qb * qb - 4 * qa * qc)) / (2 * qa);
    double wp_lock = kp * (c.lock - 0.1);
    /* Stuck: the holding torque reaches Tb when T - 2 T_load = Tb D / M22. */
    double d = c.m11 * c.b * c.b + c.m22;
    c.breakaway = (tb * d / c.m22 + 2 * load) / 1000.0;
    c.wp_break = wp_lock + c.b *
                               (500 * (c.breakaway * c.breakaway - c.lock * c.lock) -
                                2 * load * (c.breakaway - c.lock)) /
                               d;
    c.wc_break = c.b * c.wp_break;
    return c;
}

/* Wheel speeds (left, right) after the break-away, slipping forwards again. */
static void ntu_speeds(const ntu_closed *c, double t, double *left, double *right)
{
    const double tb = 20.0, load = 10.0, t0 = c->breakaway;
    double wc;
    if (t <= 0.3)
        wc = c->wc_break + (500 * (t * t - t0 * t0) - (2 * load + tb) * (t - t0)) / c->m11;
    else
        wc = c->wc_break + (500 * (0.09 - t0 * t0) - (2 * load + tb) * (0.3 - t0)) / c->m11 +
             (300 - 2 * load - tb) * (t - 0.3) / c->m11;
    double wp = c->wp_break + c->b * tb / c->m22 * (t - t0);
    *left = wc - c->a * wp;
    *right = wc + c->a * wp;
}

static void check_ntu(const run *r, const char *element, const char *what)
{
    ntu_closed c = ntu_closed_form();
    double lock = first_stick(r, element, 0.1), brk = first_slip(r, element, 0.1);
    printf("%s: lock %.9f s (closed form %.9f), break-away %.9f s (closed form %.9f)\n", what, lock,
           c.lock, brk, c.breakaway);
    CHECK(fabs(lock - c.lock) < 1e-6, "%s: lock at %.9g s, closed form %.9g s", what, lock, c.lock);
    CHECK(fabs(brk - c.breakaway) < 1e-6, "%s: break-away at %.9g s, closed form %.9g s", what, brk,
          c.breakaway);
    for (double t = 0.25; t <= 0.5 + 1e-9; t += 0.05) {
        double wl, wr;
        ntu_speeds(&c, t, &wl, &wr);
        double sl = tu_at(&r->r, "omega_left", t), sr = tu_at(&r->r, "omega_right", t);
        printf("  t = %.2f s: omega_left %.6f (closed form %.6f), omega_right %.6f (%.6f)\n", t, sl,
               wl, sr, wr);
        CHECK(fabs(sl - wl) <= 1e-5 * (1 + fabs(wr)), "%s: omega_left(%.2f) %.9g vs %.9g", what, t,
              sl, wl);
        CHECK(fabs(sr - wr) <= 1e-5 * (1 + fabs(wr)), "%s: omega_right(%.2f) %.9g vs %.9g", what, t,
              sr, wr);
    }
}

static void check_case(const char *path)
{
    char *text = tu_read_file(path, NULL);
    CHECK(text != NULL, "cannot read %s", path);
    if (!text) return;
    cJSON *doc = cJSON_Parse(text);
    free(text);
    const cJSON *expect = cJSON_GetObjectItem(doc, "expect");
    char *scenario = cJSON_PrintUnformatted(cJSON_GetObjectItem(doc, "scenario"));
    const char *what = strrchr(path, '/') ? strrchr(path, '/') + 1 : path;
    run r;
    if (!expect || !scenario || run_scenario(scenario, what, &r) != 0) {
        CHECK(expect && scenario, "%s: needs \"expect\" and \"scenario\"", what);
        free(scenario);
        cJSON_Delete(doc);
        return;
    }
    const char *element = cJSON_GetStringValue(cJSON_GetObjectItem(expect, "element"));
    const char *closed = cJSON_GetStringValue(cJSON_GetObjectItem(expect, "closed_form"));
    if (closed && strcmp(closed, "ntu_r3_003") == 0) {
        check_ntu(&r, element, what);
    } else if (element) {
        double want = num(expect, "break_away", NAN), tol = num(expect, "break_away_tol", 1e-6);
        double got = first_slip(&r, element, 0.0);
        printf("%s: %s breaks away at %.9f s (expected %.9f s)\n", what, element, got, want);
        CHECK(fabs(got - want) <= tol, "%s: %s breaks away at %.9g s, expected %.9g s", what,
              element, got, want);
        CHECK(mid_segment(r.r.session, got), "%s: break-away at a table point (%.9g s)", what, got);
    }
    const cJSON *sample;
    cJSON_ArrayForEach(sample, cJSON_GetObjectItem(expect, "samples"))
    {
        const char *ch = cJSON_GetStringValue(cJSON_GetObjectItem(sample, "channel"));
        double t = num(sample, "t", 0.0), v = tu_at(&r.r, ch, t);
        if (cJSON_GetObjectItem(sample, "value"))
            CHECK(fabs(v - num(sample, "value", 0)) <= num(sample, "tol", 1e-6),
                  "%s: %s(%g) = %.12g, expected %.12g", what, ch, t, v, num(sample, "value", 0));
        if (cJSON_GetObjectItem(sample, "min"))
            CHECK(v >= num(sample, "min", 0), "%s: %s(%g) = %.12g, expected >= %g", what, ch, t, v,
                  num(sample, "min", 0));
    }
    free_run(&r);
    free(scenario);
    cJSON_Delete(doc);
}

/* Every JSON file under dir (sorted), relative to the source tree. */
static int list_json(const char *dir, char names[][1024], int max)
{
    char path[1024];
    snprintf(path, sizeof path, "%s/%s", TVSIM_SOURCE_DIR, dir);
    DIR *d = opendir(path);
    int n = 0;
    if (!d) return 0;
    struct dirent *e;
    while ((e = readdir(d)) && n < max) {
        size_t len = strlen(e->d_name);
        if (len > 5 && strcmp(e->d_name + len - 5, ".json") == 0)
            snprintf(names[n++], 1024, "%s/%s/%s", TVSIM_SOURCE_DIR, dir, e->d_name);
    }
    closedir(d);
    for (int i = 1; i < n; i++)
        for (int j = i; j > 0 && strcmp(names[j - 1], names[j]) > 0; j--) {
            char tmp[1024];
            memcpy(tmp, names[j], 1024);
            memcpy(names[j], names[j - 1], 1024);
            memcpy(names[j - 1], tmp, 1024);
        }
    return n;
}

int main(void)
{
    static char names[128][1024];
    int n = list_json("tests/data/friction", names, 128);
    CHECK(n >= 9, "tests/data/friction has %d cases", n);
    for (int i = 0; i < n; i++)
        check_case(names[i]);
    /* The invariant over every bundled scenario. */
    n = list_json("scenarios", names, 128);
    CHECK(n > 0, "no bundled scenarios");
    for (int i = 0; i < n; i++) {
        char *text = tu_read_file(names[i], NULL);
        run r;
        if (text && run_scenario(text, strrchr(names[i], '/') + 1, &r) == 0) free_run(&r);
        free(text);
    }
    return tu_finish();
}
