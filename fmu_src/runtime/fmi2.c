/* The FMI 2.0 co-simulation functions of the flexbeam FMU: the FMU's own runtime.
 *
 * It drives the Python slave (fmu_src/flexbeam_fmu/slave.py) directly (slave.c is the
 * bridge to it, embed.c finds and starts the interpreter):
 * - instantiation imports the slave package named in resources/flexbeam_runtime.cfg
 *   (under its unique name) and creates the slave class with pythonfmu's keywords
 *   (instance_name, resources, visible) plus runtime="flexbeam-fmu";
 * - fmi2GetReal/fmi2SetReal read and write the outputs, inputs and Real parameters in
 *   float64 arrays the slave shares (runtime_layout; buffer views held for the
 *   instance's life): no Python call, no GIL. A doStep is one call of do_step;
 * - a call's status is the worst of: what the slave recorded in `_status` (read and
 *   cleared after each call), fmi2Discard for do_step returning False, fmi2Error for
 *   any Python exception (its message logged; the instance stays usable);
 * - the slave's log queue (pythonfmu's LogMsg objects) is emptied into the FMI logger
 *   after each call.
 *
 * The state machine is the standard's (FMI 2.0, 4.2.4): a call in the wrong state is
 * refused with fmi2Error, naming the call and the state. A refusal changes nothing.
 * Instances and FMU states are checked against registries before use, so a freed or
 * foreign pointer is refused without being read. No static objects with destructors,
 * nothing that runs at unload or exit, and nothing touches Python once the host's
 * interpreter is finalizing. */
#define _GNU_SOURCE
#include "instance.h"

#include <pthread.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static pthread_mutex_t registry_lock = PTHREAD_MUTEX_INITIALIZER;
static Instance *live_instances = NULL;

static const char *const STATE_NAMES[N_STATES] = {
    "instantiated", "initializationMode", "stepComplete", "stepFailed", "terminated", "error",
    "fatal"};

/* -- registry and state machine -------------------------------------------------------- */
static int registered(const Instance *in)
{
    pthread_mutex_lock(&registry_lock);
    const Instance *p = live_instances;
    while (p && p != in)
        p = p->next;
    pthread_mutex_unlock(&registry_lock);
    return p != NULL;
}

static void allowed_states(unsigned allowed, char *out, size_t size)
{
    out[0] = '\0';
    for (int s = 0; s < N_STATES; s++)
        if (allowed & BIT(s))
            snprintf(out + strlen(out), size - strlen(out), "%s%s", out[0] ? ", " : "",
                     STATE_NAMES[s]);
}

/* The instance behind `c` if the call is allowed now; else NULL and *status says why. */
static Instance *enter(fmi2Component c, const char *call, unsigned allowed, fmi2Status *status)
{
    Instance *in = (Instance *)c;
    *status = fmi2Error;
    if (in == NULL || !registered(in) || in->magic != INSTANCE_MAGIC) {
        fprintf(stderr, "flexbeam FMU: %s on %p, which is not a live instance of this FMU "
                        "(freed, or never instantiated): refused\n", call, c);
        return NULL;
    }
    if (in->state == FATAL_STATE || !python_alive()) {
        in->state = FATAL_STATE;
        logf_status(in, fmi2Fatal, "%s: the Python interpreter of this process is gone "
                                   "(finalized); the instance cannot run any more", call);
        *status = fmi2Fatal;
        return NULL;
    }
    if (!(allowed & BIT(in->state))) {
        char states[256];
        allowed_states(allowed, states, sizeof states);
        logf_status(in, fmi2Error, "%s is not allowed in state %s (only in: %s)", call,
                    STATE_NAMES[in->state], states);
        return NULL;
    }
    return in;
}

/* -- FMU states ------------------------------------------------------------------------- */
static FmuState *owned_state(Instance *in, fmi2FMUstate s)
{
    for (FmuState *p = in->states; p; p = p->next)
        if (p == (FmuState *)s && p->magic == STATE_MAGIC)
            return p;
    return NULL;
}

static void drop_state(Instance *in, FmuState *state)
{
    for (FmuState **p = &in->states; *p; p = &(*p)->next)
        if (*p == state) {
            *p = state->next;
            break;
        }
    state->magic = 0;
    py.Py_DecRef(state->value);
    py.Py_DecRef(state->bytes);
    free(state);
}

static FmuState *new_state(Instance *in, PyObject *value)
{
    FmuState *state = calloc(1, sizeof *state);
    if (state == NULL) {
        py.Py_DecRef(value);
        return NULL;
    }
    state->magic = STATE_MAGIC;
    state->value = value;
    state->next = in->states;
    in->states = state;
    return state;
}

