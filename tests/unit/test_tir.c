/* .tir reader and Magic Formula equations (docs/tyres.md).
 *
 * 1. tests/data/tir_bad/: every NNN_name.tir must be rejected with the message
 *    its tests/data/tir_bad/EXPECTED line gives (file<TAB>exact start of the
 *    message, "file:line: KEYWORD"<TAB>a substring); every file needs a line
 *    and every line a file. The same bytes through tvsim_tir_load() give the
 *    same message with the path as the name.
 * 2. The example tyres and tests/data/tir_good/ parse; the same tyre in mm, kN,
 *    kPa and ms gives the same forces as in SI; optional keywords left out are
 *    listed; size and line limits; mutations and prefixes never crash.
 * 3. Properties a fit must have: slopes at zero slip equal K_xkappa and
 *    K_yalpha, the peak is mu F_z at F_NOMIN, combined slip reduces both forces
 *    and equals pure slip on the axes, the ISO-W sign of F_y, road friction,
 *    pressure, MF 5.2 = MF 6.1 when the 6.1-only terms vanish, rolling moment.
 * 4. In a scenario: "model": "mf_tir" with "tir" (text) runs, its energy
 *    balance closes, radius and rolling resistance come from the file, and a
 *    left steer turns left; "tir_file" is read relative to the scenario file by
 *    tvsim_scenario_load and refused by tvsim_scenario_parse (the server's);
 *    the errors name the JSON path and, inside the file, the line and keyword.
 * (tests/tyre/mf_reference.py compares `tvsim tire` with an independent
 * evaluation of the published equations.)
 */
#include <dirent.h>

#include <cjson/cJSON.h>

#include "testutil.h"
#include "tvsim/tir.h"

#define BAD_DIR   TVSIM_SOURCE_DIR "/tests/data/tir_bad"
#define GOOD_DIR  TVSIM_SOURCE_DIR "/tests/data/tir_good"
#define PASSENGER TVSIM_SOURCE_DIR "/scenarios/tyres/passenger_205_55r16.tir"
#define EV        TVSIM_SOURCE_DIR "/scenarios/tyres/ev_235_45r19.tir"

static const char minimal[] = "[MODEL]\nFITTYP = 61\n[DIMENSION]\nUNLOADED_RADIUS = 0.3\n"
                              "[VERTICAL]\nFNOMIN = 4000\n[LONGITUDINAL_COEFFICIENTS]\n"
                              "PCX1 = 1.6\nPDX1 = 1.1\nPKX1 = 20\n[LATERAL_COEFFICIENTS]\n"
                              "PCY1 = 1.3\nPDY1 = 1.0\nPKY1 = -15\nPKY2 = 1.7\n";

static int load_ok(const char *path, tvsim_mf_tire *t)
{
    tvsim_error err;
    int rc = tvsim_tir_load(path, t, &err);
    CHECK(rc == TVSIM_OK, "%s: %s", path, err.message);
    return rc == TVSIM_OK;
}

