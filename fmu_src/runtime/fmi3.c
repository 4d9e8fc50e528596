/* The FMI 3.0 functions of the flexbeam FMU: co-simulation and Model Exchange, over the
 * same slave as the FMI 2.0 ones (fmi2.c); one library exports both.
 *
 * One state machine (FMI 3.0, 2.3, 3.2 and 4.2): the states each function is allowed in
 * are one mask per function (MASK_fmi3X below), with a bit for the functions of only
 * one interface; BEGIN(fmi3X) names the call once, finds the instance behind the handle
 * (a stale or foreign handle is refused without being read) and refuses the call in
 * any other state with fmi3Error, naming the call and the state. A refusal changes
 * nothing, and the instance stays usable.
 *
 * What the FMU declares, and so does: Float64, Int32 and String variables (the FMI 2.0
 * FMU's Real, Integer and String), all scalars; the independent variable time;
 * co-simulation without event mode, intermediate update or early return (fmi3DoStep
 * returns when the whole step is done, or refused); Model Exchange without event
 * indicators; FMU states and their serialization; the variable dependencies of
 * ModelStructure; directional derivatives (the slave's Jacobian, as in FMI 2.0). What it
 * does not declare is refused with fmi3Error and a message saying what the FMU has
 * instead: the other variable types (any value reference), clocks, Scheduled Execution,
 * configuration mode, event mode in co-simulation, adjoint derivatives, output
 * derivatives, fmi3EvaluateDiscreteStates. */
#define _GNU_SOURCE
#include "core.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"

/* -- the state machine ------------------------------------------------------------------ */
enum { INSTANTIATED, INITIALIZATION_MODE, EVENT_MODE, CONTINUOUS_TIME_MODE, STEP_MODE,
       TERMINATED, ERROR_STATE, N_STATES, FATAL_STATE = STATE_FATAL };
static const char *const STATE_NAMES[N_STATES] = {
    "instantiated", "initializationMode", "eventMode", "continuousTimeMode", "stepMode",
    "terminated", "error"};

#define RUNNING (BIT(EVENT_MODE) | BIT(CONTINUOUS_TIME_MODE) | BIT(STEP_MODE))
#define LIVE (BIT(INSTANTIATED) | BIT(INITIALIZATION_MODE) | RUNNING | BIT(TERMINATED) | \
              BIT(ERROR_STATE))
#define READABLE (LIVE & ~BIT(INSTANTIATED))
#define WRITABLE (BIT(INSTANTIATED) | BIT(INITIALIZATION_MODE) | RUNNING)
#define PARAMETERS_OPEN (BIT(INSTANTIATED) | BIT(INITIALIZATION_MODE))
#define ME_AFTER_INIT (ME_ONLY | BIT(EVENT_MODE) | BIT(CONTINUOUS_TIME_MODE) | \
                       BIT(TERMINATED) | BIT(ERROR_STATE))

