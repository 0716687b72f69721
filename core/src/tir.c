/* TYDEX/TNO .tir property-file reader (docs/tyres.md "The .tir file").
 *
 * The format: "[SECTION]" lines, "KEYWORD = value" lines whose value is a
 * number or a 'quoted string', and comments from "$" or "!" (outside quotes)
 * to the end of the line. Every line of every section is parsed; the keywords
 * of the table below are kept, everything else is read and ignored (the
 * aligning moment, overturning moment, relaxation, vertical-model and
 * contact-patch data feed no part of the planar model). Numbers with a
 * dimension are converted to SI with the file's [UNITS]. */
#include <ctype.h>
#include <math.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "internal.h"
#include "tvsim/tir.h"

typedef enum dim { D_NONE, D_LENGTH, D_FORCE, D_PRESSURE, D_SPEED, D_STIFFNESS } dim;

enum {
    K_REQ = 1,   /* required: a file without it is an error */
    K_52 = 2,    /* used by MF 5.2 */
    K_6 = 4,     /* used by MF 6.1 / 6.2 */
    K_INFO = 8,  /* kept for information only: not listed when defaulted */
    K_ROLL = 16, /* rolling resistance: listed only when the file has QSY1 */
    K_BOTH = K_52 | K_6
};

typedef struct tir_key {
    const char *name;
    const char *section; /* where the standard puts it (for messages and docs) */
    size_t offset;       /* of the double in tvsim_mf_tire */
    dim dim;
    int flags;
} tir_key;

#define F(field) offsetof(tvsim_mf_tire, field)
#define S_MODEL  "MODEL"
#define S_DIM    "DIMENSION"
#define S_OPER   "OPERATING_CONDITIONS"
#define S_VERT   "VERTICAL"
#define S_SCALE  "SCALING_COEFFICIENTS"
#define S_LONG   "LONGITUDINAL_COEFFICIENTS"
#define S_LAT    "LATERAL_COEFFICIENTS"
#define S_ROLL   "ROLLING_COEFFICIENTS"

