/* The FMI 2.0 functions of the flexbeam FMU: co-simulation and Model Exchange.
 *
 * One state machine (FMI 2.0, 3.2.3 and 4.2.4): the states each function is allowed in
 * are one mask per function (MASK_fmi2X below), with a bit for the functions of only one
 * interface. Each function is BEGIN(fmi2X), which names the call once, finds the instance
 * behind the handle (a handle that is not a live FMI 2.0 instance is refused without being
 * read) and refuses the call in any other state with fmi2Error, naming the call and the
 * state; then one call of the core (core.h), which checks the arguments; then the state
 * transition. A refusal changes nothing, and the instance stays usable. */
#define _GNU_SOURCE
#include "core.h"

#include <stdio.h>

#include "fmi2Functions.h"

/* -- the state machine ------------------------------------------------------------------ */
enum { INSTANTIATED, INITIALIZATION_MODE, EVENT_MODE, CONTINUOUS_TIME_MODE, STEP_COMPLETE,
       STEP_FAILED, TERMINATED, ERROR_STATE, N_STATES, FATAL_STATE = STATE_FATAL };
static const char *const STATE_NAMES[N_STATES] = {
    "instantiated", "initializationMode", "eventMode", "continuousTimeMode", "stepComplete",
    "stepFailed", "terminated", "error"};

#define RUNNING (BIT(EVENT_MODE) | BIT(CONTINUOUS_TIME_MODE) | BIT(STEP_COMPLETE))
#define LIVE (BIT(INSTANTIATED) | BIT(INITIALIZATION_MODE) | RUNNING | BIT(STEP_FAILED) | \
              BIT(TERMINATED) | BIT(ERROR_STATE))
#define READABLE (LIVE & ~BIT(INSTANTIATED))
#define PARAMETERS_OPEN (BIT(INSTANTIATED) | BIT(INITIALIZATION_MODE))
/* tunable parameters, after initialization: between communication steps (co-simulation),
 * in event mode (Model Exchange) */
#define TUNABLES_OPEN (BIT(STEP_COMPLETE) | BIT(EVENT_MODE))
#define WRITABLE (PARAMETERS_OPEN | RUNNING)
/* Integer, Boolean and String variables are discrete: not set in continuous-time mode */
#define WRITABLE_DISCRETE (PARAMETERS_OPEN | BIT(EVENT_MODE) | BIT(STEP_COMPLETE))
#define STATUS_QUERY (CS_ONLY | BIT(STEP_COMPLETE) | BIT(STEP_FAILED) | BIT(TERMINATED))
#define ME_AFTER_INIT (ME_ONLY | BIT(EVENT_MODE) | BIT(CONTINUOUS_TIME_MODE) | \
                       BIT(TERMINATED) | BIT(ERROR_STATE))

