/* FMU states (core.h): fmiXGetFMUstate, fmiXSetFMUstate and the rest, for both versions.
 * A state is the slave's bytes (model.run.state_format: plain numbers, checked when read),
 * behind a handle; it knows its instance, so that telling whether a handle is a state of
 * this instance costs the same however many states are live, and the instance keeps its
 * states in a list that freeing one does not walk. */
#include "core.h"

#include <stdlib.h>
#include <string.h>

struct FmuState {
    Bytes bytes;
    Instance *owner;
    void *handle;
    FmuState *prev, *next; /* the owner's live states */
};

/* The live state of `in` behind `handle`, else NULL (nothing read if it is not live). */
static FmuState *owned(Instance *in, const void *handle)
{
    int kind;
    FmuState *state = handle ? handle_object(handle, &kind) : NULL;
    return state && kind == HANDLE_STATE && state->owner == in ? state : NULL;
}

/* A new state of `in` holding `bytes` (stolen), with a new handle into *handle. */
static int state_add(Instance *in, Bytes bytes, void **handle)
{
    FmuState *state = calloc(1, sizeof *state);
    void *h = state ? handle_new(state, HANDLE_STATE) : NULL;
    if (h == NULL) {
        free(state);
        slave_drop(bytes.obj);
        return refuse(in, "%s: out of memory (or of handles)", in->call);
    }
    *state = (FmuState){bytes, in, h, NULL, in->states};
    if (in->states)
        in->states->prev = state;
    in->states = state;
    *handle = h;
    return OK;
}

static void state_remove(Instance *in, FmuState *state)
{
    if (state->prev)
        state->prev->next = state->next;
    else
        in->states = state->next;
    if (state->next)
        state->next->prev = state->prev;
    handle_release(state->handle, HANDLE_STATE);
    slave_drop(state->bytes.obj);
    free(state);
}

int state_get(Instance *in, void **handle)
{
    if (handle == NULL)
        return refuse(in, "%s: NULL pointer for the state", in->call);
    FmuState *reuse = owned(in, *handle); /* the master's state, to be overwritten */
    Bytes bytes;
    int status = slave_save_state(in, &bytes);
    if (status >= ERROR)
        return status;
    if (reuse) {
        slave_drop(reuse->bytes.obj);
        reuse->bytes = bytes;
        return status;
    }
    return state_add(in, bytes, handle) == OK ? status : ERROR;
}

int state_set(Instance *in, void *handle, int *initialized)
{
    if (handle == NULL)
        return refuse(in, "%s: the state is NULL; pass one from %s or %s of this instance; "
                          "nothing changed", in->call, in->v->get_state,
                      in->v->deserialize_state);
    FmuState *state = owned(in, handle);
    if (state == NULL)
        return refuse(in, "%s: %p is not a state of this instance (freed, or from another "
                          "instance); nothing changed", in->call, handle);
    int status = slave_restore_state(in, &state->bytes);
    if (status < ERROR) {
        *initialized = slave_initialized(in);
        in->stale = STALE_ALL;
        in->states_changed = 0;
    }
    return status;
}

int state_free(Instance *in, void **handle)
{
    if (handle == NULL || *handle == NULL)
        return OK; /* nothing to free */
    FmuState *state = owned(in, *handle);
    if (state == NULL)
        return refuse(in, "%s: %p is not a state of this instance (freed already, or from "
                          "another instance)", in->call, *handle);
    state_remove(in, state);
    *handle = NULL;
    return OK;
}

void states_release(Instance *in)
{
    while (in->states)
        state_remove(in, in->states);
}

int state_size(Instance *in, void *handle, size_t *size)
{
    FmuState *state = owned(in, handle);
    if (state == NULL || size == NULL)
        return refuse(in, "%s: %s", in->call, size ? "not a state of this instance"
                                                   : "NULL pointer for the size");
    *size = state->bytes.size;
    return OK;
}

int state_serialize(Instance *in, void *handle, void *out, size_t size)
{
    FmuState *state = owned(in, handle);
    if (state == NULL || out == NULL)
        return refuse(in, "%s: %s", in->call, out ? "not a state of this instance"
                                                  : "NULL buffer");
    if (state->bytes.size > size)
        return refuse(in, "%s: a buffer of %zu bytes, the state needs %zu (ask its size "
                          "first)", in->call, size, state->bytes.size);
    memcpy(out, state->bytes.data, state->bytes.size);
    return OK;
}

int state_deserialize(Instance *in, const void *data, size_t size, void **handle)
{
    if ((data == NULL && size > 0) || handle == NULL)
        return refuse(in, "%s: NULL %s", in->call, handle ? "bytes" : "state pointer");
    Bytes bytes;
    int status = slave_check_state(in, data, size, &bytes);
    if (status >= ERROR)
        return status;
    return state_add(in, bytes, handle) == OK ? status : ERROR;
}