#define MASK_fmi3SetDebugLogging LIVE
#define MASK_fmi3EnterInitializationMode BIT(INSTANTIATED)
#define MASK_fmi3ExitInitializationMode BIT(INITIALIZATION_MODE)
#define MASK_fmi3EnterEventMode RUNNING /* co-simulation: refused, it has no event mode */
#define MASK_fmi3Terminate RUNNING
#define MASK_fmi3Reset LIVE
#define MASK_fmi3GetFloat32 READABLE
#define MASK_fmi3GetFloat64 READABLE
#define MASK_fmi3GetInt8 READABLE
#define MASK_fmi3GetUInt8 READABLE
#define MASK_fmi3GetInt16 READABLE
#define MASK_fmi3GetUInt16 READABLE
#define MASK_fmi3GetInt32 READABLE
#define MASK_fmi3GetUInt32 READABLE
#define MASK_fmi3GetInt64 READABLE
#define MASK_fmi3GetUInt64 READABLE
#define MASK_fmi3GetBoolean READABLE
#define MASK_fmi3GetString READABLE
#define MASK_fmi3GetBinary READABLE
#define MASK_fmi3GetClock READABLE
#define MASK_fmi3SetFloat32 WRITABLE
#define MASK_fmi3SetFloat64 WRITABLE
#define MASK_fmi3SetInt8 WRITABLE
#define MASK_fmi3SetUInt8 WRITABLE
#define MASK_fmi3SetInt16 WRITABLE
#define MASK_fmi3SetUInt16 WRITABLE
#define MASK_fmi3SetInt32 WRITABLE
#define MASK_fmi3SetUInt32 WRITABLE
#define MASK_fmi3SetInt64 WRITABLE
#define MASK_fmi3SetUInt64 WRITABLE
#define MASK_fmi3SetBoolean WRITABLE
#define MASK_fmi3SetString WRITABLE
#define MASK_fmi3SetBinary WRITABLE
#define MASK_fmi3SetClock WRITABLE
#define MASK_fmi3GetNumberOfVariableDependencies LIVE
#define MASK_fmi3GetVariableDependencies LIVE
#define MASK_fmi3GetFMUState LIVE
#define MASK_fmi3SetFMUState LIVE
#define MASK_fmi3FreeFMUState LIVE
#define MASK_fmi3SerializedFMUStateSize LIVE
#define MASK_fmi3SerializeFMUState LIVE
#define MASK_fmi3DeserializeFMUState LIVE
#define MASK_fmi3GetDirectionalDerivative READABLE
#define MASK_fmi3GetAdjointDerivative READABLE
#define MASK_fmi3EnterConfigurationMode LIVE
#define MASK_fmi3ExitConfigurationMode LIVE
#define MASK_fmi3GetIntervalDecimal LIVE
#define MASK_fmi3GetIntervalFraction LIVE
#define MASK_fmi3GetShiftDecimal LIVE
#define MASK_fmi3GetShiftFraction LIVE
#define MASK_fmi3SetIntervalDecimal LIVE
#define MASK_fmi3SetIntervalFraction LIVE
#define MASK_fmi3SetShiftDecimal LIVE
#define MASK_fmi3SetShiftFraction LIVE
#define MASK_fmi3EvaluateDiscreteStates LIVE
#define MASK_fmi3UpdateDiscreteStates (BIT(EVENT_MODE) | BIT(STEP_MODE)) /* co-simulation: refused */
#define MASK_fmi3EnterContinuousTimeMode (ME_ONLY | BIT(EVENT_MODE))
#define MASK_fmi3CompletedIntegratorStep (ME_ONLY | BIT(CONTINUOUS_TIME_MODE))
#define MASK_fmi3SetTime (ME_ONLY | BIT(EVENT_MODE) | BIT(CONTINUOUS_TIME_MODE))
#define MASK_fmi3SetContinuousStates (ME_ONLY | BIT(CONTINUOUS_TIME_MODE))
#define MASK_fmi3GetContinuousStateDerivatives ME_AFTER_INIT
#define MASK_fmi3GetEventIndicators (ME_AFTER_INIT | BIT(INITIALIZATION_MODE))
#define MASK_fmi3GetContinuousStates (ME_AFTER_INIT | BIT(INITIALIZATION_MODE))
#define MASK_fmi3GetNominalsOfContinuousStates (ME_AFTER_INIT | BIT(INSTANTIATED) | \
                                                BIT(INITIALIZATION_MODE))
#define MASK_fmi3GetNumberOfEventIndicators (ME_ONLY | LIVE)
#define MASK_fmi3GetNumberOfContinuousStates (ME_ONLY | LIVE)
#define MASK_fmi3EnterStepMode (CS_ONLY | LIVE) /* refused: step mode follows initialization */
#define MASK_fmi3GetOutputDerivatives (CS_ONLY | READABLE)
#define MASK_fmi3DoStep (CS_ONLY | BIT(STEP_MODE))
#define MASK_fmi3ActivateModelPartition LIVE

