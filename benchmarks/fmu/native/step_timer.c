/* A C co-simulation host that times doSteps: what a step of an FMU costs in a master
 * that adds nothing of its own (no interpreter, no recorder).
 *
 *   step_timer UNZIPDIR MODEL_IDENTIFIER GUID STEPS STEP_SIZE REPEATS VR [VR ...]
 *
 * dlopens the unpacked FMU's linux64 binary, instantiates it once and runs REPEATS
 * runs of STEPS steps of STEP_SIZE from t = 0 (fmi2Reset, fmi2SetupExperiment and
 * initialization between runs, not timed). Each step is fmi2DoStep then fmi2GetReal of
 * the given value references, as a master that reads the outputs every step. Prints
 * one line per run and the best run:
 *
 *   run K cpu_us_per_step C wall_us_per_step W
 *   best cpu_us_per_step C wall_us_per_step W
 *
 * CPU time is the calling thread's (CLOCK_THREAD_CPUTIME_ID: on a loaded machine it
 * leaves out the time spent waiting for a core), wall time CLOCK_MONOTONIC. Exits 2
 * on a status other than fmi2OK, naming the call. benchmarks/fmu/native_fmus.py builds it:
 *   cc -O2 -I<fmpy>/c-code -o step_timer step_timer.c -ldl   (host.h beside it)
 */
#include "host.h"

int main(int argc, char **argv) {
    if (argc < 8) {
        fprintf(stderr, "usage: %s UNZIPDIR MODEL_IDENTIFIER GUID STEPS STEP_SIZE REPEATS VR...\n",
                argv[0]);
        return 1;
    }
    const char *dir = argv[1], *id = argv[2], *guid = argv[3];
    long steps = atol(argv[4]), repeats = atol(argv[6]);
    double h = atof(argv[5]);
    size_t n = (size_t)(argc - 7);
    fmi2ValueReference *vr = calloc(n, sizeof *vr);
    double *value = calloc(n, sizeof *value);
    for (size_t i = 0; i < n; i++) vr[i] = (unsigned int)atol(argv[7 + i]);

    char uri[4200];
    void *lib = open_fmu(dir, id, uri, sizeof uri);
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2Component c = ((fmi2InstantiateTYPE *)sym(lib, "fmi2Instantiate"))(
        "step_timer", fmi2CoSimulation, guid, uri, &cb, fmi2False, fmi2False);
    if (!c) {
        fprintf(stderr, "fmi2Instantiate failed\n");
        return 2;
    }
    fmi2SetupExperimentTYPE *setup = (fmi2SetupExperimentTYPE *)sym(lib, "fmi2SetupExperiment");
    fmi2EnterInitializationModeTYPE *enter =
        (fmi2EnterInitializationModeTYPE *)sym(lib, "fmi2EnterInitializationMode");
    fmi2ExitInitializationModeTYPE *leave =
        (fmi2ExitInitializationModeTYPE *)sym(lib, "fmi2ExitInitializationMode");
    fmi2ResetTYPE *reset = (fmi2ResetTYPE *)sym(lib, "fmi2Reset");
    fmi2DoStepTYPE *step = (fmi2DoStepTYPE *)sym(lib, "fmi2DoStep");
    fmi2GetRealTYPE *get = (fmi2GetRealTYPE *)sym(lib, "fmi2GetReal");
    double best_cpu = 1e300, best_wall = 1e300;
    for (long r = 0; r < repeats; r++) {
        if (r > 0) check(reset(c), "fmi2Reset");
        check(setup(c, 0, 0.0, 0.0, 0, 0.0), "fmi2SetupExperiment");
        check(enter(c), "fmi2EnterInitializationMode");
        check(leave(c), "fmi2ExitInitializationMode");
        double cpu = seconds(CLOCK_THREAD_CPUTIME_ID), wall = seconds(CLOCK_MONOTONIC);
        for (long k = 0; k < steps; k++) {
            double t = k * h;
            check(step(c, t, (k + 1) * h - t, 1), "fmi2DoStep");
            check(get(c, vr, n, value), "fmi2GetReal");
        }
        cpu = (seconds(CLOCK_THREAD_CPUTIME_ID) - cpu) / steps * 1e6;
        wall = (seconds(CLOCK_MONOTONIC) - wall) / steps * 1e6;
        printf("run %ld cpu_us_per_step %.4f wall_us_per_step %.4f\n", r, cpu, wall);
        best_cpu = cpu < best_cpu ? cpu : best_cpu;
        best_wall = wall < best_wall ? wall : best_wall;
    }
    printf("best cpu_us_per_step %.4f wall_us_per_step %.4f\n", best_cpu, best_wall);
    check(((fmi2TerminateTYPE *)sym(lib, "fmi2Terminate"))(c), "fmi2Terminate");
    ((fmi2FreeInstanceTYPE *)sym(lib, "fmi2FreeInstance"))(c);
    return 0;
}
