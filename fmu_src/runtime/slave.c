/* The calls into the Python slave (core.h): creating it and taking its layout (the shared
 * buffers), its methods (each gets the FMI call's name first), the exceptions and messages
 * they leave. Every function here takes and releases the GIL, or says that it is held. */
#define _GNU_SOURCE
#include "core.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* "TypeName: message" of the pending exception, which is cleared (GIL held); a
 * KeyboardInterrupt (the host's Ctrl-C, arrived while Python ran for the FMU) is raised
 * again in the host once the FMI call has returned. */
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
    if (n && !strcmp(n, "KeyboardInterrupt"))
        py.PyErr_SetInterrupt();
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

/* The slave's messages, (status, category, text), to the logger, each taken off the list
 * before it is delivered: a logger that calls the instance back (which logs and drains
 * again) finds the list consistent. GIL held. */
static void drain(Instance *in)
{
    PyObject *list = in->slave.messages;
    while (list && py.PyList_Size(list) > 0) {
        PyObject *item = py.PySequence_GetItem(list, 0);
        py.PyList_SetSlice(list, 0, 1, NULL);
        PyObject *s = item ? py.PySequence_GetItem(item, 0) : NULL;
        PyObject *category = item ? py.PySequence_GetItem(item, 1) : NULL;
        PyObject *text = item ? py.PySequence_GetItem(item, 2) : NULL;
        long status = s ? py.PyLong_AsLong(s) : ERROR;
        if (status < OK || status > FATAL)
            status = ERROR;
        py.PyErr_Clear();
        deliver(in, (int)status, utf8(category, status_category((int)status)),
                utf8(text, "(a message that is not text)"));
        py.Py_DecRef(s);
        py.Py_DecRef(category);
        py.Py_DecRef(text);
        py.Py_DecRef(item);
    }
    py.PyErr_Clear();
}

/* The status of a slave method's result (NULL: it raised, which the slave never should:
 * logged as an error), its messages logged; a KeyboardInterrupt is passed to the host's
 * interpreter (raised there once the FMI call has returned). GIL held. */
static int finish(Instance *in, PyObject *result)
{
    char text[MESSAGE_LEN / 2] = "";
    long status = ERROR;
    if (result == NULL)
        exception_text(text, sizeof text);
    else if ((status = py.PyLong_AsLong(result)) == -1 && py.PyErr_Occurred())
        exception_text(text, sizeof text);
    drain(in);
    if (text[0]) {
        logf_status(in, ERROR, "%s failed in the slave: %s", in->call, text);
        return ERROR;
    }
    if (status & INTERRUPTED)
        py.PyErr_SetInterrupt();
    status &= 0xFF;
    return status < OK || status > FATAL ? ERROR : (int)status;
}

int gone(Instance *in)
{
    if (python_alive())
        return 0;
    in->state = STATE_FATAL;
    logf_status(in, FATAL, "%s: the Python interpreter of this process is gone (finalized); "
                           "the instance cannot run any more", in->call);
    return 1;
}

/* slave.<method>(*args), `format` Py_BuildValue's for the whole tuple: the result, or NULL
 * with an exception set (GIL held). */
static PyObject *method_va(Instance *in, const char *method, const char *format, va_list ap)
{
    PyObject *callable = py.PyObject_GetAttrString(in->slave.obj, method);
    PyObject *args = callable ? py.Py_VaBuildValue(format, ap) : NULL; /* "(...)": a tuple */
    PyObject *result = args ? py.PyObject_Call(callable, args, NULL) : NULL;
    py.Py_DecRef(args);
    py.Py_DecRef(callable);
    return result;
}

static PyObject *method_call(Instance *in, const char *method, const char *format, ...)
{
    va_list ap;
    va_start(ap, format);
    PyObject *result = method_va(in, method, format, ap);
    va_end(ap);
    return result;
}

/* The way the runtime calls a slave method (GIL held): its first argument is always the
 * FMI function's name (in->call), which the slave's messages name. */
#define METHOD(in, method, format, ...) \
    method_call((in), (method), "(s" format ")", (in)->call, ##__VA_ARGS__)

int slave_call_v(Instance *in, const char *method, const char *format, ...)
{
    if (gone(in))
        return FATAL;
    PyGILState_STATE gil = py.PyGILState_Ensure();
    va_list ap;
    va_start(ap, format);
    PyObject *result = method_va(in, method, format, ap);
    va_end(ap);
    int status = finish(in, result);
    py.Py_DecRef(result);
    py.PyGILState_Release(gil);
    return status;
}

int slave_refresh(Instance *in, int stale)
{
    int status = slave_call(in, "refresh", "i", stale);
    if (status < ERROR)
        in->stale &= ~stale;
    return status;
}

int slave_initialized(Instance *in)
{
    PyGILState_STATE gil = py.PyGILState_Ensure();
    PyObject *flag = py.PyObject_GetAttrString(in->slave.obj, "initialized");
    int initialized = flag ? py.PyObject_IsTrue(flag) == 1 : 0;
    py.Py_DecRef(flag);
    py.PyErr_Clear();
    py.PyGILState_Release(gil);
    return initialized;
}

int slave_dependencies(Instance *in, uint32_t vr, uint32_t out[], size_t room, size_t *n)
{
    if (gone(in))
        return FATAL;
    PyGILState_STATE gil = py.PyGILState_Ensure();
    PyObject *list = py.PyList_New(0);
    PyObject *result = list ? METHOD(in, "dependencies", "kO", (unsigned long)vr, list) : NULL;
    int status = finish(in, result);
    py.Py_DecRef(result);
    Py_ssize_t count = status < ERROR ? py.PyList_Size(list) : 0;
    *n = count > 0 ? (size_t)count : 0;
    for (size_t i = 0; out && i < *n && i < room; i++)
        out[i] = (uint32_t)py.PyLong_AsUnsignedLong(py.PyList_GetItem(list, (Py_ssize_t)i));
    py.Py_DecRef(list);
    py.PyErr_Clear();
    py.PyGILState_Release(gil);
    return status;
}

/* A list of the value references (GIL held). */
static PyObject *ref_list(const uint32_t vr[], size_t n)
{
    PyObject *list = py.PyList_New((Py_ssize_t)n);
    for (size_t i = 0; list && i < n; i++)
        py.PyList_SetItem(list, (Py_ssize_t)i, py.PyLong_FromUnsignedLong(vr[i]));
    return list;
}

/* slave.<method>(refs, out) with `out` a list of n placeholders it fills: the values, or
 * NULL with the status in *status (GIL held). */
static PyObject *get_values(Instance *in, const char *method, const uint32_t vr[], size_t n,
                            int *status)
{
    PyObject *refs = ref_list(vr, n), *out = py.PyList_New((Py_ssize_t)n), *result = NULL;
    for (size_t i = 0; out && i < n; i++) {
        py.Py_IncRef(py.None);
        py.PyList_SetItem(out, (Py_ssize_t)i, py.None);
    }
    if (refs && out)
        result = METHOD(in, method, "OO", refs, out);
    *status = finish(in, result);
    py.Py_DecRef(result);
    py.Py_DecRef(refs);
    if (*status >= ERROR || py.PyList_Size(out) != (Py_ssize_t)n) {
        py.Py_DecRef(out);
        py.PyErr_Clear();
        if (*status < ERROR)
            *status = refuse(in, "%s: the slave returned a wrong number of values", in->call);
        return NULL;
    }
    return out;
}

int slave_get_ints(Instance *in, const uint32_t vr[], size_t n, int32_t out[])
{
    if (gone(in))
        return FATAL;
    int status;
    PyGILState_STATE gil = py.PyGILState_Ensure();
    PyObject *values = get_values(in, "get_integer", vr, n, &status);
    for (size_t i = 0; values && i < n; i++)
        out[i] = (int32_t)py.PyLong_AsLong(py.PyList_GetItem(values, (Py_ssize_t)i));
    if (values && py.PyErr_Occurred()) {
        char text[512];
        exception_text(text, sizeof text);
        status = refuse(in, "%s: %s", in->call, text);
    }
    py.Py_DecRef(values);
    py.PyGILState_Release(gil);
    return status;
}

int slave_get_strings(Instance *in, const uint32_t vr[], size_t n, const char *out[])
{
    if (gone(in))
        return FATAL;
    int status;
    PyGILState_STATE gil = py.PyGILState_Ensure();
    PyObject *values = get_values(in, "get_string", vr, n, &status);
    if (values) { /* the strings stay valid until the next string get on the instance */
        for (size_t i = 0; i < n; i++) {
            out[i] = py.PyUnicode_AsUTF8AndSize(py.PyList_GetItem(values, (Py_ssize_t)i), NULL);
            if (out[i] == NULL) {
                char text[512];
                exception_text(text, sizeof text);
                status = refuse(in, "%s: %s", in->call, text);
                break;
            }
        }
        py.Py_DecRef(in->strings);
        in->strings = values;
    }
    py.PyGILState_Release(gil);
    return status;
}

/* slave.<method>(refs, values) with `values` a list the caller built (stolen). */
static int set_values(Instance *in, const char *method, const uint32_t vr[], size_t n,
                      PyObject *values)
{
    PyObject *refs = ref_list(vr, n);
    PyObject *result = refs && values ? METHOD(in, method, "OO", refs, values) : NULL;
    int status = finish(in, result);
    py.Py_DecRef(result);
    py.Py_DecRef(refs);
    py.Py_DecRef(values);
    return status;
}

int slave_set_ints(Instance *in, const uint32_t vr[], size_t n, const int32_t values[])
{
    if (gone(in))
        return FATAL;
    PyGILState_STATE gil = py.PyGILState_Ensure();
    PyObject *list = py.PyList_New((Py_ssize_t)n);
    for (size_t i = 0; list && i < n; i++)
        py.PyList_SetItem(list, (Py_ssize_t)i, py.PyLong_FromLong(values[i]));
    int status = set_values(in, "set_integer", vr, n, list);
    py.PyGILState_Release(gil);
    return status;
}

int slave_set_strings(Instance *in, const uint32_t vr[], size_t n, const char *const values[])
{
    if (gone(in))
        return FATAL;
    PyGILState_STATE gil = py.PyGILState_Ensure();
    PyObject *list = py.PyList_New((Py_ssize_t)n);
    for (size_t i = 0; list && i < n; i++) {
        PyObject *s = py.PyUnicode_DecodeUTF8(values[i], (Py_ssize_t)strlen(values[i]), "strict");
        if (s == NULL) {
            char text[512];
            exception_text(text, sizeof text);
            py.Py_DecRef(list);
            py.PyGILState_Release(gil);
            return refuse(in, "%s: the value for %s is not valid UTF-8 (%s); nothing set",
                          in->call, in->slave.names[vr[i]], text);
        }
        py.PyList_SetItem(list, (Py_ssize_t)i, s);
    }
    int status = set_values(in, "set_string", vr, n, list);
    py.PyGILState_Release(gil);
    return status;
}

/* The directional derivatives, into out only if they are all finite (GIL held). */
static int take_sensitivities(Instance *in, PyObject *values, const uint32_t unknown[],
                              size_t n, double out[])
{
    for (size_t i = 0; i < n; i++) {
        double d = py.PyFloat_AsDouble(py.PyList_GetItem(values, (Py_ssize_t)i));
        if (!isfinite(d)) {
            py.PyErr_Clear();
            return refuse(in, "%s: the derivative of %s is not finite at these states and "
                              "inputs (%g): nothing written", in->call,
                          in->slave.names[unknown[i]], d);
        }
    }
    for (size_t i = 0; i < n; i++)
        out[i] = py.PyFloat_AsDouble(py.PyList_GetItem(values, (Py_ssize_t)i));
    return OK;
}

int slave_directional(Instance *in, const uint32_t unknown[], size_t n_unknown,
                      const uint32_t known[], size_t n_known, const double seed[], double out[])
{
    if (gone(in))
        return FATAL;
    PyGILState_STATE gil = py.PyGILState_Ensure();
    PyObject *unknowns = ref_list(unknown, n_unknown), *knowns = ref_list(known, n_known);
    PyObject *seeds = py.PyList_New((Py_ssize_t)n_known);
    for (size_t i = 0; seeds && i < n_known; i++)
        py.PyList_SetItem(seeds, (Py_ssize_t)i, py.PyFloat_FromDouble(seed[i]));
    PyObject *values = py.PyList_New((Py_ssize_t)n_unknown), *result = NULL;
    for (size_t i = 0; values && i < n_unknown; i++)
        py.PyList_SetItem(values, (Py_ssize_t)i, py.PyFloat_FromDouble(0.0));
    if (unknowns && knowns && seeds && values)
        result = METHOD(in, "directional", "OOOO", unknowns, knowns, seeds, values);
    int status = finish(in, result);
    if (status < ERROR) {
        int taken = take_sensitivities(in, values, unknown, n_unknown, out);
        status = taken != OK ? taken : status;
    }
    py.PyErr_Clear();
    py.Py_DecRef(result);
    py.Py_DecRef(unknowns);
    py.Py_DecRef(knowns);
    py.Py_DecRef(seeds);
    py.Py_DecRef(values);
    py.PyGILState_Release(gil);
    return status;
}

/* -- FMU states: the slave's bytes ------------------------------------------------------- */
/* `obj` (stolen) as the state *into, if it is bytes (GIL held) */
static int take_bytes(Instance *in, PyObject *obj, Bytes *into)
{
    char *data = NULL;
    Py_ssize_t size = 0;
    if (obj == NULL || py.PyBytes_AsStringAndSize(obj, &data, &size) != 0) {
        py.PyErr_Clear();
        py.Py_DecRef(obj);
        return refuse(in, "%s: the slave returned no state", in->call);
    }
    *into = (Bytes){obj, data, (size_t)size};
    return OK;
}

int slave_save_state(Instance *in, Bytes *saved)
{
    if (gone(in))
        return FATAL;
    PyGILState_STATE gil = py.PyGILState_Ensure();
    PyObject *out = py.PyList_New(0);
    PyObject *result = out ? METHOD(in, "save_state", "O", out) : NULL;
    int status = finish(in, result);
    py.Py_DecRef(result);
    if (status < ERROR) {
        PyObject *obj = py.PyList_Size(out) == 1 ? py.PyList_GetItem(out, 0) : NULL;
        py.Py_IncRef(obj);
        int taken = take_bytes(in, obj, saved);
        status = taken != OK ? taken : status;
    }
    py.Py_DecRef(out);
    py.PyErr_Clear();
    py.PyGILState_Release(gil);
    return status;
}

int slave_restore_state(Instance *in, const Bytes *saved)
{
    if (gone(in))
        return FATAL;
    PyGILState_STATE gil = py.PyGILState_Ensure();
    PyObject *result = METHOD(in, "restore_state", "O", saved->obj);
    int status = finish(in, result);
    py.Py_DecRef(result);
    py.PyGILState_Release(gil);
    return status;
}

int slave_check_state(Instance *in, const void *data, size_t size, Bytes *made)
{
    if (gone(in))
        return FATAL;
    PyGILState_STATE gil = py.PyGILState_Ensure();
    PyObject *obj = py.PyBytes_FromStringAndSize(data ? data : "", (Py_ssize_t)size);
    PyObject *result = obj ? METHOD(in, "check_state_bytes", "O", obj) : NULL;
    int status = finish(in, result);
    py.Py_DecRef(result);
    if (status < ERROR) {
        int taken = take_bytes(in, obj, made);
        status = taken != OK ? taken : status;
    } else {
        py.Py_DecRef(obj);
    }
    py.PyGILState_Release(gil);
    return status;
}

void slave_drop(PyObject *obj)
{
    if (obj == NULL || !python_alive())
        return; /* the interpreter owned (and dropped) it */
    PyGILState_STATE gil = py.PyGILState_Ensure();
    py.Py_DecRef(obj);
    py.PyGILState_Release(gil);
}

/* -- creating the slave ------------------------------------------------------------------ */
/* The loader of the slave package: resources/flexbeam_fmu/loader.py run by path, once per
 * process and package (kept in sys.modules as <package>_bootstrap): an FMU unpacked again,
 * by a master's loop of runs, takes it from there rather than compiling loader.py afresh
 * (1.8 ms of an instance, profiled through fmpy.simulate_fmu of two_link). New reference
 * or NULL with the Python error set (GIL held). */
static PyObject *bootstrap(const char *resources, const char *package)
{
    char key[300];
    snprintf(key, sizeof key, "%s_bootstrap", package);
    PyObject *sys = py.PyImport_ImportModule("sys");
    PyObject *modules = sys ? py.PyObject_GetAttrString(sys, "modules") : NULL;
    PyObject *module = modules ? py.PyDict_GetItemString(modules, key) : NULL; /* borrowed */
    if (module != NULL) {
        py.Py_IncRef(module);
    } else if (modules != NULL) {
        PyObject *util = py.PyImport_ImportModule("importlib.util"), *spec = NULL, *ran = NULL;
        PyObject *path = py.PyUnicode_FromString(resources), *file = NULL;
        if (path) /* the resources' path joined in Python: no length limit here */
            file = py.PyObject_CallMethod(path, "__add__", "(s)", "/flexbeam_fmu/loader.py");
        if (util && file)
            spec = py.PyObject_CallMethod(util, "spec_from_file_location", "(sO)", key, file);
        if (spec && spec != py.None)
            module = py.PyObject_CallMethod(util, "module_from_spec", "(O)", spec);
        if (module) {
            PyObject *loader = py.PyObject_GetAttrString(spec, "loader");
            ran = loader ? py.PyObject_CallMethod(loader, "exec_module", "(O)", module) : NULL;
            py.Py_DecRef(loader);
        }
        PyObject *kept = ran ? py.PyObject_CallMethod(modules, "setdefault", "(sO)", key,
                                                      module) : NULL; /* a racing thread's */
        py.Py_DecRef(module);
        module = kept;
        py.Py_DecRef(ran);
        py.Py_DecRef(spec);
        py.Py_DecRef(file);
        py.Py_DecRef(path);
        py.Py_DecRef(util);
    }
    py.Py_DecRef(modules);
    py.Py_DecRef(sys);
    return module;
}

/* The slave class: the loader's load_slave called with the package name of
 * flexbeam_runtime.cfg (GIL held). */
static PyObject *slave_class(Instance *in, char *why, size_t size)
{
    char package[256];
    if (runtime_setting(in->resources, "slave.package", package, sizeof package) != 0) {
        snprintf(why, size, "%.2000s/flexbeam_runtime.cfg names no slave.package",
                 in->resources);
        return NULL;
    }
    PyObject *module = bootstrap(in->resources, package), *cls = NULL;
    if (module)
        cls = py.PyObject_CallMethod(module, "load_slave", "(ss)", in->resources, package);
    if (cls == NULL) {
        char text[MESSAGE_LEN / 2] = "the file is missing or not a loader";
        if (py.PyErr_Occurred())
            exception_text(text, sizeof text);
        snprintf(why, size, "cannot load the slave from %.2000s/flexbeam_fmu/loader.py: %s",
                 in->resources, text);
    }
    py.Py_DecRef(module);
    return cls;
}

/* The C memory of a slave (no GIL needed). */
static void free_slave_memory(Slave *s)
{
    if (s->names)
        for (size_t i = 0; i < s->n_vars; i++)
            free(s->names[i]);
    if (s->state_names)
        for (size_t i = 0; i < s->length[STATES]; i++)
            free(s->state_names[i]);
    free(s->state_names);
    free(s->names);
    free(s->kinds);
    free(s->slot);
    memset(s, 0, sizeof *s);
}

static void release_slave(Slave *s)
{
    for (int i = 0; i < s->n_views; i++)
        py.PyBuffer_Release(&s->views[i]);
    py.Py_DecRef(s->messages);
    py.Py_DecRef(s->obj);
    free_slave_memory(s);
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

/* The value references of the layout's kinds and names, and the time variable after them
 * if the version has one (GIL held). */
static int take_variables(Instance *in, Slave *s, PyObject *kinds_obj, PyObject *names,
                          size_t count[N_BUFFERS])
{
    Py_ssize_t n_kinds = 0;
    const char *kinds = kinds_obj ? py.PyUnicode_AsUTF8AndSize(kinds_obj, &n_kinds) : NULL;
    if (!kinds || !names || py.PySequence_Size(names) != n_kinds)
        return -1;
    size_t n = (size_t)n_kinds + (in->v->time_variable ? 1 : 0), others = 0;
    s->kinds = malloc(n + 1);
    s->slot = calloc(n + 1, sizeof *s->slot);
    s->names = calloc(n + 1, sizeof *s->names);
    if (!s->kinds || !s->slot || !s->names)
        return -1;
    s->n_vars = n;
    for (size_t vr = 0; vr < n; vr++) {
        char kind = vr < (size_t)n_kinds ? kinds[vr] : TIME_VARIABLE;
        int b = buffer_of(kind);
        s->kinds[vr] = kind;
        s->slot[vr] = (uint32_t)(kind == TIME_VARIABLE ? 0 : b >= 0 ? count[b]++ : others++);
        PyObject *name = vr < (size_t)n_kinds ? py.PySequence_GetItem(names, (Py_ssize_t)vr)
                                              : NULL;
        s->names[vr] = strdup(name ? utf8(name, "?") : "time");
        py.Py_DecRef(name);
        if (s->names[vr] == NULL)
            return -1;
    }
    return 0;
}

/* The slave's layout(): the shared buffers, variable kinds and names, log categories. */
static int take_layout(Instance *in, Slave *s)
{
    static const char *const BUFFERS[N_BUFFERS] = {"outputs", "inputs", "reals", "states",
                                                   "derivatives", "nominals", "time",
                                                   "indicators"};
    PyObject *layout = METHOD(in, "layout", "");
    int ok = layout != NULL;
    for (int k = 0; ok && k < N_BUFFERS; k++) {
        PyObject *buffer = py.PyDict_GetItemString(layout, BUFFERS[k]); /* borrowed */
        ok = buffer != NULL && take_buffer(s, k, buffer) == 0;
    }
    PyObject *categories = ok ? py.PyDict_GetItemString(layout, "categories") : NULL;
    size_t count[N_BUFFERS] = {0};
    ok = ok && categories &&
         take_variables(in, s, py.PyDict_GetItemString(layout, "kinds"),
                        py.PyDict_GetItemString(layout, "names"), count) == 0;
    /* every buffer matches its value references (a state that is an output, the energies,
     * has the output's value reference) */
    for (int k = 0; ok && k < N_BUFFERS; k++)
        ok = k == NOMINALS ? s->length[k] == s->length[STATES] : k == TIME ? s->length[k] == 1
           : k == STATES ? count[k] <= s->length[k] : count[k] == s->length[k];
    PyObject *state_names = ok ? py.PyDict_GetItemString(layout, "state_names") : NULL;
    ok = ok && state_names && py.PySequence_Size(state_names) == (Py_ssize_t)s->length[STATES];
    if (ok && s->length[STATES]) {
        s->state_names = calloc(s->length[STATES], sizeof *s->state_names);
        ok = s->state_names != NULL;
    }
    for (size_t i = 0; ok && i < s->length[STATES]; i++) {
        PyObject *name = py.PySequence_GetItem(state_names, (Py_ssize_t)i);
        s->state_names[i] = strdup(utf8(name, "?"));
        py.Py_DecRef(name);
        ok = s->state_names[i] != NULL;
    }
    Py_ssize_t n_categories = ok ? py.PySequence_Size(categories) : 0;
    for (Py_ssize_t k = 0; ok && in->n_categories == 0 && k < n_categories && k < MAX_CATEGORIES; k++) {
        PyObject *name = py.PySequence_GetItem(categories, k);
        in->category_names[k] = strdup(utf8(name, "?"));
        py.Py_DecRef(name);
        if (k + 1 == n_categories || k + 1 == MAX_CATEGORIES)
            in->n_categories = (int)k + 1;
    }
    py.Py_DecRef(layout);
    return ok ? 0 : -1;
}

/* A new slave for `in` into *s (0), or -1 with the reason in `why` (GIL held). The slave
 * has the instance name as UTF-8 (a byte that is not UTF-8 as \xNN), as the messages. */
static int create_slave(Instance *in, Slave *s, char *why, size_t size)
{
    memset(s, 0, sizeof *s);
    PyObject *cls = slave_class(in, why, size);
    /* readable_copy keeps room for an escape (\xNN) and the NUL: 4 bytes a byte, and 5 */
    size_t n = 4 * strlen(in->name) + 6;
    char *name = malloc(n);
    if (cls && name) {
        readable_copy(name, n, in->name);
        s->obj = py.PyObject_CallFunction(cls, "(sss)", in->resources, name,
                                          in->exchange ? "me" : "cs");
    }
    free(name);
    py.Py_DecRef(cls);
    if (cls == NULL)
        return -1;
    if (s->obj && (s->messages = py.PyObject_GetAttrString(s->obj, "messages")) != NULL &&
        take_layout(in, s) == 0) {
        PyObject *model = py.PyObject_GetAttrString(s->obj, "name");
        set_label(in, utf8(model, "flexbeam FMU"));
        py.Py_DecRef(model);
        drain(in); /* what the slave said on its way (a cache note) */
        return 0;
    }
    char text[MESSAGE_LEN / 2] = "the slave's layout() does not match the runtime";
    if (py.PyErr_Occurred())
        exception_text(text, sizeof text);
    snprintf(why, size, "%s", text);
    py.PyErr_Clear();
    if (s->messages)
        drain(in);
    release_slave(s);
    return -1;
}

int slave_start(Instance *in)
{
    char why[MESSAGE_LEN];
    if (python_start(in->resources, why, sizeof why) != 0) {
        logf_status(in, ERROR, "%s: no Python to run in (tried%s). A host that does not run "
                               "Python itself needs the interpreter recorded in "
                               "%.1000s/flexbeam_runtime.cfg, or FLEXBEAM_PYTHON=<a python "
                               "executable with numpy, scipy and numba>",
                    in->call, why, in->resources);
        return -1;
    }
    PyGILState_STATE gil = py.PyGILState_Ensure();
    int failed = create_slave(in, &in->slave, why, sizeof why) != 0;
    py.PyGILState_Release(gil);
    if (failed)
        logf_status(in, ERROR, "%s failed: %s", in->call, why);
    return failed ? -1 : 0;
}

void slave_stop(Instance *in)
{
    if (!python_alive()) {
        free_slave_memory(&in->slave);
        return;
    }
    PyGILState_STATE gil = py.PyGILState_Ensure();
    py.Py_DecRef(in->strings);
    release_slave(&in->slave);
    py.PyErr_Clear();
    py.PyGILState_Release(gil);
}
