"""The tip-control example (examples/tip_control): the controller designed with
python-control on model.linearize, as its own FMU, in a loop with single_link's FMU in
FMPy and in libcosim (from its OSP system structure file), a 0.2 rad move over 1 s.
The two masters give the same tip; the tip's vibration dies out far sooner than under
the collocated PD of examples/single_link_pd; the co-simulation follows the closed loop
the design predicts on the linear model; the controller's FMU validates and refuses a
step it was not designed for."""
import numpy as np
import pytest

from support.fmu import DISCARD, fmu_path, pd_controller_path, status_of
from support.models import load_example

pytest.importorskip("control")
example = load_example("tip_control")

T_END = 1.0


@pytest.fixture(scope="module")
def loops(tmp_path_factory):
    folder = tmp_path_factory.mktemp("tip_control")
    lm = example.design.linear_model()
    controller, _ = example.design.design(lm)
    fmus = {"plant": fmu_path("single_link"), "pd": pd_controller_path(),
            "tip": example.build_controller(controller, folder)}
    return dict(lm=lm, controller=controller, fmus=fmus, folder=folder,
                tip=example.run(example.system(fmus), "fmpy", T_END, folder),
                pd=example.run(example.baseline(fmus), "fmpy", T_END, folder))


@pytest.mark.slow
def test_the_controller_fmu_validates_and_refuses_another_step(loops):
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    from fmpy.validation import validate_fmu
    path = loops["fmus"]["tip"]
    assert validate_fmu(str(path)) == []
    md = read_model_description(str(path))
    assert {v.name: v.causality for v in md.modelVariables} == {
        "hub.angle": "input", "link.flex.displacement": "input", "target": "parameter",
        "hub.torque": "output"}
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path)),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="tip")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    # designed for 1 ms: refused (pythonfmu returns fmi2Discard for a step refused)
    assert status_of(fmu.doStep, 0.0, 2e-3) == DISCARD
    fmu.freeInstance()


@pytest.mark.slow
def test_libcosim_gives_the_same_tip(loops):
    """Both Jacobi at 1 ms on the same FMUs: round-off apart (measured 1e-14 m; FMPy's
    communication points are k h, libcosim's integer nanoseconds)."""
    pytest.importorskip("libcosimpy")
    t, rows = loops["tip"]
    tl, rows_l = example.run(example.system(loops["fmus"]), "libcosim", T_END, loops["folder"])
    assert (loops["folder"] / "OspSystemStructure.xml").is_file()
    np.testing.assert_allclose(tl, t, rtol=0, atol=1e-12)
    np.testing.assert_allclose(rows_l, rows, rtol=0, atol=1e-9)


@pytest.mark.slow
def test_the_tip_settles_far_sooner_than_under_the_pd(loops):
    """Measured: after 0.5 s the tip stays within 1.05 mm under the tip controller and
    swings to 15.3 mm under the PD (the same move, peak torques 0.83 and 0.80 N m); it
    stays within 1 mm from 0.50 s, the PD's from 1.46 s."""
    t, tip = loops["tip"]
    _, pd = loops["pd"]
    column = example.WATCH.index(example.TIP)
    late = t >= example.LATE
    controlled, uncontrolled = (np.abs(r[late, column]).max() for r in (tip, pd))
    assert controlled < uncontrolled / 10
    assert example.settling_time(t, tip[:, column]) < 0.6
    assert example.settling_time(t, pd[:, column]) == np.inf  # not within the run
    torque = example.WATCH.index("hub.torque")
    assert np.abs(tip[:, torque]).max() < 1.1 * np.abs(pd[:, torque]).max()
    assert tip[-1, 0] == pytest.approx(example.TARGET, abs=1e-3)


@pytest.mark.slow
def test_the_co_simulation_follows_the_linear_prediction(loops):
    """The full linear model (sampled, with the delay and the controller) against the
    nonlinear arm in co-simulation: measured 9.7e-5 rad on the hub and 0.089 mm on the
    tip (0.15 % of its 61 mm excursion) at 0.2 rad; the error grows with the cube of the
    move (1.2e-5 rad and 0.011 mm at 0.1 rad, 7.7e-4 rad and 0.71 mm at 0.4 rad): the
    arm is symmetric about its straight line, so its first nonlinear terms (the
    rotation's centripetal and Coriolis forces, the link's geometry) are cubic. The
    tolerances are twice the measured errors."""
    t, tip = loops["tip"]
    hub, tip_error, predicted = example.compare(loops["lm"], loops["controller"], t, tip,
                                                example.TARGET)
    assert hub < 2e-4 and tip_error < 0.2e-3
    assert np.abs(predicted[:, 1]).max() > 0.05  # the tip moves 50 mm and more
