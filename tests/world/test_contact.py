"""Obstacles (model/physics/contact.py): half-planes that push on the nodes that penetrate
them, against independent references:

- statics: a cantilever's tip pressed into a wall against the Euler-Bernoulli tip
  stiffness 3 EI / L^3 in series with the contact's;
- the energy balance of a bar dropped on a floor, bouncing, with and without damping;
- friction: a bar sliding on a floor decelerates as the regularised Coulomb law says;
- the analytic tangent against central differences of the compiled force;
- the automatic step's account of an obstacle; the scene's errors.

All in one configuration (the default measure with the world's features) and small
meshes: the bar has 4 elements, the cantilever the 16 the static check asks for.
"""
import copy
import math

import numpy as np
import pytest

import model
from model.analysis.linear import static_equilibrium
from model.physics.tangent import tangent_data, tangent_at
from model.run import stability
from support.models import Probe, from_dict

G = 9.81

#: a cantilever along +X (scenes/cantilever.toml's beam, 16 elements, no gravity) whose
#: tip meets a wall: its surface through (L, -PRESS) and tilted by ALPHA from the
#: horizontal, so that only the tip node is inside (the next node is 0.0625 m back,
#: where the surface is 0.0127 m higher)
L, EI, EA, ALPHA, PRESS, K_WALL = 1.0, 50.0, 1.0e5, 0.2, 2e-3, 3000.0
CANTILEVER = {
    "name": "pressed", "gravity": 0.0,
    "beams": {"beam1": {"length": L, "mass": 1.0, "EI": EI, "EA": EA, "elements": 16}},
    "joints": {"root": {"type": "clamp", "parent": "ground", "at": [0.0, 0.0],
                        "child": "beam1.start", "angle0": 0.0}},
    "obstacles": {"wall": {"point": [L, -PRESS], "stiffness": K_WALL,
                           "normal": [-math.sin(ALPHA), -math.cos(ALPHA)]}}}

#: a stiff bar of two 0.5 m beams welded by a stiff spring joint, free, 0.2 m above a floor
#: and tilted by 0.3 rad: it lands on one end, turns, and bounces
BAR = {
    "name": "bar", "gravity": G,
    "solver": {"method": "dopri5", "rtol": 1e-9, "atol": 1e-12},
    "beams": {"a": {"length": 0.5, "mass": 0.5, "EI": 200.0, "EA": 1e5, "elements": 2,
                    "position0": [0.0, 0.2], "angle0": 0.3},
              "b": {"length": 0.5, "mass": 0.5, "EI": 200.0, "EA": 1e5, "elements": 2}},
    "joints": {"weld": {"type": "spring", "parent": "a.end", "child": "b.start",
                        "angle0": 0.0, "stiffness": 1e4}},
    "obstacles": {"floor": {"point": [0.0, 0.0], "normal": [0.0, 1.0], "stiffness": 1e5}}}


def bar(**floor):
    raw = copy.deepcopy(BAR)
    raw["obstacles"]["floor"].update(floor)
    return from_dict(raw)


def run(m, t_end, q=None, v=None, interval=1e-3):
    """(times, outputs by name) of a run from the initial state, or from (q, v)."""
    sim = model.Simulation(m)
    if q is not None or v is not None:
        sim.set_initial_state(q, v)
    times = sim.time + interval * np.arange(1, int(round(t_end / interval)) + 1)
    rows = np.empty((times.shape[0] + 1, len(sim.output_names)))
    rows[0] = sim.outputs
    outcome, _ = sim.sample(times, rows[1:])
    assert outcome.error is None, outcome.error
    return np.concatenate([[0.0], times]), dict(zip(sim.output_names, rows.T)), sim


def impacts(contacts):
    """The number of times the contacts go from none to some."""
    touching = contacts > 0
    return int(np.sum(touching[1:] & ~touching[:-1]))


