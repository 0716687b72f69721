/* `tvsim fmu SCENARIO.json -o NAME.fmu`: an FMI 2.0 Co-Simulation FMU of one
 * scenario (docs/outputs.md, "FMU"): modelDescription.xml, the FMU library
 * (fmu/, built into this binary) and resources/scenario.json, in a stored zip. */
#include <ctype.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cmd_common.h"
#include "fmu_layout.h"
#include "out.h"
#include "tvsim/tvsim.h"

int tvsim__fmu_main(int argc, char **argv);

/* The FMU library and the libcjson it needs, embedded by fmu/CMakeLists.txt
 * (weak: a build without FMU support links without them). */
extern const unsigned char tvsim__fmu_so_start[] __attribute__((weak));
extern const unsigned char tvsim__fmu_so_end[] __attribute__((weak));
extern const unsigned char tvsim__fmu_cjson_start[] __attribute__((weak));
extern const unsigned char tvsim__fmu_cjson_end[] __attribute__((weak));
extern const char tvsim__fmu_cjson_soname[] __attribute__((weak));

typedef struct xbuf {
    char *data;
    size_t len, cap;
    int oom;
} xbuf;

static void xadd(xbuf *b, const char *s, size_t n)
{
    if (b->oom) return;
    if (b->len + n + 1 > b->cap) {
        size_t cap = b->cap ? b->cap : 4096;
        while (cap < b->len + n + 1)
            cap *= 2;
        char *d = realloc(b->data, cap);
        if (!d) {
            b->oom = 1;
            return;
        }
        b->data = d;
        b->cap = cap;
    }
    memcpy(b->data + b->len, s, n);
    b->len += n;
    b->data[b->len] = '\0';
}

static void xprintf(xbuf *b, const char *fmt, ...) __attribute__((format(printf, 2, 3)));

static void xprintf(xbuf *b, const char *fmt, ...)
{
    char tmp[2048];
    va_list ap;
    va_start(ap, fmt);
    int n = vsnprintf(tmp, sizeof tmp, fmt, ap);
    va_end(ap);
    if (n > 0) xadd(b, tmp, (size_t)n < sizeof tmp ? (size_t)n : sizeof tmp - 1);
}

#define XS(b, lit) xadd(b, lit, sizeof lit - 1)

/* Text for an XML attribute value. */
static void xattr(xbuf *b, const char *s)
{
    for (const char *p = s ? s : ""; *p; p++) {
        switch (*p) {
        case '&':
            XS(b, "&amp;");
            break;
        case '<':
            XS(b, "&lt;");
            break;
        case '>':
            XS(b, "&gt;");
            break;
        case '"':
            XS(b, "&quot;");
            break;
        case '\n':
            XS(b, "&#10;");
            break;
        default:
            if ((unsigned char)*p >= 0x20 || *p == '\t') xadd(b, p, 1);
        }
    }
}

static void xnum(xbuf *b, double v)
{
    char num[32];
    tvsim_format_double(num, sizeof num, v);
    xadd(b, num, strlen(num));
}

/* SI base-unit exponents of a unit such as "N*m", "rad/s", "m/s^2", "1"
 * (FMI 2.0 §2.2.2 BaseUnit: kg, m, s, A, K, mol, cd, rad). Returns 0 when
 * every factor is known. */
enum { KG, M, S, A, K, MOL, CD, RAD, N_BASE };
static const char *const base_names[N_BASE] = {"kg", "m", "s", "A", "K", "mol", "cd", "rad"};

