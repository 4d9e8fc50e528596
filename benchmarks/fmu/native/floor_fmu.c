/* The FMPy floor: a minimal native FMI 2.0 co-simulation FMU that does no work.
 *
 * It has N_OUTPUTS Real outputs (value references 0 .. N_OUTPUTS - 1), no inputs and no
 * parameters; a doStep only moves its time on and sets every output to the time
 * reached. Timed in a master beside the flexbeam FMU with as many outputs, it is what
 * the master itself costs per step (its loop, its calls, its recorder), which no FMU
 * can go below. benchmarks/fmu/native_fmus.py compiles it, writes its modelDescription.xml
 * and zips it:
 *
 *   cc -shared -fPIC -O2 -I<fmpy>/c-code -DN_OUTPUTS=20 -DFLOOR_GUID='"{...}"' \
 *      -o flexbeam_floor.so floor_fmu.c
 *
 * Every function a co-simulation master may call is here. The capabilities the model
 * description does not declare (FMU state, derivatives, asynchronous steps) return
 * fmi2Error with a logged message, as do calls in the wrong state.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#ifndef N_OUTPUTS
#error "compile with -DN_OUTPUTS=<number of Real outputs>"
#endif
#ifndef FLOOR_GUID
#error "compile with -DFLOOR_GUID='\"<the guid of modelDescription.xml>\"'"
#endif

typedef enum { INSTANTIATED, INITIALIZING, STEPPING, TERMINATED } Phase;

typedef struct {
    fmi2CallbackFunctions cb;
    char name[128];
    int logging;
    Phase phase;
    double time;
    double y[N_OUTPUTS];
} Floor;

static fmi2Status fail(Floor *f, const char *function, const char *message) {
    if (f->cb.logger)
        f->cb.logger(f->cb.componentEnvironment, f->name, fmi2Error, "logStatusError",
                     "%s: %s", function, message);
    return fmi2Error;
}

static fmi2Status unsupported(fmi2Component c, const char *function) {
    return fail((Floor *)c, function, "not supported by this FMU (see modelDescription.xml)");
}

static void set_outputs(Floor *f) {
    for (int i = 0; i < N_OUTPUTS; i++) f->y[i] = f->time;
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cats[]) {
    (void)n;
    (void)cats;
    ((Floor *)c)->logging = on;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String resources,
                              const fmi2CallbackFunctions *cb, fmi2Boolean visible,
                              fmi2Boolean logging) {
    (void)resources;
    (void)visible;
    if (!cb || !cb->allocateMemory || !cb->freeMemory) return NULL;
    const char *problem = type != fmi2CoSimulation ? "this FMU is for co-simulation only"
                          : !guid || strcmp(guid, FLOOR_GUID) ? "the GUID is not this FMU's"
                                                              : NULL;
    if (problem) {
        if (cb->logger)
            cb->logger(cb->componentEnvironment, name, fmi2Error, "logStatusError",
                       "fmi2Instantiate: %s", problem);
        return NULL;
    }
    Floor *f = cb->allocateMemory(1, sizeof *f);
    if (!f) return NULL;
    f->cb = *cb;
    snprintf(f->name, sizeof f->name, "%s", name ? name : "");
    f->logging = logging;
    f->phase = INSTANTIATED;
    set_outputs(f);
    return f;
}

void fmi2FreeInstance(fmi2Component c) {
    Floor *f = c;
    if (f) f->cb.freeMemory(f);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tol_defined, fmi2Real tol,
                               fmi2Real start, fmi2Boolean stop_defined, fmi2Real stop) {
    Floor *f = c;
    (void)tol_defined;
    (void)tol;
    (void)stop_defined;
    (void)stop;
    if (f->phase != INSTANTIATED) return fail(f, "fmi2SetupExperiment", "only before initialization");
    f->time = start;
    set_outputs(f);
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    Floor *f = c;
    if (f->phase != INSTANTIATED) return fail(f, "fmi2EnterInitializationMode", "only once, after instantiation");
    f->phase = INITIALIZING;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    Floor *f = c;
    if (f->phase != INITIALIZING) return fail(f, "fmi2ExitInitializationMode", "not in initialization mode");
    f->phase = STEPPING;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    ((Floor *)c)->phase = TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    Floor *f = c;
    f->phase = INSTANTIATED;
    f->time = 0.0;
    set_outputs(f);
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real value[]) {
    Floor *f = c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] >= N_OUTPUTS) return fail(f, "fmi2GetReal", "no such value reference");
        value[i] = f->y[vr[i]];
    }
    return fmi2OK;
}

/* no Integer, Boolean or String variables, nothing settable: only empty requests succeed */
#define NO_VARIABLES(function, ...)                                                      \
    fmi2Status function(fmi2Component c, const fmi2ValueReference vr[], size_t n,       \
                        __VA_ARGS__) {                                                  \
        (void)vr;                                                                       \
        (void)value;                                                                    \
        return n == 0 ? fmi2OK : fail((Floor *)c, #function, "no such value reference"); \
    }
NO_VARIABLES(fmi2GetInteger, fmi2Integer value[])
NO_VARIABLES(fmi2GetBoolean, fmi2Boolean value[])
NO_VARIABLES(fmi2GetString, fmi2String value[])
NO_VARIABLES(fmi2SetReal, const fmi2Real value[])
NO_VARIABLES(fmi2SetInteger, const fmi2Integer value[])
NO_VARIABLES(fmi2SetBoolean, const fmi2Boolean value[])
NO_VARIABLES(fmi2SetString, const fmi2String value[])

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean no_set_state) {
    Floor *f = c;
    (void)no_set_state;
    if (f->phase != STEPPING) return fail(f, "fmi2DoStep", "not initialized");
    if (!(h > 0.0)) return fail(f, "fmi2DoStep", "the step size must be positive");
    f->time = t + h;
    set_outputs(f);
    return fmi2OK;
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    Floor *f = c;
    if (s != fmi2LastSuccessfulTime) return unsupported(c, "fmi2GetRealStatus");
    *value = f->time;
    return fmi2OK;
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) {
    (void)s;
    return unsupported(c, "fmi2GetFMUstate");
}
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) {
    (void)s;
    return unsupported(c, "fmi2SetFMUstate");
}
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) {
    (void)s;
    return unsupported(c, "fmi2FreeFMUstate");
}
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *size) {
    (void)s;
    (void)size;
    return unsupported(c, "fmi2SerializedFMUstateSize");
}
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte bytes[], size_t size) {
    (void)s;
    (void)bytes;
    (void)size;
    return unsupported(c, "fmi2SerializeFMUstate");
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size,
                                   fmi2FMUstate *s) {
    (void)bytes;
    (void)size;
    (void)s;
    return unsupported(c, "fmi2DeSerializeFMUstate");
}
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference k[], size_t nk,
                                        const fmi2Real dk[], fmi2Real du[]) {
    (void)u, (void)nu, (void)k, (void)nk, (void)dk, (void)du;
    return unsupported(c, "fmi2GetDirectionalDerivative");
}
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    (void)vr, (void)n, (void)order, (void)value;
    return unsupported(c, "fmi2SetRealInputDerivatives");
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                        const fmi2Integer order[], fmi2Real value[]) {
    (void)vr, (void)n, (void)order, (void)value;
    return unsupported(c, "fmi2GetRealOutputDerivatives");
}
fmi2Status fmi2CancelStep(fmi2Component c) { return unsupported(c, "fmi2CancelStep"); }
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    (void)s;
    (void)value;
    return unsupported(c, "fmi2GetStatus");
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)s;
    (void)value;
    return unsupported(c, "fmi2GetIntegerStatus");
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    (void)s;
    (void)value;
    return unsupported(c, "fmi2GetBooleanStatus");
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)s;
    (void)value;
    return unsupported(c, "fmi2GetStringStatus");
}
