"""A body's mass and inertia set during a run (Simulation.set_body, the FMU's tunable
<body>.mass and <body>.inertia), on scenes/pick_place.toml: a grasp keeps the momentum
and books exactly the inelastic loss, a release keeps the velocities and books what the
payload carries away, and the energy balance stays closed through both. The momentum
and the mass matrix are taken independently of the code under test: from the kinetic
energy output alone (T is quadratic in the velocities, so its central differences are
exact to round-off)."""
import math

import numpy as np
import pytest

import model
from support.fmu import ERROR, MODELS, SLAVES, fmu_path, status_of
from support.models import load

G = 9.81
GRIPPER, PAYLOAD = (0.2, 2e-4), (0.5, 8e-4)  # (mass, inertia): the scene's, and what joins
LOADED = (GRIPPER[0] + PAYLOAD[0], GRIPPER[1] + PAYLOAD[1])
# the gripper's centre of mass hanging straight down: the gravitational datum
HANGING_Y = -(0.8 + 0.03)
TORQUE = 20.0  # N m on the shoulder: more than gravity (13.5 N m loaded), up against the stop


@pytest.fixture(scope="module")
def pick_place():
    return load("pick_place")


def swinging(m, t=0.1):
    """A simulation of pick_place swung up by the shoulder torque for t seconds."""
    sim = model.Simulation(m)
    sim.set_input("shoulder.torque", TORQUE)
    sim.advance(t)
    return sim


def kinetic(m, q, v):
    sim = model.Simulation(m)
    sim.set_initial_state(q, v)
    return sim.output("energy.kinetic")


def mass_matrix(m, q):
    """M(q) on the free velocities from the kinetic energy output: M_ii = 2 T(e_i),
    M_ij = T(e_i + e_j) - T(e_i) - T(e_j)."""
    n = 2 * m.arrays.n_free
    e = np.eye(n)
    diagonal = np.array([kinetic(m, q, e[i]) for i in range(n)])
    M = np.diag(2 * diagonal)
    for i in range(n):
        for j in range(i + 1, n):
            M[i, j] = M[j, i] = kinetic(m, q, e[i] + e[j]) - diagonal[i] - diagonal[j]
    return M


def snapshot(sim):
    m = sim.model
    return (sim.state[m.slice_q].copy(), sim.state[m.slice_v].copy(),
            {n: sim.output(n) for n in ("energy.kinetic", "energy.input_work",
                                        "energy.dissipated", "gripper.y")},
            sim.energy_balance())


def test_a_grasp_keeps_the_momentum_and_dissipates_the_inelastic_loss(pick_place):
    sim = swinging(pick_place)
    q, v, before, balance = snapshot(sim)
    M_old = mass_matrix(sim.model, q)
    sim.set_body("gripper", *LOADED)
    M_new = mass_matrix(sim.model, q)
    q1, v1, after, balance1 = snapshot(sim)
    assert np.array_equal(q1, q)
    p = M_old @ v
    np.testing.assert_allclose(M_new @ v1, p, rtol=0, atol=1e-12 * np.abs(p).max())
    loss = 0.5 * v @ (M_old - M_old @ np.linalg.solve(M_new, M_old)) @ v
    assert loss > 1e-3  # a real impact: the arm moves at about 1 rad/s
    assert after["energy.dissipated"] - before["energy.dissipated"] == \
        pytest.approx(loss, rel=1e-9)
    assert before["energy.kinetic"] - after["energy.kinetic"] == pytest.approx(loss, rel=1e-9)
    # the payload's gravitational energy where it is grasped, handed over by the world
    brought = PAYLOAD[0] * G * (before["gripper.y"] - HANGING_Y)
    assert after["energy.input_work"] - before["energy.input_work"] == \
        pytest.approx(brought, rel=1e-9)
    assert abs(balance1 - balance) < 1e-12 * sim.energy_scale