/* FITTYP is handled apart (an integer that selects the version). */
static const tir_key keys[] = {
    {"LONGVL", S_MODEL, F(longvl), D_SPEED, K_BOTH},
    {"UNLOADED_RADIUS", S_DIM, F(unloaded_radius), D_LENGTH, K_BOTH | K_REQ},
    {"WIDTH", S_DIM, F(width), D_LENGTH, K_BOTH | K_INFO},
    {"RIM_RADIUS", S_DIM, F(rim_radius), D_LENGTH, K_BOTH | K_INFO},
    {"NOMPRES", S_OPER, F(nompres), D_PRESSURE, K_6},
    {"INFLPRES", S_OPER, F(inflpres), D_PRESSURE, K_6},
    {"FNOMIN", S_VERT, F(fnomin), D_FORCE, K_BOTH | K_REQ},
    {"VERTICAL_STIFFNESS", S_VERT, F(vertical_stiffness), D_STIFFNESS, K_BOTH | K_INFO},
    {"LFZO", S_SCALE, F(lfzo), D_NONE, K_BOTH},
    {"LCX", S_SCALE, F(lcx), D_NONE, K_BOTH},
    {"LMUX", S_SCALE, F(lmux), D_NONE, K_BOTH},
    {"LEX", S_SCALE, F(lex), D_NONE, K_BOTH},
    {"LKX", S_SCALE, F(lkx), D_NONE, K_BOTH},
    {"LHX", S_SCALE, F(lhx), D_NONE, K_BOTH},
    {"LVX", S_SCALE, F(lvx), D_NONE, K_BOTH},
    {"LCY", S_SCALE, F(lcy), D_NONE, K_BOTH},
    {"LMUY", S_SCALE, F(lmuy), D_NONE, K_BOTH},
    {"LEY", S_SCALE, F(ley), D_NONE, K_BOTH},
    {"LKY", S_SCALE, F(lky), D_NONE, K_BOTH},
    {"LKYC", S_SCALE, F(lkyc), D_NONE, K_6},
    {"LHY", S_SCALE, F(lhy), D_NONE, K_BOTH},
    {"LVY", S_SCALE, F(lvy), D_NONE, K_BOTH},
    {"LGAY", S_SCALE, F(lgay), D_NONE, K_52},
    {"LXAL", S_SCALE, F(lxal), D_NONE, K_BOTH},
    {"LYKA", S_SCALE, F(lyka), D_NONE, K_BOTH},
    {"LVYKA", S_SCALE, F(lvyka), D_NONE, K_BOTH},
    {"LMY", S_SCALE, F(lmy), D_NONE, K_BOTH | K_ROLL},
    {"LMUV", S_SCALE, F(lmuv), D_NONE, K_BOTH},
    {"PCX1", S_LONG, F(pcx1), D_NONE, K_BOTH | K_REQ},
    {"PDX1", S_LONG, F(pdx1), D_NONE, K_BOTH | K_REQ},
    {"PDX2", S_LONG, F(pdx2), D_NONE, K_BOTH},
    {"PDX3", S_LONG, F(pdx3), D_NONE, K_BOTH},
    {"PEX1", S_LONG, F(pex1), D_NONE, K_BOTH},
    {"PEX2", S_LONG, F(pex2), D_NONE, K_BOTH},
    {"PEX3", S_LONG, F(pex3), D_NONE, K_BOTH},
    {"PEX4", S_LONG, F(pex4), D_NONE, K_BOTH},
    {"PKX1", S_LONG, F(pkx1), D_NONE, K_BOTH | K_REQ},
    {"PKX2", S_LONG, F(pkx2), D_NONE, K_BOTH},
    {"PKX3", S_LONG, F(pkx3), D_NONE, K_BOTH},
    {"PHX1", S_LONG, F(phx1), D_NONE, K_BOTH},
    {"PHX2", S_LONG, F(phx2), D_NONE, K_BOTH},
    {"PVX1", S_LONG, F(pvx1), D_NONE, K_BOTH},
    {"PVX2", S_LONG, F(pvx2), D_NONE, K_BOTH},
    {"PPX1", S_LONG, F(ppx1), D_NONE, K_6},
    {"PPX2", S_LONG, F(ppx2), D_NONE, K_6},
    {"PPX3", S_LONG, F(ppx3), D_NONE, K_6},
    {"PPX4", S_LONG, F(ppx4), D_NONE, K_6},
    {"RBX1", S_LONG, F(rbx1), D_NONE, K_BOTH},
    {"RBX2", S_LONG, F(rbx2), D_NONE, K_BOTH},
    {"RBX3", S_LONG, F(rbx3), D_NONE, K_6},
    {"RCX1", S_LONG, F(rcx1), D_NONE, K_BOTH},
    {"REX1", S_LONG, F(rex1), D_NONE, K_BOTH},
    {"REX2", S_LONG, F(rex2), D_NONE, K_BOTH},
    {"RHX1", S_LONG, F(rhx1), D_NONE, K_BOTH},
    {"PCY1", S_LAT, F(pcy1), D_NONE, K_BOTH | K_REQ},
    {"PDY1", S_LAT, F(pdy1), D_NONE, K_BOTH | K_REQ},
    {"PDY2", S_LAT, F(pdy2), D_NONE, K_BOTH},
    {"PDY3", S_LAT, F(pdy3), D_NONE, K_BOTH},
    {"PEY1", S_LAT, F(pey1), D_NONE, K_BOTH},
    {"PEY2", S_LAT, F(pey2), D_NONE, K_BOTH},
    {"PEY3", S_LAT, F(pey3), D_NONE, K_BOTH},
    {"PEY4", S_LAT, F(pey4), D_NONE, K_BOTH},
    {"PEY5", S_LAT, F(pey5), D_NONE, K_6},
    {"PKY1", S_LAT, F(pky1), D_NONE, K_BOTH | K_REQ},
    {"PKY2", S_LAT, F(pky2), D_NONE, K_BOTH | K_REQ},
    {"PKY3", S_LAT, F(pky3), D_NONE, K_BOTH},
    {"PKY4", S_LAT, F(pky4), D_NONE, K_6},
    {"PKY5", S_LAT, F(pky5), D_NONE, K_6},
    {"PKY6", S_LAT, F(pky6), D_NONE, K_6},
    {"PKY7", S_LAT, F(pky7), D_NONE, K_6},
    {"PHY1", S_LAT, F(phy1), D_NONE, K_BOTH},
    {"PHY2", S_LAT, F(phy2), D_NONE, K_BOTH},
    {"PHY3", S_LAT, F(phy3), D_NONE, K_52},
    {"PVY1", S_LAT, F(pvy1), D_NONE, K_BOTH},
    {"PVY2", S_LAT, F(pvy2), D_NONE, K_BOTH},
    {"PVY3", S_LAT, F(pvy3), D_NONE, K_BOTH},
    {"PVY4", S_LAT, F(pvy4), D_NONE, K_BOTH},
    {"PPY1", S_LAT, F(ppy1), D_NONE, K_6},
    {"PPY2", S_LAT, F(ppy2), D_NONE, K_6},
    {"PPY3", S_LAT, F(ppy3), D_NONE, K_6},
    {"PPY4", S_LAT, F(ppy4), D_NONE, K_6},
    {"PPY5", S_LAT, F(ppy5), D_NONE, K_6},
    {"RBY1", S_LAT, F(rby1), D_NONE, K_BOTH},
    {"RBY2", S_LAT, F(rby2), D_NONE, K_BOTH},
    {"RBY3", S_LAT, F(rby3), D_NONE, K_BOTH},
    {"RBY4", S_LAT, F(rby4), D_NONE, K_6},
    {"RCY1", S_LAT, F(rcy1), D_NONE, K_BOTH},
    {"REY1", S_LAT, F(rey1), D_NONE, K_BOTH},
    {"REY2", S_LAT, F(rey2), D_NONE, K_BOTH},
    {"RHY1", S_LAT, F(rhy1), D_NONE, K_BOTH},
    {"RHY2", S_LAT, F(rhy2), D_NONE, K_BOTH},
    {"RVY1", S_LAT, F(rvy1), D_NONE, K_BOTH},
    {"RVY2", S_LAT, F(rvy2), D_NONE, K_BOTH},
    {"RVY3", S_LAT, F(rvy3), D_NONE, K_BOTH},
    {"RVY4", S_LAT, F(rvy4), D_NONE, K_BOTH},
    {"RVY5", S_LAT, F(rvy5), D_NONE, K_BOTH},
    {"RVY6", S_LAT, F(rvy6), D_NONE, K_BOTH},
    {"QSY1", S_ROLL, F(qsy1), D_NONE, K_BOTH | K_ROLL},
    {"QSY2", S_ROLL, F(qsy2), D_NONE, K_BOTH | K_ROLL},
    {"QSY3", S_ROLL, F(qsy3), D_NONE, K_BOTH | K_ROLL},
    {"QSY4", S_ROLL, F(qsy4), D_NONE, K_BOTH | K_ROLL},
    {"QSY5", S_ROLL, F(qsy5), D_NONE, K_6 | K_ROLL},
    {"QSY6", S_ROLL, F(qsy6), D_NONE, K_6 | K_ROLL},
    {"QSY7", S_ROLL, F(qsy7), D_NONE, K_6 | K_ROLL},
    {"QSY8", S_ROLL, F(qsy8), D_NONE, K_6 | K_ROLL},
};
#define N_KEYS (sizeof keys / sizeof keys[0])

