/* FMI 2.0 status shim in front of pythonfmu's export library.
 *
 * pythonfmu 0.7.0 lets a Python slave return only fmi2OK, fmi2Discard (do_step
 * returns False) or fmi2Fatal (any exception, which also tears the instance down).
 * FMI 2.0 wants fmi2Error for a bad parameter or a bad input, with the instance
 * left usable for fmi2Reset or fmi2SetFMUstate. This library is the FMU's binary:
 * it forwards every FMI function to pythonfmu's library (shipped beside it as
 * libpythonfmu-export.so) and returns the worse of pythonfmu's status and the
 * status the slave reported during the call through flexbeam_report_status()
 * (called from Python with ctypes). The report lives in a thread-local variable,
 * reset at the start of every call: FMI calls on one instance are sequential and
 * the Python slave runs synchronously inside them, so no instance mapping is needed.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <stdio.h>
#include <string.h>

#include "fmi2Functions.h"

static __thread int reported = fmi2OK;

/* Called by the slave (Python, ctypes): the status the current call must return at least. */
__attribute__((visibility("default"))) void flexbeam_report_status(int status)
{
    if (status > reported)
        reported = status;
}

static void *handle = NULL;

/* Unloading the shim (the master's dlclose) unloads pythonfmu's library with it, as
 * if the master had loaded that one directly: left loaded, its static destructors
 * would run at process exit, after Python's finalization, and corrupt the heap. */
__attribute__((destructor)) static void unload(void)
{
    if (handle != NULL)
        dlclose(handle);
}

static void *library(void)
{
    if (handle == NULL) {
        Dl_info info;
        char path[4096];
        if (!dladdr((void *)&library, &info) || info.dli_fname == NULL)
            return NULL;
        const char *slash = strrchr(info.dli_fname, '/');
        size_t dir = slash ? (size_t)(slash - info.dli_fname) : 0;
        snprintf(path, sizeof path, "%.*s/libpythonfmu-export.so", (int)dir, info.dli_fname);
        handle = dlopen(path, RTLD_NOW | RTLD_LOCAL);
        if (handle == NULL)
            fprintf(stderr, "flexbeam FMU: cannot load %s: %s\n", path, dlerror());
    }
    return handle;
}

#define TARGET(name) \
    static name##TYPE *target = NULL; \
    if (target == NULL) { \
        void *lib = library(); \
        target = lib ? (name##TYPE *)dlsym(lib, #name) : NULL; \
    }

/* A status function: reset the report, forward, return the worse status. */
#define STATUS(name, params, args) \
    fmi2Status name params { \
        TARGET(name) \
        if (target == NULL) return fmi2Fatal; \
        reported = fmi2OK; \
        fmi2Status status = target args; \
        return status > (fmi2Status)reported ? status : (fmi2Status)reported; \
    }

const char *fmi2GetTypesPlatform(void)
{
    TARGET(fmi2GetTypesPlatform)
    return target ? target() : fmi2TypesPlatform;
}

const char *fmi2GetVersion(void)
{
    TARGET(fmi2GetVersion)
    return target ? target() : fmi2Version;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn)
{
    TARGET(fmi2Instantiate)
    if (target == NULL)
        return NULL;
    reported = fmi2OK;
    fmi2Component c = target(instanceName, fmuType, fmuGUID, fmuResourceLocation, functions,
                             visible, loggingOn);
    if (c != NULL && reported >= fmi2Error) {
        fmi2FreeInstance(c);
        return NULL;
    }
    return c;
}

void fmi2FreeInstance(fmi2Component c)
{
    TARGET(fmi2FreeInstance)
    if (target != NULL)
        target(c);
}

STATUS(fmi2SetDebugLogging, (fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]),
       (c, on, n, cat))
STATUS(fmi2SetupExperiment, (fmi2Component c, fmi2Boolean tolDef, fmi2Real tol, fmi2Real start,
                             fmi2Boolean stopDef, fmi2Real stop),
       (c, tolDef, tol, start, stopDef, stop))
STATUS(fmi2EnterInitializationMode, (fmi2Component c), (c))
STATUS(fmi2ExitInitializationMode, (fmi2Component c), (c))
STATUS(fmi2Terminate, (fmi2Component c), (c))
STATUS(fmi2Reset, (fmi2Component c), (c))
STATUS(fmi2GetReal, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]),
       (c, vr, n, v))
STATUS(fmi2GetInteger, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]),
       (c, vr, n, v))
STATUS(fmi2GetBoolean, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]),
       (c, vr, n, v))
STATUS(fmi2GetString, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]),
       (c, vr, n, v))
STATUS(fmi2SetReal, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]),
       (c, vr, n, v))
STATUS(fmi2SetInteger,
       (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]),
       (c, vr, n, v))
STATUS(fmi2SetBoolean,
       (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]),
       (c, vr, n, v))
STATUS(fmi2SetString,
       (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]),
       (c, vr, n, v))
STATUS(fmi2GetFMUstate, (fmi2Component c, fmi2FMUstate *s), (c, s))
STATUS(fmi2SetFMUstate, (fmi2Component c, fmi2FMUstate s), (c, s))
STATUS(fmi2FreeFMUstate, (fmi2Component c, fmi2FMUstate *s), (c, s))
STATUS(fmi2SerializedFMUstateSize, (fmi2Component c, fmi2FMUstate s, size_t *n), (c, s, n))
STATUS(fmi2SerializeFMUstate, (fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n),
       (c, s, b, n))
STATUS(fmi2DeSerializeFMUstate, (fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate *s),
       (c, b, n, s))
STATUS(fmi2GetDirectionalDerivative,
       (fmi2Component c, const fmi2ValueReference u[], size_t nu, const fmi2ValueReference k[],
        size_t nk, const fmi2Real dk[], fmi2Real du[]),
       (c, u, nu, k, nk, dk, du))
STATUS(fmi2SetRealInputDerivatives,
       (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer order[],
        const fmi2Real v[]),
       (c, vr, n, order, v))
STATUS(fmi2GetRealOutputDerivatives,
       (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer order[],
        fmi2Real v[]),
       (c, vr, n, order, v))
STATUS(fmi2DoStep, (fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior),
       (c, t, h, noSetPrior))
STATUS(fmi2CancelStep, (fmi2Component c), (c))
STATUS(fmi2GetStatus, (fmi2Component c, const fmi2StatusKind s, fmi2Status *v), (c, s, v))
STATUS(fmi2GetRealStatus, (fmi2Component c, const fmi2StatusKind s, fmi2Real *v), (c, s, v))
STATUS(fmi2GetIntegerStatus, (fmi2Component c, const fmi2StatusKind s, fmi2Integer *v), (c, s, v))
STATUS(fmi2GetBooleanStatus, (fmi2Component c, const fmi2StatusKind s, fmi2Boolean *v), (c, s, v))
STATUS(fmi2GetStringStatus, (fmi2Component c, const fmi2StatusKind s, fmi2String *v), (c, s, v))
