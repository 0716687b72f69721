/* `tvsim report --out DIR`: runs the seed-paper scenarios and writes one
 * self-contained HTML page (inline SVG, no network) that sets our figures
 * beside the closed forms and published results, with pass/fail
 * (docs/report.md; the figures are physics.md's). */
#include "cmd_common.h"
#include "cmd_report.h"

#include <cjson/cJSON.h>
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "tvsim/json.h"
#include "tvsim/tvsim.h"

#define MAX_CH 160

typedef struct run {
    char name[96];
    size_t width, rows, cap;
    double *d; /* rows x width */
    char *names[MAX_CH];
    cJSON *kpi;
    int ok;
    char err[2048];
} run;

static int load_run(const char *dir, const char *name, run *r, const tvsim__report_hooks *hooks)
{
    memset(r, 0, sizeof *r);
    snprintf(r->name, sizeof r->name, "%s", name);
    char path[1024];
    snprintf(path, sizeof path, "%s/%s.json", dir, name);
    tvsim_scenario *sc = NULL;
    tvsim_error err = {0};
    tvsim_session *s = NULL;
    if (tvsim_scenario_load(path, &sc, &err) != TVSIM_OK ||
        tvsim_session_create(sc, &s, &err) != TVSIM_OK) {
        snprintf(r->err, sizeof r->err, "%s: %s", path, err.message);
        tvsim_scenario_free(sc);
        return -1;
    }
    r->width = tvsim_session_channel_count(s);
    if (r->width > MAX_CH) r->width = MAX_CH;
    size_t full = tvsim_session_channel_count(s);
    for (size_t i = 0; i < r->width; i++)
        r->names[i] = strdup(tvsim_session_channel_name(s, i));
    double *buf = malloc(sizeof(double) * full * TVSIM_SAMPLE_BUFFER);
    tvsim_kpi *kpi = tvsim_kpi_create(s);
    double t_end = tvsim_scenario_duration(sc);
    int rc = buf && kpi ? 0 : -1;
    while (!rc) {
        if (hooks && hooks->cancelled && hooks->cancelled(hooks->ctx)) {
            snprintf(r->err, sizeof r->err, "%s: cancelled", name);
            rc = -1;
            break;
        }
        int a = tvsim_session_advance(s, t_end);
        size_t n = tvsim_session_read(s, buf, TVSIM_SAMPLE_BUFFER);
        tvsim_kpi_add(kpi, buf, n);
        if (r->rows + n > r->cap) {
            size_t cap = (r->rows + n) * 2;
            double *d = realloc(r->d, sizeof(double) * cap * r->width);
            if (!d) {
                rc = -1;
                break;
            }
            r->d = d;
            r->cap = cap;
        }
        for (size_t k = 0; k < n; k++)
            memcpy(&r->d[(r->rows + k) * r->width], &buf[k * full], sizeof(double) * r->width);
        r->rows += n;
        if (a != TVSIM_OK) {
            snprintf(r->err, sizeof r->err, "%s: simulation failed: %s", name,
                     tvsim_session_error(s) ? tvsim_session_error(s) : tvsim_strerror(a));
            rc = -1;
        } else if (tvsim_session_time(s) >= t_end && tvsim_session_pending(s) == 0) {
            break;
        }
    }
    if (!rc) {
        char *k = tvsim_kpi_json(kpi, s);
        r->kpi = k ? cJSON_Parse(k) : NULL;
        free(k);
    }
    tvsim_kpi_free(kpi);
    free(buf);
    tvsim_session_free(s);
    tvsim_scenario_free(sc);
    r->ok = !rc && r->rows > 0;
    if (!r->ok && !r->err[0]) snprintf(r->err, sizeof r->err, "%s: no output", name);
    return r->ok ? 0 : -1;
}

static void free_run(run *r)
{
    for (size_t i = 0; i < r->width; i++)
        free(r->names[i]);
    free(r->d);
    cJSON_Delete(r->kpi);
}

static int col(const run *r, const char *ch)
{
    for (size_t i = 0; r->ok && i < r->width; i++)
        if (strcmp(r->names[i], ch) == 0) return (int)i;
    return -1;
}

static double cell(const run *r, size_t row, int c)
{
    return r->d[row * r->width + (size_t)c];
}

/* Linear interpolation of a channel at time t (NAN when absent). */
static double at(const run *r, const char *ch, double t)
{
    int c = col(r, ch), tc = col(r, "t");
    if (c < 0 || tc < 0) return NAN;
    if (t <= cell(r, 0, tc)) return cell(r, 0, c);
    for (size_t i = 1; i < r->rows; i++) {
        double t0 = cell(r, i - 1, tc), t1 = cell(r, i, tc);
        if (t <= t1) {
            double w = t1 > t0 ? (t - t0) / (t1 - t0) : 1.0;
            return cell(r, i - 1, c) + w * (cell(r, i, c) - cell(r, i - 1, c));
        }
    }
    return cell(r, r->rows - 1, c);
}

static double t_end(const run *r)
{
    return r->ok ? cell(r, r->rows - 1, col(r, "t")) : NAN;
}

/* max |channel| over [t0, t1]. */
static double maxabs(const run *r, const char *ch, double t0, double t1)
{
    int c = col(r, ch), tc = col(r, "t");
    if (c < 0) return NAN;
    double m = 0;
    for (size_t i = 0; i < r->rows; i++) {
        double t = cell(r, i, tc);
        if (t >= t0 && t <= t1 && fabs(cell(r, i, c)) > m) m = fabs(cell(r, i, c));
    }
    return m;
}

static double max_diff(const run *r, const char *a, const char *b)
{
    int ca = col(r, a), cb = col(r, b);
    if (ca < 0 || cb < 0) return NAN;
    double m = 0;
    for (size_t i = 0; i < r->rows; i++)
        m = fmax(m, fabs(cell(r, i, ca) - cell(r, i, cb)));
    return m;
}

