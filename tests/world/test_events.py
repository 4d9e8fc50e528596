"""Model Exchange's event indicators, on scenes/pick_place.toml (one end stop, on the
shoulder): one indicator per stop in both model descriptions and at run time, its value
the gap to the nearer limit at the master's states (against the joint angle output),
and FMPy's CVODE locating the contact onset where a bisection on the model's own
simulation finds it, its motion through the contact that of co-simulation."""
import ctypes
import math

import fmpy
import numpy as np
import pytest

import model
from support.fmu import ERROR, MODELS, fmu_path, status_of
from support.models import load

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


def test_model_exchange_through_the_stop_is_co_simulation(cvode):
    """CVODE (rtol 1e-8) against co-simulation with dopri5 at rtol 1e-10 through the
    impacts, rebounds and releases: the tips within 1e-5 m (measured: 6e-8 m)."""
    cs = fmpy.simulate_fmu(str(fmu_path("pick_place", 2)), stop_time=T_END,
                           output_interval=1e-2, output=TIPS,
                           start_values={"shoulder.torque": TORQUE, "solver.rtol": 1e-10,
                                         "solver.atol": 1e-12})
    t = cvode["time"]
    # the samples, not the rows at the events' times
    rows = np.any(np.abs(t[:, None] - cs["time"][None, :]) < 1e-12, axis=1)
    assert np.allclose(t[rows], cs["time"], rtol=0, atol=1e-12)
    worst = max(np.max(np.abs(cvode[n][rows] - cs[n])) for n in TIPS)
    print(f"pick_place: CVODE (ME) against dopri5 (CS) over {T_END} s: {worst:.2e} m")
    assert worst < 1e-5
