"""Bad input is refused clearly and loses nothing; the master never crashes.

The FMU's runtime (fmu_src/runtime) returns the statuses the standard asks for: an
invalid parameter fails
fmi2ExitInitializationMode with fmi2Error (fmi2Reset brings the instance back); a
non-finite input, a step from the wrong time or a negative one is refused with fmi2Error
(fmi3Error), a diverging step with fmi2Discard (fmi3Discard, terminateSimulation), the
state kept. Every refusal is logged (status error) with a message that says what to fix."""
import gc

import fmpy
import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

from support.fmu import (DISCARD, ERROR, OK, SCENES, Slave, assert_goes_on, build_fmu, fmu_path,
                         output_names, reclaim_logger, run_loop, slave_module, stepped)

H = 1e-3

SPRING_SCENE = (SCENES / "two_link.toml").read_text().replace(
    'name = "two_link"', 'name = "two_link_spring"').replace(
    'type = "free"\nparent = "beam1.end"', 'type = "spring"\nstiffness = 50.0\nparent = "beam1.end"')


@pytest.fixture(scope="module")
def spring_fmu(tmp_path_factory):
    assert 'type = "spring"' in SPRING_SCENE
    d = tmp_path_factory.mktemp("spring")
    (d / "two_link_spring.toml").write_text(SPRING_SCENE)
    return build_fmu.build_fmu(d / "two_link_spring.toml", d / "two_link_spring.fmu")


BAD_PARAMETERS = [  # (name, value, expected text of the message)
    ("beam1.EI", -5.0, "beam1.EI must be > 0"),
    ("beam1.EI", 0.0, "beam1.EI must be > 0"),
    ("beam2.length", 0.0, "beam2.length must be > 0"),
    ("beam1.length", -1.0, "beam1.length must be > 0"),
    ("beam1.mass", -2.0, "beam1.mass must be > 0"),
    ("beam1.elements", 0, "beam1.elements must be >= 2"),
    ("beam2.elements", -3, "beam2.elements must be >= 2"),
    ("solver.method", "euler", "not one of rk4, verlet"),
    ("gravity", float("nan"), "not finite (parameter gravity)"),
]


def _set(slave, name, value):
    if isinstance(value, str):
        slave.set(strings={name: value})
    elif isinstance(value, int):
        slave.set(integers={name: value})
    else:
        slave.set(reals={name: value})


@pytest.mark.parametrize("name, value, text", BAD_PARAMETERS)
def test_invalid_parameter_fails_initialization_with_a_clear_message(name, value, text):
    s = Slave(fmu_path("two_link"), f"bad_{name}")
    s.fmu.setupExperiment(startTime=0.0)
    s.fmu.enterInitializationMode()
    _set(s, name, value)
    with pytest.raises(fmpy.fmi1.FMICallException) as info:
        s.fmu.exitInitializationMode()
    assert info.value.status == ERROR
    errors = s.errors()
    assert any("invalid parameters" in m and text in m and "Fix:" in m for m in errors), errors
    s.free()  # must not crash (pythonfmu's error path releases the slave once too often)


@pytest.mark.slow
def test_negative_or_zero_spring_stiffness_is_refused(spring_fmu):
    for value in (-10.0, 0.0):
        s = Slave(spring_fmu, f"spring_{value}")
        s.fmu.setupExperiment(startTime=0.0)
        s.fmu.enterInitializationMode()
        s.set({"joint2.stiffness": value})
        with pytest.raises(fmpy.fmi1.FMICallException):
            s.fmu.exitInitializationMode()
        assert any("joint2.stiffness must be > 0" in m for m in s.errors()), s.errors()
        s.free()
    ok = Slave(spring_fmu, "spring_ok").init(reals={"joint2.stiffness": 80.0})
    assert ok.step(0.0, H) == OK
    ok.free()


@pytest.mark.slow
def test_failed_initializations_leave_the_process_healthy():
    """50 failed initializations, each freed; then a normal run; no slave object left."""
    for i in range(50):
        s = Slave(fmu_path("two_link"), f"fail_loop{i}", logging=(i == 0))
        s.fmu.setupExperiment(startTime=0.0)
        s.fmu.enterInitializationMode()
        s.set(reals={"beam1.EI": -5.0})
        with pytest.raises(fmpy.fmi1.FMICallException):
            s.fmu.exitInitializationMode()
        if i == 1:  # the failed instance still answers, and fmi2Reset brings it back
            assert np.isfinite(s.get(["joint1.angle"])).all()
            s.fmu.reset()
            s.init()
            assert s.step(0.0, H) == OK
        s.free()
    gc.collect()
    cls = slave_module().slave.Slave
    assert [o for o in gc.get_objects()  # the sweeps' cached instance may live on
            if isinstance(o, cls) and o.instance_name.startswith("fail_loop")] == []
    s = Slave(fmu_path("two_link"), "after_failures").init()
    assert s.step(0.0, H) == OK
    s.free()


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -float("inf")])
def test_non_finite_input_refuses_the_step_and_loses_nothing(bad, client, fmu):
    names = output_names(fmpy.read_model_description(str(fmu("two_link_torque"))))
    torque = lambda t: {"joint1.torque": 5.0}
    ref = client(fmu("two_link_torque"), "nan_ref").init()
    expected = run_loop(ref, names, H, 100, torque)
    ref.free()

    s = client(fmu("two_link_torque"), "nan")
    s.init()
    rows = list(run_loop(s, names, H, 50, torque))
    s.set({"joint1.torque": bad})
    before = s.get(names)
    assert s.step(50 * H, H) == ERROR
    assert any("joint1.torque is not finite" in m and "refused" in m and s.call("DoStep") in m
               for m in s.errors()), s.errors()
    assert np.array_equal(s.get(names), before) and np.isfinite(before).all()
    # fix the input and take the same step again: nothing was lost
    rows += list(run_loop(s, names, H, 50, torque, k0=50))[1:]
    s.free()
    assert np.array_equal(np.array(rows), expected)


