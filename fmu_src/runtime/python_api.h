/* The CPython functions the FMU's runtime calls, resolved at run time with dlsym.
 *
 * The library does not link libpython: it must load in any host, one that runs Python
 * (FMPy, libcosimpy: the interpreter's symbols are already in the process) and one
 * that does not (a C master: embed.c loads the libpython recorded at build time).
 * Python.h gives the types and struct layouts only; no function of it is called
 * directly (the build links with -z defs, so a direct call fails to link). */
#ifndef FLEXBEAM_PYTHON_API_H
#define FLEXBEAM_PYTHON_API_H

#include <Python.h>
#include <stddef.h>

#define FLEXBEAM_HIDDEN __attribute__((visibility("hidden")))

/* X(name): a function every host interpreter has (the stable ABI of 3.8+). */
#define FLEXBEAM_PY_CALLS(X) \
    X(Py_IsInitialized) X(PyGILState_Ensure) X(PyGILState_Release) X(Py_IncRef) X(Py_DecRef) \
    X(PyImport_ImportModule) X(PyObject_GetAttrString) X(PyObject_CallMethodObjArgs) \
    X(PyObject_Call) X(PyUnicode_InternFromString) X(PyUnicode_FromString) \
    X(PyUnicode_DecodeUTF8) X(PyUnicode_AsUTF8AndSize) X(PyObject_Str) X(PyFloat_FromDouble) \
    X(PyFloat_AsDouble) X(PyLong_FromLong) X(PyLong_FromUnsignedLong) X(PyLong_AsLong) \
    X(PyLong_AsUnsignedLong) X(PyObject_IsTrue) X(PyErr_Occurred) X(PyErr_Fetch) \
    X(PyErr_NormalizeException) X(PyErr_Clear) X(PyList_New) X(PyList_SetItem) X(PyList_Size) \
    X(PyList_GetItem) X(PyList_SetSlice) X(PySequence_GetItem) X(PySequence_Size) \
    X(PyObject_GetBuffer) X(PyBuffer_Release) X(PyBytes_FromStringAndSize) \
    X(PyBytes_AsStringAndSize) X(PyDict_GetItemString) X(PyObject_CallMethod) \
    X(PyObject_CallFunction) X(Py_VaBuildValue) X(PyErr_SetInterrupt) X(PyEval_SaveThread)

/* Only to start an interpreter of the version the runtime was compiled for. */
#define FLEXBEAM_PY_START(X) \
    X(PyPreConfig_InitIsolatedConfig) X(Py_PreInitialize) X(PyConfig_InitIsolatedConfig) X(PyConfig_SetBytesString) X(Py_InitializeFromConfig) \
    X(PyStatus_Exception) X(PyConfig_Clear)

#define FLEXBEAM_PY_MEMBER(name) __typeof__(&name) name;
typedef struct {
    FLEXBEAM_PY_CALLS(FLEXBEAM_PY_MEMBER)
    FLEXBEAM_PY_START(FLEXBEAM_PY_MEMBER)
    int (*IsFinalizing)(void); /* Py_IsFinalizing (3.13+) or _Py_IsFinalizing */
    PyObject *None;            /* _Py_NoneStruct: Py_None would link the symbol */
} PythonApi;
#undef FLEXBEAM_PY_MEMBER

FLEXBEAM_HIDDEN extern PythonApi py;

/* Make `py` usable: the host's interpreter if it runs one, else the one recorded in
 * RESOURCES/flexbeam_runtime.cfg (or named by $FLEXBEAM_PYTHON), loaded and started
 * once per process and never finalized. On return 0 the calling thread does not hold
 * the GIL. On -1, `why` says what was tried. */
FLEXBEAM_HIDDEN int python_start(const char *resources, char *why, size_t size);

/* The interpreter can run Python now (started, not finalizing). */
FLEXBEAM_HIDDEN int python_alive(void);

/* The value of KEY=value in RESOURCES/flexbeam_runtime.cfg (first line of that key). */
FLEXBEAM_HIDDEN int runtime_setting(const char *resources, const char *key, char *value,
                                    size_t size);

#endif
