/* A minimal non-Python FMI 2.0 co-simulation host: dlopens an unpacked FMU's binary,
 * runs it with a fixed step and prints the chosen Real outputs at the end.
 *
 *   fmu_harness UNZIPDIR MODEL_IDENTIFIER GUID STEPS STEP_SIZE VR [VR ...]
 *
 * Prints "status <name> <code>" for every non-OK call, the FMU's log messages, and
 * "value <vr> <value>" lines at the end. Exits 0 on success, 2 on an FMI error.
 * It ends with a normal exit(), so that every exit-time handler of the process runs
 * too (build with -DQUICK_EXIT to end with _exit() instead). It needs no environment:
 * the FMU's runtime starts the Python recorded in the FMU.
 * Build: gcc -O1 -I<fmpy>/c-code -o fmu_harness fmu_harness.c -ldl
 */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "fmi2FunctionTypes.h" /* FMPy's copy of the FMI 2.0 headers: compile with -I */
#include "harness.h"

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    va_list args;
    (void)env;
    va_start(args, message);
    printf("log %s %d %s: ", name, status, category ? category : "");
    vprintf(message, args);
    printf("\n");
    va_end(args);
}


int main(int argc, char **argv) {
    if (argc < 7) {
        fprintf(stderr, "usage: %s UNZIPDIR MODEL_IDENTIFIER GUID STEPS STEP_SIZE VR...\n", argv[0]);
        return 1;
    }
    const char *dir = argv[1], *id = argv[2], *guid = argv[3];
    long steps = atol(argv[4]);
    double h = atof(argv[5]);
    size_t n = (size_t)(argc - 6);
    fmi2ValueReference *vr = calloc(n, sizeof *vr);
    double *value = calloc(n, sizeof *value);
    for (size_t i = 0; i < n; i++) vr[i] = (unsigned int)atol(argv[6 + i]);

    char path[4096], uri[4200];
    snprintf(path, sizeof path, "%s/binaries/linux64/%s.so", dir, id);
    snprintf(uri, sizeof uri, "file://%s/resources", dir);
    void *lib = open_library(path);
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2Component c = ((fmi2InstantiateTYPE *)sym(lib, "fmi2Instantiate"))("native", fmi2CoSimulation, guid,
                                                                   uri, &cb, 0, 1);
    if (!c) {
        printf("fmi2Instantiate failed\n");
        fflush(stdout);
        _exit(2);
    }
    CHECK(((fmi2SetupExperimentTYPE *)sym(lib, "fmi2SetupExperiment"))(c, 0, 0.0, 0.0, 0, 0.0), "fmi2SetupExperiment");
    CHECK(((fmi2EnterInitializationModeTYPE *)sym(lib, "fmi2EnterInitializationMode"))(c), "fmi2EnterInitializationMode");
    CHECK(((fmi2ExitInitializationModeTYPE *)sym(lib, "fmi2ExitInitializationMode"))(c), "fmi2ExitInitializationMode");
    fmi2DoStepTYPE *step = (fmi2DoStepTYPE *)sym(lib, "fmi2DoStep");
    for (long k = 0; k < steps; k++) {
        double t = k * h;
        CHECK(step(c, t, (k + 1) * h - t, 1), "fmi2DoStep");
    }
    CHECK(((fmi2GetRealTYPE *)sym(lib, "fmi2GetReal"))(c, vr, n, value), "fmi2GetReal");
    for (size_t i = 0; i < n; i++) printf("value %u %.17g\n", vr[i], value[i]);
    CHECK(((fmi2TerminateTYPE *)sym(lib, "fmi2Terminate"))(c), "fmi2Terminate");
    ((fmi2FreeInstanceTYPE *)sym(lib, "fmi2FreeInstance"))(c);
    printf("done\n");
    fflush(stdout);
#ifdef QUICK_EXIT
    _exit(0);
#else
    exit(0);
#endif
}
