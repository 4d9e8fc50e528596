/* Variables (core.h): Get and Set of every type, directional derivatives and variable
 * dependencies, with their argument checks, for both FMI versions. Reals are read and
 * written straight from and to the slave's float64 buffers (a derivative or output read
 * after the states or inputs changed asks the slave to evaluate once); the other types
 * go through the slave. */
#define _GNU_SOURCE
#include "core.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* the kinds of value reference each group of functions takes */
static const char READ_REALS[] = {OUTPUT, INPUT, REAL_PARAMETER, TUNABLE_PARAMETER, STATE,
                                  DERIVATIVE, TIME_VARIABLE, EVENT_INDICATOR, 0};
static const char JACOBIAN_REALS[] = {OUTPUT, INPUT, REAL_PARAMETER, TUNABLE_PARAMETER, STATE,
                                      DERIVATIVE, 0};
static const char INTEGER_KINDS[] = {INTEGER_PARAMETER, 0};
static const char STRING_KINDS[] = {STRING_PARAMETER, 0};

int buffer_of(char kind)
{
    switch (kind) {
    case OUTPUT: return OUTPUTS;
    case INPUT: return INPUTS;
    case REAL_PARAMETER: return REALS;
    case TUNABLE_PARAMETER: return REALS;
    case EVENT_INDICATOR: return INDICATORS;
    case STATE: return STATES;
    case DERIVATIVE: return DERIVATIVES;
    case TIME_VARIABLE: return TIME;
    default: return -1;
    }
}

static void kind_name(const Instance *in, char kind, char *out, size_t size)
{
    const char *real = in->v->real;
    switch (kind) {
    case OUTPUT: snprintf(out, size, "a %s output", real); break;
    case INPUT: snprintf(out, size, "a %s input", real); break;
    case REAL_PARAMETER: snprintf(out, size, "a %s parameter", real); break;
    case TUNABLE_PARAMETER: snprintf(out, size, "a tunable %s parameter", real); break;
    case EVENT_INDICATOR: snprintf(out, size, "an event indicator"); break;
    case INTEGER_PARAMETER: snprintf(out, size, "an %s parameter", in->v->integer); break;
    case STRING_PARAMETER: snprintf(out, size, "a String parameter"); break;
    case STATE: snprintf(out, size, "a continuous state"); break;
    case DERIVATIVE: snprintf(out, size, "a state derivative"); break;
    case TIME_VARIABLE:
        snprintf(out, size, "the independent variable time (a %s variable that only "
                            "fmi%dGet%s reads)", real, in->v->number, real);
        break;
    default: snprintf(out, size, "a variable of another kind");
    }
}

/* Every variable is a scalar: one value per value reference (FMI 3.0's nValues). */
static int check_values(Instance *in, size_t nvr, size_t n_values)
{
    if (n_values != nvr)
        return refuse(in, "%s: nValues is %zu for %zu value references; every variable of the "
                          "FMU is a scalar: give one value per value reference", in->call,
                      n_values, nvr);
    return OK;
}

/* Every vr[i] exists and is of one of `kinds` ("type": the FMI type, for messages), and
 * neither array is NULL if there are any. */
static int check_refs(Instance *in, const char *type, const uint32_t vr[], size_t n,
                      const void *values, const char *kinds)
{
    if (n > 0 && (vr == NULL || values == NULL))
        return refuse(in, "%s: %zu value references, but a NULL array (%s)", in->call, n,
                      vr == NULL ? "the value references" : "the values");
    for (size_t i = 0; i < n; i++) {
        if (vr[i] >= in->slave.n_vars)
            return refuse(in, "%s: value reference %u does not exist (the FMU has value "
                              "references 0 to %zu)", in->call, (unsigned)vr[i],
                          in->slave.n_vars - 1);
        char kind = in->slave.kinds[vr[i]];
        if (strchr(kinds, kind) == NULL) {
            char what[160];
            kind_name(in, kind, what, sizeof what);
            return refuse(in, "%s: value reference %u (%s) is %s, not %s %s variable", in->call,
                          (unsigned)vr[i], in->slave.names[vr[i]], what,
                          strchr("AEIO", type[0]) ? "an" : "a", type);
        }
    }
    return OK;
}