/* -- FMI functions ------------------------------------------------------------------- */
#define ENTER(call, allowed) \
    fmi2Status refused_; \
    Instance *in = enter(c, call, allowed, &refused_); \
    if (in == NULL) \
        return refused_;

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

/* "file:///a/b" (also "file:/a/b", "file://localhost/a/b"), %-decoded; NULL if not a file URI */
static char *uri_to_path(const char *uri)
{
    if (uri == NULL)
        return NULL;
    const char *p = uri;
    if (!strncmp(p, "file://localhost/", 17))
        p += 16;
    else if (!strncmp(p, "file:///", 8))
        p += 7;
    else if (!strncmp(p, "file:/", 6))
        p += 5;
    else if (p[0] != '/')
        return NULL;
    char *path = malloc(strlen(p) + 1), *q = path;
    if (path == NULL)
        return NULL;
    for (; *p; p++) {
        unsigned hex;
        if (p[0] == '%' && p[1] && p[2] && sscanf(p + 1, "%2x", &hex) == 1) {
            *q++ = (char)hex;
            p += 2;
        } else {
            *q++ = *p;
        }
    }
    *q = '\0';
    size_t n = strlen(path);
    while (n > 1 && path[n - 1] == '/')
        path[--n] = '\0';
    return path;
}

/* The guid attribute of RESOURCES/../modelDescription.xml into `guid` (0), or -1. */
static int model_guid(const char *resources, char *guid, size_t size)
{
    char path[4096];
    snprintf(path, sizeof path, "%s/../modelDescription.xml", resources);
    FILE *f = fopen(path, "rb");
    if (f == NULL)
        return -1;
    char head[8192];
    size_t n = fread(head, 1, sizeof head - 1, f);
    fclose(f);
    head[n] = '\0';
    const char *start = strstr(head, " guid=\"");
    const char *end = start ? strchr(start + 7, '"') : NULL;
    if (end == NULL || (size_t)(end - start - 7) >= size)
        return -1;
    snprintf(guid, size, "%.*s", (int)(end - start - 7), start + 7);
    return 0;
}

static void free_instance_memory(Instance *in)
{
    for (int k = 0; k < in->n_categories; k++)
        free(in->category_names[k]);
    free(in->name);
    free(in->resources);
    free(in->label);
    free(in);
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn)
{
    Instance *in = calloc(1, sizeof *in);
    if (in == NULL)
        return NULL;
    if (functions)
        in->callbacks = *functions;
    in->name = strdup(instanceName ? instanceName : "");
    in->label = strdup(in->name);
    in->visible = visible != fmi2False;
    in->logging_on = loggingOn != fmi2False;
    in->categories = ~0u;
    in->resources = uri_to_path(fmuResourceLocation);
    if (fmuType != fmi2CoSimulation) {
        logf_status(in, fmi2Error, "fmi2Instantiate: this FMU is for co-simulation only "
                                   "(fmuType %d is not fmi2CoSimulation)", (int)fmuType);
        free_instance_memory(in);
        return NULL;
    }
    if (in->resources == NULL) {
        logf_status(in, fmi2Error, "fmi2Instantiate: the resource location %s is not a file URI "
                                   "of the unpacked FMU's resources folder",
                    fmuResourceLocation ? fmuResourceLocation : "(NULL)");
        free_instance_memory(in);
        return NULL;
    }
    char guid[128];
    if (fmuGUID && model_guid(in->resources, guid, sizeof guid) == 0 && strcmp(guid, fmuGUID)) {
        logf_status(in, fmi2Error, "fmi2Instantiate: GUID %s is not this FMU's (%s): the "
                                   "model description and the binary are of different builds",
                    fmuGUID, guid);
        free_instance_memory(in);
        return NULL;
    }
    char why[MESSAGE_LEN];
    if (python_start(in->resources, why, sizeof why) != 0) {
        logf_status(in, fmi2Error, "fmi2Instantiate: no Python to run in (tried%s). A host that "
                                   "does not run Python itself needs the interpreter recorded "
                                   "in %s/flexbeam_runtime.cfg, or FLEXBEAM_PYTHON=<a python "
                                   "executable with numpy, scipy and numba>",
                    why, in->resources);
        free_instance_memory(in);
        return NULL;
    }
    PyGILState_STATE gil = py.PyGILState_Ensure();
    in->s_do_step = py.PyUnicode_InternFromString("do_step");
    in->s_status = py.PyUnicode_InternFromString("_status");
    in->zero = py.PyLong_FromLong(0);
    int failed = !in->s_do_step || !in->s_status || !in->zero || create_slave(in, &in->slave) != 0;
    if (failed) {
        py.Py_DecRef(in->s_do_step);
        py.Py_DecRef(in->s_status);
        py.Py_DecRef(in->zero);
        py.PyErr_Clear();
    }
    py.PyGILState_Release(gil);
    if (failed) {
        free_instance_memory(in);
        return NULL;
    }
    in->state = INSTANTIATED;
    in->magic = INSTANCE_MAGIC;
    pthread_mutex_lock(&registry_lock);
    in->next = live_instances;
    live_instances = in;
    pthread_mutex_unlock(&registry_lock);
    return in;
}