def test_a_release_keeps_the_velocities_and_books_what_the_payload_carries(pick_place):
    sim = swinging(pick_place)
    sim.set_body("gripper", *LOADED)
    sim.advance(0.15)
    q, v, before, balance = snapshot(sim)
    # the payload's centre of mass (the gripper's) and angle rates, by central differences
    # of the position outputs along the motion
    eps = 1e-6
    ahead, behind = model.Simulation(sim.model), model.Simulation(sim.model)
    ahead.set_initial_state(q + eps * v, v)
    behind.set_initial_state(q - eps * v, v)
    vc = np.array([(ahead.output(f"gripper.{c}") - behind.output(f"gripper.{c}")) / (2 * eps)
                   for c in ("x", "y")])
    omega = (ahead.output("gripper.angle") - behind.output("gripper.angle")) / (2 * eps)
    sim.set_body("gripper", *GRIPPER)
    q1, v1, after, balance1 = snapshot(sim)
    assert np.array_equal(q1, q) and np.array_equal(v1, v)
    carried = 0.5 * PAYLOAD[0] * vc @ vc + 0.5 * PAYLOAD[1] * omega ** 2 + \
        PAYLOAD[0] * G * (before["gripper.y"] - HANGING_Y)
    assert before["energy.input_work"] - after["energy.input_work"] == \
        pytest.approx(carried, rel=1e-7)  # the differences' truncation: eps^2
    assert after["energy.dissipated"] == before["energy.dissipated"]
    assert abs(balance1 - balance) < 1e-12 * sim.energy_scale


def test_the_balance_stays_closed_through_a_pick_and_place(pick_place):
    """Grasp on the way up, press against the stop, release there, swing back: the
    balance E - E0 - W_in + W_diss stays within dopri5's error (rtol 1e-6)."""
    sim = swinging(pick_place, 0.05)
    sim.set_body("gripper", *LOADED)
    sim.advance(0.4)
    assert sim.output("shoulder.limit.torque") < 0  # pressed against the upper stop
    sim.set_body("gripper", *GRIPPER)
    sim.set_input("shoulder.torque", 0.0)
    sim.advance(0.6)
    assert sim.warnings == []
    assert abs(sim.energy_balance()) < 1e-5 * sim.energy_scale


def test_a_saved_state_keeps_its_masses_and_a_reset_the_scenes(pick_place):
    sim = swinging(pick_place, 0.05)
    sim.set_body("gripper", *LOADED)
    saved = sim.get_state()
    sim.advance(0.1)
    expected = sim.state.copy()
    sim.set_body("gripper", *GRIPPER)
    sim.set_state(saved)
    assert list(sim.body_values()) == list(LOADED)
    sim.advance(0.1)
    assert np.array_equal(sim.state, expected)
    sim.reset()
    assert list(sim.body_values()) == list(GRIPPER) and sim.model is pick_place


@pytest.mark.parametrize("mass, inertia", [(0.0, None), (-1.0, None), (math.inf, None),
                                           (None, -1e-3), (None, math.nan)])
def test_a_body_value_that_is_not_physical_is_refused(pick_place, mass, inertia):
    sim = swinging(pick_place, 0.01)
    state = sim.state.copy()
    with pytest.raises(ValueError, match="gripper: mass .* refused: give a finite mass > 0"):
        sim.set_body("gripper", mass, inertia)
    assert np.array_equal(sim.state, state) and list(sim.body_values()) == list(GRIPPER)
    with pytest.raises(KeyError, match="'payload' is not a body of this model; bodies: "
                                       "gripper"):
        sim.set_body("payload", 1.0)


# -- through the FMU ---------------------------------------------------------------------
STEPS = 50  # 50 ms of 1 ms steps before the grasp


def test_the_model_description_declares_the_masses_tunable(fmi_version):
    client = SLAVES[fmi_version](fmu_path("pick_place", fmi_version), name="md")
    try:
        for name in ("gripper.mass", "gripper.inertia"):
            v = client.var[name]
            assert (v.causality, v.variability) == ("parameter", "tunable")
        assert client.var["link.EI"].variability == "fixed"
    finally:
        client.free()
    from fmpy.validation import validate_fmu
    assert validate_fmu(str(fmu_path("pick_place", fmi_version))) == []


