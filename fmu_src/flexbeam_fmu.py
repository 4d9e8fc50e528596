"""The FMI 2.0 co-simulation slave of a flexbeam scene (pythonfmu): the implementation
behind ``flexbeam_slave.py`` (the script pythonfmu builds from; see there why two files).

A thin layer: scene (``flexbeam_scene.toml`` in the FMU resources) ->
``model.assemble`` -> ``model.Simulation`` -> FMU variables. No physics here.

Value references follow registration order: outputs first (vr == index into
``Simulation.outputs``), then inputs (vr - n_outputs == index into
``Simulation.inputs``), then parameters. ``get_real``/``set_real`` index those
arrays directly; the getters/setters pythonfmu keeps per variable are never used.

Statuses. pythonfmu 0.7.0 can report only three statuses from a slave callback:
OK, fmi2Discard (``do_step`` returns False) and fmi2Fatal (any Python exception,
which also tears the instance down). The FMU's binary is therefore a small shim
(``status_shim.c``, compiled by build_fmu.py) in front of pythonfmu's library:
the slave reports the status a call must return through
``flexbeam_report_status`` and the shim returns it. With the shim:

- invalid parameters: ``fmi2ExitInitializationMode`` returns fmi2Error (the
  instance stays usable for ``fmi2Reset``);
- a non-finite input, a doStep from the wrong time or before initialization, a
  parameter set after initialization: fmi2Error, nothing changed;
- a diverging step: fmi2Discard, the state left at the start of the step.

Without the shim (no C compiler at build time, or a platform it is not built
for) invalid parameters give fmi2Fatal and the refused steps fmi2Discard. Every
refusal is logged with ``Fmi2Status.error`` first: turn logging on to see it.

Compiled code: numba caches are keyed to the source path and mtime, and every
FMU instance is unpacked to a new folder. So on import the ``model`` package of
the resources is copied once to a per-user cache folder named after the sha256
of its sources (``$XDG_CACHE_HOME/flexbeam/model-<sha256>``, default
``~/.cache/flexbeam/...``) and imported from there: its numba cache then
survives. The copy keeps the compiled cache the FMU carries (build_fmu.py compiles
the scene's first step) and its sources get ``model.compiled.SOURCE_TIME`` as their
times, which that cache is keyed to: on a machine of the same CPU the first run
loads the kernels instead of compiling them. If ``model`` is already imported in
the process it is reused as is.
"""
import ctypes
import importlib.util
import os
import shutil
import sys
import tempfile
from pathlib import Path
from xml.etree.ElementTree import Element, SubElement

from pythonfmu import DefaultExperiment, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real, String
from pythonfmu.enums import Fmi2Initial, Fmi2Status

SCENE_FILE = "flexbeam_scene.toml"
ERROR, DISCARD = int(Fmi2Status.error), int(Fmi2Status.discard)
HERE = Path(__file__).resolve().parent  # the FMU's resources folder at run time

# SI exponents of the units the model uses (FMI UnitDefinitions/BaseUnit)
BASE_UNITS = {
    "m": dict(m=1), "kg": dict(kg=1), "s": dict(s=1), "rad": dict(rad=1),
    "rad/s": dict(rad=1, s=-1), "rad/s2": dict(rad=1, s=-2), "m/s2": dict(m=1, s=-2),
    "N": dict(kg=1, m=1, s=-2), "N.m": dict(kg=1, m=2, s=-2), "J": dict(kg=1, m=2, s=-2),
    "N.m2": dict(kg=1, m=3, s=-2), "N.m/rad": dict(kg=1, m=2, s=-2, rad=-1),
    "N.m.s/rad": dict(kg=1, m=2, s=-1, rad=-1),
}


# -- importing `model` from a content-addressed cache ------------------------------
def compiled_tools(package_dir):
    """model.compiled, loaded from the file alone: the package itself must not be
    imported before it is in its final place."""
    spec = importlib.util.spec_from_file_location("flexbeam_compiled",
                                                  Path(package_dir) / "compiled.py")
    compiled = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(compiled)
    return compiled


def source_digest(package_dir):
    return compiled_tools(package_dir).source_digest(package_dir)


def cache_root():
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "flexbeam"


