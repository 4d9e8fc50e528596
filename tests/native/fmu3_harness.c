/* A minimal non-Python FMI 3.0 co-simulation host: dlopens an unpacked FMU's binary,
 * runs it with a fixed step and prints the chosen Float64 values at the end.
 *
 *   fmu3_harness UNZIPDIR MODEL_IDENTIFIER INSTANTIATION_TOKEN STEPS STEP_SIZE VR [VR ...]
 *
 * On the way it checks what a host relies on:
 * - a call in the wrong state (fmi3DoStep before initialization) is refused with
 *   fmi3Error and a logged message, and the instance goes on;
 * - an FMU state taken after STEPS steps, serialized and deserialized, brings the run
 *   back: STEPS more steps from it give the same bits as the STEPS steps after it did
 *   ("roundtrip identical" or "roundtrip differs").
 * Prints "status <name> <code>" for every non-OK call, the FMU's log messages, and
 * "value <vr> <value>" lines (after 2 STEPS steps). Exits 0 on success, 2 on an FMI
 * error, 4 if a check fails. It ends with a normal exit(), so that every exit-time
 * handler of the process runs too. It needs no environment: the FMU's runtime starts
 * the Python recorded in the FMU.
 * Build: gcc -O1 -o fmu3_harness fmu3_harness.c -ldl
 */
#include <dlfcn.h>
#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

typedef void *fmi3Instance;
typedef int fmi3Status;
typedef void (*fmi3LogMessageCallback)(void *, fmi3Status, const char *, const char *);

typedef fmi3Instance (*InstantiateCoSimulation)(const char *, const char *, const char *, bool,
                                                bool, bool, bool, const uint32_t *, size_t,
                                                void *, fmi3LogMessageCallback, void *);
typedef fmi3Status (*EnterInitializationMode)(fmi3Instance, bool, double, double, bool, double);
typedef fmi3Status (*Plain)(fmi3Instance);
typedef fmi3Status (*DoStep)(fmi3Instance, double, double, bool, bool *, bool *, bool *,
                             double *);
typedef fmi3Status (*GetFloat64)(fmi3Instance, const uint32_t *, size_t, double *, size_t);
typedef fmi3Status (*GetState)(fmi3Instance, void **);
typedef fmi3Status (*SetState)(fmi3Instance, void *);
typedef fmi3Status (*StateSize)(fmi3Instance, void *, size_t *);
typedef fmi3Status (*Serialize)(fmi3Instance, void *, uint8_t *, size_t);
typedef fmi3Status (*Deserialize)(fmi3Instance, const uint8_t *, size_t, void **);
typedef void (*FreeInstance)(fmi3Instance);

static int errors_logged;

static void logger(void *env, fmi3Status status, const char *category, const char *message) {
    (void)env;
    printf("log %d %s: %s\n", status, category ? category : "", message);
    if (status >= 3)
        errors_logged++;
}

static void *sym(void *lib, const char *name) {
    void *f = dlsym(lib, name);
    if (!f) {
        printf("missing symbol %s\n", name);
        fflush(stdout);
        _exit(3);
    }
    return f;
}

#define CHECK(call, name)                                  \
    do {                                                   \
        fmi3Status s_ = (call);                            \
        if (s_ != 0) {                                     \
            printf("status %s %d\n", name, s_);            \
            if (s_ > 1) { fflush(stdout); _exit(2); }      \
        }                                                  \
    } while (0)

static void fail(const char *what) {
    printf("check failed: %s\n", what);
    fflush(stdout);
    _exit(4);
}

/* steps k0 .. k0+steps-1 of size h on the grid t_k = k h */
static void run(void *lib, fmi3Instance c, long k0, long steps, double h) {
    DoStep step = (DoStep)sym(lib, "fmi3DoStep");
    for (long k = k0; k < k0 + steps; k++) {
        double t = k * h, last = -1;
        bool event = true, terminate = true, early = true;
        CHECK(step(c, t, (k + 1) * h - t, true, &event, &terminate, &early, &last), "fmi3DoStep");
        if (event || terminate || early || last != (k + 1) * h - t + t)
            fail("fmi3DoStep's results (no event, no termination, no early return, "
                 "lastSuccessfulTime at the step's end)");
    }
}