static double slope(const run *r, const char *ch, double t0, double t1)
{
    return (at(r, ch, t1) - at(r, ch, t0)) / (t1 - t0);
}

static double kpi_num(const run *r, const char *key)
{
    const cJSON *k = r->kpi ? cJSON_GetObjectItemCaseSensitive(r->kpi, key) : NULL;
    const cJSON *v = k ? cJSON_GetObjectItemCaseSensitive(k, "value") : NULL;
    return cJSON_IsNumber(v) ? v->valuedouble : NAN;
}

/* ---- the page ---- */

typedef struct page {
    FILE *f;
    int case_pass, n_pass, n_fail, n_cases;
    char toc[4096];
    tvsim__report_result *out; /* the cases' verdicts go here */
} page;

static void esc(FILE *f, const char *s)
{
    for (; *s; s++) {
        if (*s == '<')
            fputs("&lt;", f);
        else if (*s == '>')
            fputs("&gt;", f);
        else if (*s == '&')
            fputs("&amp;", f);
        else if (*s == '"')
            fputs("&quot;", f);
        else
            fputc(*s, f);
    }
}

static void case_begin(page *p, const char *id, const char *title, const char *section,
                       const char *text)
{
    p->case_pass = 1;
    if (p->out && p->out->n_cases < TVSIM__REPORT_MAX_CASES) {
        tvsim__report_case *c = &p->out->cases[p->out->n_cases++];
        snprintf(c->id, sizeof c->id, "%s", id);
        snprintf(c->title, sizeof c->title, "%s", title);
    }
    p->n_cases++;
    size_t n = strlen(p->toc);
    snprintf(p->toc + n, sizeof p->toc - n, "<li><a href=\"#%s\">%s</a></li>\n", id, title);
    fprintf(
        p->f,
        "<section class=\"case\" id=\"%s\">\n<h2>%s</h2>\n<p class=\"src\">physics.md %s</p>\n<p>",
        id, title, section);
    esc(p->f, text);
    fputs("</p>\n<table>\n<tr><th>quantity</th><th>scenario</th><th>ours</th><th>reference</th>"
          "<th>source of the reference</th><th>criterion</th><th>result</th></tr>\n",
          p->f);
}

/* A figure's value for the data-* attributes: the exact double, so a test
 * compares it with a direct run's KPI by equality (docs/report.md); "nan" for a
 * figure that could not be computed (its row fails). */
static void number(char out[32], double v)
{
    if (isfinite(v))
        tvsim_format_double(out, 32, v);
    else
        snprintf(out, 32, "nan");
}

/* One figure: ours beside the reference, pass or fail. `attrs` adds data-*
 * attributes that let a test find the value in a direct run. */
static void row(page *p, const char *quantity, const run *r, double ours, const char *unit,
                const char *reference, const char *source, const char *criterion, int pass,
                const char *attrs)
{
    if (!r->ok || !isfinite(ours)) pass = 0;
    p->case_pass &= pass;
    pass ? p->n_pass++ : p->n_fail++;
    char num[32];
    number(num, ours);
    fprintf(p->f, "<tr class=\"%s\" data-scenario=\"%s\" data-ours=\"%s\"%s%s><td>",
            pass ? "pass" : "fail", r->name, num, attrs ? " " : "", attrs ? attrs : "");
    esc(p->f, quantity);
    fprintf(p->f, "</td><td>%s</td><td>%.6g %s</td><td>", r->name, ours, unit);
    esc(p->f, reference);
    fputs("</td><td>", p->f);
    esc(p->f, source);
    fputs("</td><td>", p->f);
    esc(p->f, criterion);
    fprintf(p->f, "</td><td class=\"mark\">%s</td></tr>\n",
            pass ? "&#10003; pass" : "&#10007; fail");
}

static int close_rel(double a, double b, double rel)
{
    return fabs(a - b) <= rel * fabs(b);
}

typedef struct series {
    const run *r;
    const char *ch;
    const char *label;
    double scale; /* plotted value = channel * scale */
} series;

static const char *const COLORS[] = {"#1f77b4", "#d62728", "#2ca02c", "#ff7f0e",
                                     "#9467bd", "#8c564b", "#e377c2", "#17becf"};

static double nice_step(double span)
{
    double raw = span / 5, mag = pow(10, floor(log10(raw))), m = raw / mag;
    return (m < 1.5 ? 1 : m < 3 ? 2 : m < 7 ? 5 : 10) * mag;
}