void fmi2FreeInstance(fmi2Component c)
{
    Instance *in = (Instance *)c;
    pthread_mutex_lock(&registry_lock);
    Instance **p = &live_instances;
    while (*p && *p != in)
        p = &(*p)->next;
    int found = *p != NULL;
    if (found)
        *p = in->next;
    pthread_mutex_unlock(&registry_lock);
    if (!found || in->magic != INSTANCE_MAGIC) {
        fprintf(stderr, "flexbeam FMU: fmi2FreeInstance on %p, which is not a live instance "
                        "(freed already?): ignored\n", c);
        return;
    }
    in->magic = 0;
    if (python_alive()) { /* else the interpreter owns (and has dropped) the objects */
        PyGILState_STATE gil = py.PyGILState_Ensure();
        while (in->states)
            drop_state(in, in->states);
        release_slave(&in->slave);
        py.Py_DecRef(in->strings);
        py.Py_DecRef(in->s_do_step);
        py.Py_DecRef(in->s_status);
        py.Py_DecRef(in->zero);
        py.PyErr_Clear();
        py.PyGILState_Release(gil);
    } else {
        while (in->states) {
            FmuState *next = in->states->next;
            free(in->states);
            in->states = next;
        }
    }
    free_instance_memory(in);
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    ENTER("fmi2SetDebugLogging", LIVE)
    if (nCategories > 0 && categories == NULL)
        return refuse(in, "fmi2SetDebugLogging: %zu categories but no array", nCategories);
    uint32_t bits = 0;
    for (size_t i = 0; i < nCategories; i++) {
        int k = 0;
        while (k < in->n_categories && (categories[i] == NULL ||
                                        strcmp(categories[i], in->category_names[k]) != 0))
            k++;
        if (k == in->n_categories) {
            char known[1024] = "";
            for (int j = 0; j < in->n_categories; j++)
                snprintf(known + strlen(known), sizeof known - strlen(known), "%s%s",
                         j ? ", " : "", in->category_names[j]);
            return refuse(in, "fmi2SetDebugLogging: unknown log category '%s' (categories: %s)",
                          categories[i] ? categories[i] : "(NULL)", known);
        }
        bits |= 1u << k;
    }
    if (nCategories == 0) {
        in->logging_on = loggingOn != fmi2False;
        in->categories = ~0u;
    } else if (loggingOn) {
        in->logging_on = 1;
        in->categories |= bits;
    } else {
        in->categories &= ~bits;
    }
    return fmi2OK;
}

/* A slave method with arguments a, b (NULL-terminated) under the GIL; its status. */
static fmi2Status run(Instance *in, const char *call, const char *method, PyObject *a,
                      PyObject *b, int *raised)
{
    PyObject *result = call_method(in, method, a, b);
    fmi2Status status = finish(in, result, call);
    if (raised)
        *raised = result == NULL;
    py.Py_DecRef(result);
    return status;
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    ENTER("fmi2SetupExperiment", BIT(INSTANTIATED))
    PyGILState_STATE gil = py.PyGILState_Ensure();
    PyObject *start = py.PyFloat_FromDouble(startTime);
    PyObject *stop = stopTimeDefined ? py.PyFloat_FromDouble(stopTime) : py.Py_BuildValue("");
    PyObject *tol = toleranceDefined ? py.PyFloat_FromDouble(tolerance) : py.Py_BuildValue("");
    PyObject *name = py.PyUnicode_InternFromString("setup_experiment");
    PyObject *result = py.PyObject_CallMethodObjArgs(in->slave.obj, name, start, stop, tol, NULL);
    fmi2Status status = finish(in, result, "fmi2SetupExperiment");
    py.Py_DecRef(result);
    py.Py_DecRef(name);
    py.Py_DecRef(start);
    py.Py_DecRef(stop);
    py.Py_DecRef(tol);
    py.PyGILState_Release(gil);
    return status;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    ENTER("fmi2EnterInitializationMode", BIT(INSTANTIATED))
    PyGILState_STATE gil = py.PyGILState_Ensure();
    int raised;
    fmi2Status status = run(in, "fmi2EnterInitializationMode", "enter_initialization_mode",
                            NULL, NULL, &raised);
    py.PyGILState_Release(gil);
    if (status < fmi2Error)
        in->state = INITIALIZATION;
    return status;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    ENTER("fmi2ExitInitializationMode", BIT(INITIALIZATION))
    PyGILState_STATE gil = py.PyGILState_Ensure();
    fmi2Status status = run(in, "fmi2ExitInitializationMode", "exit_initialization_mode", NULL,
                            NULL, NULL);
    py.PyGILState_Release(gil);
    in->state = status < fmi2Error ? STEP_COMPLETE : ERROR_STATE; /* fmi2Reset recovers */
    return status;
}

