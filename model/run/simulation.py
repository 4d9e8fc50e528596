"""A running simulation of an assembled model: state, time, inputs, outputs.

:meth:`Simulation.advance` integrates one input segment (a co-simulation step,
an output interval) in one compiled call that also computes the outputs at its
end and checks that the integration stayed physical and accurate
(:mod:`model.run.segment`); this module turns what that call reports into results,
exceptions and messages:

- work: a segment that needs more than ``solver.max_steps`` internal steps, or
  more than ``solver.max_work`` force evaluations x degrees of freedom, is
  refused before it starts (:class:`WorkLimitError`);
- accuracy: the energy balance E - E0 - W_in + W_diss, relative to the largest
  energy seen (the energy scale), above ``solver.energy_tolerance`` makes the
  segment return a warning, once per run;
- validity: with the chord-frame bending measures (``five_point``, ``paper``, chosen
  explicitly: the default is ``corotational``) a largest transverse deflection in a
  beam's chord frame above CHORD_DEFLECTION_BOUND of its length, or an end tangent
  more than END_ANGLE_BOUND from its chord, makes the segment return a warning, once
  per run, pointing to ``bending = "corotational"``;
- divergence: above DIVERGENCE_FRACTION of the energy in play (the energy scale, or
  the energies at the segment's end if larger) the state is left where it was and
  :class:`DivergenceError` gives the cause and a stable step: the highest natural
  frequency's or the fastest damping's (joint friction near rest, model.stability).

The compiled call releases the GIL, so simulations in different threads run in
parallel. :meth:`Simulation.step` reports what a segment did as an :class:`Outcome`
and never raises for a model failure (the FMU maps it to a status);
:meth:`Simulation.advance` is the same call, raising.
"""
from __future__ import annotations

import functools
import math
import operator
from typing import NamedTuple

import numpy as np

from . import segment as seg
from ..assembly.network import Model
from ..physics.compiled import compiling_for, entry_point
from .integrators import NOT_FINITE, WORK_LIMIT, make_integrator
from ..physics.outputs import ENERGIES, compute_outputs, output_table
from .segment import (CHORD_DEFLECTION_BOUND, DIVERGENCE_FRACTION, END_ANGLE_BOUND,  # noqa: F401
                      ENERGY_FLOOR)
from .stability import joint_damping, limits, stable_step
from .state_format import StateFormatError, check_like


class DivergenceError(RuntimeError):
    """The integration blew up; the message gives the cause and a stable step."""


class WorkLimitError(ValueError):
    """A segment would take more internal steps than solver.max_steps (or more work than
    solver.max_work); the message gives the count and the fixes. Raised before any work
    is done."""


class Outcome(NamedTuple):
    """What a segment did (:meth:`Simulation.step`). ``status``: "ok", "warning" (kept,
    with the warning in ``message``), "refused" (nothing done) or "diverged" (undone);
    ``message``: what happened and how to fix it (None when ok); ``error``: the exception
    :meth:`Simulation.advance` raises for it (None when ok or warning); ``cause``: why it
    was refused or diverged, one of CAUSES."""
    status: str
    message: str | None = None
    error: Exception | None = None
    cause: str | None = None


#: the Outcome of a segment kept with nothing to say, the one a co-simulation step mostly
#: has: made once, and the warnings' messages built only for a status with a warning bit.
#: The Python around a 1 ms step of two_link (2 elements a beam, verlet) took 2.2 us of
#: its 8.9 us, 0.3 us since (Simulation.step against its compiled call alone, best of 5)
KEPT = Outcome("ok")
#: the warning bits of a segment's status, and the method that words each
WARNING_MESSAGES = ((seg.WARN_ENERGY, "_accuracy_warning"),
                    (seg.WARN_VALIDITY, "_validity_warning"))
WARNINGS = functools.reduce(operator.or_, (bit for bit, _ in WARNING_MESSAGES))

#: the causes of an Outcome: a start other than the simulation's time, a segment that
#: ends before it starts, inputs that are not finite, more work than the limits, a
#: blow-up (energy balance, non-finite values), a failure of the method (Newton, step
#: control)
CAUSES = ("wrong_time", "empty", "bad_input", "work", "diverged", "integration")
_CAUSES = {seg.WRONG_TIME: "wrong_time", seg.NOT_POSITIVE: "empty", seg.BAD_INPUT: "bad_input",
           seg.TOO_MUCH_WORK: "work", WORK_LIMIT: "work", seg.DIVERGED: "diverged",
           seg.OUTPUTS_NOT_FINITE: "diverged", NOT_FINITE: "diverged"}


