/* The runtime's core, shared by the FMI 2.0 and FMI 3.0 functions (fmi2.c, fmi3.c): the
 * handles a master holds (handles.c), the log (log.c), an instance of the FMU
 * (instance.c), the calls into the Python slave (slave.c: fmu_src/flexbeam_fmu/slave.py),
 * FMU states (states.c), variables (variables.c), and the life cycle, co-simulation and
 * Model Exchange (modes.c).
 *
 * Each FMI function is its state check (BEGIN: the mask of the states it is allowed in),
 * one call of the core, and its state transition. The core checks every argument, for
 * both versions at once: a handle that is not a live instance of the calling version, a
 * NULL array whose count is not zero, a count that does not match, a value reference that
 * does not exist or is of another kind. A refused call changes nothing.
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

/* what a value reference is (the slave's layout letters; TIME_VARIABLE: FMI 3.0's
 * independent variable, the value reference after the slave's). A tunable parameter (a
 * body's mass or inertia) is a Real parameter that may also be set while the FMU runs:
 * between communication steps, or in Model Exchange's event mode (Version.tunables_open);
 * an event indicator is a local Real of Model Exchange the FMU computes. */
enum { OUTPUT = 'o', INPUT = 'i', REAL_PARAMETER = 'r', INTEGER_PARAMETER = 'n',
       STRING_PARAMETER = 's', STATE = 'x', DERIVATIVE = 'd', TIME_VARIABLE = 't',
       TUNABLE_PARAMETER = 'u', EVENT_INDICATOR = 'g' };
/* the slave's float64 buffers; a value reference of kind STATE and DERIVATIVE indexes
 * STATES and DERIVATIVES (tunable parameters are in REALS, event indicators in
 * INDICATORS). TIME is the simulation's time (co-simulation: the end of the last step
 * done; Model Exchange: the master's). */
enum { OUTPUTS, INPUTS, REALS, STATES, DERIVATIVES, NOMINALS, TIME, INDICATORS, N_BUFFERS };
/* what a buffer of the slave may lag behind (Instance.stale; slave.refresh brings it up) */
enum { STALE_OUTPUTS = 1, STALE_DERIVATIVES = 2, STALE_STATES = 4, STALE_INDICATORS = 8 };
#define STALE_ALL (STALE_OUTPUTS | STALE_DERIVATIVES | STALE_STATES | STALE_INDICATORS)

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
typedef struct FmuState FmuState;

/* What differs between the FMI versions, for the core: the state machine's names, the
 * type names and function names its messages use, how its logger is called. */
typedef struct {
    int number;                      /* 2 or 3: also the kind of its instances' handles */
    const char *const *state_names;  /* by state */
    int n_states;
    unsigned parameters_open;        /* the states (BIT mask) that parameters may be set in */
    unsigned tunables_open;          /* ... and tunable parameters besides those */
    void (*emit)(Instance *in, int status, const char *category, const char *message);
    const char *real, *integer;      /* its names of the Real and Integer types */
    const char *get_state, *deserialize_state, *set_states; /* its functions' names */
    int time_variable;               /* time is a variable (FMI 3.0) */
} Version;

struct Instance {
    const Version *v;
    char *name, *resources;
    char label[LABEL_NAME_LEN * 4 + 320]; /* "scene 'instance'" for messages, bounded */
    void *environment;     /* the master's pointer its logger gets back */
    void (*logger)(void);  /* the master's logger, of the FMI version's type */
    int logging_on;
    uint32_t categories;   /* enabled log categories, bit k: category_names[k] */
    int n_categories;
    char *category_names[MAX_CATEGORIES];
    int state;             /* the FMI version's state machine */
    int exchange;          /* a Model Exchange instance (else co-simulation) */
    int stale;             /* STALE_* bits */
    int states_changed;    /* Model Exchange: a tunable parameter set in event mode moved
                              the continuous states (the next discrete update says so) */
    int logging;           /* > 0 while the master's logger runs (it may call back) */
    const char *call;      /* the FMI function running (for messages) */
    Slave slave;
    FmuState *states;      /* the live FMU states of this instance */
    PyObject *strings;     /* the values of the last string get */
};

/* -- handles (handles.c): what a master holds. A handle is a number, never an address;
 *    one is never given out twice, so a stale one (a freed instance or state) is refused
 *    without anything being read. -- */
