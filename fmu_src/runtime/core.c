/* The runtime's core (core.h): handles, the log, instances and their slave, FMU states,
 * value references. Every formatted write is bounded (snprintf into fixed buffers whose
 * length is tracked), and what a master passes in (names, paths) is cut to a bound in
 * messages. */
#define _GNU_SOURCE
#include "core.h"

#include <math.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* -- handles ---------------------------------------------------------------------------- */
#define HANDLE_LIVE 0x666c7868616e646cULL /* "flxhandl" */
#define HANDLE_DEAD 0x666c78646561642eULL /* "flxdead." */

typedef struct Handle {
    uint64_t magic;
    void *object;
    struct Handle *next;
} Handle;

static pthread_mutex_t handle_lock = PTHREAD_MUTEX_INITIALIZER;
static Handle *live_handles = NULL;
/* Released handles stay allocated (24 bytes each, reachable from here), so that malloc
 * never gives their address to a new one: a stale handle cannot alias a live object. */
static Handle *retired_handles = NULL;

void *handle_new(void *object)
{
    Handle *h = calloc(1, sizeof *h);
    if (h == NULL)
        return NULL;
    h->magic = HANDLE_LIVE;
    h->object = object;
    pthread_mutex_lock(&handle_lock);
    h->next = live_handles;
    live_handles = h;
    pthread_mutex_unlock(&handle_lock);
    return h;
}

/* The live handle equal to `handle` (compared as a pointer, never read first), or NULL. */
static Handle *find_live(const void *handle)
{
    Handle *h = live_handles;
    while (h && (const void *)h != handle)
        h = h->next;
    return h;
}

void *handle_object(const void *handle)
{
    pthread_mutex_lock(&handle_lock);
    Handle *h = find_live(handle);
    void *object = h && h->magic == HANDLE_LIVE ? h->object : NULL;
    pthread_mutex_unlock(&handle_lock);
    return object;
}

void *handle_release(void *handle)
{
    void *object = NULL;
    pthread_mutex_lock(&handle_lock);
    for (Handle **p = &live_handles; *p; p = &(*p)->next)
        if ((void *)*p == handle) {
            Handle *h = *p;
            *p = h->next;
            object = h->object;
            h->magic = HANDLE_DEAD;
            h->object = NULL;
            h->next = retired_handles;
            retired_handles = h;
            break;
        }
    pthread_mutex_unlock(&handle_lock);
    return object;
}

/* -- the log ---------------------------------------------------------------------------- */
static const char *status_category(int status)
{
    static const char *const names[] = {"logAll", "logStatusWarning", "logStatusDiscard",
                                        "logStatusError", "logStatusFatal"};
    return names[status < 0 || status > FATAL ? 0 : status];
}

void bounded_copy(char *out, size_t size, const char *text)
{
    size_t n = strlen(text);
    if (n < size) {
        memcpy(out, text, n + 1);
        return;
    }
    /* cut, and say so: "...<n bytes>" at the end */
    char tail[48];
    int t = snprintf(tail, sizeof tail, "... (%zu bytes)", n);
    size_t keep = size - 1 > (size_t)t ? size - 1 - (size_t)t : 0;
    memcpy(out, text, keep);
    snprintf(out + keep, size - keep, "%s", tail);
}

static void deliver(Instance *in, int status, const char *category, const char *message)
{
    if (in->emit == NULL || in->logger == NULL)
        return;
    int enabled = 1;
    for (int k = 0; k < in->n_categories; k++)
        if (!strcmp(in->category_names[k], category))
            enabled = (in->categories >> k) & 1u;
    if (status >= ERROR || (in->logging_on && enabled))
        in->emit(in, status, category, message);
}

void logf_status(Instance *in, int status, const char *format, ...)
{
    char message[MESSAGE_LEN];
    int n = snprintf(message, sizeof message, "%s: ", in->label);
    size_t used = n < 0 ? 0 : (size_t)n >= sizeof message ? sizeof message - 1 : (size_t)n;
    va_list args;
    va_start(args, format);
    vsnprintf(message + used, sizeof message - used, format, args);
    va_end(args);
    deliver(in, status, status_category(status), message);
}

