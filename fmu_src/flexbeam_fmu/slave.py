"""The FMU slave of a flexbeam scene: a plain class behind the calls the project's runtime
(fmu_src/runtime) makes. No physics here, and no FMI state machine (the runtime has it).

scene (``flexbeam_scene.toml`` in the FMU resources) -> ``model.assemble`` ->
``model.Simulation`` -> FMU variables. The model package is the one the FMU carries,
imported under a name of its own (:mod:`loader`); the slave uses only what the
package's door (``model/__init__.py``) exports. Value references follow the variable table of
:mod:`description`: outputs first (vr == index into the outputs), then inputs, then
parameters.

What the runtime shares and calls (one instance per FMU instance):

- :meth:`layout`: float64 buffers the runtime reads and writes without calling
  Python: the outputs, the inputs and the Real parameters, the same arrays for the
  slave's life; a letter per value reference saying what it is; the names; the log
  categories;
- the life cycle: :meth:`setup`, :meth:`exit_initialization` (parameters applied: the
  scene rebuilt if they differ from its defaults), :meth:`step`, :meth:`reset`;
- the tunable parameters (the bodies' masses and inertias) the runtime wrote while the
  FMU runs: :meth:`tune`; Model Exchange's events: :meth:`update_discrete`;
- the non-Real parameters: :meth:`get_integer` and the like; the FMU state:
  :meth:`save_state`, :meth:`restore_state`, :meth:`check_state_bytes`.

Every method the runtime calls takes the name of the FMI function it serves first
(``"fmi2DoStep"``, ``"fmi3GetFloat64"``, ...): its messages name that call. Each call
returns an FMI status (OK .. FATAL; with INTERRUPTED added when a
KeyboardInterrupt stopped it, which the runtime raises again in the host once the
call is over) and leaves its messages, (status, category, text), in ``messages``
for the runtime to log. A call never raises: any exception, BaseException included,
becomes fmi2Error with its message, and leaves the instance as it was before the call
(an interrupted step is undone like any refused step).
"""
import functools
import hashlib
import json
import math
from typing import TYPE_CHECKING

import numpy as np

from . import description
from .description import variables
from .loader import assembled, import_model, runtime_setting, take_notes

if TYPE_CHECKING:  # the package this slave drives, as the FMU imports it (loader.py)
    import model  # noqa: F401

SCENE_FILE = "flexbeam_scene.toml"
OK, WARNING, DISCARD, ERROR, FATAL = range(5)
INTERRUPTED = 0x100  # added to a status: a KeyboardInterrupt to raise again in the host
LOG_CATEGORIES = {
    "logStatusWarning": "Log messages with fmi2Warning status.",
    "logStatusDiscard": "Log messages with fmi2Discard status.",
    "logStatusError": "Log messages with fmi2Error status.",
    "logStatusFatal": "Log messages with fmi2Fatal status.",
    "logAll": "Log all messages.",
}
_CATEGORY = {WARNING: "logStatusWarning", DISCARD: "logStatusDiscard", ERROR: "logStatusError",
             FATAL: "logStatusFatal"}


def build_settings(resources):
    """The parameters build_fmu.py --set fixed in the FMU (flexbeam_runtime.cfg lines
    ``scene.set=<JSON object>``), {name: value}."""
    return json.loads(runtime_setting(resources, "scene.set", "{}"))


def _differs(value, default):
    """A parameter value is applied only if it is not its default (nor the default as
    written with 16 digits, in case a master copies start values from an old XML)."""
    if isinstance(default, float):
        return not (value == default or value == float(f"{default:.16g}"))
    return value != default


def call(method):
    """A runtime entry point, ``method(self, call, *args)`` with ``call`` the FMI function
    it serves: whatever it raises is logged as an error of that call, an open simulation
    segment is undone, and a KeyboardInterrupt is passed back to the host (INTERRUPTED)."""
    @functools.wraps(method)
    def entry(self, call, *args):
        try:
            return method(self, call, *args)
        except BaseException as exc:  # the instance must stay usable whatever happened
            self.sim.undo()
            interrupted = isinstance(exc, KeyboardInterrupt)
            what = "interrupted (KeyboardInterrupt); nothing changed" if interrupted else \
                f"failed: {type(exc).__name__}: {exc}"
            self.log(ERROR, f"{call} {what}")
            return ERROR | (INTERRUPTED if interrupted else 0)
    return entry