/* The [UNITS] keywords and the factors to SI of the unit names they accept. */
typedef struct unit_name {
    const char *name;
    double factor;
} unit_name;

static const unit_name length_units[] = {
    {"meter", 1.0},       {"meters", 1.0},    {"metre", 1.0},       {"m", 1.0},
    {"millimeter", 1e-3}, {"mm", 1e-3},       {"centimeter", 1e-2}, {"cm", 1e-2},
    {"inch", 0.0254},     {"in", 0.0254},     {"foot", 0.3048},     {"feet", 0.3048},
    {"ft", 0.3048},       {"kilometer", 1e3}, {"km", 1e3},          {NULL, 0.0}};
static const unit_name force_units[] = {{"newton", 1.0},
                                        {"newtons", 1.0},
                                        {"n", 1.0},
                                        {"kilonewton", 1e3},
                                        {"kn", 1e3},
                                        {"pound_force", 4.4482216152605},
                                        {"lbf", 4.4482216152605},
                                        {"kilogram_force", 9.80665},
                                        {"kgf", 9.80665},
                                        {NULL, 0.0}};
static const unit_name angle_units[] = {
    {"radian", 1.0}, {"radians", 1.0}, {"rad", 1.0}, {NULL, 0.0}};
static const unit_name mass_units[] = {
    {"kg", 1.0},        {"kilogram", 1.0}, {"kilograms", 1.0},         {"gram", 1e-3},
    {"g", 1e-3},        {"tonne", 1e3},    {"pound_mass", 0.45359237}, {"lbm", 0.45359237},
    {"lb", 0.45359237}, {NULL, 0.0}};