int set_categories(Instance *in, int logging_on, size_t n, const char *const categories[])
{
    if (n > 0 && categories == NULL)
        return refuse(in, "%s: %zu categories but no array", in->call, n);
    uint32_t bits = 0;
    for (size_t i = 0; i < n; i++) {
        int k = 0;
        while (k < in->n_categories &&
               (categories[i] == NULL || strcmp(categories[i], in->category_names[k]) != 0))
            k++;
        if (k == in->n_categories) {
            char known[1024] = "";
            size_t used = 0;
            for (int j = 0; j < in->n_categories && used < sizeof known; j++) {
                int w = snprintf(known + used, sizeof known - used, "%s%s", j ? ", " : "",
                                 in->category_names[j]);
                used += w > 0 ? (size_t)w : 0;
            }
            return refuse(in, "%s: unknown log category '%.200s' (categories: %s)", in->call,
                          categories[i] ? categories[i] : "(NULL)", known);
        }
        bits |= 1u << k;
    }
    if (n == 0) {
        in->logging_on = logging_on;
        in->categories = ~0u;
    } else if (logging_on) {
        in->logging_on = 1;
        in->categories |= bits;
    } else {
        in->categories &= ~bits;
    }
    return OK;
}

/* -- the state machines ----------------------------------------------------------------- */
static void allowed_states(unsigned allowed, const char *const names[], int n_states, char *out,
                           size_t size)
{
    size_t used = 0;
    out[0] = '\0';
    for (int s = 0; s < n_states && used < size; s++)
        if (allowed & BIT(s)) {
            int n = snprintf(out + used, size - used, "%s%s", used ? ", " : "", names[s]);
            used += n > 0 ? (size_t)n : 0;
        }
}

Instance *instance_begin(void *c, const char *call, unsigned allowed, const char *const names[],
                         int n_states, int *status)
{
    Instance *in = handle_object(c);
    *status = ERROR;
    if (in == NULL) {
        fprintf(stderr, "flexbeam FMU: %s on %p, which is not a live instance of this FMU "
                        "(freed, or never instantiated): refused\n", call, c);
        return NULL;
    }
    in->call = call;
    if (in->state != STATE_FATAL && !python_alive()) {
        in->state = STATE_FATAL;
        logf_status(in, FATAL, "%s: the Python interpreter of this process is gone "
                               "(finalized); the instance cannot run any more", call);
        *status = FATAL;
        return NULL;
    }
    if (in->state == STATE_FATAL) {
        logf_status(in, FATAL, "%s: the instance failed fatally before (its Python "
                               "interpreter is gone): free it", call);
        *status = FATAL;
        return NULL;
    }
    if ((allowed & (in->exchange ? CS_ONLY : ME_ONLY)) != 0) {
        logf_status(in, ERROR, "%s is a function of %s, and this is a %s instance", call,
                    in->exchange ? "co-simulation" : "Model Exchange",
                    in->exchange ? "Model Exchange" : "co-simulation");
        return NULL;
    }
    if (!(allowed & BIT(in->state))) {
        char states[256];
        allowed_states(allowed, names, n_states, states, sizeof states);
        logf_status(in, ERROR, "%s is not allowed in state %s (only in: %s)", call,
                    names[in->state], states);
        return NULL;
    }
    return in;
}

int terminated_at_exit(void *c, int terminated)
{
    Instance *ending = handle_object(c);
    if (ending == NULL || python_alive())
        return 0;
    ending->state = terminated;
    return 1;
}

/* -- instances -------------------------------------------------------------------------- */
/* "file:///a/b" (also "file:/a/b", "file://localhost/a/b", a plain "/a/b"), %-decoded,
 * without trailing slashes; NULL if not a file URI */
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

static void set_label(Instance *in, const char *model)
{
    char name[LABEL_NAME_LEN + 1];
    bounded_copy(name, sizeof name, in->name);
    if (model)
        snprintf(in->label, sizeof in->label, "%.100s '%s'", model, name);
    else
        snprintf(in->label, sizeof in->label, "'%s'", name);
}

