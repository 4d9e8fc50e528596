"""Bodies fixed to beam ends: their mass on the node (constant mass matrix), their
rotary inertia and offset coupled to the end tangent (a low-rank, configuration-
dependent mass term, solved with the constant factor and a Woodbury correction)."""
import tomllib

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import model
from support.diagnostics import spin_and_shake
from support.frequencies import cantilever_frequencies, linear_frequencies
from support.models import SCENES, from_dict, load


def test_tip_body_frequencies_match_the_frequency_equation():
    raw = tomllib.loads((SCENES / "cantilever.toml").read_text())
    raw["bodies"] = {"tip": {"attach": "beam1.end", "mass": 0.5, "inertia": 0.01}}
    m = from_dict(raw, gravity=0.0, **{"beam1.elements": 16})
    b = m.scene.beams["beam1"]
    reference = cantilever_frequencies(b.EI, b.mass / b.length, b.length, 0.5, 0.01)
    # the characteristic equation in closed form (Blevins' tip mass and inertia) agrees
    lam = np.sqrt(reference / np.sqrt(b.EI / (b.mass / b.length))) * b.length
    mu, j = 0.5 / b.mass, 0.01 / (b.mass * b.length ** 2)
    c, ch, s, sh = np.cos(lam), np.cosh(lam), np.sin(lam), np.sinh(lam)
    closed = (1 + c * ch + mu * lam * (c * sh - s * ch) - j * lam ** 3 * (ch * s + sh * c)
              + mu * j * lam ** 4 * (1 - c * ch))
    assert np.all(np.abs(closed) < 1e-8 * np.cosh(lam))
    omega = linear_frequencies(m)[:3]
    # measured 2e-8, 1.8e-6, 1.2e-5 relative (14.054, 94.777, 228.71 rad/s)
    np.testing.assert_allclose(omega, reference, rtol=1e-3)
    # without the body's inertia the third frequency is far off: the test sees it
    bare = from_dict({**raw, "bodies": {"tip": {"attach": "beam1.end", "mass": 0.5}}},
                     gravity=0.0, **{"beam1.elements": 16})
    assert abs(linear_frequencies(bare)[2] / reference[2] - 1) > 0.05


PENDULUM = {"name": "pendulum", "gravity": 9.81,
            "beams": {"link": {"length": 1.0, "mass": 1.0, "EI": 1e4, "EA": 1e7,
                               "elements": 4}},
            "joints": {"pin": {"type": "free", "at": [0.0, 0.0], "child": "link.start",
                               "angle0": 0.0}},
            "bodies": {"payload": {"attach": "link.end", "mass": 0.5, "inertia": 2e-3,
                                   "offset": [0.1, 0.05]}}}


@pytest.mark.parametrize("bending", ["five_point", "exact"])
def test_payload_with_offset_follows_the_compound_pendulum(bending):
    """A stiff link pinned at its start with an offset payload, released horizontal:
    the rigid compound pendulum J0 theta'' = -g (moment of the weights)."""
    m = from_dict(PENDULUM, bending=bending)
    t, rows, sim = model.simulate(m, 1.0, dt=0.0, interval=1e-2)
    o = sim.output_index
    mb, L, mp, inertia, (a, b), g = 1.0, 1.0, 0.5, 2e-3, (0.1, 0.05), 9.81
    J0 = mb * L ** 2 / 3 + inertia + mp * ((L + a) ** 2 + b ** 2)

    def rhs(_, y):
        th, w = y
        return [w, -g * (mb * L / 2 * np.cos(th) + mp * ((L + a) * np.cos(th) -
                                                          b * np.sin(th))) / J0]

    th = solve_ivp(rhs, (0, 1), [0.0, 0.0], t_eval=t, rtol=1e-11, atol=1e-12).y[0]
    assert np.max(np.abs(th)) > 3.0  # it swings through the bottom
    # the stiff link's bending: measured 5.1e-5 rad, 6.8e-6 m (exact: 4.8e-5 rad, 6.8e-6 m)
    assert np.max(np.abs(rows[:, o["pin.angle"]] - th)) < 2e-4
    assert np.max(np.abs(rows[:, o["payload.angle"]] - th)) < 2e-4
    assert np.max(np.abs(rows[:, o["payload.x"]] - ((L + a) * np.cos(th) - b * np.sin(th)))) < 3e-5
    assert np.max(np.abs(rows[:, o["payload.y"]] - ((L + a) * np.sin(th) + b * np.cos(th)))) < 3e-5
    E = rows[:, o["energy.total"]]
    assert np.max(np.abs(E - E[0])) < 1e-6 * abs(rows[0, o["energy.gravity"]])


