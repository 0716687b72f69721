/* The accuracy guard of interpolated output (docs/scenario.md "Solver"): every
 * bundled scenario over its full duration, and cases with events between
 * samples and breakpoints inside steps, run with solver.output "exact" and
 * "interpolated". Yaw rate, sideslip and wheel speeds agree within 1e-6 of
 * their range, every other channel within 1e-5; flags identical; events the
 * same kind at the same time (so on the same sample). Live use: inputs set
 * between advances to arbitrary times give the same samples and the same state
 * at each advance's end. */

#include <cvode/cvode.h>

#include "internal.h"
#include "session.h"
#include "testutil.h"

#define MAX_EVENTS 4096

typedef struct run {
    double *data;
    size_t n, width;
    tvsim_event ev[MAX_EVENTS];
    size_t n_ev;
    int status;
    tvsim_solver_stats stats;
} run;

static void drain(tvsim_session *s, run *r, double *chunk)
{
    size_t got = tvsim_session_read(s, chunk, TVSIM_SAMPLE_BUFFER);
    if (got) {
        r->data = realloc(r->data, sizeof(double) * r->width * (r->n + got));
        memcpy(&r->data[r->n * r->width], chunk, sizeof(double) * r->width * got);
        r->n += got;
    }
    if (r->n_ev < MAX_EVENTS)
        r->n_ev += tvsim_session_read_events(s, &r->ev[r->n_ev], MAX_EVENTS - r->n_ev);
}

/* The interpolation's instruction set for run_scenario (< 0: the CPU's widest). */
static int g_isa = -1;

/* Run sc with the given output path to t_end; the session is freed unless kept. */
static tvsim_session *run_scenario(tvsim_scenario *sc, int exact, run *r, tvsim_session **keep)
{
    tvsim_error err = {0};
    tvsim_session *s = NULL;
    memset(r, 0, sizeof *r);
    sc->solver.exact_output = exact;
    tvsim__scenario_changed(sc); /* sessions share a copy of the scenario */
    if (tvsim_session_create(sc, &s, &err) != TVSIM_OK) {
        fprintf(stderr, "session: %s\n", err.message);
        exit(2);
    }
    if (g_isa >= 0 && tvsim__session_set_output_isa(s, g_isa) != 0) {
        fprintf(stderr, "isa %d not supported\n", g_isa);
        exit(2);
    }
    r->width = tvsim_session_channel_count(s);
    double *chunk = malloc(sizeof(double) * r->width * TVSIM_SAMPLE_BUFFER);
    double t_end = tvsim_scenario_duration(sc);
    for (;;) {
        r->status = tvsim_session_advance(s, t_end);
        drain(s, r, chunk);
        if (r->status != TVSIM_OK || (tvsim_session_time(s) >= t_end && !tvsim_session_pending(s)))
            break;
    }
    free(chunk);
    tvsim_session_stats(s, &r->stats);
    if (keep) return *keep = s;
    tvsim_session_free(s);
    return NULL;
}

/* The guard's bound for channel name, relative to its range. */
static double bound_of(const char *name)
{
    if (!strcmp(name, "yaw_rate") || !strcmp(name, "beta") || !strncmp(name, "omega_", 6))
        return 1e-6;
    return 1e-5;
}

static int is_flag(const char *name)
{
    return !strcmp(name, "tvd_saturated");
}

/* Compare the two runs; returns the worst error / bound over the channels.
 * When the two paths took different CVODE steps (a root or stop found a
 * little differently) the difference is the solver's, not the interpolation's:
 * the bounds are then 1000x wider, the solver's own level (rtol 1e-5 x 100). */
