/* The handles a master holds for instances and FMU states (core.h).
 *
 * A handle is a number, never an address: a tag in its top 16 bits (no user-space address
 * on x86-64 has them), the generation of a slot and the slot's index in one table. Looking
 * one up costs the same whatever number of handles is live (before, a walk of a list of
 * every live handle: an fmi2GetReal through ctypes cost 368 us with 10 000 FMU states live
 * against 1.33 us with none; now 1.27 against 1.26 us, and 1.32 against 1.36 us with
 * 100 000 live: the handle cost test of tests/fmu/test_fmu_hardening.py). A stale or
 * foreign handle fails the comparison with its slot's generation (or kind) and is refused
 * without anything being read at the address it names. A freed slot serves the next
 * handle with its generation one up, so that no handle is ever given out twice and a
 * master saving and freeing a state every step keeps no memory per step (before: a
 * retired record, 32 bytes a state). A slot whose generation is used up (2^24 reuses) is
 * never used again: 16 bytes per 16 million handles. */
#include "core.h"

#include <pthread.h>
#include <stdlib.h>

#define TAG 0xF1BEull
#define INDEX_BITS 24
#define GENERATION_BITS 24
#define INDEX_MASK ((1u << INDEX_BITS) - 1)
#define GENERATION_MASK ((1u << GENERATION_BITS) - 1)
#define NO_SLOT UINT32_MAX

typedef struct {
    void *object;       /* NULL: free */
    uint32_t generation;
    uint32_t next_free; /* the free list, through the free slots */
    int kind;
} Slot;

static pthread_mutex_t handle_lock = PTHREAD_MUTEX_INITIALIZER;
static Slot *slots = NULL;
static uint32_t n_slots = 0, capacity = 0, free_slot = NO_SLOT, live = 0;

static void *handle_of(uint32_t index)
{
    return (void *)(uintptr_t)(TAG << 48 | (uint64_t)slots[index].generation << INDEX_BITS |
                               index);
}

/* The slot a handle names if it is live, else NULL (lock held). */
static Slot *slot_of(const void *handle)
{
    uint64_t h = (uint64_t)(uintptr_t)handle;
    uint32_t index = (uint32_t)(h & INDEX_MASK);
    if (h >> 48 != TAG || index >= n_slots)
        return NULL;
    Slot *s = &slots[index];
    return s->object && s->generation == ((h >> INDEX_BITS) & GENERATION_MASK) ? s : NULL;
}

void *handle_new(void *object, int kind)
{
    void *handle = NULL;
    pthread_mutex_lock(&handle_lock);
    uint32_t index = free_slot;
    if (index != NO_SLOT) {
        free_slot = slots[index].next_free;
    } else if (n_slots < INDEX_MASK) {
        if (n_slots == capacity) {
            uint32_t grown = capacity ? 2 * capacity : 64;
            Slot *more = realloc(slots, grown * sizeof *more);
            if (more) {
                slots = more;
                capacity = grown;
            }
        }
        if (n_slots < capacity) {
            index = n_slots++;
            slots[index].generation = 0;
        }
    }
    if (index != NO_SLOT) {
        slots[index].object = object;
        slots[index].kind = kind;
        handle = handle_of(index);
        live++;
    }
    pthread_mutex_unlock(&handle_lock);
    return handle;
}

void *handle_object(const void *handle, int *kind)
{
    pthread_mutex_lock(&handle_lock);
    Slot *s = slot_of(handle);
    void *object = s ? s->object : NULL;
    *kind = s ? s->kind : 0;
    pthread_mutex_unlock(&handle_lock);
    return object;
}

void *handle_release(const void *handle, int kind)
{
    void *object = NULL;
    pthread_mutex_lock(&handle_lock);
    Slot *s = slot_of(handle);
    if (s && s->kind == kind) {
        object = s->object;
        s->object = NULL;
        live--;
        s->generation = (s->generation + 1) & GENERATION_MASK;
        if (s->generation != 0) { /* else used up: never given out again */
            s->next_free = free_slot;
            free_slot = (uint32_t)(s - slots);
        }
    }
    pthread_mutex_unlock(&handle_lock);
    return object;
}

/* The table goes with the library: a master that unloads it after every run (FMPy's
 * freeInstance does) lost the table of each load, 1.5 kB a run (64 slots: the growth
 * tests/fmu/test_fmu_runtime.py's instantiate/free cycles measured). Kept if a handle is
 * still live (unloaded under a live instance, or a thread still running at exit). */
__attribute__((destructor)) static void free_handles(void)
{
    pthread_mutex_lock(&handle_lock);
    if (live == 0) {
        free(slots);
        slots = NULL;
        n_slots = capacity = 0;
        free_slot = NO_SLOT;
    }
    pthread_mutex_unlock(&handle_lock);
}