# -- statics: the tip pressed into a wall ---------------------------------------------------
def test_a_cantilevers_tip_pressed_into_a_wall_gets_the_euler_bernoulli_force():
    """The wall's normal n is tilted by ALPHA from the beam's normal, so the tip moves
    along n by F (cos^2 ALPHA L^3 / (3 EI) + sin^2 ALPHA L / EA) under the wall's force F
    (bending and the bar's shortening, the flexibility of a cantilever's tip), and the
    wall gives F = k x the penetration left: F = PRESS cos(ALPHA) / (1 / k + that
    flexibility). Within 0.5 % at 16 elements (the deflection is 0.2 % of L: large-
    deflection terms are ~1e-5 of it); the static equilibrium is Newton's method on the
    analytic tangent, contact included."""
    m = from_dict(CANTILEVER)
    state = static_equilibrium(m)
    p = Probe(m)
    p.evaluate(state[m.slice_q])
    force = p.work.o_out[0]
    c, s = math.cos(ALPHA), math.sin(ALPHA)
    flexibility = c * c * L ** 3 / (3 * EI) + s * s * L / EA
    expected = PRESS * c / (1.0 / K_WALL + flexibility)
    assert force[2] == 1  # only the tip penetrates
    # what the beam exerts on the wall: along -n, into it
    assert force[0] == pytest.approx(expected * s, rel=5e-3)
    assert force[1] == pytest.approx(expected * c, rel=5e-3)
    assert math.hypot(force[0], force[1]) == pytest.approx(expected, rel=5e-3)


# -- energy: a bar dropped on a floor -------------------------------------------------------
@pytest.mark.parametrize("damping", [0.0, 20.0])
def test_a_bar_bouncing_on_a_floor_keeps_the_energy_balance(damping):
    """Through repeated bounces the energy balance E - E0 + dissipated stays closed to
    1e-6 of the energy in play (dopri5 at rtol 1e-9); undamped nothing is dissipated, and
    the bar bounces back near its height; damped, the dissipated energy only grows and no
    bounce gains energy."""
    t, out, sim = run(bar(damping=damping), 1.2)
    e0 = out["energy.total"][0]
    balance = out["energy.total"] - e0 - out["energy.input_work"] + out["energy.dissipated"]
    assert np.abs(balance).max() < 1e-6 * abs(e0)
    assert impacts(out["floor.contacts"]) >= 3
    assert out["energy.elastic"].max() > 0.1 * abs(e0)  # the floor's springs take it all in
    dissipated = out["energy.dissipated"]
    if damping == 0.0:
        assert dissipated[-1] == 0.0
        assert out["energy.total"].max() < e0 + 1e-6 * abs(e0)
    else:
        assert np.all(np.diff(dissipated) >= -1e-12) and dissipated[-1] > 0.05 * e0
        assert np.all(np.diff(out["energy.total"] + dissipated) < 1e-6 * abs(e0))


def test_the_force_on_the_floor_carries_the_weight_of_a_resting_bar():
    """Lying on the floor, damped, the bar comes to rest with the floor carrying its
    weight: floor.force.y = -m g, all five nodes in contact."""
    m = bar(damping=100.0)
    q = _lying(m)
    t, out, _ = run(m, 0.3, q=q)
    assert out["floor.contacts"][-1] == 5
    assert out["floor.force.y"][-1] == pytest.approx(-1.0 * G, rel=1e-4)
    assert out["floor.force.x"][-1] == pytest.approx(0.0, abs=1e-6)


def _lying(m):
    """The bar's nodes on the floor, each sunk by its weight over the floor's stiffness."""
    A = m.arrays
    q = np.zeros(2 * A.n_free)
    x = np.cumsum([0.0] + [b.length / b.elements for b in m.scene.beams.values()
                           for _ in range(b.elements)])
    order = np.concatenate([m.topology.beam_nodes[0], m.topology.beam_nodes[1][1:]])
    q[2 * order] = x
    q[2 * order + 1] = -A.node_mass[order] * G / A.o_k[0]
    return q


