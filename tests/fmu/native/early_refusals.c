/* fmi2Instantiate with an instance name of NAME_LENGTH characters on every path that
 * refuses it before a slave exists (a wrong GUID, an unknown fmuType, a resource location
 * that is no file URI, no Python to run in), then, if WITH_PYTHON is 1, a successful
 * instantiation under that name and a call it refuses (doStep before initialization)
 * instead of the "no Python" case.
 *
 *   early_refusals UNZIPDIR MODEL_IDENTIFIER GUID NAME_LENGTH WITH_PYTHON
 *
 * Prints "case <name> <returned handle is NULL: 1/0> <longest message>" per case and
 * "done"; exits 0 if every refusal returned NULL and every message reached the logger.
 * Run it under AddressSanitizer (built with -fsanitize=address, the FMU's binary too):
 * an unbounded formatted write of the name is a stack-buffer-overflow report. The "no
 * Python" case (WITH_PYTHON 0) needs FLEXBEAM_PYTHON pointing at no executable.
 * Build: gcc -I<fmpy>/c-code -o early_refusals early_refusals.c -ldl */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h" /* FMPy's copy of the FMI 2.0 headers: compile with -I */
#include "harness.h"

static size_t longest, count;

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...)
{
    (void)env, (void)name, (void)status, (void)category;
    static char text[1 << 17];
    va_list args;
    va_start(args, message);
    int n = vsnprintf(text, sizeof text, message, args);
    va_end(args);
    if (n > 0 && (size_t)n > longest)
        longest = (size_t)n;
    count++;
}

int main(int argc, char **argv)
{
    if (argc < 6) {
        fprintf(stderr, "usage: %s UNZIPDIR MODEL_IDENTIFIER GUID NAME_LENGTH WITH_PYTHON\n",
                argv[0]);
        return 1;
    }
    const char *dir = argv[1], *id = argv[2], *guid = argv[3];
    size_t length = (size_t)atol(argv[4]);
    int with_python = atoi(argv[5]);
    char *name = malloc(length + 1);
    memset(name, 'n', length);
    name[length] = '\0';
    char path[8192], uri[8192];
    snprintf(path, sizeof path, "%s/binaries/linux64/%s.so", dir, id);
    snprintf(uri, sizeof uri, "file://%s/resources", dir);
    void *lib = open_library(path);
    fmi2InstantiateTYPE *instantiate = (fmi2InstantiateTYPE *)dlsym(lib, "fmi2Instantiate");
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    struct { const char *what; int type; const char *guid, *uri; } cases[] = {
        {"wrong_guid", 1, "{not-this-fmu}", uri},
        {"wrong_type", 7, guid, uri},
        {"not_a_file_uri", 1, guid, "http://example.org/resources"},
        {"no_python", 1, guid, uri},
    };
    int ok = 1;
    size_t n_cases = sizeof cases / sizeof cases[0] - (with_python ? 1 : 0);
    for (size_t k = 0; k < n_cases; k++) {
        longest = count = 0;
        fmi2Component c = instantiate(name, (fmi2Type)cases[k].type, cases[k].guid, cases[k].uri,
                                      &cb, fmi2False, fmi2True);
        printf("case %s %d %zu\n", cases[k].what, c == NULL, longest);
        ok = ok && c == NULL && count > 0;
    }
    if (with_python) {
        longest = count = 0;
        fmi2Component c = instantiate(name, fmi2CoSimulation, guid, uri, &cb, fmi2False, fmi2True);
        if (c) {
            fmi2Status s = ((fmi2DoStepTYPE *)dlsym(lib, "fmi2DoStep"))(c, 0.0, 1e-3, fmi2True);
            ((fmi2FreeInstanceTYPE *)dlsym(lib, "fmi2FreeInstance"))(c);
            printf("case refused_call %d %zu\n", s == 3, longest);
            ok = ok && s == 3 && count > 0;
        } else {
            printf("case instantiate failed\n");
            ok = 0;
        }
    }
    printf("done\n");
    fflush(stdout);
    _exit(ok ? 0 : 2);
}