class Simulation:
    """``method``, ``dt`` and ``options`` (rtol, atol, rho_inf) default to the scene's
    solver settings; dt = 0 chooses the step from the highest natural frequency and the
    fastest damping.
    ``inputs`` and ``outputs`` are arrays the simulation then uses as its own (the FMU
    shares them with its runtime); the run starts from the values ``inputs`` holds."""

    def __init__(self, model: Model, method=None, dt=None, inputs=None, outputs=None,
                 **options):
        self.model = model
        #: the model as assembled: a body's mass or inertia set during a run (set_body)
        #: runs on a copy of it, and reset() comes back to it
        self.base_model = model
        solver = model.scene.solver
        settings = {"rtol": solver.rtol, "atol": solver.atol, "rho_inf": solver.rho_inf,
                    "max_steps": solver.max_steps, **options}
        self.integrator = integ = make_integrator(method or solver.method,
                                                  solver.dt if dt is None else dt, **settings)
        # the scratch the method declares (its stage vectors), sized for this model
        self.work = model.new_work(stages=integ.stages)
        self.quantities, self.table = output_table(model)
        self.output_names = [q.name for q in self.quantities]
        self.output_index = {n: i for i, n in enumerate(self.output_names)}
        self.input_names = list(model.input_names)
        self.input_index = {n: i for i, n in enumerate(self.input_names)}
        self.outputs = _own(outputs, len(self.output_names), "outputs")
        self.inputs = _own(inputs, len(self.input_names), "inputs")
        initial = model.default_inputs() if inputs is None else inputs.copy()
        self.inputs[:] = initial
        # kinetic, elastic, gravity, total, input work, dissipated (outputs.ENERGIES)
        energies = [self.output_index[name] for name in ENERGIES]
        self.u = model.hold_coefficients(model.default_inputs())
        self.record = S = seg.new_record(model, self.u, self.inputs, self.outputs,
                                           self.table, energies)
        self.state = model.initial_state()
        # one typed entry point per kernel: every call then skips numba's dispatch
        with compiling_for(f"{model.scene.name} ({integ.name}, {model.scene.bending})"):
            integ.bind(model, self.work, self.state, S)
            seg.configure(S, integ, model)
            self._outputs = entry_point(compute_outputs, model.arrays, self.work, self.state,
                                        0.0, self.u, self.table, self.outputs)
        self.reset(inputs=initial)

    # -- the run's record (model.run.segment keeps it in arrays) ----------------------
    @property
    def time(self):
        return float(self.record.rec[seg.R_TIME])

    @time.setter
    def time(self, value):
        """Model Exchange: the master's time is the simulation's."""
        self.record.rec[seg.R_TIME] = value

    energy0 = property(lambda self: float(self.record.rec[seg.R_ENERGY0]))
    energy_scale = property(lambda self: float(self.record.rec[seg.R_SCALE]))
    #: largest chord-frame deflection of the run, relative to the beam's length
    max_chord_deflection = property(lambda self: float(self.record.rec[seg.R_CHORD]))
    #: largest angle of a beam's end tangent to its chord in the run [rad]
    max_end_angle = property(lambda self: float(self.record.rec[seg.R_TANGENT]))
    #: internal steps and force evaluations since the start of the run
    steps = property(lambda self: int(self.record.cnt[seg.C_STEPS]))
    evaluations = property(lambda self: int(self.record.cnt[seg.C_EVALS]))

    # -- state ------------------------------------------------------------
    def reset(self, inputs=None, start_time=None):
        """Back to the initial state; ``inputs`` are the input values at the start."""
        if self.model is not self.base_model:
            self._use(self.base_model)
        S = self.record
        S.rec[:] = 0.0
        S.cnt[:] = 0
        S.rec[seg.R_TIME] = self.model.scene.experiment.start_time if start_time is None \
            else start_time
        self.inputs[:] = self.model.default_inputs() if inputs is None else inputs
        self.state[:] = self.model.initial_state(self.inputs)
        self.integrator.reset()
        self.warnings = []  # the warnings of this run, each once tripped (re-arms here)
        self.model.hold_coefficients(self.inputs, self.u)
        self._restart()

    @property
    def n_continuous(self):
        """The number of continuous states (model.analysis.states.state_names): the motion
        part of the state vector, the coordinates, their rates and the two energies."""
        return 2 * self.model.arrays.n_q + 2

    @property
    def continuous_states(self):
        """The continuous states, a view into the state vector (Model Exchange's x)."""
        return self.state[:self.n_continuous]

    @continuous_states.setter
    def continuous_states(self, x):
        self.state[:self.n_continuous] = x

    def set_initial_state(self, q=None, v=None):
        """Start from other coordinates q and/or their rates v at the current time: the
        free-node positions (flat, x and y interleaved, in free-node order), then the
        elastic joints' motor angles (model.physics.layout)."""
        m = self.model
        if q is not None:
            self.state[m.slice_q] = q
        if v is not None:
            self.state[m.slice_v] = v
        self.state[m.index_input_work] = self.state[m.index_dissipated] = 0.0
        self._restart()

    def _restart(self):
        S = self.record
        self._update_outputs(0.0)
        S.rec[seg.R_ENERGY0] = self.outputs[self.output_index["energy.total"]]
        S.rec[seg.R_SCALE] = seg.energy_terms.py_func(S)[1]
        S.rec[seg.R_CHORD] = seg.chord_deflection.py_func(self.work, S)
        S.rec[seg.R_TANGENT] = seg.end_angle.py_func(self.work)

    def get_state(self):
        """Everything needed to continue bit-identically (see set_state): plain numbers,
        float arrays and the integrator's state, so that model.run.state_format can write it."""
        S = self.record
        return (self.time, self.state.copy(), self.inputs.copy(), self.steps,
                self.evaluations, self.energy0, self.energy_scale, self.max_chord_deflection,
                self.max_end_angle, int(S.cnt[seg.C_WARNED]), self.integrator.get_state(),
                self.body_values())

    def set_state(self, saved):
        """Continue from a state of get_state. Refused (StateFormatError, nothing changed)
        unless it has exactly get_state's structure and sizes, finite values, and gives
        finite outputs."""
        current = self.get_state()
        check_like(saved, current, "simulation state")
        if saved[3] < 0 or saved[4] < 0 or not 0 <= saved[9] <= seg.WARN_ALL:
            raise StateFormatError(f"wrong state: negative step or evaluation counts, or "
                                   f"unknown warnings ({saved[3]}, {saved[4]}, {saved[9]})")
        if not (np.all(saved[11][0::2] > 0) and np.all(saved[11][1::2] >= 0)):
            raise StateFormatError(f"wrong state: a body's mass is not positive or its "
                                   f"inertia negative ({list(saved[11])})")
        self._apply_state(saved)
        try:
            finite = self._update_outputs(0.0)
        except ArithmeticError:  # the compiled kernels divide by element lengths
            finite = False
        if not finite:
            self._apply_state(current)
            self._update_outputs(0.0)
            raise StateFormatError("the state gives infinite or NaN outputs (or beams of "
                                   "zero length)")

    def _apply_state(self, saved):
        (time, state, inputs, steps, evaluations, energy0, scale, chord, tangent, warned,
         integrator, bodies) = saved
        S = self.record
        S.rec[seg.R_TIME] = time
        self.state[:] = state
        self.inputs[:] = inputs
        S.cnt[seg.C_STEPS], S.cnt[seg.C_EVALS], S.cnt[seg.C_WARNED] = steps, evaluations, warned
        S.rec[seg.R_ENERGY0], S.rec[seg.R_SCALE], S.rec[seg.R_CHORD] = energy0, scale, chord
        S.rec[seg.R_TANGENT] = tangent
        self.warnings = []
        if not np.array_equal(bodies, self.body_values()):  # masses set during the run
            names = list(self.base_model.scene.bodies)
            self._use(self.base_model if np.array_equal(bodies, _values(self.base_model))
                      else self.base_model.with_bodies(
                          {n: (bodies[2 * k], bodies[2 * k + 1]) for k, n in enumerate(names)}))
        self.integrator.set_state(integrator)
        self.model.hold_coefficients(self.inputs, self.u)

    def set_input(self, name, value):
        try:
            self.inputs[self.input_index[name]] = value
        except KeyError:
            raise KeyError(f"'{name}' is not an input of this model; inputs: "
                           f"{', '.join(self.input_names) or 'none'}") from None

    # -- bodies: mass and inertia set during a run ------------------------------
    def body_values(self):
        """The bodies' masses and inertias now: [mass, inertia] per body, in scene order."""
        return _values(self.model)

    def set_body(self, name, mass=None, inertia=None):
        """Body ``name`` has another mass and/or moment of inertia from now on (between
        segments: a payload picked up or put down; None keeps a value). The exchange of
        matter is instantaneous, at the current positions:

        - an increase (an object at rest grasped) keeps the generalized momentum of the
          free coordinates, p = (M qdot)_free, with M the full inertia (node masses,
          bodies, rotors) and the nodes a hub moves keeping their velocities: qdot_free
          becomes M_new,ff^-1 (p - M_new,fp qdot_p). It is a perfectly inelastic impact:
          the kinetic energy it loses, 1/2 qdot^T (M_old - M_old M_new^-1 M_old) qdot
          without hub-driven nodes, is booked in ``energy.dissipated``, and the
          gravitational energy the object brings (its mass where the body is) in
          ``energy.input_work``, as energy the world hands over;
        - a decrease (an object released) keeps the velocities: the object leaves with
          them, and the kinetic and gravitational energy it carries away is booked in
          ``energy.input_work`` (negative: energy handed to the world);
        - one value up and the other down: the decrease first, then the increase.

        So the balance E - E0 - W_in + W_diss stays where it was, to round-off. The
        integrator starts afresh (its step control, carried accelerations and, with
        solver.dt = 0, its step: from the new inertia). ValueError for a mass that is
        not finite and positive or an inertia that is not finite and >= 0, KeyError
        for a body the scene does not have; nothing changes then."""
        bodies = self.model.scene.bodies
        if name not in bodies:
            raise KeyError(f"'{name}' is not a body of this model; bodies: "
                           f"{', '.join(bodies) or 'none'}")
        body = bodies[name]
        mass = body.mass if mass is None else float(mass)
        inertia = body.inertia if inertia is None else float(inertia)
        if not (0 < mass < math.inf and 0 <= inertia < math.inf):
            raise ValueError(f"body {name}: mass {mass!r} kg and inertia {inertia!r} kg.m2 "
                             f"refused: give a finite mass > 0 and a finite inertia >= 0; "
                             f"nothing changed")
        low = (min(mass, body.mass), min(inertia, body.inertia))
        if low != (body.mass, body.inertia):
            self._exchange_mass(name, low, keep_momentum=False)
        if low != (mass, inertia):
            self._exchange_mass(name, (mass, inertia), keep_momentum=True)

    def _exchange_mass(self, name, values, keep_momentum):
        """Body ``name`` takes ``values`` (mass, inertia), all of them up or all down
        (set_body); the energies booked."""
        m = self.model
        self._update_outputs(0.0)  # the evaluation at this state: node velocities, V
        kinetic, gravity = self.output("energy.kinetic"), self.output("energy.gravity")
        new = m.with_bodies({name: values})
        if keep_momentum:
            # the free nodes' velocities; an elastic joint's motor rate (a coordinate
            # after the nodes') keeps its own: its inertia is a constant diagonal entry
            nf = 2 * m.arrays.n_free
            v = self.work.v.ravel().copy()  # every node's velocity, hub-driven ones too
            M_old, M_new = self._inertia(m), self._inertia(new)
            p = M_old[:nf] @ v
            start = m.slice_v.start
            self.state[start:start + nf] = np.linalg.solve(M_new[:nf, :nf],
                                                           p - M_new[:nf, nf:] @ v[nf:])
        self._use(new)
        self._update_outputs(0.0)
        gained = self.output("energy.kinetic") - kinetic
        brought = self.output("energy.gravity") - gravity
        if keep_momentum:
            self.state[m.index_dissipated] -= gained
            self.state[m.index_input_work] += brought
        else:
            self.state[m.index_input_work] += gained + brought
        self._update_outputs(0.0)

    def _inertia(self, model):
        """The full inertia matrix (2 n_nodes square, x and y interleaved) of ``model``
        at the state of the last evaluation: M_n (x) I2 + V C V^T (the low-rank terms
        of bodies and rotors, model.physics.kernels.body_loads)."""
        M = np.kron(model.mass_matrix.toarray(), np.eye(2))
        C = model.arrays.iv_c
        if C.shape[0]:
            V = self.work.iv.reshape(C.shape[0], -1).T
            M += V @ C @ V.T
        return M

    def _use(self, model):
        """Run on ``model`` from now on (a model of other body masses: the same types):
        the integrator bound to it again (from a fresh start) and the segment's settings
        taken from it."""
        self.model = model
        with compiling_for(f"{model.scene.name} ({self.integrator.name}, "
                           f"{model.scene.bending})"):
            self.integrator.bind(model, self.work, self.state, self.record)
        seg.configure(self.record, self.integrator, model)

    # -- stepping ---------------------------------------------------------
    def step(self, t0, t1, coefficients=None):
        """Integrate the segment [t0, t1] (t0: the simulation's time) and say how it went,
        without raising for anything the model or its inputs cause: an :class:`Outcome`,
        ``ok`` or ``warning`` (the segment is kept: the time is t1), ``refused`` (nothing
        was done: a wrong start time, an empty segment, inputs that are not finite, more
        work than solver.max_steps or solver.max_work) or ``diverged`` (undone: the state
        is back at t0). The inputs are held over the segment (torques constant, hub angles
        extrapolated with their rate and acceleration) unless ``coefficients`` give the
        input polynomials of the segment. A KeyboardInterrupt between two chunks of a
        long segment undoes it and is raised."""
        if coefficients is None:  # held inputs: P_HOLD is 1 between calls
            return self._outcome(self._run(t0, t1), t0, t1)
        S = self.record
        if coefficients is not self.u:
            np.copyto(self.u, coefficients)  # the compiled loop is typed for self.u
        S.par[seg.P_HOLD] = 0.0
        try:
            status = self._run(t0, t1)
        finally:
            S.par[seg.P_HOLD] = 1.0
        return self._outcome(status, t0, t1)

    def sample(self, times, rows, progress=None):
        """Integrate from the simulation's time through each of ``times`` (increasing), the
        outputs at each into the row of ``rows`` (len(times) x outputs), the inputs held:
        the segments of :meth:`step`, run in compiled code from one to the next
        (model.run.segment, sampled runs), with ``progress(time)`` called between chunks.
        Returns (the :class:`Outcome` of the run: of its last segment, or of the one that
        failed, with the warnings of all; the number of rows done)."""
        S = self.record._replace(samples=np.ascontiguousarray(times, dtype=float), rows=rows)
        S.cnt[seg.C_SAMPLE] = S.cnt[seg.C_SAMPLE_WARN] = 0
        status = self._run(self.time, S.samples[0], S, progress)
        if progress is not None:
            progress(self.time)
        return self._outcome(status, S.rec[seg.R_START], S.rec[seg.R_END]), \
            int(S.cnt[seg.C_SAMPLE])

    def _outcome(self, status, t0, t1):
        """The Outcome of a compiled segment [t0, t1] that returned ``status``."""
        failure = status & seg.FAILURE
        if failure:
            error = self._refusal(failure, t0, t1)
            diverged = isinstance(error, DivergenceError)
            return Outcome("diverged" if diverged else "refused", str(error), error,
                           _CAUSES.get(failure, "integration"))
        warning = None
        if status & WARNINGS:
            try:
                warning = self._warning_text(status)
            except BaseException:
                self.undo()
                raise
        self.record.cnt[seg.C_OPEN] = 0  # kept: nothing to undo any more
        return KEPT if warning is None else Outcome("warning", warning)

    def advance(self, t_end, coefficients=None):
        """:meth:`step` from the simulation's time to ``t_end``, raising where it would
        say ``refused`` or ``diverged``: ValueError (bad segment or inputs), WorkLimitError
        or DivergenceError, the state left at the start of the segment. Returns the
        warnings the segment tripped (the first time the energy balance exceeds
        solver.energy_tolerance in this run, the first time a chord-frame measure is
        used beyond its validity; also kept in ``warnings``), else None."""
        outcome = self.step(self.time, t_end, coefficients)
        if outcome.error is not None:
            raise outcome.error
        return outcome.message

    def _run(self, start, end, segment=None, progress=None):
        """The compiled segment [start, end] (with ``segment``: the segments of a sampled
        run of that record): its status code (model.run.segment). A segment done stays
        open until step keeps it or it is undone; anything raised while it runs (a
        KeyboardInterrupt between two chunks) undoes it first."""
        S = self.record
        S.rec[seg.R_START] = start
        S.rec[seg.R_END] = end
        try:
            status = self.integrator.run(segment)
            while status == seg.CONTINUE:  # a long segment: signals are handled in between
                if progress is not None:
                    progress(self.time)
                status = self.integrator.run(segment)
        except BaseException:
            self.undo()
            raise
        return status

    def undo(self):
        """Take back an open segment, if any: one a KeyboardInterrupt or an error left
        between its start and step's verdict."""
        if seg.undo_segment(self.state, self.record):
            self._update_outputs(0.0)
            self.integrator.undo()

    def _refusal(self, failure, start, end):
        """The exception for a segment [start, end] the compiled call refused or undid
        (``failure``: status & model.run.segment.FAILURE), with the message that says why and
        what to fix."""
        S = self.record
        if failure == seg.BAD_INPUT:
            bad = [n for n, v in zip(self.input_names, self.inputs) if not math.isfinite(v)]
            return ValueError(f"input {', '.join(bad)} is not finite at t = {self.time:g}; "
                              f"give finite values")
        if failure == seg.NOT_POSITIVE:
            return ValueError(f"cannot advance from t = {self.time!r} to t = {end!r}")
        if failure == seg.WRONG_TIME:
            return ValueError(f"the segment starts at t = {start!r} s, but the simulation is "
                              f"at t = {self.time!r} s")
        if failure == seg.TOO_MUCH_WORK:
            return WorkLimitError(self._work_message(end))
        integ = self.integrator
        if failure == WORK_LIMIT:
            return WorkLimitError(
                f"the step from t = {self.time:.9g} s to t = {end:.9g} s was stopped "
                f"and undone: {integ.failure(failure)}. Fix: a shorter "
                f"communication step, looser solver.rtol and solver.atol, or a higher "
                f"solver.max_steps.")
        problem = {seg.OUTPUTS_NOT_FINITE: "the outputs became infinite or NaN",
                   seg.DIVERGED: f"the energy balance is off by {S.rec[seg.R_RESIDUAL]:.3g} J, "
                                 f"more than {DIVERGENCE_FRACTION:g} of the energy in play "
                                 f"({S.rec[seg.R_JUDGED]:.3g} J: the run's largest energy or "
                                 f"the energies at the step's end)",
                   NOT_FINITE: integ.failure(NOT_FINITE)}.get(failure)
        if problem is not None:
            return DivergenceError(self._divergence_message(problem, end))
        # the integrator knows what went wrong (Newton, step control)
        return DivergenceError(f"integration failed between t = {self.time:.6g} s and t = "
                               f"{end:.6g} s: {integ.failure(failure, start_time=self.time)}")

    def _warning_text(self, status):
        """The messages of the warning bits of a status (each also kept in ``warnings``),
        joined by newlines, or None."""
        tripped = [getattr(self, message)() for bit, message in WARNING_MESSAGES
                   if status & bit]
        self.warnings += tripped
        return "\n".join(tripped) if tripped else None

    def _work_message(self, t_end):
        S = self.record
        integ = self.integrator
        solver = self.model.scene.solver
        needed, step = S.rec[seg.R_NEEDED], S.par[seg.P_LARGEST if integ.adaptive else seg.P_DT]
        what = "at least " if integ.adaptive else ""
        where = f"the step from t = {self.time:.9g} s to t = {t_end:.9g} s"
        note = ""
        if integ.automatic and not integ.adaptive and math.isfinite(integ.stability_bound):
            # the automatic step: say what made it that short
            cause = self._limit_cause(integ, *limits(self.model, self.work, self.state))[0]
            note = f" (solver.dt = 0, the automatic step: {cause})"
        if needed > solver.max_steps:
            return (f"{where} needs {what}{needed:.3g} internal steps of {step:.3g} s{note}, "
                    f"more than solver.max_steps = {solver.max_steps}; refused before starting. "
                    f"Fix: a shorter communication step (at most {solver.max_steps * step:.3g} "
                    f"s), a larger solver.dt, or a higher solver.max_steps.")
        work, dof = S.rec[seg.R_WORK], int(S.par[seg.P_DOF])
        shortest = step * needed * solver.max_work / work
        return (f"{where} needs {what}{needed:.3g} internal steps of {step:.3g} s{note}, "
                f"{work:.3g} force evaluations x degrees of freedom ({dof} degrees of freedom), "
                f"more than solver.max_work = {solver.max_work:g}; refused before starting. "
                f"Fix: a shorter communication step (at most {shortest:.3g} s), fewer "
                f"elements, a larger solver.dt, or a higher solver.max_work.")

    def _update_outputs(self, tau, u=None):
        """Outputs at ``tau`` into the segment; returns whether they are all finite."""
        return self._outputs(self.model.arrays, self.work, self.state, tau,
                             self.u if u is None else u, self.table, self.outputs)

    def output(self, name):
        return self.outputs[self.output_index[name]]

    # -- energy and validity ---------------------------------------------------
    def energy_balance(self):
        """E - E0 - input work + dissipated energy: zero up to the integrator's error."""
        return float(seg.energy_terms.py_func(self.record)[0])

    def _accuracy_warning(self):
        """The watchdog's message (its bit says it tripped at this step)."""
        tolerance = self.model.scene.solver.energy_tolerance
        residual = self.record.rec[seg.R_ENERGY_OFF]  # when it tripped
        integ = self.integrator
        note = ""
        allowance = self.record.par[seg.P_LOSS_ALLOWANCE]
        if residual < 0 and allowance != 1.0:
            note = f" x {allowance:g} (the numerical damping of '{integ.name}')"
        if integ.adaptive:
            fix = (f"tighter solver.rtol and solver.atol (now {integ.rtol:g} and "
                   f"{integ.atol:g})")
        else:
            fix = (f"a smaller solver.dt (now {integ.dt:.3g} s), or solver.method = "
                   f"'dopri5' (error-controlled)")
            omega, rate = limits(self.model, self.work, self.state)
            limit = stable_step(integ, omega, rate)
            if integ.dt > limit:  # above the stability limit, the motion bounded all the same
                cause, other = self._limit_cause(integ, omega, rate)
                fix = (f"solver.dt <= {limit:.3g} s, the stability limit of '{integ.name}' "
                       f"({cause}), or {other}")
        # when it tripped, and the balance then (a sampled run goes on)
        return (f"accuracy warning at t = {self.record.rec[seg.R_ENERGY_AT]:.6g} s: the "
                f"energy balance "
                f"E - E0 - W_in + W_diss is off by {residual:.3g} J, "
                f"{abs(residual) / max(self.energy_scale, 1e-300):.2g} of the energy scale "
                f"{self.energy_scale:.3g} J, above solver.energy_tolerance = "
                f"{tolerance:g}{note}: "
                f"'{integ.name}' is too coarse for this motion and the outputs are "
                f"inaccurate. Fix: {fix}. (Warned once per run.)")

    def _validity_warning(self):
        """The validity monitor's message (its bit says it tripped at this step)."""
        bending = self.model.scene.bending
        beyond = []
        if self.max_end_angle > END_ANGLE_BOUND:
            beyond.append(f"an end tangent of a beam turns {self.max_end_angle:.3g} rad from "
                          f"its chord (above {END_ANGLE_BOUND:g})")
        if self.max_chord_deflection > CHORD_DEFLECTION_BOUND:
            beyond.append(f"a beam deflects by {self.max_chord_deflection:.3g} of its length "
                          f"from its chord (above {CHORD_DEFLECTION_BOUND:g})")
        return (f"validity warning at t = {self.record.rec[seg.R_VALIDITY_AT]:.6g} s: "
                f"{' and '.join(beyond)}, where "
                f"bending = '{bending}' (linear in the chord frame) is more than about 1 % "
                f"wrong in the flexural outputs, and refining the mesh does not help. Fix: "
                f"bending = 'corotational' (the default: no floor, right at every mesh). "
                f"(Warned once per run.)")

    def _divergence_message(self, problem, t_end):
        integ = self.integrator
        where = f"between t = {self.time:.6g} s and t = {t_end:.6g} s"
        inputs = self._inputs_text()
        if math.isinf(integ.stability_bound):
            return (f"integration diverged {where}: {problem}. The implicit '{integ.name}' has no "
                    f"stability limit, so the step of {integ.dt:.4g} s is too large for this "
                    f"motion, or the inputs{inputs} are unphysical. Fix: reduce solver.dt.")
        omega, rate = limits(self.model, self.work, self.state)
        if not (math.isfinite(omega) and omega > 0 and math.isfinite(rate)):
            # NaN: the forces at the start are not finite; 0: their response to small
            # displacements is lost in round-off (numbers of extreme magnitude)
            return (f"integration diverged {where}: {problem}; the stability limit cannot be "
                    f"estimated at the start of the step (omega_max = {omega:g}: the forces "
                    f"there do not respond measurably to small displacements). Fix: check "
                    f"the beams' length, mass, EI and EA and the inputs{inputs} for extreme "
                    f"values, or reduce solver.dt (now {integ.dt:.4g} s).")
        limit = stable_step(integ, omega, rate)
        if integ.adaptive:
            return (f"integration diverged {where}: {problem}. The error control of "
                    f"'{integ.name}' at rtol = {integ.rtol:g}, atol = {integ.atol:g} lets the "
                    f"stiff vibration modes (up to {omega:.4g} rad/s) gain energy: an error of "
                    f"rtol x the position is a large vibration energy at that frequency. Fix: "
                    f"tighten solver.rtol and solver.atol (e.g. 1e-6 and 1e-9), or use rk4 or "
                    f"genalpha, or check the inputs{inputs}.")
        cause, fix = self._limit_cause(integ, omega, rate)
        if integ.dt > limit:
            return (f"integration diverged {where}: {problem}. solver.dt = {integ.dt:.4g} s is "
                    f"above the stability limit of '{integ.name}' for this model: {cause}, so "
                    f"the largest stable step is about {limit:.3g} s. Fix: set solver.dt <= "
                    f"{limit:.3g}, or {fix}.")
        return (f"integration diverged {where}: {problem}, although solver.dt = "
                f"{integ.dt:.4g} s is below the stability limit {limit:.3g} s ({cause}). "
                f"Check the inputs{inputs} for unphysically large values, or reduce solver.dt.")

    def _limit_cause(self, integ, omega, rate):
        """(what sets the stability limit of a fixed-step method, what else fixes it): the
        highest natural frequency, or the fastest damping and where it comes from."""
        if not stable_step(integ, 0.0, rate) < stable_step(integ, omega):
            return (f"the highest natural frequency is {omega:.4g} rad/s",
                    "use fewer elements, a lower EA or less beam damping")
        top = joint_damping(self.model, self.work, self.state)[:1]
        if top and top[0][2] >= 0.5 * rate:
            name, viscosity, joint_rate = top[0]
            return (f"the damping at joint {name} decays at {joint_rate:.3g} 1/s: near rest "
                    f"its friction (friction_viscous + friction_coulomb / friction_rate) or "
                    f"damper acts as a viscous {viscosity:.3g} N m s/rad on its end tangents, "
                    f"whose inertia is only {viscosity / joint_rate:.3g} kg m2",
                    f"give {name} a rotor_inertia (the rotor's inertia slows that decay), a "
                    f"larger friction_rate, or use solver.method = 'dopri5' (adaptive) or "
                    f"'genalpha' (implicit)")
        return (f"the beams' damping decays at {rate:.3g} 1/s in the fastest mode",
                "use less beam damping, fewer elements, or solver.method = 'genalpha'")

    def _inputs_text(self):
        """' (now joint1.torque = 1e+200, ...)': the inputs' values, largest first, for a
        message that asks to check them; '' for a model without inputs."""
        if not self.input_names:
            return ""
        order = np.argsort(-np.abs(self.inputs))[:4]
        values = ", ".join(f"{self.input_names[k]} = {self.inputs[k]:.3g}" for k in order)
        more = ", ..." if len(self.input_names) > 4 else ""
        return f" (now {values}{more})"