# -- friction -------------------------------------------------------------------------------
def test_a_bar_sliding_on_a_floor_decelerates_at_mu_g():
    """Sliding at 1 m/s on a floor with friction 0.4 (friction_rate 0.01 m/s), the bar's
    centre of mass follows dv/dt = -mu g tanh(v / v_r), whose solution is
    v = v_r asinh(sinh(v0 / v_r) exp(-mu g t / v_r)): the deceleration is mu g while it
    slides fast (9.81 x 0.4 = 3.92 m/s^2), the law's smoothing near the stop. Within
    2e-3 m/s over 0.24 s, down to 0.06 m/s (the floor's damper settles the bar's weight
    on it within ~10 ms)."""
    mu, vr, v0 = 0.4, 0.01, 1.0
    m = bar(damping=100.0, friction=mu, friction_rate=vr)
    q = _lying(m)
    v = np.zeros_like(q)
    v[0::2] = v0
    sim = model.Simulation(m)
    sim.set_initial_state(q, v)
    # the centre of mass's velocity: the momentum (row sums of M times v) over the mass
    masses = m.arrays.node_mass[:m.arrays.n_free]
    times = np.arange(0.02, 0.245, 0.02)
    measured = []
    for t in times:
        sim.advance(t)
        measured.append(masses @ sim.state[m.slice_v][0::2] / masses.sum())
    expected = vr * np.arcsinh(np.sinh(v0 / vr) * np.exp(-mu * G * times / vr))
    assert expected[-1] < 0.07
    assert np.abs(np.array(measured) - expected).max() < 2e-3


# -- the tangent ----------------------------------------------------------------------------
TWO_LINK_FLOOR = {
    "name": "two_link_floor", "gravity": G,
    "beams": {b: {"length": 1.0, "mass": 5.0, "EI": 1e3, "EA": 2.5e6, "elements": 4}
              for b in ("beam1", "beam2")},
    "joints": {"joint1": {"type": "free", "parent": "ground", "at": [0.0, 0.0],
                          "reference_deg": -90.0, "child": "beam1.start", "angle0_deg": 0.0},
               "joint2": {"type": "free", "parent": "beam1.end", "child": "beam2.start",
                          "angle0_deg": 15.0}},
    "obstacles": {"floor": {"point": [0.0, -1.677], "normal": [0.2, 1.0], "stiffness": 1e5,
                            "damping": 50.0, "friction": 0.4, "friction_rate": 0.5}}}


def test_the_tangent_includes_contact():
    """K = -df/dq and C = -df/dqdot against central differences (steps 1e-7 m, 1e-5 m/s)
    at a moving state with two of beam2's nodes in the floor (penetrations of 8 and 232 mm,
    far from the law's kinks for such steps): within 1e-7 of the largest entry, as the
    beams' own tangent (tests/physics/test_tangent.py)."""
    m = from_dict(TWO_LINK_FLOOR)
    p = Probe(m)
    q = p.q0
    v = 0.3 * np.random.default_rng(1).standard_normal(q.shape)
    gaps = q.reshape(-1, 2) @ m.arrays.o_n[0] - m.arrays.o_c[0]
    inside = gaps[m.arrays.o_node] < 0
    assert inside.sum() == 2 and np.abs(gaps[m.arrays.o_node]).min() > 1e-3
    nq = p.nq
    K, C = np.zeros((nq, nq)), np.zeros((nq, nq))
    tangent_at(m.arrays, p.work, tangent_data(m), 0.0, q, v, p.u, p.phi, K, C, False)
    Kd, Cd = np.empty((nq, nq)), np.empty((nq, nq))
    for i in range(nq):
        e = np.zeros(nq)
        e[i] = 1e-7
        Kd[:, i] = -(p.force(q + e, v) - p.force(q - e, v)) / 2e-7
        e[i] = 1e-5
        Cd[:, i] = -(p.force(q, v + e) - p.force(q, v - e)) / 2e-5
    assert np.abs(K - Kd).max() < 1e-7 * np.abs(Kd).max()
    assert np.abs(C - Cd).max() < 1e-7 * np.abs(Cd).max()
    # the contact is in it: without it K would miss k on the penetrating nodes
    assert np.abs(C).max() > 0.0


