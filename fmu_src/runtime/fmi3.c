/* The FMI 3.0 functions of the flexbeam FMU: co-simulation and Model Exchange, over the
 * same slave as the FMI 2.0 ones (fmi2.c); one library exports both.
 *
 * One state machine (FMI 3.0, 2.3, 3.2 and 4.2): the states each function is allowed in
 * are one mask per function (MASK_fmi3X below), with a bit for the functions of only
 * one interface. Each function is BEGIN(fmi3X), which names the call once, finds the
 * instance behind the handle (a handle that is not a live FMI 3.0 instance is refused
 * without being read) and refuses the call in any other state with fmi3Error, naming the
 * call and the state; then one call of the core (core.h), which checks the arguments;
 * then the state transition. A refusal changes nothing, and the instance stays usable.
 *
 * What the FMU declares, and so does: Float64, Int32 and String variables (the FMI 2.0
 * FMU's Real, Integer and String), all scalars; the independent variable time;
 * co-simulation without event mode, intermediate update or early return (fmi3DoStep
 * returns when the whole step is done, or refused); Model Exchange with an event indicator
 * per joint stop and obstacle-node pair; tunable parameters (the bodies' masses and
 * inertias: in step mode and in Model Exchange's event mode); FMU states and their serialization; the variable dependencies of
 * ModelStructure; directional derivatives (the slave's Jacobian, as in FMI 2.0). What it
 * does not declare is refused with fmi3Error and a message saying what the FMU has
 * instead: the other variable types (any value reference), clocks, Scheduled Execution,
 * configuration mode, event mode in co-simulation, adjoint derivatives, output
 * derivatives, fmi3EvaluateDiscreteStates. */
#define _GNU_SOURCE
#include "core.h"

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
#define PARAMETERS_OPEN (BIT(INSTANTIATED) | BIT(INITIALIZATION_MODE))
/* tunable parameters, after initialization: in step mode (co-simulation), in event mode
 * (Model Exchange) */
#define TUNABLES_OPEN (BIT(STEP_MODE) | BIT(EVENT_MODE))
#define WRITABLE (PARAMETERS_OPEN | RUNNING)
/* the types other than Float32 and Float64 are discrete: not set in continuous-time mode */
#define WRITABLE_DISCRETE (PARAMETERS_OPEN | BIT(EVENT_MODE) | BIT(STEP_MODE))
#define ME_AFTER_INIT (ME_ONLY | BIT(EVENT_MODE) | BIT(CONTINUOUS_TIME_MODE) | \
                       BIT(TERMINATED) | BIT(ERROR_STATE))

#define MASK_fmi3SetDebugLogging LIVE
#define MASK_fmi3EnterInitializationMode BIT(INSTANTIATED)
#define MASK_fmi3ExitInitializationMode BIT(INITIALIZATION_MODE)
#define MASK_fmi3EnterEventMode (BIT(CONTINUOUS_TIME_MODE) | BIT(STEP_MODE)) /* co-simulation:
                                                       refused, it has no event mode */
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
#define MASK_fmi3SetInt8 WRITABLE_DISCRETE
#define MASK_fmi3SetUInt8 WRITABLE_DISCRETE
#define MASK_fmi3SetInt16 WRITABLE_DISCRETE
#define MASK_fmi3SetUInt16 WRITABLE_DISCRETE
#define MASK_fmi3SetInt32 WRITABLE_DISCRETE
#define MASK_fmi3SetUInt32 WRITABLE_DISCRETE
#define MASK_fmi3SetInt64 WRITABLE_DISCRETE
#define MASK_fmi3SetUInt64 WRITABLE_DISCRETE
#define MASK_fmi3SetBoolean WRITABLE_DISCRETE
#define MASK_fmi3SetString WRITABLE_DISCRETE
#define MASK_fmi3SetBinary WRITABLE_DISCRETE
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
#define MASK_fmi3GetNominalsOfContinuousStates (ME_AFTER_INIT | BIT(INITIALIZATION_MODE))
#define MASK_fmi3GetNumberOfEventIndicators (ME_ONLY | LIVE)
#define MASK_fmi3GetNumberOfContinuousStates (ME_ONLY | LIVE)
#define MASK_fmi3EnterStepMode (CS_ONLY | LIVE) /* refused: step mode follows initialization */
#define MASK_fmi3GetOutputDerivatives (CS_ONLY | READABLE)
#define MASK_fmi3DoStep (CS_ONLY | BIT(STEP_MODE))
#define MASK_fmi3ActivateModelPartition LIVE