/* An inline SVG line plot of channels against time. */
static void plot(page *p, const char *title, const char *ylabel, const series *s, int n)
{
    const double W = 640, H = 280, L = 64, R = 16, T = 28, B = 40;
    double x0 = INFINITY, x1 = -INFINITY, y0 = INFINITY, y1 = -INFINITY;
    for (int k = 0; k < n; k++) {
        int c = col(s[k].r, s[k].ch), tc = col(s[k].r, "t");
        if (c < 0) continue;
        for (size_t i = 0; i < s[k].r->rows; i++) {
            double t = cell(s[k].r, i, tc), y = cell(s[k].r, i, c) * s[k].scale;
            if (!isfinite(y)) continue;
            x0 = fmin(x0, t), x1 = fmax(x1, t), y0 = fmin(y0, y), y1 = fmax(y1, y);
        }
    }
    if (!(x1 > x0)) return;
    if (!(y1 - y0 > 1e-12 * fmax(1, fabs(y1)))) y0 -= 1, y1 += 1;
    double pad = 0.05 * (y1 - y0);
    y0 -= pad, y1 += pad;
    fprintf(p->f,
            "<figure><svg viewBox=\"0 0 %g %g\" width=\"%g\" "
            "height=\"%g\" role=\"img\">\n",
            W, H + 18.0 * ((n + 1) / 2), W, H + 18.0 * ((n + 1) / 2));
    fprintf(p->f, "<text x=\"%g\" y=\"18\" class=\"pt\">", L);
    esc(p->f, title);
    fputs("</text>\n", p->f);
#define PX(x) (L + ((x)-x0) / (x1 - x0) * (W - L - R))
#define PY(y) (T + (y1 - (y)) / (y1 - y0) * (H - T - B))
    fprintf(p->f, "<rect x=\"%g\" y=\"%g\" width=\"%g\" height=\"%g\" class=\"frame\"/>\n", L, T,
            W - L - R, H - T - B);
    double xs = nice_step(x1 - x0), ys = nice_step(y1 - y0);
    for (double x = ceil(x0 / xs) * xs; x <= x1 + 1e-9 * xs; x += xs)
        fprintf(p->f,
                "<line x1=\"%.1f\" y1=\"%g\" x2=\"%.1f\" y2=\"%g\" class=\"grid\"/><text "
                "x=\"%.1f\" y=\"%g\" class=\"tx\">%g</text>\n",
                PX(x), T, PX(x), H - B, PX(x), H - B + 14, fabs(x) < 1e-12 ? 0 : x);
    for (double y = ceil(y0 / ys) * ys; y <= y1; y += ys)
        fprintf(p->f,
                "<line x1=\"%g\" y1=\"%.1f\" x2=\"%g\" y2=\"%.1f\" class=\"grid\"/><text x=\"%g\" "
                "y=\"%.1f\" class=\"ty\">%g</text>\n",
                L, PY(y), W - R, PY(y), L - 4, PY(y) + 4, fabs(y) < 1e-9 * ys ? 0 : y);
    fprintf(p->f, "<text x=\"%g\" y=\"%g\" class=\"tx\">t (s)</text>\n", (L + W - R) / 2, H - 8);
    fprintf(p->f, "<text transform=\"translate(14 %g) rotate(-90)\" class=\"tx\">",
            (T + H - B) / 2);
    esc(p->f, ylabel);
    fputs("</text>\n", p->f);
    for (int k = 0; k < n; k++) {
        int c = col(s[k].r, s[k].ch), tc = col(s[k].r, "t");
        if (c < 0) continue;
        size_t step = s[k].r->rows / 600 + 1;
        fprintf(p->f, "<polyline fill=\"none\" stroke=\"%s\" stroke-width=\"1.6\"%s points=\"",
                COLORS[k % 8], k >= 8 ? " stroke-dasharray=\"4 3\"" : "");
        for (size_t i = 0; i < s[k].r->rows; i += step)
            fprintf(p->f, "%.1f,%.1f ", PX(cell(s[k].r, i, tc)),
                    PY(cell(s[k].r, i, c) * s[k].scale));
        fputs("\"/>\n", p->f);
        double lx = L + (k % 2) * (W - L - R) / 2, ly = H + 4 + 18.0 * (k / 2);
        fprintf(p->f,
                "<line x1=\"%g\" y1=\"%g\" x2=\"%g\" y2=\"%g\" stroke=\"%s\" "
                "stroke-width=\"3\"/><text x=\"%g\" y=\"%g\" class=\"lg\">",
                lx, ly, lx + 22, ly, COLORS[k % 8], lx + 28, ly + 4);
        esc(p->f, s[k].label);
        fputs("</text>\n", p->f);
    }
#undef PX
#undef PY
    fputs("</svg></figure>\n", p->f);
}

static void case_end(page *p)
{
    if (p->out && p->out->n_cases > 0) p->out->cases[p->out->n_cases - 1].pass = p->case_pass;
    fprintf(p->f, "</table>\n<p class=\"verdict %s\">%s</p>\n</section>\n",
            p->case_pass ? "pass" : "fail",
            p->case_pass ? "&#10003; PASS: every figure within its criterion"
                         : "&#10007; FAIL: see the rows marked fail");
}

enum {
    TB0,
    TB20,
    TB40,
    R3_003,
    R3_004,
    R3_005,
    FR20,
    FR40,
    CONV_EQ,
    CONV_UNEQ,
    AYC,
    OPEN,
    H135B,
    H135Y,
    H60B,
    H60Y,
    INWHEEL,
    ISO7401,
    FMVSS,
    ISO3888,
    ISO4138,
    SPLITMU,
    N_RUNS
};
static const char *const RUN_NAMES[N_RUNS] = {"chen_ntu_tb0",
                                              "chen_ntu_tb20",
                                              "chen_ntu_tb40",
                                              "chen_ntu_r3_003",
                                              "chen_ntu_r3_004",
                                              "chen_ntu_r3_005",
                                              "chen_ntu_friction_tb20",
                                              "chen_ntu_friction_tb40",
                                              "chen_conventional_equal",
                                              "chen_conventional_unequal",
                                              "ankinovich_awd_ayc",
                                              "ankinovich_awd_open",
                                              "hirano_r135_60kmh_beta0",
                                              "hirano_r135_60kmh_yaw",
                                              "hirano_r60_40kmh_beta0",
                                              "hirano_r60_40kmh_yaw",
                                              "inwheel_torque_vectoring",
                                              "iso7401_step_steer",
                                              "fmvss126_sine_with_dwell",
                                              "iso3888_2_double_lane_change",
                                              "iso4138_steady_state_circle",
                                              "split_mu_acceleration"};

static void attr_at(char *buf, size_t cap, const char *ch, double t)
{
    char num[32];
    number(num, t);
    snprintf(buf, cap, "data-channel=\"%s\" data-t=\"%s\"", ch, num);
}

