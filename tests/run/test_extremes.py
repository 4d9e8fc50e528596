"""Stability at the extremes of the parameter space: each run either stays
physical (no NaN, the power balance E - E0 = W_in - W_diss closed to a stated
fraction of the energy that moved, the tip inside the reachable disc) or stops
with a clear error naming the cause."""
import re

import numpy as np
import pytest

import model
from support.models import load
from model.scene.profiles import spin_up


def assert_physical(rows, sim, balance, reach):
    o = sim.output_index
    assert np.all(np.isfinite(rows))
    E, W, D = (rows[:, o[f"energy.{k}"]] for k in ("total", "input_work", "dissipated"))
    moved = np.max(np.abs(rows[:, o["energy.kinetic"]])) + np.max(np.abs(W)) + 1e-12
    assert np.max(np.abs(E - E[0] - W + D)) <= balance * moved
    for beam in sim.model.beam_names:
        r = np.hypot(rows[:, o[f"{beam}.tip.x"]], rows[:, o[f"{beam}.tip.y"]])
        assert np.max(r) <= reach


def two_link(**overrides):
    return load("two_link", **overrides)


@pytest.mark.parametrize("ratio", [1.0, 1e2, 2.5e3, 1e4, 1e6])
@pytest.mark.slow
def test_axial_to_bending_ratio_explicit_automatic_step(ratio):
    """EA/EI from 1 (a rubber band: 10 % stretch under the pendulum's weight) to 1e6,
    RK4 at the automatic step (0.9 x the stability limit at the start)."""
    m = two_link(**{"beam1.EA": 1e3 * ratio, "beam2.EA": 1e3 * ratio, "solver.dt": 0.0})
    t, rows, sim = model.simulate(m, 1.0)
    # the tip reaches at most the stretched length of the chain
    assert_physical(rows, sim, balance=1e-3, reach=2.0 * (1 + 200 * 9.81 / (1e3 * ratio)))


def test_floppy_chain():
    """EI = 1e-2 (5 orders below the paper): large deflections, a swinging chain."""
    m = two_link(**{"beam1.EI": 1e-2, "beam2.EI": 1e-2, "solver.dt": 0.0,
                    "beam1.elements": 8, "beam2.elements": 8})
    t, rows, sim = model.simulate(m, 2.0)
    assert_physical(rows, sim, balance=1e-3, reach=2.0 * 1.001)
    # it really bends: the flexural tip displacement is a sizeable part of the length
    assert np.max(np.abs(rows[:, sim.output_index["beam2.flex.displacement"]])) > 0.1


@pytest.mark.slow
def test_fast_spin_stays_bounded():
    """Spin-up to 10 rad/s, above the first bending frequency (3.5 rad/s): geometric
    stiffening keeps the deflection bounded and the residual vibration small."""
    m = load("spin_up")
    times = np.arange(0.0, 20.0 + 1e-9, 1e-3)
    angle, rate, acc = spin_up(times, 10.0)
    signals = model.InputSignals(times, {"joint1.angle": angle, "joint1.rate": rate,
                                         "joint1.acceleration": acc})
    t, rows, sim = model.simulate(m, 20.0, signals=signals)
    o = sim.output_index
    d = -np.sin(angle) * rows[:, o["beam1.tip.x"]] + np.cos(angle) * rows[:, o["beam1.tip.y"]]
    assert np.min(d) > -1.0  # measured -0.859 m
    assert np.ptp(d[t > 16]) / 2 < 0.02  # measured 0.0065 m (geometrically exact: 0.006)
    assert_physical(rows, sim, balance=1e-6, reach=10.0 * 1.001)


@pytest.mark.parametrize("elements", [2, 64])
@pytest.mark.slow
def test_mesh_extremes(elements):
    m = two_link(**{"beam1.elements": elements, "beam2.elements": elements, "solver.dt": 0.0})
    t, rows, sim = model.simulate(m, 0.5 if elements == 64 else 2.0)
    assert_physical(rows, sim, balance=1e-4, reach=2.0 * 1.001)