static void emit(Instance *in, int status, const char *category, const char *message)
{
    ((fmi3LogMessageCallback)in->logger)(in->environment, (fmi3Status)status, category,
                                         message);
}

static const Version FMI3 = {3, STATE_NAMES, N_STATES, PARAMETERS_OPEN, TUNABLES_OPEN, emit,
                             "Float64", "Int32", "fmi3GetFMUState", "fmi3DeserializeFMUState",
                             "fmi3SetContinuousStates", 1};

#define BEGIN(F) BEGIN_CALL(&FMI3, F, fmi3Status)

/* the state after an initialization, or after restoring the state of an initialized one */
#define RUNNING_STATE (in->exchange ? EVENT_MODE : STEP_MODE)

#define NO_EVENT_MODE "the co-simulation has no event mode (hasEventMode is false): " \
                      "instantiate it with eventModeUsed = false"
#define NO_CLOCKS "the FMU has no clocks"

/* -- instances ------------------------------------------------------------------------ */
const char *fmi3GetVersion(void) { return fmi3Version; }

/* A new instance (NULL on failure, logged). `refusal`: what the master asked for that the
 * FMU does not do (NULL: nothing), which fails the instantiation. */
static fmi3Instance instantiate3(const char *call, fmi3String instanceName,
                                 fmi3String instantiationToken, fmi3String resourcePath,
                                 fmi3Boolean loggingOn, int exchange, void *environment,
                                 fmi3LogMessageCallback logMessage, const char *refusal)
{
    Instance *in = instance_new(&FMI3, call, instanceName, exchange, (void *)logMessage,
                                environment, loggingOn);
    return in ? instantiate(in, resourcePath, 0, instantiationToken, refusal) : NULL;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible,
                                          fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage)
{
    (void)visible;
    return instantiate3("fmi3InstantiateModelExchange", instanceName, instantiationToken,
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
    return instantiate3("fmi3InstantiateCoSimulation", instanceName, instantiationToken,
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
    return instantiate3("fmi3InstantiateScheduledExecution", instanceName, instantiationToken,
                        resourcePath, loggingOn, 0, instanceEnvironment, logMessage,
                        "the FMU has no Scheduled Execution interface: instantiate it for "
                        "co-simulation or Model Exchange");
}

void fmi3FreeInstance(fmi3Instance c)
{
    free_instance(&FMI3, c, "fmi3FreeInstance");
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
    int status = setup_experiment(in, toleranceDefined, tolerance, startTime);
    if (status < ERROR)
        in->state = INITIALIZATION_MODE;
    return (fmi3Status)status;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance c)
{
    BEGIN(fmi3ExitInitializationMode)
    int status = exit_initialization(in);
    if (in->state != FATAL_STATE) /* fmi3Reset recovers from the error state */
        in->state = status >= ERROR ? ERROR_STATE : RUNNING_STATE;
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
    if (terminated_at_exit(&FMI3, c, TERMINATED))
        return fmi3OK;
    BEGIN(fmi3Terminate)
    in->state = TERMINATED;
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance c)
{
    BEGIN(fmi3Reset)
    int status = reset(in);
    if (status < ERROR)
        in->state = INSTANTIATED;
    return (fmi3Status)status;
}

/* -- variables --------------------------------------------------------------------------- */
fmi3Status fmi3GetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                          fmi3Float64 values[], size_t nValues)
{
    BEGIN(fmi3GetFloat64)
    return (fmi3Status)get_reals(in, vr, nvr, values, nValues);
}

fmi3Status fmi3SetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Float64 values[], size_t nValues)
{
    BEGIN(fmi3SetFloat64)
    return (fmi3Status)set_reals(in, vr, nvr, values, nValues);
}

