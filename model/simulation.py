"""A running simulation of an assembled model: state, time, inputs, outputs.

:meth:`Simulation.advance` integrates one input segment (a co-simulation step,
an output interval) in one call into compiled code, then computes the outputs
at its end and checks that the integration stayed physical and accurate:

- work: a segment that needs more than ``solver.max_steps`` internal steps is
  refused before it starts (:class:`WorkLimitError`);
- accuracy: the energy balance E - E0 - W_in + W_diss, relative to the largest
  energy seen (the energy scale), above ``solver.energy_tolerance`` makes the
  segment return a warning, once per run;
- validity: with the chord-frame bending measures (``five_point``, ``paper``) a
  largest transverse deflection in a beam's chord frame above
  CHORD_DEFLECTION_BOUND of its length makes the segment return a warning, once
  per run, pointing to ``bending = "exact"``;
- divergence: above DIVERGENCE_FRACTION of the energy scale the state is left
  where it was and :class:`DivergenceError` gives the cause and a stable step.
"""
from __future__ import annotations

import math

import numpy as np

from .assembly import Model
from .compiled import entry_point
from .integrators import NOT_FINITE, OK, WORK_LIMIT, make_integrator
from .outputs import ENERGIES, compute_outputs, output_table
from .stability import omega_max, stable_step
from .state_format import StateFormatError, check_like

#: the energy balance may not exceed this fraction of the energy scale: an unstable
#: explicit step makes it grow without bound, a stable one keeps it at the
#: integrator's error. Measured (python benchmarks/energy_watchdog.py): below 5e-3 on
#: the shipped scenes and the README's settings; 0.049 (warned) on two_link_torque
#: with a 1e4 N.m torque step on joint1 for 0.05 s at the default RK4 step, 0.10
#: after 0.2 s; 0.37 (diverged) with 1e4 N.m on both joints for 0.2 s.
DIVERGENCE_FRACTION = 0.2
#: residuals below this are never judged [J]: when a run starts from rest its energy
#: scale is tiny (1e-23 J in the first milliseconds of spin_up) and any round-off
#: would be a large fraction of it
ENERGY_FLOOR = 1e-9
#: the generalized-alpha method damps the modes it does not resolve by design (the
#: more, the lower rho_inf): it may lose this many times solver.energy_tolerance of
#: the energy scale before the watchdog warns; gains are judged like any method's.
#: Measured: two_link_torque with the benchmark torques at 1 ms loses 0.041 of the
#: scale at rho_inf = 0, 0.012 at 0.5, 0.003 at 0.8 (the default).
DISSIPATIVE_ALLOWANCE = 5.0
#: the chord-frame bending measures linearise the bending of a beam about its chord:
#: their error grows with the transverse deflection in the chord frame (largest |Y|
#: over the beam's nodes, relative to its length). Measured (python
#: benchmarks/bending.py, five_point at 32 elements against the elastica): the tip
#: deflection is 1 % wrong at a chord-frame deflection of 0.050 (cantilever under its
#: weight) and 0.090 (under a tip force); above this bound a run warns
CHORD_DEFLECTION_BOUND = 0.05


class DivergenceError(RuntimeError):
    """The integration blew up; the message gives the cause and a stable step."""


class WorkLimitError(ValueError):
    """A segment would take more internal steps than solver.max_steps; the message gives
    the count and the fixes. Raised before any work is done."""


