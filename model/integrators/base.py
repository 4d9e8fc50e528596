"""The integrator contract: what a method declares and what its compiled loop does.

An integrator advances a simulation's state over one input segment [t0, t1] (a
co-simulation step, an output interval) in one call into compiled code, and lands
exactly on t1. Each method is one module of this package: a small Python class
over one compiled loop, registered by name in :mod:`model.integrators`. The rules
for writing one (in the manner of scipy's ``OdeSolver``):

1. **Declare.** A subclass of :class:`Integrator` sets ``name`` (the
   ``solver.method`` value), ``loop`` (the compiled loop), ``options`` (the Solver
   settings besides dt it reads: they arrive as float attributes of the same
   name), ``stages`` (how many scratch vectors of the state's size its loop uses;
   :class:`~model.simulation.Simulation` allocates them as ``Work.stages`` before
   binding, and :meth:`Integrator.bind` refuses a smaller ``Work``), and its work
   counts ``evaluations_per_step`` and ``evaluations_per_segment``.
2. **The loop.** ``loop(A, W, y, n, h, u, *data) -> status`` advances the state y
   in place over the segment [0, n h] (time measured from its start), with the
   model's arrays A, the work arrays W (scratch in ``W.stages``; nothing is
   allocated: the loops compile without numba's runtime) and the input segment
   coefficients u. A fixed-step method takes n steps of h (:meth:`steps` chooses
   n); an adaptive one (``adaptive = True``) is called with n = 1 and chooses its
   own steps. ``data`` are the method's own arrays and settings, made once by
   :meth:`loop_data`. The loop reads and writes the state only through the views
   of :mod:`model.layout` (positions, velocities, motion, frame_angles, the
   energy indices), and takes accelerations from :func:`derivative` or
   ``kernels.evaluate``: the physics has one implementation.
3. **One call per segment.** :meth:`advance` is the whole hot path: one call of
   the compiled entry point that :meth:`bind` resolved for this model's argument
   types (a numba dispatcher would re-derive the types of some sixty arrays on
   every call), then :meth:`work_done`, which returns (internal steps, force
   evaluations) of the segment.
4. **Status.** The loop returns OK (0) or a failure code: NOT_FINITE (the state
   became infinite or NaN), STEP_UNDERFLOW (an adaptive step collapsed), or codes
   of its own above 2 (as ``genalpha.NEWTON_FAILED``). It never raises.
   :meth:`failure` turns a code into a message that says what went wrong and
   how to fix it. The simulation restores the state of the segment start on any
   failure; a method that carries state of its own restores that itself.
5. **Carried state.** What a method carries from one segment to the next (an
   adaptive step proposal, a pseudo-acceleration, a Jacobian) is reset by
   :meth:`reset`, returned by :meth:`get_state` as None or a tuple of floats,
   ints and numpy float arrays (copies), and taken back by :meth:`set_state`
   (None: reset), so that a restored simulation continues bit-identically.
6. **Stability.** ``stability_bound`` is the largest omega dt of a stable step
   on the undamped linear test equation (inf for an implicit method),
   ``real_stability_bound`` the largest |lambda| dt for a real negative
   eigenvalue (damping). ``dt = 0`` asks for :meth:`automatic_step`, chosen at
   bind time: by default SAFETY times the stability limit at the initial state
   (omega_max by power iteration on M^-1 K).
7. **Register** the class in ``model.integrators._MODULES``: the registry imports
   a method's module only when the method is asked for, so a scene compiles only
   its own method.
"""
import math

from ..compiled import entry_point, jit_inner
from ..kernels import evaluate
from ..layout import dissipated, input_work, positions, velocities
from ..stability import SAFETY, omega_max, stable_step

OK, NOT_FINITE, STEP_UNDERFLOW = 0, 1, 2
WORK_LIMIT = 4  # an adaptive loop took solver.max_steps steps short of the segment's end


@jit_inner
def derivative(A, W, tau, z, u, phi_ref, out):
    """out = d/dt of the motion z (q, qdot, input work, dissipated energy) at ``tau``
    into the segment, with the frames phi_ref: (qdot, qdd, input power, dissipated
    power). ``out`` is laid out like the state."""
    nf = A.n_free
    v = velocities(z, nf)
    p_in, p_diss, _ = evaluate(A, W, tau, positions(z, nf), v, u, phi_ref, False)
    dq = positions(out, nf)
    dv = velocities(out, nf)
    for i in range(2 * nf):
        dq[i] = v[i]
        dv[i] = W.acc[i]
    out[input_work(nf)] = p_in
    out[dissipated(nf)] = p_diss