Instance *instance_new(const char *name, const char *resource_uri, Emit emit, void *logger,
                       void *environment, int logging_on)
{
    Instance *in = calloc(1, sizeof *in);
    if (in == NULL)
        return NULL;
    in->name = strdup(name ? name : "");
    in->emit = emit;
    in->logger = (void (*)(void))logger;
    in->environment = environment;
    in->logging_on = logging_on;
    in->categories = ~0u;
    in->call = "fmiInstantiate";
    if (in->name == NULL) {
        free(in);
        return NULL;
    }
    set_label(in, NULL);
    in->resources = uri_to_path(resource_uri);
    return in;
}

int set_resource_path(Instance *in, const char *path)
{
    free(in->resources);
    in->resources = path && path[0] ? strdup(path) : NULL;
    if (in->resources == NULL)
        return -1;
    size_t n = strlen(in->resources);
    while (n > 1 && in->resources[n - 1] == '/')
        in->resources[--n] = '\0';
    return 0;
}

int model_attribute(const char *resources, const char *name, char *value, size_t size)
{
    size_t n = strlen(resources) + 32;
    char *path = malloc(n);
    if (path == NULL)
        return -1;
    snprintf(path, n, "%s/../modelDescription.xml", resources);
    FILE *f = fopen(path, "rb");
    free(path);
    if (f == NULL)
        return -1;
    char head[8192], key[128];
    size_t got = fread(head, 1, sizeof head - 1, f);
    fclose(f);
    head[got] = '\0';
    int k = snprintf(key, sizeof key, " %s=\"", name);
    const char *start = k > 0 && (size_t)k < sizeof key ? strstr(head, key) : NULL;
    const char *end = start ? strchr(start + k, '"') : NULL;
    if (end == NULL || (size_t)(end - start - k) >= size)
        return -1;
    snprintf(value, size, "%.*s", (int)(end - start - k), start + k);
    return 0;
}

int offers_exchange(const Instance *in)
{
    char interfaces[64];
    return runtime_setting(in->resources, "fmu.interfaces", interfaces, sizeof interfaces) == 0 &&
           strstr(interfaces, "me") != NULL;
}

void instance_free(Instance *in)
{
    for (int k = 0; k < in->n_categories; k++)
        free(in->category_names[k]);
    free(in->name);
    free(in->resources);
    free(in);
}

/* "TypeName: message" of the pending exception, which is cleared (GIL held). */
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