/* check_values and check_refs, and every vr[i] may be set now. */
static int check_settable(Instance *in, const char *type, const uint32_t vr[], size_t n,
                          const void *values, size_t n_values, const char *kinds)
{
    int status = check_values(in, n, n_values);
    if (status == OK)
        status = check_refs(in, type, vr, n, values, kinds);
    int parameters_open = (in->v->parameters_open & BIT(in->state)) != 0;
    for (size_t i = 0; status == OK && i < n; i++) {
        char kind = in->slave.kinds[vr[i]];
        const char *name = in->slave.names[vr[i]];
        if (kind == OUTPUT || kind == DERIVATIVE || kind == EVENT_INDICATOR)
            return refuse(in, "%s: cannot set %s %s: %s are computed by the FMU; nothing set",
                          in->call, kind == OUTPUT ? "output" : kind == DERIVATIVE ?
                          "derivative" : "event indicator", name, kind == OUTPUT ? "outputs" :
                          kind == DERIVATIVE ? "derivatives" : "event indicators");
        if (kind == TUNABLE_PARAMETER && !parameters_open &&
            !(in->v->tunables_open & BIT(in->state)))
            return refuse(in, "%s: tunable parameter %s cannot be set in %s: after "
                              "initialization it is set %s; nothing set", in->call, name,
                          in->v->state_names[in->state], in->exchange ?
                          "in event mode" : "between communication steps (once the step "
                                            "returned)");
        if (kind == STATE)
            return refuse(in, "%s: cannot set continuous state %s as a variable: set the "
                              "states with %s; nothing set", in->call, name, in->v->set_states);
        if (kind == TIME_VARIABLE)
            return refuse(in, "%s: value reference %u is the independent variable time, "
                              "which fmi%d%s sets; nothing set", in->call, (unsigned)vr[i],
                          in->v->number, in->exchange ? "SetTime" : "DoStep");
        if (kind != INPUT && kind != TUNABLE_PARAMETER && !parameters_open)
            return refuse(in, "%s: parameter %s is fixed: set it before the end of "
                              "initialization (or after a reset); nothing set", in->call, name);
    }
    return status;
}

/* check_values and check_refs of a Get. */
static int check_get(Instance *in, const char *type, const uint32_t vr[], size_t n,
                     const void *values, size_t n_values, const char *kinds)
{
    int status = check_values(in, n, n_values);
    return status == OK ? check_refs(in, type, vr, n, values, kinds) : status;
}

static double *real_cell(Instance *in, uint32_t vr)
{
    return &in->slave.buffer[buffer_of(in->slave.kinds[vr])][in->slave.slot[vr]];
}

/* What reading these value references needs brought up to date (STALE_* bits). */
static int stale_for(Instance *in, const uint32_t vr[], size_t n)
{
    int needed = 0;
    for (size_t i = 0; i < n && needed != in->stale; i++) {
        char kind = in->slave.kinds[vr[i]];
        needed |= kind == OUTPUT ? STALE_OUTPUTS : kind == DERIVATIVE ? STALE_DERIVATIVES
                : kind == STATE ? STALE_STATES : kind == EVENT_INDICATOR ? STALE_INDICATORS : 0;
    }
    return needed & in->stale;
}

int get_reals(Instance *in, const uint32_t vr[], size_t nvr, double values[], size_t n_values)
{
    int status = check_get(in, in->v->real, vr, nvr, values, n_values, READ_REALS);
    int stale = status == OK ? stale_for(in, vr, nvr) : 0;
    if (stale)
        status = slave_refresh(in, stale);
    for (size_t i = 0; status < ERROR && i < nvr; i++)
        values[i] = *real_cell(in, vr[i]);
    return status;
}

/* Tunable parameters set while the FMU runs: the slave applies them to the running
 * simulation (slave.tune: the momentum kept or the velocities, the energy booked); if it
 * refuses, every value of the call is set back. */
static int tune(Instance *in, const uint32_t vr[], size_t nvr, const double values[])
{
    double *old = malloc(nvr * sizeof *old);
    if (old == NULL)
        return refuse(in, "%s: out of memory; nothing set", in->call);
    for (size_t i = 0; i < nvr; i++) {
        old[i] = *real_cell(in, vr[i]);
        *real_cell(in, vr[i]) = values[i];
    }
    int status = slave_call(in, "tune", "");
    if (status >= ERROR)
        for (size_t i = nvr; i-- > 0;)
            *real_cell(in, vr[i]) = old[i];
    free(old);
    if (status < ERROR) {
        /* the slave's outputs follow the change (and Model Exchange's states: the master's) */
        in->stale |= in->exchange ? STALE_DERIVATIVES | STALE_INDICATORS
                                  : STALE_STATES | STALE_DERIVATIVES | STALE_INDICATORS;
        in->states_changed |= in->exchange;
    }
    return status;
}

int set_reals(Instance *in, const uint32_t vr[], size_t nvr, const double values[],
              size_t n_values)
{
    int status = check_settable(in, in->v->real, vr, nvr, values, n_values, READ_REALS);
    int tuned = 0;
    if (!(in->v->parameters_open & BIT(in->state)))
        for (size_t i = 0; status == OK && i < nvr && !tuned; i++)
            tuned = in->slave.kinds[vr[i]] == TUNABLE_PARAMETER;
    if (status == OK && tuned)
        status = tune(in, vr, nvr, values);
    for (size_t i = 0; status == OK && !tuned && i < nvr; i++)
        *real_cell(in, vr[i]) = values[i]; /* inputs are checked for being finite at a step */
    if (in->exchange && status < ERROR && nvr > 0)
        in->stale |= STALE_OUTPUTS | STALE_DERIVATIVES | STALE_INDICATORS;
    return status;
}

