"""Model Exchange: the state derivatives and outputs at states a master's integrator gives,
in compiled calls (the FMU's fmi2GetDerivatives and the outputs between its steps).

The continuous states x are the motion part of the simulation's state vector
(model.physics.layout): the generalized coordinates (the free nodes' positions, the
elastic joints' motor angles) and their rates, then the input work and the dissipated
energy; the frame angles phi_ref are not states, they follow the
beams' chords at each completed integrator step (:func:`completed_step`), so that
angles stay continuous over many turns while the master tries states within a step.
The inputs are the held ones at the time asked for (a hub's angle, rate and
acceleration as given, torques and forces as they are), as at the start of a
co-simulation step (model.run.segment.hold_inputs).

Events: the event indicators are the signed gaps of the parts that make contact (a
joint stop, an obstacle and a node: model.physics.parts, ``gaps``), named by
:func:`gap_names`, so that the master's integrator locates contact onset and release;
at an event the parts update their discrete records (``update``), and the states do
not jump. A model without such parts has no indicators, and compiles nothing for them.
"""
import numpy as np

from ..physics.compiled import compiling_for, entry_point, jit, jit_inner
from ..physics.kernels import accelerations, part_gaps, part_updates, prescribe, update_phi_ref
from ..physics.layout import frame_angles, motion, positions, velocities
from ..physics.outputs import compute_outputs
from ..physics.parts import parts_of
from ..run.segment import BAD_INPUT, C_DETAIL, OUTPUTS_NOT_FINITE, hold_inputs
from .states import state_names

#: a state is infinite or NaN (C_DETAIL: which)
BAD_STATE = 23


@jit_inner
def take_states(A, y, S, x):
    """The states x into the state vector y, and the held inputs into S.u; BAD_STATE or
    BAD_INPUT (nothing taken) if any is not finite."""
    for i in range(x.shape[0]):
        if not np.isfinite(x[i]):
            S.cnt[C_DETAIL] = i
            return BAD_STATE
    for k in range(S.inputs.shape[0]):
        if not np.isfinite(S.inputs[k]):
            S.cnt[C_DETAIL] = k
            return BAD_INPUT
    z = motion(y, A.n_q)
    for i in range(x.shape[0]):
        z[i] = x[i]
    hold_inputs(S)
    return 0


@jit
def state_derivatives(A, W, y, S, x, dx):
    """dx/dt at the states x: (qdot, qdd, input power, dissipated power)."""
    status = take_states(A, y, S, x)
    if status != 0:
        return status
    nq = A.n_q
    p_in, p_diss = accelerations(A, W, 0.0, positions(y, nq), velocities(y, nq), S.u,
                                 frame_angles(y, nq))
    for i in range(nq):
        dx[i] = x[nq + i]
        dx[nq + i] = W.acc[i]
    dx[2 * nq] = p_in
    dx[2 * nq + 1] = p_diss
    for i in range(dx.shape[0]):
        if not np.isfinite(dx[i]):
            return not_finite(S, x)
    return 0


@jit_inner
def not_finite(S, x):
    """OUTPUTS_NOT_FINITE, with the largest state in magnitude in C_DETAIL (finite states
    whose derivatives or outputs are not: states of extreme magnitude)."""
    largest = 0
    for i in range(x.shape[0]):
        if abs(x[i]) > abs(x[largest]):
            largest = i
    S.cnt[C_DETAIL] = largest
    return OUTPUTS_NOT_FINITE


@jit
def state_outputs(A, W, y, S, x):
    """The outputs (S.outputs) at the states x."""
    status = take_states(A, y, S, x)
    if status != 0:
        return status
    return 0 if compute_outputs(A, W, y, 0.0, S.u, S.table, S.outputs) else not_finite(S, x)


@jit
def completed_step(A, W, y, S, x):
    """An integrator step of the master is done at states x: the frame angles follow the
    chords there."""
    status = take_states(A, y, S, x)
    if status != 0:
        return status
    nq = A.n_q
    prescribe(A, W, 0.0, S.u)  # the hub nodes where the inputs put them now
    update_phi_ref(A, W, positions(y, nq), frame_angles(y, nq))
    return 0


