/* Instances (core.h): instantiation and its checks, the state check every FMI function
 * begins with, and freeing. */
#define _GNU_SOURCE
#include "core.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

/* -- the state check ---------------------------------------------------------------------- */
static void allowed_states(const Version *v, unsigned allowed, char *out, size_t size)
{
    size_t used = 0;
    out[0] = '\0';
    for (int s = 0; s < v->n_states && used < size; s++)
        if (allowed & BIT(s)) {
            int n = snprintf(out + used, size - used, "%s%s", used ? ", " : "",
                             v->state_names[s]);
            used += n > 0 ? (size_t)n : 0;
        }
}

/* The live instance of version `v` behind handle `c` (else NULL, said on stderr or to the
 * other version's instance's logger, without reading anything that is not live). */
static Instance *live_instance(const Version *v, void *c, const char *call)
{
    int kind;
    Instance *in = handle_object(c, &kind);
    if (in == NULL || kind == HANDLE_STATE) {
        fprintf(stderr, "flexbeam FMU: %s on %p, which is not a live instance of this FMU "
                        "(%s): refused\n", call, c,
                in ? "an FMU state" : "freed, or never instantiated");
        return NULL;
    }
    if (kind != v->number) {
        logf_status(in, ERROR, "%s on an instance of the FMI %d.0 functions (fmi%dInstantiate"
                               "...): refused; call the fmi%d functions on it", call, kind,
                    kind, kind);
        return NULL;
    }
    return in;
}

Instance *instance_begin(const Version *v, void *c, const char *call, unsigned allowed,
                         int *status)
{
    *status = ERROR;
    Instance *in = live_instance(v, c, call);
    if (in == NULL)
        return NULL;
    in->call = call;
    if (in->state != STATE_FATAL && gone(in)) {
        *status = FATAL;
        return NULL;
    }
    if (in->state == STATE_FATAL) {
        logf_status(in, FATAL, "%s: the instance failed fatally before (its Python "
                               "interpreter is gone): free it", call);
        *status = FATAL;
        return NULL;
    }
    if ((allowed & (in->exchange ? CS_ONLY : ME_ONLY)) != 0) {
        logf_status(in, ERROR, "%s is a function of %s, and this is a %s instance", call,
                    in->exchange ? "co-simulation" : "Model Exchange",
                    in->exchange ? "Model Exchange" : "co-simulation");
        return NULL;
    }
    if (!(allowed & BIT(in->state))) {
        char states[256];
        allowed_states(v, allowed, states, sizeof states);
        logf_status(in, ERROR, "%s is not allowed in state %s (only in: %s)", call,
                    v->state_names[in->state], states);
        return NULL;
    }
    return in;
}

int terminated_at_exit(const Version *v, void *c, int terminated)
{
    int kind;
    Instance *ending = handle_object(c, &kind);
    if (ending == NULL || kind != v->number || python_alive())
        return 0;
    ending->state = terminated;
    return 1;
}

/* -- instantiation ------------------------------------------------------------------------ */
/* "file:///a/b" (also "file:/a/b", "file://localhost/a/b", a plain "/a/b"), %-decoded,
 * without trailing slashes; NULL if not a file URI */
static char *uri_to_path(const char *uri)
{
    if (uri == NULL)
        return NULL;
    const char *p = uri;
    if (!strncmp(p, "file://localhost/", 17))
        p += 16;
    else if (!strncmp(p, "file:///", 8))
        p += 7;
    else if (!strncmp(p, "file:/", 6))
        p += 5;
    else if (p[0] != '/')
        return NULL;
    char *path = malloc(strlen(p) + 1), *q = path;
    if (path == NULL)
        return NULL;
    for (; *p; p++) {
        unsigned hex;
        if (p[0] == '%' && p[1] && p[2] && sscanf(p + 1, "%2x", &hex) == 1) {
            *q++ = (char)hex;
            p += 2;
        } else {
            *q++ = *p;
        }
    }
    *q = '\0';
    return path;
}

/* A plain folder path, allocated, trailing slashes dropped (NULL: none given). */
static char *folder_path(const char *location, int is_uri)
{
    char *path = is_uri ? uri_to_path(location) : location && location[0] ? strdup(location)
                                                                            : NULL;
    size_t n = path ? strlen(path) : 0;
    while (n > 1 && path[n - 1] == '/')
        path[--n] = '\0';
    return path;
}

/* What the master passed in, for a message: cut, made UTF-8. */
static void given(char *out, size_t size, const char *text)
{
    char cut[1001];
    bounded_copy(cut, sizeof cut, text ? text : "(NULL)");
    readable_copy(out, size, cut);
}

Instance *instance_new(const Version *v, const char *call, const char *name, int exchange,
                       void *logger, void *environment, int logging_on)
{
    Instance *in = calloc(1, sizeof *in);
    if (in == NULL)
        return NULL;
    in->v = v;
    in->call = call;
    in->exchange = exchange;
    in->name = strdup(name ? name : "");
    in->logger = (void (*)(void))logger;
    in->environment = environment;
    in->logging_on = logging_on;
    in->categories = ~0u;
    if (in->name == NULL) {
        free(in);
        return NULL;
    }
    set_label(in, NULL);
    return in;
}

