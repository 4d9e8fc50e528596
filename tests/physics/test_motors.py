"""Motor joints: a rotor on the parent geared to the joint (its kinetic energy a
configuration-dependent, rank-one mass term, solved with the constant factor and a
Woodbury correction), and viscous and Coulomb friction at the joint."""
import tomllib

import numpy as np
import pytest

import model
from support.frequencies import hub_beam_frequencies, linear_frequencies
from support.models import SCENES, from_dict, load

HUB = {"name": "hub", "gravity": 0.0,
       "beams": {"link": {"length": 1.0, "mass": 1.0, "EI": 1e4, "EA": 1e7, "elements": 4}},
       "joints": {"hub": {"type": "torque", "at": [0.0, 0.0], "child": "link.start",
                          "angle0": 0.0, "rotor_inertia": 0.01, "gear_ratio": 10.0}}}


def test_rigid_hub_with_rotor_accelerates_with_the_reflected_inertia():
    """A stiff link on a hub under a constant torque: theta = alpha t^2 / 2 with
    alpha = tau / (J_rotor n^2 + m L^2 / 3)."""
    m = from_dict(HUB)
    tau = 1.0
    signals = model.InputSignals(np.array([0.0, 1.0]), {"hub.torque": [tau, tau]})
    t, rows, sim = model.simulate(m, 1.0, dt=0.0, interval=1e-2, signals=signals)
    alpha = tau / (0.01 * 10.0 ** 2 + 1.0 / 3.0)
    theta = rows[:, sim.output_index["hub.angle"]]
    # the torque step sets the link vibrating (measured 3e-6 rad at the hub); measured
    # 5.7e-6 relative at t = 1 s
    np.testing.assert_allclose(theta, alpha * t ** 2 / 2, rtol=0, atol=1e-5)
    assert theta[-1] == pytest.approx(alpha / 2, rel=2e-5)
    # without the rotor the same torque turns the link 4 times faster
    assert alpha < 0.26 * tau / (1.0 / 3.0)


def motor_two_link():
    raw = tomllib.loads((SCENES / "two_link_torque.toml").read_text())
    for j, (inertia, ratio) in {"joint1": (2e-3, 20.0), "joint2": (1e-3, 30.0)}.items():
        raw["joints"][j].update(rotor_inertia=inertia, gear_ratio=ratio, friction_viscous=0.5,
                                friction_coulomb=0.8)
    return raw


def test_power_balance_with_rotors_and_friction():
    """Rotor 2 rides on beam 1 (gyroscopic coupling): E - E0 = W_in - W_friction, the
    rotors' kinetic energy included, at the integrator's order."""
    m = from_dict(motor_two_link())
    times = np.arange(0.0, 1.0 + 1e-9, 1e-3)
    signals = model.InputSignals(times, {"joint1.torque": 20.0 * np.sin(3.0 * times),
                                         "joint2.torque": -8.0 * np.cos(5.0 * times)})
    t, rows, sim = model.simulate(m, 1.0, dt=5e-5, interval=1e-3, signals=signals)
    o = sim.output_index
    E, W, D = (rows[:, o[f"energy.{k}"]] for k in ("total", "input_work", "dissipated"))
    assert D[-1] > 1.0 and np.all(np.diff(D) >= -1e-15)  # J: friction dissipates
    # measured 2.5e-8 J at 5e-5 s (7.8e-10 J at 2.5e-5 s) out of 5.1 J of work
    assert np.max(np.abs(E - E[0] - W + D)) < 1e-6 * np.max(np.abs(W))


def test_motor_parameters_exist_only_on_motor_joints():
    plain = from_dict(tomllib.loads((SCENES / "two_link_torque.toml").read_text()))
    from model.scene.parameters import model_parameters
    names = [p.name for p in model_parameters(plain)]
    assert not any("rotor" in n or "friction" in n or "gear" in n for n in names)
    motor = [p.name for p in model_parameters(from_dict(motor_two_link()))]
    # appended after the older generations, before the newer solver.max_work
    assert names[-1] == motor[-1] == "solver.max_work"
    assert motor[:len(names) - 1] == names[:-1]
    assert motor[len(names) - 1:len(names) + 4] == [f"joint1.{k}" for k in (
        "rotor_inertia", "gear_ratio", "friction_viscous", "friction_coulomb", "friction_rate")]


def test_motor_on_a_clamped_end_is_refused():
    raw = tomllib.loads((SCENES / "cantilever.toml").read_text())
    raw["beams"]["beam2"] = dict(raw["beams"]["beam1"])
    raw["joints"]["joint2"] = {"type": "torque", "parent": "beam1.start",
                               "child": "beam2.start", "rotor_inertia": 1e-3}
    with pytest.raises(model.SceneError, match=r"\[joints.joint2\] a motor joint at beam end"):
        model.scene_from_dict(raw)


def test_hub_beam_frequencies_match_the_frequency_equation():
    """The rotor as the hub: inertia 0.025 kg m^2 geared 2:1 is a hub of 0.1 kg m^2."""
    raw = {"name": "hub_beam", "gravity": 0.0,
           "beams": {"link": {"length": 1.0, "mass": 1.0, "EI": 50.0, "EA": 1e5,
                              "elements": 16}},
           "joints": {"hub": {"type": "torque", "at": [0.0, 0.0], "child": "link.start",
                              "angle0": 0.0, "rotor_inertia": 0.025, "gear_ratio": 2.0}}}
    reference = hub_beam_frequencies(50.0, 1.0, 1.0, 0.1)
    omega = linear_frequencies(from_dict(raw))[:3]
    # measured 2.8e-7, 1.4e-5, 1.9e-4 relative (49.242, 162.50, 438.67 rad/s)
    np.testing.assert_allclose(omega, reference, rtol=1e-3)
    # between the pinned-free (hub 0) and clamped-free (hub infinite) first frequencies
    assert 1.8751 ** 2 < reference[0] / np.sqrt(50.0) < 3.9266 ** 2


@pytest.mark.parametrize("bending", ["five_point", "exact"])
def test_rotor_turns_with_the_joint_tangent_of_the_bending_measure(bending):
    """The shoulder's rotor (parent: the ground) turns at n times the joint rate, the
    rate of the end tangent the measure defines (under exact, the end element's
    direction): more rotor inertia adds exactly 1/2 dJ (n rate)^2 to the kinetic energy
    of a bent, moving arm."""
    models = [load("two_link_payload", bending=bending, **{"shoulder.rotor_inertia": J})
              for J in (2e-4, 6e-4)]
    sim = model.Simulation(models[0])
    for name in models[0].input_names:
        sim.set_input(name, 0.5)
    sim.advance(0.05)
    q, v = sim.state[models[0].slice_q], sim.state[models[0].slice_v]
    kinetic = []
    for m in models:
        s = model.Simulation(m)
        s.set_initial_state(q=q, v=v)
        kinetic.append(s.output("energy.kinetic"))
    expected = 0.5 * 4e-4 * (50.0 * s.output("shoulder.rate")) ** 2
    assert expected > 1e-3  # J: the shoulder turns
    # measured 3e-15 relative under both measures; a rotor on the stencil slope under
    # exact: 3.0 (the four-element links vibrate)
    assert kinetic[1] - kinetic[0] == pytest.approx(expected, rel=1e-10)
