/* The bridge between an FMU instance and its Python slave (fmu_src/flexbeam_fmu/slave.py):
 * creating it (the slave package imported by path under its unique name, the class
 * called with pythonfmu's keywords plus runtime="flexbeam-fmu"), taking its shared
 * buffers, calling its methods, turning its recorded status, exceptions and log
 * queue into FMI statuses and logger calls. All but the logging (logf_status) need the
 * GIL held. */
#define _GNU_SOURCE
#include "instance.h"

#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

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

void logf_status(Instance *in, int status, const char *format, ...)
{
    char message[MESSAGE_LEN];
    int n = snprintf(message, sizeof message, "%s: ", in->label);
    va_list args;
    va_start(args, format);
    vsnprintf(message + n, sizeof message - (size_t)n, format, args);
    va_end(args);
    deliver(in, status, status_category(status), message);
}


/* -- calls into Python (GIL held) ------------------------------------------------------ */
/* "TypeName: message" of the pending exception, which is cleared. */
void exception_text(char *out, size_t size)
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
fmi2Status finish(Instance *in, PyObject *result, const char *call)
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

PyObject *call_method(Instance *in, const char *method, PyObject *a, PyObject *b)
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

void release_slave(Slave *s)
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
int create_slave(Instance *in, Slave *s)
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

