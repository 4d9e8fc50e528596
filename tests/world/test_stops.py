"""Joint end stops (model/physics/stops.py), each against something independent.

The rigid pendulum of support/stop_pendulum.py (a stiff link, 1 kg, 1 m, 2 elements,
swinging at 1 rad/s into a stop of 100 N.m/rad; within a few 1e-4 of its rates a rigid
body of J = 1/3 kg.m2 striking a torsional spring):

- the restitution law: the rebound rate against e times the impact rate (within 1 %),
  both the rate of the link's chord angle fitted by a line over the free flight before
  and after the contact (the joint's own rate carries the link's small vibration);
- the linear law without damping: the contact duration against the spring-mass half
  period pi sqrt(J / k), J = 2 x the kinetic energy at 1 rad/s (within 0.5 %: the
  link's compliance lengthens it by ~1e-4, the crossings are interpolated between
  samples of 1 ms);
- between two stops, through repeated impacts: the energy balance closed (to 1e-5 of
  the energy, far inside the watchdog's 2e-2; measured ~1e-7 at the step of 1e-4 s),
  the dissipated energy never decreasing, the rebounds never faster than the impacts.

The tangent against central differences of the compiled force (as tests/physics/
test_tangent.py does for the other parts), the scene errors, a saved state's record.
All the scenes have one structure, so one compiled configuration serves them.
"""
import copy
import math

import numpy as np
import pytest

import model
from model.physics.parts import PARTS
from model.physics.tangent import tangent_at, tangent_data
from model.run.simulation import DivergenceError, Simulation
from model.scene.errors import SceneError
from support.models import Probe
from support.stop_pendulum import (K_STOP, LIMIT, PENDULUM, RATE0, SAMPLE, pendulum, rate_over,
                                   swing)


@pytest.mark.parametrize("e, method", [(0.3, "rk4"), (0.7, "rk4"), (1.0, "rk4"),
                                       (0.3, "dopri5"), (0.7, "genalpha")])
def test_rebound_is_e_times_the_impact_rate(e, method):
    _, rows = swing(pendulum({"limit_restitution": e}, method), 0.6)
    contact = rows[:, 3] != 0.0
    start, end = rows[contact, 0][[0, -1]]
    impact = rate_over(rows, 0.0, start - 2 * SAMPLE)
    rebound = -rate_over(rows, end + 2 * SAMPLE, rows[-1, 0])
    assert impact == pytest.approx(RATE0, rel=1e-3)
    assert rebound / impact == pytest.approx(e, rel=1e-2)


def test_undamped_linear_contact_lasts_half_the_spring_mass_period():
    _, rows = swing(pendulum(), 0.4)
    J = 2.0 * rows[0, 4] / RATE0 ** 2
    angle = rows[:, 2] - LIMIT
    crossings = [rows[k, 0] - angle[k] * SAMPLE / (angle[k + 1] - angle[k])
                 for k in range(len(angle) - 1) if angle[k] * angle[k + 1] < 0.0]
    assert len(crossings) == 2
    assert J == pytest.approx(1.0 / 3.0, rel=1e-2)
    assert crossings[1] - crossings[0] == pytest.approx(math.pi * math.sqrt(J / K_STOP),
                                                        rel=5e-3)
    assert np.all(rows[:, 6] == 0.0)  # an undamped stop dissipates nothing


@pytest.mark.parametrize("law", [{"limit_damping": 0.0}, {"limit_damping": 2.0},
                                 {"limit_restitution": 0.3}, {"limit_restitution": 0.7},
                                 {"limit_restitution": 1.0}],
                         ids=lambda law: "-".join(f"{k}={v:g}" for k, v in law.items()))
def test_energy_balance_closed_through_repeated_impacts(law):
    _, rows = swing(pendulum(law, limit_min=-0.02, limit_max=0.02), 1.5)
    torque = rows[:, 3]
    impacts = np.sum((torque[1:] != 0.0) & (torque[:-1] == 0.0))
    assert impacts >= 3
    energy = rows[0, 4]
    assert np.abs(rows[:, 5]).max() < 1e-5 * energy
    assert np.all(np.diff(rows[:, 6]) >= -1e-12 * energy)  # dissipation never gives back
    free = torque == 0.0
    assert rows[free, 4].max() <= energy * (1.0 + 1e-5)  # never faster than it came
    undamped = law.get("limit_damping", 0.0) == 0.0 and law.get("limit_restitution", 1.0) == 1.0
    assert (rows[-1, 6] == 0.0) == undamped


