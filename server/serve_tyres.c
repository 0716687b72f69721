/* POST /api/v1/tyres/curves: a scenario's own tyres, each axle's, evaluated over
 * slip sweeps at a few loads with the call the body makes (tvsim_tire_curve,
 * physics.h), so the dashboard plots what the simulation uses (docs/rest.md
 * "POST /api/v1/tyres/curves", docs/tyres.md "Curves"). Bounded work: at most
 * TVSIM__TYRE_MAX_EVALS tyre evaluations per request, so it runs on the service
 * thread like /validate. */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "serve_internal.h"
#include "tvsim/physics.h"
#include "tvsim/tir.h"

#define TVSIM__TYRE_MAX_FZ     16     /* loads in "fz" */
#define TVSIM__TYRE_MAX_POINTS 2001   /* values in one slip sweep */
#define TVSIM__TYRE_MAX_EVALS  100000 /* axles x loads x (kappa + alpha points) */
#define TVSIM__TYRE_MAX_KAPPA  10.0   /* |kappa|, 1 (as `tvsim tire`) */
#define TVSIM__TYRE_MAX_ALPHA  1.5    /* |alpha|, rad: tan(alpha) stays finite */
#define TVSIM__TYRE_MAX_FZ_N   1e6    /* N */
#define TVSIM__TYRE_MAX_MU     3.0    /* road friction, as the mu input's range allows */

typedef struct tvsim__sweep {
    double min, max, step;
    long n;
} tvsim__sweep;

typedef struct tvsim__fail {
    int status;
    const char *code;
    char path[400];
    char message[1024];
} tvsim__fail;

static int tvsim__failf(tvsim__fail *f, const char *code, const char *path, const char *fmt, ...)
    __attribute__((format(printf, 4, 5)));

static int tvsim__failf(tvsim__fail *f, const char *code, const char *path, const char *fmt, ...)
{
    f->status = 400;
    f->code = code;
    snprintf(f->path, sizeof f->path, "%s", path);
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(f->message, sizeof f->message, fmt, ap);
    va_end(ap);
    return -1;
}

/* The k-th value; within rounding of zero is zero, so a symmetric sweep has an
 * exact pure-slip point (as `tvsim tire` does). */
static double tvsim__sweep_value(const tvsim__sweep *s, long k)
{
    double v = s->min + (double)k * s->step;
    return fabs(v) < 1e-9 * s->step ? 0.0 : v;
}

/* {"min","max","step"}, each optional over the defaults in *s. */
static int tvsim__parse_sweep(const cJSON *root, const char *name, double limit, tvsim__sweep *s,
                              tvsim__fail *f)
{
    const cJSON *o = cJSON_GetObjectItemCaseSensitive(root, name);
    char path[64];
    snprintf(path, sizeof path, "/%s", name);
    if (!o) goto count;
    if (!cJSON_IsObject(o))
        return tvsim__failf(f, "bad_type", path, "%s: must be an object {\"min\",\"max\",\"step\"}",
                            path);
    static const char *const keys[] = {"min", "max", "step", NULL};
    tvsim_error err;
    const char *code = tvsim__serve_check_fields(o, path, keys, &err);
    if (code) return tvsim__failf(f, code, err.path, "%s", err.message);
    double *dst[] = {&s->min, &s->max, &s->step};
    for (int i = 0; keys[i]; i++) {
        const cJSON *v = cJSON_GetObjectItemCaseSensitive(o, keys[i]);
        char p[96];
        snprintf(p, sizeof p, "%s/%s", path, keys[i]);
        if (!v) continue;
        if (!cJSON_IsNumber(v) || !isfinite(v->valuedouble))
            return tvsim__failf(f, "bad_type", p, "%s: must be a number", p);
        *dst[i] = v->valuedouble;
    }
    if (!(s->step > 0.0)) {
        char p[96];
        snprintf(p, sizeof p, "%s/step", path);
        return tvsim__failf(f, "bad_value", p, "%s: must be > 0, got %.17g", p, s->step);
    }
    for (int i = 0; i < 2; i++) {
        if (fabs(*dst[i]) > limit) {
            char p[96];
            snprintf(p, sizeof p, "%s/%s", path, keys[i]);
            return tvsim__failf(f, "bad_value", p, "%s: must be within +-%g, got %.17g", p, limit,
                                *dst[i]);
        }
    }
    if (s->max < s->min) {
        char p[96];
        snprintf(p, sizeof p, "%s/max", path);
        return tvsim__failf(f, "bad_value", p, "%s: must be >= %s/min (%.17g), got %.17g", p, path,
                            s->min, s->max);
    }
count:;
    double count = floor((s->max - s->min) / s->step + 1e-9) + 1.0;
    if (count > TVSIM__TYRE_MAX_POINTS) {
        char p[96];
        snprintf(p, sizeof p, "%s/step", path);
        return tvsim__failf(f, "bad_value", p,
                            "%s: (max - min) / step + 1 = %.0f points, more than %d; use a "
                            "coarser step",
                            p, count, TVSIM__TYRE_MAX_POINTS);
    }
    s->n = (long)count;
    return 0;
}