static int unit_exponents(const char *unit, int e[N_BASE])
{
    static const struct {
        const char *sym;
        int e[N_BASE];
    } known[] = {
        {"kg", {1, 0, 0, 0, 0, 0, 0, 0}},  {"m", {0, 1, 0, 0, 0, 0, 0, 0}},
        {"s", {0, 0, 1, 0, 0, 0, 0, 0}},   {"A", {0, 0, 0, 1, 0, 0, 0, 0}},
        {"K", {0, 0, 0, 0, 1, 0, 0, 0}},   {"mol", {0, 0, 0, 0, 0, 1, 0, 0}},
        {"cd", {0, 0, 0, 0, 0, 0, 1, 0}},  {"rad", {0, 0, 0, 0, 0, 0, 0, 1}},
        {"N", {1, 1, -2, 0, 0, 0, 0, 0}},  {"J", {1, 2, -2, 0, 0, 0, 0, 0}},
        {"W", {1, 2, -3, 0, 0, 0, 0, 0}},  {"Pa", {1, -1, -2, 0, 0, 0, 0, 0}},
        {"V", {1, 2, -3, -1, 0, 0, 0, 0}}, {"Hz", {0, 0, -1, 0, 0, 0, 0, 0}},
        {"1", {0, 0, 0, 0, 0, 0, 0, 0}},
    };
    memset(e, 0, sizeof(int) * N_BASE);
    int sign = 1;
    const char *p = unit;
    if (!*p) return -1;
    while (*p) {
        char sym[16];
        size_t n = 0;
        while (*p && *p != '*' && *p != '/' && *p != '^' && n + 1 < sizeof sym)
            sym[n++] = *p++;
        sym[n] = '\0';
        int power = 1;
        if (*p == '^') {
            char *end;
            power = (int)strtol(p + 1, &end, 10);
            if (end == p + 1) return -1;
            p = end;
        }
        size_t k = 0;
        for (; k < sizeof known / sizeof known[0]; k++)
            if (strcmp(known[k].sym, sym) == 0) break;
        if (k == sizeof known / sizeof known[0]) return -1;
        for (int i = 0; i < N_BASE; i++)
            e[i] += sign * power * known[k].e[i];
        if (*p == '*') sign = 1;
        if (*p == '/') sign = -1;
        if (*p) p++;
    }
    return 0;
}

static void model_identifier(const char *out, char *buf, size_t size)
{
    const char *base = strrchr(out, '/');
    base = base ? base + 1 : out;
    size_t n = 0;
    if (!isalpha((unsigned char)base[0]) && base[0] != '_') buf[n++] = 'm';
    for (const char *p = base; *p && n + 1 < size; p++) {
        if (strcmp(p, ".fmu") == 0) break;
        unsigned char c = (unsigned char)*p;
        buf[n++] = (char)(c < 128 && (isalnum(c) || c == '_') ? c : '_');
    }
    buf[n] = '\0';
}