def test_stop_on_a_spring_joint_keeps_the_balance():
    """The stop acts on the joint angle whatever the joint's type: a spring joint's torque
    and the stop's together."""
    law = {"type": "spring", "stiffness": 5.0, "damping": 0.1, "limit_restitution": 0.5,
           "limit_min": -LIMIT}
    _, rows = swing(pendulum(law), 1.0)
    assert np.sum((rows[1:, 3] != 0.0) & (rows[:-1, 3] == 0.0)) >= 2
    assert np.abs(rows[:, 5]).max() < 1e-5 * rows[0, 4]


def test_stop_on_an_elastic_joint_acts_on_the_link_angle():
    """An elastic joint's stop acts on the link's angle (the joint angle), not the motor's:
    the link rebounds between the stops while its motor, behind a soft spring, lags; the
    balance stays closed with the spring, the rotor and the stops."""
    law = {"type": "elastic", "stiffness": 20.0, "rotor_inertia": 1e-3, "gear_ratio": 2.0,
           "limit_restitution": 0.5, "limit_min": -0.02, "limit_max": 0.02}
    m = pendulum(law)
    sim, rows = swing(m, 1.0)
    assert np.sum((rows[1:, 3] != 0.0) & (rows[:-1, 3] == 0.0)) >= 2
    assert np.all(np.abs(rows[:, 2]) < 0.02 + 0.1)  # the link stays near its stops
    assert np.abs(rows[:, 5]).max() < 1e-5 * rows[0, 4]
    motor = sim.outputs[sim.output_index["pin.motor.angle"]] / law["gear_ratio"]
    assert abs(motor - rows[-1, 2]) > 1e-3  # the motor is not stopped with the link


# -- the tangent ----------------------------------------------------------------------------
CHAIN = {"name": "stop_chain", "gravity": 9.81,
         "beams": {"a": {"length": 1.0, "mass": 1.0, "EI": 50.0, "EA": 2e3, "elements": 2},
                   "b": {"length": 0.8, "mass": 0.8, "EI": 30.0, "EA": 2e3, "elements": 2}},
         "joints": {"ground": {"type": "free", "at": [0.0, 0.0], "child": "a.start",
                               "angle0": 0.0, "limit_min": 0.05, "limit_stiffness": 800.0},
                    "ab": {"type": "free", "parent": "a.end", "child": "b.start",
                           "angle0": 0.3, "limit_max": 0.2, "limit_stiffness": 500.0}}}
STEP, STEP_V = 1e-7, 1e-5  # m, m/s (the steps of tests/physics/test_tangent.py)


@pytest.mark.parametrize("law", [{"limit_damping": 3.0}, {"limit_restitution": 0.5}],
                         ids=["linear", "restitution"])
def test_tangent_matches_central_differences(law):
    """Both stops engaged (by 0.05 and 0.1 rad), the links bent by 4 mm and moving at
    0.3 m/s; the restitution law with an impact rate of 5 rad/s recorded. Tolerance 1e-7
    of the largest entry, as for the other parts; the stops' own entries are above 1e-2
    of it, so an error in them shows."""
    raw = copy.deepcopy(CHAIN)
    for joint in raw["joints"].values():
        joint.update(law)
    m = model.assemble(model.scene_from_dict(raw))
    p = Probe(m)
    records = p.sim.state[m.slice_records].copy()
    records[0::3] = 5.0
    p.phi = np.concatenate([p.phi, records])
    rng = np.random.default_rng(1)
    q = p.q0 + 4e-3 * rng.standard_normal(p.nq)
    v = 0.3 * rng.standard_normal(p.nq)
    p.evaluate(q, v)
    assert np.all(p.work.s_torque != 0.0)
    T = tangent_data(m)
    K, C = np.zeros((p.nq, p.nq)), np.zeros((p.nq, p.nq))
    tangent_at(m.arrays, p.work, T, 0.0, q, v, p.u, p.phi, K, C, False)
    Kd, Cd = np.empty_like(K), np.empty_like(C)
    for i in range(p.nq):
        e = np.zeros(p.nq)
        e[i] = STEP
        Kd[:, i] = -(p.force(q + e, v) - p.force(q - e, v)) / (2 * STEP)
        e[i] = STEP_V
        Cd[:, i] = -(p.force(q, v + e) - p.force(q, v - e)) / (2 * STEP_V)
    assert np.abs(K - Kd).max() < 1e-7 * np.abs(Kd).max()
    assert np.abs(C - Cd).max() < 1e-7 * np.abs(Cd).max()
    # the stops' share: the same tangent with the stops out of reach
    far = m.arrays._replace(s_min=m.arrays.s_min - 10.0, s_max=m.arrays.s_max + 10.0)
    K0, C0 = np.zeros_like(K), np.zeros_like(C)
    tangent_at(far, p.work, T, 0.0, q, v, p.u, p.phi, K0, C0, False)
    assert np.abs(K - K0).max() > 1e-2 * np.abs(K).max()
    assert np.abs(C - C0).max() > 1e-2 * np.abs(C).max()


