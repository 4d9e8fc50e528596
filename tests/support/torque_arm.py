"""A soft two-link arm driven by joint torques, where the end tangents of a link turn
away from its chord while its chord deflection stays small: the case on which the
chord-frame bending measures are wrong without a large chord deflection.

The arm is scenes/two_link_payload.toml made soft: two links of 1 m and 5 kg, EI = 100
N m^2, EA = 2500 EI, hanging straight down at rest; the shoulder motor has a geared
rotor (2e-4 kg m^2, gear 50), the elbow none; viscous and Coulomb friction at both
joints (shoulder 0.5 N m s/rad and 1 N m, elbow 0.3 and 0.5: near rest the elbow's
smoothed Coulomb friction is a viscous 50 N m s/rad on its end tangents); a 1 kg payload
with 1e-3 kg m^2, 5 cm beyond the tip. Smooth torques over the first PERIOD: the
shoulder sin^2(pi t / PERIOD) x SHOULDER, the elbow -sin(2 pi t / PERIOD) x ELBOW. They
bend link 1 to a flexural displacement of 0.24 m at 0.28 s (corotational, 64 elements)
with a chord deflection of 0.048 L and end tangents 0.24 rad from the chord.
"""
from pathlib import Path

import numpy as np

import model
from model.scene.inputs import InputSignals

SCENE = Path(__file__).resolve().parents[2] / "scenes" / "two_link_payload.toml"
#: the torques' amplitudes [N m] and their duration [s]
SHOULDER, ELBOW, PERIOD = 60.0, 15.0, 0.5


def arm(elements, bending=None, **overrides):
    """The assembled arm with ``elements`` per link (``bending``: the scene's default if
    None), with further overrides by parameter name."""
    ov = {"beam1.EI": 100.0, "beam2.EI": 100.0, "beam1.EA": 2.5e5, "beam2.EA": 2.5e5,
          "elbow.rotor_inertia": 0.0, "shoulder.angle0": 0.0, "elbow.angle0": 0.0,
          "beam1.elements": elements, "beam2.elements": elements, **overrides}
    if bending is not None:
        ov["bending"] = bending
    return model.assemble(model.load_scene(SCENE, overrides=ov))


def torques(t_end, shoulder=SHOULDER, elbow=ELBOW, period=PERIOD, interval=1e-3):
    """The joint torques, sampled every ``interval`` (linear between the samples)."""
    t = np.arange(0.0, t_end + 0.5 * interval, interval)
    s = np.clip(t / period, 0.0, 1.0)
    on = t < period
    return InputSignals(t, {"shoulder.torque": shoulder * np.sin(np.pi * s) ** 2 * on,
                            "elbow.torque": -elbow * np.sin(2 * np.pi * s) * on})


def run(m, t_end, rtol=1e-8, **signals):
    """(times, outputs at those times, simulation) of the arm under the torques, dopri5
    at ``rtol``."""
    sig = torques(t_end, **signals)
    sim = model.Simulation(m, method="dopri5", rtol=rtol, atol=1e-3 * rtol)
    sim.reset(sig.values_at(0.0, sim.input_names))
    samples = sig.times
    rows = [sim.outputs.copy()]
    for a, b in zip(samples[:-1], samples[1:]):
        sim.advance(b, sig.coefficients(a, b, sim))
        rows.append(sim.outputs.copy())
    return samples, np.array(rows), sim