/* The slave's messages, (status, category, text), into the log; the list emptied. */
static void drain(Instance *in)
{
    PyObject *list = in->slave.messages;
    Py_ssize_t n = list ? py.PyList_Size(list) : 0;
    for (Py_ssize_t i = 0; i < n; i++) {
        PyObject *item = py.PyList_GetItem(list, i); /* borrowed */
        PyObject *s = item ? py.PySequence_GetItem(item, 0) : NULL;
        PyObject *category = item ? py.PySequence_GetItem(item, 1) : NULL;
        PyObject *text = item ? py.PySequence_GetItem(item, 2) : NULL;
        long status = s ? py.PyLong_AsLong(s) : ERROR;
        if (status < OK || status > FATAL)
            status = ERROR;
        py.PyErr_Clear();
        deliver(in, (int)status, utf8(category, status_category((int)status)),
                utf8(text, "(no text)"));
        py.Py_DecRef(s);
        py.Py_DecRef(category);
        py.Py_DecRef(text);
    }
    if (n > 0)
        py.PyList_SetSlice(list, 0, n, NULL);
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

/* The interpreter is gone (the host's is finalizing): nothing can run any more. */
static int gone(Instance *in)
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

int slave_step(Instance *in, double start, double size)
{
    return slave_call(in, "step", "dd", start, size);
}

int slave_reset(Instance *in)
{
    return slave_call(in, "reset", "");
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
    PyObject *result = list ? METHOD(in, "dependencies", "kO", (unsigned long)vr, list)
                            : NULL;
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

double slave_time(Instance *in)
{
    PyGILState_STATE gil = py.PyGILState_Ensure();
    PyObject *t = METHOD(in, "last_successful_time", "");
    double value = t ? py.PyFloat_AsDouble(t) : 0.0;
    py.Py_DecRef(t);
    py.PyErr_Clear();
    py.PyGILState_Release(gil);
    return value;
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
    PyObject *result = refs && values ? METHOD(in, method, "OO", refs, values)
                                      : NULL;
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
    for (size_t i = 0; i < n; i++)
        if (values[i] == NULL)
            return refuse(in, "%s: the value for %s is a NULL pointer; nothing set", in->call,
                          in->slave.names[vr[i]]);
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
    for (size_t i = 0; status < ERROR && i < n_unknown; i++)
        out[i] = py.PyFloat_AsDouble(py.PyList_GetItem(values, (Py_ssize_t)i));
    py.PyErr_Clear();
    py.Py_DecRef(result);
    py.Py_DecRef(unknowns);
    py.Py_DecRef(knowns);
    py.Py_DecRef(seeds);
    py.Py_DecRef(values);
    py.PyGILState_Release(gil);
    return status;
}

/* -- creating the slave ----------------------------------------------------------------- */
/* The slave class: resources/flexbeam_fmu/loader.py run by path, its load_slave called
 * with the package name of flexbeam_runtime.cfg (GIL held). */
static PyObject *slave_class(Instance *in, char *why, size_t size)
{
    char package[256];
    if (runtime_setting(in->resources, "slave.package", package, sizeof package) != 0) {
        snprintf(why, size, "%.2000s/flexbeam_runtime.cfg names no slave.package",
                 in->resources);
        return NULL;
    }
    size_t n = strlen(in->resources) + 64;
    char *path = malloc(n);
    if (path == NULL) {
        snprintf(why, size, "out of memory");
        return NULL;
    }
    snprintf(path, n, "%s/flexbeam_fmu/loader.py", in->resources);
    PyObject *util = py.PyImport_ImportModule("importlib.util"), *spec = NULL, *module = NULL;
    PyObject *ran = NULL, *cls = NULL;
    if (util)
        spec = py.PyObject_CallMethod(util, "spec_from_file_location", "(ss)",
                                      "flexbeam_fmu_bootstrap", path);
    if (spec && spec != py.None)
        module = py.PyObject_CallMethod(util, "module_from_spec", "(O)", spec);
    if (module) {
        PyObject *loader = py.PyObject_GetAttrString(spec, "loader");
        ran = loader ? py.PyObject_CallMethod(loader, "exec_module", "(O)", module) : NULL;
        py.Py_DecRef(loader);
    }
    if (ran)
        cls = py.PyObject_CallMethod(module, "load_slave", "(ss)", in->resources, package);
    if (cls == NULL) {
        char text[MESSAGE_LEN / 2] = "the file is missing or not a loader";
        if (py.PyErr_Occurred())
            exception_text(text, sizeof text);
        snprintf(why, size, "cannot load the slave from %.2000s: %s", path, text);
    }
    free(path);
    py.Py_DecRef(ran);
    py.Py_DecRef(module);
    py.Py_DecRef(spec);
    py.Py_DecRef(util);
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

/* The buffer of each kind of Real value reference (-1: not a Real). */
static int buffer_of(char kind)
{
    switch (kind) {
    case OUTPUT: return OUTPUTS;
    case INPUT: return INPUTS;
    case REAL_PARAMETER: return REALS;
    case STATE: return STATES;
    case DERIVATIVE: return DERIVATIVES;
    default: return -1;
    }
}

/* The slave's layout(): the shared buffers, variable kinds and names, log categories. */
static int take_layout(Instance *in, Slave *s)
{
    static const char *const BUFFERS[N_BUFFERS] = {"outputs", "inputs", "reals", "states",
                                                   "derivatives", "nominals", "time"};
    PyObject *layout = METHOD(in, "layout", "");
    int ok = layout != NULL;
    for (int k = 0; ok && k < N_BUFFERS; k++) {
        PyObject *buffer = py.PyDict_GetItemString(layout, BUFFERS[k]); /* borrowed */
        ok = buffer != NULL && take_buffer(s, k, buffer) == 0;
    }
    PyObject *kinds_obj = ok ? py.PyDict_GetItemString(layout, "kinds") : NULL;
    PyObject *names = ok ? py.PyDict_GetItemString(layout, "names") : NULL;
    PyObject *categories = ok ? py.PyDict_GetItemString(layout, "categories") : NULL;
    Py_ssize_t n_kinds = 0;
    const char *kinds = kinds_obj ? py.PyUnicode_AsUTF8AndSize(kinds_obj, &n_kinds) : NULL;
    ok = ok && kinds && names && categories && py.PySequence_Size(names) == n_kinds;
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
        int b = buffer_of(kind);
        s->kinds[vr] = kind;
        s->slot[vr] = (uint32_t)(b >= 0 ? count[b]++ : others++);
        PyObject *name = py.PySequence_GetItem(names, (Py_ssize_t)vr);
        s->names[vr] = strdup(utf8(name, "?"));
        py.Py_DecRef(name);
        ok = s->names[vr] != NULL;
    }
    /* every buffer matches its value references (a state that is an output, the energies,
     * has the output's value reference) */
    for (int k = 0; ok && k < N_BUFFERS; k++)
        ok = k >= NOMINALS ? s->length[k] == (k == TIME ? 1 : s->length[STATES])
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

/* A new slave for `in` into *s (0), or -1 with the reason in `why` (GIL held). */
static int create_slave(Instance *in, Slave *s, char *why, size_t size)
{
    memset(s, 0, sizeof *s);
    PyObject *cls = slave_class(in, why, size);
    if (cls == NULL)
        return -1;
    s->obj = py.PyObject_CallFunction(cls, "(sss)", in->resources, in->name,
                                      in->exchange ? "me" : "cs");
    py.Py_DecRef(cls);
    if (s->obj && (s->messages = py.PyObject_GetAttrString(s->obj, "messages")) != NULL &&
        take_layout(in, s) == 0) {
        PyObject *name = py.PyObject_GetAttrString(s->obj, "name");
        set_label(in, utf8(name, "flexbeam FMU"));
        py.Py_DecRef(name);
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

int instance_start(Instance *in)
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

/* Release the slave and the states (the handles stay retired). Without a live
 * interpreter only the C memory is freed: the interpreter owned (and dropped) the rest. */
void instance_stop(Instance *in)
{
    int alive = python_alive();
    PyGILState_STATE gil = alive ? py.PyGILState_Ensure() : PyGILState_UNLOCKED;
    while (in->states) {
        FmuState *state = in->states;
        in->states = state->next;
        if (alive)
            py.Py_DecRef(state->bytes);
        free(state);
    }
    if (alive) {
        py.Py_DecRef(in->strings);
        release_slave(&in->slave);
        py.PyErr_Clear();
        py.PyGILState_Release(gil);
    } else {
        free_slave_memory(&in->slave);
    }
}

/* -- FMU states ------------------------------------------------------------------------- */
FmuState *state_owned(Instance *in, void *handle)
{
    FmuState *state = handle ? handle_object(handle) : NULL;
    for (FmuState *p = in->states; state && p; p = p->next)
        if (p == state)
            return state;
    return NULL;
}

/* A new state of `in` holding `bytes` (stolen), with a new handle into *handle. */
static int state_add(Instance *in, PyObject *bytes, void **handle)
{
    FmuState *state = calloc(1, sizeof *state);
    void *h = state ? handle_new(state) : NULL;
    if (h == NULL) {
        free(state);
        py.Py_DecRef(bytes);
        return refuse(in, "%s: out of memory", in->call);
    }
    state->bytes = bytes;
    state->next = in->states;
    in->states = state;
    *handle = h;
    return OK;
}

int state_save(Instance *in, void **handle)
{
    if (gone(in))
        return FATAL;
    FmuState *reuse = *handle ? state_owned(in, *handle) : NULL;
    PyGILState_STATE gil = py.PyGILState_Ensure();
    PyObject *out = py.PyList_New(0);
    PyObject *result = out ? METHOD(in, "save_state", "O", out)
                           : NULL;
    int status = finish(in, result);
    py.Py_DecRef(result);
    PyObject *bytes = status < ERROR && py.PyList_Size(out) == 1 ? py.PyList_GetItem(out, 0)
                                                                 : NULL;
    if (status < ERROR && bytes == NULL)
        status = refuse(in, "%s: the slave returned no state", in->call);
    if (bytes) {
        py.Py_IncRef(bytes);
        if (reuse) { /* the master passed one of its states to be overwritten */
            py.Py_DecRef(reuse->bytes);
            reuse->bytes = bytes;
        } else {
            status = state_add(in, bytes, handle) == OK ? status : ERROR;
        }
    }
    py.Py_DecRef(out);
    py.PyErr_Clear();
    py.PyGILState_Release(gil);
    return status;
}

int state_restore(Instance *in, FmuState *state, int *initialized)
{
    if (gone(in))
        return FATAL;
    PyGILState_STATE gil = py.PyGILState_Ensure();
    PyObject *result = METHOD(in, "restore_state", "O", state->bytes);
    int status = finish(in, result);
    py.Py_DecRef(result);
    py.PyGILState_Release(gil);
    if (status < ERROR) {
        *initialized = slave_initialized(in);
        in->stale = STALE_OUTPUTS | STALE_DERIVATIVES | STALE_STATES;
    }
    return status;
}

int state_free(Instance *in, void **handle)
{
    FmuState *state = state_owned(in, *handle);
    if (state == NULL)
        return refuse(in, "%s: %p is not a state of this instance (freed already, or from "
                          "another instance)", in->call, *handle);
    for (FmuState **p = &in->states; *p; p = &(*p)->next)
        if (*p == state) {
            *p = state->next;
            break;
        }
    handle_release(*handle);
    if (python_alive()) {
        PyGILState_STATE gil = py.PyGILState_Ensure();
        py.Py_DecRef(state->bytes);
        py.PyGILState_Release(gil);
    }
    free(state);
    *handle = NULL;
    return OK;
}

int state_size(Instance *in, FmuState *state, size_t *size)
{
    if (gone(in))
        return FATAL;
    PyGILState_STATE gil = py.PyGILState_Ensure();
    char *data;
    Py_ssize_t n = 0;
    int failed = py.PyBytes_AsStringAndSize(state->bytes, &data, &n) != 0;
    py.PyErr_Clear();
    py.PyGILState_Release(gil);
    if (failed)
        return refuse(in, "%s: the state holds no bytes", in->call);
    *size = (size_t)n;
    return OK;
}

int state_serialize(Instance *in, FmuState *state, char *out, size_t size)
{
    size_t n;
    int status = state_size(in, state, &n);
    if (status != OK)
        return status;
    if (n > size)
        return refuse(in, "%s: a buffer of %zu bytes, the state needs %zu (ask its size "
                          "first)", in->call, size, n);
    PyGILState_STATE gil = py.PyGILState_Ensure();
    char *data;
    Py_ssize_t got = 0;
    py.PyBytes_AsStringAndSize(state->bytes, &data, &got);
    memcpy(out, data, n);
    py.PyGILState_Release(gil);
    return OK;
}

int state_deserialize(Instance *in, const char *data, size_t size, void **handle)
{
    if (gone(in))
        return FATAL;
    PyGILState_STATE gil = py.PyGILState_Ensure();
    PyObject *bytes = py.PyBytes_FromStringAndSize(data ? data : "", (Py_ssize_t)size);
    PyObject *result = bytes ? METHOD(in, "check_state_bytes", "O", bytes)
                             : NULL;
    int status = finish(in, result);
    py.Py_DecRef(result);
    if (status < ERROR)
        status = state_add(in, bytes, handle);
    else
        py.Py_DecRef(bytes);
    py.PyGILState_Release(gil);
    return status;
}

/* -- value references ------------------------------------------------------------------- */
const char REAL_KINDS[] = {OUTPUT, INPUT, REAL_PARAMETER, STATE, DERIVATIVE, 0};
const char INTEGER_KINDS[] = {INTEGER_PARAMETER, 0};
const char STRING_KINDS[] = {STRING_PARAMETER, 0};

/* the FMI functions' prefix of the instance's version */
static const char *api(const Instance *in)
{
    return in->version == 3 ? "fmi3" : "fmi2";
}

static const char *kind_name(const Instance *in, char kind)
{
    int v3 = in->version == 3;
    switch (kind) {
    case OUTPUT: return v3 ? "a Float64 output" : "a Real output";
    case INPUT: return v3 ? "a Float64 input" : "a Real input";
    case REAL_PARAMETER: return v3 ? "a Float64 parameter" : "a Real parameter";
    case INTEGER_PARAMETER: return v3 ? "an Int32 parameter" : "an Integer parameter";
    case STRING_PARAMETER: return "a String parameter";
    case STATE: return "a continuous state";
    case DERIVATIVE: return "a state derivative";
    default: return "a variable of another kind";
    }
}

int check_refs(Instance *in, const char *type, const uint32_t vr[], size_t n,
               const void *values, const char *kinds)
{
    if (n > 0 && (vr == NULL || values == NULL))
        return refuse(in, "%s: %zu value references, but a NULL array", in->call, n);
    for (size_t i = 0; i < n; i++) {
        if (vr[i] == in->slave.n_vars && in->version == 3)
            return refuse(in, "%s: value reference %u is the independent variable time (a "
                              "Float64 variable that only fmi3GetFloat64 reads)", in->call,
                          (unsigned)vr[i]);
        if (vr[i] >= in->slave.n_vars)
            return refuse(in, "%s: value reference %u does not exist (the FMU has value "
                              "references 0 to %zu)", in->call, (unsigned)vr[i],
                          in->slave.n_vars - (in->version == 3 ? 0 : 1));
        if (strchr(kinds, in->slave.kinds[vr[i]]) == NULL)
            return refuse(in, "%s: value reference %u (%s) is %s, not %s %s variable", in->call,
                          (unsigned)vr[i], in->slave.names[vr[i]],
                          kind_name(in, in->slave.kinds[vr[i]]),
                          strchr("AEIO", type[0]) ? "an" : "a", type);
    }
    return OK;
}

int check_settable(Instance *in, const char *type, const uint32_t vr[], size_t n,
                   const void *values, const char *kinds, int parameters_open)
{
    int status = check_refs(in, type, vr, n, values, kinds);
    if (status != OK)
        return status;
    for (size_t i = 0; i < n; i++) {
        char kind = in->slave.kinds[vr[i]];
        if (kind == OUTPUT || kind == DERIVATIVE)
            return refuse(in, "%s: cannot set %s %s: %s are computed by the FMU; nothing set",
                          in->call, kind == OUTPUT ? "output" : "derivative",
                          in->slave.names[vr[i]], kind == OUTPUT ? "outputs" : "derivatives");
        if (kind == STATE)
            return refuse(in, "%s: cannot set continuous state %s as a variable: set the "
                              "states with %sSetContinuousStates; nothing set",
                          in->call, in->slave.names[vr[i]], api(in));
        if (kind != INPUT && !parameters_open)
            return refuse(in, "%s: parameter %s is fixed: set it before the end of "
                              "initialization (or after a reset); nothing set", in->call,
                          in->slave.names[vr[i]]);
    }
    return OK;
}

double *real_cell(Instance *in, uint32_t vr)
{
    return &in->slave.buffer[buffer_of(in->slave.kinds[vr])][in->slave.slot[vr]];
}

/* What reading these value references needs brought up to date (STALE_* bits). */
static int stale_for(Instance *in, const uint32_t vr[], size_t n)
{
    int needed = 0;
    for (size_t i = 0; i < n && needed != in->stale; i++) {
        char kind = in->slave.kinds[vr[i]];
        needed |= kind == OUTPUT ? STALE_OUTPUTS : kind == DERIVATIVE ? STALE_DERIVATIVES
                : kind == STATE ? STALE_STATES : 0;
    }
    return needed & in->stale;
}

/* the FMI type of the Real buffers */
static const char *real_type(const Instance *in)
{
    return in->version == 3 ? "Float64" : "Real";
}

int get_reals(Instance *in, const uint32_t vr[], size_t n, double out[])
{
    int status = check_refs(in, real_type(in), vr, n, out, REAL_KINDS);
    int stale = status == OK ? stale_for(in, vr, n) : 0;
    if (stale)
        status = slave_refresh(in, stale);
    for (size_t i = 0; status < ERROR && i < n; i++)
        out[i] = *real_cell(in, vr[i]);
    return status;
}

int set_reals(Instance *in, const uint32_t vr[], size_t n, const double values[],
              int parameters_open)
{
    int status = check_settable(in, real_type(in), vr, n, values, REAL_KINDS, parameters_open);
    for (size_t i = 0; status == OK && i < n; i++)
        *real_cell(in, vr[i]) = values[i]; /* inputs are checked for being finite at a step */
    if (in->exchange && status == OK && n > 0)
        in->stale |= STALE_OUTPUTS | STALE_DERIVATIVES;
    return status;
}

/* -- co-simulation and Model Exchange ---------------------------------------------------- */
int cs_step(Instance *in, double start, double size)
{
    if (!(size >= 0))
        return refuse(in, "%s: communication step %g s is negative (or NaN)", in->call, size);
    if (size == 0)
        return OK;
    int status = slave_step(in, start, size);
    in->stale |= STALE_STATES | STALE_DERIVATIVES;
    return status;
}

int me_set_time(Instance *in, double time)
{
    if (!isfinite(time))
        return refuse(in, "%s: time %g is not finite; nothing set", in->call, time);
    in->slave.buffer[TIME][0] = time;
    in->stale |= STALE_OUTPUTS | STALE_DERIVATIVES;
    return OK;
}

/* nx is the number of continuous states; else fmiXError (logged). */
static int check_count(Instance *in, size_t nx, const void *values, const char *what)
{
    if (nx != in->slave.length[STATES])
        return refuse(in, "%s: %zu %s, but the FMU has %zu continuous states (the "
                          "ModelExchange states of its model description)", in->call, nx, what,
                      in->slave.length[STATES]);
    if (nx > 0 && values == NULL)
        return refuse(in, "%s: NULL array for %zu %s", in->call, nx, what);
    return OK;
}

int me_set_states(Instance *in, const double x[], size_t nx)
{
    int status = check_count(in, nx, x, "states");
    for (size_t i = 0; status == OK && i < nx; i++)
        if (!isfinite(x[i]))
            return refuse(in, "%s: state %zu (%s) is %g; give finite states; nothing set",
                          in->call, i, in->slave.state_names[i], x[i]);
    if (status == OK) {
        memcpy(in->slave.buffer[STATES], x, nx * sizeof *x);
        in->stale |= STALE_OUTPUTS | STALE_DERIVATIVES;
    }
    return status;
}

int me_get_derivatives(Instance *in, double dx[], size_t nx)
{
    int status = check_count(in, nx, dx, "derivatives");
    if (status == OK && (in->stale & STALE_DERIVATIVES))
        status = slave_refresh(in, STALE_DERIVATIVES);
    if (status < ERROR)
        memcpy(dx, in->slave.buffer[DERIVATIVES], nx * sizeof *dx);
    return status;
}

int me_get_states(Instance *in, double x[], size_t nx, int initializing)
{
    int status = check_count(in, nx, x, "states");
    if (status == OK && initializing) /* with the parameters set so far */
        status = slave_call(in, "initial_states", "");
    if (status < ERROR)
        memcpy(x, in->slave.buffer[STATES], nx * sizeof *x);
    return status;
}

int me_get_nominals(Instance *in, double x[], size_t nx)
{
    int status = check_count(in, nx, x, "nominals");
    if (status == OK)
        memcpy(x, in->slave.buffer[NOMINALS], nx * sizeof *x);
    return status;
}

int me_event_indicators(Instance *in, size_t ni)
{
    if (ni != 0)
        return refuse(in, "%s: %zu event indicators asked for; the FMU has none", in->call, ni);
    return OK;
}
