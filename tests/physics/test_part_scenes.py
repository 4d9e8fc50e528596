"""The manipulator scenes: single_link (a motor hub, one flexible link, a tip payload)
and two_link_payload (the paper's arm with geared, frictional motors and a payload)."""
import numpy as np
import pytest

import model
from support.models import load
from model.scene.parameters import model_parameters


def test_single_link_variables_and_balance():
    m = load("single_link")
    assert m.input_names == ["hub.torque"]
    sim = model.Simulation(m)
    names = sim.output_names
    assert [n for n in names if n.startswith("payload.")] == [
        "payload.x", "payload.y", "payload.angle", "payload.acceleration.x",
        "payload.acceleration.y"]
    assert "link.gauge1.moment" in names and "link.gauge2.curvature" in names
    params = [p.name for p in model_parameters(m)]
    assert params[-8:] == ["hub.rotor_inertia", "hub.gear_ratio", "hub.friction_viscous",
                           "hub.friction_coulomb", "hub.friction_rate", "payload.mass",
                           "payload.inertia", "solver.max_work"]
    sim.set_input("hub.torque", 0.05)
    sim.advance(0.2)
    W = sim.output("energy.input_work")
    assert W > 1e-4 and abs(sim.energy_balance()) < 1e-6 * W
    # the rigid estimate: alpha = tau / (J_hub + m L^2 / 3 + m_p L^2)
    b = m.scene.beams["link"]
    inertia = 5.86e-4 + b.mass * b.length ** 2 / 3 + 0.02 * b.length ** 2
    assert sim.output("hub.angle") == pytest.approx(0.05 / inertia * 0.2 ** 2 / 2, rel=0.05)



def test_single_link_root_gauge_carries_the_link_torque():
    """Under a constant hub torque the root moment oscillates about the share of the
    torque that accelerates the link and payload (the rest turns the hub); the link
    lags, bending clockwise: a negative moment."""
    m = load("single_link")
    signals = model.InputSignals(np.array([0.0, 1.0]), {"hub.torque": [0.05, 0.05]})
    t, rows, sim = model.simulate(m, 1.0, signals=signals)
    moment = rows[:, sim.output_index["link.gauge1.moment"]]
    b = m.scene.beams["link"]
    link = b.mass * b.length ** 2 / 3 + 0.02 * b.length ** 2
    # measured mean -0.04952 N m (min -0.093: the vibration the torque step excites)
    assert np.mean(moment) == pytest.approx(-0.05 * link / (link + 5.86e-4), rel=0.01)
    assert np.min(moment) < 1.5 * np.mean(moment)


def test_two_link_payload_runs_with_friction_and_gearing():
    m = load("two_link_payload")
    assert m.input_names == ["shoulder.torque", "elbow.torque"]
    times = np.array([0.0, 0.5])
    signals = model.InputSignals(times, {"shoulder.torque": [30.0, 30.0],
                                         "elbow.torque": [5.0, 5.0]})
    t, rows, sim = model.simulate(m, 0.5, signals=signals)
    o = sim.output_index
    E, W, D = (rows[:, o[f"energy.{k}"]] for k in ("total", "input_work", "dissipated"))
    assert D[-1] > 0.1 and W[-1] > 1.0
    # at the scene's dt = 2.5e-4 s: measured 1.1e-5 J over 2 s, of 6.8 J of work
    assert np.max(np.abs(E - E[0] - W + D)) < 1e-4 * W[-1]
