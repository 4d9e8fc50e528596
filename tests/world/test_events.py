"""Model Exchange's event indicators, on scenes/pick_place.toml (one end stop, on the
shoulder): one indicator per stop in both model descriptions and at run time, its value
the gap to the nearer limit at the master's states (against the joint angle output),
and FMPy's CVODE locating the contact onset where a bisection on the model's own
simulation finds it, its motion through the contact that of co-simulation; the motion
of Model Exchange that of co-simulation also on arm_wall (the wall's contacts and a
stop's restitution) and elastic_joint (the motor's states)."""
import ctypes
import math

import fmpy
import numpy as np
import pytest

import model
from model.analysis.exchange import ExchangeView
from support.fmu import ERROR, MODELS, fmu_path, status_of
from support.models import load
from support.stop_pendulum import LIMIT as PIN_LIMIT, pendulum

LIMIT = math.radians(60.0)  # the shoulder's limit_max
TORQUE = 20.0               # N m: up against the stop (more than gravity, 13.5 N m)
T_END = 0.6                 # s: three contacts, the first from 0.30 s
TIPS = ["link.tip.x", "link.tip.y"]


@pytest.fixture(scope="module")
def pick_place():
    return load("pick_place")


def test_the_model_has_one_event_indicator_per_stop(pick_place):
    assert model.gap_names(pick_place) == ["shoulder.limit.gap"]
    assert model.gap_names(load("two_link")) == []


def test_both_model_descriptions_declare_the_indicators(pick_place):
    md2 = fmpy.read_model_description(str(fmu_path("pick_place", 2)))
    assert md2.numberOfEventIndicators == 1
    md3 = fmpy.read_model_description(str(fmu_path("pick_place", 3)))
    assert [u.variable.name for u in md3.eventIndicators] == model.gap_names(pick_place)
    v = next(v for v in md3.modelVariables if v.name == "shoulder.limit.gap")
    assert (v.causality, v.variability) == ("local", "continuous")


def indicators(me, n):
    a = me.array(n=n)
    me.raw("GetEventIndicators", a, n)
    return np.array(a[:])


def test_the_indicators_are_the_gaps_at_the_masters_states(pick_place, fmi_version):
    me = MODELS[2]("pick_place", name="me_gaps") if fmi_version == 2 else \
        MODELS[3]("pick_place", name="me_gaps")
    try:
        if fmi_version == 3:
            count = ctypes.c_size_t()
            me.raw("GetNumberOfEventIndicators", ctypes.byref(count))
            assert count.value == 1
        me.start()
        x0 = me.states()
        assert indicators(me, 1) == pytest.approx([LIMIT], abs=1e-12)  # hanging down
        nq = 2 * pick_place.arrays.n_free
        for angle in (0.5, LIMIT, 1.2):  # inside, at and beyond the stop: the link turned
            c, s = math.cos(angle), math.sin(angle)
            x = x0.copy()
            qx, qy = x0[0:nq:2], x0[1:nq:2]
            x[0:nq:2], x[1:nq:2] = c * qx - s * qy, s * qx + c * qy
            me.set_states(x)
            joint = me.get(["shoulder.angle"])[0]
            assert joint == pytest.approx(angle, abs=1e-12)
            assert indicators(me, 1) == pytest.approx([LIMIT - joint], abs=1e-12)
        assert me.errors() == []
        a = me.array(n=2)
        assert status_of(me.raw, "GetEventIndicators", a, 2) == ERROR
        assert "2 event indicators asked for; the FMU has 1" in me.errors()[-1]
    finally:
        me.free()


def bisected_onset(m):
    """The first time the shoulder reaches its stop, by bisection on the model's own
    simulation (dopri5 at rtol 1e-10): bracketed on a 1 ms grid, then halved from the
    state saved at the bracket's start."""
    sim = model.Simulation(m, method="dopri5", rtol=1e-10, atol=1e-12)
    sim.set_input("shoulder.torque", TORQUE)
    while True:
        saved, ta = sim.get_state(), sim.time
        sim.advance(ta + 1e-3)
        if sim.output("shoulder.angle") >= LIMIT:
            break
    tb = sim.time
    while tb - ta > 1e-12:
        tm = 0.5 * (ta + tb)
        sim.set_state(saved)
        sim.advance(tm)
        if sim.output("shoulder.angle") >= LIMIT:
            tb = tm
        else:
            ta = tm
    return 0.5 * (ta + tb)


