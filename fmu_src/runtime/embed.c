/* Finding, loading and starting the Python interpreter the FMU runs in.
 *
 * 1. The host runs Python (FMPy, libcosimpy): its symbols are in the process
 *    (dlsym(RTLD_DEFAULT)); the runtime uses that interpreter and takes the GIL
 *    for each call.
 * 2. Otherwise an interpreter is looked for, in this order: the one whose executable
 *    $FLEXBEAM_PYTHON names; the one recorded at build time in
 *    resources/flexbeam_runtime.cfg (python.* lines, written by
 *    fmu_src/flexbeam_fmu/interpreter.py), if its library is still there; a python3.X
 *    (X: the build's minor version), then a python3, on PATH. An executable is asked
 *    for the same lines by running that script (with --check: it must import numpy,
 *    scipy and numba) in a process group of its own, killed whole after ASK_SECONDS and
 *    once the answer is in: a wrapper script's children, which would hold the host's
 *    stdout and stderr open, go with it. The interpreter found is loaded with
 *    global symbols (extension modules such as numpy's resolve the Py* symbols against
 *    it) and started isolated from the environment (no PYTHONPATH, PYTHONHOME, user
 *    site), as if that executable ran: sys.executable, sys.prefix and the venv's
 *    site-packages are its own. PYTHONMALLOC=malloc is the one variable honoured (to
 *    check the process with valgrind). Then the GIL is released. What was tried is
 *    said when nothing is found.
 *
 * The interpreter is never finalized: the host may still hold FMU instances, and
 * numpy and numba do not survive a restart. Nothing here runs at unload or exit. */
#define _GNU_SOURCE
#include "python_api.h"

#include <dlfcn.h>
#include <errno.h>
#include <poll.h>
#include <pthread.h>
#include <signal.h>
#include <time.h>
#include <spawn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <unistd.h>

extern char **environ;

PythonApi py;

#define CONFIG_FILE "flexbeam_runtime.cfg"
#define OVERRIDE "FLEXBEAM_PYTHON"
#define MAX_SITE 8
#define PATH_LEN 4096
/* a healthy interpreter prints its record in 0.05-0.3 s; one that hangs is killed after
 * this many seconds ($FLEXBEAM_PYTHON_TIMEOUT, seconds, sets another bound) */
#define ASK_SECONDS 30

typedef struct {
    char executable[PATH_LEN], version[32], library[PATH_LEN], home[PATH_LEN];
    char site[MAX_SITE][PATH_LEN];
    int n_site;
} Record;

static pthread_mutex_t start_lock = PTHREAD_MUTEX_INITIALIZER;
static int started = 0;

static void append(char *why, size_t size, const char *format, ...)
{
    size_t used = strlen(why);
    if (used + 1 >= size)
        return;
    va_list args;
    va_start(args, format);
    vsnprintf(why + used, size - used, format, args);
    va_end(args);
}

int python_alive(void)
{
    return started && py.Py_IsInitialized() && !(py.IsFinalizing && py.IsFinalizing());
}