def cached_model_dir(package_dir):
    """A folder holding a copy of ``package_dir`` (as ``model/``) that stays put, so that
    numba's cache next to it stays valid. Written atomically (copy to a temporary folder,
    then rename); a concurrent process that renamed first wins, and its copy is used."""
    compiled = compiled_tools(package_dir)
    final = cache_root() / f"model-{compiled.source_digest(package_dir)}"
    if (final / "model" / "__init__.py").is_file():
        return final
    final.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{final.name[:18]}-", dir=final.parent))
    try:
        # with the compiled cache the FMU carries: pinned source times make it loadable
        shutil.copytree(package_dir, tmp / "model", copy_function=shutil.copy2,
                        ignore=shutil.ignore_patterns("*.pyc", "compile.lock"))
        compiled.pin_source_times(tmp / "model")
        try:
            os.rename(tmp, final)
        except OSError:
            if not (final / "model" / "__init__.py").is_file():
                raise
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return final


def import_model():
    """The ``model`` package: the one already imported, else the cached copy of the
    one in the FMU resources (else whatever ``import model`` finds)."""
    if "model" in sys.modules:
        return sys.modules["model"]
    packaged = HERE / "model"
    if (packaged / "__init__.py").is_file():
        try:
            where = cached_model_dir(packaged)
        except OSError as exc:  # no writable cache: run from the resources (compiles cold)
            print(f"flexbeam FMU: cannot use the cache {cache_root()} ({exc}); the compiled "
                  f"kernels are rebuilt for every unpacked FMU", file=sys.stderr)
            where = HERE
        sys.path.insert(0, str(where))
    import model
    return model


model = import_model()
from model.parameters import model_parameters  # noqa: E402