static double compare(const char *what, tvsim_session *s, const run *ex, const run *ip)
{
    double widen = ex->stats.steps == ip->stats.steps ? 1.0 : 1000.0;
    if (widen > 1.0)
        printf("%s: steps differ (%ld exact, %ld interpolated): solver-level bounds\n", what,
               ex->stats.steps, ip->stats.steps);
    CHECK(ex->status == TVSIM_OK && ip->status == TVSIM_OK, "%s: both runs finish (%d, %d)", what,
          ex->status, ip->status);
    CHECK(ex->n == ip->n && ex->width == ip->width, "%s: samples %zu vs %zu", what, ex->n, ip->n);
    if (ex->n != ip->n || ex->width != ip->width) return INFINITY;
    double worst = 0.0;
    const char *worst_name = "";
    size_t w = ex->width;
    for (size_t c = 0; c < w; c++) {
        const char *name = tvsim_session_channel_name(s, c);
        double lo = INFINITY, hi = -INFINITY, err = 0.0, scale = 0.0;
        size_t at = 0;
        for (size_t i = 0; i < ex->n; i++) {
            double a = ex->data[i * w + c], b = ip->data[i * w + c];
            lo = fmin(lo, a);
            hi = fmax(hi, a);
            scale = fmax(scale, fabs(a));
            if (fabs(a - b) > err || isnan(b)) {
                err = isnan(b) ? INFINITY : fabs(a - b);
                at = i;
            }
        }
        if (is_flag(name)) {
            CHECK(err == 0.0, "%s: flag %s differs at t = %.9g", what, name, ex->data[at * w]);
            continue;
        }
        /* A constant channel must stay constant (to round-off); a channel that is
         * zero in exact arithmetic is noise below 1e-10 in SI units. */
        double bound = widen * bound_of(name) * (hi - lo) + 1e-13 * scale + 1e-10;
        CHECK(err <= bound, "%s: %s error %.3g > %.3g (range %.6g) at t = %.9g", what, name, err,
              bound, hi - lo, ex->data[at * w]);
        double ratio = bound > 0 ? err / bound : err > 0 ? INFINITY : 0;
        if (ratio > worst) {
            worst = ratio;
            worst_name = name;
        }
    }
    CHECK(ex->n_ev == ip->n_ev, "%s: events %zu vs %zu", what, ex->n_ev, ip->n_ev);
    for (size_t i = 0; i < ex->n_ev && i < ip->n_ev; i++) {
        const tvsim_event *a = &ex->ev[i], *b = &ip->ev[i];
        CHECK(a->kind == b->kind && fabs(a->t - b->t) <= 1e-9 * (1 + fabs(a->t)),
              "%s: event %zu: %d at %.12g (%s) vs %d at %.12g (%s)", what, i, a->kind, a->t,
              a->text, b->kind, b->t, b->text);
    }
    printf("%-44s %6zu samples %3zu events, worst %.3f of the bound (%s); model evals for "
           "output %ld vs %ld (%ld nodes shared), exact steps %ld of %ld\n",
           what, ex->n, ex->n_ev, worst, worst_name, ex->stats.output_evals, ip->stats.output_evals,
           ip->stats.shared_nodes, ip->stats.exact_steps, ip->stats.steps);
    return worst;
}

/* min_saving: the fast path evaluates the model for output at most
 * 1/min_saving as often as the exact path (0: not checked). same_steps: the
 * two paths must take exactly the same CVODE steps (every event found at the
 * same instant); a root on round-off, such as a clutch engaged by a yaw
 * moment demand of 1e-9 N*m, parts them (physics.md §5, "dead band"). */
static void guard(const char *what, tvsim_scenario *sc, double min_saving, int same_steps)
{
    run ex, ip;
    tvsim_session *s = NULL;
    run_scenario(sc, 1, &ex, &s);
    run_scenario(sc, 0, &ip, NULL);
    compare(what, s, &ex, &ip);
    /* The fast path does not evaluate the model at every sample. */
    if (min_saving > 0)
        CHECK(ip.stats.output_evals * min_saving <= ex.stats.output_evals,
              "%s: output evaluations %ld vs %ld", what, ip.stats.output_evals,
              ex.stats.output_evals);
    /* Same steps: CVODE takes one step at a time but the same ones. */
    CHECK(labs(ip.stats.steps - ex.stats.steps) <= 2 + ex.stats.steps / 100, "%s: steps %ld vs %ld",
          what, ip.stats.steps, ex.stats.steps);
    if (same_steps)
        CHECK(ip.stats.steps == ex.stats.steps, "%s: the same steps (%ld interpolated, %ld exact)",
              what, ip.stats.steps, ex.stats.steps);
    tvsim_session_free(s);
    free(ex.data);
    free(ip.data);
}

/* A bundled scenario at its own output rate (rate 0) or at another one. */
static void guard_file(const char *path, const char *name, double rate)
{
    tvsim_scenario *sc = tu_load_file(path, path, rate);
    if (!sc) return;
    guard(name, sc, 0, 1);
    tvsim_scenario_free(sc);
}