static void ntu_cases(page *p, run *r)
{
    char a[160];
    const double t0 = 0.101, t1 = 0.105; /* just after Tb starts at 0.1 s */
    case_begin(p, "ntu-tb", "NTU TVD rig: wheel speeds for Tb = 0, 20, 40 N*m", "§3.5",
               "Chen et al. 2017, Table 2 rig, input 0 to 300 N*m in 0.3 s, 10 N*m loads, the "
               "paper's prescribed-torque brake on the left TV gear from 0.1 s. Fig. 11: Tb = 0 "
               "gives no speed difference; the braked wheel drops at once and a larger Tb gives "
               "a larger drop. In the linear model the pinion acceleration is proportional to Tb.");
    series s[6] = {
        {&r[TB0], "omega_left", "Tb 0: left", 1},   {&r[TB0], "omega_right", "Tb 0: right", 1},
        {&r[TB20], "omega_left", "Tb 20: left", 1}, {&r[TB20], "omega_right", "Tb 20: right", 1},
        {&r[TB40], "omega_left", "Tb 40: left", 1}, {&r[TB40], "omega_right", "Tb 40: right", 1}};
    plot(p, "Wheel speeds, NTU rig (cf. Chen et al. Fig. 11)", "omega (rad/s)", s, 6);
    double d0 = max_diff(&r[TB0], "omega_left", "omega_right");
    row(p, "max |omega_L - omega_R|, Tb = 0", &r[TB0], d0, "rad/s", "0", "Fig. 11; symmetry",
        "< 1e-6 rad/s", d0 < 1e-6, NULL);
    double a20 = slope(&r[TB20], "link.pinion.omega", t0, t1),
           a40 = slope(&r[TB40], "link.pinion.omega", t0, t1);
    row(p, "pinion acceleration Tb 40 / Tb 20", &r[TB40], a40 / a20, "", "2",
        "linear model: proportional to Tb (physics.md §3.5)", "within 0.1 %",
        close_rel(a40 / a20, 2.0, 1e-3), NULL);
    double w0 = at(&r[TB0], "omega_left", 0.5), w20 = at(&r[TB20], "omega_left", 0.5),
           w40 = at(&r[TB40], "omega_left", 0.5);
    attr_at(a, sizeof a, "omega_left", 0.5);
    row(p, "omega_L at 0.5 s, Tb = 0", &r[TB0], w0, "rad/s", "(basis)", "Fig. 11", "-", 1, a);
    row(p, "omega_L at 0.5 s, Tb = 20", &r[TB20], w20, "rad/s", "below Tb = 0", "Fig. 11",
        "omega_L(20) < omega_L(0)", w20 < w0, a);
    row(p, "omega_L at 0.5 s, Tb = 40", &r[TB40], w40, "rad/s", "below Tb = 20", "Fig. 11",
        "omega_L(40) < omega_L(20)", w40 < w20, a);
    case_end(p);

    case_begin(p, "ntu-r3", "NTU TVD rig: the R3 sweep (Tb = 20 N*m)", "§3.5",
               "Fig. 12: R3 = 0.03, 0.04, 0.05 m have a small effect next to Tb. physics.md §3.5 "
               "gives the linear model's pinion acceleration after Tb starts: 102.5 rad/s^2 at "
               "R3 = 0.03 and 150.7 rad/s^2 at R3 = 0.05 (+47 %), against +100 % for doubling Tb.");
    series q[6] = {{&r[R3_003], "omega_left", "R3 0.03: left", 1},
                   {&r[R3_003], "omega_right", "R3 0.03: right", 1},
                   {&r[R3_004], "omega_left", "R3 0.04: left", 1},
                   {&r[R3_004], "omega_right", "R3 0.04: right", 1},
                   {&r[R3_005], "omega_left", "R3 0.05: left", 1},
                   {&r[R3_005], "omega_right", "R3 0.05: right", 1}};
    plot(p, "Wheel speeds for R3 = 0.03, 0.04, 0.05 m (cf. Chen et al. Fig. 12)", "omega (rad/s)",
         q, 6);
    double p3 = slope(&r[R3_003], "link.pinion.omega", t0, t1),
           p5 = slope(&r[R3_005], "link.pinion.omega", t0, t1);
    row(p, "pinion acceleration after Tb, R3 = 0.03", &r[R3_003], p3, "rad/s^2", "102.5 rad/s^2",
        "physics.md §3.5, linear model", "within 0.1 %", close_rel(p3, 102.5, 1e-3), NULL);
    row(p, "pinion acceleration after Tb, R3 = 0.05", &r[R3_005], p5, "rad/s^2", "150.7 rad/s^2",
        "physics.md §3.5, linear model", "within 0.1 %", close_rel(p5, 150.7, 1e-3), NULL);
    attr_at(a, sizeof a, "omega_right", 0.5);
    for (int k = R3_003; k <= R3_005; k++)
        row(p, "omega_R at 0.5 s", &r[k], at(&r[k], "omega_right", 0.5), "rad/s",
            "between Tb 0 and Tb 40 at the same R3", "Fig. 12: a small effect",
            "omega_R(Tb 0) < omega_R < omega_R(Tb 40)",
            at(&r[k], "omega_right", 0.5) > at(&r[TB0], "omega_right", 0.5) &&
                at(&r[k], "omega_right", 0.5) < at(&r[TB40], "omega_right", 0.5),
            a);
    case_end(p);

    case_begin(p, "ntu-brake", "NTU TVD rig: both brake models", "§3.5",
               "The paper's prescribed-torque brake against a real friction brake of the same "
               "capacity (brake_model friction). On the rig from rest the friction brake locks "
               "the TV gear within milliseconds; locked, Tb = 20 and 40 give the same speeds, and "
               "the brake torque never exceeds its capacity.");
    series b[6] = {{&r[TB20], "omega_left", "prescribed Tb 20: left", 1},
                   {&r[TB20], "omega_right", "prescribed Tb 20: right", 1},
                   {&r[FR20], "omega_left", "friction Tb 20: left", 1},
                   {&r[FR20], "omega_right", "friction Tb 20: right", 1},
                   {&r[FR40], "omega_left", "friction Tb 40: left", 1},
                   {&r[FR40], "omega_right", "friction Tb 40: right", 1}};
    plot(p, "Wheel speeds: prescribed-torque and friction brake", "omega (rad/s)", b, 6);
    series bt[3] = {{&r[TB20], "brake_tv", "prescribed Tb 20", 1},
                    {&r[FR20], "brake_tv", "friction Tb 20", 1},
                    {&r[FR40], "brake_tv", "friction Tb 40", 1}};
    plot(p, "TV brake torque", "brake_tv (N*m)", bt, 3);
    double m20 = maxabs(&r[FR20], "brake_tv", 0, 1e9), m40 = maxabs(&r[FR40], "brake_tv", 0, 1e9);
    row(p, "max |brake torque|, friction Tb = 20", &r[FR20], m20, "N*m", "<= 20 N*m",
        "capacity (physics.md §1, friction elements)", "<= 20 (1 + 1e-6)", m20 <= 20 * (1 + 1e-6),
        NULL);
    row(p, "max |brake torque|, friction Tb = 40", &r[FR40], m40, "N*m", "<= 40 N*m",
        "capacity (physics.md §1, friction elements)", "<= 40 (1 + 1e-6)", m40 <= 40 * (1 + 1e-6),
        NULL);
    double l20 = at(&r[FR20], "omega_left", 0.5), l40 = at(&r[FR40], "omega_left", 0.5);
    attr_at(a, sizeof a, "omega_left", 0.5);
    row(p, "omega_L at 0.5 s, friction Tb = 20", &r[FR20], l20, "rad/s", "(basis)", "§3.5 caveat",
        "-", 1, a);
    row(p, "omega_L at 0.5 s, friction Tb = 40", &r[FR40], l40, "rad/s",
        "equal to Tb = 20 (locked ratio)", "physics.md §3.5 caveat", "within 1e-6 relative",
        close_rel(l40, l20, 1e-6), a);
    case_end(p);

    case_begin(
        p, "conventional", "Conventional differential check", "§3.6",
        "Chen et al. Fig. 5-7 and the open-differential closed form: equal loads give "
        "identical wheel speeds; with loads 10 and 20 N*m the speed difference grows at "
        "(T_R - T_L)/Iw = (20 - 10)/0.1 = 100 rad/s^2 and the half-shaft torques are equal.");
    series c[4] = {{&r[CONV_EQ], "omega_left", "equal loads: left", 1},
                   {&r[CONV_EQ], "omega_right", "equal loads: right", 1},
                   {&r[CONV_UNEQ], "omega_left", "10/20 N*m: left", 1},
                   {&r[CONV_UNEQ], "omega_right", "10/20 N*m: right", 1}};
    plot(p, "Wheel speeds, open differential (cf. Chen et al. Fig. 6)", "omega (rad/s)", c, 4);
    double de = max_diff(&r[CONV_EQ], "omega_left", "omega_right");
    row(p, "max |omega_L - omega_R|, equal loads", &r[CONV_EQ], de, "rad/s", "0", "Fig. 5/7",
        "< 1e-6 rad/s", de < 1e-6, NULL);
    double te = t_end(&r[CONV_UNEQ]);
    double sa =
        slope(&r[CONV_UNEQ], "omega_left", 0.2, te) - slope(&r[CONV_UNEQ], "omega_right", 0.2, te);
    row(p, "d(omega_L - omega_R)/dt, loads 10/20", &r[CONV_UNEQ], sa, "rad/s^2", "100 rad/s^2",
        "(T_R - T_L)/Iw, physics.md §3.6", "within 1e-6 relative", close_rel(sa, 100, 1e-6), NULL);
    double dq = max_diff(&r[CONV_UNEQ], "torque_left", "torque_right");
    row(p, "max |T_L - T_R| half-shaft torques", &r[CONV_UNEQ], dq, "N*m", "0", "physics.md §3.6",
        "< 1e-6 N*m", dq < 1e-6, NULL);
    case_end(p);
}

