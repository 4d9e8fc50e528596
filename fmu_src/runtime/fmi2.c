/* The FMI 2.0 functions of the flexbeam FMU: co-simulation and Model Exchange.
 *
 * One state machine (FMI 2.0, 3.2.3 and 4.2.4): the states each function is allowed in
 * are one mask per function (MASK_fmi2X below), with a bit for the functions of only
 * one interface; BEGIN(fmi2X) names the call once, finds the instance behind the
 * handle (a stale or foreign handle is refused without being read) and refuses the
 * call in any other state with fmi2Error, naming the call and the state (core.c's
 * instance_begin). A refusal
 * changes nothing, and the instance stays usable. The model is the Python slave behind
 * core.c's calls; Reals, states and derivatives are read and written straight from the
 * slave's float64 buffers, without Python (a derivative or output read after the
 * states or inputs changed asks the slave to evaluate once). */
#define _GNU_SOURCE
#include "core.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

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
#define WRITABLE (BIT(INSTANTIATED) | BIT(INITIALIZATION_MODE) | RUNNING)
#define PARAMETERS_OPEN (BIT(INSTANTIATED) | BIT(INITIALIZATION_MODE))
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
#define MASK_fmi2SetInteger WRITABLE
#define MASK_fmi2SetBoolean WRITABLE
#define MASK_fmi2SetString WRITABLE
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