static void guard_json(const char *what, const char *json, double rate, double min_saving)
{
    tvsim_scenario *sc = NULL;
    tvsim_error err = {0};
    if (tvsim_scenario_parse(json, strlen(json), &sc, &err) != TVSIM_OK) {
        CHECK(0, "%s: %s", what, err.message);
        return;
    }
    if (rate > 0) tvsim_scenario_set_sample_rate(sc, rate);
    guard(what, sc, min_saving, 0);
    tvsim_scenario_free(sc);
}

static void guard_bundled(const char *path, const char *name, void *ctx)
{
    (void)ctx;
    guard_file(path, name, 0);
}

static void bundled(void)
{
    int count = tu_each_bundled(guard_bundled, NULL);
    CHECK(count >= 20, "bundled scenarios found (%d)", count);
}

/* The AYC car's clutch engages just after the steer starts, at a root of its
 * capacity beyond the allocator's dead band: found at the same instant by both
 * paths at any output rate, so they take the same steps. Without the dead band
 * round-off engaged it at 0.65 s on the straight, where the two paths' roots
 * differed by 1e-14 s and their steps (and fx_fl, by 1.4 % of its range) parted. */
static void ayc_rates(void)
{
    static const double rates[] = {20, 100, 333, 1000};
    char path[1200], what[80];
    snprintf(path, sizeof path, "%s/scenarios/ankinovich_awd_ayc.json", TVSIM_SOURCE_DIR);
    for (size_t i = 0; i < sizeof rates / sizeof rates[0]; i++) {
        snprintf(what, sizeof what, "ankinovich_awd_ayc at %g Hz", rates[i]);
        guard_file(path, what, rates[i]);
    }
}

/* Breakpoints between samples (inside steps), stick/slip roots between
 * samples, and a saturating controller, at several rates. */
static void between_samples(void)
{
    static const char ntu_brake[] =
        "{\"vehicle\":\"toyota_new_ev\",\"duration\":6,\"driveline\":{\"mechanism\":\"ntu\","
        "\"params\":{\"brake_model\":\"friction\",\"case_inertia\":0.1}},"
        "\"driver\":{\"initial_speed\":16.7,\"steer\":[[0,0],[1.0037,0],[1.1037,0.03]],"
        "\"drive_torque\":8},\"actuators\":{\"tv_brake\":[[0,0],[2.00311,0],[2.1071,20],"
        "[3.5013,20],[3.6097,0]]}}";
    guard_json("ntu brake, stops off the samples, 100 Hz", ntu_brake, 100, 0);
    guard_json("ntu brake, stops off the samples, 1 kHz", ntu_brake, 1000, 3);
    guard_json("ntu brake, stops off the samples, 7 Hz", ntu_brake, 7, 0);
    guard_json("in-wheel step steer, 1 kHz",
               "{\"vehicle\":\"generic_sedan\",\"duration\":10,\"driveline\":{\"mechanism\":"
               "\"in_wheel\"},\"driver\":{\"initial_speed\":22.2,\"steer\":[[0,0],[1,0],[1.1,"
               "0.03]],\"drive_torque\":200}}",
               1000, 5);
    guard_json("rig, clutch locks and slips, 333 Hz",
               "{\"mode\":\"rig\",\"duration\":1.5,\"driveline\":{\"mechanism\":\"ntu\","
               "\"params\":{\"brake_model\":\"friction\"}},\"rig\":{\"input_torque\":300,"
               "\"load_left\":10,\"load_right\":10,\"initial_case_speed\":20},"
               "\"actuators\":{\"tv_brake\":[[0,0],[0.2013,0],[0.3021,40],[0.9,40],[1.0,0]]}}",
               333, 0);
}

/* Steps that neither start nor end at a stop share their end node with the
 * next step (Chebyshev-Lobatto nodes): with BDF and with Adams, long chains of
 * such steps (a steady corner) with steer and brake ramps (breakpoints) inside
 * them, at rates where steps hold few and many samples. */