static void bad_corpus(void)
{
    char path[1024];
    snprintf(path, sizeof path, "%s/EXPECTED", BAD_DIR);
    char *expected = tu_read_file(path, NULL);
    CHECK(expected != NULL, "cannot read %s", path);
    if (!expected) return;
    int lines = 0;
    char *save = NULL;
    for (char *line = strtok_r(expected, "\n", &save); line; line = strtok_r(NULL, "\n", &save)) {
        if (!*line || *line == '#') continue;
        char *t1 = strchr(line, '\t');
        char *t2 = t1 ? strchr(t1 + 1, '\t') : NULL;
        CHECK(t1 && t2, "EXPECTED line needs three TAB-separated fields: %s", line);
        if (!t1 || !t2) continue;
        *t1 = *t2 = '\0';
        const char *file = line, *prefix = t1 + 1, *substring = t2 + 1;
        lines++;
        snprintf(path, sizeof path, "%s/%s", BAD_DIR, file);
        size_t len = 0;
        char *text = tu_read_file(path, &len);
        CHECK(text != NULL, "%s: no such file", file);
        if (!text) continue;
        /* Exactly len bytes, no NUL after them: the reader must not look past. */
        char *exact = malloc(len ? len : 1);
        memcpy(exact, text, len);
        tvsim_mf_tire t;
        tvsim_error err;
        int rc = tvsim_tir_parse(exact, len, file, &t, &err);
        CHECK(rc == TVSIM_ESCENARIO, "%s: accepted (rc %d)", file, rc);
        size_t np = strlen(prefix);
        CHECK(strncmp(err.message, prefix, np) == 0 &&
                  (err.message[np] == ':' || err.message[np] == '\0'),
              "%s: message \"%s\" does not start with \"%s\"", file, err.message, prefix);
        CHECK(strstr(err.message, substring) != NULL, "%s: message \"%s\" lacks \"%s\"", file,
              err.message, substring);
        CHECK(err.path[0] == '\0', "%s: no JSON path for a file error", file);
        tvsim_error err2;
        rc = tvsim_tir_load(path, &t, &err2);
        CHECK(rc == TVSIM_ESCENARIO && strncmp(err2.message, path, strlen(path)) == 0 &&
                  strcmp(err2.message + strlen(path), err.message + strlen(file)) == 0,
              "%s: load gives \"%s\"", file, err2.message);
        free(exact);
        free(text);
    }
    /* Every .tir file has a line. */
    int files = 0;
    DIR *d = opendir(BAD_DIR);
    CHECK(d != NULL, "cannot open %s", BAD_DIR);
    for (struct dirent *e; d && (e = readdir(d));) {
        size_t n = strlen(e->d_name);
        if (n > 4 && strcmp(e->d_name + n - 4, ".tir") == 0) files++;
    }
    if (d) closedir(d);
    CHECK(files == lines && files >= 30, "%d .tir files, %d EXPECTED lines", files, lines);
    free(expected);
}

