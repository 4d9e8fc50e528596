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
       STRING_PARAMETER = 's', STATE = 'x', DERIVATIVE = 'd' };
/* the slave's float64 buffers; a value reference of kind STATE and DERIVATIVE indexes
 * STATES and DERIVATIVES */
enum { OUTPUTS, INPUTS, REALS, STATES, DERIVATIVES, NOMINALS, TIME, N_BUFFERS };
/* what a buffer of the slave may lag behind (Instance.stale; slave.refresh brings it up) */
enum { STALE_OUTPUTS = 1, STALE_DERIVATIVES = 2, STALE_STATES = 4 };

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
    char **state_names; /* per continuous state */
} Slave;

typedef struct Instance Instance;
/* how an FMI version's logger takes a message */
typedef void (*Emit)(Instance *in, int status, const char *category, const char *message);

typedef struct FmuState {
    PyObject *bytes; /* the slave's state (model.run.state_format bytes) */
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
    int version;           /* 3: created by the FMI 3.0 functions (else 2.0): the type and
                              function names of its messages */
    int exchange;          /* a Model Exchange instance (else co-simulation) */
    int stale;             /* STALE_* bits */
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

/* -- the state machines (fmi2.c, fmi3.c): the states each function is allowed in are a
 *    mask of BIT(state), with a bit for the functions of only one interface -- */
#define BIT(s) (1u << (s))
#define CS_ONLY (1u << 29) /* the function belongs to co-simulation */
#define ME_ONLY (1u << 30) /* the function belongs to Model Exchange */
/* The instance behind handle `c` if `call` is allowed in its state; else NULL and
 * *status says why (logged; `names`: the names of the version's n_states states). A
 * stale or foreign handle is refused without being read. */
FLEXBEAM_HIDDEN Instance *instance_begin(void *c, const char *call, unsigned allowed,
                                         const char *const names[], int n_states,
                                         int *status);
/* Terminate at the host's exit (its interpreter finalized): nothing is left to finish,
 * the instance only takes the state `terminated`. 1 if that was the case. */
FLEXBEAM_HIDDEN int terminated_at_exit(void *c, int terminated);

/* -- instances -- */
FLEXBEAM_HIDDEN Instance *instance_new(const char *name, const char *resource_uri, Emit emit,
                                       void *logger, void *environment, int logging_on);
/* A plain folder path (FMI 3.0's resourcePath) as the instance's resources, trailing
 * slashes dropped; 0, or -1 (no path) */
FLEXBEAM_HIDDEN int set_resource_path(Instance *in, const char *path);
/* The value of attribute `name` of RESOURCES/../modelDescription.xml's root element (its
 * first 8 KB) into `value` (0), or -1 */
FLEXBEAM_HIDDEN int model_attribute(const char *resources, const char *name, char *value,
                                    size_t size);
/* The FMU offers Model Exchange (flexbeam_runtime.cfg: fmu.interfaces). */
FLEXBEAM_HIDDEN int offers_exchange(const Instance *in);
/* Start Python and create the slave; -1 with the reason logged. */
FLEXBEAM_HIDDEN int instance_start(Instance *in);
/* Release the slave and the states (quietly, and only the C memory, once the interpreter
 * is gone), then the instance. */
FLEXBEAM_HIDDEN void instance_stop(Instance *in);
FLEXBEAM_HIDDEN void instance_free(Instance *in);

/* -- calls into the slave (each takes and releases the GIL) -- */
/* slave.<method>(in->call, args) -> status: every slave method the runtime calls gets the
 * FMI function's name first (its messages name that call); `format` Py_BuildValue's for
 * the other arguments ("" none) */
#define slave_call(in, method, format, ...) \
    slave_call_v((in), (method), "(s" format ")", (in)->call, ##__VA_ARGS__)
FLEXBEAM_HIDDEN int slave_call_v(Instance *in, const char *method, const char *format, ...);
FLEXBEAM_HIDDEN int slave_step(Instance *in, double start, double size);
FLEXBEAM_HIDDEN int slave_reset(Instance *in);
FLEXBEAM_HIDDEN double slave_time(Instance *in);
/* out = J seed: the Jacobian of the unknowns (derivatives, outputs) with respect to the
 * knowns (states, inputs), by value reference (refs checked to exist by the caller) */
FLEXBEAM_HIDDEN int slave_directional(Instance *in, const uint32_t unknown[], size_t n_unknown,
                                      const uint32_t known[], size_t n_known,
                                      const double seed[], double out[]);
/* bring the buffers of `stale` bits up to date (slave.refresh) */
FLEXBEAM_HIDDEN int slave_refresh(Instance *in, int stale);
/* slave.initialized: the instance was initialized (after a state was restored) */
FLEXBEAM_HIDDEN int slave_initialized(Instance *in);
/* The value references vr depends on (its ModelStructure dependencies) into `out` (at
 * most `room` of them; NULL: none, count only), their number into *n (slave.dependencies) */
FLEXBEAM_HIDDEN int slave_dependencies(Instance *in, uint32_t vr, uint32_t out[], size_t room,
                                       size_t *n);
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
/* the state restored, every buffer marked stale; *initialized: the state is of an
 * initialized instance */
FLEXBEAM_HIDDEN int state_restore(Instance *in, FmuState *state, int *initialized);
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
/* fmi2/3 Get/Set of Reals: the one loop over the shared buffers (a Get first brings
 * what it reads up to date; a Set on Model Exchange marks the outputs and derivatives
 * stale) */
FLEXBEAM_HIDDEN int get_reals(Instance *in, const uint32_t vr[], size_t n, double out[]);
FLEXBEAM_HIDDEN int set_reals(Instance *in, const uint32_t vr[], size_t n, const double values[],
                              int parameters_open);
FLEXBEAM_HIDDEN extern const char REAL_KINDS[], INTEGER_KINDS[], STRING_KINDS[];

/* -- co-simulation and Model Exchange, the same in both versions (in->call names the
 *    function in messages) -- */
/* One communication step (size >= 0; 0 does nothing); the states and derivatives stale */
FLEXBEAM_HIDDEN int cs_step(Instance *in, double start, double size);
FLEXBEAM_HIDDEN int me_set_time(Instance *in, double time);
FLEXBEAM_HIDDEN int me_set_states(Instance *in, const double x[], size_t nx);
FLEXBEAM_HIDDEN int me_get_derivatives(Instance *in, double dx[], size_t nx);
/* the states (in initialization mode: the start, with the parameters set so far) */
FLEXBEAM_HIDDEN int me_get_states(Instance *in, double x[], size_t nx, int initializing);
FLEXBEAM_HIDDEN int me_get_nominals(Instance *in, double x[], size_t nx);
/* there are no event indicators: only ni == 0 is fine */
FLEXBEAM_HIDDEN int me_event_indicators(Instance *in, size_t ni);

#endif