static void shared_nodes(void)
{
    static const char *const json[] = {
        "{\"vehicle\":\"generic_sedan\",\"duration\":12,\"driveline\":{\"mechanism\":"
        "\"in_wheel\"},\"solver\":{\"method\":\"%s\"},\"driver\":{\"initial_speed\":22.2,"
        "\"steer\":[[0,0],[1.00371,0],[1.10713,0.03],[6.5017,0.03],[6.9031,-0.01]],"
        "\"drive_torque\":200}}",
        "{\"vehicle\":\"toyota_new_ev\",\"duration\":8,\"driveline\":{\"mechanism\":\"ntu\","
        "\"params\":{\"brake_model\":\"friction\",\"case_inertia\":0.1}},\"solver\":{\"method\":"
        "\"%s\"},\"driver\":{\"initial_speed\":16.7,\"steer\":[[0,0],[1.0037,0],[1.1037,0.03]],"
        "\"drive_torque\":8},\"actuators\":{\"tv_brake\":[[0,0],[4.00311,0],[4.1071,20]]}}",
    };
    static const char *const method[] = {"bdf", "adams"};
    static const double rate[] = {1000, 100, 37};
    for (size_t j = 0; j < sizeof json / sizeof json[0]; j++)
        for (size_t k = 0; k < 2; k++)
            for (size_t r = 0; r < sizeof rate / sizeof rate[0]; r++) {
                char text[1024], what[96];
                snprintf(text, sizeof text, json[j], method[k]);
                snprintf(what, sizeof what, "shared nodes: %s, %s, %g Hz",
                         j ? "ntu brake" : "in-wheel steer", method[k], rate[r]);
                tvsim_scenario *sc = NULL;
                tvsim_error err = {0};
                if (tvsim_scenario_parse(text, strlen(text), &sc, &err) != TVSIM_OK) {
                    CHECK(0, "%s: %s", what, err.message);
                    continue;
                }
                tvsim_scenario_set_sample_rate(sc, rate[r]);
                run ex, ip;
                tvsim_session *s = NULL;
                run_scenario(sc, 1, &ex, &s);
                run_scenario(sc, 0, &ip, NULL);
                compare(what, s, &ex, &ip);
                if (rate[r] >= 1000) CHECK(ip.stats.shared_nodes > 0, "%s: no node shared", what);
                CHECK(ip.stats.shared_nodes <= ip.stats.steps, "%s: %ld nodes shared in %ld steps",
                      what, ip.stats.shared_nodes, ip.stats.steps);
                tvsim_session_free(s);
                free(ex.data);
                free(ip.data);
                tvsim_scenario_free(sc);
            }
}

/* Live: advance to odd times (20 ms ticks with a jitter, or 1 ms as an FMU
 * importer does), set inputs between advances, and compare the samples and
 * the state at every advance's end. */
static void live_inputs(const char *what, double tick, double jitter, double t_stop)
{
    static const char json[] =
        "{\"vehicle\":\"generic_sedan\",\"duration\":30,\"driveline\":{\"mechanism\":"
        "\"in_wheel\"},\"driver\":{\"initial_speed\":20,\"drive_torque\":100}}";
    tvsim_scenario *sc = NULL;
    tvsim_error err = {0};
    if (tvsim_scenario_parse(json, strlen(json), &sc, &err) != TVSIM_OK) {
        CHECK(0, "live scenario: %s", err.message);
        return;
    }
    tvsim_session *s[2];
    run r[2];
    for (int k = 0; k < 2; k++) {
        sc->solver.exact_output = k == 0;
        tvsim__scenario_changed(sc);
        memset(&r[k], 0, sizeof r[k]);
        CHECK(tvsim_session_create(sc, &s[k], &err) == TVSIM_OK, "live session %d", k);
        r[k].width = tvsim_session_channel_count(s[k]);
    }
    size_t w = r[0].width;
    double *chunk = malloc(sizeof(double) * w * TVSIM_SAMPLE_BUFFER);
    double *now[2] = {malloc(sizeof(double) * w), malloc(sizeof(double) * w)};
    double *worst_now = calloc(w, sizeof(double));
    int ticks = 0;
    for (double t = 0.0; t < t_stop;) {
        t += tick + jitter * ((ticks * 7) % 5);
        ticks++;
        for (int k = 0; k < 2; k++) {
            CHECK(tvsim_session_advance(s[k], t) == TVSIM_OK, "live advance %d to %g", k, t);
            drain(s[k], &r[k], chunk);
            CHECK(tvsim_session_outputs(s[k], now[k]) == TVSIM_OK, "outputs");
        }
        for (size_t c = 0; c < w; c++)
            worst_now[c] = fmax(worst_now[c], fabs(now[0][c] - now[1][c]));
        if (ticks % 37 == 5) /* an input change every 37 ticks */
            for (int k = 0; k < 2; k++) {
                CHECK(tvsim_session_set_input(s[k], "steer", 0.01 * ((ticks / 37) % 3)) == TVSIM_OK,
                      "set steer");
                CHECK(tvsim_session_set_input(s[k], "throttle", 0.1 * ((ticks / 37) % 4)) ==
                          TVSIM_OK,
                      "set throttle");
            }
    }
    for (int k = 0; k < 2; k++) {
        r[k].status = TVSIM_OK;
        tvsim_session_stats(s[k], &r[k].stats);
    }
    compare(what, s[0], &r[0], &r[1]);
    /* The state at each advance's end, by the samples' bounds. */
    for (size_t c = 1; c < w; c++) {
        double lo = INFINITY, hi = -INFINITY;
        for (size_t i = 0; i < r[0].n; i++) {
            lo = fmin(lo, r[0].data[i * w + c]);
            hi = fmax(hi, r[0].data[i * w + c]);
        }
        const char *name = tvsim_session_channel_name(s[0], c);
        double bound = bound_of(name) * (hi - lo) + 1e-10;
        CHECK(worst_now[c] <= bound, "%s: %s at an advance's end differs by %.3g > %.3g", what,
              name, worst_now[c], bound);
    }
    for (int k = 0; k < 2; k++) {
        tvsim_session_free(s[k]);
        free(r[k].data);
        free(now[k]);
    }
    free(worst_now);
    free(chunk);
    tvsim_scenario_free(sc);
}