#define MASK_fmi2SetDebugLogging LIVE
#define MASK_fmi2SetupExperiment BIT(INSTANTIATED)
#define MASK_fmi2EnterInitializationMode BIT(INSTANTIATED)
#define MASK_fmi2ExitInitializationMode BIT(INITIALIZATION_MODE)
#define MASK_fmi2Terminate (RUNNING | BIT(STEP_FAILED))
#define MASK_fmi2Reset LIVE
#define MASK_fmi2GetReal READABLE
#define MASK_fmi2GetInteger READABLE
#define MASK_fmi2GetBoolean READABLE
#define MASK_fmi2GetString READABLE
#define MASK_fmi2SetReal WRITABLE
#define MASK_fmi2SetInteger WRITABLE_DISCRETE
#define MASK_fmi2SetBoolean WRITABLE_DISCRETE
#define MASK_fmi2SetString WRITABLE_DISCRETE
#define MASK_fmi2GetFMUstate LIVE
#define MASK_fmi2SetFMUstate LIVE
#define MASK_fmi2FreeFMUstate LIVE
#define MASK_fmi2SerializedFMUstateSize LIVE
#define MASK_fmi2SerializeFMUstate LIVE
#define MASK_fmi2DeSerializeFMUstate LIVE
#define MASK_fmi2GetDirectionalDerivative READABLE
#define MASK_fmi2SetRealInputDerivatives (CS_ONLY | WRITABLE)
#define MASK_fmi2GetRealOutputDerivatives (CS_ONLY | READABLE)
#define MASK_fmi2DoStep (CS_ONLY | BIT(STEP_COMPLETE))
#define MASK_fmi2CancelStep (CS_ONLY | LIVE)
#define MASK_fmi2EnterEventMode (ME_ONLY | BIT(EVENT_MODE) | BIT(CONTINUOUS_TIME_MODE))
#define MASK_fmi2NewDiscreteStates (ME_ONLY | BIT(EVENT_MODE))
#define MASK_fmi2EnterContinuousTimeMode (ME_ONLY | BIT(EVENT_MODE))
#define MASK_fmi2CompletedIntegratorStep (ME_ONLY | BIT(CONTINUOUS_TIME_MODE))
#define MASK_fmi2SetTime (ME_ONLY | BIT(EVENT_MODE) | BIT(CONTINUOUS_TIME_MODE))
#define MASK_fmi2SetContinuousStates (ME_ONLY | BIT(CONTINUOUS_TIME_MODE))
#define MASK_fmi2GetDerivatives ME_AFTER_INIT
#define MASK_fmi2GetEventIndicators (ME_AFTER_INIT | BIT(INITIALIZATION_MODE))
#define MASK_fmi2GetContinuousStates (ME_AFTER_INIT | BIT(INITIALIZATION_MODE))
#define MASK_fmi2GetNominalsOfContinuousStates (ME_AFTER_INIT | BIT(INSTANTIATED))
#define MASK_fmi2GetStatus STATUS_QUERY
#define MASK_fmi2GetRealStatus STATUS_QUERY
#define MASK_fmi2GetIntegerStatus STATUS_QUERY
#define MASK_fmi2GetBooleanStatus STATUS_QUERY
#define MASK_fmi2GetStringStatus STATUS_QUERY

static void emit(Instance *in, int status, const char *category, const char *message)
{
    ((fmi2CallbackLogger)in->logger)(in->environment, in->name, (fmi2Status)status, category,
                                     "%s", message);
}

static const Version FMI2 = {2, STATE_NAMES, N_STATES, PARAMETERS_OPEN, TUNABLES_OPEN, emit,
                             "Real", "Integer", "fmi2GetFMUstate", "fmi2DeSerializeFMUstate",
                             "fmi2SetContinuousStates", 0};

#define BEGIN(F) BEGIN_CALL(&FMI2, F, fmi2Status)

/* the state after an initialization, or after restoring the state of an initialized one */
#define RUNNING_STATE (in->exchange ? EVENT_MODE : STEP_COMPLETE)

/* -- instances ------------------------------------------------------------------------ */
const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn)
{
    (void)visible;
    Instance *in = instance_new(&FMI2, "fmi2Instantiate", instanceName,
                                fmuType == fmi2ModelExchange,
                                functions ? (void *)functions->logger : NULL,
                                functions ? functions->componentEnvironment : NULL,
                                loggingOn != fmi2False);
    char refusal[96];
    snprintf(refusal, sizeof refusal, "fmuType %d is neither fmi2ModelExchange nor "
                                      "fmi2CoSimulation", (int)fmuType);
    int typed = fmuType == fmi2CoSimulation || fmuType == fmi2ModelExchange;
    return in ? instantiate(in, fmuResourceLocation, 1, fmuGUID, typed ? NULL : refusal) : NULL;
}

void fmi2FreeInstance(fmi2Component c)
{
    free_instance(&FMI2, c, "fmi2FreeInstance");
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    BEGIN(fmi2SetDebugLogging)
    return (fmi2Status)set_categories(in, loggingOn != fmi2False, nCategories, categories);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    (void)stopTimeDefined, (void)stopTime;
    BEGIN(fmi2SetupExperiment)
    return (fmi2Status)setup_experiment(in, toleranceDefined, tolerance, startTime);
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    BEGIN(fmi2EnterInitializationMode)
    in->state = INITIALIZATION_MODE;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    BEGIN(fmi2ExitInitializationMode)
    int status = exit_initialization(in);
    if (in->state != FATAL_STATE) /* fmi2Reset recovers from the error state */
        in->state = status >= ERROR ? ERROR_STATE : RUNNING_STATE;
    return (fmi2Status)status;
}