static void instance_free(Instance *in)
{
    for (int k = 0; k < in->n_categories; k++)
        free(in->category_names[k]);
    free(in->name);
    free(in->resources);
    free(in);
}

/* The value of attribute `name` of RESOURCES/../modelDescription.xml's root element (its
 * first 8 KB) into `value` (0), or -1 */
static int model_attribute(const char *resources, const char *name, char *value, size_t size)
{
    size_t n = strlen(resources) + 32;
    char *path = malloc(n);
    if (path == NULL)
        return -1;
    snprintf(path, n, "%s/../modelDescription.xml", resources);
    FILE *f = fopen(path, "rb");
    free(path);
    if (f == NULL)
        return -1;
    char head[8192], key[128];
    size_t got = fread(head, 1, sizeof head - 1, f);
    fclose(f);
    head[got] = '\0';
    int k = snprintf(key, sizeof key, " %s=\"", name);
    const char *start = k > 0 && (size_t)k < sizeof key ? strstr(head, key) : NULL;
    const char *end = start ? strchr(start + k, '"') : NULL;
    if (end == NULL || (size_t)(end - start - k) >= size)
        return -1;
    snprintf(value, size, "%.*s", (int)(end - start - k), start + k);
    return 0;
}

int offers_exchange(const Instance *in)
{
    char interfaces[64];
    return runtime_setting(in->resources, "fmu.interfaces", interfaces, sizeof interfaces) == 0 &&
           strstr(interfaces, "me") != NULL;
}

/* The resources folder is one of a flexbeam FMU (0), else why not (logged). */
static int check_resources(Instance *in, const char *location)
{
    char shown[4004];
    given(shown, sizeof shown, location);
    if (in->resources == NULL)
        return refuse(in, "%s: %s is not %s of the unpacked FMU's resources folder", in->call,
                      shown, in->v->number == 2 ? "a file URI" : "the path");
    struct stat st;
    given(shown, sizeof shown, in->resources);
    if (stat(in->resources, &st) != 0)
        return refuse(in, "%s: the resources folder %s does not exist: give the resources "
                          "folder of the unpacked FMU", in->call, shown);
    if (!S_ISDIR(st.st_mode))
        return refuse(in, "%s: %s is a file, not the resources folder of the unpacked FMU",
                      in->call, shown);
    char package[8];
    if (runtime_setting(in->resources, "slave.package", package, sizeof package) != 0)
        return refuse(in, "%s: %s is not the resources folder of a flexbeam FMU (it has no "
                          "flexbeam_runtime.cfg naming its slave package)", in->call, shown);
    return OK;
}

/* The master's GUID (FMI 2.0) or instantiation token (FMI 3.0) is the FMU's, the one of its
 * model description of either version (0), else refused. A master may unpack only the
 * resources and binaries (FMPy's simulate_fmu does): with no model description next to
 * them there is nothing to compare with. */
static int check_token(Instance *in, const char *token)
{
    char mine[128], shown[1004];
    const char *what = in->v->number == 2 ? "GUID" : "instantiationToken";
    if (model_attribute(in->resources, "guid", mine, sizeof mine) != 0 &&
        model_attribute(in->resources, "instantiationToken", mine, sizeof mine) != 0)
        return OK;
    given(shown, sizeof shown, token);
    if (token == NULL || strcmp(token, mine) != 0)
        return refuse(in, "%s: %s %.200s is not this FMU's (%s): the model description and "
                          "the binary are of different builds", in->call, what, shown, mine);
    return OK;
}

void *instantiate(Instance *in, const char *location, int is_uri, const char *token,
                  const char *refusal)
{
    in->resources = folder_path(location, is_uri);
    int refused = refusal ? refuse(in, "%s: %s", in->call, refusal)
                : check_resources(in, location) != OK ? ERROR
                : check_token(in, token) != OK ? ERROR
                : in->exchange && !offers_exchange(in)
                    ? refuse(in, "%s: this FMU was built for co-simulation only; build it with "
                                 "Model Exchange (build_fmu.py without --interfaces cs)", in->call)
                    : OK;
    if (refused == OK && slave_start(in) == 0) {
        void *handle = handle_new(in, in->v->number);
        if (handle) {
            in->state = 0; /* instantiated, in both versions */
            return handle;
        }
        logf_status(in, ERROR, "%s: out of handles (2^24 live instances and states)",
                    in->call);
        slave_stop(in);
    }
    instance_free(in);
    return NULL;
}

void free_instance(const Version *v, void *c, const char *call)
{
    Instance *in = live_instance(v, c, call);
    if (in == NULL)
        return;
    if (in->logging) { /* from the logger, inside a call on this very instance */
        fprintf(stderr, "flexbeam FMU: %s from the logger, during %s on this instance: "
                        "ignored (free it once that call has returned)\n", call, in->call);
        return;
    }
    handle_release(c, v->number);
    states_release(in);
    slave_stop(in);
    instance_free(in);
}