/* The interpolation's clones (baseline x86-64, AVX2, AVX-512) give the same
 * samples, events and statistics bit for bit: no FMA, the same operations in
 * the same order (docs/scenario.md "Output inside each step"). Every bundled
 * scenario at its own rate and at 1 kHz. */
static void isa_identical(const char *path, const char *name, double rate)
{
    tvsim_scenario *sc = tu_load_file(path, path, rate);
    if (!sc) return;
    run base;
    g_isa = TVSIM__ISA_BASELINE;
    run_scenario(sc, 0, &base, NULL);
    for (int isa = TVSIM__ISA_BASELINE + 1; isa < TVSIM__ISA_COUNT; isa++) {
        if (!tvsim__output_isa_supported(isa)) continue;
        run wide;
        g_isa = isa;
        run_scenario(sc, 0, &wide, NULL);
        int same = base.n == wide.n && base.width == wide.width &&
                   memcmp(base.data, wide.data, sizeof(double) * base.n * base.width) == 0;
        CHECK(same, "%s at %g Hz: isa %d's samples differ from the baseline's", name, rate, isa);
        int same_ev = base.n_ev == wide.n_ev;
        for (size_t i = 0; same_ev && i < base.n_ev; i++)
            same_ev = base.ev[i].kind == wide.ev[i].kind && base.ev[i].t == wide.ev[i].t &&
                      strcmp(base.ev[i].text, wide.ev[i].text) == 0;
        CHECK(same_ev, "%s: isa %d's events differ", name, isa);
        CHECK(base.stats.output_evals == wide.stats.output_evals &&
                  base.stats.steps == wide.stats.steps,
              "%s: isa %d's statistics differ", name, isa);
        free(wide.data);
    }
    g_isa = -1;
    free(base.data);
    tvsim_scenario_free(sc);
}

static void isa_both_rates(const char *path, const char *name, void *ctx)
{
    (void)ctx;
    isa_identical(path, name, 0);
    isa_identical(path, name, 1000);
}

static void isa_bundled(void)
{
    CHECK(tvsim__output_isa_supported(TVSIM__ISA_BASELINE), "the baseline is always there");
    int wide = 0;
    for (int isa = TVSIM__ISA_BASELINE + 1; isa < TVSIM__ISA_COUNT; isa++)
        wide += tvsim__output_isa_supported(isa);
    printf("isa: %d wider instruction sets than the baseline on this CPU\n", wide);
    CHECK(tu_each_bundled(isa_both_rates, NULL) >= 20, "bundled scenarios found");
}

/* Reads of any size: a step's samples are made in runs, cut at the ring's
 * end, at t_end and at the check sample, so a ring of 7 samples advanced to
 * sample times mid-step (3, 3 and 17 samples on) and read 3 at a time must
 * give the samples, events and statistics of one advance into the full ring,
 * bit for bit. Every bundled scenario at 1 kHz (steps of many samples), its
 * first 8 s. An advance to a time between samples may change CVODE's steps
 * (its first step after a restart is sized from min(t_end, the next sample)):
 * test_advance_read and "live" here cover those. */
