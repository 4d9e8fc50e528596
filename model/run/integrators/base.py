"""The integrator contract: what a method declares and what its compiled loop does.

An integrator advances a simulation's state over one input segment [t0, t1] (a
co-simulation step, an output interval) in one call into compiled code, and lands
exactly on t1. Each method is one module of this package: a small Python class
over one compiled loop, registered by name in :mod:`model.run.integrators`. The rules
for writing one (in the manner of scipy's ``OdeSolver``):

1. **Declare.** A subclass of :class:`Integrator` sets ``name`` (the
   ``solver.method`` value), ``loop`` (the compiled loop), ``options`` (the Solver
   settings besides dt it reads: they arrive as float attributes of the same
   name), ``stages`` (how many scratch vectors of the state's size its loop uses;
   :class:`~model.run.simulation.Simulation` allocates them as ``Work.stages`` before
   binding, and :meth:`Integrator.bind` refuses a smaller ``Work``), and its work
   counts ``evaluations_per_step`` and ``evaluations_per_segment`` (by which a
   segment's work is judged before it starts; the loop counts what it did).
2. **The loop.** ``loop(A, W, y, S, *data) -> status`` is compiled with ``jit``
   (``nogil``: it touches no Python object) and does a whole input segment: it
   starts with ``status = begin_chunk(A, W, y, S)`` (:mod:`model.run.segment`: the
   checks, the held inputs in ``S.u``, the undo buffer; a refusal is returned as
   is), advances the state y in place, and returns ``end_chunk(A, W, y, S,
   status, finished, steps, evaluations)`` (the outputs, the energy balance, the
   monitors, the undo on failure). A and W are the model's arrays and the work
   arrays (scratch in ``W.stages``; nothing is allocated: the loops compile
   without numba's runtime), S the segment (:class:`model.run.segment.Record`: the
   input coefficients ``S.u`` as polynomials in the time since the segment
   start, the record of the run). A fixed-step method takes the steps k0 .. k1 of
   ``chunk(S)`` of the segment's ``S.cnt[C_N]`` steps of h = ``S.rec[R_H]`` and is
   finished when k1 reaches them; an adaptive one (``adaptive = True``) chooses
   its own steps, at most ``S.cnt[C_CHUNK]`` per call, with its progress in
   ``S.rec[R_TAU]``. Whatever a method must carry from one chunk to the next
   lives in its data or in ``S.rec[R_CARRY0]``, ``S.rec[R_CARRY1]``; a later
   chunk must compute exactly what the same steps compute in one call. ``data``
   are the method's own arrays and settings, made once by :meth:`loop_data`. The
   loop reads and writes the state only through the views of
   :mod:`model.physics.layout` (positions, velocities, motion, frame_angles, the energy
   indices), and takes accelerations from :func:`derivative` or
   ``kernels.evaluate``: the physics has one implementation.
3. **One call per segment.** :meth:`run` is the whole hot path: one call of the
   compiled entry point that :meth:`bind` resolved for this model's argument
   types (a numba dispatcher would re-derive the types of some sixty arrays on
   every call), repeated only while it returns CONTINUE (long segments).
4. **Status.** The loop's integration gives OK (0) or a failure code:
   NOT_FINITE (the state became infinite or NaN), STEP_UNDERFLOW (an adaptive
   step collapsed), WORK_LIMIT (an adaptive method took solver.max_steps steps),
   or codes of its own between 2 and 16 (as ``genalpha.NEWTON_FAILED``); the
   segment adds its own (model.run.segment). It never raises. :meth:`failure` turns
   an integrator code into a message that says what went wrong and how to fix
   it. The segment restores the state of its start on any failure; a method that
   carries state of its own restores that itself, and :meth:`undo` does the same
   for a segment abandoned between chunks.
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
   (omega_max and the fastest damping rate by power iteration on M^-1 K and M^-1 C,
   :mod:`model.run.stability`).
7. **Register** the class in ``model.run.integrators._MODULES``: the registry imports
   a method's module only when the method is asked for, so a scene compiles only
   its own method.
"""
import math

from ...physics.compiled import entry_point, jit_inner
from ...physics.kernels import accelerations
from ...physics.layout import dissipated, input_work, positions, velocities
from ..stability import SAFETY, limits, stable_step

OK, NOT_FINITE, STEP_UNDERFLOW = 0, 1, 2
WORK_LIMIT = 4  # an adaptive loop took solver.max_steps steps short of the segment's end


@jit_inner
def derivative(A, W, tau, z, u, phi_ref, out):
    """out = d/dt of the motion z (q, qdot, input work, dissipated energy) at ``tau``
    into the segment, with the frames phi_ref: (qdot, qdd, input power, dissipated
    power). ``out`` is laid out like the state."""
    nq = A.n_q
    v = velocities(z, nq)
    p_in, p_diss = accelerations(A, W, tau, positions(z, nq), v, u, phi_ref)
    dq = positions(out, nq)
    dv = velocities(out, nq)
    for i in range(nq):
        dq[i] = v[i]
        dv[i] = W.acc[i]
    out[input_work(nq)] = p_in
    out[dissipated(nq)] = p_diss


class Integrator:
    """Base of every method (see the module docstring for the rules)."""
    name = ""
    #: the compiled loop: loop(A, W, y, S, *data) -> status (rule 2)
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
    def bind(self, model, work, y, segment):
        """Once per simulation: the automatic step if dt = 0, the method's loop data,
        and the compiled loop for this model's argument types (compiled, or loaded
        from the cache, on first use), with the segment data it works on."""
        if work.stages.shape[0] < self.stages or work.stages.shape[1] < y.shape[0]:
            raise ValueError(f"'{self.name}' needs {self.stages} stage vectors of the "
                             f"state's size {y.shape[0]}; the work arrays have "
                             f"{work.stages.shape}: make them with "
                             f"model.new_work(stages={self.stages})")
        if self.automatic:
            self.dt = self.automatic_step(model, work, y)
        self._data = self.loop_data(model, work, y, segment.u)
        self._model, self._work = model, work
        self._args = (model.arrays, work, y, segment, *self._data)
        self._loop = entry_point(type(self).loop, *self._args)
        self.reset()

    def loop_data(self, model, work, y, u):
        """The loop's arguments after the segment (rule 2): none by default."""
        return ()

    def automatic_step(self, model, work, y):
        """The step dt = 0 stands for: SAFETY x the stability limit of the vibrations and
        of the damping at the initial state."""
        return SAFETY * stable_step(self, *limits(model, work, y))

    @property
    def largest_step(self):
        """The longest internal step the method takes (dt; an adaptive method: its cap, 0
        for none), by which a segment's work is counted before it starts."""
        return self.dt

    # -- stepping ---------------------------------------------------------
    def run(self, segment=None):
        """One call of the compiled loop: the whole segment, or its next chunk (CONTINUE);
        ``segment``: another record of the bound one's types (a sampled run's)."""
        if segment is None:
            return self._loop(*self._args)
        A, W, y, _ = self._args[:4]
        return self._loop(A, W, y, segment, *self._data)

    def undo(self):
        """What the method carries, back to the start of a segment abandoned between chunks
        (the segment restores the state itself): nothing by default."""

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
