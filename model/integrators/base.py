"""The integrator interface.

An integrator advances a simulation's state vector over one input segment
[t0, t1] (a co-simulation step, an output interval) in equal internal steps of
at most ``dt``, so that it lands exactly on t1. Each integrator is one file:
a small Python class over one compiled loop, so that a whole segment is one
call into compiled code.
"""
import math

from ..compiled import entry_point

OK, NOT_FINITE = 0, 1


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
    parameters = ("solver.dt",)

    def __init__(self, dt):
        if not dt > 0:
            raise ValueError(f"solver.dt = {dt!r} must be > 0")
        self.dt = float(dt)

    def steps(self, duration):
        """Number of equal internal steps of at most dt that cover ``duration``."""
        return max(1, math.ceil(duration / self.dt * (1.0 - 1e-12)))

    #: the compiled loop: loop(A, W, y, n, h, u) -> status takes n steps of h
    loop = None

    def bind(self, model, work, y, u):
        """Resolve the compiled loop for this model's argument types once."""
        self._loop = entry_point(type(self).loop, model.arrays, work, y, 1, 1.0, u)
        self._arrays = model.arrays
        self._work = work

    def advance(self, y, duration, u):
        """Advance state y (in place) by ``duration`` with input coefficients u;
        returns (status, internal steps taken)."""
        n = self.steps(duration)
        return self._loop(self._arrays, self._work, y, n, duration / n, u), n