fmi2Status fmi2Terminate(fmi2Component c)
{
    if (terminated_at_exit(&FMI2, c, TERMINATED))
        return fmi2OK;
    BEGIN(fmi2Terminate)
    in->state = TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c)
{
    BEGIN(fmi2Reset)
    int status = reset(in);
    if (status < ERROR)
        in->state = INSTANTIATED;
    return (fmi2Status)status;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    BEGIN(fmi2DoStep)
    int status = cs_step(in, currentCommunicationPoint, communicationStepSize);
    if (status == DISCARD)
        in->state = STEP_FAILED; /* fmi2SetFMUstate goes back, fmi2Reset starts over */
    return (fmi2Status)status;
}

fmi2Status fmi2CancelStep(fmi2Component c)
{
    BEGIN(fmi2CancelStep)
    return refuse(in, "fmi2CancelStep: there is no step to cancel: fmi2DoStep returns only "
                      "when the step is done");
}

/* -- variables --------------------------------------------------------------------------- */
fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       fmi2Real value[])
{
    BEGIN(fmi2GetReal)
    return (fmi2Status)get_reals(in, vr, nvr, value, nvr);
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[])
{
    BEGIN(fmi2SetReal)
    return (fmi2Status)set_reals(in, vr, nvr, value, nvr);
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Integer value[])
{
    BEGIN(fmi2GetInteger)
    return (fmi2Status)get_ints(in, vr, nvr, value, nvr);
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[])
{
    BEGIN(fmi2SetInteger)
    return (fmi2Status)set_ints(in, vr, nvr, value, nvr);
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         fmi2String value[])
{
    BEGIN(fmi2GetString)
    return (fmi2Status)get_strings(in, vr, nvr, value, nvr);
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[])
{
    BEGIN(fmi2SetString)
    return (fmi2Status)set_strings(in, vr, nvr, value, nvr);
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Boolean value[])
{
    BEGIN(fmi2GetBoolean)
    return (fmi2Status)no_variables(in, "Boolean", vr, nvr, value, nvr);
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[])
{
    BEGIN(fmi2SetBoolean)
    return (fmi2Status)no_variables(in, "Boolean", vr, nvr, value, nvr);
}

/* -- FMU state ----------------------------------------------------------------------------- */
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    BEGIN(fmi2GetFMUstate)
    return (fmi2Status)state_get(in, FMUstate);
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate)
{
    BEGIN(fmi2SetFMUstate)
    int initialized;
    int status = state_set(in, FMUstate, &initialized);
    if (status < ERROR)
        in->state = initialized ? RUNNING_STATE : INSTANTIATED;
    return (fmi2Status)status;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    BEGIN(fmi2FreeFMUstate)
    return (fmi2Status)state_free(in, FMUstate);
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size)
{
    BEGIN(fmi2SerializedFMUstateSize)
    return (fmi2Status)state_size(in, FMUstate, size);
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[],
                                 size_t size)
{
    BEGIN(fmi2SerializeFMUstate)
    return (fmi2Status)state_serialize(in, FMUstate, serializedState, size);
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate)
{
    BEGIN(fmi2DeSerializeFMUstate)
    return (fmi2Status)state_deserialize(in, serializedState, size, FMUstate);
}