class Simulation:
    """``method``, ``dt`` and ``options`` (rtol, atol, rho_inf) default to the scene's
    solver settings; dt = 0 chooses the step from the highest natural frequency."""

    def __init__(self, model: Model, method=None, dt=None, **options):
        self.model = model
        solver = model.scene.solver
        settings = {"rtol": solver.rtol, "atol": solver.atol, "rho_inf": solver.rho_inf,
                    "max_steps": solver.max_steps, **options}
        self.integrator = make_integrator(method or solver.method,
                                          solver.dt if dt is None else dt, **settings)
        # the scratch the method declares (its stage vectors), sized for this model
        self.work = model.new_work(stages=self.integrator.stages)
        self.quantities, self.table = output_table(model)
        self.output_names = [q.name for q in self.quantities]
        self.output_index = {n: i for i, n in enumerate(self.output_names)}
        self.input_names = list(model.input_names)
        self.input_index = {n: i for i, n in enumerate(self.input_names)}
        self.outputs = np.zeros(len(self.output_names))
        # kinetic, elastic, gravity, total, input work, dissipated (outputs.ENERGIES)
        self._energies = np.array([self.output_index[name] for name in ENERGIES])
        self.u = model.hold_coefficients(model.default_inputs())
        # 1 / length of each beam node's beam: the chord-frame deflections W.Y relative
        A = model.arrays
        self._chord_measure = A.chord_floor  # the measure has a chord-frame floor (schema.py)
        self._inverse_length = np.repeat(1.0 / A.beam_L, np.diff(A.beam_off))
        self.state = model.initial_state()
        # one typed entry point per kernel: every call then skips numba's dispatch
        self.integrator.bind(model, self.work, self.state, self.u)
        self._outputs = entry_point(compute_outputs, model.arrays, self.work, self.state, 0.0,
                                    self.u, self.table, self.outputs)
        self.reset()

    # -- state ------------------------------------------------------------
    def reset(self, inputs=None, start_time=None):
        """Back to the initial state; ``inputs`` are the input values at the start."""
        self.time = self.model.scene.experiment.start_time if start_time is None else start_time
        self.inputs = self.model.default_inputs() if inputs is None else \
            np.array(inputs, dtype=float)
        self.state[:] = self.model.initial_state(self.inputs)
        self.integrator.reset()
        self.steps = 0
        self.evaluations = 0
        self.warnings = []  # the warnings of this run, each once tripped (re-arms here)
        self._warned = set()
        self.model.hold_coefficients(self.inputs, self.u)
        self._restart()

    def set_initial_state(self, q=None, v=None):
        """Start from other free-node positions q and/or velocities v (flat, x and y
        interleaved, in free-node order) at the current time."""
        m = self.model
        if q is not None:
            self.state[m.slice_q] = q
        if v is not None:
            self.state[m.slice_v] = v
        self.state[m.index_input_work] = self.state[m.index_dissipated] = 0.0
        self._restart()

    def _restart(self):
        self._update_outputs(0.0)
        self.energy0 = self.outputs[self.output_index["energy.total"]]
        self.energy_scale = self._energy_scale()
        self.max_chord_deflection = self._chord_deflection()

    def get_state(self):
        """Everything needed to continue bit-identically (see set_state): plain numbers,
        float arrays and the integrator's state, so that model.state_format can write it."""
        return (self.time, self.state.copy(), self.inputs.copy(), self.steps,
                self.evaluations, self.energy0, self.energy_scale, self.integrator.get_state())

    def set_state(self, saved):
        """Continue from a state of get_state. Refused (StateFormatError, nothing changed)
        unless it has exactly get_state's structure and sizes, finite values, and gives
        finite outputs."""
        current = self.get_state()
        check_like(saved, current, "simulation state")
        if saved[3] < 0 or saved[4] < 0:
            raise StateFormatError(f"wrong state: negative step or evaluation counts "
                                   f"({saved[3]}, {saved[4]})")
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
        time, state, inputs, steps, evaluations, energy0, scale, integrator = saved
        self.time = float(time)
        self.state[:] = state
        self.inputs[:] = inputs
        self.steps, self.evaluations = int(steps), int(evaluations)
        self.energy0, self.energy_scale = float(energy0), float(scale)
        self.integrator.set_state(integrator)
        self.model.hold_coefficients(self.inputs, self.u)

    def set_input(self, name, value):
        try:
            self.inputs[self.input_index[name]] = value
        except KeyError:
            raise KeyError(f"'{name}' is not an input of this model; inputs: "
                           f"{', '.join(self.input_names) or 'none'}") from None

    # -- stepping ---------------------------------------------------------
    def advance(self, t_end, coefficients=None):
        """Integrate to ``t_end``. The inputs are held over the segment (torques
        constant, hub angles extrapolated with their rate and acceleration) unless
        ``coefficients`` give the input polynomials of the segment. Returns the
        accuracy warning the first time the energy balance exceeds
        solver.energy_tolerance in this run (also kept in ``warnings``), else None."""
        duration = t_end - self.time
        if not duration > 0:
            raise ValueError(f"cannot advance from t = {self.time!r} to t = {t_end!r}")
        if self.input_names and not all(map(math.isfinite, self.inputs.tolist())):
            bad = [n for n, v in zip(self.input_names, self.inputs) if not math.isfinite(v)]
            raise ValueError(f"input {', '.join(bad)} is not finite at t = {self.time:g}; "
                             f"give finite values")
        self._check_work(duration, t_end)
        if coefficients is None:
            self.model.hold_coefficients(self.inputs, self.u)
        elif coefficients is not self.u:
            np.copyto(self.u, coefficients)  # the compiled loop is typed for self.u
        u = self.u
        before = self.state.copy()
        status, n, evaluations = self.integrator.advance(self.state, duration, u)
        problem = None
        if status == OK:
            problem = self._energy_problem(self._update_outputs(duration, u))
        elif status == NOT_FINITE:
            problem = self.integrator.failure(status)
        if status != OK or problem is not None:
            # back to the start of the segment first: the stability limit in the
            # message is estimated there, not at the state that blew up
            self.state[:] = before
            self._update_outputs(0.0, u)
            if status == WORK_LIMIT:
                raise WorkLimitError(
                    f"the step from t = {self.time:.9g} s to t = {t_end:.9g} s was stopped "
                    f"and undone: {self.integrator.failure(status)}. Fix: a shorter "
                    f"communication step, looser solver.rtol and solver.atol, or a higher "
                    f"solver.max_steps.")
            if problem is not None:
                message = self._divergence_message(problem, t_end)
            else:  # the integrator knows what went wrong (Newton, step control)
                message = (f"integration failed between t = {self.time:.6g} s and t = "
                           f"{t_end:.6g} s: "
                           f"{self.integrator.failure(status, start_time=self.time)}")
            raise DivergenceError(message)
        self.steps += n
        self.evaluations += evaluations
        self.time = t_end
        self.max_chord_deflection = max(self.max_chord_deflection, self._chord_deflection())
        tripped = [w for w in (self._accuracy_warning(), self._validity_warning()) if w]
        return "\n".join(tripped) if tripped else None

    def _check_work(self, duration, t_end):
        """WorkLimitError if the segment needs more than solver.max_steps internal steps:
        counted for fixed steps, a lower bound (the step cap) for the adaptive method."""
        integ = self.integrator
        limit = self.model.scene.solver.max_steps
        step = getattr(integ, "largest_step", 0.0) if integ.adaptive else integ.dt
        if not 0 < step < math.inf:
            return  # an adaptive method without a step cap: nothing to count by
        ratio = duration / step
        needed = integ.steps(duration) if not integ.adaptive and ratio <= 2 * limit else ratio
        if needed <= limit:
            return
        what = "at least " if integ.adaptive else ""
        raise WorkLimitError(
            f"the step from t = {self.time:.9g} s to t = {t_end:.9g} s needs {what}"
            f"{needed:.3g} internal steps of {step:.3g} s, more than solver.max_steps = "
            f"{limit}; refused before starting. Fix: a shorter communication step "
            f"(at most {limit * step:.3g} s), a larger solver.dt, or a higher "
            f"solver.max_steps.")

    def _update_outputs(self, tau, u=None):
        """Outputs at ``tau`` into the segment; returns whether they are all finite."""
        return self._outputs(self.model.arrays, self.work, self.state, tau,
                             self.u if u is None else u, self.table, self.outputs)

    def output(self, name):
        return self.outputs[self.output_index[name]]

    # -- divergence -------------------------------------------------------
    def _energy_scale(self):
        kinetic, elastic, gravity, _, work, dissipated = self.outputs[self._energies].tolist()
        return abs(kinetic) + abs(elastic) + abs(gravity) + abs(work) + abs(dissipated)

    def energy_balance(self):
        """E - E0 - input work + dissipated energy: zero up to the integrator's error."""
        _, _, _, total, work, dissipated = self.outputs[self._energies].tolist()
        return total - self.energy0 - work + dissipated

    def _energy_problem(self, finite):
        """Why the outputs just computed are unphysical, or None; if they are fine,
        the largest energy seen (the scale the balance is judged against) follows."""
        if not finite:
            return "the outputs became infinite or NaN"
        scale = max(self.energy_scale, self._energy_scale())
        residual = abs(self.energy_balance())
        if residual > DIVERGENCE_FRACTION * scale + ENERGY_FLOOR:
            return (f"the energy balance is off by {residual:.3g} J "
                    f"(energy scale {self.energy_scale:.3g} J)")
        self.energy_scale = scale
        return None

    def _accuracy_warning(self):
        """The watchdog: a message the first time in a run that the energy balance
        exceeds solver.energy_tolerance of the energy scale, else None."""
        if "energy" in self._warned:
            return None
        tolerance = self.model.scene.solver.energy_tolerance
        residual = self.energy_balance()
        allowed = tolerance * self.energy_scale
        integ = self.integrator
        dissipative = getattr(integ, "rho_inf", 1.0) < 1.0
        note = ""
        if residual < 0 and dissipative:
            allowed *= DISSIPATIVE_ALLOWANCE
            note = f" x {DISSIPATIVE_ALLOWANCE:g} (the numerical damping of '{integ.name}')"
        if abs(residual) <= allowed + ENERGY_FLOOR:
            return None
        if integ.adaptive:
            fix = (f"tighter solver.rtol and solver.atol (now {integ.rtol:g} and "
                   f"{integ.atol:g})")
        else:
            fix = (f"a smaller solver.dt (now {integ.dt:.3g} s), or solver.method = "
                   f"'dopri5' (error-controlled)")
        message = (f"accuracy warning at t = {self.time:.6g} s: the energy balance "
                   f"E - E0 - W_in + W_diss is off by {residual:.3g} J, "
                   f"{abs(residual) / self.energy_scale:.2g} of the energy scale "
                   f"{self.energy_scale:.3g} J, above solver.energy_tolerance = "
                   f"{tolerance:g}{note}: "
                   f"'{integ.name}' is too coarse for this motion and the outputs are "
                   f"inaccurate. Fix: {fix}. (Warned once per run.)")
        return self._warn("energy", message)

    def _chord_deflection(self):
        """Largest transverse deflection of a beam node in its beam's chord frame,
        relative to the beam's length, at the state the outputs were last computed."""
        return float(np.max(np.abs(self.work.Y) * self._inverse_length))

    def _validity_warning(self):
        """A message the first time in a run that a chord-frame bending measure is used
        beyond CHORD_DEFLECTION_BOUND, else None."""
        if (not self._chord_measure or "validity" in self._warned
                or self.max_chord_deflection <= CHORD_DEFLECTION_BOUND):
            return None
        bending = self.model.scene.bending
        message = (f"validity warning at t = {self.time:.6g} s: a beam deflects by "
                   f"{self.max_chord_deflection:.3g} of its length from its chord, above "
                   f"{CHORD_DEFLECTION_BOUND:g}, where bending = '{bending}' (linear in "
                   f"the chord frame) is more than about 1 % wrong and refining the mesh "
                   f"does not help. Fix: bending = 'exact' (geometrically exact "
                   f"turning angles). (Warned once per run.)")
        return self._warn("validity", message)

    def _warn(self, kind, message):
        """Record a warning of ``kind`` (given at most once per run) and return it."""
        self._warned.add(kind)
        self.warnings.append(message)
        return message

    def _divergence_message(self, problem, t_end):
        integ = self.integrator
        where = f"between t = {self.time:.6g} s and t = {t_end:.6g} s"
        if math.isinf(integ.stability_bound):
            return (f"integration diverged {where}: {problem}. The implicit '{integ.name}' has no "
                    f"stability limit, so the step of {integ.dt:.4g} s is too large for this "
                    f"motion, or the inputs are unphysical. Fix: reduce solver.dt.")
        omega = omega_max(self.model, self.work, self.state)
        if not (math.isfinite(omega) and omega > 0):
            # NaN: the forces at the start are not finite; 0: their response to small
            # displacements is lost in round-off (numbers of extreme magnitude)
            return (f"integration diverged {where}: {problem}; the stability limit cannot be "
                    f"estimated at the start of the step (omega_max = {omega:g}: the forces "
                    f"there do not respond measurably to small displacements). Fix: check "
                    f"the beams' length, mass, EI and EA and the inputs for extreme values, "
                    f"or reduce solver.dt (now {integ.dt:.4g} s).")
        limit = stable_step(integ, omega, float(np.max(self.model.arrays.beam_damp)))
        if integ.adaptive:
            return (f"integration diverged {where}: {problem}. The error control of "
                    f"'{integ.name}' at rtol = {integ.rtol:g}, atol = {integ.atol:g} lets the "
                    f"stiff vibration modes (up to {omega:.4g} rad/s) gain energy: an error of "
                    f"rtol x the position is a large vibration energy at that frequency. Fix: "
                    f"tighten solver.rtol and solver.atol (e.g. 1e-6 and 1e-9), or use rk4 or "
                    f"genalpha.")
        if integ.dt > limit:
            return (f"integration diverged {where}: {problem}. solver.dt = {integ.dt:.4g} s is "
                    f"above the stability limit of '{integ.name}' for this model: the highest "
                    f"natural frequency is {omega:.4g} rad/s, so the largest stable step is "
                    f"about {limit:.3g} s. Fix: set solver.dt <= {limit:.3g}, or use fewer "
                    f"elements, a lower EA or less beam damping.")
        return (f"integration diverged {where}: {problem}, although solver.dt = "
                f"{integ.dt:.4g} s is below the stability limit {limit:.3g} s "
                f"(omega_max = {omega:.4g} rad/s). Check the inputs (torques, hub motion) for "
                f"unphysically large values, or reduce solver.dt.")


