/* The FMI 2.0 co-simulation functions of the flexbeam FMU: the FMU's own runtime.
 *
 * It drives the Python slave (fmu_src/flexbeam_fmu/slave.py) directly:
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
#include "python_api.h"

#include <pthread.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#define INSTANCE_MAGIC 0x666c786265616d31ULL /* "flxbeam1" */
#define STATE_MAGIC 0x666c787374617431ULL    /* "flxstat1" */
#define MAX_CATEGORIES 32
#define MESSAGE_LEN 8192
#define RUNTIME_NAME "flexbeam-fmu"

enum { INSTANTIATED, INITIALIZATION, STEP_COMPLETE, STEP_FAILED, TERMINATED, ERROR_STATE,
       FATAL_STATE, N_STATES };
static const char *const STATE_NAMES[N_STATES] = {
    "instantiated", "initializationMode", "stepComplete", "stepFailed", "terminated", "error",
    "fatal"};
#define BIT(s) (1u << (s))
#define LIVE (BIT(INSTANTIATED) | BIT(INITIALIZATION) | BIT(STEP_COMPLETE) | BIT(STEP_FAILED) | \
              BIT(TERMINATED) | BIT(ERROR_STATE))
#define READABLE (LIVE & ~BIT(INSTANTIATED))
#define WRITABLE (BIT(INSTANTIATED) | BIT(INITIALIZATION) | BIT(STEP_COMPLETE))
#define STATUS_QUERY (BIT(STEP_COMPLETE) | BIT(STEP_FAILED) | BIT(TERMINATED))

/* what a value reference is, as the slave's runtime_layout letters say */
enum { OUTPUT = 'o', INPUT = 'i', REAL_PARAMETER = 'r', INTEGER_PARAMETER = 'n',
       STRING_PARAMETER = 's' };
enum { OUTPUTS, INPUTS, REALS, N_BUFFERS };

typedef struct FmuState {
    uint64_t magic;
    struct FmuState *next;
    PyObject *value; /* the slave's opaque state */
    PyObject *bytes; /* its serialization, once asked for */
} FmuState;

typedef struct {
    PyObject *obj, *log_queue;
    Py_buffer views[N_BUFFERS];
    int n_views;
    double *buffer[N_BUFFERS];
    size_t length[N_BUFFERS];
    size_t n_vars;
    char *kinds;    /* per value reference */
    uint32_t *slot; /* per value reference: index into its buffer */
    char **names;   /* per value reference */
} Slave;

typedef struct Instance {
    uint64_t magic;
    struct Instance *next;
    char *name, *resources, *label; /* label: "scene 'instance'" for messages */
    fmi2CallbackFunctions callbacks;
    int visible, logging_on, state;
    uint32_t categories; /* enabled log categories, bit k: category_names[k] */
    int n_categories;
    char *category_names[MAX_CATEGORIES];
    Slave slave;
    PyObject *s_do_step, *s_status, *zero; /* method and attribute names; the int 0 */
    PyObject *strings;                     /* the last fmi2GetString's values */
    FmuState *states;
} Instance;

static pthread_mutex_t registry_lock = PTHREAD_MUTEX_INITIALIZER;
static Instance *live_instances = NULL;

/* -- logging ------------------------------------------------------------------------ */
static const char *status_category(int status)
{
    static const char *const names[] = {"logAll", "logStatusWarning", "logStatusDiscard",
                                        "logStatusError", "logStatusFatal"};
    return names[status < 0 || status > 4 ? 0 : status];
}

/* Errors and fatal errors always reach the logger; other messages when logging is on
 * and their category is enabled (fmi2Instantiate's loggingOn, fmi2SetDebugLogging). */
static void deliver(Instance *in, int status, const char *category, const char *message)
{
    if (in->callbacks.logger == NULL)
        return;
    int enabled = 1;
    for (int k = 0; k < in->n_categories; k++)
        if (!strcmp(in->category_names[k], category))
            enabled = (in->categories >> k) & 1u;
    if (status >= fmi2Error || (in->logging_on && enabled))
        in->callbacks.logger(in->callbacks.componentEnvironment, in->name, (fmi2Status)status,
                             category, "%s", message);
}

static void logf_status(Instance *in, int status, const char *format, ...)
{
    char message[MESSAGE_LEN];
    int n = snprintf(message, sizeof message, "%s: ", in->label);
    va_list args;
    va_start(args, format);
    vsnprintf(message + n, sizeof message - (size_t)n, format, args);
    va_end(args);
    deliver(in, status, status_category(status), message);
}