static char *model_description(const tvsim_scenario *sc, tvsim_session *s, const char *id,
                               const char *guid)
{
    xbuf b = {0};
    size_t n_in = tvsim__fmu_n_inputs(s), n_out = tvsim__fmu_n_outputs(s);
    XS(&b, "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    XS(&b, "<fmiModelDescription fmiVersion=\"2.0\" modelName=\"");
    xattr(&b, tvsim_scenario_name(sc));
    xprintf(&b, "\" guid=\"%s\"\n  description=\"TVSim %s scenario ", guid,
            tvsim_scenario_mode(sc));
    xattr(&b, tvsim_scenario_name(sc));
    xprintf(&b,
            "\" generationTool=\"TVSim %s\" variableNamingConvention=\"flat\""
            " numberOfEventIndicators=\"0\">\n",
            tvsim_version());
    xprintf(&b,
            "  <CoSimulation modelIdentifier=\"%s\" needsExecutionTool=\"false\""
            " canHandleVariableCommunicationStepSize=\"true\" canInterpolateInputs=\"false\""
            " maxOutputDerivativeOrder=\"0\" canRunAsynchronuously=\"false\""
            " canBeInstantiatedOnlyOncePerProcess=\"false\""
            " canNotUseMemoryManagementFunctions=\"true\" canGetAndSetFMUstate=\"false\""
            " canSerializeFMUstate=\"false\" providesDirectionalDerivative=\"false\"/>\n",
            id);
    /* Every unit once, with its SI base-unit exponents where we know them. */
    size_t n_units = 0, cap = n_in + n_out + 1;
    const char **units = malloc(sizeof(char *) * cap);
    for (size_t v = 0; units && v < n_in + n_out; v++) {
        const char *u = NULL;
        if (v < n_in)
            tvsim_session_input_info(s, v, &u, NULL, NULL, NULL);
        else
            u = tvsim_session_channel_unit(s, v - n_in + 1);
        if (!u || !*u) continue;
        int seen = 0;
        for (size_t k = 0; k < n_units && !seen; k++)
            seen = strcmp(units[k], u) == 0;
        if (!seen) units[n_units++] = u;
    }
    XS(&b, "  <UnitDefinitions>\n");
    for (size_t k = 0; units && k < n_units; k++) {
        int e[N_BASE];
        XS(&b, "    <Unit name=\"");
        xattr(&b, units[k]);
        if (unit_exponents(units[k], e) != 0) {
            XS(&b, "\"/>\n");
            continue;
        }
        XS(&b, "\"><BaseUnit");
        for (int i = 0; i < N_BASE; i++)
            if (e[i]) xprintf(&b, " %s=\"%d\"", base_names[i], e[i]);
        XS(&b, "/></Unit>\n");
    }
    XS(&b, "  </UnitDefinitions>\n");
    free(units);
    double rate = tvsim_session_sample_rate(s);
    xprintf(&b, "  <DefaultExperiment startTime=\"0\" stopTime=\"");
    xnum(&b, tvsim_scenario_duration(sc));
    xprintf(&b, "\" stepSize=\"");
    xnum(&b, rate > 0 ? 1.0 / rate : 0.01);
    XS(&b, "\"/>\n  <ModelVariables>\n");
    unsigned vr = 0;
    for (size_t i = 0; i < n_in; i++, vr++) {
        const char *u = "";
        double lo = 0, hi = 0, v0 = 0;
        tvsim_session_input_info(s, i, &u, &lo, &hi, &v0);
        xprintf(&b, "    <!-- index %u -->\n    <ScalarVariable name=\"%s", vr + 1,
                TVSIM__FMU_INPUT_PREFIX);
        xattr(&b, tvsim_session_input_name(s, i));
        xprintf(&b,
                "\" valueReference=\"%u\" causality=\"input\" variability=\"continuous\""
                " description=\"session input; held over each step once set\">\n"
                "      <Real unit=\"",
                vr);
        xattr(&b, u);
        XS(&b, "\" min=\"");
        xnum(&b, lo);
        XS(&b, "\" max=\"");
        xnum(&b, hi);
        XS(&b, "\" start=\"");
        xnum(&b, v0);
        XS(&b, "\"/>\n    </ScalarVariable>\n");
    }
    for (size_t c = 1; c <= n_out; c++, vr++) {
        xprintf(&b, "    <!-- index %u -->\n    <ScalarVariable name=\"", vr + 1);
        xattr(&b, tvsim_session_channel_name(s, c));
        xprintf(&b,
                "\" valueReference=\"%u\" causality=\"output\" variability=\"continuous\""
                " initial=\"calculated\">\n      <Real unit=\"",
                vr);
        xattr(&b, tvsim_session_channel_unit(s, c));
        XS(&b, "\"/>\n    </ScalarVariable>\n");
    }
    for (size_t i = 0; i < n_in; i++, vr++) {
        const char *u = "";
        double lo = 0, hi = 0, v0 = 0;
        tvsim_session_input_info(s, i, &u, &lo, &hi, &v0);
        xprintf(&b, "    <!-- index %u -->\n    <ScalarVariable name=\"%s", vr + 1,
                TVSIM__FMU_PARAM_PREFIX);
        xattr(&b, tvsim_session_input_name(s, i));
        xprintf(&b,
                "\" valueReference=\"%u\" causality=\"parameter\" variability=\"fixed\""
                " initial=\"exact\" description=\"value of input ",
                vr);
        xattr(&b, tvsim_session_input_name(s, i));
        XS(&b, " from t = 0\">\n      <Real unit=\"");
        xattr(&b, u);
        XS(&b, "\" min=\"");
        xnum(&b, lo);
        XS(&b, "\" max=\"");
        xnum(&b, hi);
        XS(&b, "\" start=\"");
        xnum(&b, v0);
        XS(&b, "\"/>\n    </ScalarVariable>\n");
    }
    XS(&b, "  </ModelVariables>\n  <ModelStructure>\n    <Outputs>\n");
    for (size_t c = 0; c < n_out; c++)
        xprintf(&b, "      <Unknown index=\"%zu\"/>\n", n_in + c + 1);
    XS(&b, "    </Outputs>\n    <InitialUnknowns>\n");
    for (size_t c = 0; c < n_out; c++)
        xprintf(&b, "      <Unknown index=\"%zu\"/>\n", n_in + c + 1);
    XS(&b, "    </InitialUnknowns>\n  </ModelStructure>\n</fmiModelDescription>\n");
    if (b.oom) {
        free(b.data);
        return NULL;
    }
    return b.data;
}

static char *read_all(const char *path, size_t *len)
{
    FILE *f = fopen(path, "rb");
    if (!f) return NULL;
    char *t = NULL;
    long size = -1;
    if (fseek(f, 0, SEEK_END) == 0) size = ftell(f);
    if (size >= 0 && size <= (long)TVSIM_MAX_DOCUMENT_BYTES && fseek(f, 0, SEEK_SET) == 0)
        t = malloc((size_t)size + 1);
    if (t && fread(t, 1, (size_t)size, f) != (size_t)size) {
        free(t);
        t = NULL;
    }
    fclose(f);
    if (t) {
        t[size] = '\0';
        *len = (size_t)size;
    }
    return t;
}

