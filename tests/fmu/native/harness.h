/* What the native test hosts share (fmu_harness.c, fmu3_harness.c, early_refusals.c): the
 * FMU's library and its symbols, or exit 3; a call's status checked. */
#ifndef FLEXBEAM_HARNESS_H
#define FLEXBEAM_HARNESS_H

#include <dlfcn.h>
#include <stdio.h>
#include <unistd.h>

static inline void *open_library(const char *path) {
    void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        printf("dlopen failed: %s\n", dlerror());
        fflush(stdout);
        _exit(3);
    }
    return lib;
}

static inline void *sym(void *lib, const char *name) {
    void *f = dlsym(lib, name);
    if (!f) {
        printf("missing symbol %s\n", name);
        fflush(stdout);
        _exit(3);
    }
    return f;
}

/* A status that is not OK is printed ("status <name> <code>"); an error ends the host (2). */
#define CHECK(call, name)                                  \
    do {                                                   \
        int s_ = (int)(call);                              \
        if (s_ != 0) {                                     \
            printf("status %s %d\n", name, s_);            \
            if (s_ > 1) { fflush(stdout); _exit(2); }      \
        }                                                  \
    } while (0)

#endif
