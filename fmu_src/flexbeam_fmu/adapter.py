"""pythonfmu's view of the slave (:class:`~flexbeam_fmu.slave.Slave`), for the two places
pythonfmu is still used: writing and packaging the FMI 2.0 FMU at build time (its
builder instantiates this class and calls ``to_xml``), and pythonfmu's own binary,
which runs the FMU on win64.

That binary can report only fmi2OK, fmi2Discard (``do_step`` returns False) and
fmi2Fatal (an exception), so a refused call is fmi2Fatal there, with the slave's
message logged.
"""
import ctypes
from pathlib import Path

from pythonfmu import DefaultExperiment, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real, String
from pythonfmu.enums import Fmi2Status

from .description import (AUTHOR, LICENSE, add_initial_unknowns, add_model_exchange,
                          add_unit_definitions, summary)
from .slave import DISCARD, ERROR, LOG_CATEGORIES, Slave

_TYPES = {"Real": Real, "Integer": Integer, "String": String}
_CAUSALITY = {"output": Fmi2Causality.output, "input": Fmi2Causality.input,
              "parameter": Fmi2Causality.parameter, "local": Fmi2Causality.local}
_VARIABILITY = {"continuous": Fmi2Variability.continuous, "fixed": Fmi2Variability.fixed,
                "tunable": Fmi2Variability.tunable}


class FlexBeamSlave(Fmi2Slave):
    author, license = AUTHOR, LICENSE  # the version: the build's (build_fmu.py)
    log_categories = LOG_CATEGORIES

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        resources = Path(self.resources) if self.resources else \
            Path(__file__).resolve().parent.parent
        self.slave = slave = Slave(str(resources), self.instance_name)
        scene = slave.scene
        self.modelName = scene.name
        self.description = summary(scene)
        ex = scene.experiment
        self.default_experiment = DefaultExperiment(start_time=ex.start_time,
                                                    stop_time=ex.stop_time, step_size=ex.step)
        for vr, v in enumerate(slave.variables):
            var = _TYPES[v.type](v.name, causality=_CAUSALITY[v.causality],
                                 variability=_VARIABILITY[v.variability],
                                 description=v.description)
            var.getter, var.setter = self._accessors(vr, v)
            self.register_variable(var, nested=False)

    def _accessors(self, vr, v):
        s = self.slave
        if v.kind == "o":
            return (lambda: float(s.outputs[vr])), None
        if v.kind in "xdg":  # Model Exchange's: not run by pythonfmu's binary
            return (lambda: 0.0), None
        if v.kind == "i":
            k = vr - len(s.outputs)
            return (lambda: float(s.inputs[k])), (lambda x: s.inputs.__setitem__(k, x))
        k = vr - s.first_param

        def get():
            return s.params[k]

        def put(value):
            if s.initialized and v.kind != "u":
                self._raise(f"parameter {v.name} is fixed: set it before "
                            f"fmi2ExitInitializationMode (or after fmi2Reset)")
            values = s.params
            old, values[k] = values[k], value
            s.params = values
            if s.initialized:
                status = s.tune("fmi2SetReal")
                if status & 0xFF >= ERROR:
                    values[k] = old
                    s.params = values
                self._result(status, "fmi2SetReal")
        return get, put

    # -- results: pythonfmu's status conventions ------------------------------------------
    def _drain(self):
        for status, category, text in self.slave.messages:
            self.log(text, Fmi2Status(min(status, 4)), category)
        self.slave.messages.clear()

    def _raise(self, message):
        """fmi2Fatal with the message. pythonfmu's error path (0.7.0) releases the
        instance, its log queue and the class once, and fmi2FreeInstance (or fmi2Reset)
        releases them again: one extra reference on each, taken here, keeps that from
        freeing live objects and crashing the master."""
        self._drain()
        self.log(message, Fmi2Status.error)
        for obj in (self, self.log_queue, type(self)):
            ctypes.pythonapi.Py_IncRef(ctypes.py_object(obj))
        raise RuntimeError(message)

    def _result(self, status, what):
        self._drain()
        if status & 0xFF >= ERROR:
            self._raise(f"{what} failed (see the messages above)")
        return status & 0xFF

    def _call(self, what, method, *args):
        """slave.method(what, *args) (``what``: the FMI call, which the slave's messages
        name), its status as pythonfmu takes it."""
        return self._result(method(what, *args), what)

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self._call("fmi2SetupExperiment", self.slave.setup, start_time, tolerance)

    def exit_initialization_mode(self):
        self._call("fmi2ExitInitializationMode", self.slave.exit_initialization)

    def do_step(self, current_time, step_size):
        if step_size == 0:
            return True
        if not step_size > 0:
            self._raise(f"fmi2DoStep: communication step {step_size!r} s is negative")
        status = self.slave.step("fmi2DoStep", current_time, step_size)
        self._drain()
        if status & 0xFF == DISCARD:
            return False
        return self._result(status, "fmi2DoStep") < ERROR

    # -- FMU state: the slave's bytes --------------------------------------------------
    def _get_fmu_state(self):
        out = []
        self._call("fmi2GetFMUstate", self.slave.save_state, out)
        return out[0]

    def _set_fmu_state(self, state):
        self._call("fmi2SetFMUstate", self.slave.restore_state, state)

    def _fmu_state_to_bytes(self, state):
        if not isinstance(state, bytes):
            self._raise(f"not a state of this FMU: a {type(state).__name__}")
        return state

    def _fmu_state_from_bytes(self, data):
        self._call("fmi2DeSerializeFMUstate", self.slave.check_state_bytes, bytes(data))
        return bytes(data)

    # -- model description (build time) --------------------------------------------
    def to_xml(self, model_options=dict()):
        root = super().to_xml(model_options)
        table = self.slave.variables
        for element, v in zip(root.find("ModelVariables"), table):
            typed = element[0]
            if typed.tag == "Real":
                if v.start is not None:  # pythonfmu writes 16 digits; repr round-trips
                    typed.set("start", repr(float(v.start)))
                if v.unit:
                    typed.set("unit", v.unit)
        add_unit_definitions(root, sorted({v.unit for v in table if v.unit and v.type == "Real"}))
        add_initial_unknowns(root, table)
        root.find("CoSimulation").set("providesDirectionalDerivative", "true")
        if self.slave.exchange:
            add_model_exchange(root, table)
        return root