static int tvsim__parse_fz(const cJSON *root, double *fz, int *n, tvsim__fail *f)
{
    const cJSON *a = cJSON_GetObjectItemCaseSensitive(root, "fz");
    *n = 0;
    if (!a) return 0;
    if (!cJSON_IsArray(a))
        return tvsim__failf(f, "bad_type", "/fz", "/fz: must be an array of loads in N");
    int count = cJSON_GetArraySize(a);
    if (count < 1 || count > TVSIM__TYRE_MAX_FZ)
        return tvsim__failf(f, "bad_value", "/fz", "/fz: must hold 1 to %d loads, got %d",
                            TVSIM__TYRE_MAX_FZ, count);
    int i = 0;
    for (const cJSON *v = a->child; v; v = v->next, i++) {
        char p[32];
        snprintf(p, sizeof p, "/fz/%d", i);
        if (!cJSON_IsNumber(v) || !isfinite(v->valuedouble))
            return tvsim__failf(f, "bad_type", p, "%s: must be a number (N)", p);
        if (!(v->valuedouble > 0.0) || v->valuedouble > TVSIM__TYRE_MAX_FZ_N)
            return tvsim__failf(f, "bad_value", p, "%s: must be in (0, %g] N, got %.17g", p,
                                TVSIM__TYRE_MAX_FZ_N, v->valuedouble);
        fz[(*n)++] = v->valuedouble;
    }
    return 0;
}

static const char *tvsim__model_name(const tvsim_tire_params *t)
{
    switch (t->model) {
    case TVSIM_TIRE_LINEAR:
        return "linear";
    case TVSIM_TIRE_MF_TIR:
        return "mf_tir";
    default:
        return "magic_formula";
    }
}

static void tvsim__buf_doubles(tvsim__serve_buf *b, const double *v, long n)
{
    tvsim__serve_buf_str(b, "[");
    for (long i = 0; i < n; i++) {
        if (i) tvsim__serve_buf_str(b, ",");
        tvsim__serve_buf_double(b, v[i]);
    }
    tvsim__serve_buf_str(b, "]");
}