#define refuse(in, ...) (logf_status((in), fmi2Error, __VA_ARGS__), fmi2Error)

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

/* -- calls into Python (GIL held) ------------------------------------------------------ */
/* "TypeName: message" of the pending exception, which is cleared. */
static void exception_text(char *out, size_t size)
{
    PyObject *type = NULL, *value = NULL, *tb = NULL;
    py.PyErr_Fetch(&type, &value, &tb);
    py.PyErr_NormalizeException(&type, &value, &tb);
    PyObject *name = type ? py.PyObject_GetAttrString(type, "__name__") : NULL;
    PyObject *text = value ? py.PyObject_Str(value) : NULL;
    const char *n = name ? py.PyUnicode_AsUTF8AndSize(name, NULL) : NULL;
    const char *t = text ? py.PyUnicode_AsUTF8AndSize(text, NULL) : NULL;
    snprintf(out, size, "%s: %s", n ? n : "exception", t ? t : "(no message)");
    py.PyErr_Clear();
    py.Py_DecRef(name);
    py.Py_DecRef(text);
    py.Py_DecRef(type);
    py.Py_DecRef(value);
    py.Py_DecRef(tb);
}

static const char *utf8(PyObject *obj, const char *fallback)
{
    const char *s = obj ? py.PyUnicode_AsUTF8AndSize(obj, NULL) : NULL;
    if (s == NULL) {
        py.PyErr_Clear();
        return fallback;
    }
    return s;
}

static void drain_log(Instance *in, Slave *s)
{
    PyObject *queue = s->log_queue;
    Py_ssize_t n = queue ? py.PyList_Size(queue) : 0;
    for (Py_ssize_t i = 0; i < n; i++) {
        PyObject *item = py.PyList_GetItem(queue, i); /* borrowed */
        PyObject *status = py.PyObject_GetAttrString(item, "status");
        PyObject *category = py.PyObject_GetAttrString(item, "category");
        PyObject *message = py.PyObject_GetAttrString(item, "msg");
        long s = status ? py.PyLong_AsLong(status) : fmi2Error;
        if (s < 0 || s > fmi2Fatal)
            s = fmi2Error;
        py.PyErr_Clear();
        deliver(in, (int)s, utf8(category, status_category((int)s)), utf8(message, "(no text)"));
        py.Py_DecRef(status);
        py.Py_DecRef(category);
        py.Py_DecRef(message);
    }
    if (n > 0)
        py.PyList_SetSlice(queue, 0, n, NULL);
    py.PyErr_Clear();
}

/* The status the slave recorded during the call (cleared for the next one). */
static int take_status(Instance *in, Slave *slave)
{
    PyObject *value = py.PyObject_GetAttr(slave->obj, in->s_status);
    long s = value ? py.PyLong_AsLong(value) : 0;
    py.Py_DecRef(value);
    py.PyErr_Clear();
    if (s != 0)
        py.PyObject_SetAttr(slave->obj, in->s_status, in->zero);
    return s < 0 ? 0 : s > fmi2Fatal ? fmi2Fatal : (int)s;
}

/* The status of a slave call that returned `result` (NULL: it raised). */
static fmi2Status finish(Instance *in, PyObject *result, const char *call)
{
    char text[MESSAGE_LEN] = "";
    if (result == NULL)
        exception_text(text, sizeof text);
    int status = take_status(in, &in->slave);
    drain_log(in, &in->slave);
    if (result == NULL) {
        if (status < fmi2Error) /* not logged by the slave itself */
            logf_status(in, fmi2Error, "%s failed: %s", call, text);
        return fmi2Error;
    }
    return (fmi2Status)status;
}

static PyObject *call_method(Instance *in, const char *method, PyObject *a, PyObject *b)
{
    PyObject *name = py.PyUnicode_InternFromString(method);
    PyObject *result = name ? py.PyObject_CallMethodObjArgs(in->slave.obj, name, a, b, NULL)
                            : NULL;
    py.Py_DecRef(name);
    return result;
}