@pytest.fixture(scope="module")
def cvode():
    """FMPy's CVODE (rtol 1e-8) on pick_place through its stop, FMI 2.0."""
    return fmpy.simulate_fmu(str(fmu_path("pick_place", 2)), fmi_type="ModelExchange",
                             stop_time=T_END, output_interval=1e-2, relative_tolerance=1e-8,
                             start_values={"shoulder.torque": TORQUE},
                             output=TIPS + ["shoulder.limit.gap"])


def test_cvode_locates_the_contact_onset_at_the_bisected_root(pick_place, cvode):
    """FMPy records the outputs before and after each event at the event's time: onset
    and release of each contact (the arm bounces on the stop). The first onset agrees with the bisection within 1e-7 s (the angle's error at
    CVODE's rtol 1e-8, over a rate of 5 rad/s)."""
    t = cvode["time"]
    events = t[np.flatnonzero(np.diff(t) == 0)]
    assert len(events) >= 2 and len(events) % 2 == 0
    onset = bisected_onset(pick_place)
    print(f"contact onset: CVODE {events[0]:.12f} s, bisection {onset:.12f} s")
    assert abs(events[0] - onset) < 1e-7
    gap = cvode["shoulder.limit.gap"]
    assert np.all(gap[t < events[0]] > 0) and np.any(gap[(t > events[0]) & (t < events[1])] < 0)


@pytest.mark.parametrize("gap, rate, v0", [
    (1e-14, 2.0, 2.0),    # the master's state just before the root, moving in: recorded
    (-1e-14, 2.0, 2.0),   # just after it
    (1e-14, -2.0, 0.0),   # leaving: cleared
    (-1e-14, -2.0, 0.0),
    (1e-9, 2.0, 0.0)],    # not yet at the stop
    ids=["before", "after", "leaving-before", "leaving-after", "apart"])
def test_an_event_at_the_stop_records_the_impact_rate_on_either_side(gap, rate, v0):
    """A Model Exchange event of the pendulum's stop (restitution law, limit 0.1 rad):
    the master's state lies on either side of the root (FMPy's CVODE: gaps of about
    +-2e-16 rad), so a gap within 64 ulps (of the angle + pi, here 4.6e-14 rad) of zero
    is the crossing, the rate into the stop the impact rate v0."""
    m = pendulum({"limit_restitution": 0.5})
    sim = model.Simulation(m)
    states, derivatives, time = sim.continuous_states.copy(), np.zeros(sim.n_continuous), \
        np.zeros(1)
    view = ExchangeView(sim, states, derivatives, time)
    nq = m.arrays.n_q
    angle = PIN_LIMIT - gap
    q0 = states[:nq].reshape(-1, 2).copy()  # the link along +x from the pin
    c, s = math.cos(angle), math.sin(angle)
    states[:nq] = np.column_stack([c * q0[:, 0] - s * q0[:, 1],
                                   s * q0[:, 0] + c * q0[:, 1]]).ravel()
    p = states[:nq].reshape(-1, 2)
    states[nq:2 * nq] = (rate * np.column_stack([-p[:, 1], p[:, 0]])).ravel()
    sim.state[m.slice_records][0] = 7.0  # a stale record, replaced or cleared
    # the master's integrator step done before its event (FMPy: fmi2CompletedIntegratorStep
    # first): the frame follows the chord, from which the record takes the angle
    assert view.completed_step() is None and view.discrete_update() is None
    assert sim.state[m.slice_records][0] == pytest.approx(v0, rel=1e-12)