fmi3Status fmi3GetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                        fmi3Int32 values[], size_t nValues)
{
    BEGIN(fmi3GetInt32)
    return (fmi3Status)get_ints(in, vr, nvr, values, nValues);
}

fmi3Status fmi3SetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                        const fmi3Int32 values[], size_t nValues)
{
    BEGIN(fmi3SetInt32)
    return (fmi3Status)set_ints(in, vr, nvr, values, nValues);
}

fmi3Status fmi3GetString(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                         fmi3String values[], size_t nValues)
{
    BEGIN(fmi3GetString)
    return (fmi3Status)get_strings(in, vr, nvr, values, nValues);
}

fmi3Status fmi3SetString(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                         const fmi3String values[], size_t nValues)
{
    BEGIN(fmi3SetString)
    return (fmi3Status)set_strings(in, vr, nvr, values, nValues);
}

/* The types the FMU has no variables of: every value reference is refused, naming what
 * it is; only an empty call succeeds. */
#define NO_VARIABLES(F, ARRAY, TYPE) \
    fmi3Status F(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, ARRAY, \
                 size_t nValues) \
    { \
        BEGIN(F) \
        return (fmi3Status)no_variables(in, TYPE, vr, nvr, values, nValues); \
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
    BEGIN(fmi3GetBinary)
    return (fmi3Status)no_binaries(in, vr, nvr, valueSizes, values, nValues);
}

fmi3Status fmi3SetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                         const size_t valueSizes[], const fmi3Binary values[], size_t nValues)
{
    BEGIN(fmi3SetBinary)
    return (fmi3Status)no_binaries(in, vr, nvr, valueSizes, values, nValues);
}

fmi3Status fmi3GetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                        fmi3Clock values[])
{
    BEGIN(fmi3GetClock)
    return (fmi3Status)no_variables(in, "Clock", vr, nvr, values, nvr);
}

fmi3Status fmi3SetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                        const fmi3Clock values[])
{
    BEGIN(fmi3SetClock)
    return (fmi3Status)no_variables(in, "Clock", vr, nvr, values, nvr);
}

/* -- variable dependencies (the ModelStructure's, of outputs and state derivatives) ---- */
fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance c, fmi3ValueReference valueReference,
                                               size_t *nDependencies)
{
    BEGIN(fmi3GetNumberOfVariableDependencies)
    return (fmi3Status)count_dependencies(in, valueReference, nDependencies);
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance c, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[],
                                       fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[],
                                       fmi3DependencyKind dependencyKinds[], size_t nDependencies)
{
    _Static_assert(sizeof(fmi3DependencyKind) == sizeof(int), "an enum of int size");
    BEGIN(fmi3GetVariableDependencies)
    return (fmi3Status)get_dependencies(in, dependent, elementIndicesOfDependent, independents,
                                        elementIndicesOfIndependents, (int *)dependencyKinds,
                                        fmi3Dependent, nDependencies);
}

/* -- FMU state ----------------------------------------------------------------------------- */
fmi3Status fmi3GetFMUState(fmi3Instance c, fmi3FMUState *FMUState)
{
    BEGIN(fmi3GetFMUState)
    return (fmi3Status)state_get(in, FMUState);
}

fmi3Status fmi3SetFMUState(fmi3Instance c, fmi3FMUState FMUState)
{
    BEGIN(fmi3SetFMUState)
    int initialized;
    int status = state_set(in, FMUState, &initialized);
    if (status < ERROR)
        in->state = initialized ? RUNNING_STATE : INSTANTIATED;
    return (fmi3Status)status;
}