static void good_files(void)
{
    tvsim_mf_tire p, e, mm, v52;
    if (!load_ok(PASSENGER, &p) || !load_ok(EV, &e)) return;
    CHECK(p.version == TVSIM_MF_61 && p.fittyp == 61, "passenger is MF 6.1");
    CHECK(e.version == TVSIM_MF_62 && e.fittyp == 62, "EV is MF 6.2");
    CHECK(p.n_defaulted == 0, "passenger file is complete (%d defaulted, first %s)", p.n_defaulted,
          p.n_defaulted ? p.defaulted[0] : "");
    CHECK(p.has_rolling && e.has_rolling, "rolling coefficients read");
    CHECK_NEAR(p.fnomin, 4000.0, 0, "FNOMIN");
    CHECK_NEAR(p.unloaded_radius, 0.3135, 0, "UNLOADED_RADIUS");
    CHECK_NEAR(e.inflpres, 270000.0, 0, "INFLPRES");
    CHECK_NEAR(p.pky1, -16.0, 0, "PKY1");
    CHECK_NEAR(p.qsy8, -0.40, 0, "QSY8");
    if (!load_ok(GOOD_DIR "/passenger_mm_kn_kpa.tir", &mm)) return;
    CHECK_REL(mm.unloaded_radius, p.unloaded_radius, 1e-12, "mm -> m");
    CHECK_REL(mm.fnomin, p.fnomin, 1e-12, "kN -> N");
    CHECK_REL(mm.nompres, p.nompres, 1e-12, "kPa -> Pa");
    CHECK_REL(mm.longvl, p.longvl, 1e-12, "mm/ms -> m/s");
    CHECK_REL(mm.vertical_stiffness, p.vertical_stiffness, 1e-12, "kN/mm -> N/m");
    double worst = 0.0;
    for (double k = -0.3; k <= 0.3; k += 0.05)
        for (double a = -0.2; a <= 0.2; a += 0.04) {
            tvsim_tire_force f1 = tvsim_mf_forces(&p, k, a, 0.0, 3000.0, 1.0);
            tvsim_tire_force f2 = tvsim_mf_forces(&mm, k, a, 0.0, 3000.0, 1.0);
            worst = fmax(worst, fmax(fabs(f1.fx - f2.fx), fabs(f1.fy - f2.fy)));
        }
    CHECK(worst < 1e-6, "same tyre in other units: forces differ by %g N", worst);
    if (!load_ok(GOOD_DIR "/mf52_pac2002.tir", &v52)) return;
    CHECK(v52.version == TVSIM_MF_52, "FITTYP 6 is MF 5.2");
    CHECK(v52.n_defaulted == 1 && strcmp(v52.defaulted[0], "LMUV") == 0,
          "5.2 file: only LMUV defaulted, 6.1-only keywords not listed (%d)", v52.n_defaulted);
    /* The minimal file: the optional keywords of 6.1 are listed, rolling is not. */
    tvsim_mf_tire t;
    tvsim_error err;
    int rc = tvsim_tir_parse(minimal, strlen(minimal), "minimal.tir", &t, &err);
    CHECK(rc == TVSIM_OK, "minimal file: %s", err.message);
    int has_pdx2 = 0, has_qsy = 0, has_inflpres = 0;
    for (int i = 0; i < t.n_defaulted; i++) {
        has_pdx2 |= strcmp(t.defaulted[i], "PDX2") == 0;
        has_qsy |= strncmp(t.defaulted[i], "QSY", 3) == 0;
        has_inflpres |= strcmp(t.defaulted[i], "INFLPRES") == 0;
    }
    CHECK(has_pdx2 && has_inflpres && !has_qsy, "minimal: PDX2, INFLPRES listed, QSY* not");
    CHECK(!t.has_rolling && tvsim_mf_rolling_moment(&t, 4000, 0, 10, 0) == 0.0,
          "no QSY1: no rolling moment from the tyre");
    CHECK(t.inflpres == t.nompres, "INFLPRES defaults to NOMPRES");
    /* 21 is also MF 5.2. */
    char buf[sizeof minimal + 8];
    snprintf(buf, sizeof buf, "%s", minimal);
    memcpy(strstr(buf, "61"), "21", 2);
    rc = tvsim_tir_parse(buf, strlen(buf), "fittyp21.tir", &t, &err);
    CHECK(rc == TVSIM_OK && t.version == TVSIM_MF_52, "FITTYP 21: %s", err.message);
    /* Comments, CRLF, quotes with $ and ! inside, lower-case keywords. */
    static const char odd[] =
        "$ header\r\n[mdi_header]\r\nFILE_TYPE = 'tir$!'  ! trailing\r\n[MODEL]\r\n"
        "fittyp = 62$no space\r\n[DIMENSION]\r\nUNLOADED_RADIUS=0.31\r\n[VERTICAL]\r\n"
        "FNOMIN = 4.5e3 ! N\r\n[LONGITUDINAL_COEFFICIENTS]\r\nPCX1 = 1.6\r\nPDX1 = 1.1\r\n"
        "PKX1 = 20\r\n[LATERAL_COEFFICIENTS]\r\nPCY1 = +1.3\r\nPDY1 = 1.\r\nPKY1 = -15\r\n"
        "PKY2 = .17E1\r\n[SHAPE]\r\n{radial width}\r\n 1.0 0.0\r\n";
    rc = tvsim_tir_parse(odd, strlen(odd), "odd.tir", &t, &err);
    CHECK(rc == TVSIM_OK, "odd but valid file: %s", err.message);
    CHECK(t.version == TVSIM_MF_62 && t.fnomin == 4500.0 && t.pky2 == 1.7 && t.pdy1 == 1.0,
          "odd file values");
}

static void limits_and_garbage(void)
{
    tvsim_mf_tire t;
    tvsim_error err;
    /* Over the size limit, by length. */
    size_t big = TVSIM_TIR_MAX_BYTES + 1;
    char *text = malloc(big);
    memset(text, '$', big);
    int rc = tvsim_tir_parse(text, big, "big.tir", &t, &err);
    CHECK(rc == TVSIM_ESCENARIO && strstr(err.message, "larger than"), "size limit: %s",
          err.message);
    free(text);
    CHECK(tvsim_tir_parse(NULL, 0, NULL, &t, &err) == TVSIM_ESCENARIO &&
              strstr(err.message, "FITTYP"),
          "empty text: %s", err.message);
    CHECK(tvsim_tir_load("/nonexistent/x.tir", &t, &err) == TVSIM_EIO, "missing file");
    /* Every prefix and many byte mutations of a real file: OK or a clean error. */
    size_t len = 0;
    char *src = tu_read_file(PASSENGER, &len);
    CHECK(src != NULL, "read passenger");
    if (!src) return;
    int clean = 1;
    for (size_t n = 0; n <= len; n += 7) {
        rc = tvsim_tir_parse(src, n, "prefix.tir", &t, &err);
        if (rc != TVSIM_OK && (rc != TVSIM_ESCENARIO || !err.message[0])) clean = 0;
    }
    char *mut = malloc(len);
    unsigned seed = 12345u;
    static const char bytes[] = "=[]$!'\"\n\r\t -+.eE0123456789xX\001\377";
    for (int i = 0; i < 3000; i++) {
        memcpy(mut, src, len);
        for (int j = 0; j < 1 + i % 4; j++) {
            seed = seed * 1103515245u + 12345u;
            size_t at = (seed >> 8) % len;
            seed = seed * 1103515245u + 12345u;
            mut[at] = bytes[(seed >> 8) % (sizeof bytes - 1)];
        }
        rc = tvsim_tir_parse(mut, len, "mutant.tir", &t, &err);
        if (rc != TVSIM_OK && (rc != TVSIM_ESCENARIO || !err.message[0])) clean = 0;
        if (rc == TVSIM_OK) {
            tvsim_tire_force f = tvsim_mf_forces(&t, 0.1, 0.05, 0.0, 4000.0, 1.0);
            (void)f; /* evaluating an accepted mutant must not crash */
        }
    }
    CHECK(clean, "prefixes and mutations give OK or a clean error");
    free(mut);
    free(src);
}