static const unit_name time_units[] = {
    {"second", 1.0}, {"seconds", 1.0}, {"sec", 1.0},  {"s", 1.0},       {"millisecond", 1e-3},
    {"ms", 1e-3},    {"minute", 60.0}, {"min", 60.0}, {"hour", 3600.0}, {NULL, 0.0}};
static const unit_name pressure_units[] = {
    {"pascal", 1.0},         {"pa", 1.0},  {"kilopascal", 1e3}, {"kpa", 1e3},
    {"megapascal", 1e6},     {"mpa", 1e6}, {"bar", 1e5},        {"mbar", 1e2},
    {"psi", 6894.757293168}, {NULL, 0.0}};

typedef struct parser {
    const char *name;
    tvsim_error *err;
    int line;
    double raw[N_KEYS];
    int key_line[N_KEYS]; /* 0: not in the file */
    int fittyp_line;
    double fittyp;
    double length, force, mass, time, pressure; /* factors to SI */
    int pressure_given;
    int unit_line[6];
    char section[64];
    int in_units;
} parser;

static int ieq(const char *a, const char *b)
{
    for (; *a && *b; a++, b++)
        if (tolower((unsigned char)*a) != tolower((unsigned char)*b)) return 0;
    return *a == *b;
}

static int fail_line(parser *p, const char *key, const char *fmt, ...)
    __attribute__((format(printf, 3, 4)));
static int fail_line(parser *p, const char *key, const char *fmt, ...)
{
    char text[300];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(text, sizeof text, fmt, ap);
    va_end(ap);
    if (key)
        return tvsim__fail(p->err, TVSIM_ESCENARIO, "", "%.120s:%d: %.40s: %s", p->name, p->line,
                           key, text);
    return tvsim__fail(p->err, TVSIM_ESCENARIO, "", "%.120s:%d: %s", p->name, p->line, text);
}

static int fail_at(parser *p, int line, const char *key, const char *text)
{
    p->line = line;
    return fail_line(p, key, "%s", text);
}

static char *trim(char *s)
{
    while (*s == ' ' || *s == '\t')
        s++;
    size_t n = strlen(s);
    while (n && (s[n - 1] == ' ' || s[n - 1] == '\t' || s[n - 1] == '\r'))
        s[--n] = '\0';
    return s;
}

/* Cut the line at the first "$" or "!" outside a quoted string. Returns -1 on
 * an unterminated quote. */
static int strip_comment(char *s)
{
    char quote = 0;
    for (; *s; s++) {
        if (quote) {
            if (*s == quote) quote = 0;
        } else if (*s == '\'' || *s == '"') {
            quote = *s;
        } else if (*s == '$' || *s == '!') {
            *s = '\0';
            return 0;
        }
    }
    return quote ? -1 : 0;
}

/* A finite decimal number that takes the whole string. */
static int parse_number(const char *s, double *out)
{
    if (!*s) return -1;
    if (!(isdigit((unsigned char)*s) || *s == '-' || *s == '+' || *s == '.')) return -1;
    for (const char *c = s; *c; c++)
        if (*c == 'x' || *c == 'X' || *c == 'n' || *c == 'N' || *c == 'i' || *c == 'I') return -1;
    char *end;
    double v = strtod(s, &end);
    if (end == s || *end) return -1;
    if (!isfinite(v)) return -2;
    *out = v;
    return 0;
}

static int unit_factor(parser *p, const char *key, const char *value, const unit_name *table,
                       double *factor)
{
    for (const unit_name *u = table; u->name; u++) {
        if (ieq(u->name, value)) {
            *factor = u->factor;
            return 0;
        }
    }
    if (table == angle_units)
        return fail_line(p, key,
                         "'%.40s' is not supported: Magic Formula coefficients are defined for "
                         "radians",
                         value);
    return fail_line(p, key, "unknown unit '%.40s'", value);
}