/* One axle's object: the tyre, its loads, and per load the two sweeps. */
static void tvsim__axle_json(tvsim__serve_buf *b, const tvsim_scenario *sc, int axle,
                             const double *fz_req, int n_fz_req, double road_mu, double alpha_sign,
                             const tvsim__sweep *ks, const tvsim__sweep *as, double *work)
{
    const tvsim_tire_params *t = tvsim_scenario_tire(sc, axle);
    double fs = tvsim_scenario_static_wheel_load(sc, axle);
    double fz[TVSIM__TYRE_MAX_FZ];
    int n_fz = n_fz_req;
    if (n_fz) {
        memcpy(fz, fz_req, (size_t)n_fz * sizeof *fz);
    } else { /* default: the static wheel load and half as much either side */
        fz[0] = 0.5 * fs;
        fz[1] = fs;
        fz[2] = 1.5 * fs;
        n_fz = 3;
    }
    tvsim__serve_buf_printf(b, "{\"axle\":\"%s\",\"model\":\"%s\",\"static_load\":",
                            axle ? "rear" : "front", tvsim__model_name(t));
    tvsim__serve_buf_double(b, fs);
    tvsim__serve_buf_str(b, ",\"radius\":");
    tvsim__serve_buf_double(b, t->radius);
    if (t->model == TVSIM_TIRE_MF_TIR) {
        const tvsim_mf_tire *mf = &t->mf;
        tvsim__serve_buf_printf(b, ",\"tir\":{\"version\":\"%s\",\"fittyp\":%d,\"fnomin\":",
                                tvsim_mf_version_name(mf->version), mf->fittyp);
        tvsim__serve_buf_double(b, mf->fnomin);
        tvsim__serve_buf_str(b, ",\"unloaded_radius\":");
        tvsim__serve_buf_double(b, mf->unloaded_radius);
        tvsim__serve_buf_str(b, ",\"defaulted\":[");
        for (int i = 0; i < mf->n_defaulted; i++) {
            if (i) tvsim__serve_buf_str(b, ",");
            tvsim__serve_buf_json_str(b, mf->defaulted[i]);
        }
        tvsim__serve_buf_str(b, "]}");
    } else {
        static const char *const names[] = {
            "cornering_stiffness", "longitudinal_stiffness", "mu", "shape_lat", "curvature_lat",
            "shape_long",          "curvature_long"};
        const double vals[] = {t->cornering_stiffness, t->longitudinal_stiffness, t->mu,
                               t->shape_lat,           t->curvature_lat,          t->shape_long,
                               t->curvature_long};
        tvsim__serve_buf_str(b, ",\"params\":{");
        for (size_t i = 0; i < sizeof vals / sizeof vals[0]; i++) {
            tvsim__serve_buf_printf(b, "%s\"%s\":", i ? "," : "", names[i]);
            tvsim__serve_buf_double(b, vals[i]);
        }
        tvsim__serve_buf_str(b, "}");
    }
    tvsim__serve_buf_str(b, ",\"fz\":");
    tvsim__buf_doubles(b, fz, n_fz);
    /* work: kappa, alpha, fx, fy of the longer sweep. */
    long n = ks->n > as->n ? ks->n : as->n;
    double *kap = work, *alp = work + n, *fx = work + 2 * n, *fy = work + 3 * n;
    for (int pass = 0; pass < 2; pass++) {
        const tvsim__sweep *s = pass ? as : ks;
        for (long k = 0; k < s->n; k++) {
            double v = tvsim__sweep_value(s, k);
            kap[k] = pass ? 0.0 : v;
            alp[k] = pass ? alpha_sign * v : 0.0; /* ISO-W: the body's alpha is -alpha */
        }
        tvsim__serve_buf_str(b, pass ? ",\"lateral\":[" : ",\"longitudinal\":[");
        for (int i = 0; i < n_fz; i++) {
            tvsim_tire_curve(t, fz[i], road_mu, kap, alp, (size_t)s->n, fx, fy);
            tvsim__serve_buf_str(b, i ? ",{\"fz\":" : "{\"fz\":");
            tvsim__serve_buf_double(b, fz[i]);
            tvsim__serve_buf_str(b, ",\"fx\":");
            tvsim__buf_doubles(b, fx, s->n);
            tvsim__serve_buf_str(b, ",\"fy\":");
            tvsim__buf_doubles(b, fy, s->n);
            tvsim__serve_buf_str(b, "}");
        }
        tvsim__serve_buf_str(b, "]");
    }
    tvsim__serve_buf_str(b, "}");
}

