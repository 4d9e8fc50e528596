/* A C host that times the Model Exchange calls of an FMU's integrator loop: what
 * fmi2SetContinuousStates + fmi2GetDerivatives cost in a master that adds nothing of
 * its own.
 *
 *   derivative_timer UNZIPDIR MODEL_IDENTIFIER GUID N_STATES CALLS REPEATS
 *
 * dlopens the unpacked FMU's linux64 binary, instantiates it for Model Exchange,
 * initializes it, enters continuous-time mode and reads its states x0. Each call is
 * fmi2SetTime, fmi2SetContinuousStates of x0 (its first entry moved by a relative
 * 1e-12 every other call, so that no result can be reused) and fmi2GetDerivatives, as
 * an integrator's stage does. Prints one line per repeat and the best:
 *
 *   run K cpu_us_per_call C
 *   best cpu_us_per_call C
 *
 * CPU time is the calling thread's (CLOCK_THREAD_CPUTIME_ID). Exits 2 on a status other
 * than fmi2OK, naming the call. benchmarks/fmu/native_fmus.py builds it:
 *   cc -O2 -I<fmpy>/c-code -o derivative_timer derivative_timer.c -ldl   (host.h beside it)
 */
#include "host.h"

int main(int argc, char **argv) {
    if (argc < 7) {
        fprintf(stderr, "usage: %s UNZIPDIR MODEL_IDENTIFIER GUID N_STATES CALLS REPEATS\n",
                argv[0]);
        return 1;
    }
    const char *dir = argv[1], *id = argv[2], *guid = argv[3];
    size_t nx = (size_t)atol(argv[4]);
    long calls = atol(argv[5]), repeats = atol(argv[6]);
    double *x = calloc(nx, sizeof *x), *dx = calloc(nx, sizeof *dx);

    char uri[4200];
    void *lib = open_fmu(dir, id, uri, sizeof uri);
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2Component c = ((fmi2InstantiateTYPE *)sym(lib, "fmi2Instantiate"))(
        "derivative_timer", fmi2ModelExchange, guid, uri, &cb, fmi2False, fmi2False);
    if (!c) {
        fprintf(stderr, "fmi2Instantiate failed\n");
        return 2;
    }
    check(((fmi2SetupExperimentTYPE *)sym(lib, "fmi2SetupExperiment"))(c, fmi2False, 0.0, 0.0,
                                                                  fmi2False, 0.0),
          "fmi2SetupExperiment");
    check(((fmi2EnterInitializationModeTYPE *)sym(lib, "fmi2EnterInitializationMode"))(c),
          "fmi2EnterInitializationMode");
    check(((fmi2ExitInitializationModeTYPE *)sym(lib, "fmi2ExitInitializationMode"))(c),
          "fmi2ExitInitializationMode");
    fmi2EventInfo info = {0};
    do {
        check(((fmi2NewDiscreteStatesTYPE *)sym(lib, "fmi2NewDiscreteStates"))(c, &info),
              "fmi2NewDiscreteStates");
    } while (info.newDiscreteStatesNeeded);
    check(((fmi2EnterContinuousTimeModeTYPE *)sym(lib, "fmi2EnterContinuousTimeMode"))(c),
          "fmi2EnterContinuousTimeMode");
    check(((fmi2GetContinuousStatesTYPE *)sym(lib, "fmi2GetContinuousStates"))(c, x, nx),
          "fmi2GetContinuousStates");
    fmi2SetTimeTYPE *set_time = (fmi2SetTimeTYPE *)sym(lib, "fmi2SetTime");
    fmi2SetContinuousStatesTYPE *set_states =
        (fmi2SetContinuousStatesTYPE *)sym(lib, "fmi2SetContinuousStates");
    fmi2GetDerivativesTYPE *derivatives = (fmi2GetDerivativesTYPE *)sym(lib, "fmi2GetDerivatives");
    const double x0 = x[0], nudge = 1e-12 * (x0 != 0.0 ? x0 : 1.0);
    double best = 1e300;
    for (long r = 0; r < repeats; r++) {
        double t0 = seconds(CLOCK_THREAD_CPUTIME_ID);
        for (long k = 0; k < calls; k++) {
            x[0] = (k & 1) ? x0 + nudge : x0;
            check(set_time(c, 1e-6 * (double)(k & 1)), "fmi2SetTime");
            check(set_states(c, x, nx), "fmi2SetContinuousStates");
            check(derivatives(c, dx, nx), "fmi2GetDerivatives");
        }
        double us = (seconds(CLOCK_THREAD_CPUTIME_ID) - t0) / calls * 1e6;
        printf("run %ld cpu_us_per_call %.4f\n", r, us);
        best = us < best ? us : best;
    }
    printf("best cpu_us_per_call %.4f\n", best);
    check(((fmi2TerminateTYPE *)sym(lib, "fmi2Terminate"))(c), "fmi2Terminate");
    ((fmi2FreeInstanceTYPE *)sym(lib, "fmi2FreeInstance"))(c);
    return 0;
}