def test_the_fmu_takes_a_mass_between_steps_as_the_simulation_does(pick_place, fmi_version):
    # a one-letter name: the slave's messages name it too (they once came out as '')
    s = SLAVES[fmi_version](fmu_path("pick_place", fmi_version), name="t").init()
    sim = model.Simulation(pick_place)
    watch = ["shoulder.angle", "link.tip.y", "energy.total", "energy.input_work",
             "energy.dissipated"]
    try:
        s.set(reals={"shoulder.torque": TORQUE})
        sim.set_input("shoulder.torque", TORQUE)
        for k in range(STEPS):  # the same segments: dopri5's step control is per segment
            assert s.step(k * 1e-3, 1e-3) == 0
            sim.advance((k + 1) * 1e-3)
        s.set(reals={"gripper.mass": LOADED[0], "gripper.inertia": LOADED[1]})
        sim.set_body("gripper", *LOADED)
        assert s.errors() == []
        # to round-off: the FMU runs its scene's own configuration, the suite every feature
        np.testing.assert_allclose(s.get(watch), [sim.output(n) for n in watch], rtol=1e-12)
        for k in range(STEPS, 2 * STEPS):
            assert s.step(k * 1e-3, 1e-3) == 0
            sim.advance((k + 1) * 1e-3)
        np.testing.assert_allclose(s.get(watch), [sim.output(n) for n in watch], rtol=1e-10)
        assert list(s.get(["gripper.mass", "gripper.inertia"])) == list(LOADED)
        # a fixed parameter stays refused, with the reason
        assert status_of(s.set, {"link.EI": 300.0}) == ERROR
        assert "parameter link.EI is fixed: set it before the end of initialization" in \
            s.errors()[-1]
        # a mass that is not positive: refused, every value of the call back
        assert status_of(s.set, {"gripper.mass": -1.0, "shoulder.torque": 1.0}) == ERROR
        assert s.errors()[-1].startswith(f"pick_place 't': {s.call('SetFloat64')}: "
                                         f"gripper.mass = -1.0")
        assert "nothing set" in s.errors()[-1]
        assert list(s.get(["gripper.mass", "shoulder.torque"])) == [LOADED[0], TORQUE]
    finally:
        s.free()


def test_model_exchange_takes_a_mass_in_event_mode_only(pick_place, fmi_version):
    """Refused in continuous-time mode with the reason; in event mode the master's states
    take the velocities the momentum gives (those of Simulation.set_body) and the
    discrete update says they changed, once."""
    me = MODELS[2]("pick_place", name="me_tune") if fmi_version == 2 else \
        MODELS[3]("pick_place", name="me_tune")
    try:
        me.start()
        x = me.states()
        nq = 2 * pick_place.arrays.n_free
        q = x[:nq]
        x[nq:2 * nq] = 2.0 * np.column_stack([-q[1::2], q[0::2]]).ravel()  # 2 rad/s, rigid
        me.set_states(x)
        assert status_of(me.set, {"gripper.mass": LOADED[0]}) == ERROR
        assert ("tunable parameter gripper.mass cannot be set in continuousTimeMode: after "
                "initialization it is set in event mode") in me.errors()[-1]
        me.api("EnterEventMode")()
        me.set(reals={"gripper.mass": LOADED[0], "gripper.inertia": LOADED[1]})
        assert me.api("UpdateDiscreteStates")()[3]  # valuesOfContinuousStatesChanged
        assert not me.api("UpdateDiscreteStates")()[3]
        sim = model.Simulation(pick_place)
        sim.set_initial_state(q, x[nq:2 * nq])
        sim.set_body("gripper", *LOADED)
        np.testing.assert_allclose(me.states()[nq:2 * nq], sim.state[pick_place.slice_v],
                                   rtol=1e-12)
        assert me.states()[2 * nq + 1] > 0  # the inelastic loss, in energy.dissipated
    finally:
        me.free()
