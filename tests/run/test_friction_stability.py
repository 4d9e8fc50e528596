"""Joint friction and the explicit step: near rest the smoothed Coulomb friction
F_c tanh(rate / friction_rate) is a viscous F_c / friction_rate on the joint angle, the
angle between end tangents, whose inertia (without a rotor on the joint) is that of the
few nodes the end stencils reach. On the torque-driven arm of tests/support/torque_arm.py
(elbow: 0.5 N m over 0.01 rad/s and 0.3 N m s/rad, no rotor) that decays at 8.6e5 1/s
at 8 elements per link: RK4's automatic step from the vibrations alone (4.3e-4 s) was
refused at t = 0 as diverged "although below the stability limit", judged against the
energy of the arm at rest (1.4e-58 J), and genalpha's Newton failed at 1e-4 s."""
import numpy as np
import pytest

import model
from model.analysis.linear import _Point
from model.run.integrators.genalpha import DAMPING_STEPS
from model.run.stability import damping_rate, joint_damping
from support.torque_arm import arm, torques

ELEMENTS = 8


def simulate(method, dt, t_end=0.02, **overrides):
    m = arm(ELEMENTS, **overrides)
    return model.simulate(m, t_end, method=method, dt=dt, signals=torques(t_end))


def test_near_rest_friction_decays_at_its_viscosity_over_the_tangent_inertia():
    """Independent of the power iteration: the joint angle's gradient g (central
    differences of the elbow.angle output) and the effective mass M (rotors and payload
    included) give the rate c g^T M^-1 g of the rank-one damping c g g^T."""
    m = arm(ELEMENTS)
    sim = model.Simulation(m)
    p = _Point(m, sim.state, m.default_inputs())
    q0, v0 = sim.state[m.slice_q].copy(), np.zeros(p.nq)
    k = sim.output_index["elbow.angle"]
    g = np.array([(p.outputs(q0 + h, v0)[k] - p.outputs(q0 - h, v0)[k]) / 2e-7
                  for h in 1e-7 * np.eye(p.nq)])
    elbow = m.scene.joints["elbow"]
    c = elbow.friction_viscous + elbow.friction_coulomb / elbow.friction_rate
    expected = c * g @ np.linalg.solve(p.effective_mass(q0, v0), g)
    (name, viscosity, rate), shoulder = joint_damping(m, sim.work, sim.state)
    assert name == "elbow" and viscosity == pytest.approx(c)
    assert rate == pytest.approx(expected, rel=1e-4)
    assert rate == pytest.approx(8.6e5, rel=0.02)
    # the shoulder's rotor (2e-4 kg m^2 through a gear of 50) carries its friction
    assert shoulder[0] == "shoulder" and shoulder[2] < 1e-3 * rate
    # both together: the elbow's, the fastest
    assert damping_rate(m, sim.work, sim.state) == pytest.approx(rate, rel=1e-3)


@pytest.mark.parametrize("method", ["rk4", "verlet", "genalpha"])
def test_the_automatic_step_is_stable_under_joint_friction(method):
    t, rows, sim = simulate(method, 0.0)
    assert t[-1] == pytest.approx(0.02) and sim.warnings == []
    rate = damping_rate(sim.model, sim.work, sim.model.initial_state())
    bound = sim.integrator.real_stability_bound
    # genalpha: as far as its Newton iteration follows the friction
    assert sim.integrator.dt * rate <= (DAMPING_STEPS * 1.01 if bound == np.inf else bound)


def test_a_step_above_the_friction_limit_is_refused_naming_the_friction():
    with pytest.raises(model.DivergenceError) as refused:
        simulate("rk4", 2.5e-4)
    message = str(refused.value)
    assert "stability limit of 'rk4'" in message and "joint elbow" in message
    assert "rotor_inertia" in message and "friction_rate" in message
    limit = float(message.split("solver.dt <= ")[1].split(",")[0])
    assert limit == pytest.approx(2.785 / 8.6e5, rel=0.02)
    # judged against the energy in play at the step's end, not the arm's at rest
    in_play = float(message.split("energy in play (")[1].split(" J")[0])
    assert in_play > 1e-4


def test_genalpha_newton_failure_names_the_friction():
    with pytest.raises(model.DivergenceError, match=r"genalpha.*joint elbow.*decays at "
                                                    r".* 1/s: \d+ times per step"):
        simulate("genalpha", 1e-4)


def test_a_rotor_on_the_joint_carries_its_friction():
    """With the elbow's rotor of two_link_payload (1e-4 kg m^2, gear 50) the friction
    acts on 0.25 kg m^2 more: the automatic step is the vibrations' again."""
    with_rotor = arm(ELEMENTS, **{"elbow.rotor_inertia": 1e-4})
    without_friction = arm(ELEMENTS, **{"elbow.friction_coulomb": 0.0,
                                        "elbow.friction_viscous": 0.0})
    steps = [model.Simulation(m, "rk4", 0.0).integrator.dt
             for m in (with_rotor, without_friction)]
    assert steps[0] == pytest.approx(steps[1], rel=1e-3)
