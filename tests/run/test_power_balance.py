"""Power balance: the change of total energy equals the work of the joint torques
and of the driven hubs, minus what damping dissipates. The work is checked
twice: as integrated by the simulator and, independently, as the time integral
of torque x joint rate from the sampled outputs."""
import numpy as np
import pytest

import model
from support.models import load
from model.scene.profiles import spin_up


def torque_profile(t):
    return 20.0 * np.sin(3.0 * t), -8.0 * np.cos(5.0 * t)


def test_torque_driven_two_link():
    m = load("two_link_torque")
    times = np.arange(0.0, 2.0 + 1e-9, 1e-3)
    tau1, tau2 = torque_profile(times)
    signals = model.InputSignals(times, {"joint1.torque": tau1, "joint2.torque": tau2})
    residual = {}
    for dt in (5e-5, 2.5e-5):
        # samples every 0.1 ms: the joint rates carry the vibration the torques excite
        t, rows, sim = model.simulate(m, 2.0, dt=dt, interval=1e-4, signals=signals)
        o = sim.output_index
        E = rows[:, o["energy.total"]]
        W = rows[:, o["energy.input_work"]]
        residual[dt] = np.max(np.abs(E - E[0] - W))
    assert np.max(np.abs(W)) > 10.0  # the torques do real work (J)
    # the balance closes at the integrator's order (RK4: 16x per halving, measured 31x:
    # 6.1e-5 J at 5e-5 s, 2.0e-6 J at 2.5e-5 s, out of 59 J of work)
    assert residual[2.5e-5] < residual[5e-5] / 10
    assert residual[2.5e-5] < 1e-6 * np.max(np.abs(W))
    # independent: trapezoid of torque x rate over the 0.1 ms samples
    tau1, tau2 = torque_profile(t)
    P = tau1 * rows[:, o["joint1.rate"]] + tau2 * rows[:, o["joint2.rate"]]
    W_trapezoid = np.concatenate([[0], np.cumsum(0.5 * (P[1:] + P[:-1]) * np.diff(t))])
    assert np.max(np.abs(W_trapezoid - W)) < 1e-3


def test_damping_dissipates():
    """Beam damping: E - E0 = W_in - W_diss, and W_diss only grows."""
    # damping 2e-5 s: ratio 1e-4 in the first bending mode, 0.1 in the highest
    m = load("two_link_torque", **{"beam1.damping": 2e-5, "beam2.damping": 2e-5})
    times = np.array([0.0, 1.0])
    signals = model.InputSignals(times, {"joint1.torque": [15.0, 15.0]})
    t, rows, sim = model.simulate(m, 1.0, dt=1e-4, interval=1e-3, signals=signals)
    o = sim.output_index
    E, W, D = (rows[:, o[f"energy.{k}"]] for k in ("total", "input_work", "dissipated"))
    assert D[-1] > 1e-3 and np.all(np.diff(D) >= -1e-15)
    assert np.max(np.abs(E - E[0] - W + D)) < 1e-6 * (np.max(np.abs(W)) + D[-1])


@pytest.mark.parametrize("bending", ["five_point", "exact", "corotational"])
@pytest.mark.parametrize("radius", [0.0, 0.5])
def test_driven_hub_work(radius, bending):
    """Spin-up to 2 rad/s: the hub's work equals the energy change, and the torque
    output is the one that does that work."""
    m = load("spin_up", bending=bending,
             **{"beam1.elements": 8, "solver.dt": 1.5e-4, "joint1.hub_radius": radius})
    times = np.arange(0.0, 8.0 + 1e-9, 1e-3)
    angle, rate, acc = spin_up(times, 2.0, period=6.0)
    signals = model.InputSignals(times, {"joint1.angle": angle, "joint1.rate": rate,
                                         "joint1.acceleration": acc})
    t, rows, sim = model.simulate(m, 8.0, interval=1e-3, signals=signals)
    o = sim.output_index
    E, W = rows[:, o["energy.total"]], rows[:, o["energy.input_work"]]
    P = rows[:, o["joint1.torque"]] * rate
    W_trapezoid = np.concatenate([[0], np.cumsum(0.5 * (P[1:] + P[:-1]) * np.diff(t))])
    # rigid estimate: 1/2 I Omega^2 with I = m (L^2/3 + L r + r^2) about the hub
    mass, L = 12.0, 10.0
    rigid = 0.5 * mass * (L ** 2 / 3 + L * radius + radius ** 2) * 2.0 ** 2
    assert W[-1] == pytest.approx(rigid, rel=0.02)
    assert np.max(np.abs(E - E[0] - W)) < 1e-6 * W[-1]
    assert np.max(np.abs(W_trapezoid - W)) < 1e-3 * W[-1]