fmi3Status fmi3FreeFMUState(fmi3Instance c, fmi3FMUState *FMUState)
{
    BEGIN(fmi3FreeFMUState)
    return (fmi3Status)state_free(in, FMUState);
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance c, fmi3FMUState FMUState, size_t *size)
{
    BEGIN(fmi3SerializedFMUStateSize)
    return (fmi3Status)state_size(in, FMUState, size);
}

fmi3Status fmi3SerializeFMUState(fmi3Instance c, fmi3FMUState FMUState,
                                 fmi3Byte serializedState[], size_t size)
{
    BEGIN(fmi3SerializeFMUState)
    return (fmi3Status)state_serialize(in, FMUState, serializedState, size);
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance c, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState *FMUState)
{
    BEGIN(fmi3DeserializeFMUState)
    return (fmi3Status)state_deserialize(in, serializedState, size, FMUState);
}

/* -- derivatives ---------------------------------------------------------------------------- */
fmi3Status fmi3GetDirectionalDerivative(fmi3Instance c, const fmi3ValueReference unknowns[],
                                        size_t nUnknowns, const fmi3ValueReference knowns[],
                                        size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                                        fmi3Float64 sensitivity[], size_t nSensitivity)
{
    BEGIN(fmi3GetDirectionalDerivative)
    return (fmi3Status)directional(in, unknowns, nUnknowns, knowns, nKnowns, seed, nSeed,
                                   sensitivity, nSensitivity);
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
    if (check_results(in, "a result", discreteStatesNeedUpdate && terminateSimulation &&
                                          nominalsOfContinuousStatesChanged &&
                                          valuesOfContinuousStatesChanged &&
                                          nextEventTimeDefined && nextEventTime) != OK)
        return fmi3Error;
    /* the parts' discrete records (a stop's impact rate) updated; no state jumps at an
     * event, except that of a body's mass set in this event mode (its momentum kept) */
    int changed = 0;
    int status = me_update_discrete(in, &changed);
    *discreteStatesNeedUpdate = fmi3False;
    *terminateSimulation = fmi3False;
    *nominalsOfContinuousStatesChanged = fmi3False;
    *valuesOfContinuousStatesChanged = changed ? fmi3True : fmi3False;
    *nextEventTimeDefined = fmi3False;
    *nextEventTime = 0.0;
    return (fmi3Status)status;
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
    int status = me_completed_step(in, enterEventMode, terminateSimulation);
    if (status < ERROR)
        *enterEventMode = *terminateSimulation = fmi3False;
    return (fmi3Status)status;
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
    BEGIN(fmi3GetEventIndicators)
    return (fmi3Status)me_event_indicators(in, eventIndicators, nEventIndicators,
                                           in->state == INITIALIZATION_MODE);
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
    if (check_results(in, "the number", nEventIndicators != NULL) != OK)
        return fmi3Error;
    *nEventIndicators = in->slave.length[INDICATORS];
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance c, size_t *nContinuousStates)
{
    BEGIN(fmi3GetNumberOfContinuousStates)
    if (check_results(in, "the number", nContinuousStates != NULL) != OK)
        return fmi3Error;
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
    if (check_results(in, "a result (eventHandlingNeeded, terminateSimulation, earlyReturn "
                          "or lastSuccessfulTime)", eventHandlingNeeded && terminateSimulation &&
                                                    earlyReturn && lastSuccessfulTime) != OK)
        return fmi3Error;
    int status = cs_step(in, currentCommunicationPoint, communicationStepSize);
    *eventHandlingNeeded = fmi3False;
    *earlyReturn = fmi3False;
    /* a diverged step (fmi3Discard) is undone to its start: the FMU cannot go on by itself
     * (fmi3SetFMUState goes back, fmi3Reset starts over) */
    *terminateSimulation = status == DISCARD;
    /* the time where the step ended, or where a refused one left it (no Python: a
     * KeyboardInterrupt the step passed to the host stays pending for it) */
    *lastSuccessfulTime = cs_time(in);
    return (fmi3Status)status;
}
