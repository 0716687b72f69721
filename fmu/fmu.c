/* An FMI 2.0 Co-Simulation slave around one libtvsim session (docs/outputs.md,
 * "FMU"). The scenario is resources/scenario.json; doStep integrates exactly as
 * `tvsim run` does, with the inputs the importer set held over the step. */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2.h"
#include "fmu_layout.h"
#include "tvsim/tvsim.h"

typedef enum {
    FMU_INSTANTIATED, /* after fmi2Instantiate / fmi2Reset */
    FMU_INITIALIZATION,
    FMU_STEP,
    FMU_TERMINATED,
    FMU_ERROR /* a step failed: only reset, terminate or free */
} fmu_state;

typedef struct fmu {
    char *instance_name;
    fmi2CallbackLogger logger;
    fmi2ComponentEnvironment env;
    int logging_on;
    tvsim_session *s;
    size_t n_in, n_out, n_ch;
    double *outputs; /* every channel at the current communication point */
    int outputs_stale;
    double *chunk;   /* samples drained from the session (not needed here) */
    double *initial; /* the parameters initial.<input> */
    int *initial_set;
    double start_time; /* FMI time of scenario time 0 */
    double time;       /* the current communication point, FMI time */
    fmu_state state;
} fmu;

#define CHUNK 64 /* samples read from the session per call */

static void fmu_log(const fmu *f, fmi2Status status, const char *category, const char *fmt, ...)
    __attribute__((format(printf, 4, 5)));

static void fmu_log(const fmu *f, fmi2Status status, const char *category, const char *fmt, ...)
{
    if (!f || !f->logger) return;
    if (status == fmi2OK && !f->logging_on) return;
    char msg[1024];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    /* The message goes through "%s": a '%' in a scenario path must not be read
     * as a conversion by the importer's logger. */
    f->logger(f->env, f->instance_name, status, category, "%s", msg);
}

#define LOG_ERROR(f, ...) fmu_log(f, fmi2Error, "logStatusError", __VA_ARGS__)

const char *fmi2GetTypesPlatform(void)
{
    return fmi2TypesPlatform;
}

const char *fmi2GetVersion(void)
{
    return fmi2Version;
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    fmu *f = c;
    if (!f) return fmi2Error;
    f->logging_on = loggingOn != fmi2False;
    return fmi2OK;
}

/* "file:///a/b%20c/resources" -> "/a/b c/resources" (RFC 8089 forms the
 * importers use: file:/path, file:///path, file://localhost/path). */
static int resource_path(const char *uri, char *buf, size_t size)
{
    const char *p = uri;
    if (strncmp(p, "file:", 5) == 0) {
        p += 5;
        if (strncmp(p, "//localhost/", 12) == 0)
            p += 11;
        else if (strncmp(p, "///", 3) == 0)
            p += 2;
        else if (strncmp(p, "//", 2) == 0)
            return -1; /* a remote host */
    }
    size_t n = 0;
    for (; *p && n + 1 < size; p++) {
        if (p[0] == '%' && p[1] && p[2]) {
            char hex[3] = {p[1], p[2], 0};
            char *end;
            long v = strtol(hex, &end, 16);
            if (*end == '\0' && v > 0) {
                buf[n++] = (char)v;
                p += 2;
                continue;
            }
        }
        buf[n++] = *p;
    }
    if (*p) return -1;
    while (n > 1 && buf[n - 1] == '/')
        n--;
    buf[n] = '\0';
    return 0;
}

static char *read_file(const char *path, size_t *len)
{
    FILE *fp = fopen(path, "rb");
    if (!fp) return NULL;
    char *t = NULL;
    long size = -1;
    if (fseek(fp, 0, SEEK_END) == 0) size = ftell(fp);
    if (size >= 0 && size <= (long)TVSIM_MAX_DOCUMENT_BYTES && fseek(fp, 0, SEEK_SET) == 0)
        t = malloc((size_t)size + 1);
    if (t && fread(t, 1, (size_t)size, fp) != (size_t)size) {
        free(t);
        t = NULL;
    }
    fclose(fp);
    if (t) {
        t[size] = '\0';
        *len = (size_t)size;
    }
    return t;
}

static void fmu_free(fmu *f)
{
    if (!f) return;
    tvsim_session_free(f->s);
    free(f->instance_name);
    free(f->outputs);
    free(f->chunk);
    free(f->initial);
    free(f->initial_set);
    free(f);
}

static int refresh_outputs(fmu *f)
{
    if (!f->outputs_stale) return 0;
    if (tvsim_session_outputs(f->s, f->outputs) != TVSIM_OK) return -1;
    f->outputs_stale = 0;
    return 0;
}