#define BEGIN(F) \
    int refused_; \
    Instance *in = instance_begin(c, #F, MASK_##F, STATE_NAMES, N_STATES, &refused_); \
    if (in == NULL) \
        return (fmi3Status)refused_;

#define NO_EVENT_MODE "the co-simulation has no event mode (hasEventMode is false): " \
                      "instantiate it with eventModeUsed = false"
#define NO_CLOCKS "the FMU has no clocks"

/* -- instances ------------------------------------------------------------------------ */
static void emit(Instance *in, int status, const char *category, const char *message)
{
    ((fmi3LogMessageCallback)in->logger)(in->environment, (fmi3Status)status, category,
                                         message);
}

const char *fmi3GetVersion(void) { return fmi3Version; }

/* A new instance (NULL on failure, logged). `refusal`: what the master asked for that the
 * FMU does not do (NULL: nothing), which fails the instantiation. */
static fmi3Instance instantiate(const char *call, fmi3String instanceName,
                                fmi3String instantiationToken, fmi3String resourcePath,
                                fmi3Boolean loggingOn, int exchange, void *environment,
                                fmi3LogMessageCallback logMessage, const char *refusal)
{
    Instance *in = instance_new(instanceName, NULL, emit, (void *)logMessage, environment,
                                loggingOn);
    if (in == NULL)
        return NULL;
    in->call = call;
    in->version = 3;
    in->exchange = exchange;
    char token[128];
    if (refusal)
        logf_status(in, ERROR, "%s: %s", call, refusal);
    else if (set_resource_path(in, resourcePath) != 0)
        logf_status(in, ERROR, "%s: no resourcePath: the FMU needs the path of its unpacked "
                               "resources folder", call);
    else if (instantiationToken &&
             model_attribute(in->resources, "instantiationToken", token, sizeof token) == 0 &&
             strcmp(token, instantiationToken))
        logf_status(in, ERROR, "%s: instantiationToken %.200s is not this FMU's (%s): the model "
                               "description and the binary are of different builds",
                    call, instantiationToken, token);
    else if (exchange && !offers_exchange(in))
        logf_status(in, ERROR, "%s: this FMU was built for co-simulation only; build it with "
                               "Model Exchange (build_fmu.py without --interfaces cs)", call);
    else if (instance_start(in) == 0) {
        void *handle = handle_new(in);
        if (handle) {
            in->state = INSTANTIATED;
            return handle;
        }
        instance_stop(in);
    }
    instance_free(in);
    return NULL;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible,
                                          fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage)
{
    (void)visible;
    return instantiate("fmi3InstantiateModelExchange", instanceName, instantiationToken,
                       resourcePath, loggingOn, 1, instanceEnvironment, logMessage, NULL);
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible,
                                         fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
                                         fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate)
{
    /* earlyReturnAllowed only permits an early return, which this FMU never makes
     * (mightReturnEarlyFromDoStep is false); a callback for intermediate updates is
     * never called (providesIntermediateUpdate is false) */
    (void)visible, (void)earlyReturnAllowed, (void)requiredIntermediateVariables,
        (void)intermediateUpdate;
    const char *refusal =
        eventModeUsed ? "eventModeUsed is true, but " NO_EVENT_MODE
        : nRequiredIntermediateVariables > 0
            ? "requiredIntermediateVariables given, but the FMU provides no intermediate "
              "update (providesIntermediateUpdate is false): give none"
            : NULL;
    return instantiate("fmi3InstantiateCoSimulation", instanceName, instantiationToken,
                       resourcePath, loggingOn, 0, instanceEnvironment, logMessage, refusal);
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName,
                                               fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible,
                                               fmi3Boolean loggingOn,
                                               fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage,
                                               fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption)
{
    (void)visible, (void)clockUpdate, (void)lockPreemption, (void)unlockPreemption;
    return instantiate("fmi3InstantiateScheduledExecution", instanceName, instantiationToken,
                       resourcePath, loggingOn, 0, instanceEnvironment, logMessage,
                       "the FMU has no Scheduled Execution interface: instantiate it for "
                       "co-simulation or Model Exchange");
}

void fmi3FreeInstance(fmi3Instance c)
{
    Instance *in = handle_release(c);
    if (in == NULL) {
        fprintf(stderr, "flexbeam FMU: fmi3FreeInstance on %p, which is not a live instance "
                        "(freed already?): ignored\n", c);
        return;
    }
    instance_stop(in);
    instance_free(in);
}

fmi3Status fmi3SetDebugLogging(fmi3Instance c, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[])
{
    BEGIN(fmi3SetDebugLogging)
    return (fmi3Status)set_categories(in, loggingOn, nCategories, categories);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance c, fmi3Boolean toleranceDefined,
                                       fmi3Float64 tolerance, fmi3Float64 startTime,
                                       fmi3Boolean stopTimeDefined, fmi3Float64 stopTime)
{
    (void)stopTimeDefined, (void)stopTime;
    BEGIN(fmi3EnterInitializationMode)
    int status = slave_call(in, "setup", "dd", startTime, toleranceDefined ? tolerance : NAN);
    if (status < ERROR)
        in->state = INITIALIZATION_MODE;
    return (fmi3Status)status;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance c)
{
    BEGIN(fmi3ExitInitializationMode)
    int status = slave_call(in, "exit_initialization", "");
    if (in->state != FATAL_STATE) /* fmi3Reset recovers from the error state */
        in->state = status >= ERROR ? ERROR_STATE : in->exchange ? EVENT_MODE : STEP_MODE;
    in->stale = in->exchange ? STALE_OUTPUTS | STALE_DERIVATIVES : STALE_STATES | STALE_DERIVATIVES;
    return (fmi3Status)status;
}

fmi3Status fmi3EnterEventMode(fmi3Instance c)
{
    BEGIN(fmi3EnterEventMode)
    if (!in->exchange)
        return refuse(in, "fmi3EnterEventMode: " NO_EVENT_MODE);
    in->state = EVENT_MODE;
    return fmi3OK;
}

fmi3Status fmi3Terminate(fmi3Instance c)
{
    if (terminated_at_exit(c, TERMINATED))
        return fmi3OK;
    BEGIN(fmi3Terminate)
    in->state = TERMINATED;
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance c)
{
    BEGIN(fmi3Reset)
    int status = slave_reset(in);
    if (status < ERROR)
        in->state = INSTANTIATED;
    in->stale = STALE_OUTPUTS | STALE_DERIVATIVES | STALE_STATES;
    return (fmi3Status)status;
}

/* -- variables --------------------------------------------------------------------------- */
/* Every variable is a scalar: one value per value reference. */
static int check_values(Instance *in, size_t nValueReferences, size_t nValues)
{
    if (nValues != nValueReferences)
        return refuse(in, "%s: nValues is %zu for %zu value references; every variable of the "
                          "FMU is a scalar: give one value per value reference", in->call,
                      nValues, nValueReferences);
    return OK;
}

/* The independent variable, time, has the value reference after the slave's variables. */
static int is_time(const Instance *in, fmi3ValueReference vr)
{
    return vr == in->slave.n_vars;
}

/* get_reals, and the time where the time is asked for. */
static int get_float64(Instance *in, const fmi3ValueReference vr[], size_t n, double out[])
{
    size_t k = 0;
    while (k < n && vr && !is_time(in, vr[k]))
        k++;
    int status = get_reals(in, vr, k, out);
    if (k == n || status >= ERROR)
        return status;
    if (out == NULL)
        return refuse(in, "%s: %zu value references, but a NULL array", in->call, n);
    if (in->stale & STALE_STATES) { /* a co-simulation's time: the slave's */
        int refreshed = slave_refresh(in, STALE_STATES);
        status = refreshed > status ? refreshed : status;
        if (status >= ERROR)
            return status;
    }
    out[k] = in->slave.buffer[TIME][0];
    int rest = get_float64(in, vr + k + 1, n - k - 1, out + k + 1);
    return rest > status ? rest : status;
}

fmi3Status fmi3GetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                          fmi3Float64 values[], size_t nValues)
{
    BEGIN(fmi3GetFloat64)
    int status = check_values(in, nvr, nValues);
    return (fmi3Status)(status != OK ? status : get_float64(in, vr, nvr, values));
}