def _values(model):
    """[mass, inertia] of each body of ``model``, in scene order."""
    return np.array([v for b in model.scene.bodies.values() for v in (b.mass, b.inertia)],
                    dtype=float)


def _own(array, n, what):
    """``array`` (float64, length n) to use as the simulation's own, or a new one."""
    if array is None:
        return np.zeros(n)
    if not (isinstance(array, np.ndarray) and array.dtype == np.float64 and array.shape == (n,)
            and array.flags.c_contiguous and array.flags.writeable):
        raise ValueError(f"{what}: a writable float64 array of {n} values is needed")
    return array


def simulate(model, t_end, method=None, dt=None, interval=1e-3, signals=None,
             progress=None, **options):
    """Run a model from its start to ``t_end``, sampling the outputs every
    ``interval``; returns (times, outputs (n_samples x n_outputs), simulation).
    ``signals`` is an :class:`~model.scene.inputs.InputSignals` (None: inputs at rest)."""
    sim = Simulation(model, method=method, dt=dt, **options)
    t0 = sim.time
    # the samples co-simulation masters use (FMPy): t0 + k interval, then t_end
    samples = t0 + interval * np.arange(int(math.floor((t_end - t0) / interval + 1e-9)) + 1)
    if math.isclose(samples[-1], t_end, rel_tol=1e-9, abs_tol=1e-12):
        samples[-1] = t_end
    else:
        samples = np.append(samples, t_end)
    if signals is None:  # the samples in compiled code, without Python between them
        rows = np.empty((len(samples), len(sim.output_names)))
        rows[0] = sim.outputs
        if len(samples) > 1:
            outcome, _ = sim.sample(samples[1:], rows[1:], progress)
            if outcome.error is not None:
                raise outcome.error
        return samples, rows, sim
    sim.reset(signals.values_at(t0, sim.input_names), start_time=t0)
    times, rows = [t0], [sim.outputs.copy()]
    for ta, tb, sample in signals.segments(samples):
        sim.advance(tb, signals.coefficients(ta, tb, sim))
        if sample:
            times.append(tb)
            rows.append(sim.outputs.copy())
        if progress is not None:
            progress(tb)
    return np.array(times), np.array(rows), sim