fmi2Status fmi2Terminate(fmi2Component c)
{
    ENTER("fmi2Terminate", BIT(STEP_COMPLETE) | BIT(STEP_FAILED))
    PyGILState_STATE gil = py.PyGILState_Ensure();
    fmi2Status status = run(in, "fmi2Terminate", "terminate", NULL, NULL, NULL);
    py.PyGILState_Release(gil);
    if (status < fmi2Error)
        in->state = TERMINATED;
    return status;
}

fmi2Status fmi2Reset(fmi2Component c)
{
    ENTER("fmi2Reset", LIVE)
    PyGILState_STATE gil = py.PyGILState_Ensure();
    Slave fresh;
    int failed = create_slave(in, &fresh) != 0;
    if (!failed) {
        release_slave(&in->slave);
        in->slave = fresh;
        in->state = INSTANTIATED;
    }
    py.PyGILState_Release(gil);
    return failed ? fmi2Error : fmi2OK;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    ENTER("fmi2DoStep", BIT(STEP_COMPLETE))
    PyGILState_STATE gil = py.PyGILState_Ensure();
    PyObject *t = py.PyFloat_FromDouble(currentCommunicationPoint);
    PyObject *h = py.PyFloat_FromDouble(communicationStepSize);
    PyObject *result = t && h ? py.PyObject_CallMethodObjArgs(in->slave.obj, in->s_do_step, t, h,
                                                             NULL)
                              : NULL;
    fmi2Status status = finish(in, result, "fmi2DoStep");
    if (result != NULL && status < fmi2Discard && py.PyObject_IsTrue(result) == 0)
        status = fmi2Discard; /* pythonfmu's convention: False is a step not taken */
    if (result == NULL)
        in->state = ERROR_STATE;
    else if (status == fmi2Discard)
        in->state = STEP_FAILED;
    py.Py_DecRef(result);
    py.Py_DecRef(t);
    py.Py_DecRef(h);
    py.PyGILState_Release(gil);
    return status;
}

fmi2Status fmi2CancelStep(fmi2Component c)
{
    ENTER("fmi2CancelStep", LIVE)
    return refuse(in, "fmi2CancelStep: there is no step to cancel: fmi2DoStep returns only "
                      "when the step is done");
}

/* -- variables --------------------------------------------------------------------------- */
static const char *kind_name(char kind)
{
    switch (kind) {
    case OUTPUT: return "a Real output";
    case INPUT: return "a Real input";
    case REAL_PARAMETER: return "a Real parameter";
    case INTEGER_PARAMETER: return "an Integer parameter";
    case STRING_PARAMETER: return "a String parameter";
    default: return "a variable of another kind";
    }
}

/* Every vr[i] is a variable whose kind is in `kinds`; else fmi2Error (logged). */
static fmi2Status check_refs(Instance *in, const char *call, const char *type,
                             const fmi2ValueReference vr[], size_t n, const void *values,
                             const char *kinds)
{
    if (n > 0 && (vr == NULL || values == NULL))
        return refuse(in, "%s: %zu value references, but a NULL array", call, n);
    for (size_t i = 0; i < n; i++) {
        if (vr[i] >= in->slave.n_vars)
            return refuse(in, "%s: value reference %u does not exist (the FMU has value "
                              "references 0 to %zu)", call, (unsigned)vr[i], in->slave.n_vars - 1);
        if (strchr(kinds, in->slave.kinds[vr[i]]) == NULL)
            return refuse(in, "%s: value reference %u (%s) is %s, not %s %s variable", call,
                          (unsigned)vr[i], in->slave.names[vr[i]],
                          kind_name(in->slave.kinds[vr[i]]), type[0] == 'I' ? "an" : "a", type);
    }
    return fmi2OK;
}

