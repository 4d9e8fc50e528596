"""The FMU slave of a flexbeam scene: a plain class behind the calls the project's runtime
(fmu_src/runtime) makes. No physics here, and no FMI state machine (the runtime has it).

scene (``flexbeam_scene.toml`` in the FMU resources) -> ``model.assemble`` ->
``model.Simulation`` -> FMU variables. Value references follow the variable table of
:mod:`description`: outputs first (vr == index into the outputs), then inputs, then
parameters.

What the runtime shares and calls (one instance per FMU instance):

- :meth:`layout`: float64 buffers the runtime reads and writes without calling
  Python: the outputs, the inputs and the Real parameters, the same arrays for the
  slave's life; a letter per value reference saying what it is; the names; the log
  categories;
- the life cycle: :meth:`setup`, :meth:`exit_initialization` (parameters applied: the
  scene rebuilt if they differ from its defaults), :meth:`step`, :meth:`reset`;
- the non-Real parameters: :meth:`get_integer` and the like; the FMU state:
  :meth:`save_state`, :meth:`restore_state`, :meth:`check_state_bytes`.

Each call returns an FMI status (OK .. FATAL; with INTERRUPTED added when a
KeyboardInterrupt stopped it, which the runtime raises again in the host once the
call is over) and leaves its messages, (status, category, text), in ``messages``
for the runtime to log. A call never raises: any exception, BaseException included,
becomes fmi2Error with its message, and leaves the instance as it was before the call
(an interrupted step is undone like any refused step).
"""
import functools
import importlib

import numpy as np

from .description import variables
from .loader import import_model, take_notes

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


def _differs(value, default):
    """A parameter value is applied only if it is not its default (nor the default as
    written with 16 digits, in case a master copies start values from an old XML)."""
    if isinstance(default, float):
        return not (value == default or value == float(f"{default:.16g}"))
    return value != default


def call(name):
    """A runtime entry point: whatever it raises is logged as fmi2Error (``name``: the FMI
    call, for the message), an open simulation segment is undone, and a
    KeyboardInterrupt is passed back to the host (INTERRUPTED)."""
    def wrap(method):
        @functools.wraps(method)
        def entry(self, *args):
            try:
                return method(self, *args)
            except BaseException as exc:  # the instance must stay usable whatever happened
                self.sim.undo()
                interrupted = isinstance(exc, KeyboardInterrupt)
                what = "interrupted (KeyboardInterrupt); nothing changed" if interrupted else \
                    f"failed: {type(exc).__name__}: {exc}"
                self.log(ERROR, f"{name} {what}")
                return ERROR | (INTERRUPTED if interrupted else 0)
        return entry
    return wrap