/* d F / d x by central differences. */
static double slope(const tvsim_mf_tire *t, int lateral, double x0, double fz)
{
    double h = 1e-6;
    tvsim_tire_force a = lateral ? tvsim_mf_forces_pure(t, 0, x0 - h, 0, fz, 1)
                                 : tvsim_mf_forces_pure(t, x0 - h, 0, 0, fz, 1);
    tvsim_tire_force b = lateral ? tvsim_mf_forces_pure(t, 0, x0 + h, 0, fz, 1)
                                 : tvsim_mf_forces_pure(t, x0 + h, 0, 0, fz, 1);
    return lateral ? (b.fy - a.fy) / (2 * h) : (b.fx - a.fx) / (2 * h);
}

static void fit_properties(const char *path)
{
    tvsim_mf_tire t;
    if (!load_ok(path, &t)) return;
    const char *name = strrchr(path, '/') + 1;
    double fz0 = t.fnomin * t.lfzo;
    double dpi = t.version == TVSIM_MF_52 ? 0.0 : (t.inflpres - t.nompres) / t.nompres;
    for (double fz = 0.5 * t.fnomin; fz <= 1.51 * t.fnomin; fz += 0.25 * t.fnomin) {
        double dfz = (fz - fz0) / fz0;
        double kxk, kya;
        tvsim_mf_slip_stiffness(&t, fz, 0.0, &kxk, &kya);
        /* The slope at the curve's centre (kappa = -S_Hx) is B C D = K_xk. */
        double shx = (t.phx1 + t.phx2 * dfz) * t.lhx;
        CHECK_REL(slope(&t, 0, -shx, fz), kxk, 1e-4, "dFx/dkappa = Kxk");
        /* F_y against alpha: K_ya / cos^2 at the centre alpha = atan(-S_Hy). */
        double shy = (t.phy1 + t.phy2 * dfz) * t.lhy; /* camber 0 */
        double a0 = atan(-shy);
        CHECK_REL(slope(&t, 1, a0, fz) * cos(a0) * cos(a0), kya, 1e-4, "dFy/dalpha = Kya");
        CHECK(kya < 0 && tvsim_mf_forces(&t, 0, 0.05, 0, fz, 1).fy < 0,
              "%s: PKY1 < 0: positive alpha gives negative F_y", name);
    }
    /* Peak force = D + S_V at F_NOMIN: mu F_z with the pressure factor. */
    double fz = t.fnomin;
    double dfz = (fz - fz0) / fz0;
    double mux = (t.pdx1 + t.pdx2 * dfz) * (1 + t.ppx3 * dpi + t.ppx4 * dpi * dpi) * t.lmux;
    double muy = (t.pdy1 + t.pdy2 * dfz) * (1 + t.ppy3 * dpi + t.ppy4 * dpi * dpi) * t.lmuy;
    double px = 0, py = 0, ny = 0;
    for (int i = 1; i <= 6000; i++) {
        double s = i * 1e-4;
        px = fmax(px, tvsim_mf_forces_pure(&t, s, 0, 0, fz, 1).fx);
        py = fmax(py, fabs(tvsim_mf_forces_pure(&t, 0, s, 0, fz, 1).fy));
        ny = fmax(ny, fabs(tvsim_mf_forces_pure(&t, 0, -s, 0, fz, 1).fy));
    }
    double svx = fz * (t.pvx1 + t.pvx2 * dfz) * t.lvx * t.lmux;
    CHECK_REL(px, mux * fz + svx, 2e-3, "peak Fx = mu_x Fz at FNOMIN");
    CHECK_REL(0.5 * (py + ny), muy * fz, 2e-2, "peak |Fy| = mu_y Fz at FNOMIN (both sides)");
    /* Road friction halves the peak. */
    double px_half = 0;
    for (int i = 1; i <= 6000; i++)
        px_half = fmax(px_half, tvsim_mf_forces_pure(&t, i * 1e-4, 0, 0, fz, 0.5).fx);
    CHECK_REL(px_half, 0.5 * mux * fz + svx * (t.version == TVSIM_MF_52 ? 0.5 : 0.5 * 10 / 5.5),
              3e-3, "road mu 0.5 halves the peak");
    /* Combined slip: equal to pure slip on the axes, smaller off them. */
    int axes = 1, reduced = 1;
    for (int i = -12; i <= 12; i++)
        for (int j = -12; j <= 12; j++) {
            double k = i * 0.025, a = j * 0.02;
            tvsim_tire_force c = tvsim_mf_forces(&t, k, a, 0, fz, 1);
            tvsim_tire_force p = tvsim_mf_forces_pure(&t, k, a, 0, fz, 1);
            if (j == 0 && c.fx != p.fx) axes = 0;
            if (i == 0 && c.fy != p.fy) axes = 0;
            if (abs(i) >= 2 && abs(j) >= 3 && (fabs(c.fx) > fabs(p.fx) || fabs(c.fy) > fabs(p.fy)))
                reduced = 0;
        }
    CHECK(axes, "%s: combined = pure on the axes", name);
    CHECK(reduced, "%s: combined slip reduces both forces", name);
    CHECK(tvsim_mf_forces(&t, 0.1, 0.1, 0, 0.0, 1).fx == 0.0, "no load, no force");
    /* Rolling moment at F_NOMIN, standstill, no F_x: F_z0 R0 QSY1 (p/p0)^QSY8. */
    if (t.has_rolling) {
        double p = t.version == TVSIM_MF_52 ? 1.0 : pow(t.inflpres / t.nompres, t.qsy8);
        CHECK_REL(tvsim_mf_rolling_moment(&t, t.fnomin, 0, 0, 0),
                  t.fnomin * t.unloaded_radius * t.qsy1 * p * t.lmy, 1e-12, "My at rest");
    }
}

