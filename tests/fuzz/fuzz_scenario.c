/* libFuzzer harness: the scenario parser, then a short advance of the session
 * it describes (tests/fuzz/README.md). The advance is bounded the way the
 * server bounds a live tick: solver.max_steps capped, 20 ms of simulated time. */
#include <cjson/cJSON.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "tvsim/tvsim.h"

#define FUZZ_MAX_STEPS    500  /* solver steps per advance, as --max-tick-steps bounds a tick */
#define FUZZ_ADVANCE_S    0.02 /* simulated time advanced past the start, s */
#define FUZZ_MAX_DURATION 1e4  /* a scenario's duration is not what is fuzzed here, s */

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

/* The same cap as the server's tvsim__cap_solver_steps (serve_requests.c). */
static void cap_solver_steps(cJSON *doc)
{
    cJSON *solver = cJSON_GetObjectItemCaseSensitive(doc, "solver");
    if (!solver) solver = cJSON_AddObjectToObject(doc, "solver");
    if (!cJSON_IsObject(solver)) return;
    cJSON *ms = cJSON_GetObjectItemCaseSensitive(solver, "max_steps");
    if (!ms)
        cJSON_AddNumberToObject(solver, "max_steps", FUZZ_MAX_STEPS);
    else if (cJSON_IsNumber(ms) && ms->valuedouble > FUZZ_MAX_STEPS)
        cJSON_SetNumberValue(ms, FUZZ_MAX_STEPS);
}

static void advance_briefly(const char *text, size_t len)
{
    tvsim_scenario *sc = NULL;
    tvsim_error err = {0};
    if (tvsim_scenario_parse(text, len, &sc, &err) != TVSIM_OK) return;
    tvsim_session *s = NULL;
    if (tvsim_session_create(sc, &s, &err) == TVSIM_OK) {
        double t_end = tvsim_session_time(s) + FUZZ_ADVANCE_S;
        (void)tvsim_session_advance(s, t_end);
        tvsim_session_free(s);
    }
    tvsim_scenario_free(sc);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    /* The parser on the raw bytes: any input, NUL bytes included. */
    tvsim_scenario *sc = NULL;
    tvsim_error err = {0};
    int rc = tvsim_scenario_parse((const char *)data, size, &sc, &err);
    if (rc != TVSIM_OK) return 0;
    int long_run = tvsim_scenario_duration(sc) > FUZZ_MAX_DURATION;
    tvsim_scenario_free(sc);
    if (long_run) return 0;

    /* A valid scenario: integrate it a little, with the step cap applied. */
    cJSON *doc = cJSON_ParseWithLength((const char *)data, size);
    if (!cJSON_IsObject(doc)) {
        cJSON_Delete(doc);
        return 0;
    }
    cap_solver_steps(doc);
    char *capped = cJSON_PrintUnformatted(doc);
    cJSON_Delete(doc);
    if (capped) advance_briefly(capped, strlen(capped));
    free(capped);
    return 0;
}
