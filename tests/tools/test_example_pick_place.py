"""The pick-and-place example (examples/pick_place/run.py): its FMPy loop, run up to
just after the release, grasps on the way up (the kinetic energy lost is what is
dissipated), holds the payload against the stop, releases it there (the energy it
carries away booked), and the energy balance stays closed."""
import numpy as np
import pytest

from support.fmu import fmu_path
from support.models import load_example

example = load_example("pick_place")

T_END = 1.3  # s: the grasp at 0.3 s, the release at 1.2 s


@pytest.mark.slow
def test_the_example_picks_carries_against_the_stop_and_places():
    times, rows, changes = example.run_fmpy(fmu_path("pick_place"), T_END)
    assert len(times) == round(T_END / example.STEP) and np.all(np.isfinite(rows))
    n = example.report(times, rows, changes)
    assert [t for t, *_ in changes] == [pytest.approx(0.3), pytest.approx(1.2)]
    assert n["kinetic energy lost in the grasp [J]"] > 0.1  # the arm moves at 2.6 rad/s
    assert n["dissipated in the grasp [J]"] == \
        pytest.approx(n["kinetic energy lost in the grasp [J]"], rel=1e-9)
    assert n["largest penetration of the stop [mrad]"] > 0
    assert n["stop torque while holding, before the release [N m]"] > 1.0
    assert n["energy the payload carried away [J]"] > 0
    assert n["largest |energy balance| / energy scale"] < 1e-5