static void pressure_and_versions(void)
{
    tvsim_mf_tire t;
    if (!load_ok(PASSENGER, &t)) return;
    double k0, y0, k1, y1;
    tvsim_mf_slip_stiffness(&t, t.fnomin, 0, &k0, &y0);
    tvsim_mf_tire hi = t;
    hi.inflpres = 1.2 * t.nompres; /* dp_i = 0.2 */
    tvsim_mf_slip_stiffness(&hi, t.fnomin, 0, &k1, &y1);
    CHECK_REL(k1 / k0, 1 + t.ppx1 * 0.2 + t.ppx2 * 0.04, 1e-12, "Kxk pressure factor (PPX1/2)");
    CHECK(fabs(y1 - y0) > 1e-3 * fabs(y0), "Kya depends on pressure (PPY1/2)");
    /* MF 6.1 with the 6.1-only terms at their neutral values = MF 5.2. */
    tvsim_mf_tire a = t;
    a.inflpres = a.nompres;
    a.pky4 = 2.0;
    a.pky5 = a.pey5 = a.pky6 = a.pky7 = a.rbx3 = a.rby4 = 0.0;
    tvsim_mf_tire b = a;
    b.version = TVSIM_MF_52;
    double worst = 0;
    for (double k = -0.25; k <= 0.25; k += 0.05)
        for (double al = -0.2; al <= 0.2; al += 0.05) {
            tvsim_tire_force fa = tvsim_mf_forces(&a, k, al, 0, 5000, 1);
            tvsim_tire_force fb = tvsim_mf_forces(&b, k, al, 0, 5000, 1);
            worst = fmax(worst, fmax(fabs(fa.fx - fb.fx), fabs(fa.fy - fb.fy)));
        }
    CHECK(worst < 1e-9, "MF 5.2 = MF 6.1 at camber 0 without the 6.1 terms (%g N)", worst);
    /* The camber terms are there: a camber changes F_y at zero slip. */
    CHECK(fabs(tvsim_mf_forces(&t, 0, 0, 0.03, 4000, 1).fy -
               tvsim_mf_forces(&t, 0, 0, 0.0, 4000, 1).fy) > 10.0,
          "camber thrust present");
}