/* -- derivatives, and what the FMU does not provide ---------------------------------------- */
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[],
                                        size_t nUnknown, const fmi2ValueReference vKnown_ref[],
                                        size_t nKnown, const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{
    BEGIN(fmi2GetDirectionalDerivative)
    return (fmi2Status)directional(in, vUnknown_ref, nUnknown, vKnown_ref, nKnown, dvKnown,
                                   nKnown, dvUnknown, nUnknown);
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    (void)vr, (void)nvr, (void)order, (void)value;
    BEGIN(fmi2SetRealInputDerivatives)
    return refuse(in, "fmi2SetRealInputDerivatives: the FMU holds its inputs over a step "
                      "(canInterpolateInputs is false)");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                        size_t nvr, const fmi2Integer order[], fmi2Real value[])
{
    (void)vr, (void)nvr, (void)order, (void)value;
    BEGIN(fmi2GetRealOutputDerivatives)
    return refuse(in, "fmi2GetRealOutputDerivatives: not provided (maxOutputDerivativeOrder is 0)");
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    (void)value;
    BEGIN(fmi2GetStatus)
    return refuse(in, "fmi2GetStatus(%d): no asynchronous step is ever pending", (int)s);
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    BEGIN(fmi2GetRealStatus)
    if (s != fmi2LastSuccessfulTime || value == NULL)
        return refuse(in, "fmi2GetRealStatus: only fmi2LastSuccessfulTime, into a non-NULL value");
    *value = cs_time(in);
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    (void)value;
    BEGIN(fmi2GetIntegerStatus)
    return refuse(in, "fmi2GetIntegerStatus(%d): the FMU has no Integer status", (int)s);
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    BEGIN(fmi2GetBooleanStatus)
    if (s != fmi2Terminated || value == NULL)
        return refuse(in, "fmi2GetBooleanStatus: only fmi2Terminated, into a non-NULL value");
    /* after a discarded step the FMU cannot go on by itself (fmi2SetFMUstate can) */
    *value = in->state == STEP_FAILED ? fmi2True : fmi2False;
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{
    (void)value;
    BEGIN(fmi2GetStringStatus)
    return refuse(in, "fmi2GetStringStatus(%d): no asynchronous step is ever pending", (int)s);
}

/* -- Model Exchange ------------------------------------------------------------------------ */
fmi2Status fmi2EnterEventMode(fmi2Component c)
{
    BEGIN(fmi2EnterEventMode)
    in->state = EVENT_MODE;
    return fmi2OK;
}

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *info)
{
    BEGIN(fmi2NewDiscreteStates)
    if (check_results(in, "the event info", info != NULL) != OK)
        return fmi2Error;
    /* the parts' discrete records (a stop's impact rate) updated; no state jumps at an
     * event, except that of a body's mass set in this event mode (its momentum kept) */
    int changed = 0;
    int status = me_update_discrete(in, &changed);
    *info = (fmi2EventInfo){fmi2False, fmi2False, fmi2False,
                            changed ? fmi2True : fmi2False, fmi2False, 0.0};
    return (fmi2Status)status;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c)
{
    BEGIN(fmi2EnterContinuousTimeMode)
    in->state = CONTINUOUS_TIME_MODE;
    return fmi2OK;
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    BEGIN(fmi2CompletedIntegratorStep)
    int status = me_completed_step(in, enterEventMode, terminateSimulation);
    if (status < ERROR)
        *enterEventMode = *terminateSimulation = fmi2False;
    return (fmi2Status)status;
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time)
{
    BEGIN(fmi2SetTime)
    return (fmi2Status)me_set_time(in, time);
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx)
{
    BEGIN(fmi2SetContinuousStates)
    return (fmi2Status)me_set_states(in, x, nx);
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real derivatives[], size_t nx)
{
    BEGIN(fmi2GetDerivatives)
    return (fmi2Status)me_get_derivatives(in, derivatives, nx);
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real eventIndicators[], size_t ni)
{
    BEGIN(fmi2GetEventIndicators)
    return (fmi2Status)me_event_indicators(in, eventIndicators, ni,
                                           in->state == INITIALIZATION_MODE);
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx)
{
    BEGIN(fmi2GetContinuousStates)
    return (fmi2Status)me_get_states(in, x, nx, in->state == INITIALIZATION_MODE);
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx)
{
    BEGIN(fmi2GetNominalsOfContinuousStates)
    return (fmi2Status)me_get_nominals(in, x_nominal, nx);
}