# -- the automatic step, the saved record ------------------------------------------------
def test_automatic_step_takes_a_stiff_stop_out_of_contact():
    """A stop of 1e6 N.m/rad (the rigid link's contact vibration 1700 rad/s, above the
    link's own modes) out of contact at the start: the automatic step counts it, and
    stays stable through the impact, where the step the link alone allows diverges.
    (Stable, not accurate: the contact takes a handful of steps; measured balance 1.6e-2
    of the energy.)"""
    stiff = pendulum({"limit_stiffness": 1e6, "limit_restitution": 0.8})
    plain = copy.deepcopy(PENDULUM)
    for key in ("limit_max", "limit_stiffness"):
        del plain["joints"]["pin"][key]
    dt_plain = Simulation(model.assemble(model.scene_from_dict(plain)), dt=0).integrator.dt
    _, rows = swing(stiff, 0.15, dt=0)
    assert np.any(rows[:, 3] != 0.0) and rows[-1, 3] == 0.0
    assert np.abs(rows[:, 5]).max() < 5e-2 * rows[0, 4]
    with pytest.raises(DivergenceError):
        swing(stiff, 0.15, dt=dt_plain)


def test_saved_state_restores_the_impact_record():
    m = pendulum({"limit_restitution": 0.5})
    sim, _ = swing(m, 0.15)  # inside the contact (0.1 s to ~0.28 s)
    assert sim.state[m.slice_records][0] == pytest.approx(RATE0, rel=1e-3)
    saved = sim.get_state()
    sim.advance(0.3)
    after = sim.outputs.copy()
    sim.set_state(saved)
    sim.advance(0.3)
    assert np.array_equal(sim.outputs, after)
    assert sim.state[m.slice_records][0] == 0.0  # released


# -- scene errors -------------------------------------------------------------------------
@pytest.mark.parametrize("keys, message", [
    ({"limit_damping": 1.0, "limit_restitution": 0.5}, "joint 'pin' gives both "
     "'limit_damping' and 'limit_restitution'"),
    ({"limit_min": 0.1}, "limit_min = 0.1 rad must be below limit_max = 0.1 rad"),
    ({"limit_stiffness": None}, "an end stop (limit_min or limit_max) needs "
     "'limit_stiffness'"),
    ({"limit_max": None, "limit_damping": 1.0}, "'limit_stiffness' without an end stop"),
    ({"limit_restitution": 0.0}, "limit_restitution"),
    ({"limit_max": None, "limit_max_deg": 5.0, "limit_min_deg": 10.0},
     "limit_min = 0.174533 rad must be below limit_max = 0.0872665 rad"),
])
def test_scene_errors(keys, message):
    raw = copy.deepcopy(PENDULUM)
    pin = raw["joints"]["pin"]
    for key, value in keys.items():
        if value is None:
            pin.pop(key)
        else:
            pin[key] = value
    with pytest.raises(SceneError, match=r"\[joints\.pin\]") as error:
        model.scene_from_dict(raw)
    assert message in str(error.value)


def test_degrees_and_outputs():
    raw = copy.deepcopy(PENDULUM)
    pin = raw["joints"]["pin"]
    del pin["limit_max"]
    pin["limit_max_deg"] = 10.0
    m = model.assemble(model.scene_from_dict(raw))
    assert m.arrays.s_max[0] == pytest.approx(math.radians(10.0))
    sim = Simulation(m)
    assert "pin.limit.torque" in sim.output_names
    stops = next(part for part in PARTS if part.name == "stops")
    assert stops.gap_names(m) == ["pin.limit.gap"]


def test_world_features_keep_the_suite_s_configurations():
    """Under EVERY_FEATURE (the suite's setting) a scene without stops gets every feature
    but the world's, one with stops every feature: two configurations per measure."""
    from model.physics import parts
    assert parts.EVERY_FEATURE
    plain = copy.deepcopy(PENDULUM)
    for key in ("limit_max", "limit_stiffness"):
        del plain["joints"]["pin"][key]
    without = parts.configuration(model.scene_from_dict(plain))
    with_stops = parts.configuration(model.scene_from_dict(copy.deepcopy(PENDULUM)))
    assert with_stops.features == tuple(parts.FEATURES)
    assert without.features == tuple(f for f in parts.FEATURES
                                     if f not in parts.WORLD_FEATURES)