/* check_refs, and then that every vr[i] may be set now: inputs always, parameters (fixed)
 * only before fmi2ExitInitializationMode, outputs never. */
static fmi2Status check_settable(Instance *in, const char *call, const char *type,
                                 const fmi2ValueReference vr[], size_t n, const void *values,
                                 const char *kinds)
{
    fmi2Status status = check_refs(in, call, type, vr, n, values, kinds);
    if (status != fmi2OK)
        return status;
    for (size_t i = 0; i < n; i++) {
        char kind = in->slave.kinds[vr[i]];
        if (kind == OUTPUT)
            return refuse(in, "%s: cannot set output %s: outputs are computed by the FMU; "
                              "nothing set", call, in->slave.names[vr[i]]);
        if (kind != INPUT && in->state != INSTANTIATED && in->state != INITIALIZATION)
            return refuse(in, "%s: parameter %s is fixed: set it before "
                              "fmi2ExitInitializationMode (or after fmi2Reset); nothing set",
                          call, in->slave.names[vr[i]]);
    }
    return fmi2OK;
}

static double *real_cell(Instance *in, fmi2ValueReference vr)
{
    char kind = in->slave.kinds[vr];
    int b = kind == OUTPUT ? OUTPUTS : kind == INPUT ? INPUTS : REALS;
    return &in->slave.buffer[b][in->slave.slot[vr]];
}

static const char REAL_KINDS[] = {OUTPUT, INPUT, REAL_PARAMETER, 0};

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       fmi2Real value[])
{
    ENTER("fmi2GetReal", READABLE)
    fmi2Status status = check_refs(in, "fmi2GetReal", "Real", vr, nvr, value, REAL_KINDS);
    if (status != fmi2OK)
        return status;
    for (size_t i = 0; i < nvr; i++)
        value[i] = *real_cell(in, vr[i]);
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[])
{
    ENTER("fmi2SetReal", WRITABLE)
    fmi2Status status = check_settable(in, "fmi2SetReal", "Real", vr, nvr, value, REAL_KINDS);
    if (status != fmi2OK)
        return status;
    for (size_t i = 0; i < nvr; i++)
        *real_cell(in, vr[i]) = value[i]; /* inputs are checked for being finite at doStep */
    return fmi2OK;
}

/* A Python list of the value references. */
static PyObject *ref_list(const fmi2ValueReference vr[], size_t n)
{
    PyObject *list = py.PyList_New((Py_ssize_t)n);
    for (size_t i = 0; list && i < n; i++)
        py.PyList_SetItem(list, (Py_ssize_t)i, py.PyLong_FromUnsignedLong(vr[i]));
    return list;
}

/* slave.<method>(vrs) -> list of n values; NULL with the status in *status. */
static PyObject *get_values(Instance *in, const char *call, const char *method,
                            const fmi2ValueReference vr[], size_t n, fmi2Status *status)
{
    PyObject *refs = ref_list(vr, n);
    PyObject *values = refs ? call_method(in, method, refs, NULL) : NULL;
    py.Py_DecRef(refs);
    *status = finish(in, values, call);
    if (values && py.PySequence_Size(values) != (Py_ssize_t)n) {
        py.PyErr_Clear();
        *status = refuse(in, "%s: the slave returned a wrong number of values", call);
    }
    if (*status >= fmi2Error) {
        py.Py_DecRef(values);
        return NULL;
    }
    return values;
}