/* A scenario document with the passenger tyre's text inline; the caller frees it. */
/* trim: driver.initial_trim (docs/scenario.md "Initial state"). */
static char *scenario_with_tir(const char *tir, const char *extra_tire_key, double speed,
                               double steer, double drag, int trim)
{
    cJSON *doc = cJSON_CreateObject();
    cJSON_AddNumberToObject(doc, "duration", 2);
    cJSON *solver = cJSON_AddObjectToObject(doc, "solver");
    cJSON_AddNumberToObject(solver, "rtol", 1e-8);
    cJSON_AddNumberToObject(solver, "atol", 1e-8);
    cJSON *v = cJSON_AddObjectToObject(doc, "vehicle");
    cJSON_AddStringToObject(v, "preset", "generic_sedan");
    cJSON_AddNumberToObject(v, "drag_area", drag);
    cJSON_AddNumberToObject(v, "mass", 1500);
    cJSON_AddNumberToObject(v, "front_weight_fraction", 0.55);
    cJSON *t = cJSON_AddObjectToObject(v, "tire");
    cJSON_AddStringToObject(t, "model", "mf_tir");
    if (tir) cJSON_AddStringToObject(t, "tir", tir);
    if (extra_tire_key) cJSON_AddStringToObject(t, extra_tire_key, "x.tir");
    cJSON *d = cJSON_AddObjectToObject(doc, "driver");
    cJSON_AddNumberToObject(d, "initial_speed", speed);
    cJSON_AddBoolToObject(d, "initial_trim", trim);
    cJSON *st = cJSON_AddArrayToObject(d, "steer");
    double pts[3][2] = {{0, 0}, {0.5, 0}, {0.6, steer}};
    for (int i = 0; i < 3; i++)
        cJSON_AddItemToArray(st, cJSON_CreateDoubleArray(pts[i], 2));
    char *text = cJSON_PrintUnformatted(doc);
    cJSON_Delete(doc);
    return text;
}

