/* What the benchmarks' C hosts (step_timer.c, derivative_timer.c) share: the FMU's
 * binary opened by its unpacked folder, its functions by name, a logger, a status
 * check and the clocks. Each program includes it once. */
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "fmi2FunctionTypes.h" /* FMPy's copy of the FMI 2.0 headers: compile with -I */

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    va_list args;
    (void)env;
    va_start(args, message);
    fprintf(stderr, "log %s %d %s: ", name, status, category ? category : "");
    vfprintf(stderr, message, args);
    fprintf(stderr, "\n");
    va_end(args);
}

/* binaries/linux64/<id>.so of the FMU unpacked in dir (exits 3 if it cannot be
 * opened), and the resource location to instantiate it with into uri */
static void *open_fmu(const char *dir, const char *id, char *uri, size_t room) {
    char path[4096];
    snprintf(path, sizeof path, "%s/binaries/linux64/%s.so", dir, id);
    snprintf(uri, room, "file://%s/resources", dir);
    void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        fprintf(stderr, "dlopen failed: %s\n", dlerror());
        exit(3);
    }
    return lib;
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
    if (status != fmi2OK) {
        fprintf(stderr, "%s returned status %d\n", name, status);
        exit(2);
    }
}

static double seconds(clockid_t clock) {
    struct timespec ts;
    clock_gettime(clock, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
}