static void car_cases(page *p, run *r)
{
    char a[160];
    const double deg = 180 / 3.14159265358979323846;
    case_begin(p, "ayc", "Mitsubishi AYC against the open differential on mu 0.35", "§2.4",
               "Ankinovich et al. 2020 Fig. 4: on ice with snow the AYC car builds a larger yaw "
               "rate than the car with a conventional final drive (read from the figure; the text "
               "gives no numbers). Same steer input for both.");
    series y[4] = {{&r[AYC], "yaw_rate", "AYC", 1},
                   {&r[OPEN], "yaw_rate", "open differential", 1},
                   {&r[AYC], "yaw_rate_ref", "AYC: reference", 1}};
    plot(p, "Yaw rate, mu 0.35 (cf. Ankinovich et al. Fig. 4)", "yaw rate (rad/s)", y, 3);
    double ya = kpi_num(&r[AYC], "max_yaw_rate"), yo = kpi_num(&r[OPEN], "max_yaw_rate");
    row(p, "max yaw rate, AYC", &r[AYC], ya, "rad/s", "larger than the open differential",
        "Fig. 4 (qualitative)", "AYC > open", ya > yo, "data-kpi=\"max_yaw_rate\"");
    row(p, "max yaw rate, open differential", &r[OPEN], yo, "rad/s", "(basis)", "Fig. 4", "-", 1,
        "data-kpi=\"max_yaw_rate\"");
    case_end(p);

    case_begin(p, "hirano-beta0", "Toyota New EV: beta = 0 control", "§4.6, §4.7",
               "Hirano et al. 2015: in beta = 0 control without losses the control motor stays "
               "below its 40 N*m maximum and beta = 0 (point iv); at R = 60 m, 40 km/h the demand "
               "saturates the control motor at 40 N*m. The linear single-track model with Table 1 "
               "data predicts, at R = 135 m and 60 km/h, that beta = 0 needs an outward moment "
               "that raises the steer from 1.10 to 1.56 deg and the cornering drag from 335 to "
               "366 W (physics.md §4.7 doubt); ours is the nonlinear two-track car.");
    series hb[2] = {{&r[H135B], "beta", "R 135, 60 km/h", deg},
                    {&r[H60B], "beta", "R 60, 40 km/h", deg}};
    plot(p, "Sideslip angle", "beta (deg)", hb, 2);
    series hm[4] = {{&r[H135B], "motor_control", "control motor, R 135", 1},
                    {&r[H60B], "motor_control", "control motor, R 60", 1}};
    plot(p, "Control-motor torque (limit 40 N*m)", "torque (N*m)", hm, 2);
    series hy[2] = {{&r[H135B], "yaw_moment", "R 135", 1}, {&r[H60B], "yaw_moment", "R 60", 1}};
    plot(p, "Direct yaw moment", "M (N*m)", hy, 2);
    series hs[2] = {{&r[H135B], "steer", "R 135", deg}, {&r[H60B], "steer", "R 60", deg}};
    plot(p, "Road-wheel steer angle", "steer (deg)", hs, 2);
    double te = t_end(&r[H135B]);
    double b135 = at(&r[H135B], "beta", te);
    attr_at(a, sizeof a, "beta", te);
    row(p, "beta at the end, R 135", &r[H135B], b135, "rad", "0", "§4.7 (iv)", "|beta| < 1e-4 rad",
        fabs(b135) < 1e-4, a);
    double mc135 = maxabs(&r[H135B], "motor_control", 0, 1e9),
           mc60 = maxabs(&r[H60B], "motor_control", 0, 1e9);
    row(p, "max |control-motor torque|, R 135", &r[H135B], mc135, "N*m", "below 40 N*m",
        "§4.7 (iv), without losses", "< 40", mc135 < 40, NULL);
    row(p, "max |control-motor torque|, R 60", &r[H60B], mc60, "N*m", "saturates at 40 N*m",
        "control motor 40 N*m (Table 1, §4.1)", "= 40 within 1e-6", fabs(mc60 - 40) <= 40e-6, NULL);
    double st = at(&r[H135B], "steer", te) * deg, pc = at(&r[H135B], "power_cornering", te);
    row(p, "steady steer angle, R 135, beta = 0", &r[H135B], st, "deg", "1.56 deg",
        "linear single-track, physics.md §4.7", "within 5 %", close_rel(st, 1.56, 0.05), NULL);
    row(p, "cornering power, R 135, beta = 0", &r[H135B], pc, "W", "366 W",
        "linear single-track, physics.md §4.7", "within 5 %", close_rel(pc, 366, 0.05), NULL);
    double e135 = kpi_num(&r[H135B], "energy_per_distance"),
           e60 = kpi_num(&r[H60B], "energy_per_distance");
    row(p, "energy per distance, R 135", &r[H135B], e135, "kWh/km", "0.077 kWh/km (winding road)",
        "Hirano Table/§4.7, another course: order of magnitude", "0.02 .. 0.2",
        e135 > 0.02 && e135 < 0.2, "data-kpi=\"energy_per_distance\"");
    row(p, "energy per distance, R 60", &r[H60B], e60, "kWh/km", "0.077 kWh/km (winding road)",
        "Hirano §4.7, another course: order of magnitude", "0.02 .. 0.2", e60 > 0.02 && e60 < 0.2,
        "data-kpi=\"energy_per_distance\"");
    case_end(p);

    case_begin(p, "hirano-yaw", "Toyota New EV: yaw-rate DYC", "§4.6, §4.7",
               "Yaw-rate control to the single-track reference (physics.md §4.6): the yaw rate "
               "settles on its reference unless the control motor saturates at 40 N*m.");
    series yy[4] = {{&r[H135Y], "yaw_rate", "R 135: yaw rate", 1},
                    {&r[H135Y], "yaw_rate_ref", "R 135: reference", 1},
                    {&r[H60Y], "yaw_rate", "R 60: yaw rate", 1},
                    {&r[H60Y], "yaw_rate_ref", "R 60: reference", 1}};
    plot(p, "Yaw rate and its reference", "yaw rate (rad/s)", yy, 4);
    series ym[2] = {{&r[H135Y], "motor_control", "R 135", 1},
                    {&r[H60Y], "motor_control", "R 60", 1}};
    plot(p, "Control-motor torque (limit 40 N*m)", "torque (N*m)", ym, 2);
    for (int k = H135Y; k <= H60Y; k += 2) {
        double tk = t_end(&r[k]), yr = at(&r[k], "yaw_rate", tk),
               rf = at(&r[k], "yaw_rate_ref", tk);
        attr_at(a, sizeof a, "yaw_rate", tk);
        row(p, "yaw rate at the end", &r[k], yr, "rad/s", "its reference", "§4.6 yaw-rate DYC",
            "within 0.1 %", close_rel(yr, rf, 1e-3), a);
        double mc = maxabs(&r[k], "motor_control", 0, 1e9);
        row(p, "max |control-motor torque|", &r[k], mc, "N*m", "<= 40 N*m", "Table 1 (§4.1)",
            "<= 40 (1 + 1e-6)", mc <= 40 * (1 + 1e-6), NULL);
    }
    case_end(p);

    case_begin(p, "inwheel", "In-wheel motors: the torque split", "§5",
               "Korean 2023 paper, eqs. (16)-(19): T_Fl = k_F k_Fl T, T_Fr = k_F (1 - k_Fl) T. The "
               "left shares k_fl = k_rl go from 0.5 to 0.3 at 3-3.5 s: the torque moves to the "
               "right wheels and the yaw moment turns the car left (M > 0).");
    series it[4] = {{&r[INWHEEL], "torque_fl", "front left", 1},
                    {&r[INWHEEL], "torque_fr", "front right", 1},
                    {&r[INWHEEL], "torque_rl", "rear left", 1},
                    {&r[INWHEEL], "torque_rr", "rear right", 1}};
    plot(p, "Wheel torques", "torque (N*m)", it, 4);
    series iy[1] = {{&r[INWHEEL], "yaw_moment", "yaw moment", 1}};
    plot(p, "Yaw moment of the drive forces", "M (N*m)", iy, 1);
    double te2 = t_end(&r[INWHEEL]);
    for (int k = 0; k < 2; k++) {
        double t = k ? te2 : 2.9;
        const char *l = k ? "torque_rl" : "torque_fl", *rr = k ? "torque_rr" : "torque_fr";
        double sh = at(&r[INWHEEL], l, t) / (at(&r[INWHEEL], l, t) + at(&r[INWHEEL], rr, t));
        char q[80];
        snprintf(q, sizeof q, "left share of the %s torque at %g s", k ? "rear" : "front", t);
        row(p, q, &r[INWHEEL], sh, "", k ? "0.3" : "0.5", "eqs. (16)-(19), k_l of the table",
            "within 1e-6", fabs(sh - (k ? 0.3 : 0.5)) < 1e-6, NULL);
    }
    double mz = at(&r[INWHEEL], "yaw_moment", te2);
    attr_at(a, sizeof a, "yaw_moment", te2);
    row(p, "yaw moment at the end", &r[INWHEEL], mz, "N*m", "> 0 (turns left)",
        "§5 sign convention", "M > 0", mz > 0, a);
    case_end(p);
}