def test_body_acceleration_is_the_second_difference_of_its_position():
    m = from_dict(PENDULUM)
    h = 2e-5
    t, rows, sim = model.simulate(m, 0.1, dt=h, interval=h)
    o = sim.output_index
    for axis in "xy":
        x = rows[:, o[f"payload.{axis}"]]
        second = (x[2:] - 2 * x[1:-1] + x[:-2]) / h ** 2
        # measured 4.2e-3 of 9.75 m/s2 (the difference's own h^2 error on the vibration)
        assert np.max(np.abs(second - rows[1:-1, o[f"payload.acceleration.{axis}"]])) < 2e-2
    assert np.max(np.abs(rows[:, o["payload.acceleration.y"]])) > 5.0  # m/s2: it falls


def generalised_momentum(m, q, v):
    """p = dT/dv from the kinetic energy output (T is quadratic in v: the central
    difference with a unit step is exact)."""
    sim = model.Simulation(m)
    p = np.empty_like(v)
    for i in range(v.size):
        e = np.zeros_like(v)
        e[i] = 1.0
        sim.set_initial_state(q=q, v=v + e)
        plus = sim.output("energy.kinetic")
        sim.set_initial_state(q=q, v=v - e)
        p[i] = (plus - sim.output("energy.kinetic")) / 2.0
    return p


def momenta(m, state):
    q, v = state[m.slice_q], state[m.slice_v]
    p = generalised_momentum(m, q, v).reshape(-1, 2)
    x = q.reshape(-1, 2)
    return p.sum(axis=0), float(np.sum(x[:, 0] * p[:, 1] - x[:, 1] * p[:, 0]))


@pytest.mark.parametrize("bending", ["five_point", "exact", "corotational"])
def test_free_floating_arm_with_payload_and_rotor_conserves_momenta(bending):
    raw = tomllib.loads((SCENES / "free_network.toml").read_text())
    raw["bodies"] = {"payload": {"attach": "b.end", "mass": 0.4, "inertia": 5e-3,
                                 "offset": [0.08, -0.03]}}
    raw["joints"]["ac"].update(rotor_inertia=2e-4, gear_ratio=15.0)
    m = from_dict(raw, bending=bending)
    drift = {}
    for dt in (1e-4, 5e-5):
        sim = model.Simulation(m, method="rk4", dt=dt)
        spin_and_shake(m, sim)
        P0, L0 = momenta(m, sim.state)
        sim.advance(0.5)
        P, L = momenta(m, sim.state)
        drift[dt] = np.linalg.norm(P - P0) / np.linalg.norm(P0), abs(L - L0) / abs(L0)
    assert abs(sim.output("ab.angle") - 1.0) > 1e-3  # the joints move
    # the momenta are no longer linear in the state (the payload's and the rotor's depend
    # on q), so RK4 conserves them to its order: measured 5.4e-9 and 3.2e-9 at 5e-5 s,
    # 16x less than at 1e-4 s (exact: 2.1e-10 and 1.1e-8, corotational: 2.2e-8 and
    # 1.6e-8, 16x less each; with the body on the stencil slope and its joint torque on
    # the end element's direction instead, 1.06 and 2e-3 at either step)
    assert max(drift[5e-5]) < 5e-8
    assert drift[5e-5][0] < drift[1e-4][0] / 10 and drift[5e-5][1] < drift[1e-4][1] / 10
    # the mass matrix alone misses the payload's and the rotor's momenta
    from support.diagnostics import momenta as nodal_momenta
    assert abs(nodal_momenta(m, sim.state)[1] - L) > 1e-3 * abs(L)


def test_body_errors_and_parameters():
    raw = dict(PENDULUM, bodies={"payload": {"attach": "link.middle", "mass": 0.5}})
    with pytest.raises(model.SceneError, match=r"\[bodies.payload\]"):
        model.scene_from_dict(raw)
    raw = dict(PENDULUM, bodies={"payload": {"attach": "link.end", "mass": 0.0}})
    with pytest.raises(model.SceneError, match="payload.mass must be > 0"):
        model.scene_from_dict(raw)
    m = from_dict(PENDULUM, **{"payload.mass": 0.7})
    from model.scene.parameters import model_parameters
    values = {p.name: p.value for p in model_parameters(m)}
    assert values["payload.mass"] == 0.7 and values["payload.inertia"] == 2e-3


def test_exact_bending_with_a_payload_closes_the_power_balance():
    """Under the exact measure the body turns with the end element's direction, the end
    tangent the joint torques act on: a body on the stencil slope instead left the
    balance off by 7e-4 of the input work."""
    m = load("two_link_payload", bending="exact", **{"solver.dt": 2.5e-5})
    sim = model.Simulation(m)
    for name in m.input_names:
        sim.set_input(name, 0.5)
    E0 = sim.output("energy.total")
    worst = 0.0
    for k in range(1, 201):
        sim.advance(k * 1e-3)
        worst = max(worst, abs(sim.output("energy.total") - E0 - sim.output("energy.input_work")
                               + sim.output("energy.dissipated")))
    work = abs(sim.output("energy.input_work"))
    assert work > 0.03  # J: the motors drive the arm
    # measured 1.8e-10 J of 0.037 J (five_point: 1.8e-10 J)
    assert worst < 1e-8 * work
