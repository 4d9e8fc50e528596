"""The FMI 2.0 co-simulation slave of a flexbeam scene (pythonfmu ``Fmi2Slave``).

A thin layer: scene (``flexbeam_scene.toml`` in the FMU resources) ->
``model.assemble`` -> ``model.Simulation`` -> FMU variables. No physics here.

Value references follow registration order: outputs first (vr == index into
``Simulation.outputs``), then inputs (vr - n_outputs == index into
``Simulation.inputs``), then parameters. The getters/setters pythonfmu keeps per
variable are never used.

Two binaries drive this class:

- the project's runtime (``fmu_src/runtime``, linux64), which passes
  ``runtime="flexbeam-fmu"``. It reads and writes the outputs, inputs and Real
  parameters in three float64 arrays the slave keeps for its life
  (``runtime_layout``), so a get or set costs no Python call; a doStep is one call
  of ``do_step``. The status of a call is the one ``error`` recorded in
  ``self._status`` (the runtime reads and clears it after each call), a warning
  returned by ``Simulation.advance`` makes fmi2Warning, and any exception is
  fmi2Error with its message logged, the instance left usable;
- pythonfmu's own library (win64), which can report only fmi2OK, fmi2Discard
  (``do_step`` returns False) and fmi2Fatal (an exception, see ``fail``).

With the runtime: invalid parameters make ``fmi2ExitInitializationMode`` return
fmi2Error (``fmi2Reset`` brings the instance back); a non-finite input, a doStep
from the wrong time, a parameter set after initialization are fmi2Error with
nothing changed; a diverging step is fmi2Discard with the state left at the start
of the step. Every refusal is logged with a message that says what to fix.
"""
import ctypes
import importlib
import sys
from pathlib import Path

import numpy as np
from pythonfmu import DefaultExperiment, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real, String
from pythonfmu.enums import Fmi2Status

from .description import add_initial_unknowns, add_unit_definitions
from .loader import import_model

SCENE_FILE = "flexbeam_scene.toml"
RUNTIME = "flexbeam-fmu"  # the ``runtime`` keyword the project's own binary passes
OK, WARNING, DISCARD, ERROR = (int(Fmi2Status.ok), int(Fmi2Status.warning),
                               int(Fmi2Status.discard), int(Fmi2Status.error))
# one letter per value reference in runtime_layout: Real output, Real input, Real,
# Integer and String parameter
KIND = {"output": "o", "input": "i", "Real": "r", "Integer": "n", "String": "s"}


def _dedupe_sys_path():
    """pythonfmu 0.7.0 inserts the resources folder into sys.path at every instantiation;
    drop the repeats (the first occurrence of an entry is the one imports use anyway)."""
    seen = set()
    sys.path[:] = [p for p in sys.path if not (p in seen or seen.add(p))]


def _unused(*_):
    raise RuntimeError("flexbeam FMU variables are read and written through get_*/set_*")


def _differs(value, default):
    """A parameter value is applied only if it is not its default (nor the default as
    written with 16 digits, in case a master copies start values from an old XML)."""
    if isinstance(default, float):
        return not (value == default or value == float(f"{default:.16g}"))
    return value != default