static int handle_units(parser *p, const char *key, const char *value, int quoted)
{
    static const char *const names[] = {"LENGTH", "FORCE", "ANGLE", "MASS", "TIME", "PRESSURE"};
    static const unit_name *const tables[] = {length_units, force_units, angle_units,
                                              mass_units,   time_units,  pressure_units};
    double *const slots[] = {&p->length, &p->force, NULL, &p->mass, &p->time, &p->pressure};
    for (int i = 0; i < 6; i++) {
        if (!ieq(key, names[i])) continue;
        if (p->unit_line[i])
            return fail_line(p, names[i], "given twice (first on line %d)", p->unit_line[i]);
        if (!quoted) return fail_line(p, names[i], "expected a quoted unit name");
        double f = 1.0;
        if (unit_factor(p, names[i], value, tables[i], &f)) return TVSIM_ESCENARIO;
        if (slots[i]) *slots[i] = f;
        if (i == 5) p->pressure_given = 1;
        p->unit_line[i] = p->line;
        return 0;
    }
    return 0; /* other [UNITS] keywords carry nothing we convert */
}

static int handle_value(parser *p, char *key, char *value)
{
    int quoted = 0;
    if (*value == '\'' || *value == '"') {
        size_t n = strlen(value);
        if (n < 2 || value[n - 1] != value[0]) return fail_line(p, key, "unterminated string");
        value[n - 1] = '\0';
        value++;
        quoted = 1;
    } else if (!*value) {
        return fail_line(p, key, "no value after '='");
    }
    if (p->in_units) return handle_units(p, key, value, quoted);
    if (ieq(key, "FITTYP")) {
        if (p->fittyp_line)
            return fail_line(p, "FITTYP", "given twice (first on line %d)", p->fittyp_line);
        if (quoted || parse_number(value, &p->fittyp))
            return fail_line(p, "FITTYP", "not a number ('%.40s')", value);
        p->fittyp_line = p->line;
        return 0;
    }
    for (size_t i = 0; i < N_KEYS; i++) {
        if (!ieq(key, keys[i].name)) continue;
        if (p->key_line[i])
            return fail_line(p, keys[i].name, "given twice (first on line %d)", p->key_line[i]);
        int r = quoted ? -1 : parse_number(value, &p->raw[i]);
        if (r == -2) return fail_line(p, keys[i].name, "not a finite number ('%.40s')", value);
        if (r) return fail_line(p, keys[i].name, "not a number ('%.40s')", value);
        p->key_line[i] = p->line;
        return 0;
    }
    /* Not a keyword we keep: a syntactically valid value is all we ask. */
    if (!quoted) {
        double ignored;
        if (parse_number(value, &ignored) == -1)
            return fail_line(p, key, "not a number or a quoted string ('%.40s')", value);
    }
    return 0;
}

/* Sections whose lines need not be "KEYWORD = value" (tables of numbers). */
static int free_form_section(const char *section)
{
    return ieq(section, "SHAPE") || ieq(section, "LOADED_RADIUS") || ieq(section, "CONTACT_PATCH");
}

static int parse_line(parser *p, char *s)
{
    if (strip_comment(s)) return fail_line(p, NULL, "unterminated string");
    s = trim(s);
    if (!*s) return 0;
    if (*s == '[') {
        char *close = strchr(s, ']');
        if (!close || close[1] != '\0') return fail_line(p, NULL, "expected '[SECTION]'");
        *close = '\0';
        char *name = trim(s + 1);
        if (!*name) return fail_line(p, NULL, "empty section name");
        for (const char *c = name; *c; c++)
            if (!(isalnum((unsigned char)*c) || *c == '_'))
                return fail_line(p, NULL, "bad section name '[%.40s]'", name);
        snprintf(p->section, sizeof p->section, "%s", name);
        p->in_units = ieq(name, "UNITS");
        return 0;
    }
    char *eq = strchr(s, '=');
    if (!eq) {
        if (p->section[0] && free_form_section(p->section)) return 0;
        return fail_line(p, NULL, "expected 'KEYWORD = value', got '%.40s'", s);
    }
    *eq = '\0';
    char *key = trim(s);
    char *value = trim(eq + 1);
    if (!*key) return fail_line(p, NULL, "no keyword before '='");
    for (const char *c = key; *c; c++)
        if (!(isalnum((unsigned char)*c) || *c == '_'))
            return fail_line(p, NULL, "bad keyword '%.40s'", key);
    if (!p->section[0])
        return fail_line(p, key, "outside any section (a [SECTION] line must come first)");
    return handle_value(p, key, value);
}