fmi3Status fmi3SetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Float64 values[], size_t nValues)
{
    BEGIN(fmi3SetFloat64)
    int status = check_values(in, nvr, nValues);
    for (size_t i = 0; status == OK && vr && i < nvr; i++)
        if (is_time(in, vr[i]))
            return refuse(in, "fmi3SetFloat64: value reference %u is the independent variable "
                              "time, which %s sets; nothing set", (unsigned)vr[i],
                          in->exchange ? "fmi3SetTime" : "fmi3DoStep");
    return (fmi3Status)(status != OK ? status
                        : set_reals(in, vr, nvr, values, (PARAMETERS_OPEN & BIT(in->state)) != 0));
}

fmi3Status fmi3GetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                        fmi3Int32 values[], size_t nValues)
{
    BEGIN(fmi3GetInt32)
    int status = check_values(in, nvr, nValues);
    if (status == OK)
        status = check_refs(in, "Int32", vr, nvr, values, INTEGER_KINDS);
    return (fmi3Status)(status != OK || nvr == 0 ? status : slave_get_ints(in, vr, nvr, values));
}

fmi3Status fmi3SetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                        const fmi3Int32 values[], size_t nValues)
{
    BEGIN(fmi3SetInt32)
    int status = check_values(in, nvr, nValues);
    if (status == OK)
        status = check_settable(in, "Int32", vr, nvr, values, INTEGER_KINDS,
                                (PARAMETERS_OPEN & BIT(in->state)) != 0);
    return (fmi3Status)(status != OK || nvr == 0 ? status : slave_set_ints(in, vr, nvr, values));
}

fmi3Status fmi3GetString(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                         fmi3String values[], size_t nValues)
{
    BEGIN(fmi3GetString)
    int status = check_values(in, nvr, nValues);
    if (status == OK)
        status = check_refs(in, "String", vr, nvr, values, STRING_KINDS);
    return (fmi3Status)(status != OK || nvr == 0 ? status
                                                 : slave_get_strings(in, vr, nvr, values));
}

fmi3Status fmi3SetString(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                         const fmi3String values[], size_t nValues)
{
    BEGIN(fmi3SetString)
    int status = check_values(in, nvr, nValues);
    if (status == OK)
        status = check_settable(in, "String", vr, nvr, values, STRING_KINDS,
                                (PARAMETERS_OPEN & BIT(in->state)) != 0);
    return (fmi3Status)(status != OK || nvr == 0 ? status
                                                 : slave_set_strings(in, vr, nvr, values));
}