static const char INTEGER_KINDS[] = {INTEGER_PARAMETER, 0};
static const char STRING_KINDS[] = {STRING_PARAMETER, 0};

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Integer value[])
{
    ENTER("fmi2GetInteger", READABLE)
    fmi2Status status = check_refs(in, "fmi2GetInteger", "Integer", vr, nvr, value, INTEGER_KINDS);
    if (status != fmi2OK || nvr == 0)
        return status;
    PyGILState_STATE gil = py.PyGILState_Ensure();
    PyObject *values = get_values(in, "fmi2GetInteger", "get_integer", vr, nvr, &status);
    for (size_t i = 0; values && i < nvr; i++) {
        PyObject *v = py.PySequence_GetItem(values, (Py_ssize_t)i);
        value[i] = v ? (fmi2Integer)py.PyLong_AsLong(v) : 0;
        py.Py_DecRef(v);
    }
    if (values && py.PyErr_Occurred())
        status = finish(in, NULL, "fmi2GetInteger");
    py.Py_DecRef(values);
    py.PyGILState_Release(gil);
    return status;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         fmi2String value[])
{
    ENTER("fmi2GetString", READABLE)
    fmi2Status status = check_refs(in, "fmi2GetString", "String", vr, nvr, value, STRING_KINDS);
    if (status != fmi2OK || nvr == 0)
        return status;
    PyGILState_STATE gil = py.PyGILState_Ensure();
    PyObject *values = get_values(in, "fmi2GetString", "get_string", vr, nvr, &status);
    if (values) { /* the strings stay valid until the next fmi2GetString on the instance */
        int ok = 1;
        for (size_t i = 0; i < nvr; i++) {
            PyObject *item = py.PySequence_GetItem(values, (Py_ssize_t)i);
            value[i] = item ? py.PyUnicode_AsUTF8AndSize(item, NULL) : NULL;
            ok = ok && value[i] != NULL;
            py.Py_DecRef(item); /* `values` holds it */
        }
        if (!ok)
            status = finish(in, NULL, "fmi2GetString");
        py.Py_DecRef(in->strings);
        in->strings = values;
    }
    py.PyGILState_Release(gil);
    return status;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Boolean value[])
{
    ENTER("fmi2GetBoolean", READABLE)
    return check_refs(in, "fmi2GetBoolean", "Boolean", vr, nvr, value, "");
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[])
{
    ENTER("fmi2SetBoolean", WRITABLE)
    return check_refs(in, "fmi2SetBoolean", "Boolean", vr, nvr, value, "");
}

/* slave.<method>(vrs, values) with `values` a list built by the caller (stolen). */
static fmi2Status set_values(Instance *in, const char *call, const char *method,
                             const fmi2ValueReference vr[], size_t n, PyObject *values)
{
    PyObject *refs = ref_list(vr, n);
    fmi2Status status = refs && values ? run(in, call, method, refs, values, NULL)
                                       : finish(in, NULL, call);
    py.Py_DecRef(refs);
    py.Py_DecRef(values);
    return status;
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[])
{
    ENTER("fmi2SetInteger", WRITABLE)
    fmi2Status status = check_settable(in, "fmi2SetInteger", "Integer", vr, nvr, value,
                                       INTEGER_KINDS);
    if (status != fmi2OK || nvr == 0)
        return status;
    PyGILState_STATE gil = py.PyGILState_Ensure();
    PyObject *values = py.PyList_New((Py_ssize_t)nvr);
    for (size_t i = 0; values && i < nvr; i++)
        py.PyList_SetItem(values, (Py_ssize_t)i, py.PyLong_FromLong(value[i]));
    status = set_values(in, "fmi2SetInteger", "set_integer", vr, nvr, values);
    py.PyGILState_Release(gil);
    return status;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[])
{
    ENTER("fmi2SetString", WRITABLE)
    fmi2Status status = check_settable(in, "fmi2SetString", "String", vr, nvr, value,
                                       STRING_KINDS);
    if (status != fmi2OK || nvr == 0)
        return status;
    for (size_t i = 0; i < nvr; i++)
        if (value[i] == NULL)
            return refuse(in, "fmi2SetString: the value for %s is a NULL pointer; nothing set",
                          in->slave.names[vr[i]]);
    PyGILState_STATE gil = py.PyGILState_Ensure();
    PyObject *values = py.PyList_New((Py_ssize_t)nvr);
    for (size_t i = 0; values && i < nvr; i++) {
        PyObject *s = py.PyUnicode_DecodeUTF8(value[i], (Py_ssize_t)strlen(value[i]), "strict");
        if (s == NULL) {
            char text[MESSAGE_LEN];
            exception_text(text, sizeof text);
            py.Py_DecRef(values);
            py.PyGILState_Release(gil);
            return refuse(in, "fmi2SetString: the value for %s is not valid UTF-8 (%s); "
                              "nothing set", in->slave.names[vr[i]], text);
        }
        py.PyList_SetItem(values, (Py_ssize_t)i, s);
    }
    status = set_values(in, "fmi2SetString", "set_string", vr, nvr, values);
    py.PyGILState_Release(gil);
    return status;
}