static void start_values(fmu *f)
{
    for (size_t i = 0; i < f->n_in; i++) {
        tvsim_session_input_info(f->s, i, NULL, NULL, NULL, &f->initial[i]);
        f->initial_set[i] = 0;
    }
    f->outputs_stale = 1;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn)
{
    fmu *f = calloc(1, sizeof *f);
    if (!f) return NULL;
    f->instance_name = strdup(instanceName ? instanceName : "tvsim");
    f->logger = functions ? functions->logger : NULL;
    f->env = functions ? functions->componentEnvironment : NULL;
    f->logging_on = loggingOn != fmi2False;
    if (!f->instance_name) goto fail;
    if (fmuType != fmi2CoSimulation) {
        LOG_ERROR(f, "this FMU is Co-Simulation only (fmuType %d)", (int)fmuType);
        goto fail;
    }
    char dir[4096], path[4200];
    if (!fmuResourceLocation || resource_path(fmuResourceLocation, dir, sizeof dir) != 0) {
        LOG_ERROR(f, "fmuResourceLocation: not a local file URI: \"%.200s\"",
                  fmuResourceLocation ? fmuResourceLocation : "(null)");
        goto fail;
    }
    snprintf(path, sizeof path, "%s/scenario.json", dir);
    size_t len = 0;
    char *text = read_file(path, &len);
    if (!text) {
        LOG_ERROR(f, "%s: cannot read the scenario", path);
        goto fail;
    }
    char guid[64];
    tvsim__fmu_guid(text, len, guid, sizeof guid);
    if (!fmuGUID || strcmp(fmuGUID, guid) != 0) {
        LOG_ERROR(f, "fmuGUID %.60s does not match resources/scenario.json (%s)",
                  fmuGUID ? fmuGUID : "(null)", guid);
        free(text);
        goto fail;
    }
    tvsim_scenario *sc = NULL;
    tvsim_error err = {0};
    int rc = tvsim_scenario_parse(text, len, &sc, &err);
    free(text);
    if (rc == TVSIM_OK) rc = tvsim_session_create(sc, &f->s, &err);
    tvsim_scenario_free(sc);
    if (rc != TVSIM_OK) {
        LOG_ERROR(f, "resources/scenario.json: %s", err.message[0] ? err.message : "invalid");
        goto fail;
    }
    f->n_in = tvsim__fmu_n_inputs(f->s);
    f->n_out = tvsim__fmu_n_outputs(f->s);
    f->n_ch = tvsim_session_channel_count(f->s);
    f->outputs = calloc(f->n_ch, sizeof(double));
    f->chunk = malloc(sizeof(double) * f->n_ch * CHUNK);
    f->initial = calloc(f->n_in + 1, sizeof(double));
    f->initial_set = calloc(f->n_in + 1, sizeof(int));
    if (!f->outputs || !f->chunk || !f->initial || !f->initial_set) {
        LOG_ERROR(f, "out of memory");
        goto fail;
    }
    start_values(f);
    f->state = FMU_INSTANTIATED;
    return f;
fail:
    fmu_free(f);
    return NULL;
}

void fmi2FreeInstance(fmi2Component c)
{
    fmu_free(c);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    fmu *f = c;
    if (!f) return fmi2Error;
    if (f->state != FMU_INSTANTIATED) {
        LOG_ERROR(f, "fmi2SetupExperiment: only after fmi2Instantiate or fmi2Reset");
        return fmi2Error;
    }
    if (!isfinite(startTime)) {
        LOG_ERROR(f, "fmi2SetupExperiment: startTime must be finite, got %g", startTime);
        return fmi2Error;
    }
    /* The scenario's own solver tolerances (/solver/rtol, atol) stay in force, so
     * the FMU integrates as `tvsim run` does; an importer's tolerance is ignored. */
    f->start_time = startTime;
    f->time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    fmu *f = c;
    if (!f) return fmi2Error;
    if (f->state != FMU_INSTANTIATED) {
        LOG_ERROR(f, "fmi2EnterInitializationMode: only after fmi2Instantiate or fmi2Reset");
        return fmi2Error;
    }
    f->state = FMU_INITIALIZATION;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    fmu *f = c;
    if (!f) return fmi2Error;
    if (f->state != FMU_INITIALIZATION) {
        LOG_ERROR(f, "fmi2ExitInitializationMode: not in initialization mode");
        return fmi2Error;
    }
    f->state = FMU_STEP;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c)
{
    fmu *f = c;
    if (!f) return fmi2Error;
    if (f->state != FMU_STEP && f->state != FMU_ERROR) {
        LOG_ERROR(f, "fmi2Terminate: not in step mode");
        return fmi2Error;
    }
    f->state = FMU_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c)
{
    fmu *f = c;
    if (!f) return fmi2Error;
    if (tvsim_session_reset(f->s) != TVSIM_OK) {
        LOG_ERROR(f, "fmi2Reset: the session could not be reset");
        return fmi2Error;
    }
    while (tvsim_session_read(f->s, f->chunk, CHUNK) > 0)
        ;
    start_values(f);
    f->start_time = f->time = 0.0;
    f->state = FMU_INSTANTIATED;
    return fmi2OK;
}

