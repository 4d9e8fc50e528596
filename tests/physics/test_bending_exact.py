"""The geometrically exact bending measure (bending = "exact": turning angles between
element chords) against independent references: the elastica solved as a
boundary-value problem, rigid rotations, energy conservation and the power balance
(these two for both floor-free measures, exact and corotational; their gradients:
tests/test_forces.py), the default measure at small deflection and on the spinning
beam, and its own mesh convergence at large deflection (python
tests/test_bending_exact.py prints it).

Measured at 32 elements (python benchmarks/studies/bending.py): the heavy elastica's tip
deflection within 6.5e-4 and its tip rotation within 1.0e-4 (relative) of the
boundary-value solution at qL^3/EI = 1, 3, 10; under a tip force 5.4e-4 and 1.3e-4 at
PL^2/EI = 1, 3, 10. The order is 2 in the mesh, with no floor at large deflection.
"""
import numpy as np
import pytest

import model
from support.models import Probe, from_dict, load
from support.bending import FLOOR_FREE, FREE_PAIR, LARGE, deformed, distance, tip_path
from support.elastica import cantilever, elastica, static_tip
from support.frequencies import model_frequencies
from model.scene.profiles import spin_up
from model.run.simulation import CHORD_DEFLECTION_BOUND


@pytest.mark.parametrize("load_kind", ["heavy", "tip"])
@pytest.mark.parametrize("alpha", [1.0, 3.0, 10.0])
def test_elastica_at_32_elements(load_kind, alpha):
    """The clamped cantilever bent far by its weight (alpha = q L^3 / EI) or by a tip
    force (alpha = P L^2 / EI, applied as the load term -P y_tip of the static solve)."""
    deflection, rotation = elastica(alpha, load_kind)
    d, r, _ = static_tip(cantilever(32, alpha, load_kind),
                         tip_force=alpha if load_kind == "tip" else 0.0)
    assert d == pytest.approx(deflection, rel=1e-3)
    assert r == pytest.approx(rotation, rel=1e-3)


def test_elastica_converges_at_second_order():
    deflection, _ = elastica(10.0)
    err = {n: abs(static_tip(cantilever(n, 10.0))[0] / deflection - 1) for n in (16, 32)}
    assert 3.5 < err[16] / err[32] < 4.5  # measured 4.0


def test_energy_is_invariant_under_rigid_rotation():
    p = Probe(from_dict(FREE_PAIR, bending="exact"))
    rng = np.random.default_rng(7)
    q = deformed(p, 0.1, 7).reshape(-1, 2)
    energy = p.energy(q.ravel())
    assert energy > 100.0
    for angle in rng.uniform(-np.pi, np.pi, 4):
        rot = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
        moved = (q - q[0]) @ rot.T + q[0] + rng.normal(size=2)
        assert p.energy(moved.ravel()) == pytest.approx(energy, rel=1e-12)


@pytest.mark.parametrize("bending", FLOOR_FREE)
def test_free_swing_conserves_energy_to_the_integrator_accuracy(bending):
    """two_link soft and released from horizontal (31 % flexural deflection), no damping:
    the energy error of RK4 falls at its order when the step is halved, so it is the
    integrator's, not the force's."""
    m = load("two_link", bending=bending, **LARGE,
             **{"beam1.elements": 8, "beam2.elements": 8})
    drift = {}
    for dt in (1e-4, 5e-5):
        t, rows, sim = model.simulate(m, 0.5, dt=dt, interval=1e-3)
        E = rows[:, sim.output_index["energy.total"]]
        drift[dt] = np.max(np.abs(E - E[0]))
    swing = rows[0, sim.output_index["energy.gravity"]]
    assert drift[5e-5] < 1e-7 * swing
    assert drift[1e-4] / drift[5e-5] > 10  # RK4: 16


@pytest.mark.parametrize("bending", FLOOR_FREE)
def test_power_balance_with_joint_torques_and_damping(bending):
    """Torques act on the end tangents, the joint rates are theirs, the damping of the
    measure's rates dissipates: the balance E - E0 = W_in - W_diss closes, W_diss never
    falls, and W_in is the integral of torque x rate."""
    m = load("two_link_torque", bending=bending, **{"beam1.damping": 2e-5, "beam2.damping": 2e-5,
                                                     "beam1.elements": 8, "beam2.elements": 8})
    times = np.arange(0.0, 0.5 + 1e-9, 1e-3)
    tau1, tau2 = 20.0 * np.sin(3.0 * times), -8.0 * np.cos(5.0 * times)
    signals = model.InputSignals(times, {"joint1.torque": tau1, "joint2.torque": tau2})
    t, rows, sim = model.simulate(m, 0.5, dt=2.5e-5, interval=1e-4, signals=signals)
    o = sim.output_index
    E, W, D = (rows[:, o[f"energy.{k}"]] for k in ("total", "input_work", "dissipated"))
    assert np.max(np.abs(W)) > 1.0 and D[-1] > 1e-6 and np.all(np.diff(D) >= -1e-15)
    assert np.max(np.abs(E - E[0] - W + D)) < 1e-6 * np.max(np.abs(W))
    P = 20.0 * np.sin(3.0 * t) * rows[:, o["joint1.rate"]] - \
        8.0 * np.cos(5.0 * t) * rows[:, o["joint2.rate"]]
    W_trapezoid = np.concatenate([[0], np.cumsum(0.5 * (P[1:] + P[:-1]) * np.diff(t))])
    assert np.max(np.abs(W_trapezoid - W)) < 1e-3 * np.max(np.abs(W))


