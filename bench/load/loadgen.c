/* Load generator for `tvsim serve`: opens C connections, creates N real-time
 * sessions spread over them (each subscribed at R frames/s), and measures frame
 * lateness: for every frame, (arrival wall time - simulated time of its last
 * sample) minus the smallest such offset seen for that session, i.e. how much later
 * than its best-case (on-time) frame it arrived. No clock is shared with the server,
 * so a constant offset (the session's start-up) is not counted; pacing errors are.
 * Measurement starts once every session exists, after a warm-up. Prints figures;
 * asserts nothing.
 *
 * usage: loadgen --port P [--host H] [--sessions N] [--conns C] [--rate HZ]
 *                [--seconds S] [--warmup S] [--server-pid PID] [--encoding json|f32|f64]
 * --encoding: the frames' form (subscribe "encoding", docs/protocol.md); binary
 * frames are decoded from their header (frame_binary).
 * Output: one line "key=value ..." (parsed by run.py). */
#define _XOPEN_SOURCE 700
#include <libwebsockets.h>
#include <math.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#define LG_BUCKET_US 100   /* lateness histogram resolution */
#define LG_BUCKETS   20000 /* up to 2 s */

typedef struct lg_session {
    char id[48];
    double min_offset; /* s: arrival - t, smallest seen */
    long frames;
    int have;
} lg_session;

typedef struct lg_conn {
    struct lws *wsi;
    int index;
    int to_create, created, sent;
    lg_session *sessions;
    int nsessions;
    char *rx;
    size_t rx_len, rx_cap;
    int failed;
} lg_conn;

typedef struct lg {
    const char *host;
    int port, sessions, conns, seconds, warmup;
    double rate;
    int server_pid;
    const char *encoding; /* "json", "f32" or "f64" */
    struct lws_context *ctx;
    lg_conn *c;
    long hist[LG_BUCKETS + 1]; /* lateness histogram */
    long samples;              /* rows received while measuring */
    long frames, measured, create_errors, connect_errors, closed, binary_frames;
    double t_start, t_measure, max_late;
} lg;

static double lg_now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + ts.tv_nsec * 1e-9;
}

/* A frame whose last sample is at simulated time t arrived now with rows samples. */
static void lg_arrived(lg *g, lg_session *s, double t, long rows)
{
    double now = lg_now();
    double off = now - t;
    if (!s->have || off < s->min_offset) s->min_offset = off;
    s->have = 1;
    s->frames++;
    g->frames++;
    if (now < g->t_measure) return;
    double late = off - s->min_offset;
    long b = (long)(late * 1e6 / LG_BUCKET_US);
    b = b > LG_BUCKETS ? LG_BUCKETS : b < 0 ? 0 : b;
    g->hist[b]++;
    g->measured++;
    if (late > g->max_late) g->max_late = late;
    g->samples += rows;
}

static void lg_frame(lg *g, lg_conn *c, const char *msg)
{
    const char *sp = strstr(msg, "\"session\":\"");
    const char *samples = strstr(msg, "\"samples\":[");
    if (!sp || !samples) return;
    sp += 11;
    lg_session *s = NULL;
    for (int i = 0; i < c->nsessions; i++)
        if (!strncmp(c->sessions[i].id, sp, strlen(c->sessions[i].id))) s = &c->sessions[i];
    if (!s) return;
    /* The last row starts after the last "[" in the samples array. */
    const char *last = strrchr(samples, '[');
    if (!last) return;
    double t = strtod(last + 1, NULL);
    /* Samples in this frame: rows are "[...]" groups after "samples":[ */
    long rows = 0;
    for (const char *q = samples + 11; (q = strchr(q, '[')) != NULL; q++)
        rows++;
    lg_arrived(g, s, t, rows);
}

static uint64_t lg_le(const unsigned char *p, int bytes)
{
    uint64_t v = 0;
    for (int i = bytes - 1; i >= 0; i--)
        v = v << 8 | p[i];
    return v;
}

/* A binary frame (docs/protocol.md, frame_binary): the session id and row count
 * from the header, t from the last row's first value (channel "t"). */
