/* A small FMI 2.0 Co-Simulation host for the tests: dlopen()s an unpacked FMU,
 * runs it with a fixed communication step, sets inputs at given times, and
 * writes the chosen outputs at every communication point as CSV. It also
 * checks the calls an importer relies on (wrong GUID, out-of-range input,
 * a step from the wrong time, reset and rerun giving the same trace).
 *
 * usage: fmi_host DIR MODEL_ID GUID STEP T_END OUT.csv VR[,VR...] [T:VR=VALUE ...]
 * exit 0 when every check passed. */
#include <dlfcn.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2.h"

static int failures;
static char last_message[2048];
static int messages;

static void check(int ok, const char *what)
{
    if (!ok) {
        fprintf(stderr, "FAIL: %s\n", what);
        failures++;
    }
}

static void logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status,
                   fmi2String category, fmi2String message, ...)
{
    va_list ap;
    va_start(ap, message);
    vsnprintf(last_message, sizeof last_message, message, ap);
    va_end(ap);
    messages++;
}

typedef struct api {
    fmi2Component (*instantiate)(fmi2String, fmi2Type, fmi2String, fmi2String,
                                 const fmi2CallbackFunctions *, fmi2Boolean, fmi2Boolean);
    void (*free_instance)(fmi2Component);
    fmi2Status (*setup)(fmi2Component, fmi2Boolean, fmi2Real, fmi2Real, fmi2Boolean, fmi2Real);
    fmi2Status (*enter_init)(fmi2Component);
    fmi2Status (*exit_init)(fmi2Component);
    fmi2Status (*terminate)(fmi2Component);
    fmi2Status (*reset)(fmi2Component);
    fmi2Status (*get_real)(fmi2Component, const fmi2ValueReference[], size_t, fmi2Real[]);
    fmi2Status (*set_real)(fmi2Component, const fmi2ValueReference[], size_t, const fmi2Real[]);
    fmi2Status (*get_integer)(fmi2Component, const fmi2ValueReference[], size_t, fmi2Integer[]);
    fmi2Status (*get_boolean)(fmi2Component, const fmi2ValueReference[], size_t, fmi2Boolean[]);
    fmi2Status (*do_step)(fmi2Component, fmi2Real, fmi2Real, fmi2Boolean);
    fmi2Status (*cancel_step)(fmi2Component);
    fmi2Status (*get_real_status)(fmi2Component, const fmi2StatusKind, fmi2Real *);
    const char *(*get_version)(void);
    const char *(*get_types_platform)(void);
} api;

static void *sym(void *lib, const char *name)
{
    void *p = dlsym(lib, name);
    if (!p) {
        fprintf(stderr, "FAIL: the FMU does not export %s\n", name);
        failures++;
    }
    return p;
}

typedef struct setting {
    double t;
    fmi2ValueReference vr;
    double value;
} setting;

/* One run from t = 0 to t_end; rows of (t, outputs) into trace. */
static int run(const api *f, fmi2Component c, double step, double t_end,
               const fmi2ValueReference *out_vr, size_t n_out, const setting *set, size_t n_set,
               double *trace, size_t max_rows, size_t *rows)
{
    if (f->setup(c, fmi2False, 0.0, 0.0, fmi2True, t_end) != fmi2OK) return -1;
    if (f->enter_init(c) != fmi2OK || f->exit_init(c) != fmi2OK) return -1;
    long n_steps = lround(t_end / step);
    *rows = 0;
    for (long k = 0; k <= n_steps && *rows < max_rows; k++) {
        double t = (double)k * step;
        for (size_t i = 0; i < n_set; i++)
            if (fabs(set[i].t - t) < 0.5 * step &&
                f->set_real(c, &set[i].vr, 1, &set[i].value) != fmi2OK)
                return -1;
        double *row = &trace[*rows * (n_out + 1)];
        row[0] = t;
        if (f->get_real(c, out_vr, n_out, row + 1) != fmi2OK) return -1;
        (*rows)++;
        if (k == n_steps) break;
        if (f->do_step(c, t, step, fmi2True) != fmi2OK) {
            fprintf(stderr, "doStep at %g failed: %s\n", t, last_message);
            return -1;
        }
    }
    return 0;
}