#define BEGIN(F) \
    int refused_; \
    Instance *in = instance_begin(c, #F, MASK_##F, STATE_NAMES, N_STATES, &refused_); \
    if (in == NULL) \
        return (fmi2Status)refused_;

/* -- instances ------------------------------------------------------------------------ */
static void emit(Instance *in, int status, const char *category, const char *message)
{
    ((fmi2CallbackLogger)in->logger)(in->environment, in->name, (fmi2Status)status, category,
                                     "%s", message);
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn)
{
    (void)visible;
    Instance *in = instance_new(instanceName, fmuResourceLocation, emit,
                                functions ? (void *)functions->logger : NULL,
                                functions ? functions->componentEnvironment : NULL,
                                loggingOn != fmi2False);
    if (in == NULL)
        return NULL;
    in->call = "fmi2Instantiate";
    char guid[128];
    in->exchange = fmuType == fmi2ModelExchange;
    if (fmuType != fmi2CoSimulation && fmuType != fmi2ModelExchange)
        logf_status(in, ERROR, "fmi2Instantiate: fmuType %d is neither fmi2ModelExchange nor "
                               "fmi2CoSimulation", (int)fmuType);
    else if (in->resources == NULL)
        logf_status(in, ERROR, "fmi2Instantiate: the resource location %.1000s is not a file "
                               "URI of the unpacked FMU's resources folder",
                    fmuResourceLocation ? fmuResourceLocation : "(NULL)");
    else if (fmuGUID && model_attribute(in->resources, "guid", guid, sizeof guid) == 0 &&
             strcmp(guid, fmuGUID))
        logf_status(in, ERROR, "fmi2Instantiate: GUID %.200s is not this FMU's (%s): the model "
                               "description and the binary are of different builds",
                    fmuGUID, guid);
    else if (in->exchange && !offers_exchange(in))
        logf_status(in, ERROR, "fmi2Instantiate: this FMU was built for co-simulation only; "
                               "build it with Model Exchange (build_fmu.py without "
                               "--interfaces cs)");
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

void fmi2FreeInstance(fmi2Component c)
{
    Instance *in = handle_release(c);
    if (in == NULL) {
        fprintf(stderr, "flexbeam FMU: fmi2FreeInstance on %p, which is not a live instance "
                        "(freed already?): ignored\n", c);
        return;
    }
    instance_stop(in);
    instance_free(in);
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
    return (fmi2Status)slave_call(in, "setup", "dd", startTime,
                                  toleranceDefined ? tolerance : NAN);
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
    int status = slave_call(in, "exit_initialization", "");
    if (in->state != FATAL_STATE) /* fmi2Reset recovers from the error state */
        in->state = status >= ERROR ? ERROR_STATE : in->exchange ? EVENT_MODE : STEP_COMPLETE;
    in->stale = in->exchange ? STALE_OUTPUTS | STALE_DERIVATIVES : STALE_STATES | STALE_DERIVATIVES;
    return (fmi2Status)status;
}

fmi2Status fmi2Terminate(fmi2Component c)
{
    if (terminated_at_exit(c, TERMINATED))
        return fmi2OK;
    BEGIN(fmi2Terminate)
    in->state = TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c)
{
    BEGIN(fmi2Reset)
    int status = slave_reset(in);
    if (status < ERROR)
        in->state = INSTANTIATED;
    in->stale = STALE_OUTPUTS | STALE_DERIVATIVES | STALE_STATES;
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
    return (fmi2Status)get_reals(in, vr, nvr, value);
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[])
{
    BEGIN(fmi2SetReal)
    return (fmi2Status)set_reals(in, vr, nvr, value, (PARAMETERS_OPEN & BIT(in->state)) != 0);
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Integer value[])
{
    BEGIN(fmi2GetInteger)
    int status = check_refs(in, "Integer", vr, nvr, value, INTEGER_KINDS);
    return (fmi2Status)(status != OK || nvr == 0 ? status : slave_get_ints(in, vr, nvr, value));
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[])
{
    BEGIN(fmi2SetInteger)
    int status = check_settable(in, "Integer", vr, nvr, value, INTEGER_KINDS,
                                (PARAMETERS_OPEN & BIT(in->state)) != 0);
    return (fmi2Status)(status != OK || nvr == 0 ? status : slave_set_ints(in, vr, nvr, value));
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         fmi2String value[])
{
    BEGIN(fmi2GetString)
    int status = check_refs(in, "String", vr, nvr, value, STRING_KINDS);
    return (fmi2Status)(status != OK || nvr == 0 ? status
                                                 : slave_get_strings(in, vr, nvr, value));
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[])
{
    BEGIN(fmi2SetString)
    int status = check_settable(in, "String", vr, nvr, value, STRING_KINDS,
                                (PARAMETERS_OPEN & BIT(in->state)) != 0);
    return (fmi2Status)(status != OK || nvr == 0 ? status
                                                 : slave_set_strings(in, vr, nvr, value));
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Boolean value[])
{
    BEGIN(fmi2GetBoolean)
    return (fmi2Status)check_refs(in, "Boolean", vr, nvr, value, "");
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[])
{
    BEGIN(fmi2SetBoolean)
    return (fmi2Status)check_refs(in, "Boolean", vr, nvr, value, "");
}

/* -- FMU state ----------------------------------------------------------------------------- */
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    BEGIN(fmi2GetFMUstate)
    if (FMUstate == NULL)
        return refuse(in, "fmi2GetFMUstate: NULL pointer for the state");
    return (fmi2Status)state_save(in, FMUstate);
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate)
{
    BEGIN(fmi2SetFMUstate)
    if (FMUstate == NULL)
        return refuse(in, "fmi2SetFMUstate: the state is NULL; pass one from fmi2GetFMUstate or "
                          "fmi2DeSerializeFMUstate of this instance; nothing changed");
    FmuState *state = state_owned(in, FMUstate);
    if (state == NULL)
        return refuse(in, "fmi2SetFMUstate: %p is not a state of this instance (freed, or "
                          "from another instance); nothing changed", FMUstate);
    int initialized;
    int status = state_restore(in, state, &initialized);
    if (status < ERROR)
        in->state = !initialized ? INSTANTIATED : in->exchange ? EVENT_MODE : STEP_COMPLETE;
    return (fmi2Status)status;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    BEGIN(fmi2FreeFMUstate)
    if (FMUstate == NULL || *FMUstate == NULL)
        return fmi2OK; /* nothing to free */
    return (fmi2Status)state_free(in, FMUstate);
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size)
{
    BEGIN(fmi2SerializedFMUstateSize)
    FmuState *state = state_owned(in, FMUstate);
    if (state == NULL || size == NULL)
        return refuse(in, "fmi2SerializedFMUstateSize: %s", size ? "not a state of this instance"
                                                                 : "NULL pointer for the size");
    return (fmi2Status)state_size(in, state, size);
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[],
                                 size_t size)
{
    BEGIN(fmi2SerializeFMUstate)
    FmuState *state = state_owned(in, FMUstate);
    if (state == NULL || serializedState == NULL)
        return refuse(in, "fmi2SerializeFMUstate: %s", serializedState ? "not a state of this instance"
                                                                       : "NULL buffer");
    return (fmi2Status)state_serialize(in, state, serializedState, size);
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate)
{
    BEGIN(fmi2DeSerializeFMUstate)
    if ((serializedState == NULL && size > 0) || FMUstate == NULL)
        return refuse(in, "fmi2DeSerializeFMUstate: NULL %s", FMUstate ? "bytes" : "state pointer");
    return (fmi2Status)state_deserialize(in, serializedState, size, FMUstate);
}

/* -- what the FMU does not provide --------------------------------------------------------- */
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[],
                                        size_t nUnknown, const fmi2ValueReference vKnown_ref[],
                                        size_t nKnown, const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{
    BEGIN(fmi2GetDirectionalDerivative)
    int status = check_refs(in, "Real", vUnknown_ref, nUnknown, dvUnknown, REAL_KINDS);
    if (status == OK)
        status = check_refs(in, "Real", vKnown_ref, nKnown, dvKnown, REAL_KINDS);
    if (status != OK || nUnknown == 0)
        return (fmi2Status)status;
    return (fmi2Status)slave_directional(in, vUnknown_ref, nUnknown, vKnown_ref, nKnown, dvKnown,
                                         dvUnknown);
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
    if (!python_alive())
        return refuse(in, "fmi2GetRealStatus: the Python interpreter of this process is gone");
    *value = slave_time(in);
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
    if (info == NULL)
        return refuse(in, "fmi2NewDiscreteStates: NULL pointer for the event info");
    /* no discrete states, no events: nothing changes, ever */
    info->newDiscreteStatesNeeded = fmi2False;
    info->terminateSimulation = fmi2False;
    info->nominalsOfContinuousStatesChanged = fmi2False;
    info->valuesOfContinuousStatesChanged = fmi2False;
    info->nextEventTimeDefined = fmi2False;
    info->nextEventTime = 0.0;
    return fmi2OK;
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
    if (enterEventMode == NULL || terminateSimulation == NULL)
        return refuse(in, "fmi2CompletedIntegratorStep: NULL pointer for the results");
    *enterEventMode = fmi2False;
    *terminateSimulation = fmi2False;
    return (fmi2Status)slave_call(in, "completed_step", "");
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
    (void)eventIndicators;
    BEGIN(fmi2GetEventIndicators)
    return (fmi2Status)me_event_indicators(in, ni);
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