static void read_sizes(const char *path, const char *name, void *ctx)
{
    (void)ctx;
    const double rate = 1000;
    tvsim_scenario *sc = tu_load_file(path, path, rate);
    if (!sc) return;
    if (sc->duration > 8.0) sc->duration = 8.0; /* the long steady runs: their first 8 s */
    run big, small;
    run_scenario(sc, 0, &big, NULL);
    memset(&small, 0, sizeof small);
    tvsim_session *s = NULL;
    tvsim_error err = {0};
    CHECK(tvsim_session_create(sc, &s, &err) == TVSIM_OK, "%s: session: %s", name, err.message);
    if (!s) {
        free(big.data);
        tvsim_scenario_free(sc);
        return;
    }
    CHECK(tvsim_session_set_sample_capacity(s, 7) == TVSIM_OK, "%s: capacity 7", name);
    small.width = tvsim_session_channel_count(s);
    double *chunk = malloc(sizeof(double) * small.width * 3);
    const long k_end = lround(tvsim_scenario_duration(sc) * rate);
    long ring_full = 0, ticks = 0;
    size_t cap = 0;
    for (long k = 3; small.status == TVSIM_OK; k += ++ticks % 3 ? 3 : 17) {
        const double to = (double)(k < k_end ? k : k_end) / rate; /* a sample's time */
        for (;;) {
            small.status = tvsim_session_advance(s, to);
            ring_full += tvsim_session_pending(s) == 7;
            size_t got;
            while ((got = tvsim_session_read(s, chunk, 3)) > 0) {
                if (small.n + got > cap) { /* doubling: a copy a read is quadratic */
                    cap = 2 * (small.n + got);
                    small.data = realloc(small.data, sizeof(double) * small.width * cap);
                }
                memcpy(&small.data[small.n * small.width], chunk,
                       sizeof(double) * small.width * got);
                small.n += got;
            }
            if (small.n_ev < MAX_EVENTS)
                small.n_ev +=
                    tvsim_session_read_events(s, &small.ev[small.n_ev], MAX_EVENTS - small.n_ev);
            if (small.status != TVSIM_OK || tvsim_session_time(s) >= to) break;
        }
        if (k >= k_end) break;
    }
    tvsim_session_stats(s, &small.stats);
    int same = big.n == small.n && big.width == small.width &&
               memcmp(big.data, small.data, sizeof(double) * big.n * big.width) == 0;
    CHECK(same, "%s: %zu samples in 3-sample reads of a 7-sample ring vs %zu in one: differ", name,
          small.n, big.n);
    int same_ev = big.n_ev == small.n_ev;
    for (size_t i = 0; same_ev && i < big.n_ev; i++)
        same_ev = big.ev[i].kind == small.ev[i].kind && big.ev[i].t == small.ev[i].t &&
                  strcmp(big.ev[i].text, small.ev[i].text) == 0;
    CHECK(same_ev, "%s: events differ (%zu vs %zu)", name, small.n_ev, big.n_ev);
    CHECK(big.stats.output_evals == small.stats.output_evals &&
              big.stats.steps == small.stats.steps,
          "%s: statistics differ (output evals %ld vs %ld)", name, small.stats.output_evals,
          big.stats.output_evals);
    CHECK(ring_full > 0, "%s: the 7-sample ring never filled up", name);
    free(chunk);
    free(big.data);
    free(small.data);
    tvsim_session_free(s);
    tvsim_scenario_free(sc);
}

static void read_sizes_bundled(void)
{
    CHECK(tu_each_bundled(read_sizes, NULL) >= 20, "bundled scenarios found");
}

/* The check point is one of the step's samples, off every node: that sample is
 * the model's own evaluation (the check's row, bit for bit), and a step is
 * interpolated as soon as that saves an evaluation (m + 1 - shared < n). Seen
 * from inside, advancing one sample at a time. */
