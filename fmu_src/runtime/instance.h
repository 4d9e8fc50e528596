/* The runtime's instance of the FMU and its bridge to the Python slave (slave.c),
 * shared by the FMI functions (fmi2.c). */
#ifndef FLEXBEAM_INSTANCE_H
#define FLEXBEAM_INSTANCE_H

#include "python_api.h"

#include <stdint.h>

#include "fmi2Functions.h"

#define INSTANCE_MAGIC 0x666c786265616d31ULL /* "flxbeam1" */
#define STATE_MAGIC 0x666c787374617431ULL    /* "flxstat1" */
#define MAX_CATEGORIES 32
#define MESSAGE_LEN 8192
#define RUNTIME_NAME "flexbeam-fmu"

enum { INSTANTIATED, INITIALIZATION, STEP_COMPLETE, STEP_FAILED, TERMINATED, ERROR_STATE,
       FATAL_STATE, N_STATES };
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

/* -- slave.c: the FMI logger and the calls into the slave (GIL held) -- */
FLEXBEAM_HIDDEN void logf_status(Instance *in, int status, const char *format, ...)
    __attribute__((format(printf, 3, 4)));
#define refuse(in, ...) (logf_status((in), fmi2Error, __VA_ARGS__), fmi2Error)
FLEXBEAM_HIDDEN void exception_text(char *out, size_t size);
FLEXBEAM_HIDDEN fmi2Status finish(Instance *in, PyObject *result, const char *call);
FLEXBEAM_HIDDEN PyObject *call_method(Instance *in, const char *method, PyObject *a, PyObject *b);
FLEXBEAM_HIDDEN int create_slave(Instance *in, Slave *s);
FLEXBEAM_HIDDEN void release_slave(Slave *s);

#endif
