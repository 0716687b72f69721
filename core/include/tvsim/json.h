/* JSON request checks shared by libtvsim and its clients. The server's
 * WebSocket, REST and batch handlers use these, so a client gets the same
 * messages and "did you mean" suggestions everywhere (docs/scenario.md
 * "Errors"). */
#ifndef TVSIM_JSON_H
#define TVSIM_JSON_H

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

#ifdef __cplusplus
}
#endif

#endif /* TVSIM_JSON_H */