def gap_names(model):
    """The names of a model's event indicators: its parts' gaps, in the order
    :func:`event_indicators` writes them."""
    return [name for names in parts_of(model.arrays.config, "gap_names")
            for name in names(model)]


@jit
def event_indicators(A, W, y, S, x, out):
    """The event indicators (the parts' signed gaps) at the states x into ``out``."""
    status = take_states(A, y, S, x)
    if status != 0:
        return status
    nq = A.n_q
    accelerations(A, W, 0.0, positions(y, nq), velocities(y, nq), S.u, frame_angles(y, nq))
    part_gaps(A, W, out, 0)
    for i in range(out.shape[0]):
        if not np.isfinite(out[i]):
            return not_finite(S, x)
    return 0


@jit
def discrete_update(A, W, y, S, x):
    """An event at the states x: the parts' discrete records updated there."""
    status = take_states(A, y, S, x)
    if status != 0:
        return status
    nq = A.n_q
    q, v, phi = positions(y, nq), velocities(y, nq), frame_angles(y, nq)
    accelerations(A, W, 0.0, q, v, S.u, phi)
    part_updates(A, W, q, v, phi, 0.0, True)
    return 0


class ExchangeView:
    """Model Exchange on a simulation: the master's states (``states``, written by the
    master between calls) and time (``time[0]``) in; the state derivatives (into
    ``derivatives``) and the simulation's outputs out. Each call returns None, or the
    message saying what is not finite (nothing is taken then)."""

    def __init__(self, sim, states, derivatives, time, indicators=None):
        self.sim, self.states, self.time = sim, states, time
        self.state_names = state_names(sim.model)
        args = (sim.model.arrays, sim.work, sim.state, sim.record, states)
        scene = sim.model.scene
        #: the event indicators' values (``indicators``, one per gap_names entry)
        self.indicators = np.zeros(len(gap_names(sim.model))) if indicators is None \
            else indicators
        with compiling_for(f"{scene.name} (Model Exchange, {scene.bending})"):
            self._derivatives = entry_point(state_derivatives, *args, derivatives), \
                args + (derivatives,)
            self._outputs = entry_point(state_outputs, *args), args
            self._completed = entry_point(completed_step, *args), args
            # contact parts only: the others compile nothing for events
            self._indicators = (entry_point(event_indicators, *args, self.indicators),
                                args + (self.indicators,)) if self.indicators.shape[0] else None
            self._update = (entry_point(discrete_update, *args), args) \
                if parts_of(sim.model.arrays.config, "update") else None

    def derivatives(self):
        """dx/dt at the states."""
        return self._checked(*self._derivatives)

    def outputs(self):
        """The outputs at the states."""
        return self._checked(*self._outputs)

    def completed_step(self):
        """An integrator step of the master is done at the states (the beams' frame angles
        follow their chords there)."""
        return self._checked(*self._completed)

    def event_indicators(self):
        """The event indicators at the states (into ``indicators``)."""
        return None if self._indicators is None else self._checked(*self._indicators)

    def discrete_update(self):
        """An event at the states: the parts' discrete records updated."""
        return None if self._update is None else self._checked(*self._update)

    def _checked(self, call, args):
        status = call(*args)
        if status == 0:
            return None
        which = int(self.sim.record.cnt[C_DETAIL])
        if status == BAD_STATE:
            return (f"continuous state {self.state_names[which]} = {self.states[which]!r} is "
                    f"not finite; give finite states")
        if status == BAD_INPUT:
            return (f"input {self.sim.input_names[which]} is not finite at t = "
                    f"{self.time[0]:g}; give finite values")
        return (f"the derivatives or outputs at t = {self.time[0]:g} are not finite: the "
                f"states are far from any physical motion (the largest, "
                f"{self.state_names[which]} = {float(self.states[which])!r}); give states of "
                f"a physical motion")
