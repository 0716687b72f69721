/* Parameter tables: every field of the scenario document is described once, as a
 * row (key, where it is stored, type, range and rule, unit, default, doc, and the
 * variants that use it). Parsing and range checks, the unknown-field checks with
 * their suggestions, `tvsim presets` and the field tables of docs/scenario.md all
 * come from these rows (CONTRIBUTING.md, "Adding a parameter"). The rows
 * themselves are in param_rows.c. */
#ifndef TVSIM_PARAMS_H
#define TVSIM_PARAMS_H

#include <stddef.h>

#include <cjson/cJSON.h>

#include "jsonv.h"

typedef enum tvsim__ptype {
    TVSIM__P_NUMBER = 0, /* double */
    TVSIM__P_LONG,       /* long, from a whole number */
    TVSIM__P_BOOL,       /* int, 0 or 1 */
    TVSIM__P_ENUM,       /* int: the index of the value in choices */
    TVSIM__P_STRING,     /* char[size] */
    TVSIM__P_TABLE,      /* a time table of an input: offset is its signal index */
    TVSIM__P_OBJECT,     /* an object read by its own section or code */
    TVSIM__P_SPECIAL     /* another shape (number or array, ...) read by code */
} tvsim__ptype;

/* Row flags, besides the number rules TVSIM__JV_GT / _LT / _INT of jsonv.h. */
#define TVSIM__P_BYCODE   0x100 /* listed for key checks, presets and docs; code reads it */
#define TVSIM__P_NOPRESET 0x200 /* not shown by tvsim presets */

/* A default that differs for some variants (a mechanism, a manoeuvre type). */
typedef struct tvsim__pvariant {
    unsigned variants; /* bit v set: applies to variant v */
    double value;
} tvsim__pvariant;

#define TVSIM__MAX_PVARIANTS 4

typedef struct tvsim__param {
    const char *key; /* the JSON member name */
    tvsim__ptype type;
    size_t offset;              /* in the section's struct (TVSIM__P_TABLE: the signal index) */
    size_t size;                /* TVSIM__P_STRING: buffer size, with the NUL */
    double min, max;            /* allowed range (numbers, tables) */
    int flags;                  /* TVSIM__JV_GT, _LT, _INT, TVSIM__P_BYCODE, TVSIM__P_NOPRESET */
    const char *unit;           /* SI, "1" for a ratio, NULL for none */
    double def;                 /* default: the number, 0/1, or the choice's index */
    const char *def_text;       /* the default as the docs say it, when def alone does not */
    const char *const *choices; /* TVSIM__P_ENUM: NULL-terminated */
    unsigned used_by;           /* bit v set: variant v reads it; 0: every variant */
    tvsim__pvariant variant_def[TVSIM__MAX_PVARIANTS]; /* ends at variants == 0 */
    const char *input;     /* the live input this parameter initialises, or NULL */
    const char *type_text; /* TVSIM__P_SPECIAL / _OBJECT: the type as docs say it */
    const char *doc;       /* what it means, for presets and docs/scenario.md */
} tvsim__param;

/* One object of the scenario document and its rows. */
typedef struct tvsim__section {
    const char *id;   /* the name the docs markers use: "vehicle", "mechanism" */
    const char *path; /* its JSON pointer, or a pattern such as "/vehicle/tire*" */
    const tvsim__param *rows;
    int n_rows;
    int defaults;                     /* 1: the rows' defaults are the defaults (else a preset's) */
    const char *variant_kind;         /* "mechanism", "manoeuvre", or NULL */
    const char *const *variant_names; /* variant index -> name */
    int member_column;                /* docs list members ("`mu`") rather than whole paths */
} tvsim__section;

/* The sections (param_rows.c). */
extern const tvsim__section tvsim__section_root, tvsim__section_output, tvsim__section_solver,
    tvsim__section_vehicle, tvsim__section_tire, tvsim__section_motor, tvsim__section_pmsm,
    tvsim__section_road, tvsim__section_driveline, tvsim__section_axle, tvsim__section_centre,
    tvsim__section_mechanism, tvsim__section_driver, tvsim__section_rig, tvsim__section_actuators,
    tvsim__section_controller, tvsim__section_speed, tvsim__section_manoeuvre;

/* Names of the variants: mechanisms in tvsim__mechanism order, manoeuvre types
 * in tvsim__manoeuvre_type order; NULL-terminated. */
extern const char *const tvsim__mechanism_names[];
extern const char *const tvsim__manoeuvre_names[];

/* Every section, for walks (docs, tests); ends with NULL. */
extern const tvsim__section *const tvsim__sections[];

/* Variant numbers of the motor section. */
enum { TVSIM__MOTOR_MAIN = 0, TVSIM__MOTOR_CONTROL };

/* The row of key, or NULL. */
const tvsim__param *tvsim__param_find(const tvsim__section *s, const char *key);

/* Whether variant v (-1: any) reads the row. */
int tvsim__param_used(const tvsim__param *p, int variant);

/* Put every row's default for variant v into base (sections with defaults). */
void tvsim__params_defaults(const tvsim__section *s, int variant, void *base);

/* Read obj against the section for variant v: obj must be an object whose keys
 * are rows the variant reads (else "unknown field", with a suggestion, and the
 * variants that do read it); then every scalar row present is range-checked
 * and stored into base. Table rows go to sc's inputs when sc is given. Rows
 * flagged TVSIM__P_BYCODE are left to the caller. Returns 0, or -1 with jv
 * failed. */
int tvsim__params_read(tvsim__jv *jv, const cJSON *obj, const char *path, const tvsim__section *s,
                       int variant, void *base, struct tvsim_scenario *sc);

/* The keys variant v reads, NULL-terminated, into keys (at most max - 1). */
int tvsim__params_keys(const tvsim__section *s, int variant, const char **keys, int max);

/* Add {key: {default, unit, min, max, doc, ...}} to parent for each row variant v
 * reads and tvsim presets shows, with the values found in base (NULL: the rows'
 * defaults). prefix goes before each key ("speed_"). */
void tvsim__params_json(cJSON *parent, const tvsim__section *s, int variant, const void *base,
                        const char *prefix);

/* The section's field table in docs/scenario.md's Markdown form; the caller
 * frees it. NULL when out of memory. */
char *tvsim__params_markdown(const tvsim__section *s);

#endif /* TVSIM_PARAMS_H */