def spin_up_deflection(omega, bending, t_end=8.0):
    """Tip deflection in the hub frame of the spin_up beam (16 elements) spun up to
    omega over 15 s: its minimum, reached near 7 s."""
    m = load("spin_up", bending=bending)
    times = np.arange(0.0, t_end + 1e-9, 1e-2)
    angle, rate, acc = spin_up(times, omega)
    signals = model.InputSignals(times, {"joint1.angle": angle, "joint1.rate": rate,
                                         "joint1.acceleration": acc})
    t, rows, sim = model.simulate(m, t_end, interval=1e-2, signals=signals)
    x, y = rows[:, sim.output_index["beam1.tip.x"]], rows[:, sim.output_index["beam1.tip.y"]]
    return np.min(-np.sin(angle) * x + np.cos(angle) * y)


@pytest.mark.parametrize("omega", [4.0, 10.0])
def test_spin_up_agrees_with_the_default(omega):
    """Geometric stiffening by the tension comes out of the turning angles as out of
    the default measure: measured 0.30 % (4 rad/s) and 0.42 % (10 rad/s) apart."""
    exact = spin_up_deflection(omega, "exact")
    assert exact < -0.3
    assert exact == pytest.approx(spin_up_deflection(omega, "five_point"), rel=5e-3)


@pytest.mark.parametrize("omega", [4.0, 10.0])
def test_spinning_frequencies_agree_with_the_default(omega):
    """The spinning beam's two lowest in-plane frequencies at 32 elements: measured
    0.06 % and 0.24 % (4 rad/s), 0.19 % and 0.18 % (10 rad/s) apart."""
    exact = model_frequencies(omega, 32, bending="exact")
    assert exact == pytest.approx(model_frequencies(omega, 32), rel=5e-3)


def large_deflection_differences():
    """Differences of the tip path over 1 s between successive meshes (16/32/64)."""
    paths = {n: tip_path(n, "exact", 1.0, **LARGE) for n in (16, 32, 64)}
    return {32: distance(paths[16], paths[32]), 64: distance(paths[32], paths[64])}


def test_small_deflection_matches_the_default():
    """two_link over 0.1 s: at 32 elements within 2e-5 m of the default at 32 elements
    (itself within 1.7e-7 m of the default at 128)."""
    reference = tip_path(32, "five_point", 0.1)
    assert distance(tip_path(32, "exact", 0.1), reference) < 2e-5  # measured 8.3e-6


def test_large_deflection_converges_without_floor():
    """Successive differences shrink at the second order: no floor (the chord-frame
    default stays 3.8e-3 m off there at 16 to 64 elements)."""
    diff = large_deflection_differences()
    order = np.log2(diff[32] / diff[64])
    assert order > 1.7  # measured 1.94
    assert diff[64] < 1.5e-3


@pytest.mark.parametrize("bending", ["five_point", "paper"])
def test_chord_frame_measures_warn_once_beyond_their_bound(bending):
    m = load("two_link", bending=bending, **LARGE, **{"beam1.elements": 8, "beam2.elements": 8})
    sim = model.Simulation(m, "dopri5", rtol=1e-6, atol=1e-9)
    returned = [sim.advance(k * 1e-2) for k in range(1, 51)]
    warned = [w for w in returned if w is not None]
    assert len(warned) == 1 and sim.warnings == warned
    assert "bending = 'corotational'" in warned[0] and "validity" in warned[0]
    assert sim.max_chord_deflection > CHORD_DEFLECTION_BOUND
    first = returned.index(warned[0])
    assert first > 0  # not before the beams bend
    sim.reset()
    assert sim.warnings == [] and sim.max_chord_deflection == 0.0


@pytest.mark.parametrize("bending", ["exact", "corotational"])
def test_floor_free_measures_report_the_deflection_and_do_not_warn(bending):
    m = load("two_link", bending=bending, **LARGE, **{"beam1.elements": 8, "beam2.elements": 8})
    t, rows, sim = model.simulate(m, 0.5, method="dopri5", rtol=1e-6, atol=1e-9)
    assert sim.max_chord_deflection > CHORD_DEFLECTION_BOUND and sim.warnings == []


def test_the_bound_is_where_the_chord_frame_error_reaches_one_percent():
    """The heavy cantilever loaded to the bound: five_point (at 32 elements, where its
    discretisation error is 4e-4 of the deflection) is about 1 % off the elastica."""
    alpha = 2.75  # chord-frame deflection 0.050 of the length
    m = cantilever(32, alpha, bending="five_point")
    d, _, _ = static_tip(m)
    sim = model.Simulation(m)
    assert sim.max_chord_deflection == 0.0  # straight at the start
    assert static_tip.chord == pytest.approx(CHORD_DEFLECTION_BOUND, rel=0.05)
    assert 0.007 < abs(d / elastica(alpha)[0] - 1) < 0.013


if __name__ == "__main__":
    diff = large_deflection_differences()
    print(f"two_link, EI = 5, released from horizontal: differences of the tip path "
          f"16-32 {diff[32]:.3e} m, 32-64 {diff[64]:.3e} m, "
          f"order {np.log2(diff[32] / diff[64]):.2f}")