int main(int argc, char **argv) {
    if (argc < 7) {
        fprintf(stderr, "usage: %s UNZIPDIR MODEL_IDENTIFIER TOKEN STEPS STEP_SIZE VR...\n",
                argv[0]);
        return 1;
    }
    const char *dir = argv[1], *id = argv[2], *token = argv[3];
    long steps = atol(argv[4]);
    double h = atof(argv[5]);
    size_t n = (size_t)(argc - 6);
    uint32_t *vr = calloc(n, sizeof *vr);
    double *first = calloc(n, sizeof *first), *again = calloc(n, sizeof *again);
    for (size_t i = 0; i < n; i++) vr[i] = (uint32_t)atol(argv[6 + i]);

    char path[4096], resources[4200];
    snprintf(path, sizeof path, "%s/binaries/x86_64-linux/%s.so", dir, id);
    snprintf(resources, sizeof resources, "%s/resources/", dir);
    void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        printf("dlopen failed: %s\n", dlerror());
        fflush(stdout);
        _exit(3);
    }
    fmi3Instance c = ((InstantiateCoSimulation)sym(lib, "fmi3InstantiateCoSimulation"))(
        "native", token, resources, false, true, false, false, NULL, 0, NULL, logger, NULL);
    if (!c) {
        printf("fmi3InstantiateCoSimulation failed\n");
        fflush(stdout);
        _exit(2);
    }
    /* a call in the wrong state: refused, with a message, and nothing changes */
    bool event, terminate, early;
    double last;
    int before = errors_logged;
    if (((DoStep)sym(lib, "fmi3DoStep"))(c, 0.0, h, true, &event, &terminate, &early, &last) != 3 ||
        errors_logged != before + 1)
        fail("fmi3DoStep before initialization is fmi3Error with a message");
    CHECK(((EnterInitializationMode)sym(lib, "fmi3EnterInitializationMode"))(c, false, 0.0, 0.0,
                                                                            false, 0.0),
          "fmi3EnterInitializationMode");
    CHECK(((Plain)sym(lib, "fmi3ExitInitializationMode"))(c), "fmi3ExitInitializationMode");
    run(lib, c, 0, steps, h);

    /* an FMU state, through its serialized bytes */
    void *state = NULL, *restored = NULL;
    size_t size = 0;
    CHECK(((GetState)sym(lib, "fmi3GetFMUState"))(c, &state), "fmi3GetFMUState");
    CHECK(((StateSize)sym(lib, "fmi3SerializedFMUStateSize"))(c, state, &size),
          "fmi3SerializedFMUStateSize");
    uint8_t *bytes = malloc(size);
    CHECK(((Serialize)sym(lib, "fmi3SerializeFMUState"))(c, state, bytes, size),
          "fmi3SerializeFMUState");
    run(lib, c, steps, steps, h);
    GetFloat64 get = (GetFloat64)sym(lib, "fmi3GetFloat64");
    CHECK(get(c, vr, n, first, n), "fmi3GetFloat64");
    CHECK(((Deserialize)sym(lib, "fmi3DeserializeFMUState"))(c, bytes, size, &restored),
          "fmi3DeserializeFMUState");
    CHECK(((SetState)sym(lib, "fmi3SetFMUState"))(c, restored), "fmi3SetFMUState");
    run(lib, c, steps, steps, h);
    CHECK(get(c, vr, n, again, n), "fmi3GetFloat64");
    printf("roundtrip %s\n", memcmp(first, again, n * sizeof *first) ? "differs" : "identical");
    for (size_t i = 0; i < n; i++) printf("value %u %.17g\n", vr[i], again[i]);
    free(bytes);

    CHECK(((Plain)sym(lib, "fmi3Terminate"))(c), "fmi3Terminate");
    ((FreeInstance)sym(lib, "fmi3FreeInstance"))(c);
    printf("done\n");
    fflush(stdout);
    exit(0);
}