/* -- the slave ------------------------------------------------------------------------ */
/* Loads the slave package by path under its unique name (reusing loader.import_package). */
static const char BOOTSTRAP[] =
    "import importlib.util, sys\n"
    "from pathlib import Path\n"
    "def load(resources, package, cls):\n"
    "    module = sys.modules.get(package)\n"
    "    if module is None:\n"
    "        if importlib.util.find_spec('pythonfmu') is None:\n"
    "            sys.path.append(resources)  # the copy pythonfmu's builder ships\n"
    "        folder = Path(resources) / 'flexbeam_fmu'\n"
    "        spec = importlib.util.spec_from_file_location(package + '_bootstrap',\n"
    "                                                      folder / 'loader.py')\n"
    "        loader = importlib.util.module_from_spec(spec)\n"
    "        spec.loader.exec_module(loader)\n"
    "        module = loader.import_package(package, folder)\n"
    "    return getattr(module, cls)\n";

static PyObject *slave_class(const char *resources, char *why, size_t size)
{
    char package[256], cls[256];
    if (runtime_setting(resources, "slave.package", package, sizeof package) != 0 ||
        runtime_setting(resources, "slave.class", cls, sizeof cls) != 0) {
        snprintf(why, size, "%s/flexbeam_runtime.cfg names no slave.package and slave.class",
                 resources);
        return NULL;
    }
    PyObject *globals = py.PyDict_New(), *ran = NULL, *args = NULL, *found = NULL;
    if (globals && py.PyDict_SetItemString(globals, "__builtins__", py.PyEval_GetBuiltins()) == 0)
        ran = py.PyRun_StringFlags(BOOTSTRAP, Py_file_input, globals, globals, NULL);
    PyObject *load = ran ? py.PyDict_GetItemString(globals, "load") : NULL; /* borrowed */
    if (load)
        args = py.Py_BuildValue("(sss)", resources, package, cls);
    if (args)
        found = py.PyObject_CallObject(load, args);
    if (found == NULL) {
        char text[MESSAGE_LEN / 2];
        exception_text(text, sizeof text);
        snprintf(why, size, "cannot import %s.%s from %s: %s", package, cls, resources, text);
    }
    py.Py_DecRef(args);
    py.Py_DecRef(ran);
    py.Py_DecRef(globals);
    return found;
}

static void release_slave(Slave *s)
{
    for (int i = 0; i < s->n_views; i++)
        py.PyBuffer_Release(&s->views[i]);
    py.Py_DecRef(s->log_queue);
    py.Py_DecRef(s->obj);
    if (s->names)
        for (size_t i = 0; i < s->n_vars; i++)
            free(s->names[i]);
    free(s->names);
    free(s->kinds);
    free(s->slot);
    memset(s, 0, sizeof *s);
}

/* A float64 vector view of `obj` into s->views[k]. */
static int take_buffer(Slave *s, int k, PyObject *obj)
{
    Py_buffer *view = &s->views[k];
    if (py.PyObject_GetBuffer(obj, view, PyBUF_WRITABLE | PyBUF_FORMAT | PyBUF_C_CONTIGUOUS) != 0)
        return -1;
    s->n_views = k + 1;
    if (view->itemsize != sizeof(double) || view->ndim != 1 || view->format == NULL ||
        strcmp(view->format, "d") != 0)
        return -1;
    s->buffer[k] = (double *)view->buf;
    s->length[k] = (size_t)view->len / sizeof(double);
    return 0;
}