int main(int argc, char **argv)
{
    if (argc < 8) {
        fprintf(stderr, "usage: fmi_host DIR MODEL_ID GUID STEP T_END OUT.csv VR,... [T:VR=V]\n");
        return 2;
    }
    const char *dir = argv[1], *id = argv[2], *guid = argv[3], *out = argv[6];
    double step = atof(argv[4]), t_end = atof(argv[5]);
    fmi2ValueReference out_vr[256];
    size_t n_out = 0;
    for (char *p = strtok(argv[7], ","); p && n_out < 256; p = strtok(NULL, ","))
        out_vr[n_out++] = (fmi2ValueReference)strtoul(p, NULL, 10);
    setting set[32];
    size_t n_set = 0;
    for (int i = 8; i < argc && n_set < 32; i++) {
        unsigned vr;
        if (sscanf(argv[i], "%lf:%u=%lf", &set[n_set].t, &vr, &set[n_set].value) != 3) return 2;
        set[n_set++].vr = vr;
    }
    char path[4096], uri[4200];
    snprintf(path, sizeof path, "%s/binaries/linux64/%s.so", dir, id);
    void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        fprintf(stderr, "FAIL: dlopen %s: %s\n", path, dlerror());
        return 1;
    }
    api f;
    *(void **)&f.instantiate = sym(lib, "fmi2Instantiate");
    *(void **)&f.free_instance = sym(lib, "fmi2FreeInstance");
    *(void **)&f.setup = sym(lib, "fmi2SetupExperiment");
    *(void **)&f.enter_init = sym(lib, "fmi2EnterInitializationMode");
    *(void **)&f.exit_init = sym(lib, "fmi2ExitInitializationMode");
    *(void **)&f.terminate = sym(lib, "fmi2Terminate");
    *(void **)&f.reset = sym(lib, "fmi2Reset");
    *(void **)&f.get_real = sym(lib, "fmi2GetReal");
    *(void **)&f.set_real = sym(lib, "fmi2SetReal");
    *(void **)&f.get_integer = sym(lib, "fmi2GetInteger");
    *(void **)&f.get_boolean = sym(lib, "fmi2GetBoolean");
    *(void **)&f.do_step = sym(lib, "fmi2DoStep");
    *(void **)&f.cancel_step = sym(lib, "fmi2CancelStep");
    *(void **)&f.get_real_status = sym(lib, "fmi2GetRealStatus");
    *(void **)&f.get_version = sym(lib, "fmi2GetVersion");
    *(void **)&f.get_types_platform = sym(lib, "fmi2GetTypesPlatform");
    /* Every function of the Co-Simulation interface must be there (FMI 2.0 §4.2). */
    static const char *const all[] = {"fmi2SetDebugLogging",
                                      "fmi2GetString",
                                      "fmi2SetInteger",
                                      "fmi2SetBoolean",
                                      "fmi2SetString",
                                      "fmi2GetFMUstate",
                                      "fmi2SetFMUstate",
                                      "fmi2FreeFMUstate",
                                      "fmi2SerializedFMUstateSize",
                                      "fmi2SerializeFMUstate",
                                      "fmi2DeSerializeFMUstate",
                                      "fmi2GetDirectionalDerivative",
                                      "fmi2SetRealInputDerivatives",
                                      "fmi2GetRealOutputDerivatives",
                                      "fmi2GetStatus",
                                      "fmi2GetIntegerStatus",
                                      "fmi2GetBooleanStatus",
                                      "fmi2GetStringStatus"};
    for (size_t i = 0; i < sizeof all / sizeof all[0]; i++)
        sym(lib, all[i]);
    if (failures) return 1;
    check(strcmp(f.get_version(), "2.0") == 0, "fmi2GetVersion is 2.0");
    check(strcmp(f.get_types_platform(), "default") == 0, "fmi2GetTypesPlatform is default");

    snprintf(uri, sizeof uri, "file://%s/resources", dir);
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2Component bad =
        f.instantiate("bad", fmi2CoSimulation, "{not-the-guid}", uri, &cb, fmi2False, fmi2False);
    check(bad == NULL && strstr(last_message, "fmuGUID"), "a wrong GUID is refused and logged");
    bad = f.instantiate("me", fmi2ModelExchange, guid, uri, &cb, fmi2False, fmi2False);
    check(bad == NULL && strstr(last_message, "Co-Simulation"), "Model Exchange is refused");

    fmi2Component c = f.instantiate("host", fmi2CoSimulation, guid, uri, &cb, fmi2False, fmi2False);
    if (!c) {
        fprintf(stderr, "FAIL: fmi2Instantiate: %s\n", last_message);
        return 1;
    }
    size_t max_rows = (size_t)lround(t_end / step) + 2;
    double *trace = malloc(sizeof(double) * max_rows * (n_out + 1));
    double *again = malloc(sizeof(double) * max_rows * (n_out + 1));
    size_t rows = 0, rows2 = 0;
    if (!trace || !again) return 1;
    int rc = run(&f, c, step, t_end, out_vr, n_out, set, n_set, trace, max_rows, &rows);
    check(rc == 0, "the run completes");
    double last = -1;
    check(f.get_real_status(c, fmi2LastSuccessfulTime, &last) == fmi2OK &&
              fabs(last - t_end) < 1e-9,
          "fmi2LastSuccessfulTime is the end time");
    /* Bad calls are refused with a message and leave the instance usable. */
    messages = 0;
    check(f.do_step(c, t_end + 1.0, step, fmi2True) == fmi2Error && messages == 1 &&
              strstr(last_message, "currentCommunicationPoint"),
          "a step from the wrong time is refused and logged");
    fmi2ValueReference vr0 = 0;
    double huge = 1e300;
    check(f.set_real(c, &vr0, 1, &huge) == fmi2Error && strstr(last_message, "must be in"),
          "an out-of-range input is refused, naming the range");
    fmi2ValueReference none = 999999;
    double v;
    fmi2Integer iv;
    check(f.get_real(c, &none, 1, &v) == fmi2Error, "an unknown value reference is refused");
    check(f.get_integer(c, NULL, 0, &iv) == fmi2OK, "an empty fmi2GetInteger succeeds");
    check(f.cancel_step(c) != fmi2Error, "fmi2CancelStep with nothing pending");
    check(f.do_step(c, t_end, step, fmi2True) == fmi2OK, "the instance still steps");
    /* Reset and the same run again: the same trace, bit for bit. */
    check(f.reset(c) == fmi2OK, "fmi2Reset");
    rc = run(&f, c, step, t_end, out_vr, n_out, set, n_set, again, max_rows, &rows2);
    check(rc == 0 && rows2 == rows &&
              memcmp(trace, again, sizeof(double) * rows * (n_out + 1)) == 0,
          "after fmi2Reset the same run gives the same trace");
    check(f.terminate(c) == fmi2OK, "fmi2Terminate");
    check(f.do_step(c, t_end, step, fmi2True) == fmi2Error, "no step after fmi2Terminate");
    f.free_instance(c);

    FILE *o = fopen(out, "w");
    if (!o) return 1;
    for (size_t r = 0; r < rows; r++)
        for (size_t i = 0; i <= n_out; i++)
            fprintf(o, "%.17g%c", trace[r * (n_out + 1) + i], i == n_out ? '\n' : ',');
    fclose(o);
    free(trace);
    free(again);
    dlclose(lib);
    return failures ? 1 : 0;
}
