/* JSON request checks shared by libtvsim and its clients. The server's
 * WebSocket, REST and batch handlers use these, so a client gets the same
 * messages and "did you mean" suggestions everywhere (docs/scenario.md
 * "Errors"). */
#ifndef TVSIM_JSON_H
#define TVSIM_JSON_H

#include <stddef.h>

#include <cjson/cJSON.h>

#include "tvsim/tvsim.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Check that obj is a JSON object whose field names are all in known (a
 * NULL-terminated list) and that none is repeated. path is the object's JSON
 * pointer ("" for the document). On failure returns TVSIM_ESCENARIO and fills
 * err (if not NULL): err->path is the offending field's pointer and
 * err->message reads "/a/b: unknown field 'b' (did you mean 'c'?)",
 * "/a/b: duplicate field 'b'" or "/a: must be an object, got a number". */
int tvsim_json_check_fields(const cJSON *obj, const char *path, const char *const *known,
                            tvsim_error *err);

/* The known name closest to name within two edits, or NULL. */
const char *tvsim_json_suggest(const char *name, const char *const *known);

/* v as the shortest decimal that reads back with strtod as the same double, in
 * the layout of %.15g (more digits only where they are needed): every number
 * TVSim writes for a machine (CSV, JSON, KPIs, tyre curves, report data) goes
 * through it (docs/outputs.md "Numbers"). Non-finite values are written as 0.
 * Returns the length written; with size >= 32 it always fits. */
size_t tvsim_format_double(char *buf, size_t size, double v);

/* item as JSON text, laid out as cJSON_Print (formatted != 0) or
 * cJSON_PrintUnformatted would, but with every number written by
 * tvsim_format_double, so that it reads back as the same double (cJSON 1.7.15
 * writes 0.1 + 0.2 as 0.3: its check of %.15g allows an error of one
 * epsilon). NaN and infinities are written as null. malloc'd; NULL when out of
 * memory or item is NULL. */
char *tvsim_json_print(const cJSON *item, int formatted);

#ifdef __cplusplus
}
#endif

#endif /* TVSIM_JSON_H */
