"""A discrete PD controller as a pythonfmu co-simulation FMU (an example second FMU
for closed-loop co-simulation with a flexbeam FMU, e.g. two_link_torque).

Inputs ``angle`` and ``rate`` (the measured joint angle and rate), output
``torque`` = kp (target - angle_f) - kd rate_f + bias, clipped to +-torque_limit
(0: no limit), where angle_f and rate_f are the measurements through a
first-order low-pass filter of time constant ``filter_time`` (0: none; a
flexible plant's joint rate carries its bending vibrations, which an unfiltered
derivative term with a sample delay destabilizes). A sampled controller: the
torque computed from the inputs at the start of a step is output at its end
(and held); at initialization the filter starts at the inputs set in
initialization mode and the torque is computed from them.

Build: python examples/pd_controller/build.py [-o OUT.fmu]
"""
import math

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real
from pythonfmu.enums import Fmi2Status
try:
    from pythonfmu_description import complete  # in the FMU: a file of its resources
except ImportError:  # building it: pythonfmu imports this script from its own folder
    from flexbeam_tools.pythonfmu_description import complete


class PDController(Fmi2Slave):
    author = "flexbeam-fmu"
    license = "MIT"
    description = "Discrete PD controller: torque = kp (target - angle) - kd rate + bias"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.modelName = "PDController"
        self.angle = 0.0
        self.rate = 0.0
        self.torque = 0.0
        self.kp = 200.0
        self.kd = 40.0
        self.target = 0.5
        self.bias = 0.0
        self.torque_limit = 0.0
        self.filter_time = 0.0
        self.angle_f = 0.0
        self.rate_f = 0.0
        self.units = []
        out, inp, par = Fmi2Causality.output, Fmi2Causality.input, Fmi2Causality.parameter
        cont, fixed = Fmi2Variability.continuous, Fmi2Variability.fixed
        for name, causality, variability, unit, description in (
                ("torque", out, cont, "N.m", "controller torque, held over each step"),
                ("angle", inp, cont, "rad", "measured angle"),
                ("rate", inp, cont, "rad/s", "measured angular rate"),
                ("kp", par, fixed, "N.m/rad", "proportional gain"),
                ("kd", par, fixed, "N.m.s/rad", "derivative gain"),
                ("target", par, fixed, "rad", "target angle"),
                ("bias", par, fixed, "N.m", "constant feed-forward torque"),
                ("torque_limit", par, fixed, "N.m", "torque saturation (0: none)"),
                ("filter_time", par, fixed, "s", "time constant of the measurement low-pass "
                                                 "filter (0: none)")):
            self.register_variable(Real(name, causality=causality, variability=variability,
                                        description=description))
            self.units.append(unit)

    def control(self):
        torque = self.kp * (self.target - self.angle_f) - self.kd * self.rate_f + self.bias
        if self.torque_limit > 0:
            torque = min(max(torque, -self.torque_limit), self.torque_limit)
        return torque

    def exit_initialization_mode(self):
        self.angle_f, self.rate_f = self.angle, self.rate
        self.torque = self.control()

    def do_step(self, current_time, step_size):
        a = step_size / (self.filter_time + step_size) if self.filter_time > 0 else 1.0
        self.angle_f += a * (self.angle - self.angle_f)
        self.rate_f += a * (self.rate - self.rate_f)
        torque = self.control()
        if not math.isfinite(torque):
            self.log(f"PD controller: torque {torque} from angle {self.angle}, rate {self.rate} "
                     f"is not finite; step refused", Fmi2Status.error)
            return False
        self.torque = torque
        return True

    def to_xml(self, model_options=dict()):
        return complete(super().to_xml(model_options), self, self.units)
