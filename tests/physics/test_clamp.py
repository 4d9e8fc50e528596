"""Clamped roots (clamp and motion joints): the root node prescribed and the root
tangent enforced exactly, without constraint equations."""
import numpy as np
import pytest

import model
from support.models import Probe, load
from model.scene.profiles import spin_up


def static_equilibrium(m, iterations=8):
    """Newton on f(q) = 0 with the central-difference tangent stiffness."""
    p = Probe(m)
    q = p.q0
    for _ in range(iterations):
        q = q + np.linalg.solve(p.stiffness(q), p.force(q))
    return p, q


@pytest.mark.parametrize("elements", [8, 16])
def test_cantilever_static_deflection(elements):
    """Self-weight q = m g / L: Euler-Bernoulli tip deflection q L^4 / (8 EI) = 24.5 mm,
    tip slope q L^3 / (6 EI); the clamp carries the moment q L^2 / 2. At deflection/L
    = 2.5 % the large-deflection correction is ~1e-3 relative."""
    m = load("cantilever", **{"beam1.elements": elements})
    p, q = static_equilibrium(m)
    assert np.max(np.abs(p.force(q))) < 1e-8  # converged
    sim = p.sim
    sim.set_initial_state(q=q)
    b = m.scene.beams["beam1"]
    load_per_length = b.mass * m.scene.gravity / b.length
    deflection = load_per_length * b.length ** 4 / (8 * b.EI)
    slope = load_per_length * b.length ** 3 / (6 * b.EI)
    tolerance = {8: 0.015, 16: 0.005}[elements]  # measured 1.2 % and 0.39 % low
    assert -sim.output("beam1.tip.y") == pytest.approx(deflection, rel=tolerance)
    assert -sim.output("beam1.flex.displacement") == pytest.approx(deflection, rel=tolerance)
    assert -sim.output("beam1.flex.slope") == pytest.approx(slope, rel=3 * tolerance)
    assert sim.output("joint1.torque") == pytest.approx(load_per_length * b.length ** 2 / 2,
                                                        rel=tolerance)


def spin_up_deflection(elements, axial="stretch", omega=4.0, t_end=8.0):
    """Tip deflection in the hub frame over the Kane-Ryan-Banerjee spin-up."""
    m = load("spin_up", **{"beam1.elements": elements, "axial": axial,
                           "solver.dt": 8e-5 * 16 / elements})
    times = np.arange(0.0, t_end + 1e-9, 1e-3)
    angle, rate, acc = spin_up(times, omega)
    signals = model.InputSignals(times, {"joint1.angle": angle, "joint1.rate": rate,
                                         "joint1.acceleration": acc})
    t, rows, sim = model.simulate(m, t_end, interval=1e-3, signals=signals)
    x, y = rows[:, sim.output_index["beam1.tip.x"]], rows[:, sim.output_index["beam1.tip.y"]]
    return t, -np.sin(angle) * x + np.cos(angle) * y


def test_spin_up_reaches_the_geometrically_exact_answer():
    """An independent geometrically exact code gives -0.400 m at t = 6.95 s for
    Omega = 4 rad/s. Measured: -0.3943 (8), -0.3984 (16), -0.3996 (32 elements);
    the paper's chord measure converges to -0.428 m at t = 7.89 s instead."""
    t, d = spin_up_deflection(16)
    k = np.argmin(d)
    assert d[k] == pytest.approx(-0.400, rel=5e-3)
    assert t[k] == pytest.approx(6.95, abs=0.05)
    t, d = spin_up_deflection(16, axial="chord")
    assert np.min(d) < -0.42


def test_hub_turning_at_t0_starts_the_beam_turning_with_it():
    """A hub already at 2 rad/s at t = 0: the beam starts in rigid rotation with it, so it
    does not bend (only the centrifugal stretch, no transient). The same hub motion
    without the rate input starts the beam at rest, and the jerk bends it."""
    m = load("spin_up", **{"beam1.elements": 8, "solver.dt": 1.5e-4})
    times = np.array([0.0, 1.0])

    def max_flex(columns):
        t, rows, sim = model.simulate(m, 1.0, signals=model.InputSignals(times, columns))
        return np.max(np.abs(rows[:, sim.output_index["beam1.flex.displacement"]])), rows, sim

    turning, rows, sim = max_flex({"joint1.angle": 2.0 * times, "joint1.rate": [2.0, 2.0]})
    assert turning < 1e-3  # measured 8e-5 m: the axial stretch settling in, via Coriolis
    assert rows[-1, sim.output_index["beam1.chord_angle"]] == pytest.approx(2.0, abs=1e-4)
    at_rest, _, _ = max_flex({"joint1.angle": 2.0 * times})
    assert at_rest > 1000 * turning  # measured 5.9 m: the beam is whipped