/* The types the FMU has no variables of: every value reference is refused, naming what
 * it is; only an empty call succeeds. */
#define NO_VARIABLES(F, ARRAY, TYPE) \
    fmi3Status F(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, ARRAY, \
                 size_t nValues) \
    { \
        BEGIN(F) \
        int status = check_values(in, nvr, nValues); \
        return (fmi3Status)(status != OK ? status : check_refs(in, TYPE, vr, nvr, values, "")); \
    }
NO_VARIABLES(fmi3GetFloat32, fmi3Float32 values[], "Float32")
NO_VARIABLES(fmi3GetInt8, fmi3Int8 values[], "Int8")
NO_VARIABLES(fmi3GetUInt8, fmi3UInt8 values[], "UInt8")
NO_VARIABLES(fmi3GetInt16, fmi3Int16 values[], "Int16")
NO_VARIABLES(fmi3GetUInt16, fmi3UInt16 values[], "UInt16")
NO_VARIABLES(fmi3GetUInt32, fmi3UInt32 values[], "UInt32")
NO_VARIABLES(fmi3GetInt64, fmi3Int64 values[], "Int64")
NO_VARIABLES(fmi3GetUInt64, fmi3UInt64 values[], "UInt64")
NO_VARIABLES(fmi3GetBoolean, fmi3Boolean values[], "Boolean")
NO_VARIABLES(fmi3SetFloat32, const fmi3Float32 values[], "Float32")
NO_VARIABLES(fmi3SetInt8, const fmi3Int8 values[], "Int8")
NO_VARIABLES(fmi3SetUInt8, const fmi3UInt8 values[], "UInt8")
NO_VARIABLES(fmi3SetInt16, const fmi3Int16 values[], "Int16")
NO_VARIABLES(fmi3SetUInt16, const fmi3UInt16 values[], "UInt16")
NO_VARIABLES(fmi3SetUInt32, const fmi3UInt32 values[], "UInt32")
NO_VARIABLES(fmi3SetInt64, const fmi3Int64 values[], "Int64")
NO_VARIABLES(fmi3SetUInt64, const fmi3UInt64 values[], "UInt64")
NO_VARIABLES(fmi3SetBoolean, const fmi3Boolean values[], "Boolean")

fmi3Status fmi3GetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                         size_t valueSizes[], fmi3Binary values[], size_t nValues)
{
    (void)valueSizes;
    BEGIN(fmi3GetBinary)
    int status = check_values(in, nvr, nValues);
    return (fmi3Status)(status != OK ? status : check_refs(in, "Binary", vr, nvr, values, ""));
}

fmi3Status fmi3SetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                         const size_t valueSizes[], const fmi3Binary values[], size_t nValues)
{
    (void)valueSizes;
    BEGIN(fmi3SetBinary)
    int status = check_values(in, nvr, nValues);
    return (fmi3Status)(status != OK ? status : check_refs(in, "Binary", vr, nvr, values, ""));
}

fmi3Status fmi3GetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                        fmi3Clock values[])
{
    BEGIN(fmi3GetClock)
    return (fmi3Status)check_refs(in, "Clock", vr, nvr, values, "");
}

fmi3Status fmi3SetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                        const fmi3Clock values[])
{
    BEGIN(fmi3SetClock)
    return (fmi3Status)check_refs(in, "Clock", vr, nvr, values, "");
}

/* -- variable dependencies (the ModelStructure's, of outputs and state derivatives) ---- */
fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance c, fmi3ValueReference valueReference,
                                               size_t *nDependencies)
{
    BEGIN(fmi3GetNumberOfVariableDependencies)
    if (nDependencies == NULL)
        return refuse(in, "fmi3GetNumberOfVariableDependencies: NULL pointer for the number");
    return (fmi3Status)slave_dependencies(in, valueReference, NULL, 0, nDependencies);
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance c, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[],
                                       fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[],
                                       fmi3DependencyKind dependencyKinds[], size_t nDependencies)
{
    BEGIN(fmi3GetVariableDependencies)
    if (nDependencies > 0 && (elementIndicesOfDependent == NULL || independents == NULL ||
                              elementIndicesOfIndependents == NULL || dependencyKinds == NULL))
        return refuse(in, "fmi3GetVariableDependencies: %zu dependencies, but a NULL array",
                      nDependencies);
    size_t n;
    int status = slave_dependencies(in, dependent, independents, nDependencies, &n);
    if (status < ERROR && n != nDependencies)
        return refuse(in, "fmi3GetVariableDependencies: nDependencies is %zu, but value "
                          "reference %u has %zu (fmi3GetNumberOfVariableDependencies)",
                      nDependencies, (unsigned)dependent, n);
    for (size_t i = 0; status < ERROR && i < n; i++) {
        elementIndicesOfDependent[i] = 0; /* scalars */
        elementIndicesOfIndependents[i] = 0;
        dependencyKinds[i] = fmi3Dependent;
    }
    return (fmi3Status)status;
}