static void iso_case(page *p, run *r)
{
    case_begin(p, "iso", "ISO manoeuvres: KPIs", "docs/kpi.md",
               "The standard manoeuvres on the generic sedan. Each KPI must be reached (computed, "
               "finite) and the energy balance must close to 1e-5; the standard's own verdicts "
               "(pass booleans) are shown as the car's result, not as a check of the simulator.");
    for (int k = ISO7401; k <= SPLITMU; k++) {
        const cJSON *e;
        cJSON_ArrayForEach(e, r[k].kpi)
        {
            if (strcmp(e->string, "samples") == 0 || strcmp(e->string, "duration") == 0) continue;
            /* A KPI that does not apply to this manoeuvre (docs/kpi.md): no row. */
            if (cJSON_GetObjectItemCaseSensitive(e, "not_evaluated")) continue;
            const cJSON *v = cJSON_GetObjectItemCaseSensitive(e, "value");
            const cJSON *u = cJSON_GetObjectItemCaseSensitive(e, "unit");
            char at_[120];
            snprintf(at_, sizeof at_, "data-kpi=\"%s\"", e->string);
            if (cJSON_IsBool(v) || cJSON_IsBool(e)) {
                int b = cJSON_IsTrue(v) || cJSON_IsTrue(e);
                row(p, e->string, &r[k], b, b ? "(true)" : "(false)", "the standard's verdict",
                    "docs/kpi.md", "reported", 1, at_);
            } else if (strcmp(e->string, "energy_balance_error") == 0) {
                row(p, e->string, &r[k], v ? v->valuedouble : NAN, "", "0",
                    "energy balance (physics.md §1)", "|x| < 1e-5",
                    v && fabs(v->valuedouble) < 1e-5, at_);
            } else {
                row(p, e->string, &r[k], cJSON_IsNumber(v) ? v->valuedouble : NAN,
                    cJSON_IsString(u) ? u->valuestring : "", "reached", "docs/kpi.md", "finite",
                    cJSON_IsNumber(v) && isfinite(v->valuedouble), at_);
            }
        }
    }
    case_end(p);
}