def simulate(model, t_end, method=None, dt=None, interval=1e-3, signals=None,
             progress=None, **options):
    """Run a model from its start to ``t_end``, sampling the outputs every
    ``interval``; returns (times, outputs (n_samples x n_outputs), simulation).
    ``signals`` is an :class:`~model.inputs.InputSignals` (None: inputs at rest)."""
    sim = Simulation(model, method=method, dt=dt, **options)
    t0 = sim.time
    # the samples co-simulation masters use (FMPy): t0 + k interval, then t_end
    samples = t0 + interval * np.arange(int(math.floor((t_end - t0) / interval + 1e-9)) + 1)
    if math.isclose(samples[-1], t_end, rel_tol=1e-9, abs_tol=1e-12):
        samples[-1] = t_end
    else:
        samples = np.append(samples, t_end)
    if signals is not None:
        sim.reset(signals.values_at(t0, sim.input_names), start_time=t0)
    times, rows = [t0], [sim.outputs.copy()]
    segments = signals.segments(samples) if signals is not None else \
        ((a, b, True) for a, b in zip(samples[:-1], samples[1:]))
    for ta, tb, sample in segments:
        sim.advance(tb, signals.coefficients(ta, tb, sim) if signals is not None else None)
        if sample:
            times.append(tb)
            rows.append(sim.outputs.copy())
        if progress is not None:
            progress(tb)
    return np.array(times), np.array(rows), sim