@pytest.mark.slow
def test_long_verlet_run_has_no_energy_drift():
    """100 s of two_link with velocity Verlet: the energy error oscillates, bounded,
    without drift (a symplectic method)."""
    m = two_link(**{"solver.method": "verlet", "solver.dt": 1e-4})
    t, rows, sim = model.simulate(m, 100.0, interval=1e-2)
    E = rows[:, sim.output_index["energy.total"]]
    err = np.abs(E - E[0]) / E[0]
    first, last = np.max(err[t < 10]), np.max(err[t > 90])
    assert np.max(err) < 1e-4  # measured 2e-6
    assert last < 3 * first  # bounded: no secular growth


def test_torque_step_folds_a_link_back():
    """1e3 N.m steps on both joints: beam2 folds back over beam1 and spins at up to
    970 rad/s, stretched by its centrifugal force. The adaptive method follows it
    (measured balance 0.06 J of 11400 J of work); RK4 at the automatic step stays
    stable but, at 0.27 rad of rotation per step, is 4 % off the balance."""
    m = load("two_link_torque", **{"solver.method": "dopri5", "solver.rtol": 1e-6,
                                   "solver.atol": 1e-9})
    signals = model.InputSignals([0.0, 0.2], {"joint1.torque": [1e3, 1e3],
                                              "joint2.torque": [1e3, 1e3]})
    t, rows, sim = model.simulate(m, 0.2, signals=signals)
    o = sim.output_index
    assert np.max(np.abs(rows[:, o["joint2.angle"]])) > np.pi  # folded back and beyond
    assert np.max(np.abs(rows[:, o["joint2.rate"]])) > 100
    # centrifugal stretch: the reach grows with it
    assert_physical(rows, sim, balance=1e-5, reach=2.0 * 1.2)


@pytest.mark.parametrize("method", ["rk4", "verlet"])
def test_step_above_the_explicit_limit_is_a_clear_error(method):
    m = two_link()
    sim = model.Simulation(m, method=method)
    limit = sim.integrator.stability_bound / model.run.stability.omega_max(m, sim.work, sim.state)
    sim = model.Simulation(m, method=method, dt=2 * limit)
    with pytest.raises(model.DivergenceError) as err:
        for k in range(1, 2001):
            sim.advance(k * 1e-3)
    message = str(err.value)
    assert "above the stability limit" in message and "largest stable step" in message
    stated = float(message.split("largest stable step is about ")[1].split(" s")[0])
    assert stated == pytest.approx(limit, rel=0.2)
    assert np.all(np.isfinite(sim.outputs))  # the state before the failed step is kept


@pytest.mark.parametrize("ratio", [1.0, 1e2, 2.5e3, 1e4, 1e6])
@pytest.mark.slow
def test_axial_to_bending_ratio_implicit(ratio):
    """The same range with genalpha at 1 ms (3 to 260 times the RK4 limit): stable, and
    its numerical damping (rho_inf = 0.8) takes at most a few 1e-3 of the energy."""
    m = two_link(**{"beam1.EA": 1e3 * ratio, "beam2.EA": 1e3 * ratio,
                    "solver.method": "genalpha", "solver.dt": 1e-3})
    t, rows, sim = model.simulate(m, 1.0)
    assert_physical(rows, sim, balance=5e-3, reach=2.0 * (1 + 200 * 9.81 / (1e3 * ratio)))


@pytest.mark.parametrize("torque", [1e200, 1e300])
def test_a_huge_torque_is_a_divergence_naming_it(torque):
    """The coordinates leave float64 within the step (a beam's squared chord overflows,
    its direction becomes 0): a DivergenceError naming the input, where the compiled
    kernels raised a ZeroDivisionError; the state is where the step began."""
    sim = model.Simulation(load("two_link_torque"))
    before = sim.state.copy()
    sim.set_input("joint1.torque", torque)
    with pytest.raises(model.DivergenceError, match=re.escape(f"joint1.torque = {torque:.3g}")):
        sim.advance(1e-3)
    assert np.array_equal(sim.state, before) and sim.time == 0.0
    sim.set_input("joint1.torque", 5.0)
    sim.advance(1e-3)
    assert np.all(np.isfinite(sim.outputs))