static char *tvsim__curves(tvsim__serve_server *srv, const cJSON *root, tvsim__fail *f)
{
    static const char *const fields[] = {"scenario", "preset",  "overrides", "fz", "kappa",
                                         "alpha",    "road_mu", "axes",      NULL};
    tvsim_error err;
    const char *code = tvsim__serve_check_fields(root, "", fields, &err);
    if (code) {
        tvsim__failf(f, code, err.path, "%s", err.message);
        return NULL;
    }
    double fz[TVSIM__TYRE_MAX_FZ];
    int n_fz = 0;
    tvsim__sweep ks = {-0.3, 0.3, 0.005, 0}, as = {-0.3, 0.3, 0.005, 0};
    if (tvsim__parse_fz(root, fz, &n_fz, f) ||
        tvsim__parse_sweep(root, "kappa", TVSIM__TYRE_MAX_KAPPA, &ks, f) ||
        tvsim__parse_sweep(root, "alpha", TVSIM__TYRE_MAX_ALPHA, &as, f))
        return NULL;
    double road_mu = 1.0;
    const cJSON *mu = cJSON_GetObjectItemCaseSensitive(root, "road_mu");
    if (mu) {
        if (!cJSON_IsNumber(mu) || !isfinite(mu->valuedouble)) {
            tvsim__failf(f, "bad_type", "/road_mu", "/road_mu: must be a number");
            return NULL;
        }
        road_mu = mu->valuedouble;
        if (!(road_mu > 0.0) || road_mu > TVSIM__TYRE_MAX_MU) {
            tvsim__failf(f, "bad_value", "/road_mu", "/road_mu: must be in (0, %g], got %.17g",
                         TVSIM__TYRE_MAX_MU, road_mu);
            return NULL;
        }
    }
    const char *axes = "vehicle";
    const cJSON *ax = cJSON_GetObjectItemCaseSensitive(root, "axes");
    if (ax) {
        if (!cJSON_IsString(ax) ||
            (strcmp(ax->valuestring, "vehicle") && strcmp(ax->valuestring, "iso_w"))) {
            tvsim__failf(f, cJSON_IsString(ax) ? "bad_value" : "bad_type", "/axes",
                         "/axes: must be \"vehicle\" or \"iso_w\", got %s",
                         cJSON_IsString(ax) ? ax->valuestring : "a non-string");
            return NULL;
        }
        axes = ax->valuestring;
    }
    double evals = 2.0 * (n_fz ? n_fz : 3) * (double)(ks.n + as.n);
    if (evals > TVSIM__TYRE_MAX_EVALS) {
        tvsim__failf(f, "bad_value", "/fz",
                     "/fz: 2 axles x %d loads x (%ld kappa + %ld alpha points) = %.0f tyre "
                     "evaluations, more than %d; use fewer loads or coarser steps",
                     n_fz ? n_fz : 3, ks.n, as.n, evals, TVSIM__TYRE_MAX_EVALS);
        return NULL;
    }
    /* The scenario: a document, or a bundled scenario / preset name plus overrides. */
    const cJSON *scj = cJSON_GetObjectItemCaseSensitive(root, "scenario");
    const cJSON *preset = cJSON_GetObjectItemCaseSensitive(root, "preset");
    const cJSON *ov = cJSON_GetObjectItemCaseSensitive(root, "overrides");
    const char *base = "/scenario";
    cJSON *doc = NULL;
    if ((scj != NULL) == (preset != NULL)) {
        tvsim__failf(f, "missing_field", "/scenario",
                     "/scenario: give exactly one of \"scenario\" (a document) or \"preset\" "
                     "(a name)");
        return NULL;
    }
    if (ov && !cJSON_IsObject(ov)) {
        tvsim__failf(f, "bad_type", "/overrides",
                     "/overrides: must be an object (a JSON merge patch)");
        return NULL;
    }
    if (scj) {
        if (!cJSON_IsObject(scj)) {
            tvsim__failf(f, "bad_type", "/scenario", "/scenario: must be a scenario object");
            return NULL;
        }
        doc = cJSON_Duplicate(scj, 1);
    } else {
        if (!cJSON_IsString(preset)) {
            tvsim__failf(f, "bad_type", "/preset", "/preset: must be a string");
            return NULL;
        }
        char why[300];
        doc = tvsim__serve_load_preset(srv, preset->valuestring, why, sizeof why);
        if (!doc) {
            tvsim__failf(f, "bad_value", "/preset", "/preset: %s", why);
            return NULL;
        }
        base = ov ? "/overrides" : "/preset"; /* where a client can fix it */
    }
    if (doc && ov) tvsim__serve_merge_patch(doc, ov);
    char *text = doc ? tvsim_json_print(doc, 0) : NULL;
    cJSON_Delete(doc);
    if (!text) {
        tvsim__failf(f, "internal", "", "out of memory");
        f->status = 500;
        return NULL;
    }
    tvsim_scenario *sc = NULL;
    memset(&err, 0, sizeof err);
    int rc = tvsim_scenario_parse(text, strlen(text), &sc, &err);
    free(text);
    if (rc < 0) {
        char path[400];
        snprintf(path, sizeof path, "%s%s", base, err.path);
        tvsim__failf(f, "bad_scenario", path, "%s%s%s", base, err.path[0] ? "" : ": ", err.message);
        return NULL;
    }
    if (strcmp(tvsim_scenario_mode(sc), "vehicle")) {
        tvsim_scenario_free(sc);
        const char *where = strcmp(base, "/scenario") ? "/preset" : "/scenario/mode";
        tvsim__failf(f, "bad_scenario", where,
                     "%s: a rig scenario has no tyres; tyre curves need \"mode\": \"vehicle\"",
                     where);
        return NULL;
    }
    long n = ks.n > as.n ? ks.n : as.n;
    double *work = malloc((size_t)(4 * n) * sizeof *work);
    if (!work) {
        tvsim_scenario_free(sc);
        tvsim__failf(f, "internal", "", "out of memory");
        f->status = 500;
        return NULL;
    }
    double alpha_sign = strcmp(axes, "iso_w") ? 1.0 : -1.0;
    tvsim__serve_buf b;
    tvsim__serve_buf_init(&b, 0);
    tvsim__serve_buf_str(&b, "{\"name\":");
    tvsim__serve_buf_json_str(&b, tvsim_scenario_name(sc));
    tvsim__serve_buf_printf(&b, ",\"axes\":\"%s\",\"road_mu\":", axes);
    tvsim__serve_buf_double(&b, road_mu);
    tvsim__serve_buf_str(&b, ",\"units\":{\"fz\":\"N\",\"kappa\":\"1\",\"alpha\":\"rad\","
                             "\"fx\":\"N\",\"fy\":\"N\"},\"kappa\":[");
    for (long k = 0; k < ks.n; k++) {
        if (k) tvsim__serve_buf_str(&b, ",");
        tvsim__serve_buf_double(&b, tvsim__sweep_value(&ks, k));
    }
    tvsim__serve_buf_str(&b, "],\"alpha\":[");
    for (long k = 0; k < as.n; k++) {
        if (k) tvsim__serve_buf_str(&b, ",");
        tvsim__serve_buf_double(&b, tvsim__sweep_value(&as, k));
    }
    tvsim__serve_buf_str(&b, "],\"axles\":[");
    for (int axle = 0; axle < 2; axle++) {
        if (axle) tvsim__serve_buf_str(&b, ",");
        tvsim__axle_json(&b, sc, axle, fz, n_fz, road_mu, alpha_sign, &ks, &as, work);
    }
    tvsim__serve_buf_str(&b, "]}");
    free(work);
    tvsim_scenario_free(sc);
    return b.data;
}

char *tvsim__serve_tyre_curves(tvsim__serve_server *srv, const char *body, size_t len, int *status)
{
    tvsim__fail f = {400, "bad_request", "", ""};
    char *out = NULL;
    if (!tvsim__serve_utf8_valid((const unsigned char *)body, len)) {
        tvsim__failf(&f, "bad_utf8", "", "the body is not valid UTF-8");
    } else {
        cJSON *root = tvsim__serve_parse_one(body, len);
        if (!cJSON_IsObject(root))
            tvsim__failf(&f, root ? "bad_request" : "bad_json", "",
                         root ? "the body must be a JSON object"
                              : "the body is not one valid JSON value");
        else
            out = tvsim__curves(srv, root, &f);
        cJSON_Delete(root);
    }
    if (out) {
        *status = 200;
        return out;
    }
    *status = f.status;
    return tvsim__serve_error_body(f.code, f.path, f.message);
}