static void check_sample(const char *what, const char *json, double rate, int want_narrow)
{
    tvsim_scenario *sc = NULL;
    tvsim_error err = {0};
    if (tvsim_scenario_parse(json, strlen(json), &sc, &err) != TVSIM_OK) {
        CHECK(0, "%s: %s", what, err.message);
        return;
    }
    tvsim_scenario_set_sample_rate(sc, rate);
    tvsim_session *s = NULL;
    if (tvsim_session_create(sc, &s, &err) != TVSIM_OK) {
        CHECK(0, "%s: %s", what, err.message);
        tvsim_scenario_free(sc);
        return;
    }
    const size_t w = tvsim_session_channel_count(s);
    double *row = malloc(sizeof(double) * w), *want = malloc(sizeof(double) * w);
    double last_t0 = -1.0;
    long want_k = -1, read_k = 0, checked = 0, interpolated = 0, narrow = 0, fifth = 0;
    tvsim_solver_stats st0, st1;
    tvsim_session_stats(s, &st0);
    const long n_samples = lround(tvsim_scenario_duration(sc) * rate);
    for (long k = 1; k <= n_samples; k++) {
        if (tvsim_session_advance(s, (double)k / rate) != TVSIM_OK) break;
        tvsim_session_stats(s, &st1);
        long shared = st1.shared_nodes - st0.shared_nodes;
        st0 = st1;
        if (s->step_open && s->step_t0 != last_t0 && s->check_sample >= 0) {
            last_t0 = s->step_t0;
            /* The step's samples: those after t0 through t1. */
            long first = (long)floor(s->step_t0 * rate) + 1, last = (long)floor(s->step_t1 * rate);
            CHECK(s->check_sample >= first && s->check_sample <= last,
                  "%s: check sample %ld in the step's samples %ld..%ld", what, s->check_sample,
                  first, last);
            double tc = (double)s->check_sample / rate;
            CHECK(tc > s->step_t0 && tc <= s->step_t1, "%s: check at %.9g in (%.9g, %.9g]", what,
                  tc, s->step_t0, s->step_t1);
            for (int j = 0; j < s->check_row; j++)
                CHECK(s->node_t[j] != tc, "%s: the check at %.9g is not node %d", what, tc, j);
            if (s->step_nodes) {
                /* q + 1 nodes, within 3 and 5: a fifth-order step takes 5. */
                int q = 0;
                CVodeGetLastOrder(s->cvode, &q);
                int m = q + 1 < 3 ? 3 : q + 1 > 5 ? 5 : q + 1;
                CHECK(s->step_nodes == m, "%s: %d nodes for order %d", what, s->step_nodes, q);
                fifth += q == 5;
                interpolated++;
                /* Exact with the old rule (n <= m + 3 - shared, the check not a sample). */
                narrow += last - first + 1 <= s->step_nodes + 3 - shared;
            }
            CHECK(s->check_sample >= read_k, "%s: the check sample %ld is not read yet (%ld)", what,
                  s->check_sample, read_k);
            want_k = s->check_sample;
            memcpy(want, &s->node_out[(size_t)s->check_row * w], sizeof(double) * w);
        }
        for (; tvsim_session_read(s, row, 1) == 1; read_k++)
            if (read_k == want_k) {
                CHECK(memcmp(row, want, sizeof(double) * w) == 0,
                      "%s: sample %ld is the check point's evaluation", what, want_k);
                checked++;
            }
    }
    printf("%s: %ld check samples seen, %ld steps interpolated (%ld of order 5), %ld of them "
           "with few samples\n",
           what, checked, interpolated, fifth, narrow);
    CHECK(checked > 10 && interpolated > 10, "%s: steps interpolated (%ld, %ld)", what, checked,
          interpolated);
    CHECK(fifth > 0, "%s: fifth-order steps interpolated (%ld)", what, fifth);
    if (want_narrow)
        CHECK(narrow > 0, "%s: a step with m + 2 or m + 3 samples is interpolated", what);
    free(row);
    free(want);
    tvsim_session_free(s);
    tvsim_scenario_free(sc);
}

int main(void)
{
    static const char steer[] =
        "{\"vehicle\":\"generic_sedan\",\"duration\":10,\"driveline\":{\"mechanism\":"
        "\"in_wheel\"},\"driver\":{\"initial_speed\":22.2,\"steer\":[[0,0],[1,0],[1.1,"
        "0.03]],\"drive_torque\":200}}";
    check_sample("check sample: in-wheel step steer, 1 kHz", steer, 1000, 1);
    check_sample("check sample: in-wheel step steer, 100 Hz", steer, 100, 0);
    isa_bundled();
    read_sizes_bundled();
    between_samples();
    shared_nodes();
    live_inputs("live: 20 ms ticks, inputs between them", 0.02, 0.0037, 6.0);
    live_inputs("live: 1 ms ticks (an FMU's steps)", 0.001, 0.0, 2.0);
    bundled();
    ayc_rates();
    return tu_finish();
}