enum { HANDLE_STATE = 1 }; /* an instance's handle is of the kind of its version: 2, 3 */
FLEXBEAM_HIDDEN void *handle_new(void *object, int kind);
/* The object behind a live handle and its kind into *kind; NULL if it is not live. */
FLEXBEAM_HIDDEN void *handle_object(const void *handle, int *kind);
FLEXBEAM_HIDDEN void *handle_release(const void *handle, int kind); /* its object, or NULL */

/* -- the log (log.c; no GIL needed). Errors and fatal errors always reach the logger;
 *    other messages when logging is on and their category is enabled. -- */
FLEXBEAM_HIDDEN void logf_status(Instance *in, int status, const char *format, ...)
    __attribute__((format(printf, 3, 4)));
#define refuse(in, ...) (logf_status((in), ERROR, __VA_ARGS__), (int)ERROR)
/* a message of the slave's, (status, category, text), to the logger */
FLEXBEAM_HIDDEN void deliver(Instance *in, int status, const char *category, const char *text);
FLEXBEAM_HIDDEN const char *status_category(int status);
FLEXBEAM_HIDDEN int set_categories(Instance *in, int logging_on, size_t n,
                                   const char *const categories[]);
FLEXBEAM_HIDDEN void bounded_copy(char *out, size_t size, const char *text);
/* `text` as UTF-8 into `out` (bounded), each byte that is not UTF-8 as \xNN */
FLEXBEAM_HIDDEN void readable_copy(char *out, size_t size, const char *text);
/* the instance's label, "model 'name'" (model NULL: "'name'") */
FLEXBEAM_HIDDEN void set_label(Instance *in, const char *model);

/* -- instances (instance.c) -- */
#define BIT(s) (1u << (s))
#define CS_ONLY (1u << 29) /* the function belongs to co-simulation */
#define ME_ONLY (1u << 30) /* the function belongs to Model Exchange */
/* The instance behind handle `c` if `call` of version `v` is allowed in its state (the
 * BIT mask `allowed`, with a bit for the functions of only one interface); else NULL and
 * *status says why (logged). A handle that is not a live instance of version `v` is
 * refused without being read. */
FLEXBEAM_HIDDEN Instance *instance_begin(const Version *v, void *c, const char *call,
                                         unsigned allowed, int *status);
/* The start of every FMI function F of version `v` (of handle `c`, returning `status_type`):
 * `in`, the instance, if F is allowed in its state (MASK_F), else it returns the
 * refusal's status. */