static void in_a_scenario(void)
{
    size_t len = 0;
    char *tir = tu_read_file(PASSENGER, &len);
    tvsim_mf_tire mf;
    if (!tir || !load_ok(PASSENGER, &mf)) return;
    /* Runs, turns left for a left steer, energy balance closes. */
    char *json = scenario_with_tir(tir, NULL, 20.0, 0.04, 0.6, 1);
    tu_run r = tu_run_json(json);
    free(json);
    CHECK(r.status == TVSIM_OK, "mf_tir scenario runs");
    CHECK(tu_last(&r, "yaw_rate") > 0.1 && tu_last(&r, "ay") > 2.0,
          "left steer turns left: yaw rate %g, ay %g", tu_last(&r, "yaw_rate"), tu_last(&r, "ay"));
    CHECK(tu_last(&r, "fy_fl") > 0, "front-left tyre pushes left (ISO-W -> body axes)");
    tvsim_energy e;
    tvsim_session_energy(r.session, &e);
    double scale = fabs(e.work) + fabs(e.dissipated) + fabs(e.kinetic0);
    double err = (e.kinetic - e.kinetic0) - (e.work - e.dissipated);
    CHECK(fabs(err) <= 1e-5 * scale, "energy balance with .tir tyres: %g J of %g J", err, scale);
    tu_free(&r);
    /* Radius and rolling moment from the file: straight, no drag, at t = 0,
     * free rolling (a trimmed wheel has the slip that carries M_y). */
    json = scenario_with_tir(tir, NULL, 10.0, 0.0, 0.0, 0);
    r = tu_run_json(json);
    free(json);
    double omega = 10.0 / mf.unloaded_radius;
    CHECK_REL(tu_at(&r, "omega_fl", 0.0), omega, 1e-9, "wheel speed v / UNLOADED_RADIUS");
    /* 1500 kg, 55 % front: M_y per wheel from QSY1, QSY3, QSY7, QSY8 at its static load. */
    double fr = 0.55;
    double g = 9.80665, m = 1500.0, p_roll = 0.0;
    double loads[4] = {m * g * fr / 2, m * g * fr / 2, m * g * (1 - fr) / 2, m * g * (1 - fr) / 2};
    for (int i = 0; i < 4; i++) {
        double my = mf.fnomin * mf.unloaded_radius * (mf.qsy1 + mf.qsy3 * 10.0 / mf.longvl) *
                    pow(loads[i] / mf.fnomin, mf.qsy7) * pow(mf.inflpres / mf.nompres, mf.qsy8);
        p_roll += my * omega * tanh(omega / 0.5);
    }
    CHECK_REL(tu_at(&r, "power_rolling", 0.0), p_roll, 2e-3, "rolling power from QSY*");
    tu_free(&r);
    /* Errors: path, and line and keyword inside the text. */
    struct {
        const char *tir, *extra, *path, *want;
    } bad[] = {
        {"[MODEL]\nFITTYP = 61\nPDY1 = abc\n", NULL, "/vehicle/tire/tir",
         "/vehicle/tire/tir: tir:3: PDY1: not a number"},
        {NULL, NULL, "/vehicle/tire/model", "needs \"tir\""},
        {tir, "tir_file", "/vehicle/tire/tir", "not both"},
        {NULL, "tir_file", "/vehicle/tire/tir_file", "read only by the command line"},
    };
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        json = scenario_with_tir(bad[i].tir, bad[i].extra, 10.0, 0.0, 0.0, 1);
        tvsim_error e2;
        tvsim_scenario *s2 = NULL;
        int rc = tvsim_scenario_parse(json, strlen(json), &s2, &e2);
        CHECK(rc == TVSIM_ESCENARIO && strcmp(e2.path, bad[i].path) == 0 &&
                  strstr(e2.message, bad[i].want),
              "bad case %zu: rc %d path %s message %s", i, rc, e2.path, e2.message);
        tvsim_scenario_free(s2);
        free(json);
    }
    static const char wrong_model[] = "{\"vehicle\": {\"tire\": {\"tir\": \"x\"}}}";
    tvsim_error e3;
    tvsim_scenario *s3 = NULL;
    CHECK(tvsim_scenario_parse(wrong_model, strlen(wrong_model), &s3, &e3) == TVSIM_ESCENARIO &&
              strstr(e3.message, "/vehicle/tire/tir: needs \"model\": \"mf_tir\""),
          "tir without mf_tir: %s", e3.message);
    /* tir_file: relative to the scenario file with tvsim_scenario_load only. */
    const char *rel = TVSIM_SOURCE_DIR "/tests/data/tir_scenarios/tir_file_relative.json";
    tvsim_scenario *s4 = NULL;
    int rc = tvsim_scenario_load(rel, &s4, &e3);
    CHECK(rc == TVSIM_OK, "tir_file relative to the scenario: %s", e3.message);
    if (rc == TVSIM_OK) {
        const tvsim_mf_tire *f = tvsim_scenario_mf_tire(s4, 0), *b = tvsim_scenario_mf_tire(s4, 1);
        CHECK(f && f->version == TVSIM_MF_52 && b && b->version == TVSIM_MF_61 &&
                  f->n_defaulted == 1 && fabs(b->fnomin - 4000.0) < 1e-9,
              "per-axle .tir tyres (PAC2002 front, MF 6.1 in kN rear)");
        tvsim_session *ses = NULL;
        CHECK(tvsim_session_create(s4, &ses, &e3) == TVSIM_OK, "session: %s", e3.message);
        tvsim_session_free(ses);
        tvsim_scenario_free(s4);
    }
    size_t n = 0;
    char *doc = tu_read_file(rel, &n);
    tvsim_scenario *s5 = NULL;
    rc = doc ? tvsim_scenario_parse(doc, n, &s5, &e3) : -1;
    CHECK(rc == TVSIM_ESCENARIO && strcmp(e3.path, "/vehicle/tire_front/tir_file") == 0,
          "the same document as text: tir_file refused (%s)", e3.message);
    free(doc);
    CHECK(tvsim_scenario_mf_tire(NULL, 0) == NULL, "no scenario, no tyre");
    free(tir);
}

int main(void)
{
    bad_corpus();
    good_files();
    limits_and_garbage();
    fit_properties(PASSENGER);
    fit_properties(EV);
    fit_properties(GOOD_DIR "/mf52_pac2002.tir");
    pressure_and_versions();
    in_a_scenario();
    return tu_finish();
}