def test_a_diverging_step_is_discarded_asking_to_terminate_with_the_largest_stable_step(
        client, fmu):
    s = client(fmu("two_link"), "diverge").init(reals={"solver.dt": 2e-3})
    names = output_names(s.md)
    for k in range(200):
        before = s.get(names)
        result = s.step_result(k * H, H)
        out = s.get(names)
        assert np.isfinite(out).all()  # never NaN, whether the step was taken or not
        if result.status != OK:
            break
    assert (result.status, result.event, result.terminate, result.early) == \
        (DISCARD, False, True, False), result
    assert result.last == k * H  # the diverged step is undone: the FMU is at its start
    text = s.errors()[-1]  # at error level: it reaches the master with logging off too
    assert f"{s.call('DoStep')} from t = " in text and "largest stable step" in text
    assert "solver.dt <=" in text
    # the next calls work: the outputs are those before the step, and the FMU terminates
    assert np.array_equal(out, before)
    assert s.fmu.terminate() == OK
    # the master can go back to a good state with smaller steps; here: after a reset, the
    # stable solver.dt the message gives runs
    s.fmu.reset()
    limit = float(text.split("solver.dt <= ")[1].split(",")[0])
    assert 0 < limit < 2e-3
    s.init(reals={"solver.dt": 0.9 * limit})
    assert all(s.step(k * H, H) == OK for k in range(100))
    s.free()


def test_simulate_fmu_stops_on_divergence_and_the_message_reaches_its_logger(fmi_version, fmu):
    seen = []

    def logger(*args):  # FMI 2.0: env, instance, status, category, message; 3.0: no instance
        seen.append((args[-3], args[-1].decode()))
    try:
        res = fmpy.simulate_fmu(str(fmu("two_link")), stop_time=1.0, output_interval=H,
                                start_values={"solver.dt": 2e-3}, debug_logging=True, logger=logger)
    except FMICallException as exc:
        res = exc
    finally:
        reclaim_logger()  # FMPy's global log proxy would otherwise keep the dead `logger`
    if fmi_version == 2:
        # fmi2Discard: FMPy asks fmi2Terminated, the FMU says yes: the run ends early, with
        # the good rows only
        assert 1 < len(res) < 1001
        assert all(np.isfinite(res[n]).all() for n in res.dtype.names)
    else:  # FMPy's FMI 3.0 master raises on fmi3Discard
        assert isinstance(res, FMICallException) and "fmi3DoStep failed with status 2" in str(res)
    assert any(status == ERROR and "largest stable step" in m for status, m in seen), seen


def test_step_from_a_wrong_time_is_refused(client, fmu):
    s = client(fmu("two_link"), "wrong_time").init()
    assert s.step(0.0, H) == OK
    assert s.step(0.5, H) == ERROR
    assert any("but the FMU is at t = 0.001" in m for m in s.errors())
    assert s.step(H, H) == OK  # and it goes on from where it is
    s.free()


def test_negative_and_nan_steps_are_refused(fmi_version):
    s = stepped("negative", fmi_version=fmi_version)
    for h in (-H, float("nan")):
        result = s.step_result(20 * H, h)
        assert (result.status, result.terminate) == (ERROR, False)
        assert result.last == 20 * H  # the FMU stays where it was
    assert sum("is negative (or NaN)" in m for m in s.errors()) == 2, s.errors()
    assert_goes_on(s)
    s.free()


def test_fixed_parameter_after_initialization_is_refused_with_a_message(client, fmu):
    s = client(fmu("two_link"), "fixed").init()
    with pytest.raises(FMICallException) as info:
        s.set({"gravity": 1.0})
    assert info.value.status == ERROR
    assert s.get(["gravity"]) == [9.81]
    assert any("parameter gravity is fixed" in m for m in s.errors()), s.errors()
    s.free()


@pytest.mark.parametrize("torque", [1e200, 1e300])
def test_a_huge_torque_is_discarded_naming_it(torque, client, fmu):
    """A torque of 1e200 N m throws the nodes out of float64 within the step: the step is
    fmi2Discard (fmi3Discard) with the input named (it ended in a Python ZeroDivisionError reported
    as an error), the outputs those before the step."""
    names = output_names(fmpy.read_model_description(str(fmu("two_link_torque"))))
    s = client(fmu("two_link_torque"), "huge")
    s.init()
    assert s.step(0.0, H) == OK
    before = s.get(names)
    s.set({"joint1.torque": torque})
    assert s.step(H, H) == DISCARD
    assert any(f"joint1.torque = {torque:.3g}" in m and "diverged" in m for m in s.errors()), \
        s.errors()
    assert not any("ZeroDivisionError" in m for m in s.errors())
    assert np.array_equal(s.get(names), before)
    s.free()