def status_reporter(resources, model_identifier):
    """flexbeam_report_status of the FMU's status shim, or None if the binary is
    pythonfmu's own (then failures can only be fmi2Discard or fmi2Fatal)."""
    binary = Path(resources).parent / "binaries" / "linux64" / f"{model_identifier}.so"
    if not binary.is_file():
        return None
    try:
        return ctypes.CDLL(str(binary)).flexbeam_report_status  # already loaded by the master
    except (OSError, AttributeError):
        return None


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
        super().__init__(**kwargs)
        _dedupe_sys_path()
        resources = Path(self.resources) if self.resources else HERE
        self.scene_path = resources / SCENE_FILE
        scene = model.load_scene(self.scene_path)
        self.modelName = scene.name
        self.description = scene.description or f"flexbeam scene {scene.name}"
        ex = scene.experiment
        self.default_experiment = DefaultExperiment(start_time=ex.start_time, stop_time=ex.stop_time,
                                                    step_size=ex.step)
        self.start_time = ex.start_time
        self.sim = model.Simulation(model.assemble(scene))
        self.report = status_reporter(resources, scene.name)
        self.applied = {}          # the overrides the current Simulation was built with
        self.initialized = False
        self.units = {}            # vr -> unit, for to_xml

        sim = self.sim
        self.n_out = len(sim.output_names)
        self.n_in = len(sim.input_names)
        for q in sim.quantities:
            self._register(Real(q.name, causality=Fmi2Causality.output, description=q.description,
                                variability=Fmi2Variability.continuous), q.unit)
        for q in sim.model.input_quantities:
            self._register(Real(q.name, causality=Fmi2Causality.input, description=q.description,
                                variability=Fmi2Variability.continuous), q.unit)
        self.first_param = self.n_out + self.n_in
        self.param_names, self.param_types, self.defaults, self.params = [], [], [], []
        kinds = {"Real": Real, "Integer": Integer, "String": String}
        for p in model_parameters(sim.model):
            self._register(kinds[p.type](p.name, causality=Fmi2Causality.parameter,
                                         variability=Fmi2Variability.fixed,
                                         description=p.description),
                           p.unit if p.type == "Real" else None)
            self.param_names.append(p.name)
            self.param_types.append(p.type)
            self.defaults.append(p.value)
            self.params.append(p.value)

    def _register(self, var, unit):
        var.getter = var.setter = _unused
        self.register_variable(var, nested=False)
        if unit:
            self.units[var.value_reference] = unit

    # -- errors -------------------------------------------------------------------
    def error(self, message, status=ERROR):
        """Log an error; the current FMI call returns ``status`` (with the shim)."""
        self.log(f"{self.modelName} '{self.instance_name}': {message}", Fmi2Status.error)
        if self.report is not None:
            self.report(status)

    def fail(self, message, exc_type=RuntimeError):
        """Log, then raise: pythonfmu returns fmi2Fatal. Its error path (0.7.0) releases
        the instance, its log queue and the class once, and fmi2FreeInstance (or
        fmi2Reset) releases them again: one extra reference on each, taken here, keeps
        that from freeing live objects and crashing the master."""
        self.error(message)
        for obj in (self, self.log_queue, type(self)):
            ctypes.pythonapi.Py_IncRef(ctypes.py_object(obj))
        raise exc_type(message)

    # -- life cycle ---------------------------------------------------------------
    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self.start_time = float(start_time)

    def exit_initialization_mode(self):
        overrides = {n: v for n, v, d in zip(self.param_names, self.params, self.defaults)
                     if _differs(v, d)}
        try:
            if overrides != self.applied:
                self._build(overrides)
            self.sim.reset(inputs=self.sim.inputs, start_time=self.start_time)
        except Exception as exc:
            what = "invalid parameters" if isinstance(exc, model.SceneError) else \
                f"initialization failed ({type(exc).__name__})"
            message = f"fmi2ExitInitializationMode: {what}: {exc}"
            if self.report is None:
                self.fail(message)  # no way to say fmi2Error: fmi2Fatal
            self.error(message)  # fmi2Error; the instance stays uninitialised
            return
        self.initialized = True

    def _build(self, overrides):
        inputs = self.sim.inputs.copy()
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
        try:
            sim.advance(current_time + step_size)
        except Exception as exc:  # DivergenceError, ValueError (non-finite input), anything
            diverged = isinstance(exc, model.DivergenceError)
            self.error(f"fmi2DoStep from t = {current_time:.9g} s by {step_size:.6g} s refused, "
                       f"state kept at t = {sim.time:.9g} s: {exc}",
                       DISCARD if diverged else ERROR)
            return False
        return True

    # -- variables ----------------------------------------------------------------
    def get_real(self, vrs):
        out = self.sim.outputs
        try:
            if max(vrs, default=0) < self.n_out:
                return out[vrs].tolist()
        except TypeError:
            pass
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
            elif vr < n_out:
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
        if not 0 <= k < len(self.params) or self.param_types[k] != kind:
            self.fail(f"value reference {vr} is not a {kind} variable", TypeError)
        return self.params[k]

    def _set_param(self, vr, kind, value):
        self._param(vr, kind)
        k = vr - self.first_param
        if self.initialized:
            self.error(f"parameter {self.param_names[k]} is fixed: set it before "
                       f"fmi2ExitInitializationMode (or after fmi2Reset); ignored")
            return
        self.params[k] = value

    # -- FMU state ----------------------------------------------------------------
    def _get_fmu_state(self):
        """The state as the bytes of model.state_format (plain numbers only: nothing in
        it can execute), so that in memory and serialized it takes one validation."""
        return model.state_format.encode(
            {"scene": self.modelName, "params": list(self.params),
             "applied": dict(self.applied), "initialized": self.initialized,
             "start_time": float(self.start_time), "sim": self.sim.get_state()},
            model.state_format.file_digest(self.scene_path))

    def _set_fmu_state(self, state):
        """Everything is checked before anything changes: a refused state leaves the
        instance as it was."""
        fmt = model.state_format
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
                    self._build(saved["applied"])
                self.sim.set_state(saved["sim"])
            except Exception:
                self.sim, self.applied = previous
                raise
        except Exception as exc:
            self.fail(f"fmi2SetFMUstate refused: {exc}")
        self.params = list(saved["params"])
        self.initialized = saved["initialized"]
        self.start_time = saved["start_time"]

    @staticmethod
    def _fmu_state_to_bytes(state):
        if not isinstance(state, bytes):
            raise TypeError(f"not a state of this FMU: a {type(state).__name__}")
        return state

    @staticmethod
    def _fmu_state_from_bytes(data):
        """Checked as far as it can be without the instance (layout, checksum, finite
        values); fmi2SetFMUstate checks the rest (scene, model code, sizes)."""
        model.state_format.parse(data)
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


def add_unit_definitions(root, units):
    """<UnitDefinitions> (after <CoSimulation>, as the schema orders it)."""
    if not units:
        return
    node = Element("UnitDefinitions")
    for unit in units:
        u = SubElement(node, "Unit", name=unit)
        if unit in BASE_UNITS:
            SubElement(u, "BaseUnit", {k: str(v) for k, v in BASE_UNITS[unit].items()})
    root.insert(list(root).index(root.find("CoSimulation")) + 1, node)


def add_initial_unknowns(root, variables):
    """pythonfmu 0.7.0 writes ModelStructure/Outputs only; FMI 2.0 also wants every
    output with initial="calculated" (the default for outputs) in InitialUnknowns."""
    structure = root.find("ModelStructure")
    indices = [i + 1 for i, v in enumerate(variables) if v.causality == Fmi2Causality.output
               and v.initial in (None, Fmi2Initial.calculated)]
    if indices:
        node = SubElement(structure, "InitialUnknowns")
        for i in indices:
            SubElement(node, "Unknown", index=str(i))