static void lg_frame_binary(lg *g, lg_conn *c, const unsigned char *m, size_t len)
{
    if (len < 59 || memcmp(m, "TVSF", 4) || m[4] != 1) return;
    size_t vsize = m[5], head = (size_t)lg_le(m + 6, 2), n = (size_t)lg_le(m + 52, 4);
    size_t nch = (size_t)lg_le(m + 56, 2), idlen = m[58];
    if ((vsize != 4 && vsize != 8) || !n || !nch || len < head + n * nch * vsize ||
        59 + idlen > head)
        return;
    lg_session *s = NULL;
    for (int i = 0; i < c->nsessions; i++)
        if (strlen(c->sessions[i].id) == idlen && !memcmp(c->sessions[i].id, m + 59, idlen))
            s = &c->sessions[i];
    if (!s) return;
    const unsigned char *v = m + head + (n - 1) * nch * vsize;
    double t;
    if (vsize == 8) {
        uint64_t bits = lg_le(v, 8);
        memcpy(&t, &bits, 8);
    } else {
        uint32_t bits = (uint32_t)lg_le(v, 4);
        float f;
        memcpy(&f, &bits, 4);
        t = f;
    }
    g->binary_frames++;
    lg_arrived(g, s, t, (long)n);
}

static void lg_message(lg *g, lg_conn *c, const char *msg)
{
    if (!strncmp(msg, "{\"type\":\"frame\"", 15)) {
        lg_frame(g, c, msg);
        return;
    }
    if (!strncmp(msg, "{\"type\":\"created\"", 17)) {
        const char *sp = strstr(msg, "\"session\":\"");
        if (sp && c->nsessions < c->to_create) {
            sp += 11;
            const char *e = strchr(sp, '"');
            lg_session *s = &c->sessions[c->nsessions++];
            snprintf(s->id, sizeof s->id, "%.*s", (int)(e - sp), sp);
        }
        c->created++;
        return;
    }
    if (!strncmp(msg, "{\"type\":\"error\"", 15)) {
        if (g->create_errors++ < 5) fprintf(stderr, "loadgen: %s\n", msg);
    }
}

static int lg_callback(struct lws *wsi, enum lws_callback_reasons reason, void *user, void *in,
                       size_t len)
{
    lg *g = lws_context_user(lws_get_context(wsi));
    lg_conn *c = user ? *(lg_conn **)user : NULL;
    switch (reason) {
    case LWS_CALLBACK_CLIENT_CONNECTION_ERROR:
        g->connect_errors++;
        fprintf(stderr, "loadgen: connect error: %s\n", in ? (char *)in : "?");
        return 0;
    case LWS_CALLBACK_CLIENT_ESTABLISHED:
        lws_callback_on_writable(wsi);
        return 0;
    case LWS_CALLBACK_CLIENT_WRITEABLE: {
        if (!c || c->sent >= c->to_create) return 0;
        unsigned char buf[LWS_PRE + 512];
        int json = !strcmp(g->encoding, "json"); /* the default: servers before issue 15 too */
        int n =
            snprintf((char *)buf + LWS_PRE, 512,
                     "{\"type\":\"create\",\"id\":%d,\"scenario\":{\"mode\":\"vehicle\","
                     "\"vehicle\":\"toyota_new_ev\",\"duration\":3600,\"driver\":{"
                     "\"initial_speed\":16.7,\"steer\":[[0,0],[1,0],[1.1,0.02]]}},"
                     "\"subscribe\":{\"channels\":[\"t\",\"yaw_rate\",\"vx\"],\"rate\":%g%s%s%s}}",
                     c->sent + 1, g->rate, json ? "" : ",\"encoding\":\"", json ? "" : g->encoding,
                     json ? "" : "\"");
        if (lws_write(wsi, buf + LWS_PRE, (size_t)n, LWS_WRITE_TEXT) < n) return -1;
        c->sent++;
        if (c->sent < c->to_create) lws_callback_on_writable(wsi);
        return 0;
    }
    case LWS_CALLBACK_CLIENT_RECEIVE:
        if (!c) return 0;
        if (c->rx_len + len + 1 > c->rx_cap) {
            size_t cap = (c->rx_len + len + 1) * 2;
            char *r = realloc(c->rx, cap);
            if (!r) return -1;
            c->rx = r;
            c->rx_cap = cap;
        }
        memcpy(c->rx + c->rx_len, in, len);
        c->rx_len += len;
        if (lws_is_final_fragment(wsi) && !lws_remaining_packet_payload(wsi)) {
            c->rx[c->rx_len] = '\0';
            if (lws_frame_is_binary(wsi))
                lg_frame_binary(g, c, (const unsigned char *)c->rx, c->rx_len);
            else
                lg_message(g, c, c->rx);
            c->rx_len = 0;
        }
        return 0;
    case LWS_CALLBACK_CLIENT_CLOSED:
        g->closed++;
        return 0;
    default:
        return 0;
    }
}