static const char *CSS =
    "body{font-family:sans-serif;max-width:1000px;margin:1em auto;padding:0 1em;color:#222}"
    "h1{font-size:1.6em}h2{font-size:1.25em;border-bottom:1px solid #ccc;margin-top:2em}"
    "table{border-collapse:collapse;font-size:.85em;margin:.6em 0}td,th{border:1px solid #ccc;"
    "padding:2px 6px;text-align:left}tr.fail{background:#fdd}tr.pass .mark{color:#070}"
    "tr.fail .mark{color:#a00;font-weight:bold}.verdict{font-weight:bold}.verdict.pass{color:#070}"
    ".verdict.fail{color:#a00}.src{color:#666;margin:0}figure{margin:.5em 0}"
    "svg text{font-family:sans-serif}.pt{font-size:13px;font-weight:bold}.tx{font-size:11px;"
    "text-anchor:middle}.ty{font-size:11px;text-anchor:end}.lg{font-size:11px}.frame{fill:none;"
    "stroke:#888}.grid{stroke:#e4e4e4}";

int tvsim__report_build(const char *scenario_dir, const tvsim__report_hooks *hooks,
                        tvsim__report_result *out, char *msg, size_t cap)
{
    memset(out, 0, sizeof *out);
    out->n_runs = N_RUNS;
    run *r = calloc(N_RUNS, sizeof *r);
    if (!r) {
        snprintf(msg, cap, "out of memory");
        return -1;
    }
    int cancelled = 0;
    for (int k = 0; k < N_RUNS && !cancelled; k++) {
        if (load_run(scenario_dir, RUN_NAMES[k], &r[k], hooks) != 0) {
            if (hooks && hooks->cancelled && hooks->cancelled(hooks->ctx))
                cancelled = 1;
            else if (!hooks || !hooks->quiet)
                fprintf(stderr, "tvsim report: %s\n", r[k].err);
        }
        if (hooks && hooks->progress) hooks->progress(hooks->ctx, k + 1, N_RUNS);
    }
    int rc = 0;
    page p = {0};
    p.out = out;
    char *body = NULL, *html = NULL;
    size_t body_len = 0, html_len = 0;
    if (cancelled) {
        snprintf(msg, cap, "cancelled");
        rc = -2;
    } else if (!(p.f = open_memstream(&body, &body_len))) {
        snprintf(msg, cap, "out of memory");
        rc = -1;
    } else {
        ntu_cases(&p, r);
        car_cases(&p, r);
        iso_case(&p, r);
        FILE *o = fclose(p.f) == 0 ? open_memstream(&html, &html_len) : NULL;
        if (!o) {
            snprintf(msg, cap, "out of memory");
            rc = -1;
        } else {
            fprintf(o,
                    "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
                    "<title>TVSim validation report</title>\n<style>%s</style>\n</head>\n<body>\n"
                    "<h1>TVSim validation report</h1>\n<p>tvsim %s. Each section runs bundled "
                    "scenarios and sets our figures beside the closed form or the published "
                    "result named in docs/physics.md. <span class=\"verdict %s\" id=\"summary\">"
                    "%d of %d figures pass</span> in %d sections.</p>\n<ul>\n%s</ul>\n",
                    CSS, tvsim_version(), p.n_fail ? "fail" : "pass", p.n_pass, p.n_pass + p.n_fail,
                    p.n_cases, p.toc);
            for (int k = 0; k < N_RUNS; k++)
                if (!r[k].ok) {
                    out->n_not_run++;
                    fputs("<p class=\"verdict fail\">Not run: ", o);
                    esc(o, r[k].err);
                    fputs("</p>\n", o);
                }
            if (body_len) fwrite(body, 1, body_len, o);
            fputs("</body>\n</html>\n", o);
            if (fclose(o) != 0) {
                snprintf(msg, cap, "out of memory");
                rc = -1;
            }
        }
    }
    free(body);
    if (!rc) {
        out->html = html;
        out->len = html_len;
        out->n_pass = p.n_pass;
        out->n_fail = p.n_fail;
        snprintf(msg, cap, "%d of %d figures pass", p.n_pass, p.n_pass + p.n_fail);
    } else {
        free(html);
    }
    for (int k = 0; k < N_RUNS; k++)
        free_run(&r[k]);
    free(r);
    return rc ? rc : p.n_fail ? 1 : 0;
}