static double dim_factor(const parser *p, dim d)
{
    switch (d) {
    case D_LENGTH:
        return p->length;
    case D_FORCE:
        return p->force;
    case D_PRESSURE:
        /* TYDEX: pressure in the [UNITS] PRESSURE unit, else force per area. */
        return p->pressure_given ? p->pressure : p->force / (p->length * p->length);
    case D_SPEED:
        return p->length / p->time;
    case D_STIFFNESS:
        return p->force / p->length;
    default:
        return 1.0;
    }
}

static size_t key_index(const char *name)
{
    for (size_t i = 0; i < N_KEYS; i++)
        if (strcmp(keys[i].name, name) == 0) return i;
    return 0;
}

/* Range checks that keep the equations finite; the line is the keyword's. */
static int check_positive(parser *p, tvsim_mf_tire *t, const char *name)
{
    size_t i = key_index(name);
    double v = *(double *)((char *)t + keys[i].offset);
    if (v > 0.0) return 0;
    char text[120];
    snprintf(text, sizeof text, "must be > 0, got %.6g", v);
    if (!p->key_line[i])
        return tvsim__fail(p->err, TVSIM_ESCENARIO, "", "%.120s: %s: %s (its default)", p->name,
                           name, text);
    return fail_at(p, p->key_line[i], name, text);
}

static int finish(parser *p, tvsim_mf_tire *t)
{
    if (!p->fittyp_line)
        return tvsim__fail(p->err, TVSIM_ESCENARIO, "",
                           "%.120s: FITTYP: required keyword missing "
                           "(section [MODEL])",
                           p->name);
    /* Range first: casting a double outside int's range is undefined. */
    int fittyp = p->fittyp >= 0.0 && p->fittyp <= 100.0 ? (int)p->fittyp : -1;
    if ((double)fittyp != p->fittyp ||
        !(fittyp == 6 || fittyp == 21 || fittyp == 61 || fittyp == 62)) {
        char text[160];
        snprintf(text, sizeof text,
                 "%.6g is not supported (6 or 21: MF 5.2 / PAC2002, 61: MF 6.1, 62: MF 6.2)",
                 p->fittyp);
        return fail_at(p, p->fittyp_line, "FITTYP", text);
    }
    t->fittyp = fittyp;
    t->version = fittyp == 61 ? TVSIM_MF_61 : fittyp == 62 ? TVSIM_MF_62 : TVSIM_MF_52;
    int vflag = t->version == TVSIM_MF_52 ? K_52 : K_6;
    size_t qsy1 = key_index("QSY1");
    t->has_rolling = p->key_line[qsy1] != 0;
    for (size_t i = 0; i < N_KEYS; i++) {
        double *slot = (double *)((char *)t + keys[i].offset);
        if (p->key_line[i]) {
            *slot = p->raw[i] * dim_factor(p, keys[i].dim);
            continue;
        }
        if (!(keys[i].flags & vflag) || (keys[i].flags & K_INFO)) continue;
        if (keys[i].flags & K_REQ)
            return tvsim__fail(p->err, TVSIM_ESCENARIO, "",
                               "%.120s: %s: required keyword missing (section [%s])", p->name,
                               keys[i].name, keys[i].section);
        if ((keys[i].flags & K_ROLL) && !t->has_rolling) continue;
        if (t->n_defaulted < TVSIM_MF_MAX_DEFAULTED) t->defaulted[t->n_defaulted++] = keys[i].name;
    }
    size_t infl = key_index("INFLPRES");
    if (!p->key_line[infl]) t->inflpres = t->nompres; /* the standard: run at nominal pressure */
    static const char *const positive[] = {
        "FNOMIN", "UNLOADED_RADIUS", "LONGVL", "LFZO", "PCX1", "PDX1", "PCY1", "PDY1"};
    for (size_t i = 0; i < sizeof positive / sizeof positive[0]; i++)
        if (check_positive(p, t, positive[i])) return TVSIM_ESCENARIO;
    if (t->version != TVSIM_MF_52) {
        if (check_positive(p, t, "NOMPRES") || check_positive(p, t, "INFLPRES"))
            return TVSIM_ESCENARIO;
    }
    size_t pky2 = key_index("PKY2");
    if (t->pky2 == 0.0) return fail_at(p, p->key_line[pky2], "PKY2", "must not be 0");
    return TVSIM_OK;
}

