/* The life cycle, co-simulation and Model Exchange (core.h), the same in both versions
 * (in->call names the function in messages). */
#include "core.h"

#include <math.h>
#include <string.h>

/* The start times accepted: |t| <= 1e9 s (31.7 years). The FMU's times are float64, spaced
 * 1.2e-7 s apart at 1e9 s, and the rounding of the solver's step times shifts the results
 * the further out the start: two_link, 0.1 s of steps of 1 ms from these start times
 * against from 0 (max over joint1.angle and beam2.tip.x): 1e-7 rad below 1e7 s (rk4's own
 * error there, dt against dt/2: 5e-7), 1.4e-5 at 8.6e9 s, 6e-4 at 1e12 s, 3.5e-2 at 1e13 s;
 * from 1e15 s a step of 1 ms does not move the time at all. */
#define START_TIME_LIMIT 1e9

int setup_experiment(Instance *in, int tolerance_defined, double tolerance, double start)
{
    if (!(fabs(start) <= START_TIME_LIMIT))
        return refuse(in, "%s: start time %g s refused: give a finite start time within "
                          "+-1e9 s (31.7 years); further out the float64 times round the "
                          "solver's steps enough to change the results (simulate from 0 and "
                          "add the offset); nothing set", in->call, start);
    return slave_call(in, "setup", "dd", start, tolerance_defined ? tolerance : NAN);
}

int exit_initialization(Instance *in)
{
    int status = slave_call(in, "exit_initialization", "");
    in->stale = in->exchange ? STALE_OUTPUTS | STALE_DERIVATIVES | STALE_INDICATORS
                             : STALE_STATES | STALE_DERIVATIVES | STALE_INDICATORS;
    in->states_changed = 0;
    return status;
}

int reset(Instance *in)
{
    int status = slave_call(in, "reset", "");
    in->stale = STALE_ALL;
    in->states_changed = 0;
    return status;
}

/* -- co-simulation ------------------------------------------------------------------------ */
int cs_step(Instance *in, double start, double size)
{
    if (!(size >= 0))
        return refuse(in, "%s: communication step %g s is negative (or NaN)", in->call, size);
    if (size == 0)
        return OK;
    int status = slave_call(in, "step", "dd", start, size);
    in->stale |= STALE_STATES | STALE_DERIVATIVES | STALE_INDICATORS;
    /* a step done ends at start + size (the slave's time, to the bit); any other is undone
     * and leaves the time where it was. Kept here, the time needs no Python to be read: a
     * KeyboardInterrupt the step passed to the host stays pending for it. */
    if (status <= WARNING)
        in->slave.buffer[TIME][0] = start + size;
    return status;
}

double cs_time(const Instance *in)
{
    return in->slave.buffer[TIME][0];
}

/* -- Model Exchange ----------------------------------------------------------------------- */
int me_set_time(Instance *in, double time)
{
    if (!isfinite(time))
        return refuse(in, "%s: time %g is not finite; nothing set", in->call, time);
    in->slave.buffer[TIME][0] = time;
    in->stale |= STALE_OUTPUTS | STALE_DERIVATIVES | STALE_INDICATORS;
    return OK;
}

/* nx is the number of continuous states, and the array is there; else refused. */
static int check_count(Instance *in, size_t nx, const void *values, const char *what)
{
    if (nx != in->slave.length[STATES])
        return refuse(in, "%s: %zu %s, but the FMU has %zu continuous states (the "
                          "ModelExchange states of its model description)", in->call, nx, what,
                      in->slave.length[STATES]);
    if (nx > 0 && values == NULL)
        return refuse(in, "%s: NULL array for %zu %s", in->call, nx, what);
    return OK;
}

int me_set_states(Instance *in, const double x[], size_t nx)
{
    int status = check_count(in, nx, x, "states");
    for (size_t i = 0; status == OK && i < nx; i++)
        if (!isfinite(x[i]))
            return refuse(in, "%s: state %zu (%s) is %g; give finite states; nothing set",
                          in->call, i, in->slave.state_names[i], x[i]);
    if (status == OK) {
        memcpy(in->slave.buffer[STATES], x, nx * sizeof *x);
        in->stale |= STALE_OUTPUTS | STALE_DERIVATIVES | STALE_INDICATORS;
    }
    return status;
}

int me_get_derivatives(Instance *in, double dx[], size_t nx)
{
    int status = check_count(in, nx, dx, "derivatives");
    if (status == OK && (in->stale & STALE_DERIVATIVES))
        status = slave_refresh(in, STALE_DERIVATIVES);
    if (status < ERROR)
        memcpy(dx, in->slave.buffer[DERIVATIVES], nx * sizeof *dx);
    return status;
}

int me_get_states(Instance *in, double x[], size_t nx, int initializing)
{
    int status = check_count(in, nx, x, "states");
    if (status == OK && initializing) /* with the parameters set so far */
        status = slave_call(in, "initial_states", "");
    if (status < ERROR)
        memcpy(x, in->slave.buffer[STATES], nx * sizeof *x);
    return status;
}

int me_get_nominals(Instance *in, double x[], size_t nx)
{
    int status = check_count(in, nx, x, "nominals");
    if (status == OK)
        memcpy(x, in->slave.buffer[NOMINALS], nx * sizeof *x);
    return status;
}

int me_event_indicators(Instance *in, double values[], size_t ni, int initializing)
{
    size_t n = in->slave.length[INDICATORS];
    if (ni != n)
        return refuse(in, "%s: %zu event indicators asked for; the FMU has %zu (one per joint "
                          "stop and obstacle-node pair: numberOfEventIndicators)", in->call,
                      ni, n);
    if (ni > 0 && values == NULL)
        return refuse(in, "%s: NULL array for %zu event indicators", in->call, ni);
    int status = OK;
    if (initializing && ni > 0) { /* at the start, with the parameters set so far */
        status = slave_call(in, "initial_states", "");
        in->stale |= STALE_INDICATORS;
    }
    if (status < ERROR && ni > 0 && (in->stale & STALE_INDICATORS))
        status = slave_refresh(in, STALE_INDICATORS);
    if (status < ERROR && ni > 0)
        memcpy(values, in->slave.buffer[INDICATORS], ni * sizeof *values);
    return status;
}

int me_update_discrete(Instance *in, int *states_changed)
{
    int status = slave_call(in, "update_discrete", "");
    *states_changed = in->states_changed;
    if (status < ERROR)
        in->states_changed = 0;
    in->stale |= STALE_OUTPUTS | STALE_DERIVATIVES | STALE_INDICATORS;
    return status;
}

int me_completed_step(Instance *in, const void *enter_event_mode, const void *terminate)
{
    if (enter_event_mode == NULL || terminate == NULL)
        return refuse(in, "%s: NULL pointer for the results", in->call);
    return slave_call(in, "completed_step", "");
}

int check_results(Instance *in, const char *names, int given)
{
    return given ? OK : refuse(in, "%s: NULL pointer for %s", in->call, names);
}