class Integrator:
    """Base of every method (see the module docstring for the rules)."""
    name = ""
    #: the compiled loop: loop(A, W, y, n, h, u, *data) -> status (rule 2)
    loop = None
    #: the solver settings (Solver fields) the method uses besides dt
    options = ()
    #: scratch vectors of the state's size the loop uses (Work.stages rows)
    stages = 0
    #: force evaluations per internal step (plus the ones per segment)
    evaluations_per_step = 1
    evaluations_per_segment = 0
    #: an error-controlled step (dt is then only a cap)
    adaptive = False
    #: omega_max * dt must stay below this for the undamped linear test equation
    stability_bound = math.inf
    #: |lambda| * dt must stay below this for a real negative eigenvalue lambda
    real_stability_bound = math.inf

    def __init__(self, dt, **options):
        if not dt >= 0:
            raise ValueError(f"solver.dt = {dt!r} must be >= 0 (0: automatic)")
        self.dt = float(dt)
        self.automatic = self.dt == 0
        for name in self.options:
            setattr(self, name, float(options[name]))

    # -- binding to a model -----------------------------------------------
    def bind(self, model, work, y, u):
        """Once per simulation: the automatic step if dt = 0, the method's loop data,
        and the compiled loop for this model's argument types (compiled, or loaded
        from the cache, on first use)."""
        if work.stages.shape[0] < self.stages or work.stages.shape[1] < y.shape[0]:
            raise ValueError(f"'{self.name}' needs {self.stages} stage vectors of the "
                             f"state's size {y.shape[0]}; the work arrays have "
                             f"{work.stages.shape}: make them with "
                             f"model.new_work(stages={self.stages})")
        if self.automatic:
            self.dt = self.automatic_step(model, work, y)
        self._data = self.loop_data(model, work, y, u)
        self._loop = entry_point(type(self).loop, model.arrays, work, y, 1, 1.0, u, *self._data)
        self._arrays = model.arrays
        self._work = work
        self.reset()

    def loop_data(self, model, work, y, u):
        """The loop's arguments after u (rule 2): none by default."""
        return ()

    def automatic_step(self, model, work, y):
        """The step dt = 0 stands for."""
        omega = omega_max(model, work, y)
        return SAFETY * stable_step(self, omega, float(max(model.arrays.beam_damp)))

    # -- stepping ---------------------------------------------------------
    def steps(self, duration):
        """Number of equal internal steps of at most dt that cover ``duration`` (one
        call of the loop for an adaptive method)."""
        if self.adaptive:
            return 1
        return max(1, math.ceil(duration / self.dt * (1.0 - 1e-12)))

    def advance(self, y, duration, u):
        """Advance state y (in place) by ``duration`` with input coefficients u;
        returns (status, internal steps taken, force evaluations)."""
        n = self.steps(duration)
        status = self._loop(self._arrays, self._work, y, n, duration / n, u, *self._data)
        steps, evaluations = self.work_done(n)
        return status, steps, evaluations

    def work_done(self, n):
        """(internal steps, force evaluations) of the segment the loop just took, called
        with n."""
        return n, n * self.evaluations_per_step + self.evaluations_per_segment

    def failure(self, status, start_time=None):
        """What went wrong, for a status other than OK (``start_time``: the time at
        the start of the failed segment, for messages that name when)."""
        return {NOT_FINITE: "the state became infinite or NaN",
                STEP_UNDERFLOW: "the adaptive step fell below 1e-12 of the step, so the "
                                "error could not be controlled",
                WORK_LIMIT: f"the adaptive method took solver.max_steps = "
                            f"{getattr(self, 'max_steps', 0):.0f} steps (accepted and "
                            f"rejected) without reaching the end of the segment"}[status]

    # -- carried state ----------------------------------------------------
    def reset(self):
        """Back to the start of a simulation."""

    def get_state(self):
        """What the integrator carries from one segment to the next (None for
        fixed-step methods); part of a saved simulation state."""
        return None

    def set_state(self, state):
        """Take back what get_state returned."""
