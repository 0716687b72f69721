/* libFuzzer harness: the sweep.design expander (server/serve_design.c), which
 * turns a client's designed experiment into the runs of a batch
 * (tests/fuzz/README.md). The input is the design object's JSON text. */
#include <cjson/cJSON.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>

#include "serve_design.h"

#define FUZZ_MAX_RUNS 2000 /* the batch limit given to the expander */

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    cJSON *design = cJSON_ParseWithLength((const char *)data, size);
    if (!design) return 0;
    int status = 0;
    char path[256], msg[512];
    cJSON *list =
        tvsim__design_expand(design, FUZZ_MAX_RUNS, &status, path, sizeof path, msg, sizeof msg);
    if (list) {
        /* Every run is an object of pointer -> value: print it as the store would. */
        char *text = cJSON_PrintUnformatted(list);
        cJSON_free(text);
        cJSON_Delete(list);
    } else if (status != 400 && status != 413) {
        /* The expander documents only these two statuses. */
        fprintf(stderr, "tvsim__design_expand: status %d (%s: %s)\n", status, path, msg);
        __builtin_trap();
    }
    cJSON_Delete(design);
    return 0;
}