/* The slave's shared buffers, variable kinds and names, log categories (first time). */
static int take_layout(Instance *in, Slave *s, char *why, size_t size)
{
    PyObject *method = py.PyUnicode_InternFromString("runtime_layout");
    PyObject *layout = method ? py.PyObject_CallMethodObjArgs(s->obj, method, NULL) : NULL;
    py.Py_DecRef(method);
    PyObject *item[6] = {NULL};
    int ok = layout != NULL && py.PySequence_Size(layout) == 6;
    for (int i = 0; ok && i < 6; i++)
        ok = (item[i] = py.PySequence_GetItem(layout, i)) != NULL;
    for (int k = 0; ok && k < N_BUFFERS; k++)
        ok = take_buffer(s, k, item[k]) == 0;
    Py_ssize_t n_kinds = 0;
    const char *kinds = ok ? py.PyUnicode_AsUTF8AndSize(item[3], &n_kinds) : NULL;
    ok = ok && kinds && py.PySequence_Size(item[4]) == n_kinds;
    if (ok) {
        s->n_vars = (size_t)n_kinds;
        s->kinds = malloc(s->n_vars + 1);
        s->slot = calloc(s->n_vars + 1, sizeof *s->slot);
        s->names = calloc(s->n_vars + 1, sizeof *s->names);
        ok = s->kinds && s->slot && s->names;
    }
    size_t count[N_BUFFERS] = {0}, others = 0;
    for (size_t vr = 0; ok && vr < s->n_vars; vr++) {
        char kind = kinds[vr];
        int b = kind == OUTPUT ? OUTPUTS : kind == INPUT ? INPUTS : kind == REAL_PARAMETER ? REALS : -1;
        s->kinds[vr] = kind;
        s->slot[vr] = (uint32_t)(b >= 0 ? count[b]++ : others++);
        PyObject *name = py.PySequence_GetItem(item[4], (Py_ssize_t)vr);
        s->names[vr] = strdup(utf8(name, "?"));
        py.Py_DecRef(name);
    }
    for (int k = 0; ok && k < N_BUFFERS; k++)
        ok = count[k] == s->length[k];
    Py_ssize_t n_categories = ok ? py.PySequence_Size(item[5]) : 0;
    for (Py_ssize_t k = 0; ok && in->n_categories == 0 && k < n_categories && k < MAX_CATEGORIES; k++) {
        PyObject *name = py.PySequence_GetItem(item[5], k);
        in->category_names[k] = strdup(utf8(name, "?"));
        py.Py_DecRef(name);
        if (k + 1 == n_categories || k + 1 == MAX_CATEGORIES)
            in->n_categories = (int)k + 1;
    }
    for (int i = 0; i < 6; i++)
        py.Py_DecRef(item[i]);
    py.Py_DecRef(layout);
    if (!ok) {
        char text[MESSAGE_LEN] = "the slave's runtime_layout() does not match the runtime";
        if (py.PyErr_Occurred())
            exception_text(text, sizeof text);
        snprintf(why, size, "%s", text);
    }
    return ok ? 0 : -1;
}

/* A new slave object for `in` into *s (0), or -1 with the reason logged. */
static int create_slave(Instance *in, Slave *s)
{
    char why[MESSAGE_LEN] = "";
    memset(s, 0, sizeof *s);
    PyObject *cls = slave_class(in->resources, why, sizeof why);
    PyObject *kwargs = NULL, *empty = NULL;
    if (cls) {
        PyObject *visible = py.PyBool_FromLong(in->visible);
        kwargs = py.Py_BuildValue("{s:s,s:s,s:O,s:s}", "instance_name", in->name, "resources",
                                  in->resources, "visible", visible, "runtime", RUNTIME_NAME);
        py.Py_DecRef(visible);
        empty = py.Py_BuildValue("()");
    }
    if (kwargs && empty) {
        s->obj = py.PyObject_Call(cls, empty, kwargs);
        if (s->obj == NULL)
            exception_text(why, sizeof why);
    }
    py.Py_DecRef(kwargs);
    py.Py_DecRef(empty);
    py.Py_DecRef(cls);
    if (s->obj) {
        s->log_queue = py.PyObject_GetAttrString(s->obj, "log_queue");
        if (s->log_queue == NULL || take_layout(in, s, why, sizeof why) != 0) {
            if (!why[0])
                exception_text(why, sizeof why);
        } else {
            PyObject *name = py.PyObject_GetAttrString(s->obj, "modelName");
            char label[1024];
            snprintf(label, sizeof label, "%s '%s'", utf8(name, "flexbeam FMU"), in->name);
            py.Py_DecRef(name);
            free(in->label);
            in->label = strdup(label);
            int status = take_status(in, s);
            drain_log(in, s);
            if (status < fmi2Error)
                return 0;
            snprintf(why, sizeof why, "the slave reported an error (see the messages above)");
        }
    }
    py.PyErr_Clear();
    logf_status(in, fmi2Error, "fmi2Instantiate failed: %s", why);
    release_slave(s);
    return -1;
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

/* Parameters are fixed: settable only before fmi2ExitInitializationMode. */
static fmi2Status check_settable(Instance *in, const char *call, const fmi2ValueReference vr[],
                                 size_t n)
{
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
    fmi2Status status = check_refs(in, "fmi2SetReal", "Real", vr, nvr, value, REAL_KINDS);
    if (status == fmi2OK)
        status = check_settable(in, "fmi2SetReal", vr, nvr);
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
    fmi2Status status = check_refs(in, "fmi2SetInteger", "Integer", vr, nvr, value, INTEGER_KINDS);
    if (status == fmi2OK)
        status = check_settable(in, "fmi2SetInteger", vr, nvr);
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
    fmi2Status status = check_refs(in, "fmi2SetString", "String", vr, nvr, value, STRING_KINDS);
    if (status == fmi2OK)
        status = check_settable(in, "fmi2SetString", vr, nvr);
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