int tvsim_tir_parse(const char *text, size_t len, const char *name, tvsim_mf_tire *out,
                    tvsim_error *err)
{
    if (err) memset(err, 0, sizeof *err);
    if (!out) return tvsim__fail(err, TVSIM_EINVAL, "", "no output tyre");
    tvsim_mf_defaults(out);
    if (!name || !*name) name = "tir";
    if (!text && len) return tvsim__fail(err, TVSIM_EINVAL, "", "%.120s: no text", name);
    if (len > TVSIM_TIR_MAX_BYTES)
        return tvsim__fail(err, TVSIM_ESCENARIO, "",
                           "%.120s: %zu bytes is larger than the limit of %u bytes", name, len,
                           TVSIM_TIR_MAX_BYTES);
    parser *p = calloc(1, sizeof *p);
    if (!p) return tvsim__fail(err, TVSIM_ENOMEM, "", "out of memory");
    p->name = name;
    p->err = err;
    p->length = p->force = p->mass = p->time = p->pressure = 1.0;
    char line[TVSIM_TIR_MAX_LINE + 2];
    size_t pos = 0;
    int rc = TVSIM_OK;
    while (pos < len && rc == TVSIM_OK) {
        p->line++;
        size_t n = 0;
        while (pos < len && text[pos] != '\n') {
            if (text[pos] == '\0') {
                rc = fail_line(p, NULL, "contains a NUL byte");
                break;
            }
            if (n > TVSIM_TIR_MAX_LINE) {
                rc = fail_line(p, NULL, "line is longer than %d characters", TVSIM_TIR_MAX_LINE);
                break;
            }
            line[n++] = text[pos++];
        }
        if (rc) break;
        if (n > TVSIM_TIR_MAX_LINE) {
            rc = fail_line(p, NULL, "line is longer than %d characters", TVSIM_TIR_MAX_LINE);
            break;
        }
        pos++; /* the newline */
        line[n] = '\0';
        rc = parse_line(p, line);
    }
    if (rc == TVSIM_OK) rc = finish(p, out);
    if (rc != TVSIM_OK) tvsim_mf_defaults(out);
    free(p);
    return rc;
}

int tvsim_tir_load(const char *path, tvsim_mf_tire *out, tvsim_error *err)
{
    if (err) memset(err, 0, sizeof *err);
    if (!path || !out) return tvsim__fail(err, TVSIM_EINVAL, "", "no path or output tyre");
    FILE *f = fopen(path, "rb");
    if (!f) return tvsim__fail(err, TVSIM_EIO, "", "%.200s: cannot open", path);
    char *buf = malloc(TVSIM_TIR_MAX_BYTES + 1);
    if (!buf) {
        fclose(f);
        return tvsim__fail(err, TVSIM_ENOMEM, "", "out of memory");
    }
    size_t n = fread(buf, 1, TVSIM_TIR_MAX_BYTES + 1, f);
    int bad = ferror(f);
    fclose(f);
    int rc;
    if (bad)
        rc = tvsim__fail(err, TVSIM_EIO, "", "%.200s: read error", path);
    else if (n > TVSIM_TIR_MAX_BYTES)
        rc = tvsim__fail(err, TVSIM_ESCENARIO, "", "%.200s: larger than the limit of %u bytes",
                         path, TVSIM_TIR_MAX_BYTES);
    else
        rc = tvsim_tir_parse(buf, n, path, out, err);
    free(buf);
    return rc;
}

const char *tvsim_mf_version_name(tvsim_mf_version version)
{
    switch (version) {
    case TVSIM_MF_52:
        return "MF 5.2 (PAC2002)";
    case TVSIM_MF_61:
        return "MF 6.1";
    case TVSIM_MF_62:
        return "MF 6.2";
    default:
        return "unknown";
    }
}
