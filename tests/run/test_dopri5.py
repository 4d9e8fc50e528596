"""The adaptive Dormand-Prince 5(4) integrator."""
import numpy as np
import pytest

import model
from support.models import SCENES, load


def tip(rows, sim):
    return rows[:, [sim.output_index["beam2.tip.x"], sim.output_index["beam2.tip.y"]]]


@pytest.fixture(scope="module")
def reference():
    t, rows, sim = model.simulate(load("two_link"), 1.0, dt=2.5e-5)
    return tip(rows, sim)


@pytest.mark.slow
def test_error_follows_the_tolerance(reference):
    """Measured on two_link, 1 s: rtol 1e-6 -> 3e-8 m, 1e-8 -> 5e-9 m; below
    rtol ~1e-7 the step is set by the error, above it by the stability of the axial
    modes (about 20000 steps for 2 s whatever the tolerance)."""
    errors, steps = {}, {}
    for rtol in (1e-6, 1e-8, 1e-10):
        t, rows, sim = model.simulate(load("two_link"), 1.0, method="dopri5", rtol=rtol,
                                      atol=rtol * 1e-3)
        errors[rtol] = np.max(np.linalg.norm(tip(rows, sim) - reference, axis=1))
        steps[rtol] = sim.steps
        # work count: one evaluation per segment (FSAL restarts there: the inputs may
        # change), six per attempted step; 1000 segments of 1 ms
        assert sim.evaluations == 1000 + 6 * (sim.steps + sim.integrator.rejected)
    assert errors[1e-6] < 1e-6
    assert errors[1e-10] < errors[1e-8] < errors[1e-6]
    assert steps[1e-10] > steps[1e-8] > steps[1e-6]


def test_lands_on_every_communication_point_and_restores_bit_identically():
    sim = model.Simulation(load("two_link_torque"), method="dopri5")
    times = np.cumsum([1e-3, 3.7e-3, 1e-5, 0.25, 2e-3])
    for k, t in enumerate(times[:3]):
        sim.set_input("joint1.torque", 5.0 * k)
        sim.advance(t)
        assert sim.time == t
    saved = sim.get_state()
    first = []
    for t in times[3:]:
        sim.advance(t)
        first.append(sim.outputs.copy())
    sim.set_state(saved)
    second = []
    for t in times[3:]:
        sim.advance(t)
        second.append(sim.outputs.copy())
    assert np.array_equal(np.array(first), np.array(second))


def test_step_cap():
    sim = model.Simulation(load("two_link"), method="dopri5", dt=1e-5, rtol=1e-3)
    sim.advance(1e-3)
    assert sim.steps >= 100


def test_loose_tolerance_on_stiff_modes_is_a_clear_error():
    """At rtol 1e-3 the error control admits position errors of ~1 mm, which at the
    axial frequencies (4.4e4 rad/s at 16 elements) is more vibration energy than the
    pendulum has: the energy balance catches it and says what to do."""
    m = load("two_link", **{"beam1.elements": 16, "beam2.elements": 16})
    with pytest.raises(model.DivergenceError, match="tighten solver.rtol"):
        model.simulate(m, 2.0, method="dopri5", rtol=1e-3, atol=1e-6)


SOFT = ("--set", "beam1.EI=5", "--set", "beam2.EI=5", "--set", "beam1.EA=12500",
        "--set", "beam2.EA=12500")


@pytest.mark.parametrize("rtol", [1e-6, 1e-8])
def test_steps_that_add_up_short_of_a_segment_end_still_land_on_it(tmp_path, rtol):
    """two_link made soft, solver.dt = 2.5e-4 s dividing the 1 ms communication step:
    four steps of the cap (or of an error-controlled proposal just under it) ended
    1.1e-16 s short of the segment at t = 1 s, a sliver below any step the error
    control takes, and the run was refused there as a collapsed step."""
    from flexbeam_tools import cli
    out = tmp_path / "soft.csv"
    cli.main(["simulate", str(SCENES / "two_link.toml"), "--method", "dopri5", *SOFT,
              "--set", f"solver.rtol={rtol}", "--out", str(out)])
    rows = out.read_text().splitlines()
    assert float(rows[-1].split(",")[0]) == 2.0 and len(rows) == 2002


def test_the_last_step_takes_a_sliver_left_by_round_off():
    """The step rule on its own: within 1 % of the end a step takes the rest; a rest
    longer than the cap is split in two."""
    from model.run.integrators.dopri5 import step_to_end
    rule = step_to_end.py_func
    duration = 1.001 - 1.0
    tau = 3 * 2.5e-4 + 3 * 1e-19  # three steps of the cap, a few ulps off
    assert rule(2.5e-4, duration - tau, 2.5e-4) == (duration - tau, True)
    assert rule(2.5e-4 * (1 - 1e-15), duration - tau, 2.5e-4) == (duration - tau, True)
    assert rule(1e-4, 5e-4, 0.0) == (1e-4, False)
    assert rule(1e-4, 1.005e-4, 1e-4) == (0.5 * 1.005e-4, False)
    assert rule(1e-4, 1.005e-4, 0.0) == (1.005e-4, True)
