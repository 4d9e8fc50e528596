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
 * on a status other than fmi2OK, naming the call. benchmarks/native_fmus.py builds it:
 *   cc -O2 -o step_timer step_timer.c -ldl
 */
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

typedef void *fmi2Component;
typedef int fmi2Status;
typedef void (*fmi2Logger)(void *, const char *, fmi2Status, const char *, const char *, ...);
typedef struct {
    fmi2Logger logger;
    void *(*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void *);
    void (*stepFinished)(void *, fmi2Status);
    void *componentEnvironment;
} fmi2CallbackFunctions;

typedef fmi2Component (*Instantiate)(const char *, int, const char *, const char *,
                                     const fmi2CallbackFunctions *, int, int);
typedef fmi2Status (*Setup)(fmi2Component, int, double, double, int, double);
typedef fmi2Status (*Plain)(fmi2Component);
typedef fmi2Status (*DoStep)(fmi2Component, double, double, int);
typedef fmi2Status (*GetReal)(fmi2Component, const unsigned int *, size_t, double *);
typedef void (*FreeInstance)(fmi2Component);

static void logger(void *env, const char *name, fmi2Status status, const char *category,
                   const char *message, ...) {
    va_list args;
    (void)env;
    va_start(args, message);
    fprintf(stderr, "log %s %d %s: ", name, status, category ? category : "");
    vfprintf(stderr, message, args);
    fprintf(stderr, "\n");
    va_end(args);
}

static void *sym(void *lib, const char *name) {
    void *f = dlsym(lib, name);
    if (!f) {
        fprintf(stderr, "the FMU's binary has no %s\n", name);
        exit(3);
    }
    return f;
}

static void check(fmi2Status status, const char *name) {
    if (status != 0) {
        fprintf(stderr, "%s returned status %d\n", name, status);
        exit(2);
    }
}

static double seconds(clockid_t clock) {
    struct timespec ts;
    clock_gettime(clock, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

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
    unsigned int *vr = calloc(n, sizeof *vr);
    double *value = calloc(n, sizeof *value);
    for (size_t i = 0; i < n; i++) vr[i] = (unsigned int)atol(argv[7 + i]);

    char path[4096], uri[4200];
    snprintf(path, sizeof path, "%s/binaries/linux64/%s.so", dir, id);
    snprintf(uri, sizeof uri, "file://%s/resources", dir);
    void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        fprintf(stderr, "dlopen failed: %s\n", dlerror());
        return 3;
    }
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2Component c = ((Instantiate)sym(lib, "fmi2Instantiate"))("step_timer", 1 /* CS */, guid,
                                                                   uri, &cb, 0, 0);
    if (!c) {
        fprintf(stderr, "fmi2Instantiate failed\n");
        return 2;
    }
    Setup setup = (Setup)sym(lib, "fmi2SetupExperiment");
    Plain enter = (Plain)sym(lib, "fmi2EnterInitializationMode");
    Plain leave = (Plain)sym(lib, "fmi2ExitInitializationMode");
    Plain reset = (Plain)sym(lib, "fmi2Reset");
    DoStep step = (DoStep)sym(lib, "fmi2DoStep");
    GetReal get = (GetReal)sym(lib, "fmi2GetReal");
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
    check(((Plain)sym(lib, "fmi2Terminate"))(c), "fmi2Terminate");
    ((FreeInstance)sym(lib, "fmi2FreeInstance"))(c);
    return 0;
}