static const char HELP_FMU[] =
    "usage: tvsim fmu SCENARIO.json -o NAME.fmu\n"
    "\n"
    "Export the scenario as an FMI 2.0 Co-Simulation FMU (linux64): the session's\n"
    "live inputs are the FMU's inputs, its channels the outputs; the scenario is\n"
    "inside the FMU (docs/outputs.md).\n"
    "\n"
    "  -o, --out FILE   the .fmu to write\n"
    "  -h, --help       this help\n"
    "\n"
    "examples:\n"
    "  tvsim fmu scenarios/hirano_r60_40kmh_yaw.json -o HiranoYaw.fmu\n"
    "  tvsim fmu my_car.json --out=Car.fmu\n";

int tvsim__fmu_main(int argc, char **argv)
{
    const char *scenario = NULL, *out = NULL;
    static const struct option longopts[] = {{"out", required_argument, NULL, 'o'},
                                             {"help", no_argument, NULL, 'h'},
                                             {NULL, 0, NULL, 0}};
    tvsim__cli_reset();
    int c;
    while ((c = tvsim__cli_next("fmu", argc, argv, "o:h", longopts)) != -1) {
        if (c == 'o') {
            out = optarg;
        } else if (c == 'h') {
            fputs(HELP_FMU, stdout);
            return 0;
        } else {
            return 2;
        }
    }
    for (int i = optind; i < argc; i++) {
        if (!scenario) {
            scenario = argv[i];
        } else {
            fprintf(stderr, "tvsim fmu: unexpected argument \"%s\"\n", argv[i]);
            return 2;
        }
    }
    if (!scenario || !out) {
        fprintf(stderr, "usage: tvsim fmu SCENARIO.json -o NAME.fmu   (tvsim fmu --help)\n");
        return 2;
    }
    if (!tvsim__fmu_so_start || !tvsim__fmu_so_end || !tvsim__fmu_cjson_start) {
        fprintf(stderr, "tvsim: fmu: this build has no FMU export (configured without it)\n");
        return 2;
    }
    char id[128];
    model_identifier(out, id, sizeof id);
    if (!id[0]) {
        fprintf(stderr, "tvsim: fmu: %s: no model identifier in the file name\n", out);
        return 2;
    }
    size_t len = 0;
    char *text = read_all(scenario, &len);
    if (!text) {
        fprintf(stderr, "tvsim: %s: cannot read the file\n", scenario);
        return 2;
    }
    tvsim_scenario *sc = NULL;
    tvsim_session *s = NULL;
    tvsim_error err = {0};
    int rc = tvsim_scenario_parse(text, len, &sc, &err);
    if (rc == TVSIM_OK) rc = tvsim_session_create(sc, &s, &err);
    if (rc != TVSIM_OK) {
        fprintf(stderr, "tvsim: %s: %s\n", scenario, err.message[0] ? err.message : "invalid");
        tvsim_scenario_free(sc);
        free(text);
        return 2;
    }
    char guid[64];
    tvsim__fmu_guid(text, len, guid, sizeof guid);
    char *md = model_description(sc, s, id, guid);
    char so_name[200];
    snprintf(so_name, sizeof so_name, "binaries/linux64/%s.so", id);
    char cjson_name[200];
    snprintf(cjson_name, sizeof cjson_name, "binaries/linux64/%s", tvsim__fmu_cjson_soname);
    tvsim__zip_entry entries[] = {
        {"modelDescription.xml", md, md ? strlen(md) : 0, 0},
        {so_name, tvsim__fmu_so_start, (size_t)(tvsim__fmu_so_end - tvsim__fmu_so_start), 1},
        {cjson_name, tvsim__fmu_cjson_start,
         (size_t)(tvsim__fmu_cjson_end - tvsim__fmu_cjson_start), 1},
        {"resources/scenario.json", text, len, 0},
    };
    char msg[300];
    rc = md ? tvsim__zip_write(out, entries, sizeof entries / sizeof entries[0], msg, sizeof msg)
            : TVSIM_ENOMEM;
    if (!md) snprintf(msg, sizeof msg, "out of memory");
    if (rc != TVSIM_OK) fprintf(stderr, "tvsim: fmu: %s\n", msg);
    free(md);
    free(text);
    tvsim_session_free(s);
    tvsim_scenario_free(sc);
    return rc == TVSIM_OK ? 0 : 3;
}