def distance_to_co_simulation(me, scene, t_end, interval, tips, start_values):
    """The largest distance of the ``tips`` of a Model Exchange run ``me`` (FMPy's result)
    from co-simulation with dopri5 at rtol 1e-10 on the same samples (not the rows FMPy
    adds at the events' times)."""
    cs = fmpy.simulate_fmu(str(fmu_path(scene, 2)), stop_time=t_end, output_interval=interval,
                           output=tips,
                           start_values={**start_values, "solver.method": "dopri5",
                                         "solver.rtol": 1e-10, "solver.atol": 1e-12})
    t = me["time"]
    rows = np.any(np.abs(t[:, None] - cs["time"][None, :]) < 1e-12, axis=1)
    assert np.allclose(t[rows], cs["time"], rtol=0, atol=1e-12)
    worst = max(np.max(np.abs(me[n][rows] - cs[n])) for n in tips)
    print(f"{scene}: CVODE (ME) against dopri5 (CS) over {t_end} s: {worst:.2e} m")
    return worst


def model_exchange(scene, t_end, interval, outputs, start_values):
    """FMPy's CVODE (rtol 1e-8) on the Model Exchange interface of the scene's FMI 2.0 FMU."""
    return fmpy.simulate_fmu(str(fmu_path(scene, 2)), fmi_type="ModelExchange",
                             stop_time=t_end, output_interval=interval,
                             relative_tolerance=1e-8, start_values=start_values,
                             output=outputs)


def test_model_exchange_through_the_stop_is_co_simulation(cvode):
    """CVODE (rtol 1e-8) against co-simulation with dopri5 at rtol 1e-10 through the
    impacts, rebounds and releases: the tips within 1e-5 m (measured: 6e-8 m)."""
    worst = distance_to_co_simulation(cvode, "pick_place", T_END, 1e-2, TIPS,
                                      {"shoulder.torque": TORQUE})
    assert worst < 1e-5


@pytest.mark.slow  # its FMU build and dopri5 reference compile (~50-360 s CPU cold)
def test_model_exchange_through_the_walls_impacts_is_co_simulation():
    """arm_wall at rest inputs over 0.8 s: the tip strikes the wall 12 times (from
    0.40 s), the elbow strikes its stop (restitution law, its impact rate recorded at
    the event) at 0.41 s and leaves it at 0.75 s. CVODE (rtol 1e-8) against dopri5 at
    rtol 1e-10: both tips within 1e-5 m (measured: 6.1e-7 m; over the scene's 2 s,
    17 contacts, 5.4e-6 m). Outputs every 1 ms: at 10 ms, CVODE's 500 steps per call run
    out while the tip slides on the stiff wall."""
    tips = ["beam1.tip.x", "beam1.tip.y", "beam2.tip.x", "beam2.tip.y"]
    me = model_exchange("arm_wall", 0.8, 1e-3, tips + ["elbow.limit.gap"], {})
    t = me["time"]
    events = t[np.flatnonzero(np.diff(t) == 0)]
    gap = me["elbow.limit.gap"]
    assert len(events) >= 24 and np.any(gap < 0) and gap[-1] > 0
    assert distance_to_co_simulation(me, "arm_wall", 0.8, 1e-3, tips, {}) < 1e-5


@pytest.mark.slow  # its FMU build and dopri5 reference compile (~50-360 s CPU cold)
def test_model_exchange_of_the_elastic_joint_is_co_simulation():
    """elastic_joint driven by a motor torque step (0.01 N m, 0.5 N m at the link) over
    0.2 s, four periods of the motor-spring oscillation (130 rad/s), the link turning
    by 0.08 rad: CVODE (rtol 1e-8) against dopri5 at rtol 1e-10, the tip within 1e-5 m
    (measured: 6.9e-10 m; the motor's angle a state of its own in both). Outputs every
    1 ms: at 10 ms, CVODE's 500 steps per call run out at 0.017 s."""
    tips = ["link.tip.x", "link.tip.y"]
    drive = {"joint.torque": 0.01}
    me = model_exchange("elastic_joint", 0.2, 1e-3, tips, drive)
    assert me["link.tip.y"][-1] > 0.04  # the link turned
    assert distance_to_co_simulation(me, "elastic_joint", 0.2, 1e-3, tips, drive) < 1e-5
