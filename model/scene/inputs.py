"""Input signals from a CSV file: a ``time`` column and one column per input name
(``joint1.torque``; ``joint1.angle``, ``joint1.rate``, ``joint1.acceleration`` for a
motion joint; ``push.force.x``, ``push.force.y`` for a point load), linearly interpolated; inputs without a column are zero (a motion
joint's angle then stays at its angle0).

Over each segment between two sample or breakpoint times a torque or force is linear in
time; a hub angle follows angle + rate t + acceleration t^2 / 2 from the
segment start, with rate and acceleration from their columns when given, else
the slope of the interpolated angle and zero.
"""
import numpy as np

from .signal_csv import read_columns


class InputSignals:
    def __init__(self, times, columns, source="<signals>"):
        self.times = np.asarray(times, dtype=float)
        self.columns = {k: np.asarray(v, dtype=float) for k, v in columns.items()}
        self.source = source
        if self.times.ndim != 1 or len(self.times) < 1:
            raise ValueError(f"{source}: needs at least one time")
        if np.any(np.diff(self.times) <= 0):
            raise ValueError(f"{source}: the time column must increase strictly")
        for name, col in self.columns.items():
            if not np.all(np.isfinite(col)):
                raise ValueError(f"{source}: column '{name}' has non-finite values")

    @classmethod
    def from_csv(cls, path):
        columns = read_columns(path)
        return cls(columns.pop("time"), columns, source=str(path))

    def check_names(self, input_names):
        unknown = sorted(set(self.columns) - set(input_names))
        if unknown:
            raise ValueError(f"{self.source}: column(s) {', '.join(unknown)} are not inputs of "
                             f"this model; inputs: {', '.join(input_names) or 'none'}")

    def value(self, name, t, default=0.0):
        col = self.columns.get(name)
        return default if col is None else float(np.interp(t, self.times, col))

    def values_at(self, t, input_names, defaults=None):
        defaults = np.zeros(len(input_names)) if defaults is None else defaults
        return np.array([self.value(n, t, d) for n, d in zip(input_names, defaults)])

    def segments(self, samples):
        """(t_a, t_b, is_sample) between consecutive sample and breakpoint times."""
        inner = self.times[(self.times > samples[0]) & (self.times < samples[-1])]
        points = np.union1d(samples, inner)
        sample_set = set(samples.tolist())
        for a, b in zip(points[:-1], points[1:]):
            yield a, b, b in sample_set

    def coefficients(self, ta, tb, sim):
        """Input polynomials over [ta, tb] for the simulation's model."""
        model = sim.model
        u = sim.u
        u[:] = 0.0
        defaults = model.default_inputs()
        h = tb - ta
        for (ch, order), name, default in zip(model.channel_of_input, model.input_names, defaults):
            joint, _, quantity = name.rpartition(".")
            # torques and point forces are linear over a segment
            linear = quantity == "torque" or joint.endswith(".force")
            if linear or quantity == "angle":
                va, vb = self.value(name, ta, default), self.value(name, tb, default)
                u[ch, 0] = va
                if linear or f"{joint}.rate" not in self.columns:
                    u[ch, 1] = (vb - va) / h
            elif name in self.columns:
                u[ch, order] = self.value(name, ta)
        return u