/* -- FMU state ----------------------------------------------------------------------------- */
fmi3Status fmi3GetFMUState(fmi3Instance c, fmi3FMUState *FMUState)
{
    BEGIN(fmi3GetFMUState)
    if (FMUState == NULL)
        return refuse(in, "fmi3GetFMUState: NULL pointer for the state");
    return (fmi3Status)state_save(in, FMUState);
}

fmi3Status fmi3SetFMUState(fmi3Instance c, fmi3FMUState FMUState)
{
    BEGIN(fmi3SetFMUState)
    if (FMUState == NULL)
        return refuse(in, "fmi3SetFMUState: the state is NULL; pass one from fmi3GetFMUState or "
                          "fmi3DeserializeFMUState of this instance; nothing changed");
    FmuState *state = state_owned(in, FMUState);
    if (state == NULL)
        return refuse(in, "fmi3SetFMUState: %p is not a state of this instance (freed, or "
                          "from another instance); nothing changed", FMUState);
    int initialized;
    int status = state_restore(in, state, &initialized);
    if (status < ERROR)
        in->state = !initialized ? INSTANTIATED : in->exchange ? EVENT_MODE : STEP_MODE;
    return (fmi3Status)status;
}

fmi3Status fmi3FreeFMUState(fmi3Instance c, fmi3FMUState *FMUState)
{
    BEGIN(fmi3FreeFMUState)
    if (FMUState == NULL || *FMUState == NULL)
        return fmi3OK; /* nothing to free */
    return (fmi3Status)state_free(in, FMUState);
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance c, fmi3FMUState FMUState, size_t *size)
{
    BEGIN(fmi3SerializedFMUStateSize)
    FmuState *state = state_owned(in, FMUState);
    if (state == NULL || size == NULL)
        return refuse(in, "fmi3SerializedFMUStateSize: %s", size ? "not a state of this instance"
                                                                  : "NULL pointer for the size");
    return (fmi3Status)state_size(in, state, size);
}

fmi3Status fmi3SerializeFMUState(fmi3Instance c, fmi3FMUState FMUState,
                                 fmi3Byte serializedState[], size_t size)
{
    BEGIN(fmi3SerializeFMUState)
    FmuState *state = state_owned(in, FMUState);
    if (state == NULL || serializedState == NULL)
        return refuse(in, "fmi3SerializeFMUState: %s",
                      serializedState ? "not a state of this instance" : "NULL buffer");
    return (fmi3Status)state_serialize(in, state, (char *)serializedState, size);
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance c, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState *FMUState)
{
    BEGIN(fmi3DeserializeFMUState)
    if ((serializedState == NULL && size > 0) || FMUState == NULL)
        return refuse(in, "fmi3DeserializeFMUState: NULL %s", FMUState ? "bytes" : "state pointer");
    return (fmi3Status)state_deserialize(in, (const char *)serializedState, size, FMUState);
}

/* -- derivatives ---------------------------------------------------------------------------- */
fmi3Status fmi3GetDirectionalDerivative(fmi3Instance c, const fmi3ValueReference unknowns[],
                                        size_t nUnknowns, const fmi3ValueReference knowns[],
                                        size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                                        fmi3Float64 sensitivity[], size_t nSensitivity)
{
    BEGIN(fmi3GetDirectionalDerivative)
    if (nSeed != nKnowns || nSensitivity != nUnknowns)
        return refuse(in, "fmi3GetDirectionalDerivative: nSeed is %zu for %zu knowns and "
                          "nSensitivity %zu for %zu unknowns; every variable of the FMU is a "
                          "scalar: one value each", nSeed, nKnowns, nSensitivity, nUnknowns);
    int status = check_refs(in, "Float64", unknowns, nUnknowns, sensitivity, REAL_KINDS);
    if (status == OK)
        status = check_refs(in, "Float64", knowns, nKnowns, seed, REAL_KINDS);
    if (status != OK || nUnknowns == 0)
        return (fmi3Status)status;
    return (fmi3Status)slave_directional(in, unknowns, nUnknowns, knowns, nKnowns, seed,
                                         sensitivity);
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance c, const fmi3ValueReference unknowns[],
                                    size_t nUnknowns, const fmi3ValueReference knowns[],
                                    size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                                    fmi3Float64 sensitivity[], size_t nSensitivity)
{
    (void)unknowns, (void)nUnknowns, (void)knowns, (void)nKnowns, (void)seed, (void)nSeed,
        (void)sensitivity, (void)nSensitivity;
    BEGIN(fmi3GetAdjointDerivative)
    return refuse(in, "fmi3GetAdjointDerivative: not provided (providesAdjointDerivatives is "
                      "false)");
}

