"""A second, independent master: OSP libcosim (libcosimpy) runs two_link_torque in closed
loop with the PD-controller FMU (examples/pd_controller), and agrees with the same loop
written by hand for FMPy."""
import numpy as np
import pytest

libcosimpy = pytest.importorskip("libcosimpy")
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level  # noqa: E402

log_output_level(CosimLogLevel.WARNING)  # before anything is created, or libcosim prints debug lines per FMU
from libcosimpy.CosimEnums import CosimVariableType  # noqa: E402
from libcosimpy.CosimExecution import CosimExecution  # noqa: E402
from libcosimpy.CosimObserver import CosimObserver  # noqa: E402
from libcosimpy.CosimSlave import CosimLocalSlave  # noqa: E402

from support.fmu import OK, Slave, fmu_path, pd_controller_path  # noqa: E402

STEP_NS = 1_000_000  # libcosim time is integer nanoseconds: 1 ms
N = 5000             # 5 s
# The plant's bending modes are undamped in the scene; a sampled controller (one-step
# delay) pumps energy into them, so the loop runs with a little stiffness-proportional
# beam damping (stable with the scene's solver.dt) and a low-pass filtered PD.
PLANT = {"beam1.damping": 1e-4, "beam2.damping": 1e-4}
CONTROLLER = {"kp": 100.0, "kd": 20.0, "target": 0.5, "filter_time": 0.02}
WATCH = ["joint1.angle", "joint1.rate", "joint1.torque", "joint2.angle"]


def run_libcosim():
    ex = CosimExecution.from_step_size(STEP_NS)
    obs = CosimObserver.create_time_series()
    ex.add_observer(obs)
    ip = ex.add_local_slave(CosimLocalSlave(fmu_path=str(fmu_path("two_link_torque")),
                                            instance_name="plant"))
    ic = ex.add_local_slave(CosimLocalSlave(fmu_path=str(pd_controller_path()),
                                            instance_name="pd"))
    ip, ic = ex.slave_index_from_instance_name("plant"), ex.slave_index_from_instance_name("pd")
    vr = lambda i: {v.name.decode(): v.reference for v in ex.slave_variables(i)}
    vp, vc = vr(ip), vr(ic)
    for name, value in PLANT.items():
        ex.real_initial_value(ip, vp[name], value)
    for name, value in CONTROLLER.items():
        ex.real_initial_value(ic, vc[name], value)
    assert ex.connect_real_variables(ip, vp["joint1.angle"], ic, vc["angle"]) == 0
    assert ex.connect_real_variables(ip, vp["joint1.rate"], ic, vc["rate"]) == 0
    assert ex.connect_real_variables(ic, vc["torque"], ip, vp["joint1.torque"]) == 0
    for name in WATCH:
        assert obs.start_time_series(ip, vp[name], CosimVariableType.REAL)
    assert ex.simulate_until(N * STEP_NS) is True
    cols = []
    for name in WATCH:  # from_step=1: from step 0 libcosim drops the last sample
        times, steps, values = obs.time_series_real_samples(ip, vp[name], from_step=1,
                                                            sample_count=N + 10)
        assert list(steps) == list(range(1, N + 1))
        assert times[-1] == N * STEP_NS
        cols.append(values)
    return np.array(cols).T  # rows: after steps 1..N


def run_fmpy():
    """The same loop by hand, in libcosim's order (measured: its observer shows the
    plant's torque one step behind the controller's output): initialize both, the
    controller from the plant's initial outputs, the plant from the controller's initial
    torque; then each step: step both (Jacobi), then exchange the connected values."""
    plant, ctrl = Slave(fmu_path("two_link_torque"), "loop_plant"), Slave(pd_controller_path(), "loop_pd")
    for s, params in ((plant, PLANT), (ctrl, CONTROLLER)):
        s.fmu.setupExperiment(startTime=0.0)
        s.fmu.enterInitializationMode()
        s.set(params)
    plant.fmu.exitInitializationMode()
    angle, rate = plant.get(["joint1.angle", "joint1.rate"])
    ctrl.set({"angle": angle, "rate": rate})
    ctrl.fmu.exitInitializationMode()
    plant.set({"joint1.torque": ctrl.get(["torque"])[0]})
    rows = []
    h = STEP_NS / 1e9
    for k in range(N):
        t = k * STEP_NS / 1e9  # libcosim's integer-ns time converted to seconds
        assert plant.step(t, h) == OK and ctrl.step(t, h) == OK
        rows.append(plant.get(WATCH))
        plant.set({"joint1.torque": ctrl.get(["torque"])[0]})
        angle, rate = plant.get(["joint1.angle", "joint1.rate"])
        ctrl.set({"angle": angle, "rate": rate})
    plant.free()
    ctrl.free()
    return np.array(rows)


def test_pd_loop_in_libcosim_settles_and_agrees_with_fmpy():
    lc = run_libcosim()
    fp = run_fmpy()
    angle = lc[:, 0]
    # settles: in the last second joint1 stays in a band of < 0.05 rad (measured 0.035;
    # joint2 still swings a little and moves it), much narrower than in the first second
    # (0.35), at an angle between start and target (a PD without integral action holds
    # the hanging links below the target: kp (target - angle) = gravity torque)
    last, first = angle[-1000:], angle[:1000]
    assert np.ptp(last) < 0.05 and np.ptp(last) < 0.2 * np.ptp(first), (np.ptp(last), np.ptp(first))
    assert 0.2 < last.mean() < 0.5
    assert np.abs(lc[-1000:, 1]).max() < 0.5  # joint1.rate
    # agreement: same FMUs, same call sequence; only the time arithmetic may differ by an
    # ulp (libcosim converts ns to s itself), and the bending vibration amplifies that in
    # the rates (and in the torque, kd * rate). Measured over 5 s: angles 1.6e-14 and
    # 4.4e-14, joint1.rate 1.1e-11, torque 1.6e-11 N.m.
    diff = dict(zip(WATCH, np.abs(lc - fp).max(axis=0)))
    print("libcosim vs FMPy, max abs difference:", diff)
    assert diff["joint1.angle"] < 1e-12 and diff["joint2.angle"] < 1e-12, diff
    assert diff["joint1.rate"] < 1e-9 and diff["joint1.torque"] < 1e-9, diff