/* -- FMU state ----------------------------------------------------------------------------- */
#define STATE_CALLS LIVE

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    ENTER("fmi2GetFMUstate", STATE_CALLS)
    if (FMUstate == NULL)
        return refuse(in, "fmi2GetFMUstate: NULL pointer for the state");
    PyGILState_STATE gil = py.PyGILState_Ensure();
    PyObject *value = call_method(in, "save_state", NULL, NULL);
    fmi2Status status = finish(in, value, "fmi2GetFMUstate");
    if (value != NULL && status < fmi2Error) {
        FmuState *reuse = *FMUstate ? owned_state(in, *FMUstate) : NULL;
        if (reuse) { /* the master passed one of its states to be overwritten */
            py.Py_DecRef(reuse->value);
            py.Py_DecRef(reuse->bytes);
            reuse->value = value;
            reuse->bytes = NULL;
        } else {
            FmuState *state = new_state(in, value);
            if (state == NULL)
                status = refuse(in, "fmi2GetFMUstate: out of memory");
            *FMUstate = state;
        }
    } else {
        py.Py_DecRef(value);
    }
    py.PyGILState_Release(gil);
    return status;
}

static int slave_initialized(Instance *in)
{
    PyObject *flag = py.PyObject_GetAttrString(in->slave.obj, "initialized");
    int yes = flag ? py.PyObject_IsTrue(flag) == 1 : 0;
    py.Py_DecRef(flag);
    py.PyErr_Clear();
    return yes;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate)
{
    ENTER("fmi2SetFMUstate", STATE_CALLS)
    if (FMUstate == NULL)
        return refuse(in, "fmi2SetFMUstate: the state is NULL; pass one from fmi2GetFMUstate or "
                          "fmi2DeSerializeFMUstate of this instance; nothing changed");
    FmuState *state = owned_state(in, FMUstate);
    if (state == NULL)
        return refuse(in, "fmi2SetFMUstate: %p is not a state of this instance (freed, or "
                          "from another instance); nothing changed", FMUstate);
    PyGILState_STATE gil = py.PyGILState_Ensure();
    fmi2Status status = run(in, "fmi2SetFMUstate", "restore_state", state->value, NULL, NULL);
    if (status < fmi2Error)
        in->state = slave_initialized(in) ? STEP_COMPLETE : INSTANTIATED;
    py.PyGILState_Release(gil);
    return status;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    ENTER("fmi2FreeFMUstate", STATE_CALLS)
    if (FMUstate == NULL || *FMUstate == NULL)
        return fmi2OK; /* nothing to free */
    FmuState *state = owned_state(in, *FMUstate);
    if (state == NULL)
        return refuse(in, "fmi2FreeFMUstate: %p is not a state of this instance (freed "
                          "already, or from another instance)", *FMUstate);
    PyGILState_STATE gil = py.PyGILState_Ensure();
    drop_state(in, state);
    py.PyGILState_Release(gil);
    *FMUstate = NULL;
    return fmi2OK;
}

/* The state's bytes, serialized once (GIL held). */
static fmi2Status state_bytes(Instance *in, const char *call, FmuState *state)
{
    if (state->bytes)
        return fmi2OK;
    PyObject *bytes = call_method(in, "_fmu_state_to_bytes", state->value, NULL);
    fmi2Status status = finish(in, bytes, call);
    char *data;
    Py_ssize_t n;
    if (bytes && py.PyBytes_AsStringAndSize(bytes, &data, &n) != 0) {
        py.Py_DecRef(bytes);
        return finish(in, NULL, call);
    }
    if (status >= fmi2Error) {
        py.Py_DecRef(bytes);
        return status;
    }
    state->bytes = bytes;
    return status;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size)
{
    ENTER("fmi2SerializedFMUstateSize", STATE_CALLS)
    FmuState *state = owned_state(in, FMUstate);
    if (state == NULL || size == NULL)
        return refuse(in, "fmi2SerializedFMUstateSize: %s", size ? "not a state of this instance"
                                                                 : "NULL pointer for the size");
    PyGILState_STATE gil = py.PyGILState_Ensure();
    fmi2Status status = state_bytes(in, "fmi2SerializedFMUstateSize", state);
    if (status < fmi2Error) {
        char *data;
        Py_ssize_t n = 0;
        py.PyBytes_AsStringAndSize(state->bytes, &data, &n);
        *size = (size_t)n;
    }
    py.PyGILState_Release(gil);
    return status;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[],
                                 size_t size)
{
    ENTER("fmi2SerializeFMUstate", STATE_CALLS)
    FmuState *state = owned_state(in, FMUstate);
    if (state == NULL || serializedState == NULL)
        return refuse(in, "fmi2SerializeFMUstate: %s", serializedState ? "not a state of this instance"
                                                                       : "NULL buffer");
    PyGILState_STATE gil = py.PyGILState_Ensure();
    fmi2Status status = state_bytes(in, "fmi2SerializeFMUstate", state);
    if (status < fmi2Error) {
        char *data;
        Py_ssize_t n = 0;
        py.PyBytes_AsStringAndSize(state->bytes, &data, &n);
        if ((size_t)n > size)
            status = refuse(in, "fmi2SerializeFMUstate: a buffer of %zu bytes, the state needs "
                                "%zd (fmi2SerializedFMUstateSize)", size, n);
        else
            memcpy(serializedState, data, (size_t)n);
    }
    py.PyGILState_Release(gil);
    return status;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate)
{
    ENTER("fmi2DeSerializeFMUstate", STATE_CALLS)
    if ((serializedState == NULL && size > 0) || FMUstate == NULL)
        return refuse(in, "fmi2DeSerializeFMUstate: NULL %s", FMUstate ? "bytes" : "state pointer");
    PyGILState_STATE gil = py.PyGILState_Ensure();
    PyObject *bytes = py.PyBytes_FromStringAndSize(serializedState ? serializedState : "",
                                                   (Py_ssize_t)size);
    PyObject *value = bytes ? call_method(in, "_fmu_state_from_bytes", bytes, NULL) : NULL;
    py.Py_DecRef(bytes);
    fmi2Status status = finish(in, value, "fmi2DeSerializeFMUstate");
    if (value != NULL && status < fmi2Error) {
        FmuState *state = new_state(in, value);
        if (state == NULL)
            status = refuse(in, "fmi2DeSerializeFMUstate: out of memory");
        *FMUstate = state;
    } else {
        py.Py_DecRef(value);
    }
    py.PyGILState_Release(gil);
    return status;
}

