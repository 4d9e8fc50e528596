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
 * Build: gcc -O1 -I<fmpy>/c-code -o fmu3_harness fmu3_harness.c -ldl
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "fmi3Functions.h" /* FMPy's copy of the FMI 3.0 headers: compile with -I */
#include "harness.h"

static int errors_logged;

static void logger(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category,
                   fmi3String message) {
    (void)env;
    printf("log %d %s: %s\n", status, category ? category : "", message);
    if (status >= 3)
        errors_logged++;
}


static void fail(const char *what) {
    printf("check failed: %s\n", what);
    fflush(stdout);
    _exit(4);
}

/* steps k0 .. k0+steps-1 of size h on the grid t_k = k h */
static void run(void *lib, fmi3Instance c, long k0, long steps, double h) {
    fmi3DoStepTYPE *step = (fmi3DoStepTYPE *)sym(lib, "fmi3DoStep");
    for (long k = k0; k < k0 + steps; k++) {
        double t = k * h, last = -1;
        fmi3Boolean event = fmi3True, terminate = fmi3True, early = fmi3True;
        CHECK(step(c, t, (k + 1) * h - t, fmi3True, &event, &terminate, &early, &last),
              "fmi3DoStep");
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
    fmi3ValueReference *vr = calloc(n, sizeof *vr);
    double *first = calloc(n, sizeof *first), *again = calloc(n, sizeof *again);
    for (size_t i = 0; i < n; i++) vr[i] = (fmi3ValueReference)atol(argv[6 + i]);

    char path[4096], resources[4200];
    snprintf(path, sizeof path, "%s/binaries/x86_64-linux/%s.so", dir, id);
    snprintf(resources, sizeof resources, "%s/resources/", dir);
    void *lib = open_library(path);
    fmi3Instance c = ((fmi3InstantiateCoSimulationTYPE *)sym(lib, "fmi3InstantiateCoSimulation"))(
        "native", token, resources, fmi3False, fmi3True, fmi3False, fmi3False, NULL, 0, NULL,
        logger, NULL);
    if (!c) {
        printf("fmi3InstantiateCoSimulation failed\n");
        fflush(stdout);
        _exit(2);
    }
    /* a call in the wrong state: refused, with a message, and nothing changes */
    fmi3Boolean event, terminate, early;
    double last;
    int before = errors_logged;
    if (((fmi3DoStepTYPE *)sym(lib, "fmi3DoStep"))(c, 0.0, h, fmi3True, &event, &terminate,
                                                    &early, &last) != fmi3Error ||
        errors_logged != before + 1)
        fail("fmi3DoStep before initialization is fmi3Error with a message");
    CHECK(((fmi3EnterInitializationModeTYPE *)sym(lib, "fmi3EnterInitializationMode"))(
              c, fmi3False, 0.0, 0.0, fmi3False, 0.0),
          "fmi3EnterInitializationMode");
    CHECK(((fmi3ExitInitializationModeTYPE *)sym(lib, "fmi3ExitInitializationMode"))(c),
          "fmi3ExitInitializationMode");
    run(lib, c, 0, steps, h);

    /* an FMU state, through its serialized bytes */
    fmi3FMUState state = NULL, restored = NULL;
    size_t size = 0;
    CHECK(((fmi3GetFMUStateTYPE *)sym(lib, "fmi3GetFMUState"))(c, &state), "fmi3GetFMUState");
    CHECK(((fmi3SerializedFMUStateSizeTYPE *)sym(lib, "fmi3SerializedFMUStateSize"))(c, state,
                                                                                    &size),
          "fmi3SerializedFMUStateSize");
    fmi3Byte *bytes = malloc(size);
    CHECK(((fmi3SerializeFMUStateTYPE *)sym(lib, "fmi3SerializeFMUState"))(c, state, bytes, size),
          "fmi3SerializeFMUState");
    run(lib, c, steps, steps, h);
    fmi3GetFloat64TYPE *get = (fmi3GetFloat64TYPE *)sym(lib, "fmi3GetFloat64");
    CHECK(get(c, vr, n, first, n), "fmi3GetFloat64");
    CHECK(((fmi3DeserializeFMUStateTYPE *)sym(lib, "fmi3DeserializeFMUState"))(c, bytes, size,
                                                                              &restored),
          "fmi3DeserializeFMUState");
    CHECK(((fmi3SetFMUStateTYPE *)sym(lib, "fmi3SetFMUState"))(c, restored), "fmi3SetFMUState");
    run(lib, c, steps, steps, h);
    CHECK(get(c, vr, n, again, n), "fmi3GetFloat64");
    printf("roundtrip %s\n", memcmp(first, again, n * sizeof *first) ? "differs" : "identical");
    for (size_t i = 0; i < n; i++) printf("value %u %.17g\n", vr[i], again[i]);
    free(bytes);

    CHECK(((fmi3TerminateTYPE *)sym(lib, "fmi3Terminate"))(c), "fmi3Terminate");
    ((fmi3FreeInstanceTYPE *)sym(lib, "fmi3FreeInstance"))(c);
    printf("done\n");
    fflush(stdout);
    exit(0);
}