/* -- what the FMU does not have: configuration mode, clocks, Scheduled Execution -------- */
fmi3Status fmi3EnterConfigurationMode(fmi3Instance c)
{
    BEGIN(fmi3EnterConfigurationMode)
    return refuse(in, "fmi3EnterConfigurationMode: the FMU has no structural parameters");
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance c)
{
    BEGIN(fmi3ExitConfigurationMode)
    return refuse(in, "fmi3ExitConfigurationMode: the FMU has no structural parameters (and "
                      "no configuration mode to leave)");
}

fmi3Status fmi3GetIntervalDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                  fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[])
{
    (void)vr, (void)nvr, (void)intervals, (void)qualifiers;
    BEGIN(fmi3GetIntervalDecimal)
    return refuse(in, "fmi3GetIntervalDecimal: " NO_CLOCKS);
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                   fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier qualifiers[])
{
    (void)vr, (void)nvr, (void)counters, (void)resolutions, (void)qualifiers;
    BEGIN(fmi3GetIntervalFraction)
    return refuse(in, "fmi3GetIntervalFraction: " NO_CLOCKS);
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                               fmi3Float64 shifts[])
{
    (void)vr, (void)nvr, (void)shifts;
    BEGIN(fmi3GetShiftDecimal)
    return refuse(in, "fmi3GetShiftDecimal: " NO_CLOCKS);
}

fmi3Status fmi3GetShiftFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                fmi3UInt64 counters[], fmi3UInt64 resolutions[])
{
    (void)vr, (void)nvr, (void)counters, (void)resolutions;
    BEGIN(fmi3GetShiftFraction)
    return refuse(in, "fmi3GetShiftFraction: " NO_CLOCKS);
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                  const fmi3Float64 intervals[])
{
    (void)vr, (void)nvr, (void)intervals;
    BEGIN(fmi3SetIntervalDecimal)
    return refuse(in, "fmi3SetIntervalDecimal: " NO_CLOCKS);
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                   const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
{
    (void)vr, (void)nvr, (void)counters, (void)resolutions;
    BEGIN(fmi3SetIntervalFraction)
    return refuse(in, "fmi3SetIntervalFraction: " NO_CLOCKS);
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                               const fmi3Float64 shifts[])
{
    (void)vr, (void)nvr, (void)shifts;
    BEGIN(fmi3SetShiftDecimal)
    return refuse(in, "fmi3SetShiftDecimal: " NO_CLOCKS);
}

fmi3Status fmi3SetShiftFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
{
    (void)vr, (void)nvr, (void)counters, (void)resolutions;
    BEGIN(fmi3SetShiftFraction)
    return refuse(in, "fmi3SetShiftFraction: " NO_CLOCKS);
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance c, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime)
{
    (void)clockReference, (void)activationTime;
    BEGIN(fmi3ActivateModelPartition)
    return refuse(in, "fmi3ActivateModelPartition: the FMU has no Scheduled Execution "
                      "interface (and " NO_CLOCKS ")");
}

/* -- events: none, ever -------------------------------------------------------------------- */
fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance c)
{
    BEGIN(fmi3EvaluateDiscreteStates)
    return refuse(in, "fmi3EvaluateDiscreteStates: not provided (providesEvaluateDiscreteStates "
                      "is false; the FMU has no discrete states)");
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance c, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation,
                                    fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged,
                                    fmi3Boolean *nextEventTimeDefined, fmi3Float64 *nextEventTime)
{
    BEGIN(fmi3UpdateDiscreteStates)
    if (!in->exchange)
        return refuse(in, "fmi3UpdateDiscreteStates: " NO_EVENT_MODE);
    if (!discreteStatesNeedUpdate || !terminateSimulation || !nominalsOfContinuousStatesChanged ||
        !valuesOfContinuousStatesChanged || !nextEventTimeDefined || !nextEventTime)
        return refuse(in, "fmi3UpdateDiscreteStates: NULL pointer for a result");
    /* no discrete states, no events: nothing changes, ever */
    *discreteStatesNeedUpdate = fmi3False;
    *terminateSimulation = fmi3False;
    *nominalsOfContinuousStatesChanged = fmi3False;
    *valuesOfContinuousStatesChanged = fmi3False;
    *nextEventTimeDefined = fmi3False;
    *nextEventTime = 0.0;
    return fmi3OK;
}