int get_ints(Instance *in, const uint32_t vr[], size_t nvr, int32_t values[], size_t n_values)
{
    int status = check_get(in, in->v->integer, vr, nvr, values, n_values, INTEGER_KINDS);
    return status != OK || nvr == 0 ? status : slave_get_ints(in, vr, nvr, values);
}

int set_ints(Instance *in, const uint32_t vr[], size_t nvr, const int32_t values[],
             size_t n_values)
{
    int status = check_settable(in, in->v->integer, vr, nvr, values, n_values, INTEGER_KINDS);
    return status != OK || nvr == 0 ? status : slave_set_ints(in, vr, nvr, values);
}

int get_strings(Instance *in, const uint32_t vr[], size_t nvr, const char *values[],
                size_t n_values)
{
    int status = check_get(in, "String", vr, nvr, values, n_values, STRING_KINDS);
    return status != OK || nvr == 0 ? status : slave_get_strings(in, vr, nvr, values);
}

int set_strings(Instance *in, const uint32_t vr[], size_t nvr, const char *const values[],
                size_t n_values)
{
    int status = check_settable(in, "String", vr, nvr, values, n_values, STRING_KINDS);
    for (size_t i = 0; status == OK && i < nvr; i++)
        if (values[i] == NULL)
            return refuse(in, "%s: the value for %s is a NULL pointer; nothing set", in->call,
                          in->slave.names[vr[i]]);
    return status != OK || nvr == 0 ? status : slave_set_strings(in, vr, nvr, values);
}

int no_variables(Instance *in, const char *type, const uint32_t vr[], size_t nvr,
                 const void *values, size_t n_values)
{
    return check_get(in, type, vr, nvr, values, n_values, "");
}

int no_binaries(Instance *in, const uint32_t vr[], size_t nvr, const void *sizes,
                const void *values, size_t n_values)
{
    if (n_values > 0 && sizes == NULL)
        return refuse(in, "%s: %zu values, but a NULL array (the value sizes)", in->call,
                      n_values);
    return no_variables(in, "Binary", vr, nvr, values, n_values);
}

int directional(Instance *in, const uint32_t unknowns[], size_t n_unknowns,
                const uint32_t knowns[], size_t n_knowns, const double seed[], size_t n_seed,
                double sensitivity[], size_t n_sensitivity)
{
    if (n_seed != n_knowns || n_sensitivity != n_unknowns)
        return refuse(in, "%s: nSeed is %zu for %zu knowns and nSensitivity %zu for %zu "
                          "unknowns; every variable of the FMU is a scalar: one value each",
                      in->call, n_seed, n_knowns, n_sensitivity, n_unknowns);
    int status = check_refs(in, in->v->real, unknowns, n_unknowns, sensitivity, JACOBIAN_REALS);
    if (status == OK)
        status = check_refs(in, in->v->real, knowns, n_knowns, seed, JACOBIAN_REALS);
    if (status != OK || n_unknowns == 0)
        return status;
    return slave_directional(in, unknowns, n_unknowns, knowns, n_knowns, seed, sensitivity);
}

int count_dependencies(Instance *in, uint32_t vr, size_t *n)
{
    if (n == NULL)
        return refuse(in, "%s: NULL pointer for the number", in->call);
    return slave_dependencies(in, vr, NULL, 0, n);
}

int get_dependencies(Instance *in, uint32_t vr, size_t element_of_dependent[],
                     uint32_t independents[], size_t element_of_independents[], int kinds[],
                     int dependent_kind, size_t n)
{
    if (n > 0 && (element_of_dependent == NULL || independents == NULL ||
                  element_of_independents == NULL || kinds == NULL))
        return refuse(in, "%s: %zu dependencies, but a NULL array", in->call, n);
    size_t found;
    int status = slave_dependencies(in, vr, NULL, 0, &found);
    if (status < ERROR && found != n)
        return refuse(in, "%s: nDependencies is %zu, but value reference %u has %zu "
                          "(fmi3GetNumberOfVariableDependencies)", in->call, n, (unsigned)vr,
                      found);
    if (status < ERROR && n > 0)
        status = slave_dependencies(in, vr, independents, n, &found);
    for (size_t i = 0; status < ERROR && i < n; i++) {
        element_of_dependent[i] = 0; /* scalars */
        element_of_independents[i] = 0;
        kinds[i] = dependent_kind;
    }
    return status;
}
