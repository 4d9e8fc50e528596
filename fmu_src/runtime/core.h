/* The runtime's core, shared by the FMI 2.0 and FMI 3.0 functions (fmi2.c, fmi3.c): an
 * instance of the FMU, the handles a master holds, the log, and the calls into the
 * Python slave (fmu_src/flexbeam_fmu/slave.py).
 *
 * The model sits behind a few calls of the slave: its shared buffers (layout), the life
 * cycle, step, save/restore state, non-Real parameters. Everything else is C: the state
 * machine of each FMI version, the value-reference checks, Get/Set of Reals (straight
 * from and to the shared float64 buffers, no Python), the handles and the log. */
#ifndef FLEXBEAM_CORE_H
#define FLEXBEAM_CORE_H

#include "python_api.h"

#include <stdint.h>

#define MESSAGE_LEN 8192
#define LABEL_NAME_LEN 200 /* an instance name is cut to this in messages */
#define MAX_CATEGORIES 32
#define RUNTIME_NAME "flexbeam-fmu"

/* FMI statuses: the same numbers in FMI 2.0 and 3.0 */
enum { OK, WARNING, DISCARD, ERROR, FATAL };
#define INTERRUPTED 0x100 /* added to a slave's status: a KeyboardInterrupt for the host */
#define STATE_FATAL 31     /* the state of an instance whose interpreter is gone, in any
                              FMI version's state machine */

/* what a value reference is (the slave's layout letters) */
enum { OUTPUT = 'o', INPUT = 'i', REAL_PARAMETER = 'r', INTEGER_PARAMETER = 'n',
       STRING_PARAMETER = 's' };
enum { OUTPUTS, INPUTS, REALS, N_BUFFERS };

typedef struct {
    PyObject *obj, *messages;
    Py_buffer views[N_BUFFERS];
    int n_views;
    double *buffer[N_BUFFERS];
    size_t length[N_BUFFERS];
    size_t n_vars;
    char *kinds;    /* per value reference */
    uint32_t *slot; /* per value reference: index into its buffer */
    char **names;   /* per value reference */
} Slave;

typedef struct Instance Instance;
/* how an FMI version's logger takes a message */
typedef void (*Emit)(Instance *in, int status, const char *category, const char *message);

typedef struct FmuState {
    PyObject *bytes; /* the slave's state (model.state_format bytes) */
    struct FmuState *next;
} FmuState;

struct Instance {
    char *name, *resources;
    char label[LABEL_NAME_LEN + 320]; /* "scene 'instance'" for messages, bounded */
    Emit emit;
    void *environment;     /* the master's pointer its logger gets back */
    void (*logger)(void);  /* the master's logger, of the FMI version's type */
    int logging_on;
    uint32_t categories;   /* enabled log categories, bit k: category_names[k] */
    int n_categories;
    char *category_names[MAX_CATEGORIES];
    int state;             /* the FMI version's state machine */
    const char *call;      /* the FMI function running (for messages) */
    Slave slave;
    FmuState *states;
    PyObject *strings;     /* the values of the last string get */
};

/* -- handles: what a master holds. A handle is never reused, so a stale one (a freed
 *    instance or state) is refused without being read, whatever was allocated since. -- */
FLEXBEAM_HIDDEN void *handle_new(void *object);
FLEXBEAM_HIDDEN void *handle_object(const void *handle); /* NULL: not a live handle */
FLEXBEAM_HIDDEN void *handle_release(void *handle);      /* its object, or NULL */

/* -- the log (no GIL needed). Errors and fatal errors always reach the logger; other
 *    messages when logging is on and their category is enabled. -- */
FLEXBEAM_HIDDEN void logf_status(Instance *in, int status, const char *format, ...)
    __attribute__((format(printf, 3, 4)));
#define refuse(in, ...) (logf_status((in), ERROR, __VA_ARGS__), (int)ERROR)
FLEXBEAM_HIDDEN int set_categories(Instance *in, int logging_on, size_t n,
                                   const char *const categories[]);
FLEXBEAM_HIDDEN void bounded_copy(char *out, size_t size, const char *text);

/* -- instances -- */
FLEXBEAM_HIDDEN Instance *instance_new(const char *name, const char *resource_uri, Emit emit,
                                       void *logger, void *environment, int logging_on);
/* Start Python and create the slave; -1 with the reason logged. */
FLEXBEAM_HIDDEN int instance_start(Instance *in);
/* Release the slave and the states (quietly, and only the C memory, once the interpreter
 * is gone), then the instance. */
FLEXBEAM_HIDDEN void instance_stop(Instance *in);
FLEXBEAM_HIDDEN void instance_free(Instance *in);

/* -- calls into the slave (each takes and releases the GIL) -- */
/* slave.<method>(args) -> status; `format` as Py_BuildValue's for the arguments ("" none) */
FLEXBEAM_HIDDEN int slave_call(Instance *in, const char *method, const char *format, ...);
FLEXBEAM_HIDDEN int slave_step(Instance *in, double start, double size);
FLEXBEAM_HIDDEN int slave_reset(Instance *in);
FLEXBEAM_HIDDEN double slave_time(Instance *in);
/* Integer and String parameters: vr, n checked by the caller */
FLEXBEAM_HIDDEN int slave_get_ints(Instance *in, const uint32_t vr[], size_t n, int32_t out[]);
FLEXBEAM_HIDDEN int slave_set_ints(Instance *in, const uint32_t vr[], size_t n,
                                   const int32_t values[]);
FLEXBEAM_HIDDEN int slave_get_strings(Instance *in, const uint32_t vr[], size_t n,
                                      const char *out[]);
FLEXBEAM_HIDDEN int slave_set_strings(Instance *in, const uint32_t vr[], size_t n,
                                      const char *const values[]);

/* -- FMU states -- */
FLEXBEAM_HIDDEN FmuState *state_owned(Instance *in, void *handle);
FLEXBEAM_HIDDEN int state_save(Instance *in, void **handle); /* new, or overwrite *handle's */
FLEXBEAM_HIDDEN int state_restore(Instance *in, FmuState *state);
FLEXBEAM_HIDDEN int state_free(Instance *in, void **handle);
FLEXBEAM_HIDDEN int state_size(Instance *in, FmuState *state, size_t *size);
FLEXBEAM_HIDDEN int state_serialize(Instance *in, FmuState *state, char *out, size_t size);
FLEXBEAM_HIDDEN int state_deserialize(Instance *in, const char *data, size_t size, void **handle);

/* -- value references -- */
/* Every vr[i] exists and is of one of `kinds` ("type": the FMI type, for messages). */
FLEXBEAM_HIDDEN int check_refs(Instance *in, const char *type, const uint32_t vr[], size_t n,
                               const void *values, const char *kinds);
/* check_refs, and every vr[i] may be set now (`parameters_open`: before the end of
 * initialization) */
FLEXBEAM_HIDDEN int check_settable(Instance *in, const char *type, const uint32_t vr[],
                                   size_t n, const void *values, const char *kinds,
                                   int parameters_open);
FLEXBEAM_HIDDEN double *real_cell(Instance *in, uint32_t vr);
/* fmi2/3 Get/Set of Reals: the one loop over the shared buffers */
FLEXBEAM_HIDDEN int get_reals(Instance *in, const uint32_t vr[], size_t n, double out[]);
FLEXBEAM_HIDDEN int set_reals(Instance *in, const uint32_t vr[], size_t n, const double values[],
                              int parameters_open);
FLEXBEAM_HIDDEN extern const char REAL_KINDS[], INTEGER_KINDS[], STRING_KINDS[];

#endif
