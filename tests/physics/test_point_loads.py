"""Point loads: a force at a beam end, given in the global frame by two inputs, held
over a step like the torques, its work counted in energy.input_work."""
import tomllib

import numpy as np
import pytest

import model
from support.models import SCENES, Probe, from_dict


def with_load(name, at):
    raw = tomllib.loads((SCENES / f"{name}.toml").read_text())
    raw["loads"] = {"push": {"at": at}}
    return raw


def test_tip_force_gives_the_cantilever_deflection():
    """A small tip force P without gravity: Euler-Bernoulli deflection P L^3 / (3 EI) and
    slope P L^2 / (2 EI); the Hermite bending elements carry the cubic exactly."""
    m = from_dict(with_load("cantilever", "beam1.end"), gravity=0.0)
    assert m.input_names == ["push.force.x", "push.force.y"]
    p = Probe(m)
    force = -0.05  # N: deflection / L = 3e-4, geometric nonlinearity ~1e-7
    p.sim.set_input("push.force.y", force)
    m.hold_coefficients(p.sim.inputs, p.u)
    q = p.q0
    for _ in range(6):  # Newton on f(q) = 0
        q = q + np.linalg.solve(p.stiffness(q), p.force(q))
    assert np.max(np.abs(p.force(q))) < 1e-9
    p.sim.set_initial_state(q=q)
    b = m.scene.beams["beam1"]
    # measured 1.2e-7, 9e-8 and 7e-8 relative
    assert p.sim.output("beam1.tip.y") == pytest.approx(force * b.length ** 3 / (3 * b.EI),
                                                        rel=1e-5)
    assert p.sim.output("beam1.flex.slope") == pytest.approx(force * b.length ** 2 / (2 * b.EI),
                                                             rel=1e-4)
    # the clamp carries the moment P L
    assert p.sim.output("joint1.torque") == pytest.approx(-force * b.length, rel=1e-5)


def test_point_force_power_balance():
    """E - E0 = the point force's work on the swinging two-link pendulum."""
    m = from_dict(with_load("two_link", "beam2.end"))
    times = np.arange(0.0, 1.0 + 1e-9, 1e-3)
    signals = model.InputSignals(times, {"push.force.x": 30.0 * np.sin(4.0 * times),
                                         "push.force.y": 10.0 * np.cos(7.0 * times)})
    t, rows, sim = model.simulate(m, 1.0, dt=2.5e-5, interval=1e-3, signals=signals)
    o = sim.output_index
    E, W = rows[:, o["energy.total"]], rows[:, o["energy.input_work"]]
    assert np.max(np.abs(W)) > 5.0  # J: the force does real work
    # measured 1.6e-7 J of 19.8 J
    assert np.max(np.abs(E - E[0] - W)) < 1e-6 * np.max(np.abs(W))


def test_load_errors_name_the_entry():
    raw = with_load("cantilever", "beam9.end")
    with pytest.raises(model.SceneError, match=r"\[loads.push\].*no beam named"):
        model.scene_from_dict(raw)
    raw = with_load("cantilever", "beam1.end")
    raw["loads"]["joint1"] = {"at": "beam1.end"}
    with pytest.raises(model.SceneError, match="name both a load and a beam or joint"):
        model.scene_from_dict(raw)
    raw = with_load("cantilever", "beam1.end")
    raw["loads"]["push"]["where"] = 1
    with pytest.raises(model.SceneError, match="unknown key 'where'"):
        model.scene_from_dict(raw)


def test_scenes_without_loads_have_no_force_inputs():
    m = from_dict(tomllib.loads((SCENES / "two_link_torque.toml").read_text()))
    assert m.input_names == ["joint1.torque", "joint2.torque"]