# -- the automatic step ---------------------------------------------------------------------
def test_the_automatic_step_accounts_for_an_obstacle_in_reach():
    """Out of contact at the start, the floor's frequency is not in M^-1 K there: the
    estimate adds k x the largest eigenvalue of M^-1 on the floor's nodes to the two
    links' omega_max^2 for a floor in reach; a floor farther than twice the arm's length
    adds nothing."""
    near = from_dict(TWO_LINK_FLOOR)
    raw = copy.deepcopy(TWO_LINK_FLOOR)
    raw["obstacles"]["floor"]["point"] = [0.0, -10.0]
    far = from_dict(raw)
    w = near.new_work()
    start = near.initial_state()
    omega_far = stability.omega_max(far, far.new_work(), far.initial_state())
    omega_near = stability.omega_max(near, w, start)
    contact = 1e5 * near.arrays.o_minv[0]
    assert omega_near ** 2 == pytest.approx(omega_far ** 2 + contact, rel=1e-3)
    assert omega_near > omega_far > 0


def test_an_rk4_run_at_the_automatic_step_through_impacts_stays_stable_and_closed():
    """rk4 at dt = 0 on the dropped bar, whose floor (1.4e3 rad/s on its nodes) adds to the
    bar's own highest frequency (5.7e3 rad/s): eight impacts in 0.6 s, no divergence, the
    balance within the watchdog's tolerance (2e-2 of the energy in play) and no warning.
    rk4 at its stability limit loses 1.2 % of the energy through them (measured: 0.6 %,
    0.15 %, 0.016 % at dt = 2e-4, 1e-4, 5e-5 s against 3.5e-4 s here): the contact's onset
    is a kink of the force, which an error-controlled dopri5 steps through to 1e-6."""
    raw = copy.deepcopy(BAR)
    raw["solver"] = {"method": "rk4", "dt": 0.0}
    m = from_dict(raw)
    t, out, sim = run(m, 0.6)
    e0 = out["energy.total"][0]
    balance = out["energy.total"] - e0 + out["energy.dissipated"]
    assert impacts(out["floor.contacts"]) >= 5
    assert np.abs(balance).max() < m.scene.solver.energy_tolerance * abs(e0)
    assert sim.warnings == []


# -- gaps, names, errors --------------------------------------------------------------------
def test_one_gap_name_per_obstacle_node_pair():
    """The shared joint node counts once (named after the first beam), the ground pin not
    at all: 4 free nodes of beam1 and 4 more of beam2."""
    from model.physics.contact import gap_names
    names = gap_names(from_dict(TWO_LINK_FLOOR))
    assert names[:5] == [f"floor.gap.beam1.node{k}" for k in range(1, 5)] + \
        ["floor.gap.beam2.node1"]
    assert len(names) == len(set(names)) == 8
    raw = copy.deepcopy(TWO_LINK_FLOOR)
    raw["obstacles"]["floor"]["beams"] = ["beam2"]
    assert gap_names(from_dict(raw)) == [f"floor.gap.beam2.node{k}" for k in range(5)]


@pytest.mark.parametrize("change, message", [
    ({"normal": [0.0, 0.0]}, "normal = [0.0, 0.0] is zero"),
    ({"beams": ["beam3"]}, "there is no beam named 'beam3'"),
    ({"beams": "beam1"}, "must be a list of names"),
    ({"stiffness": 0.0}, "floor.stiffness must be > 0"),
    ({"friction_rate": 0.0}, "floor.friction_rate must be > 0"),
    ({"damping": -1.0}, "floor.damping must be >= 0"),
    ({"frictoin": 0.3}, "did you mean 'friction'"),
])
def test_scene_errors_name_the_obstacle_and_the_fix(change, message):
    raw = copy.deepcopy(TWO_LINK_FLOOR)
    raw["obstacles"]["floor"].update(change)
    with pytest.raises(model.SceneError) as error:
        model.scene_from_dict(raw)
    text = str(error.value)
    assert "[obstacles.floor]" in text and message in text and "Fix:" in text


def test_the_normal_is_normalised_and_names_may_not_clash():
    raw = copy.deepcopy(TWO_LINK_FLOOR)
    raw["obstacles"]["floor"]["normal"] = [0.0, 3.0]
    assert model.scene_from_dict(raw).obstacles["floor"].normal == (0.0, 1.0)
    raw["obstacles"]["beam1"] = raw["obstacles"].pop("floor")
    with pytest.raises(model.SceneError, match="name both an obstacle and a beam"):
        model.scene_from_dict(raw)