class Slave:
    def __init__(self, resources, instance_name):
        self.messages = []
        self.instance_name = instance_name
        self.model = model = import_model(resources)
        self.scene_path = f"{resources}/{SCENE_FILE}"
        scene = model.load_scene(self.scene_path)
        self.name = scene.name
        for note in take_notes():
            self.log(WARNING, note)
        self.scene = scene
        self.sim = model.Simulation(model.assemble(scene))
        self.variables = variables(self.sim, importlib.import_module(
            ".parameters", model.__name__).model_parameters(self.sim.model))
        sim = self.sim
        # the buffers shared with the runtime: the same arrays for the slave's life
        self.outputs, self.inputs = sim.outputs, sim.inputs
        parameters = [v for v in self.variables if v.causality == "parameter"]
        self.param_names = [v.name for v in parameters]
        self.param_types = [v.type for v in parameters]
        self.defaults = [v.start for v in parameters]
        self.first_param = len(self.variables) - len(parameters)
        self.real_parameters = np.array([v.start for v in parameters if v.type == "Real"])
        self._slot = []    # parameter -> index into real_parameters, or None
        self._others = {}  # parameter index -> value, for Integer and String
        for k, p in enumerate(parameters):
            if p.type == "Real":
                self._slot.append(len(self._slot) - len(self._others))
            else:
                self._slot.append(None)
                self._others[k] = p.start
        self.start_time = scene.experiment.start_time
        self.tolerance = None
        self.applied = {}  # the overrides the current Simulation was built with
        self.initialized = False

    # -- what the runtime shares -----------------------------------------------------
    def layout(self):
        """(outputs, inputs, Real parameters: float64 buffers; one letter per value
        reference: o output, i input, r Real, n Integer, s String parameter; the names;
        the log categories)."""
        return (self.outputs, self.inputs, self.real_parameters,
                "".join(v.kind for v in self.variables), [v.name for v in self.variables],
                list(LOG_CATEGORIES))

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
    @call("fmi2SetupExperiment")
    def setup(self, start_time, tolerance):
        """The experiment's start time and the master's relative tolerance (None: none),
        which sets solver.rtol of the adaptive method (see exit_initialization)."""
        self.start_time = float(start_time)
        self.tolerance = None if tolerance is None else float(tolerance)
        return OK

    @call("fmi2ExitInitializationMode")
    def exit_initialization(self):
        """Apply the parameters (rebuilding the simulation if they are not the scene's
        defaults) and start the run; fmi2Error if they are invalid (the instance stays
        uninitialised: fmi2Reset brings it back)."""
        status = self._apply_tolerance()
        overrides = {n: v for n, v, d in zip(self.param_names, self.params, self.defaults)
                     if _differs(v, d)}
        try:
            if overrides != self.applied:
                self._build(overrides)
            self.sim.reset(inputs=self.inputs, start_time=self.start_time)
        except Exception as exc:
            what = "invalid parameters" if isinstance(exc, self.model.SceneError) else \
                f"initialization failed ({type(exc).__name__})"
            self.log(ERROR, f"fmi2ExitInitializationMode: {what}: {exc}")
            return ERROR
        self.initialized = True
        return status

    def _apply_tolerance(self):
        """The master's tolerance as solver.rtol (and solver.atol, in the scene's ratio to
        it) of the adaptive method, unless those were set as parameters."""
        if self.tolerance is None:
            return OK
        values = dict(zip(self.param_names, self.params))
        method = values.get("solver.method", self.scene.solver.method)
        if method != "dopri5":
            self.log(OK, f"fmi2SetupExperiment: the tolerance {self.tolerance:g} does not "
                     f"apply to solver.method = '{method}', a fixed-step method: its accuracy "
                     f"is set by solver.dt ({values.get('solver.dt', self.scene.solver.dt):g} "
                     f"s)")
            return OK
        if not self.tolerance > 0:
            self.log(WARNING, f"fmi2SetupExperiment: tolerance {self.tolerance!r} is not "
                     f"positive; solver.rtol stays {values['solver.rtol']:g}")
            return WARNING
        k = {n: i for i, n in enumerate(self.param_names)}
        given = [n for n in ("solver.rtol", "solver.atol")
                 if _differs(values[n], self.defaults[k[n]])]
        if given:
            self.log(OK, f"fmi2SetupExperiment: the tolerance {self.tolerance:g} is not "
                     f"used: {' and '.join(given)} are set as parameters")
            return OK
        ratio = self.scene.solver.atol / self.scene.solver.rtol
        for name, value in (("solver.rtol", self.tolerance),
                            ("solver.atol", self.tolerance * ratio)):
            self.real_parameters[self._slot[k[name]]] = value
        return OK

    def _build(self, overrides):
        model = self.model
        scene = model.load_scene(self.scene_path, overrides=overrides)
        sim = model.Simulation(model.assemble(scene), inputs=self.inputs, outputs=self.outputs)
        if sim.output_names != self.sim.output_names or sim.input_names != self.sim.input_names:
            raise RuntimeError("the parameters changed the variables of the FMU")  # cannot happen
        self.sim, self.applied, self.scene = sim, dict(overrides), scene

    @call("fmi2DoStep")
    def step(self, start, size):
        """One communication step [start, start + size] (size > 0); the runtime checks the
        state machine and the step size's sign. fmi2Discard for a diverging step (the
        state left at its start), fmi2Error for a refused one, fmi2Warning for a warning."""
        sim = self.sim
        status = sim.run_segment(start, start + size)
        if status == 0:
            sim.keep()
            return OK
        failure = status & self.model.segment.FAILURE
        if failure:
            exc = sim.refusal(failure, start, start + size)
            if failure == self.model.segment.WRONG_TIME:
                text = (f"fmi2DoStep from t = {start!r} s, but the FMU is at t = {sim.time!r} "
                        f"s: step on from there, or restore a state with fmi2SetFMUstate to "
                        f"go back")
            else:
                text = (f"fmi2DoStep from t = {start:.9g} s by {size:.6g} s refused, state "
                        f"kept at t = {sim.time:.9g} s: {exc}")
            diverged = isinstance(exc, self.model.DivergenceError)
            self.log(DISCARD if diverged else ERROR, text)
            return DISCARD if diverged else ERROR
        warning = sim.warning_text(status)
        self.log(WARNING, f"fmi2DoStep to t = {sim.time:.9g} s: {warning}")
        sim.keep()
        return WARNING

    @call("fmi2Reset")
    def reset(self):
        """Back to the state after instantiation: default parameters, no run."""
        self.params = self.defaults
        self.tolerance = None
        self.start_time = self.model.load_scene(self.scene_path).experiment.start_time
        if self.applied:
            self._build({})
        self.sim.reset()
        self.initialized = False
        return OK

    def last_successful_time(self):
        return float(self.sim.time)

    # -- Integer and String parameters (the runtime has checked the references) -----
    def _values(self, vrs):
        values = self.params
        return [values[vr - self.first_param] for vr in vrs]

    @call("fmi2GetInteger")
    def get_integer(self, vrs, out):
        out[:] = [int(v) for v in self._values(vrs)]
        return OK

    @call("fmi2GetString")
    def get_string(self, vrs, out):
        out[:] = [str(v) for v in self._values(vrs)]
        return OK

    def _set(self, vrs, values):
        current = self.params
        for vr, value in zip(vrs, values):
            current[vr - self.first_param] = value
        self.params = current
        return OK

    @call("fmi2SetInteger")
    def set_integer(self, vrs, values):
        return self._set(vrs, [int(v) for v in values])

    @call("fmi2SetString")
    def set_string(self, vrs, values):
        return self._set(vrs, [str(v) for v in values])

    # -- FMU state -----------------------------------------------------------------
    @call("fmi2GetFMUstate")
    def save_state(self, out):
        """The state as the bytes of model.state_format (plain numbers only: nothing in it
        can execute), so that in memory and serialized it takes one validation; appended
        to the list ``out``."""
        fmt = self.model.state_format
        out.append(fmt.encode(
            {"scene": self.name, "params": list(self.params),
             "applied": dict(self.applied), "initialized": self.initialized,
             "start_time": float(self.start_time), "sim": self.sim.get_state()},
            fmt.file_digest(self.scene_path)))
        return OK

    @call("fmi2SetFMUstate")
    def restore_state(self, state):
        """Everything is checked before anything changes: a refused state leaves the
        instance as it was. Returns fmi2Error with the reason for a refused one."""
        fmt = self.model.state_format
        try:
            saved = self._checked(state)
            previous = self.sim, self.applied, self.scene
            try:
                if saved["applied"] != self.applied:
                    self._build(saved["applied"])
                self.sim.set_state(saved["sim"])
            except BaseException:
                self.sim, self.applied, self.scene = previous
                raise
        except (fmt.StateFormatError, self.model.SceneError, TypeError, ValueError) as exc:
            self.log(ERROR, f"fmi2SetFMUstate refused: {exc}")
            return ERROR
        self.params = list(saved["params"])
        self.initialized = saved["initialized"]
        self.start_time = saved["start_time"]
        return OK

    def _checked(self, state):
        fmt = self.model.state_format
        scene_digest, sources_digest, saved = fmt.parse(state)
        if not isinstance(saved, dict) or saved.get("scene") != self.name:
            scene = saved.get("scene") if isinstance(saved, dict) else None
            raise fmt.StateFormatError(f"not a state of this FMU (a state of scene {scene!r}, "
                                       f"this is {self.name!r})")
        fmt.check_digests(scene_digest, sources_digest, fmt.file_digest(self.scene_path))
        kinds = {"Real": float, "Integer": int, "String": str}
        kind_of = {n: kinds[k]() for n, k in zip(self.param_names, self.param_types)}
        applied = saved.get("applied")
        fmt.check_like({**saved, "sim": None},
                       {"scene": "", "params": [kinds[k]() for k in self.param_types],
                        "applied": {n: kind_of[n] for n in applied if n in kind_of}
                        if isinstance(applied, dict) else {},
                        "initialized": False, "start_time": 0.0, "sim": None}, "FMU state")
        return saved

    @call("fmi2DeSerializeFMUstate")
    def check_state_bytes(self, data):
        """Serialized bytes checked as far as they can be without changing the instance
        (layout, checksum, finite values); fmi2SetFMUstate checks the rest."""
        try:
            self.model.state_format.parse(data)
        except self.model.state_format.StateFormatError as exc:
            self.log(ERROR, f"fmi2DeSerializeFMUstate refused: {exc}")
            return ERROR
        return OK
