"""The integrator interface.

An integrator advances a simulation's state vector over one input segment
[t0, t1] (a co-simulation step, an output interval) in equal internal steps of
at most ``dt``, so that it lands exactly on t1. Each integrator is one file:
a small Python class over one compiled loop, so that a whole segment is one
call into compiled code.

``dt = 0`` asks for an automatic step, chosen when the integrator is bound to a
model: for explicit methods SAFETY times the stability limit at the initial
state (omega_max by power iteration on M^-1 K).
"""
import math

from ..compiled import entry_point
from ..stability import SAFETY, omega_max, stable_step

OK, NOT_FINITE, STEP_UNDERFLOW = 0, 1, 2


class Integrator:
    name = ""
    order = 0
    #: omega_max * dt must stay below this for the undamped linear test equation
    stability_bound = math.inf
    #: |lambda| * dt must stay below this for a real negative eigenvalue lambda
    real_stability_bound = math.inf
    #: force evaluations per internal step (plus the ones per segment, see below)
    evaluations_per_step = 1
    evaluations_per_segment = 0
    #: the solver settings (Solver fields) the method uses besides dt
    options = ()
    #: an error-controlled step (dt is then only a cap)
    adaptive = False

    def __init__(self, dt, **options):
        if not dt >= 0:
            raise ValueError(f"solver.dt = {dt!r} must be >= 0 (0: automatic)")
        self.dt = float(dt)
        self.automatic = self.dt == 0
        for name in self.options:
            setattr(self, name, float(options[name]))

    def automatic_step(self, model, work, y):
        """The step dt = 0 stands for."""
        omega = omega_max(model, work, y)
        return SAFETY * stable_step(self, omega, float(max(model.arrays.beam_damp)))

    def steps(self, duration):
        """Number of equal internal steps of at most dt that cover ``duration``."""
        return max(1, math.ceil(duration / self.dt * (1.0 - 1e-12)))

    #: the compiled loop: loop(A, W, y, n, h, u) -> status takes n steps of h
    loop = None

    def bind(self, model, work, y, u):
        """Resolve the compiled loop for this model's argument types once, and the
        automatic step if dt = 0."""
        if self.automatic:
            self.dt = self.automatic_step(model, work, y)
        self._loop = entry_point(type(self).loop, model.arrays, work, y, 1, 1.0, u)
        self._arrays = model.arrays
        self._work = work

    def advance(self, y, duration, u):
        """Advance state y (in place) by ``duration`` with input coefficients u;
        returns (status, internal steps taken, force evaluations)."""
        n = self.steps(duration)
        status = self._loop(self._arrays, self._work, y, n, duration / n, u)
        return status, n, n * self.evaluations_per_step + self.evaluations_per_segment

    def failure(self, status, start_time=None):
        """What went wrong, for a status other than OK (``start_time``: the time at
        the start of the failed segment, for messages that name when)."""
        return {NOT_FINITE: "the state became infinite or NaN",
                STEP_UNDERFLOW: "the adaptive step fell below 1e-12 of the step, so the "
                                "error could not be controlled"}[status]

    def reset(self):
        """Back to the start of a simulation."""

    def get_state(self):
        """What the integrator carries from one segment to the next (none for
        fixed-step methods); part of a saved simulation state."""
        return None

    def set_state(self, state):
        pass