void tvsim__report_result_free(tvsim__report_result *r)
{
    free(r->html);
    r->html = NULL;
    r->len = 0;
}

int tvsim__report_write(const char *scenario_dir, const char *out_dir, char *msg, size_t cap)
{
    if (mkdir(out_dir, 0777) != 0 && errno != EEXIST) {
        snprintf(msg, cap, "cannot create %s: %s", out_dir, strerror(errno));
        return -1;
    }
    tvsim__report_result res;
    char why[512];
    int rc = tvsim__report_build(scenario_dir, NULL, &res, why, sizeof why);
    if (rc < 0) {
        snprintf(msg, cap, "%s", why);
        return rc;
    }
    char path[1024], tmp[1100];
    snprintf(path, sizeof path, "%s/index.html", out_dir);
    snprintf(tmp, sizeof tmp, "%s.part", path);
    FILE *o = fopen(tmp, "w");
    int wrc = 0;
    if (!o) {
        snprintf(msg, cap, "cannot write %s: %s", tmp, strerror(errno));
        wrc = -1;
    } else {
        size_t n = fwrite(res.html, 1, res.len, o);
        if (fclose(o) != 0 || n != res.len || rename(tmp, path) != 0) {
            snprintf(msg, cap, "cannot write %s", path);
            wrc = -1;
        }
    }
    if (!wrc)
        snprintf(msg, cap, "%s: %d of %d figures pass", path, res.n_pass, res.n_pass + res.n_fail);
    tvsim__report_result_free(&res);
    return wrc ? wrc : rc;
}

static const char HELP_REPORT[] =
    "usage: tvsim report --out DIR [--scenarios DIR]\n"
    "\n"
    "Run the seed-paper scenarios and write DIR/index.html: one self-contained page\n"
    "(inline SVG plots, no network) with our figures beside the closed forms and the\n"
    "published results, each with pass/fail (docs/report.md). Exit 1 when a figure\n"
    "fails.\n"
    "\n"
    "  -o, --out DIR        where index.html goes (created)\n"
    "  -S, --scenarios DIR  the bundled scenarios (default: scenarios)\n"
    "  -h, --help           this help\n"
    "\n"
    "examples:\n"
    "  tvsim report --out report && xdg-open report/index.html\n"
    "  tvsim report --out=/tmp/r --scenarios=/usr/share/tvsim/scenarios\n";

int tvsim__cmd_report(int argc, char **argv)
{
    const char *out = NULL, *dir = "scenarios";
    static const struct option longopts[] = {{"out", required_argument, NULL, 'o'},
                                             {"scenarios", required_argument, NULL, 'S'},
                                             {"help", no_argument, NULL, 'h'},
                                             {NULL, 0, NULL, 0}};
    tvsim__cli_reset();
    int c;
    while ((c = tvsim__cli_next("report", argc, argv, "o:S:h", longopts)) != -1) {
        if (c == 'o') {
            out = optarg;
        } else if (c == 'S') {
            dir = optarg;
        } else if (c == 'h') {
            fputs(HELP_REPORT, stdout);
            return 0;
        } else {
            return 2;
        }
    }
    if (optind < argc) {
        fprintf(stderr, "tvsim report: unexpected argument \"%s\" (see tvsim report --help)\n",
                argv[optind]);
        return 2;
    }
    if (!out) {
        fprintf(stderr, "tvsim report: needs --out DIR (see tvsim report --help)\n");
        return 2;
    }
    char msg[1200];
    int rc = tvsim__report_write(dir, out, msg, sizeof msg);
    fprintf(rc < 0 ? stderr : stdout, "tvsim report: %s\n", msg);
    return rc < 0 ? 3 : rc ? 1 : 0;
}
