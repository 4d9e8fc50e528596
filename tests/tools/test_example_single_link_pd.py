"""The single_link PD example (examples/single_link_pd/run.py): its FMPy master loop,
run briefly, turns the hub towards the target, and libcosim runs the same loop to the
same numbers."""
import numpy as np
import pytest

from support.fmu import fmu_path, pd_controller_path
from support.models import load_example

example = load_example("single_link_pd")

T_END = 0.3


@pytest.fixture(scope="module")
def fmpy_run():
    return example.run_fmpy(fmu_path("single_link"), pd_controller_path(), T_END)


@pytest.mark.slow
def test_fmpy_loop_turns_the_hub_towards_the_target(fmpy_run):
    t, rows = fmpy_run
    assert len(t) == round(T_END / example.STEP) and t[-1] == pytest.approx(T_END)
    angle = rows[:, example.WATCH.index("hub.angle")]
    assert np.all(np.isfinite(rows))
    # from rest at 0 towards 0.5 rad, rising (the link's bending ripples on the hub
    # angle), short of the target after 0.3 s
    assert 0 < angle[99] < angle[199] < angle[-1] < example.CONTROLLER["target"]
    assert angle[-1] > 0.15


@pytest.mark.slow
def test_libcosim_runs_the_same_loop(fmpy_run, tmp_path):
    pytest.importorskip("libcosimpy")
    t, rows = example.run_libcosim(fmu_path("single_link"), pd_controller_path(), T_END,
                                   osp_dir=tmp_path)
    np.testing.assert_allclose(t, fmpy_run[0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(rows, fmpy_run[1], rtol=0, atol=1e-9)