static long lg_proc_cpu_ticks(int pid)
{
    char path[64], buf[2048];
    snprintf(path, sizeof path, "/proc/%d/stat", pid);
    FILE *f = fopen(path, "r");
    if (!f) return -1;
    size_t n = fread(buf, 1, sizeof buf - 1, f);
    fclose(f);
    buf[n] = '\0';
    const char *p = strrchr(buf, ')');
    if (!p) return -1;
    long utime = 0, stime = 0;
    /* Fields after the comm: state(3) ... utime(14) stime(15). */
    int field = 2;
    for (const char *q = p + 1; *q && field < 15; q++) {
        if (*q == ' ') {
            field++;
            if (field == 14) utime = strtol(q + 1, NULL, 10);
            if (field == 15) stime = strtol(q + 1, NULL, 10);
        }
    }
    return utime + stime;
}

static long lg_proc_rss_kib(int pid)
{
    char path[64], line[256];
    snprintf(path, sizeof path, "/proc/%d/status", pid);
    FILE *f = fopen(path, "r");
    if (!f) return -1;
    long rss = -1;
    while (fgets(line, sizeof line, f))
        if (!strncmp(line, "VmRSS:", 6)) rss = strtol(line + 6, NULL, 10);
    fclose(f);
    return rss;
}

static double lg_percentile(const lg *g, const long *hist, double q)
{
    long want = (long)ceil(q * (double)g->measured), seen = 0;
    for (int i = 0; i <= LG_BUCKETS; i++) {
        seen += hist[i];
        if (seen >= want && want > 0) return (i + 1) * LG_BUCKET_US * 1e-6;
    }
    return NAN;
}