static int usable(fmu *f, const char *what)
{
    if (!f) return 0;
    if (f->state == FMU_TERMINATED || f->state == FMU_ERROR) {
        LOG_ERROR(f, "%s: the FMU is %s; reset or free it", what,
                  f->state == FMU_ERROR ? "in error" : "terminated");
        return 0;
    }
    return 1;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    fmu *f = c;
    if (!f || (nvr && (!vr || !value))) return fmi2Error;
    if (f->state == FMU_TERMINATED) return fmi2Error;
    for (size_t k = 0; k < nvr; k++) {
        size_t r = vr[k];
        if (r < f->n_in) {
            if (tvsim_session_get_input(f->s, tvsim_session_input_name(f->s, r), &value[k]) !=
                TVSIM_OK)
                return fmi2Error;
        } else if (r < f->n_in + f->n_out) {
            if (refresh_outputs(f) != 0) {
                LOG_ERROR(f, "fmi2GetReal: the session is in error: %s",
                          tvsim_session_error(f->s) ? tvsim_session_error(f->s) : "?");
                return fmi2Error;
            }
            value[k] = f->outputs[r - f->n_in + 1];
        } else if (r < 2 * f->n_in + f->n_out) {
            value[k] = f->initial[r - f->n_in - f->n_out];
        } else {
            LOG_ERROR(f, "fmi2GetReal: no Real variable with value reference %u", vr[k]);
            return fmi2Error;
        }
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[])
{
    fmu *f = c;
    if (!usable(f, "fmi2SetReal")) return fmi2Error;
    if (nvr && (!vr || !value)) return fmi2Error;
    for (size_t k = 0; k < nvr; k++) {
        size_t r = vr[k];
        if (r < f->n_in) {
            const char *name = tvsim_session_input_name(f->s, r), *unit = "";
            double lo = 0, hi = 0;
            tvsim_session_input_info(f->s, r, &unit, &lo, &hi, NULL);
            int rc = tvsim_session_set_input(f->s, name, value[k]);
            if (rc != TVSIM_OK) {
                LOG_ERROR(f, "%s: must be in [%g, %g] %s, got %g", name, lo, hi, unit, value[k]);
                return fmi2Error;
            }
            f->outputs_stale = 1;
        } else if (r < f->n_in + f->n_out) {
            LOG_ERROR(f, "fmi2SetReal: value reference %u is an output", vr[k]);
            return fmi2Error;
        } else if (r < 2 * f->n_in + f->n_out) {
            size_t i = r - f->n_in - f->n_out;
            const char *name = tvsim_session_input_name(f->s, i), *unit = "";
            double lo = 0, hi = 0;
            tvsim_session_input_info(f->s, i, &unit, &lo, &hi, NULL);
            if (f->state != FMU_INSTANTIATED && f->state != FMU_INITIALIZATION) {
                LOG_ERROR(f, "%s%s: a fixed parameter, set only before initialization ends",
                          TVSIM__FMU_PARAM_PREFIX, name);
                return fmi2Error;
            }
            /* The initial value drives the input from t = 0 (as setting it would). */
            if (tvsim_session_set_input(f->s, name, value[k]) != TVSIM_OK) {
                LOG_ERROR(f, "%s%s: must be in [%g, %g] %s, got %g", TVSIM__FMU_PARAM_PREFIX, name,
                          lo, hi, unit, value[k]);
                return fmi2Error;
            }
            f->initial[i] = value[k];
            f->initial_set[i] = 1;
            f->outputs_stale = 1;
        } else {
            LOG_ERROR(f, "fmi2SetReal: no Real variable with value reference %u", vr[k]);
            return fmi2Error;
        }
    }
    return fmi2OK;
}

/* There are no Integer, Boolean or String variables: only empty calls succeed. */
static fmi2Status no_such(fmu *f, const char *fn, const char *type, const fmi2ValueReference vr[],
                          size_t nvr)
{
    if (!f) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    LOG_ERROR(f, "%s: no %s variable with value reference %u (this FMU has Real variables only)",
              fn, type, vr ? vr[0] : 0u);
    return fmi2Error;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Integer value[])
{
    return no_such(c, "fmi2GetInteger", "Integer", vr, nvr);
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Boolean value[])
{
    return no_such(c, "fmi2GetBoolean", "Boolean", vr, nvr);
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         fmi2String value[])
{
    return no_such(c, "fmi2GetString", "String", vr, nvr);
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[])
{
    return no_such(c, "fmi2SetInteger", "Integer", vr, nvr);
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[])
{
    return no_such(c, "fmi2SetBoolean", "Boolean", vr, nvr);
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[])
{
    return no_such(c, "fmi2SetString", "String", vr, nvr);
}

static fmi2Status unsupported(fmi2Component c, const char *fn, const char *flag)
{
    LOG_ERROR((fmu *)c, "%s is not supported (modelDescription: %s)", fn, flag);
    return fmi2Error;
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    return unsupported(c, "fmi2GetFMUstate", "canGetAndSetFMUstate=\"false\"");
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate)
{
    return unsupported(c, "fmi2SetFMUstate", "canGetAndSetFMUstate=\"false\"");
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    return unsupported(c, "fmi2FreeFMUstate", "canGetAndSetFMUstate=\"false\"");
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size)
{
    return unsupported(c, "fmi2SerializedFMUstateSize", "canSerializeFMUstate=\"false\"");
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[],
                                 size_t size)
{
    return unsupported(c, "fmi2SerializeFMUstate", "canSerializeFMUstate=\"false\"");
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate)
{
    return unsupported(c, "fmi2DeSerializeFMUstate", "canSerializeFMUstate=\"false\"");
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[],
                                        size_t nUnknown, const fmi2ValueReference vKnown_ref[],
                                        size_t nKnown, const fmi2Real dvKnown[],
                                        fmi2Real dvUnknown[])
{
    return unsupported(c, "fmi2GetDirectionalDerivative",
                       "providesDirectionalDerivative=\"false\"");
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    return unsupported(c, "fmi2SetRealInputDerivatives", "canInterpolateInputs=\"false\"");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{
    return unsupported(c, "fmi2GetRealOutputDerivatives", "maxOutputDerivativeOrder=\"0\"");
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    fmu *f = c;
    if (!usable(f, "fmi2DoStep")) return fmi2Error;
    if (f->state != FMU_STEP) {
        LOG_ERROR(f, "fmi2DoStep: only after fmi2ExitInitializationMode");
        return fmi2Error;
    }
    double tc = currentCommunicationPoint, h = communicationStepSize;
    if (!isfinite(h) || !(h > 0)) {
        LOG_ERROR(f, "fmi2DoStep: communicationStepSize must be > 0, got %g", h);
        return fmi2Error;
    }
    if (!isfinite(tc) || fabs(tc - f->time) > 1e-9 * (1.0 + fabs(f->time))) {
        LOG_ERROR(f,
                  "fmi2DoStep: currentCommunicationPoint %.17g is not the FMU's time %.17g "
                  "(no rollback: canGetAndSetFMUstate is false)",
                  tc, f->time);
        return fmi2Error;
    }
    double target = tc + h - f->start_time; /* scenario time */
    const double eps = 1e-12 * (1.0 + fabs(target));
    for (;;) {
        int rc = tvsim_session_advance(f->s, target);
        while (tvsim_session_read(f->s, f->chunk, CHUNK) > 0)
            ; /* samples are the CLI's; the importer reads the outputs */
        if (rc != TVSIM_OK) {
            const char *why = tvsim_session_error(f->s);
            LOG_ERROR(f, "fmi2DoStep from t = %.9g s: %s", tc, why ? why : tvsim_strerror(rc));
            f->state = FMU_ERROR;
            return fmi2Error;
        }
        if (tvsim_session_time(f->s) >= target - eps) break;
    }
    f->time = tc + h;
    f->outputs_stale = 1;
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c)
{
    fmu *f = c;
    if (!f) return fmi2Error;
    /* doStep never returns fmi2Pending, so there is never a step to cancel. */
    fmu_log(f, fmi2Warning, "logStatusWarning", "fmi2CancelStep: no asynchronous step running");
    return fmi2Warning;
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    fmu *f = c;
    if (!f || !value) return fmi2Error;
    if (s == fmi2DoStepStatus) {
        *value = f->state == FMU_ERROR ? fmi2Error : fmi2OK;
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    fmu *f = c;
    if (!f || !value) return fmi2Error;
    if (s == fmi2LastSuccessfulTime) {
        *value = f->time;
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    return c ? fmi2Discard : fmi2Error;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    fmu *f = c;
    if (!f || !value) return fmi2Error;
    if (s == fmi2Terminated) {
        *value = fmi2False; /* the slave never asks to end the simulation */
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{
    return c ? fmi2Discard : fmi2Error;
}