/* Resolve every function from `lib`; 0, or -1 naming the first one missing. */
static int resolve(void *lib, int with_start, char *why, size_t size)
{
    PythonApi api;
    memset(&api, 0, sizeof api);
#define FLEXBEAM_RESOLVE(name) \
    if ((api.name = (__typeof__(api.name))dlsym(lib, #name)) == NULL) { \
        append(why, size, "; its libpython lacks %s", #name); return -1; }
    FLEXBEAM_PY_CALLS(FLEXBEAM_RESOLVE)
    if (with_start) {
        FLEXBEAM_PY_START(FLEXBEAM_RESOLVE)
    }
#undef FLEXBEAM_RESOLVE
    api.IsFinalizing = (int (*)(void))dlsym(lib, "Py_IsFinalizing");
    if (api.IsFinalizing == NULL)
        api.IsFinalizing = (int (*)(void))dlsym(lib, "_Py_IsFinalizing");
    if ((api.None = (PyObject *)dlsym(lib, "_Py_NoneStruct")) == NULL) {
        append(why, size, "; its libpython lacks _Py_NoneStruct");
        return -1;
    }
    py = api;
    return 0;
}

static void parse_record(const char *text, Record *r)
{
    const char *line = text;
    while (line && *line) {
        const char *end = strchr(line, '\n');
        size_t n = end ? (size_t)(end - line) : strlen(line);
        const char *eq = memchr(line, '=', n);
        if (eq) {
            size_t k = (size_t)(eq - line), v = n - k - 1;
            char *dest = NULL;
            size_t cap = PATH_LEN;
            if (k == 17 && !strncmp(line, "python.executable", k)) dest = r->executable;
            else if (k == 14 && !strncmp(line, "python.version", k)) dest = r->version, cap = 32;
            else if (k == 14 && !strncmp(line, "python.library", k)) dest = r->library;
            else if (k == 11 && !strncmp(line, "python.home", k)) dest = r->home;
            else if (k == 11 && !strncmp(line, "python.site", k) && r->n_site < MAX_SITE)
                dest = r->site[r->n_site++];
            if (dest && v < cap) {
                memcpy(dest, eq + 1, v);
                dest[v] = '\0';
            }
        }
        line = end ? end + 1 : NULL;
    }
}

/* RESOURCES/NAME, allocated (NULL: out of memory). */
static char *resource_path(const char *resources, const char *name)
{
    size_t n = strlen(resources) + strlen(name) + 2;
    char *path = malloc(n);
    if (path)
        snprintf(path, n, "%s/%s", resources, name);
    return path;
}

static char *read_file(const char *path)
{
    FILE *f = path ? fopen(path, "rb") : NULL;
    if (!f)
        return NULL;
    size_t cap = 1 << 16, n = 0;
    char *text = malloc(cap + 1);
    if (text)
        n = fread(text, 1, cap, f);
    fclose(f);
    if (text)
        text[n] = '\0';
    return text;
}

int runtime_setting(const char *resources, const char *key, char *value, size_t size)
{
    char *path = resource_path(resources, CONFIG_FILE);
    char *text = read_file(path);
    free(path);
    if (!text)
        return -1;
    size_t k = strlen(key);
    int found = -1;
    for (char *line = text; line && *line;) {
        char *end = strchr(line, '\n');
        if (end)
            *end = '\0';
        if (!strncmp(line, key, k) && line[k] == '=') {
            snprintf(value, size, "%s", line + k + 1);
            found = 0;
            break;
        }
        line = end ? end + 1 : NULL;
    }
    free(text);
    return found;
}

static double seconds_now(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

/* Read the child's stdout until EOF or the deadline; the bytes read. */
static size_t read_until(int fd, char *text, size_t cap, double deadline)
{
    size_t n = 0;
    while (n + 1 < cap) {
        int left = (int)((deadline - seconds_now()) * 1000.0);
        if (left <= 0)
            break;
        struct pollfd p = {fd, POLLIN, 0};
        int ready = poll(&p, 1, left);
        if (ready < 0 && errno == EINTR)
            continue;
        if (ready <= 0)
            break;
        ssize_t got = read(fd, text + n, cap - 1 - n);
        if (got < 0 && errno == EINTR)
            continue;
        if (got <= 0)
            break;
        n += (size_t)got;
    }
    text[n] = '\0';
    return n;
}

/* The child's exit status, waiting until the deadline; -2 if it had to be killed. Its
 * process group (the child's own) is killed too, before the child is reaped: until then
 * its id cannot name another group. */
static int reap(pid_t pid, double deadline)
{
    int killed = 0;
    for (;;) {
        siginfo_t info;
        memset(&info, 0, sizeof info);
        if (waitid(P_PID, (id_t)pid, &info, WEXITED | WNOHANG | WNOWAIT) != 0 && errno != EINTR)
            return -1;
        if (info.si_pid == pid)
            break; /* it exited, and stays a zombie until waited for */
        if (!killed && seconds_now() > deadline) {
            kill(-pid, SIGKILL);
            killed = 1;
        }
        struct timespec pause = {0, 10 * 1000 * 1000};
        nanosleep(&pause, NULL);
    }
    kill(-pid, SIGKILL); /* whatever it left running in its group */
    int status = 0;
    while (waitpid(pid, &status, 0) < 0 && errno == EINTR)
        continue;
    return killed ? -2 : WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

/* The python.* lines of another interpreter, `EXE -I RESOURCES/flexbeam_fmu/interpreter.py
 * --check`, within ASK_SECONDS; 0, or -1 with what happened appended to `why`. */
static int ask_interpreter(const char *exe, const char *resources, Record *r, char *why,
                           size_t size)
{
    char *script = resource_path(resources, "flexbeam_fmu/interpreter.py");
    int fd[2];
    if (script == NULL || pipe(fd) != 0) {
        free(script);
        append(why, size, "; cannot run %.500s (no memory or pipe)", exe);
        return -1;
    }
    posix_spawn_file_actions_t actions;
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_adddup2(&actions, fd[1], 1);
    posix_spawn_file_actions_addclose(&actions, fd[0]);
    posix_spawnattr_t attributes; /* a process group of its own (its id: the child's) */
    posix_spawnattr_init(&attributes);
    posix_spawnattr_setflags(&attributes, POSIX_SPAWN_SETPGROUP);
    posix_spawnattr_setpgroup(&attributes, 0);
    char *argv[] = {(char *)exe, "-I", script, "--check", NULL};
    pid_t pid;
    int failed = posix_spawnp(&pid, exe, &actions, &attributes, argv, environ);
    posix_spawn_file_actions_destroy(&actions);
    posix_spawnattr_destroy(&attributes);
    close(fd[1]);
    free(script);
    if (failed) {
        close(fd[0]);
        append(why, size, "; cannot run %.500s: %s", exe, strerror(failed));
        return -1;
    }
    const char *bound = getenv("FLEXBEAM_PYTHON_TIMEOUT");
    int seconds = bound && atoi(bound) > 0 ? atoi(bound) : ASK_SECONDS;
    double deadline = seconds_now() + seconds;
    char text[1 << 15];
    read_until(fd[0], text, sizeof text, deadline);
    close(fd[0]);
    int code = reap(pid, deadline);
    if (code == -2) {
        append(why, size, "; %.500s did not answer within %d s (killed): is it a Python "
               "executable?", exe, seconds);
        return -1;
    }
    if (code != 0) {
        const char *reason = strstr(text, "flexbeam.problem=");
        append(why, size, "; %.500s: %s", exe,
               reason ? reason + 17 : "failed (its message is on stderr)");
        char *nl = strchr(why, '\n');
        if (nl)
            *nl = '\0';
        return -1;
    }
    parse_record(text, r);
    return 0;
}

/* An executable NAME on PATH, into `out` (0), or -1. */
static int on_path(const char *name, char *out, size_t size)
{
    const char *path = getenv("PATH");
    while (path && *path) {
        const char *end = strchr(path, ':');
        size_t n = end ? (size_t)(end - path) : strlen(path);
        if (n > 0 && n + strlen(name) + 2 <= size) {
            snprintf(out, size, "%.*s/%s", (int)n, path, name);
            if (access(out, X_OK) == 0)
                return 0;
        }
        path = end ? end + 1 : NULL;
    }
    return -1;
}

static int status_failed(PyStatus status, const char *what, char *why, size_t size)
{
    if (!py.PyStatus_Exception(status))
        return 0;
    append(why, size, "; %s failed: %s%s%s", what, status.func ? status.func : "",
           status.func ? ": " : "", status.err_msg ? status.err_msg : "(no message)");
    return 1;
}

/* Start the interpreter of `r` (its functions resolved), add its package folders. */
static int initialize(const Record *r, char *why, size_t size)
{
    char compiled[32];
    snprintf(compiled, sizeof compiled, "%d.%d", PY_MAJOR_VERSION, PY_MINOR_VERSION);
    if (strcmp(r->version, compiled) != 0) {
        append(why, size, "; %s is Python %s, but this runtime was built against Python %s: "
               "rebuild the FMU with that Python, or point %s at a Python %s",
               r->executable, r->version, compiled, OVERRIDE, compiled);
        return -1;
    }
    PyPreConfig preconfig;
    py.PyPreConfig_InitIsolatedConfig(&preconfig);
    /* UTF-8 mode (PEP 540): FMI's strings and paths are UTF-8, and a native master may run
     * with no locale at all (fmusim from a service, the test harness's empty environment),
     * where the interpreter would otherwise take ASCII for file names and fail on the first
     * non-ASCII one (numba's cache files of a scene with non-ASCII names) */
    preconfig.utf8_mode = 1;
    const char *allocator = getenv("PYTHONMALLOC");
    if (allocator && !strcmp(allocator, "malloc"))
        preconfig.allocator = PYMEM_ALLOCATOR_MALLOC;
    if (status_failed(py.Py_PreInitialize(&preconfig), "Py_PreInitialize", why, size))
        return -1;
    PyConfig config;
    py.PyConfig_InitIsolatedConfig(&config);
    config.install_signal_handlers = 0; /* the host's signals stay the host's */
    int bad = 0;
    if (access(r->executable, X_OK) == 0) /* its venv (pyvenv.cfg), prefix and sys.executable */
        bad = status_failed(py.PyConfig_SetBytesString(&config, &config.executable,
                                                       r->executable), "setting executable",
                            why, size);
    else
        bad = status_failed(py.PyConfig_SetBytesString(&config, &config.home, r->home),
                            "setting home", why, size);
    if (!bad)
        bad = status_failed(py.Py_InitializeFromConfig(&config), "Py_InitializeFromConfig",
                            why, size);
    py.PyConfig_Clear(&config);
    if (bad)
        return -1;
    /* the recorded package folders, with their .pth files (a no-op for those the
     * interpreter found itself) */
    PyObject *site = py.PyImport_ImportModule("site");
    for (int i = 0; site && i < r->n_site; i++) {
        PyObject *folder = py.PyUnicode_FromString(r->site[i]);
        PyObject *name = py.PyUnicode_InternFromString("addsitedir");
        PyObject *done = folder && name ? py.PyObject_CallMethodObjArgs(site, name, folder, NULL)
                                        : NULL;
        if (!done) {
            py.PyErr_Clear();
            append(why, size, "; (warning: site.addsitedir(%s) failed)", r->site[i]);
        }
        py.Py_DecRef(done);
        py.Py_DecRef(name);
        py.Py_DecRef(folder);
    }
    if (!site)
        py.PyErr_Clear();
    py.Py_DecRef(site);
    py.PyEval_SaveThread(); /* release the GIL: every call takes it with PyGILState_Ensure */
    return 0;
}

/* The interpreter to load into `r`, in the order of the file comment; -1 if none. */
static int find_interpreter(const char *resources, Record *r, char *why, size_t size)
{
    const char *exe = getenv(OVERRIDE);
    if (exe && *exe) {
        append(why, size, "; %s=%.500s", OVERRIDE, exe);
        return ask_interpreter(exe, resources, r, why, size);
    }
    char *path = resource_path(resources, CONFIG_FILE);
    char *text = read_file(path);
    if (text) {
        parse_record(text, r);
        free(text);
        if (r->library[0] && access(r->library, R_OK) == 0) {
            append(why, size, "; recorded Python %.500s", r->executable);
            free(path);
            return 0;
        }
        append(why, size, "; the recorded Python %.500s (its library %.500s is gone)",
               r->executable[0] ? r->executable : "(none)",
               r->library[0] ? r->library : "(none)");
    } else {
        append(why, size, "; no interpreter record %.1000s", path ? path : CONFIG_FILE);
    }
    free(path);
    char names[2][32], found[PATH_LEN];
    snprintf(names[0], sizeof names[0], "python%d.%d", PY_MAJOR_VERSION, PY_MINOR_VERSION);
    snprintf(names[1], sizeof names[1], "python%d", PY_MAJOR_VERSION);
    for (int k = 0; k < 2; k++) {
        if (on_path(names[k], found, sizeof found) != 0) {
            append(why, size, "; no %s on PATH", names[k]);
            continue;
        }
        memset(r, 0, sizeof *r);
        if (ask_interpreter(found, resources, r, why, size) == 0) {
            char compiled[32];
            snprintf(compiled, sizeof compiled, "%d.%d", PY_MAJOR_VERSION, PY_MINOR_VERSION);
            if (strcmp(r->version, compiled) == 0)
                return 0;
            append(why, size, "; %.500s is Python %s, not %s", found, r->version, compiled);
        }
    }
    return -1;
}

static int start_locked(const char *resources, char *why, size_t size)
{
    if (dlsym(RTLD_DEFAULT, "Py_IsInitialized") != NULL) {
        if (resolve(RTLD_DEFAULT, 0, why, size) == 0 && py.Py_IsInitialized())
            return 0; /* the host's interpreter */
        append(why, size, "; the process has libpython symbols but no running interpreter");
    }
    Record r;
    memset(&r, 0, sizeof r);
    if (find_interpreter(resources, &r, why, size) != 0)
        return -1;
    if (!r.library[0]) {
        append(why, size, "; no python.library in the record");
        return -1;
    }
    void *lib = dlopen(r.library, RTLD_NOW | RTLD_GLOBAL);
    if (lib == NULL) {
        append(why, size, "; cannot load %.500s: %.500s", r.library, dlerror());
        return -1;
    }
    if (resolve(lib, 1, why, size) != 0)
        return -1;
    if (py.Py_IsInitialized())
        return 0; /* that library was loaded and started already (by another FMU) */
    return initialize(&r, why, size);
}

int python_start(const char *resources, char *why, size_t size)
{
    pthread_mutex_lock(&start_lock);
    if (!started) {
        why[0] = '\0';
        started = start_locked(resources, why, size) == 0;
    }
    int ok = python_alive();
    pthread_mutex_unlock(&start_lock);
    if (!ok && !why[0])
        append(why, size, "; the Python interpreter of this process is shutting down");
    return ok ? 0 : -1;
}