int main(int argc, char **argv)
{
    lg g;
    memset(&g, 0, sizeof g);
    g.host = "127.0.0.1";
    g.port = 8080;
    g.sessions = 100;
    g.conns = 0;
    g.rate = 50;
    g.seconds = 8;
    g.warmup = 2;
    g.encoding = "json";
    for (int i = 1; i + 1 < argc; i += 2) {
        const char *k = argv[i], *v = argv[i + 1];
        if (!strcmp(k, "--host"))
            g.host = v;
        else if (!strcmp(k, "--port"))
            g.port = atoi(v);
        else if (!strcmp(k, "--sessions"))
            g.sessions = atoi(v);
        else if (!strcmp(k, "--conns"))
            g.conns = atoi(v);
        else if (!strcmp(k, "--rate"))
            g.rate = atof(v);
        else if (!strcmp(k, "--seconds"))
            g.seconds = atoi(v);
        else if (!strcmp(k, "--warmup"))
            g.warmup = atoi(v);
        else if (!strcmp(k, "--server-pid"))
            g.server_pid = atoi(v);
        else if (!strcmp(k, "--encoding") &&
                 (!strcmp(v, "json") || !strcmp(v, "f32") || !strcmp(v, "f64")))
            g.encoding = v;
        else {
            fprintf(stderr, "loadgen: unknown option %s\n", k);
            return 2;
        }
    }
    if (g.conns <= 0) g.conns = (g.sessions + 49) / 50; /* 50 sessions per connection */
    signal(SIGPIPE, SIG_IGN);
    lws_set_log_level(LLL_ERR, NULL);
    struct lws_protocols protocols[] = {
        {"tvsim.v1", lg_callback, sizeof(lg_conn *), 65536, 0, NULL, 0},
        {NULL, NULL, 0, 0, 0, NULL, 0}};
    struct lws_context_creation_info info;
    memset(&info, 0, sizeof info);
    info.port = CONTEXT_PORT_NO_LISTEN;
    info.protocols = protocols;
    info.user = &g;
    g.ctx = lws_create_context(&info);
    if (!g.ctx) return 1;
    g.c = calloc((size_t)g.conns, sizeof *g.c);
    for (int i = 0; i < g.conns; i++) {
        lg_conn *c = &g.c[i];
        c->index = i;
        c->to_create = g.sessions / g.conns + (i < g.sessions % g.conns);
        c->sessions = calloc((size_t)c->to_create + 1, sizeof *c->sessions);
        struct lws_client_connect_info ci;
        memset(&ci, 0, sizeof ci);
        ci.context = g.ctx;
        ci.address = g.host;
        ci.port = g.port;
        ci.path = "/ws";
        ci.host = g.host;
        ci.origin = g.host;
        ci.protocol = "tvsim.v1";
        ci.pwsi = &c->wsi;
        ci.userdata = NULL;
        struct lws *w = lws_client_connect_via_info(&ci);
        if (!w) {
            g.connect_errors++;
            continue;
        }
        /* lws allocated the user area; point it at our connection. */
        lg_conn **slot = lws_wsi_user(w);
        if (slot) *slot = c;
    }
    g.t_start = lg_now();
    g.t_measure = g.t_start + g.warmup;
    double t_end = g.t_measure + g.seconds;
    long cpu0 = -1;
    double wall0 = 0;
    /* Measure only once every session exists (creation takes a while at 1000s). */
    for (int all = 0; !all && lg_now() < g.t_start + 60;) {
        lws_service(g.ctx, 10);
        long n = 0;
        for (int i = 0; i < g.conns; i++)
            n += g.c[i].created;
        all = n >= g.sessions;
    }
    g.t_measure = lg_now() + g.warmup;
    t_end = g.t_measure + g.seconds;
    while (lg_now() < t_end) {
        lws_service(g.ctx, 10);
        if (cpu0 < 0 && lg_now() >= g.t_measure && g.server_pid) {
            cpu0 = lg_proc_cpu_ticks(g.server_pid);
            wall0 = lg_now();
        }
    }
    long cpu1 = g.server_pid ? lg_proc_cpu_ticks(g.server_pid) : -1;
    double wall1 = lg_now();
    long rss = g.server_pid ? lg_proc_rss_kib(g.server_pid) : -1;
    long created = 0;
    for (int i = 0; i < g.conns; i++)
        created += g.c[i].created;
    double cpu_pct =
        (cpu0 >= 0 && cpu1 >= 0 && wall1 > wall0)
            ? 100.0 * (double)(cpu1 - cpu0) / (double)sysconf(_SC_CLK_TCK) / (wall1 - wall0)
            : NAN;
    double expect = (double)created * g.rate * g.seconds;
    printf("sessions=%d created=%ld conns=%d rate=%g frames=%ld measured=%ld expected=%.0f "
           "samples_per_session_s=%.1f p50_ms=%.2f p99_ms=%.2f max_ms=%.2f "
           "server_cpu_pct=%.1f server_rss_kib=%ld create_errors=%ld connect_errors=%ld "
           "closed=%ld encoding=%s binary_frames=%ld\n",
           g.sessions, created, g.conns, g.rate, g.frames, g.measured, expect,
           created ? (double)g.samples / (double)created / g.seconds : 0.0,
           lg_percentile(&g, g.hist, 0.5) * 1e3, lg_percentile(&g, g.hist, 0.99) * 1e3,
           g.max_late * 1e3, cpu_pct, rss, g.create_errors, g.connect_errors, g.closed, g.encoding,
           g.binary_frames);
    fflush(stdout);
    lws_context_destroy(g.ctx);
    for (int i = 0; i < g.conns; i++) {
        free(g.c[i].sessions);
        free(g.c[i].rx);
    }
    free(g.c);
    return 0;
}