#define BEGIN_CALL(v, F, status_type) \
    int refused_; \
    Instance *in = instance_begin((v), c, #F, MASK_##F, &refused_); \
    if (in == NULL) \
        return (status_type)refused_;
/* Terminate at the host's exit (its interpreter finalized): nothing is left to finish,
 * the instance only takes the state `terminated`. 1 if that was the case. */
FLEXBEAM_HIDDEN int terminated_at_exit(const Version *v, void *c, int terminated);
/* A new instance to instantiate (NULL: out of memory) */
FLEXBEAM_HIDDEN Instance *instance_new(const Version *v, const char *call, const char *name,
                                       int exchange, void *logger, void *environment,
                                       int logging_on);
/* The handle of instance `in`, started, in state 0 (instantiated); or NULL, the reason
 * logged and `in` freed. `location`: its resources folder, a file URI (FMI 2.0) or a path
 * (FMI 3.0, `is_uri` 0); `token`: the GUID or instantiation token the master has;
 * `refusal`: what the master asked for that the FMU does not do (NULL: nothing). */
FLEXBEAM_HIDDEN void *instantiate(Instance *in, const char *location, int is_uri,
                                  const char *token, const char *refusal);
/* fmiXFreeInstance: release the handle, the slave, the states and the instance */
FLEXBEAM_HIDDEN void free_instance(const Version *v, void *c, const char *call);
/* The FMU offers Model Exchange (flexbeam_runtime.cfg: fmu.interfaces). */
FLEXBEAM_HIDDEN int offers_exchange(const Instance *in);

/* -- calls into the slave (slave.c; each takes and releases the GIL) -- */
/* Start Python and create the slave; -1 with the reason logged. */
FLEXBEAM_HIDDEN int slave_start(Instance *in);
/* Release the slave (only its C memory once the interpreter is gone). */
FLEXBEAM_HIDDEN void slave_stop(Instance *in);
/* The interpreter is gone: the instance is fatal from now on (logged); 1 if so. */
FLEXBEAM_HIDDEN int gone(Instance *in);
/* slave.<method>(in->call, args) -> status: every slave method the runtime calls gets the
 * FMI function's name first (its messages name that call); `format` Py_BuildValue's for
 * the other arguments ("" none) */
#define slave_call(in, method, format, ...) \
    slave_call_v((in), (method), "(s" format ")", (in)->call, ##__VA_ARGS__)
FLEXBEAM_HIDDEN int slave_call_v(Instance *in, const char *method, const char *format, ...);
/* bring the buffers of `stale` bits up to date (slave.refresh) */
FLEXBEAM_HIDDEN int slave_refresh(Instance *in, int stale);
/* slave.initialized: the instance was initialized (after a state was restored) */
FLEXBEAM_HIDDEN int slave_initialized(Instance *in);
/* The value references vr depends on into `out` (at most `room`; NULL: count only), their
 * number into *n (slave.dependencies) */
FLEXBEAM_HIDDEN int slave_dependencies(Instance *in, uint32_t vr, uint32_t out[], size_t room,
                                       size_t *n);
/* Integer and String parameters, the directional derivatives: arguments checked */
FLEXBEAM_HIDDEN int slave_get_ints(Instance *in, const uint32_t vr[], size_t n, int32_t out[]);
FLEXBEAM_HIDDEN int slave_set_ints(Instance *in, const uint32_t vr[], size_t n,
                                   const int32_t values[]);
FLEXBEAM_HIDDEN int slave_get_strings(Instance *in, const uint32_t vr[], size_t n,
                                      const char *out[]);
FLEXBEAM_HIDDEN int slave_set_strings(Instance *in, const uint32_t vr[], size_t n,
                                      const char *const values[]);
FLEXBEAM_HIDDEN int slave_directional(Instance *in, const uint32_t unknown[], size_t n_unknown,
                                      const uint32_t known[], size_t n_known,
                                      const double seed[], double out[]);
/* An FMU state as the slave's bytes (model.run.state_format): a Python bytes object and its
 * content, which stays as it is while the object is held (read without the GIL). */
typedef struct {
    PyObject *obj;
    const char *data;
    size_t size;
} Bytes;
FLEXBEAM_HIDDEN int slave_save_state(Instance *in, Bytes *saved);
FLEXBEAM_HIDDEN int slave_restore_state(Instance *in, const Bytes *saved);
FLEXBEAM_HIDDEN int slave_check_state(Instance *in, const void *data, size_t size, Bytes *made);
FLEXBEAM_HIDDEN void slave_drop(PyObject *obj); /* a reference released (GIL taken) */

/* -- FMU states (states.c): fmiXGetFMUstate and the rest, arguments checked -- */
FLEXBEAM_HIDDEN int state_get(Instance *in, void **handle); /* new, or overwrite *handle's */
/* the state restored, every buffer marked stale; *initialized: the state is of an
 * initialized instance */
FLEXBEAM_HIDDEN int state_set(Instance *in, void *handle, int *initialized);
FLEXBEAM_HIDDEN int state_free(Instance *in, void **handle);
FLEXBEAM_HIDDEN int state_size(Instance *in, void *handle, size_t *size);
FLEXBEAM_HIDDEN int state_serialize(Instance *in, void *handle, void *out, size_t size);
FLEXBEAM_HIDDEN int state_deserialize(Instance *in, const void *data, size_t size,
                                      void **handle);
/* every state of the instance freed and its handle released (at fmiXFreeInstance) */
FLEXBEAM_HIDDEN void states_release(Instance *in);

/* -- variables (variables.c): nValues is the FMI 3.0 count of values (FMI 2.0: nvr) -- */
FLEXBEAM_HIDDEN int buffer_of(char kind); /* the buffer of a Real's kind (-1: not a Real) */
FLEXBEAM_HIDDEN int get_reals(Instance *in, const uint32_t vr[], size_t nvr, double values[],
                              size_t n_values);
FLEXBEAM_HIDDEN int set_reals(Instance *in, const uint32_t vr[], size_t nvr,
                              const double values[], size_t n_values);
FLEXBEAM_HIDDEN int get_ints(Instance *in, const uint32_t vr[], size_t nvr, int32_t values[],
                             size_t n_values);
FLEXBEAM_HIDDEN int set_ints(Instance *in, const uint32_t vr[], size_t nvr,
                             const int32_t values[], size_t n_values);
FLEXBEAM_HIDDEN int get_strings(Instance *in, const uint32_t vr[], size_t nvr,
                                const char *values[], size_t n_values);
FLEXBEAM_HIDDEN int set_strings(Instance *in, const uint32_t vr[], size_t nvr,
                                const char *const values[], size_t n_values);
/* A type the FMU has no variables of: only an empty call succeeds. */
FLEXBEAM_HIDDEN int no_variables(Instance *in, const char *type, const uint32_t vr[],
                                 size_t nvr, const void *values, size_t n_values);
/* Binary (fmi3GetBinary, fmi3SetBinary): no variables of it either */
FLEXBEAM_HIDDEN int no_binaries(Instance *in, const uint32_t vr[], size_t nvr, const void *sizes,
                                const void *values, size_t n_values);
/* sensitivity = J seed, J the Jacobian of the unknowns (derivatives, outputs) with respect
 * to the knowns (states, inputs) */
FLEXBEAM_HIDDEN int directional(Instance *in, const uint32_t unknowns[], size_t n_unknowns,
                                const uint32_t knowns[], size_t n_knowns, const double seed[],
                                size_t n_seed, double sensitivity[], size_t n_sensitivity);
/* the ModelStructure dependencies of vr: their number, or their value references */
FLEXBEAM_HIDDEN int count_dependencies(Instance *in, uint32_t vr, size_t *n);
FLEXBEAM_HIDDEN int get_dependencies(Instance *in, uint32_t vr, size_t element_of_dependent[],
                                     uint32_t independents[], size_t element_of_independents[],
                                     int kinds[], int dependent_kind, size_t n);

/* -- the life cycle, co-simulation and Model Exchange (modes.c) -- */
/* the start time (finite, within START_TIME_LIMIT) and the master's tolerance */
FLEXBEAM_HIDDEN int setup_experiment(Instance *in, int tolerance_defined, double tolerance,
                                     double start);
FLEXBEAM_HIDDEN int exit_initialization(Instance *in);
FLEXBEAM_HIDDEN int reset(Instance *in);
/* One communication step (size >= 0; 0 does nothing); the states and derivatives stale */
FLEXBEAM_HIDDEN int cs_step(Instance *in, double start, double size);
/* the time of a co-simulation: the end of the last step done (no Python) */
FLEXBEAM_HIDDEN double cs_time(const Instance *in);
FLEXBEAM_HIDDEN int me_set_time(Instance *in, double time);
FLEXBEAM_HIDDEN int me_set_states(Instance *in, const double x[], size_t nx);
FLEXBEAM_HIDDEN int me_get_derivatives(Instance *in, double dx[], size_t nx);
/* the states (in initialization mode: the start, with the parameters set so far) */
FLEXBEAM_HIDDEN int me_get_states(Instance *in, double x[], size_t nx, int initializing);
FLEXBEAM_HIDDEN int me_get_nominals(Instance *in, double x[], size_t nx);
/* the event indicators (in initialization mode: at the start, with the parameters set so
 * far); ni must be their number */
FLEXBEAM_HIDDEN int me_event_indicators(Instance *in, double values[], size_t ni,
                                        int initializing);
/* fmiXNewDiscreteStates / fmi3UpdateDiscreteStates: the parts' discrete records updated at
 * the event (slave.update_discrete); *states_changed: a tunable parameter set in this
 * event mode moved the continuous states */
FLEXBEAM_HIDDEN int me_update_discrete(Instance *in, int *states_changed);
/* fmiXCompletedIntegratorStep (its two results checked for NULL, written by the caller) */
FLEXBEAM_HIDDEN int me_completed_step(Instance *in, const void *enter_event_mode,
                                      const void *terminate);
/* OK if `given` (the result pointers of the call, `names`, are all there), else refused */
FLEXBEAM_HIDDEN int check_results(Instance *in, const char *names, int given);

#endif