def _set_state_call(call):
    """The function that restores an FMU state, in the FMI version of ``call``."""
    return "fmi3SetFMUState" if call.startswith("fmi3") else "fmi2SetFMUstate"


class Slave:
    """``interface``: "cs" (co-simulation: step) or "me" (Model Exchange: the master's
    integrator sets the states and asks for their derivatives)."""

    def __init__(self, resources, instance_name, interface="cs"):
        self.messages = []
        self.instance_name = instance_name
        self.interface = interface
        #: the model package the FMU carries (``model`` under a name of its own)
        self.package = package = import_model(resources)
        self.scene_path = f"{resources}/{SCENE_FILE}"
        # the build's --set: the scene as the FMU has it, what its parameters start from
        self.base = build_settings(resources)
        fmt = package.state_format
        self.scene_digest = hashlib.sha256(fmt.file_digest(self.scene_path) +
                                           repr(sorted(self.base.items())).encode()).digest()
        scene, model = self._assembled({})
        self.name = scene.name
        for note in take_notes():
            self.log(WARNING, note)
        self.scene = scene
        self.sim = sim = package.Simulation(model)
        #: the simulation of the default parameters, kept for fmi2Reset
        self.default = sim, scene
        #: the FMU offers Model Exchange: its variables include the states
        self.exchange = "me" in runtime_setting(resources, "fmu.interfaces", "cs").split()
        # the variable table, the same for every instance of the FMU in the process (0.3 ms
        # of an instantiation, two_link)
        self.state_names, gaps, self.variables = assembled(
            ("variables", self.package.__name__, self.scene_digest, self.exchange),
            lambda: self._variables(sim))
        # the buffers shared with the runtime: the same arrays for the slave's life
        self.outputs, self.inputs = sim.outputs, sim.inputs
        parameters = [v for v in self.variables if v.causality == "parameter"]
        self.param_names = [v.name for v in parameters]
        self.param_types = [v.type for v in parameters]
        self.defaults = [v.start for v in parameters]
        self.first_param = len(self.outputs) + len(self.inputs)
        self.real_parameters = np.array([v.start for v in parameters if v.type == "Real"])
        self._slot = []    # parameter -> index into real_parameters, or None
        self._others = {}  # parameter index -> value, for Integer and String
        for k, p in enumerate(parameters):
            if p.type == "Real":
                self._slot.append(len(self._slot) - len(self._others))
            else:
                self._slot.append(None)
                self._others[k] = p.start
        #: per body: the slots of its mass and inertia among the Real parameters
        self._tunables = {body: tuple(self._slot[self.param_names.index(f"{body}.{key}")]
                                      for key in ("mass", "inertia")) for body in scene.bodies}
        # the continuous states, their derivatives and nominals, and the time of Model
        # Exchange (the runtime writes the states and the time)
        n = len(self.state_names)
        self.states, self.derivatives, self.time = np.zeros(n), np.zeros(n), np.zeros(1)
        self.indicators = np.zeros(len(gaps))
        self.nominals = np.ones(n)
        if n:
            A = sim.model.arrays
            length = float(np.max(A.beam_L))  # m, m/s (the motor angles' and rates': 1)
            self.nominals[:2 * A.n_free] = length
            self.nominals[A.n_q:A.n_q + 2 * A.n_free] = length
            self.states[:] = sim.continuous_states
        self.start_time = scene.experiment.start_time
        self.tolerance = None
        self.applied = {}  # the overrides the current Simulation was built with
        self.initialized = False
        self._bind()

    def _variables(self, sim):
        """(state names, event indicator names, the variable table) of the simulation of
        the defaults: the states and indicators where the FMU offers Model Exchange."""
        package = self.package
        state_names = package.state_names(sim.model) if self.exchange else []
        gaps = package.gap_names(sim.model) if self.exchange else []
        return state_names, gaps, tuple(variables(sim, package.model_parameters(sim.model),
                                                  state_names, gaps))

    @property
    def _states_match(self):
        """The simulation has the FMU's continuous states: a co-simulation instance may run
        another mesh (its <beam>.elements set), whose states the FMU's variables are not."""
        return len(self.states) == self.sim.n_continuous

    def _bind(self):
        """Model Exchange on the current simulation, at the states and time the runtime
        writes: made now for a Model Exchange instance, on first use for a co-simulation
        one (a master reading the derivatives or event indicators), which mostly never
        asks: binding it was 0.35 ms of each instantiation and of each start with start
        values (two_link, of a simulate_fmu run's 16 ms)."""
        self._exchange_view = None
        self._bound = self.sim.model
        if self.interface == "me":
            self.exchange_view  # noqa: B018  (made now)

    @property
    def exchange_view(self):
        if self._exchange_view is None and len(self.states) and self._states_match:
            self._exchange_view = self.package.ExchangeView(self.sim, self.states,
                                                            self.derivatives, self.time,
                                                            self.indicators)
        return self._exchange_view

    def _follow_model(self):
        """Model Exchange on the simulation's model again if it changed (a body's mass set,
        a reset or a restored state brought another)."""
        if self.sim.model is not self._bound:
            self._bind()

    # -- what the runtime shares -----------------------------------------------------
    def layout(self, call):
        """The float64 buffers the runtime reads and writes (outputs, inputs, Real
        parameters; with Model Exchange variables also the states, derivatives, nominals
        and time), one letter per value reference (o output, i input, r Real, n
        Integer, s String parameter, x state, d derivative), the names, the log
        categories (``call``: the instantiation)."""
        return {"outputs": self.outputs, "inputs": self.inputs, "reals": self.real_parameters,
                "states": self.states, "derivatives": self.derivatives,
                "nominals": self.nominals, "time": self.time, "indicators": self.indicators,
                "state_names": self.state_names,
                "kinds": "".join(v.kind for v in self.variables),
                "names": [v.name for v in self.variables], "categories": list(LOG_CATEGORIES)}

    def log(self, status, text):
        self.messages.append((status, _CATEGORY.get(status, "logAll"),
                              f"{self.name} '{self.instance_name}': {text}"))

    @property
    def params(self):
        """The parameter values, in value-reference order."""
        return [float(self.real_parameters[s]) if s is not None else self._others[k]
                for k, s in enumerate(self._slot)]

    @params.setter
    def params(self, values):
        for k, (s, value) in enumerate(zip(self._slot, values)):
            if s is not None:
                self.real_parameters[s] = value
            else:
                self._others[k] = value

    # -- life cycle ------------------------------------------------------------------
    @call
    def setup(self, call, start_time, tolerance):
        """The experiment's start time and the master's relative tolerance (NaN or None:
        none), which sets solver.rtol of the adaptive method (see exit_initialization)."""
        self.start_time = float(start_time)
        self.tolerance = None if tolerance is None or math.isnan(tolerance) else float(tolerance)
        return OK

    @call
    def exit_initialization(self, call):
        """Apply the parameters (rebuilding the simulation if they are not the scene's
        defaults) and start the run; fmi2Error if they are invalid (the instance stays
        uninitialised: fmi2Reset brings it back)."""
        status = self._apply_tolerance(call)
        if not self._start(self._overrides(), call):
            return ERROR
        self.initialized = True
        return status

    def _start(self, overrides, call):
        """The simulation of these parameter overrides at its start (rebuilt if they
        changed); False, with the reason logged, if they are invalid."""
        try:
            if overrides != self.applied:
                self._build(overrides)
            self.sim.reset(inputs=self.inputs, start_time=self.start_time)
        except Exception as exc:
            what = "invalid parameters" if isinstance(exc, self.package.SceneError) else \
                f"initialization failed ({type(exc).__name__})"
            self.log(ERROR, f"{call}: {what}: {exc}")
            return False
        self._follow_simulation()
        return True

    def _overrides(self):
        return {n: v for n, v, d in zip(self.param_names, self.params, self.defaults)
                if _differs(v, d)}

    def _follow_simulation(self):
        """The Model Exchange states and time from the simulation (after a start, reset
        or restored state)."""
        self._follow_model()
        if self._states_match:
            self.states[:] = self.sim.continuous_states
        self.time[0] = self.sim.time

    def _apply_tolerance(self, call):
        """The master's tolerance as solver.rtol (and solver.atol, in the scene's ratio to
        it) of the adaptive method, unless those were set as parameters. Not in Model
        Exchange (the master's integrator is the one it is for), nor the FMU's declared
        tolerance in co-simulation: that is what a master passes when its user gives none
        (FMPy does), and the scene's solver settings stay."""
        if self.tolerance is None or self.interface == "me" or \
                self.tolerance == description.ME_TOLERANCE:
            return OK
        values = dict(zip(self.param_names, self.params))
        method = values.get("solver.method", self.scene.solver.method)
        if method != "dopri5":
            self.log(OK, f"{call}: the tolerance {self.tolerance:g} does not "
                     f"apply to solver.method = '{method}', a fixed-step method: its accuracy "
                     f"is set by solver.dt ({values.get('solver.dt', self.scene.solver.dt):g} "
                     f"s)")
            return OK
        if not self.tolerance > 0:
            self.log(WARNING, f"{call}: tolerance {self.tolerance!r} is not "
                     f"positive; solver.rtol stays {values['solver.rtol']:g}")
            return WARNING
        k = {n: i for i, n in enumerate(self.param_names)}
        given = [n for n in ("solver.rtol", "solver.atol")
                 if _differs(values[n], self.defaults[k[n]])]
        if given:
            self.log(OK, f"{call}: the tolerance {self.tolerance:g} is not "
                     f"used: {' and '.join(given)} are set as parameters")
            return OK
        ratio = self.scene.solver.atol / self.scene.solver.rtol
        for name, value in (("solver.rtol", self.tolerance),
                            ("solver.atol", self.tolerance * ratio)):
            self.real_parameters[self._slot[k[name]]] = value
        return OK

    def _load(self, overrides):
        """The FMU's scene with parameter ``overrides`` (on top of the build's --set)."""
        return self.package.load_scene(self.scene_path, overrides={**self.base, **overrides},
                                       origin="from a start value")

    def _assembled(self, overrides):
        """(scene, model) of the FMU's scene with parameter ``overrides``, assembled once
        per process (loader.assembled)."""
        key = (self.package.__name__, self.scene_digest, tuple(sorted(overrides.items())))
        return assembled(key, lambda: self._assemble(overrides))

    def _assemble(self, overrides):
        scene = self._load(overrides)
        return scene, self.package.assemble(scene)

    def _build(self, overrides):
        """The simulation of parameter ``overrides`` (the defaults': the one kept since
        instantiation, its run reset by the caller)."""
        if not overrides:
            (self.sim, self.scene), self.applied = self.default, {}
            self._bind()
            return
        package = self.package
        scene, model = self._assembled(overrides)
        sim = package.Simulation(model, inputs=self.inputs, outputs=self.outputs)
        if sim.output_names != self.sim.output_names or sim.input_names != self.sim.input_names:
            raise RuntimeError("the parameters changed the variables of the FMU")  # cannot happen
        if self.interface == "me" and sim.state.shape != self.sim.state.shape:
            raise RuntimeError("the parameters changed the number of continuous states")
        self.sim, self.applied, self.scene = sim, dict(overrides), scene
        self._bind()

    @call
    def step(self, call, start, size):
        """One communication step [start, start + size] (size > 0); the runtime checks the
        state machine and the step size's sign. fmi2Discard for a diverging step (the
        state left at its start), fmi2Error for a refused one, fmi2Warning for a warning."""
        outcome = self.sim.step(start, start + size)
        if outcome.status == "ok":
            return OK
        if outcome.status == "warning":
            self.log(WARNING, f"{call} to t = {self.sim.time:.9g} s: {outcome.message}")
            return WARNING
        if outcome.cause == "wrong_time":
            text = (f"{call} from t = {start!r} s, but the FMU is at t = {self.sim.time!r} s: "
                    f"step on from there, or restore a state with {_set_state_call(call)} to "
                    f"go back")
        else:
            text = (f"{call} from t = {start:.9g} s by {size:.6g} s refused, state kept at "
                    f"t = {self.sim.time:.9g} s: {outcome.message}")
        # logged as an error, so that it reaches the master's logger with logging off too;
        # a diverged step is fmi2Discard (the state is where the step began)
        self.log(ERROR, text)
        return DISCARD if outcome.status == "diverged" else ERROR

    @call
    def tune(self, call):
        """The tunable parameters (each body's mass and inertia) the runtime has just
        written, applied to the running simulation from now on (Simulation.set_body: an
        increase keeps the momentum, a decrease the velocities; the energy booked). In
        Model Exchange (event mode) at the master's states, which then take the new
        velocities. fmi2Error, the simulation unchanged, for a value that is not a
        positive mass or a non-negative inertia (the runtime sets the values back)."""
        sim = self.sim
        wanted = {body: (float(self.real_parameters[m]), float(self.real_parameters[i]))
                  for body, (m, i) in self._tunables.items()}
        bad = [f"{body}.mass = {m!r}, {body}.inertia = {i!r}" for body, (m, i) in wanted.items()
               if not (0 < m < math.inf and 0 <= i < math.inf)]
        if bad:
            self.log(ERROR, f"{call}: {'; '.join(bad)} refused: a body's mass must be finite "
                     f"and > 0, its inertia finite and >= 0; nothing set")
            return ERROR
        if self.interface == "me":  # the master's states and time are the simulation's
            sim.continuous_states = self.states
            sim.time = self.time[0]
        now = dict(zip(self._tunables, zip(sim.body_values()[0::2], sim.body_values()[1::2])))
        for body, (m, i) in wanted.items():
            if (m, i) != now[body]:
                sim.set_body(body, m, i)
        if self.interface == "me":
            self.states[:] = sim.continuous_states
        self._follow_model()
        return OK

    @call
    def update_discrete(self, call):
        """Model Exchange, an event (fmi2NewDiscreteStates, fmi3UpdateDiscreteStates): the
        parts' discrete records updated at the master's states; the states do not jump."""
        return self._exchange(call, self.exchange_view.discrete_update)

    @call
    def reset(self, call):
        """Back to the state after instantiation: default parameters, no run."""
        self.params = self.defaults
        self.tolerance = None
        if self.applied:  # back to the simulation of the defaults, kept since instantiation
            self._build({})
        self.start_time = self.scene.experiment.start_time
        self.sim.reset()
        self._follow_simulation()
        self.initialized = False
        return OK

    # -- Integer and String parameters (the runtime has checked the references) -----
    def _values(self, vrs):
        values = self.params
        return [values[vr - self.first_param] for vr in vrs]

    @call
    def get_integer(self, call, vrs, out):
        out[:] = [int(v) for v in self._values(vrs)]
        return OK

    @call
    def get_string(self, call, vrs, out):
        out[:] = [str(v) for v in self._values(vrs)]
        return OK

    def _set(self, vrs, values):
        current = self.params
        for vr, value in zip(vrs, values):
            current[vr - self.first_param] = value
        self.params = current
        return OK

    @call
    def set_integer(self, call, vrs, values):
        if self.interface == "me":
            for vr, value in zip(vrs, values):
                k = vr - self.first_param
                name = self.param_names[k]
                if name.endswith(".elements") and int(value) != self.params[k]:
                    self.log(ERROR, f"{call}: {name} = {value} would change the number "
                             f"of continuous states, which a Model Exchange FMU fixes when it "
                             f"is built. Fix: build the FMU with --set {name}={value}; nothing "
                             f"set")
                    return ERROR
        return self._set(vrs, [int(v) for v in values])

    @call
    def set_string(self, call, vrs, values):
        return self._set(vrs, [str(v) for v in values])

    # -- FMU state -----------------------------------------------------------------
    @call
    def save_state(self, call, out):
        """The state as the bytes of model.state_format (plain numbers only: nothing in it
        can execute), so that in memory and serialized it takes one validation; appended
        to the list ``out``."""
        fmt = self.package.state_format
        if self.interface == "me":  # the master's states and time are the simulation's
            self.sim.continuous_states = self.states
            self.sim.time = self.time[0]
        out.append(fmt.encode(
            {"scene": self.name, "params": list(self.params),
             "applied": dict(self.applied), "initialized": self.initialized,
             "start_time": float(self.start_time), "sim": self.sim.get_state()},
            self.scene_digest))
        return OK

    @call
    def restore_state(self, call, state):
        """Everything is checked before anything changes: a refused state leaves the
        instance as it was. Returns fmi2Error with the reason for a refused one."""
        fmt = self.package.state_format
        try:
            saved = self._checked(state)
            previous = self.sim, self.applied, self.scene
            try:
                if saved["applied"] != self.applied:
                    self._build(saved["applied"])
                self.sim.set_state(saved["sim"])
                self._follow_model()
            except BaseException:
                self.sim, self.applied, self.scene = previous
                raise
        except (fmt.StateFormatError, self.package.SceneError, TypeError, ValueError) as exc:
            self.log(ERROR, f"{call} refused: {exc}")
            return ERROR
        self.params = list(saved["params"])
        self.initialized = saved["initialized"]
        self.start_time = saved["start_time"]
        self._follow_simulation()
        return OK

    def _checked(self, state):
        fmt = self.package.state_format
        scene_digest, sources_digest, saved = fmt.parse(state)
        if not isinstance(saved, dict) or saved.get("scene") != self.name:
            scene = saved.get("scene") if isinstance(saved, dict) else None
            raise fmt.StateFormatError(f"not a state of this FMU (a state of scene {scene!r}, "
                                       f"this is {self.name!r})")
        fmt.check_digests(scene_digest, sources_digest, self.scene_digest)
        kinds = {"Real": float, "Integer": int, "String": str}
        kind_of = {n: kinds[k]() for n, k in zip(self.param_names, self.param_types)}
        applied = saved.get("applied")
        fmt.check_like({**saved, "sim": None},
                       {"scene": "", "params": [kinds[k]() for k in self.param_types],
                        "applied": {n: kind_of[n] for n in applied if n in kind_of}
                        if isinstance(applied, dict) else {},
                        "initialized": False, "start_time": 0.0, "sim": None}, "FMU state")
        return saved

    @call
    def check_state_bytes(self, call, data):
        """Serialized bytes checked as far as they can be without changing the instance
        (layout, checksum, finite values); restore_state checks the rest."""
        try:
            self.package.state_format.parse(data)
        except self.package.StateFormatError as exc:
            self.log(ERROR, f"{call} refused: {exc}")
            return ERROR
        return OK

    # -- variable dependencies (FMI 3.0) --------------------------------------------
    @call
    def dependencies(self, call, vr, out):
        """The value references ``vr`` depends on, as ModelStructure declares them
        (:func:`description.dependencies`), appended to ``out``; fmi3Error for a
        variable that is neither an output nor a state derivative."""
        found = description.dependencies(self.variables).get(vr)
        if found is None:
            kind = {"i": "an input", "x": "a continuous state", "g": "an event indicator"}
            what = f"{self.variables[vr].name} (value reference {vr}) is " \
                   f"{kind.get(self.variables[vr].kind, 'a parameter')}" \
                if vr < len(self.variables) \
                else f"value reference {vr} is the independent variable time" \
                if vr == len(self.variables) else f"value reference {vr} does not exist"
            self.log(ERROR, f"{call}: {what}; the FMU declares the dependencies of its "
                     f"outputs and state derivatives only")
            return ERROR
        out.extend(found)
        return OK

    # -- Model Exchange and the local variables -------------------------------------
    STALE_OUTPUTS, STALE_DERIVATIVES, STALE_STATES, STALE_INDICATORS = 1, 2, 4, 8

    @call
    def refresh(self, call, what):
        """Bring the buffers the runtime reads up to date (``what``: STALE_* bits): the
        outputs and derivatives at the states and time of Model Exchange; the states of a
        co-simulation instance (the simulation's)."""
        if what & (self.STALE_STATES | self.STALE_DERIVATIVES | self.STALE_INDICATORS) and \
                not self._states_match:
            self.log(ERROR, f"{call}: the continuous states and derivatives of this FMU "
                     f"are those of the mesh it was built with; this co-simulation instance "
                     f"runs another ({', '.join(k for k in self.applied if k.endswith('.elements'))} "
                     f"set): read the outputs, or build the FMU with --set for that mesh")
            return ERROR
        if what & self.STALE_STATES:
            self._follow_simulation()
        if what & self.STALE_OUTPUTS and self.interface == "me":
            status = self._exchange(call, self.exchange_view.outputs)
            if status:
                return status
        if what & self.STALE_INDICATORS:
            if self.interface == "cs":  # at the simulation's states
                self._follow_simulation()
            status = self._exchange(call, self.exchange_view.event_indicators)
            if status:
                return status
        if what & self.STALE_DERIVATIVES:
            return self._exchange(call, self.exchange_view.derivatives)
        return OK

    @call
    def initial_states(self, call):
        """The states at the start, with the parameters set so far (initialization mode:
        they are applied at its end)."""
        return OK if self._start(self._overrides(), call) else ERROR

    @call
    def completed_step(self, call):
        return self._exchange(call, self.exchange_view.completed_step)

    def _exchange(self, call, compute):
        """A Model Exchange computation: OK, or fmi2Error saying what is not finite."""
        problem = compute()
        if problem is None:
            return OK
        self.log(ERROR, f"{call}: {problem}")
        return ERROR

    # -- directional derivatives (model.jacobians) -----------------------------
    @call
    def directional(self, call, unknowns, knowns, seed, out):
        """out = J seed, J the Jacobian of the ``unknowns`` (state derivatives and outputs,
        by value reference) with respect to the ``knowns`` (states, among them the energy
        outputs, and inputs) at the current states and inputs: the numbers of
        model.linearize."""
        rows, cols = self._jacobian_index()
        bad = [vr for vr in unknowns if vr not in rows] + [vr for vr in knowns if vr not in cols]
        if bad:
            v = self.variables[bad[0]]
            what = "state derivative or output" if bad[0] in unknowns else \
                "continuous state or input"
            self.log(ERROR, f"{call}: {v.name} (value reference "
                     f"{bad[0]}) is not a {what}: the derivatives are of the state "
                     f"derivatives and outputs with respect to the states and inputs")
            return ERROR
        J = self._jacobian()
        out[:] = (J[np.ix_([rows[vr] for vr in unknowns], [cols[vr] for vr in knowns])]
                  @ np.asarray(seed, dtype=float)).tolist()
        return OK

    def _jacobian_index(self):
        """{value reference: row} of the unknowns and {value reference: column} of the
        knowns of the full Jacobian [[A, B], [C, D]] (rows: derivatives, outputs; columns:
        states, inputs). A co-simulation instance of another mesh than the FMU's has no
        states of the FMU's: outputs and inputs only."""
        # the Jacobian's states are always q, v and the two energies (2 n_q + 2)
        n, n_out = self.sim.n_continuous, len(self.outputs)
        rows = {vr: n + vr for vr in range(n_out)}
        cols = {n_out + k: n + k for k in range(len(self.inputs))}
        if self._states_match:
            derivatives = [vr for vr, v in enumerate(self.variables) if v.kind == "d"]
            rows.update({vr: k for k, vr in enumerate(derivatives)})
            cols.update({self.variables[vr].derivative - 1: k for k, vr in enumerate(derivatives)})
        return rows, cols

    def _jacobian(self):
        """[[A, B], [C, D]] at the current states (Model Exchange: the master's) and inputs,
        kept while they stay the same."""
        sim = self.sim
        state = sim.state.copy()
        if self.interface == "me":
            state[:self.sim.n_continuous] = self.states
        key = (state.tobytes(), self.inputs.tobytes(), id(sim), sim.model)
        if getattr(self, "_jacobian_key", None) != key:
            A, B, C, D = self.package.jacobians(sim.model, state, self.inputs.copy(),
                                                energies=True)
            self._jacobian_value = np.block([[A, B], [C, D]])
            self._jacobian_key = key
        return self._jacobian_value