class FlexBeamSlave(Fmi2Slave):
    author = "flexbeam-fmu"
    license = "MIT"
    version = "0.1.0"

    def __init__(self, **kwargs):
        self.own_runtime = kwargs.pop("runtime", None) == RUNTIME
        super().__init__(**kwargs)
        self._status = OK
        if not self.own_runtime:
            _dedupe_sys_path()
        resources = Path(self.resources) if self.resources else Path(__file__).resolve().parent.parent
        self.model = model = import_model(resources)
        self.scene_path = resources / SCENE_FILE
        scene = model.load_scene(self.scene_path)
        self.modelName = scene.name
        self.description = scene.description or f"flexbeam scene {scene.name}"
        ex = scene.experiment
        self.default_experiment = DefaultExperiment(start_time=ex.start_time, stop_time=ex.stop_time,
                                                    step_size=ex.step)
        self.start_time = ex.start_time
        self.sim = model.Simulation(model.assemble(scene))
        self.applied = {}          # the overrides the current Simulation was built with
        self.initialized = False
        self.units = {}            # vr -> unit, for to_xml
        self.kinds = []            # vr -> KIND letter

        sim = self.sim
        self.n_out = len(sim.output_names)
        self.n_in = len(sim.input_names)
        # the buffers shared with the runtime: the same arrays for the slave's life
        self.outputs = sim.outputs.copy()
        self.inputs = sim.inputs.copy()
        for q in sim.quantities:
            self._register(Real(q.name, causality=Fmi2Causality.output, description=q.description,
                                variability=Fmi2Variability.continuous), q.unit, "output")
        for q in sim.model.input_quantities:
            self._register(Real(q.name, causality=Fmi2Causality.input, description=q.description,
                                variability=Fmi2Variability.continuous), q.unit, "input")
        self.first_param = self.n_out + self.n_in
        self.param_names, self.param_types, self.defaults = [], [], []
        self._slot = []            # parameter -> index into real_parameters, or None
        self._others = {}          # parameter index -> value, for Integer and String
        reals = []
        kinds = {"Real": Real, "Integer": Integer, "String": String}
        for k, p in enumerate(
                importlib.import_module(".parameters", model.__name__).model_parameters(sim.model)):
            self._register(kinds[p.type](p.name, causality=Fmi2Causality.parameter,
                                         variability=Fmi2Variability.fixed,
                                         description=p.description),
                           p.unit if p.type == "Real" else None, p.type)
            self.param_names.append(p.name)
            self.param_types.append(p.type)
            self.defaults.append(p.value)
            if p.type == "Real":
                self._slot.append(len(reals))
                reals.append(p.value)
            else:
                self._slot.append(None)
                self._others[k] = p.value
        self.real_parameters = np.array(reals, dtype=float)

    def _register(self, var, unit, kind):
        var.getter = var.setter = _unused
        self.register_variable(var, nested=False)
        self.kinds.append(KIND[kind])
        if unit:
            self.units[var.value_reference] = unit

    @property
    def params(self):
        """The parameter values, in registration order."""
        return [float(self.real_parameters[s]) if s is not None else self._others[k]
                for k, s in enumerate(self._slot)]

    @params.setter
    def params(self, values):
        for k, (s, value) in enumerate(zip(self._slot, values)):
            if s is not None:
                self.real_parameters[s] = value
            else:
                self._others[k] = value

    def runtime_layout(self):
        """What the project's runtime shares with the slave: the outputs, inputs and Real
        parameter buffers, one KIND letter per value reference, the variable names and
        the log categories."""
        return (self.outputs, self.inputs, self.real_parameters, "".join(self.kinds),
                [v.name for v in self.vars.values()], list(self.log_categories))

    def _publish(self):
        np.copyto(self.outputs, self.sim.outputs)

    # -- errors -------------------------------------------------------------------
    def error(self, message, status=ERROR):
        """Log an error; the current FMI call returns ``status`` (with the runtime)."""
        self.log(f"{self.modelName} '{self.instance_name}': {message}", Fmi2Status.error)
        self._status = max(self._status, status)

    def fail(self, message, exc_type=RuntimeError):
        """Log, then raise: the runtime returns fmi2Error, pythonfmu fmi2Fatal. pythonfmu's
        error path (0.7.0) releases the instance, its log queue and the class once, and
        fmi2FreeInstance (or fmi2Reset) releases them again: one extra reference on each,
        taken here, keeps that from freeing live objects and crashing the master."""
        self.error(message)
        if not self.own_runtime:
            for obj in (self, self.log_queue, type(self)):
                ctypes.pythonapi.Py_IncRef(ctypes.py_object(obj))
        raise exc_type(message)

    # -- life cycle ---------------------------------------------------------------
    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self.start_time = float(start_time)

    def exit_initialization_mode(self):
        overrides = {n: v for n, v, d in zip(self.param_names, self.params, self.defaults)
                     if _differs(v, d)}
        inputs = self.inputs if self.own_runtime else self.sim.inputs
        try:
            if overrides != self.applied:
                self._build(overrides, inputs)
            self.sim.reset(inputs=inputs, start_time=self.start_time)
        except Exception as exc:
            what = "invalid parameters" if isinstance(exc, self.model.SceneError) else \
                f"initialization failed ({type(exc).__name__})"
            message = f"fmi2ExitInitializationMode: {what}: {exc}"
            if not self.own_runtime:
                self.fail(message)  # pythonfmu cannot say fmi2Error: fmi2Fatal
            self.error(message)  # fmi2Error; the instance stays uninitialised
            return
        self.initialized = True
        self._publish()

    def _build(self, overrides, inputs):
        model = self.model
        inputs = np.array(inputs, dtype=float)
        sim = model.Simulation(model.assemble(model.load_scene(self.scene_path, overrides=overrides)))
        if sim.output_names != self.sim.output_names or sim.input_names != self.sim.input_names:
            raise RuntimeError("the parameters changed the variables of the FMU")  # cannot happen
        sim.inputs[:] = inputs
        self.sim, self.applied = sim, dict(overrides)

    def do_step(self, current_time, step_size):
        sim = self.sim
        if not self.initialized:
            self.error("fmi2DoStep before fmi2ExitInitializationMode")
            return False
        if not step_size > 0:
            if step_size == 0:
                return True
            self.error(f"fmi2DoStep: communication step {step_size!r} s is negative")
            return False
        if abs(current_time - sim.time) > 1e-9 * max(1.0, abs(current_time)):
            self.error(f"fmi2DoStep from t = {current_time!r} s, but the FMU is at t = "
                       f"{sim.time!r} s: step on from there, or restore a state with "
                       f"fmi2SetFMUstate to go back")
            return False
        if self.own_runtime and self.n_in:
            sim.inputs[:] = self.inputs
        try:
            warning = sim.advance(current_time + step_size)
        except Exception as exc:  # DivergenceError, ValueError (non-finite input), anything
            diverged = isinstance(exc, self.model.DivergenceError)
            self.error(f"fmi2DoStep from t = {current_time:.9g} s by {step_size:.6g} s refused, "
                       f"state kept at t = {sim.time:.9g} s: {exc}",
                       DISCARD if diverged else ERROR)
            self._publish()
            return False
        np.copyto(self.outputs, sim.outputs)
        if warning:
            self.log(f"{self.modelName} '{self.instance_name}': fmi2DoStep to "
                     f"t = {sim.time:.9g} s: {warning}", Fmi2Status.warning)
            self._status = max(self._status, WARNING)
        return True

    # -- FMU state through the runtime ----------------------------------------------
    def save_state(self):
        """``_get_fmu_state`` with the inputs set since the last step included."""
        self.sim.inputs[:] = self.inputs
        return self._get_fmu_state()

    def restore_state(self, state):
        """``_set_fmu_state`` (all or nothing: it checks everything before it changes
        anything, so a refused state leaves the instance as it was and the exception goes
        on to the runtime as fmi2Error), then the shared buffers follow the state."""
        self._set_fmu_state(state)
        self.inputs[:] = self.sim.inputs
        self._publish()

    def last_successful_time(self):
        return float(self.sim.time)

    # -- variables (pythonfmu's binary and the build; the runtime reads the buffers) ----
    def get_real(self, vrs):
        return [self._real(vr) for vr in vrs]

    def _real(self, vr):
        if not isinstance(vr, int) or vr < 0:
            self.fail(f"value reference {vr!r} is not a Real variable", TypeError)
        if vr < self.n_out:
            return float(self.sim.outputs[vr])
        if vr < self.first_param:
            return float(self.sim.inputs[vr - self.n_out])
        return float(self._param(vr, "Real"))

    def set_real(self, vrs, values):
        n_out, first_param, inputs = self.n_out, self.first_param, self.sim.inputs
        for vr, value in zip(vrs, values):
            if n_out <= vr < first_param:
                inputs[vr - n_out] = value  # checked for being finite at the next doStep
            elif 0 <= vr < n_out:
                self.error(f"cannot set output {self.vars[vr].name}; ignored")
            else:
                self._set_param(vr, "Real", float(value))

    def get_integer(self, vrs):
        return [int(self._param(vr, "Integer")) for vr in vrs]

    def set_integer(self, vrs, values):
        for vr, value in zip(vrs, values):
            self._set_param(vr, "Integer", int(value))

    def get_string(self, vrs):
        return [str(self._param(vr, "String")) for vr in vrs]

    def set_string(self, vrs, values):
        for vr, value in zip(vrs, values):
            self._set_param(vr, "String", str(value))

    def get_boolean(self, vrs):
        self.fail(f"the FMU has no Boolean variables (value references {list(vrs)})", TypeError)

    def set_boolean(self, vrs, values):
        self.get_boolean(vrs)

    def _param(self, vr, kind):
        k = vr - self.first_param
        if not 0 <= k < len(self._slot) or self.param_types[k] != kind:
            self.fail(f"value reference {vr} is not a {kind} variable", TypeError)
        return self.params[k]

    def _set_param(self, vr, kind, value):
        self._param(vr, kind)
        k = vr - self.first_param
        if self.initialized:
            self.error(f"parameter {self.param_names[k]} is fixed: set it before "
                       f"fmi2ExitInitializationMode (or after fmi2Reset); ignored")
            return
        values = self.params
        values[k] = value
        self.params = values

    # -- FMU state ----------------------------------------------------------------
    def _get_fmu_state(self):
        """The state as the bytes of model.state_format (plain numbers only: nothing in
        it can execute), so that in memory and serialized it takes one validation."""
        fmt = self.model.state_format
        return fmt.encode(
            {"scene": self.modelName, "params": list(self.params),
             "applied": dict(self.applied), "initialized": self.initialized,
             "start_time": float(self.start_time), "sim": self.sim.get_state()},
            fmt.file_digest(self.scene_path))

    def _set_fmu_state(self, state):
        """Everything is checked before anything changes: a refused state leaves the
        instance as it was."""
        fmt = self.model.state_format
        try:
            scene_digest, sources_digest, saved = fmt.parse(state)
            if not isinstance(saved, dict) or saved.get("scene") != self.modelName:
                scene = saved.get("scene") if isinstance(saved, dict) else None
                raise fmt.StateFormatError(f"not a state of this FMU (a state of scene "
                                           f"{scene!r}, this is {self.modelName!r})")
            fmt.check_digests(scene_digest, sources_digest, fmt.file_digest(self.scene_path))
            kinds = {"Real": float, "Integer": int, "String": str}
            kind_of = {n: kinds[k]() for n, k in zip(self.param_names, self.param_types)}
            applied = saved.get("applied")
            fmt.check_like({**saved, "sim": None},
                           {"scene": "", "params": [kinds[k]() for k in self.param_types],
                            "applied": {n: kind_of[n] for n in applied if n in kind_of}
                            if isinstance(applied, dict) else {},
                            "initialized": False, "start_time": 0.0, "sim": None}, "FMU state")
            previous = self.sim, self.applied
            try:
                if saved["applied"] != self.applied:
                    self._build(saved["applied"], self.sim.inputs)
                self.sim.set_state(saved["sim"])
            except Exception:
                self.sim, self.applied = previous
                raise
        except Exception as exc:
            self.fail(f"fmi2SetFMUstate refused: {exc}")
        self.params = list(saved["params"])
        self.initialized = saved["initialized"]
        self.start_time = saved["start_time"]

    # Instance methods, not pythonfmu's static ones: the state format is the one of this
    # instance's model package (imported under a name unique to its sources).
    def _fmu_state_to_bytes(self, state):
        if not isinstance(state, bytes):
            raise TypeError(f"not a state of this FMU: a {type(state).__name__}")
        return state

    def _fmu_state_from_bytes(self, data):
        """Checked as far as it can be without the rest of the instance (layout, checksum,
        finite values); fmi2SetFMUstate checks the rest (scene, model code, sizes)."""
        self.model.state_format.parse(data)
        return bytes(data)

    # -- model description (build time) --------------------------------------------
    def to_xml(self, model_options=dict()):
        root = super().to_xml(model_options)
        variables = root.find("ModelVariables")
        for vr, element in enumerate(variables):
            typed = element[0]
            if typed.tag == "Real":
                if "start" in typed.attrib:  # pythonfmu writes 16 digits; repr round-trips
                    typed.set("start", repr(self._real(vr)))
                if vr in self.units:
                    typed.set("unit", self.units[vr])
        add_unit_definitions(root, sorted(set(self.units.values())))
        add_initial_unknowns(root, self.vars.values())
        return root
