"""A discrete state-space controller as a pythonfmu co-simulation FMU: the tip-vibration
controller of single_link that design.py writes (resources/controller.json: the
matrices Ad, Bd, Cd, Dd, its step, the names of its inputs and output).

Inputs: the measurements (``hub.angle``, ``link.flex.displacement``); parameter
``target`` [rad], the last input of the matrices; output ``hub.torque``. A sampled
controller: the doStep from t_k reads the inputs w_k = [y_k; target] and outputs
u_k = Cd x_k + Dd w_k at its end (held), then x_k+1 = Ad x_k + Bd w_k; before the
first step the output is 0 (the design's delay state starts at 0). Its step is the
design's: a doStep of another size is refused (fmi2Discard, pythonfmu's status for a
step refused, with a message giving the step to use).

Build: python examples/tip_control/run.py (designs it, then builds it).
"""
import json
import math
from pathlib import Path

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real
from pythonfmu.enums import Fmi2Status
try:
    from pythonfmu_description import complete  # in the FMU: a file of its resources
except ImportError:  # building it: pythonfmu imports this script from its own folder
    from flexbeam_tools.pythonfmu_description import complete

DESIGN = "controller.json"
UNITS = {"hub.angle": "rad", "link.flex.displacement": "m", "target": "rad",
         "hub.torque": "N.m"}


class TipController(Fmi2Slave):
    author = "flexbeam-fmu"
    license = "MIT"
    description = ("Discrete state-space controller x+ = Ad x + Bd [y; target], "
                   "u = Cd x + Dd [y; target] (examples/tip_control/design.py)")

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.modelName = "TipController"
        design = json.loads((Path(self.resources) / DESIGN).read_text())
        self.Ad, self.Bd, self.Cd, self.Dd = (design[k] for k in "ABCD")
        self.h = design["step"]
        self.input_names, self.output_name = design["inputs"], design["output"]
        self.x = [0.0] * len(self.Ad)
        self.values = {name: 0.0 for name in self.input_names + [self.output_name]}
        self.values["target"] = 0.2  # examples/tip_control/run.py's move
        out, inp, par = Fmi2Causality.output, Fmi2Causality.input, Fmi2Causality.parameter
        for name in self.input_names + [self.output_name]:
            if name == "target":
                causality, variability, description = par, Fmi2Variability.fixed, \
                    "the hub's target angle"
            elif name == self.output_name:
                causality, variability, description = out, Fmi2Variability.continuous, \
                    "the controller's torque, held over each step"
            else:
                causality, variability, description = inp, Fmi2Variability.continuous, \
                    "a measurement"
            self.register_variable(Real(name, causality=causality, variability=variability,
                                        description=description,
                                        getter=lambda n=name: self.values[n],
                                        setter=lambda v, n=name: self.values.__setitem__(n, v)))

    def do_step(self, current_time, step_size):
        if abs(step_size - self.h) > 1e-9 * self.h:
            self.log(f"tip controller: a step of {step_size:g} s; it is designed for "
                     f"{self.h:g} s. Fix: step it at {self.h:g} s (or design it for "
                     f"yours)", Fmi2Status.error)
            return False
        w = [self.values[name] for name in self.input_names]
        if not all(math.isfinite(v) for v in w):
            self.log(f"tip controller: inputs {dict(zip(self.input_names, w))} are not "
                     f"finite; step refused", Fmi2Status.error)
            return False
        u = _row(self.Cd[0], self.x) + _row(self.Dd[0], w)
        self.x = [_row(a, self.x) + _row(b, w) for a, b in zip(self.Ad, self.Bd)]
        self.values[self.output_name] = u
        return True

    def to_xml(self, model_options=dict()):
        return complete(super().to_xml(model_options), self,
                        [UNITS[v.name] for v in self.vars.values()])


def _row(coefficients, values):
    return sum(c * v for c, v in zip(coefficients, values))