/* -- Model Exchange ------------------------------------------------------------------------ */
fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance c)
{
    BEGIN(fmi3EnterContinuousTimeMode)
    in->state = CONTINUOUS_TIME_MODE;
    return fmi3OK;
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance c, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    BEGIN(fmi3CompletedIntegratorStep)
    if (enterEventMode == NULL || terminateSimulation == NULL)
        return refuse(in, "fmi3CompletedIntegratorStep: NULL pointer for the results");
    *enterEventMode = fmi3False;
    *terminateSimulation = fmi3False;
    return (fmi3Status)slave_call(in, "completed_step", "");
}

fmi3Status fmi3SetTime(fmi3Instance c, fmi3Float64 time)
{
    BEGIN(fmi3SetTime)
    return (fmi3Status)me_set_time(in, time);
}

fmi3Status fmi3SetContinuousStates(fmi3Instance c, const fmi3Float64 continuousStates[],
                                   size_t nContinuousStates)
{
    BEGIN(fmi3SetContinuousStates)
    return (fmi3Status)me_set_states(in, continuousStates, nContinuousStates);
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance c, fmi3Float64 derivatives[],
                                             size_t nContinuousStates)
{
    BEGIN(fmi3GetContinuousStateDerivatives)
    return (fmi3Status)me_get_derivatives(in, derivatives, nContinuousStates);
}

fmi3Status fmi3GetEventIndicators(fmi3Instance c, fmi3Float64 eventIndicators[],
                                  size_t nEventIndicators)
{
    (void)eventIndicators;
    BEGIN(fmi3GetEventIndicators)
    return (fmi3Status)me_event_indicators(in, nEventIndicators);
}

fmi3Status fmi3GetContinuousStates(fmi3Instance c, fmi3Float64 continuousStates[],
                                   size_t nContinuousStates)
{
    BEGIN(fmi3GetContinuousStates)
    return (fmi3Status)me_get_states(in, continuousStates, nContinuousStates,
                                     in->state == INITIALIZATION_MODE);
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance c, fmi3Float64 nominals[],
                                             size_t nContinuousStates)
{
    BEGIN(fmi3GetNominalsOfContinuousStates)
    return (fmi3Status)me_get_nominals(in, nominals, nContinuousStates);
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance c, size_t *nEventIndicators)
{
    BEGIN(fmi3GetNumberOfEventIndicators)
    if (nEventIndicators == NULL)
        return refuse(in, "fmi3GetNumberOfEventIndicators: NULL pointer for the number");
    *nEventIndicators = 0;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance c, size_t *nContinuousStates)
{
    BEGIN(fmi3GetNumberOfContinuousStates)
    if (nContinuousStates == NULL)
        return refuse(in, "fmi3GetNumberOfContinuousStates: NULL pointer for the number");
    *nContinuousStates = in->slave.length[STATES];
    return fmi3OK;
}

/* -- co-simulation ------------------------------------------------------------------------- */
fmi3Status fmi3EnterStepMode(fmi3Instance c)
{
    BEGIN(fmi3EnterStepMode)
    return refuse(in, "fmi3EnterStepMode: the co-simulation is in step mode from "
                      "fmi3ExitInitializationMode on (it has no event mode to leave: "
                      "hasEventMode is false)");
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                    const fmi3Int32 orders[], fmi3Float64 values[], size_t nValues)
{
    (void)vr, (void)nvr, (void)orders, (void)values, (void)nValues;
    BEGIN(fmi3GetOutputDerivatives)
    return refuse(in, "fmi3GetOutputDerivatives: not provided (maxOutputDerivativeOrder is 0)");
}

fmi3Status fmi3DoStep(fmi3Instance c, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                      fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    BEGIN(fmi3DoStep)
    if (!eventHandlingNeeded || !terminateSimulation || !earlyReturn || !lastSuccessfulTime)
        return refuse(in, "fmi3DoStep: NULL pointer for a result (eventHandlingNeeded, "
                          "terminateSimulation, earlyReturn or lastSuccessfulTime)");
    int status = cs_step(in, currentCommunicationPoint, communicationStepSize);
    *eventHandlingNeeded = fmi3False;
    *earlyReturn = fmi3False;
    /* a diverged step (fmi3Discard) is undone to its start: the FMU cannot go on by itself
     * (fmi3SetFMUState goes back, fmi3Reset starts over) */
    *terminateSimulation = status == DISCARD;
    /* a step done ends at the end of the communication step; any other leaves the
     * slave's time where it was */
    *lastSuccessfulTime = status <= WARNING ? currentCommunicationPoint + communicationStepSize
                        : python_alive() ? slave_time(in) : currentCommunicationPoint;
    return (fmi3Status)status;
}