/* -- what the FMU does not provide --------------------------------------------------------- */
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[],
                                        size_t nUnknown, const fmi2ValueReference vKnown_ref[],
                                        size_t nKnown, const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{
    (void)vUnknown_ref, (void)nUnknown, (void)vKnown_ref, (void)nKnown, (void)dvKnown,
        (void)dvUnknown;
    ENTER("fmi2GetDirectionalDerivative", READABLE)
    return refuse(in, "fmi2GetDirectionalDerivative: not provided "
                      "(providesDirectionalDerivative is false)");
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    (void)vr, (void)nvr, (void)order, (void)value;
    ENTER("fmi2SetRealInputDerivatives", WRITABLE)
    return refuse(in, "fmi2SetRealInputDerivatives: the FMU holds its inputs over a step "
                      "(canInterpolateInputs is false)");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                        size_t nvr, const fmi2Integer order[], fmi2Real value[])
{
    (void)vr, (void)nvr, (void)order, (void)value;
    ENTER("fmi2GetRealOutputDerivatives", READABLE)
    return refuse(in, "fmi2GetRealOutputDerivatives: not provided (maxOutputDerivativeOrder is 0)");
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    (void)value;
    ENTER("fmi2GetStatus", STATUS_QUERY)
    return refuse(in, "fmi2GetStatus(%d): no asynchronous step is ever pending", (int)s);
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    ENTER("fmi2GetRealStatus", STATUS_QUERY)
    if (s != fmi2LastSuccessfulTime || value == NULL)
        return refuse(in, "fmi2GetRealStatus: only fmi2LastSuccessfulTime, into a non-NULL value");
    PyGILState_STATE gil = py.PyGILState_Ensure();
    PyObject *t = call_method(in, "last_successful_time", NULL, NULL);
    fmi2Status status = finish(in, t, "fmi2GetRealStatus");
    if (t)
        *value = py.PyFloat_AsDouble(t);
    py.Py_DecRef(t);
    py.PyGILState_Release(gil);
    return status;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    (void)value;
    ENTER("fmi2GetIntegerStatus", STATUS_QUERY)
    return refuse(in, "fmi2GetIntegerStatus(%d): the FMU has no Integer status", (int)s);
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    ENTER("fmi2GetBooleanStatus", STATUS_QUERY)
    if (s != fmi2Terminated || value == NULL)
        return refuse(in, "fmi2GetBooleanStatus: only fmi2Terminated, into a non-NULL value");
    /* after a discarded step the FMU cannot go on by itself (fmi2SetFMUstate can) */
    *value = in->state == STEP_FAILED ? fmi2True : fmi2False;
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{
    (void)value;
    ENTER("fmi2GetStringStatus", STATUS_QUERY)
    return refuse(in, "fmi2GetStringStatus(%d): no asynchronous step is ever pending", (int)s);
}
