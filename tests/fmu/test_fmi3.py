"""The FMI 3.0 FMU of a scene (build_fmu.py --fmi-version 3): the FMI 2.0 FMU's variables
in an FMI 3.0 model description, the same results through FMPy's FMI 3.0 masters
(simulate_fmu, FMU3Slave, FMU3Model), state round trips, every refusal a status with a
message after which the instance goes on, the C host in an empty environment, exits.

The 2.0 and 3.0 FMUs run one slave (fmu_src/flexbeam_fmu/slave.py) through two sets of
C functions over the same buffers: their results agree bit for bit, and the tests say
1e-12 only to name the bound the project promises."""
import ctypes
import math
import shutil
import subprocess
import zipfile
from ctypes import byref

import fmpy
import numpy as np
import pytest
from fmpy.fmi1 import FMICallException
from fmpy.fmi3 import (FMU3Model, FMU3Slave, fmi3Boolean, fmi3DependencyKind, fmi3Float64,
                       fmi3ValueReference)

import build_fmu
import support.fmu
from support.fmu import (DISCARD, ERROR, OK, SCENES, Slave, Slave3, assert_goes_on, compile_native,
                         fmu_path, output_names, run_loop, status_of, unpacked)
from test_fmu_runtime import EXIT_SCRIPT, POOL_RUNS, POOL_SCRIPT, SCRIPT_RUNS, exit_failures

SCENE_NAMES = ["two_link", "two_link_torque", "single_link", "two_link_payload", "four_bar"]
H = 1e-3
SAME = 1e-12  # the bound on the 3.0 FMU's results against the 2.0 FMU's (both exact here)
FMI3_TYPES = {"Float64": "Real", "Int32": "Integer", "String": "String"}


def inputs_of(md, n):
    """Input signals for simulate_fmu: a sine of 1 (SI units) on every input, a period
    of 0.2 s, with a phase per input; None without inputs."""
    names = [v.name for v in md.modelVariables if v.causality == "input"]
    if not names:
        return None
    t = np.arange(n + 1) * H
    rows = [(tk, *(math.sin(2 * math.pi * tk / 0.2 + k) for k in range(len(names))))
            for tk in t]
    return np.array(rows, dtype=[("time", float)] + [(n, float) for n in names])


def stepped(name, n=20, scene="two_link", reals=None):
    return support.fmu.stepped(name, n, scene, reals, fmi_version=3)


# -- the model description and the package -------------------------------------------------
def typed_start(v):
    """A variable's start value as a number or string (FMPy keeps the XML's text)."""
    if v.start is None:
        return None
    kind = FMI3_TYPES.get(v.type, v.type)
    return float(v.start) if kind == "Real" else int(v.start) if kind == "Integer" \
        else str(v.start)


@pytest.mark.parametrize("scene", SCENE_NAMES)
def test_the_model_description_has_the_variables_of_the_fmi2_one(scene):
    md2 = fmpy.read_model_description(str(fmu_path(scene)))
    md3 = fmpy.read_model_description(str(fmu_path(scene, 3)))
    assert md3.fmiVersion == "3.0" and md3.guid.startswith("{")
    assert fmpy.validation.validate_fmu(str(fmu_path(scene, 3))) == []

    def row(v):
        return (v.name, v.valueReference, FMI3_TYPES.get(v.type, v.type), v.causality,
                v.variability, v.unit, v.description, typed_start(v),
                v.derivative.name if v.derivative is not None else None)
    (time,) = [v for v in md3.modelVariables if v.causality == "independent"]
    assert (time.name, time.type, time.unit, time.valueReference) == \
        ("time", "Float64", "s", len(md2.modelVariables))
    assert [row(v) for v in md3.modelVariables if v is not time] == \
        [row(v) for v in md2.modelVariables]
    assert any(v.type == "Int32" for v in md3.modelVariables)
    assert any(v.type == "String" and v.start for v in md3.modelVariables)
    for a in ("modelName", "description", "author", "version", "license",
              "variableNamingConvention", "numberOfContinuousStates"):
        assert getattr(md3, a) == getattr(md2, a), a
    ex2, ex3 = md2.defaultExperiment, md3.defaultExperiment
    assert [float(getattr(ex3, a)) for a in ("startTime", "stopTime", "stepSize")] == \
        [float(getattr(ex2, a)) for a in ("startTime", "stopTime", "stepSize")]
    assert {u.name: str(u.baseUnit) for u in md3.unitDefinitions} == \
        {u.name: str(u.baseUnit) for u in md2.unitDefinitions}
    assert [(c.name, c.description.replace("fmi3", "fmi2")) for c in md3.logCategories] == \
        [(c.name, c.description) for c in md2.logCategories]
    for interface in ("coSimulation", "modelExchange"):
        i2, i3 = getattr(md2, interface), getattr(md3, interface)
        assert i3.modelIdentifier == i2.modelIdentifier
        assert i3.canGetAndSetFMUstate and i3.canSerializeFMUstate
    assert not md3.coSimulation.hasEventMode and not md3.coSimulation.providesIntermediateUpdate

    # ModelStructure: the same outputs, states (in the same order), derivative dependencies
    # and initial unknowns
    def names(unknowns):
        return [u.variable.name for u in unknowns]
    assert names(md3.outputs) == names(md2.outputs)
    assert names(md3.derivatives) == names(md2.derivatives)
    assert [sorted(d.name for d in u.dependencies) for u in md3.derivatives] == \
        [sorted(d.name for d in u.dependencies) for u in md2.derivatives]
    assert sorted(names(md3.initialUnknowns)) == sorted(names(md2.initialUnknowns))
    # outputs: on the states and inputs (Model Exchange evaluates them there)
    known = {v.name for v in md3.modelVariables if v.causality == "input"} | \
        {u.variable.derivative.name for u in md3.derivatives}
    assert all({d.name for d in u.dependencies} == known for u in md3.outputs)


def test_the_package_holds_the_runtime_and_the_fmi2_fmus_resources():
    identifier = "two_link"
    with zipfile.ZipFile(fmu_path("two_link")) as z2, zipfile.ZipFile(fmu_path("two_link", 3)) as z3:
        names2, names3 = set(z2.namelist()), set(z3.namelist())
        pythonfmu = {n for n in names2 if n.startswith("resources/pythonfmu/")} | \
            {"resources/flexbeam_slave.py", "resources/slavemodule.txt"}
        resources2 = {n for n in names2 if n.startswith("resources/")} - pythonfmu
        assert {n for n in names3 if n.startswith("resources/")} == resources2
        assert {n for n in names3 if n.startswith("binaries/")} == \
            {f"binaries/x86_64-linux/{identifier}.so"}
        for name in resources2 - {"resources/flexbeam_numba_cache.zip"}:
            assert z3.read(name) == z2.read(name), name
        # the numba cache the build compiled, and the runtime (fmi2* and fmi3* in one)
        assert len(z3.read("resources/flexbeam_numba_cache.zip")) > 100_000
        assert z3.read(f"binaries/x86_64-linux/{identifier}.so") == \
            z2.read(f"binaries/linux64/{identifier}.so")


def test_the_build_cli_writes_an_fmi3_fmu(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert build_fmu.main([str(SCENES / "single_link.toml"), "--fmi-version", "3"]) == 0
    out = capsys.readouterr().out  # "built ... (FMI 3.0, <size> kB, validate_fmu: no problems)"
    assert "(FMI 3.0, " in out and "validate_fmu: no problems)" in out
    built = tmp_path / "build" / "single_link-fmi3.fmu"  # beside the FMI 2.0 default name
    assert fmpy.read_model_description(str(built)).fmiVersion == "3.0"
    with pytest.raises(SystemExit):
        build_fmu.main([str(SCENES / "single_link.toml"), "--fmi-version", "4"])
    with pytest.raises(build_fmu.BuildError, match="give 2 .* or 3"):
        build_fmu.build_fmu(SCENES / "single_link.toml", tmp_path / "x.fmu", fmi_version=1)


# -- the same results as the FMI 2.0 FMU -----------------------------------------------------
@pytest.mark.parametrize("scene", SCENE_NAMES)
def test_simulate_fmu_gives_the_fmi2_fmus_results(scene):
    md = fmpy.read_model_description(str(fmu_path(scene)))
    kw = dict(stop_time=0.3, output_interval=H, input=inputs_of(md, 300))
    res2 = fmpy.simulate_fmu(str(fmu_path(scene)), **kw)
    res3 = fmpy.simulate_fmu(str(fmu_path(scene, 3)), **kw)
    assert res3.dtype.names == res2.dtype.names and len(res3) == len(res2) == 301
    moved = [n for n in res2.dtype.names if n != "time" and np.ptp(res2[n]) > 1e-6]
    assert moved, "the scene does not move: the comparison would show nothing"
    diff = max(np.max(np.abs(res3[n] - res2[n])) for n in res2.dtype.names)
    assert diff <= SAME, diff


@pytest.mark.parametrize("scene", SCENE_NAMES)
def test_fmu3slave_gives_the_fmu2slave_results(scene):
    """A master's own loop: the inputs set before every step, every output read after."""
    s2 = Slave(fmu_path(scene), f"loop2_{scene}").init()
    s3 = Slave3(fmu_path(scene, 3), f"loop3_{scene}").init()
    names = output_names(s2.md)
    inputs = [v.name for v in s2.md.modelVariables if v.causality == "input"]

    def signal(t):
        return {n: math.sin(2 * math.pi * t / 0.2 + k) for k, n in enumerate(inputs)}
    rows2 = run_loop(s2, names, H, 100, signal if inputs else None)
    rows3 = run_loop(s3, names, H, 100, signal if inputs else None)
    s2.free()
    s3.free()
    assert np.max(np.abs(rows3 - rows2)) <= SAME


def test_do_step_reports_no_events_and_its_end_as_the_last_successful_time():
    s = Slave3(fmu_path("two_link", 3), "do_step").init()
    time_vr = s.vr["time"]
    for k in range(20):
        t = k * H
        status, event, terminate, early, last = s.do_step(t, (k + 1) * H - t)
        assert (status, event, terminate, early) == (OK, False, False, False)
        assert last == t + ((k + 1) * H - t)
        # the FMU's own time (the independent variable) is where the step ended
        assert s.fmu.getFloat64([time_vr]) == [last]
    assert s.do_step(20 * H, 0.0)[0] == OK  # a step of zero does nothing
    assert s.fmu.getFloat64([time_vr, s.vr["joint1.angle"], time_vr])[::2] == [20 * H] * 2
    s.free()


def test_the_tolerance_is_honoured_as_in_fmi2():
    """enterInitializationMode's tolerance sets solver.rtol of the adaptive method (and
    solver.atol in the scene's ratio), as fmi2SetupExperiment's does."""
    strings = {"solver.method": "dopri5"}
    s3 = Slave3(fmu_path("two_link", 3), "tolerance3")
    s3.init(strings=strings, tolerance=1e-9)
    s2 = Slave(fmu_path("two_link"), "tolerance2")
    s2.fmu.setupExperiment(tolerance=1e-9, startTime=0.0)
    s2.fmu.enterInitializationMode()
    s2.set(strings=strings)
    s2.fmu.exitInitializationMode()
    rtol, atol = s3.get(["solver.rtol", "solver.atol"])
    start = {v.name: float(v.start) for v in s3.md.modelVariables if v.name in ("solver.rtol",
                                                                                "solver.atol")}
    assert rtol == 1e-9 and atol == 1e-9 * (start["solver.atol"] / start["solver.rtol"])
    names = output_names(s3.md)
    assert np.array_equal(run_loop(s3, names, H, 30), run_loop(s2, names, H, 30))
    s2.free()
    s3.free()


# -- states ------------------------------------------------------------------------------------
def test_state_round_trips_are_bit_identical():
    s = Slave3(fmu_path("two_link_torque", 3), "round_trip").init()
    names = output_names(s.md)

    def torque(t):
        return {"joint1.torque": 5.0 * math.sin(10 * t)}
    run_loop(s, names, H, 20, torque)
    state = s.fmu.getFMUState()
    data = s.fmu.serializeFMUState(state)
    after = run_loop(s, names, H, 30, torque, k0=20)
    # the same instance, back to the state it kept
    s.fmu.setFMUState(state)
    assert np.array_equal(run_loop(s, names, H, 30, torque, k0=20), after)
    # a new instance, from the serialized bytes
    other = Slave3(fmu_path("two_link_torque", 3), "round_trip_bytes")
    other.fmu.setFMUState(other.fmu.deserializeFMUState(data))
    assert np.array_equal(run_loop(other, names, H, 30, torque, k0=20), after)
    # the bytes of the restored state are the bytes saved
    assert other.fmu.serializeFMUState(other.fmu.getFMUState()) != data  # it stepped on
    other.fmu.setFMUState(other.fmu.deserializeFMUState(data))
    assert other.fmu.serializeFMUState(other.fmu.getFMUState()) == data
    s.fmu.freeFMUState(state)
    s.free()
    other.free()


def test_a_state_of_the_fmi2_fmu_goes_on_in_the_fmi3_fmu():
    """One slave, two APIs: the serialized state of the 2.0 FMU of the same sources and
    scene is a state of the 3.0 FMU, and it steps on bit for bit."""
    s2 = Slave(fmu_path("two_link"), "from_fmi2").init()
    names = output_names(s2.md)
    run_loop(s2, names, H, 20)
    data = s2.fmu.serializeFMUstate(s2.fmu.getFMUstate())
    expected = run_loop(s2, names, H, 30, k0=20)
    s3 = Slave3(fmu_path("two_link", 3), "to_fmi3")
    s3.fmu.setFMUState(s3.fmu.deserializeFMUState(data))
    assert np.array_equal(run_loop(s3, names, H, 30, k0=20), expected)
    s2.free()
    s3.free()


def _library(md, folder):
    """The FMU's library with the prototypes of the FMI 2.0 and 3.0 calls used here (the
    library FMPy loaded, through a handle of its own)."""
    from ctypes import POINTER, c_char_p, c_double, c_int, c_size_t, c_uint, c_void_p
    lib = ctypes.CDLL(str(folder / "binaries" / "x86_64-linux" / "two_link.so"))
    for name, restype, argtypes in (
            ("fmi2Instantiate", c_void_p, [c_char_p, c_int, c_char_p, c_char_p, c_void_p, c_int,
                                          c_int]),
            ("fmi2SetupExperiment", c_int, [c_void_p, c_int, c_double, c_double, c_int, c_double]),
            ("fmi2EnterInitializationMode", c_int, [c_void_p]),
            ("fmi2ExitInitializationMode", c_int, [c_void_p]),
            ("fmi2SetReal", c_int, [c_void_p, POINTER(c_uint), c_size_t, POINTER(c_double)]),
            ("fmi2GetReal", c_int, [c_void_p, POINTER(c_uint), c_size_t, POINTER(c_double)]),
            ("fmi2Reset", c_int, [c_void_p]), ("fmi2FreeInstance", None, [c_void_p]),
            ("fmi3DoStep", c_int, [c_void_p, c_double, c_double, fmi3Boolean] + [c_void_p] * 4)):
        getattr(lib, name).restype, getattr(lib, name).argtypes = restype, argtypes
    return lib


def test_each_fmi_version_refuses_the_other_versions_instances_and_checks_the_token():
    """fmi2Instantiate on the 3.0 FMU checks the GUID against the instantiation token (before:
    any GUID was taken); an FMI 2.0 instance in the error state passed to fmi3DoStep (before:
    a read past the state names, then a SIGSEGV), an FMI 3.0 instance to fmi2GetReal, an FMU
    state where an instance belongs: refused, and both instances go on."""
    from flexbeam_tools.sweep.fmi import fmi2_callbacks
    md, folder = unpacked(fmu_path("two_link", 3))
    s3 = Slave3(fmu_path("two_link", 3), "cross3").init()
    lib, seen2 = _library(md, folder), []
    callbacks = fmi2_callbacks(lambda instance, status, category, text: seen2.append(text))
    uri = f"file://{folder}/resources".encode()
    assert not lib.fmi2Instantiate(b"cross2", 1, b"{not-this-fmu}", uri, byref(callbacks), 0, 1)
    assert any("GUID {not-this-fmu} is not this FMU's" in m for m in seen2), seen2
    c2 = lib.fmi2Instantiate(b"cross2", 1, md.guid.encode(), uri, byref(callbacks), 0, 1)
    assert c2, seen2
    refs, value = (ctypes.c_uint * 1)(s3.vr["beam1.EI"]), (ctypes.c_double * 1)(-5.0)
    assert lib.fmi2SetupExperiment(c2, 0, 0.0, 0.0, 0, 0.0) == OK
    assert lib.fmi2EnterInitializationMode(c2) == OK and lib.fmi2SetReal(c2, refs, 1, value) == OK
    assert lib.fmi2ExitInitializationMode(c2) == ERROR  # the error state
    out = [fmi3Boolean(), fmi3Boolean(), fmi3Boolean(), fmi3Float64()]
    assert lib.fmi3DoStep(c2, 0.0, H, fmi3Boolean(True), *map(byref, out)) == ERROR
    assert "fmi3DoStep on an instance of the FMI 2.0 functions" in seen2[-1], seen2
    assert lib.fmi2GetReal(s3.fmu.component, refs, 1, value) == ERROR
    assert "fmi2GetReal on an instance of the FMI 3.0 functions" in s3.errors()[-1]
    s3.messages.clear()  # that one names an FMI 2.0 function, on purpose
    state = s3.fmu.getFMUState()
    assert lib.fmi3DoStep(state, 0.0, H, fmi3Boolean(True), *map(byref, out)) == ERROR
    s3.fmu.freeFMUState(state)
    assert lib.fmi2Reset(c2) == OK  # the 2.0 instance recovers, the 3.0 one steps on
    lib.fmi2FreeInstance(c2)
    assert s3.step(0.0, H) == OK
    s3.free()


def test_a_state_from_another_instance_or_freed_is_refused():
    s, other = stepped("state_mine"), stepped("state_other")
    foreign = other.fmu.getFMUState()
    assert status_of(s.fmu.setFMUState, foreign) == ERROR
    assert any("is not a state of this instance" in m for m in s.errors()), s.errors()
    mine = s.fmu.getFMUState()
    s.fmu.freeFMUState(mine)
    assert not mine  # fmi3FreeFMUState sets it to NULL
    assert status_of(s.fmu.setFMUState, ctypes.c_void_p(id(s))) == ERROR
    assert_goes_on(s)
    other.free()
    s.free()


# -- refusals: a status with a message, and the next call works -------------------------------
def test_calls_in_the_wrong_state_are_refused_with_the_state_named():
    s = Slave3(fmu_path("two_link", 3), "sequence")
    assert s.step(0.0, H) == ERROR
    assert any("fmi3DoStep is not allowed in state instantiated (only in: stepMode)" in m
               for m in s.errors()), s.errors()
    assert status_of(s.fmu.exitInitializationMode) == ERROR
    s.fmu.enterInitializationMode(startTime=0.0)
    assert status_of(s.fmu.enterInitializationMode) == ERROR
    assert any("not allowed in state initializationMode" in m for m in s.errors())
    x = (fmi3Float64 * 4)()
    assert status_of(s.fmu.fmi3GetContinuousStates, s.fmu.component, x, 4) == ERROR
    assert any("fmi3GetContinuousStates is a function of Model Exchange, and this is a "
               "co-simulation instance" in m for m in s.errors())
    s.fmu.exitInitializationMode()
    # co-simulation without event mode: the event-mode calls are refused, saying so
    for call in (s.fmu.enterEventMode, s.fmu.enterStepMode, s.fmu.updateDiscreteStates):
        assert status_of(call) == ERROR
    assert sum("no event mode" in m for m in s.errors()) == 3, s.errors()
    assert status_of(s.fmu.exitInitializationMode) == ERROR
    assert any("not allowed in state stepMode" in m for m in s.errors())
    assert_goes_on(s, k0=0)
    s.free()


def test_bad_value_references_and_value_counts_are_refused():
    s = stepped("refs")
    names = output_names(s.md)
    before = s.get(names)
    n_vars = len(s.md.modelVariables)  # the last one is the time, value reference n_vars - 1
    for vr in (n_vars, 4294967295):
        assert status_of(s.fmu.getFloat64, [vr]) == ERROR
        assert any(f"value reference {vr} does not exist" in m for m in s.errors()), s.errors()
        assert status_of(s.fmu.setFloat64, [vr], [1.0]) == ERROR
        assert status_of(s.fmu.getInt32, [vr]) == ERROR
        assert status_of(s.fmu.getString, [vr]) == ERROR
    elements, gravity, angle = s.vr["beam1.elements"], s.vr["gravity"], s.vr["joint1.angle"]
    assert status_of(s.fmu.getFloat64, [elements]) == ERROR
    assert any(f"value reference {elements} (beam1.elements) is an Int32 parameter, not a "
               f"Float64 variable" in m for m in s.errors()), s.errors()
    assert status_of(s.fmu.getInt32, [gravity]) == ERROR
    assert any("is a Float64 parameter, not an Int32 variable" in m for m in s.errors())
    for getter, name in ((s.fmu.getBoolean, "a Boolean"), (s.fmu.getFloat32, "a Float32"),
                         (s.fmu.getUInt64, "a UInt64"), (s.fmu.getInt8, "an Int8"),
                         (s.fmu.getBinary, "a Binary"), (s.fmu.getClock, "a Clock")):
        assert status_of(getter, [angle]) == ERROR
        assert any(f"is a Float64 output, not {name} variable" in m for m in s.errors()), name
    assert status_of(s.fmu.setFloat64, [angle], [1.0]) == ERROR
    assert any("cannot set output joint1.angle" in m for m in s.errors())
    assert status_of(s.fmu.setFloat64, [s.vr["time"]], [1.0]) == ERROR
    assert any("is the independent variable time, which fmi3DoStep sets" in m
               for m in s.errors())
    assert status_of(s.fmu.getInt32, [s.vr["time"]]) == ERROR
    assert any("is the independent variable time (a Float64 variable that only "
               "fmi3GetFloat64 reads)" in m for m in s.errors())
    assert status_of(s.fmu.setFloat64, [gravity], [1.0]) == ERROR
    assert any("parameter gravity is fixed" in m for m in s.errors())
    # nValues must be the number of values (every variable is a scalar)
    assert status_of(s.fmu.getFloat64, [angle, gravity], 1) == ERROR  # nValues = 1
    assert any("nValues is 1 for 2 value references" in m for m in s.errors()), s.errors()
    refs = (fmi3ValueReference * 2)(angle, angle)
    values = (fmi3Float64 * 2)()
    assert status_of(s.fmu.fmi3SetFloat64, s.fmu.component, refs, 2, values, 3) == ERROR
    assert status_of(s.fmu.fmi3GetInt32, s.fmu.component, refs, 2, None, 0) == ERROR
    # nothing was changed, and the instance steps on
    assert np.array_equal(s.get(names), before)
    assert s.get(["gravity"]) == [9.81]
    assert_goes_on(s)
    s.free()


def test_nan_inputs_are_refused_and_the_step_can_be_taken_again():
    s = Slave3(fmu_path("two_link_torque", 3), "nan_input").init()
    names = output_names(s.md)
    rows = run_loop(s, names, H, 10)
    s.set({"joint1.torque": float("nan")})
    assert s.step(10 * H, H) == ERROR
    assert any("joint1.torque is not finite" in m and "fmi3DoStep" in m for m in s.errors()), \
        s.errors()
    assert np.array_equal(s.get(names), rows[-1])
    s.set({"joint1.torque": 0.0})
    ref = Slave3(fmu_path("two_link_torque", 3), "nan_input_ref").init()
    expected = run_loop(ref, names, H, 20)
    assert np.array_equal(run_loop(s, names, H, 10, k0=10), expected[10:])
    ref.free()
    s.free()


def test_negative_and_nan_steps_are_refused():
    s = stepped("negative")
    for h in (-H, float("nan")):
        status, _, terminate, _, last = s.do_step(20 * H, h)
        assert (status, terminate) == (ERROR, False)
        assert last == 20 * H  # the FMU stays where it was
    assert sum("is negative (or NaN)" in m for m in s.errors()) == 2, s.errors()
    assert_goes_on(s)
    s.free()


def test_a_diverging_step_asks_to_terminate_with_the_message():
    s = Slave3(fmu_path("two_link", 3), "diverge").init(reals={"solver.dt": 2e-3})
    names = output_names(s.md)
    for k in range(200):
        before = s.get(names)
        status, event, terminate, early, last = s.do_step(k * H, H)
        if status != OK:
            break
    assert (status, event, terminate, early) == (DISCARD, False, True, False)
    assert last == k * H  # the diverged step is undone: the FMU is at its start
    text = s.errors()[-1]  # at error level: it reaches the master with logging off too
    assert "fmi3DoStep from t = " in text and "largest stable step" in text
    assert "solver.dt <=" in text
    # the next calls work: the outputs are those before the step, and the FMU terminates
    assert np.array_equal(s.get(names), before) and np.isfinite(before).all()
    assert s.fmu.terminate() == OK
    # after a reset, the stable step the message gives runs
    s.fmu.reset()
    limit = float(text.split("solver.dt <= ")[1].split(",")[0])
    s.init(reals={"solver.dt": 0.9 * limit})
    assert all(s.step(k * H, H) == OK for k in range(50))
    s.free()


def test_simulate_fmu_stops_on_divergence_with_the_message():
    messages = []
    with pytest.raises(FMICallException, match="fmi3DoStep failed with status 2"):
        fmpy.simulate_fmu(str(fmu_path("two_link", 3)), stop_time=0.5, output_interval=H,
                          start_values={"solver.dt": 2e-3}, debug_logging=True,
                          logger=lambda env, status, category, text: messages.append(text))
    assert any(b"largest stable step" in m for m in messages), messages


def test_what_the_fmu_does_not_declare_is_refused_with_a_message():
    md, folder = unpacked(fmu_path("two_link", 3))
    for options, text in ((dict(eventModeUsed=True), "eventModeUsed is true, but the "
                           "co-simulation has no event mode"),
                          (dict(requiredIntermediateVariables=[0]), "requiredIntermediateVariables "
                           "given, but the FMU provides no intermediate update")):
        seen = []
        fmu = FMU3Slave(guid=md.guid, unzipDirectory=folder, modelIdentifier="two_link",
                        instanceName="refused")
        with pytest.raises(Exception, match="Failed to instantiate"):
            fmu.instantiate(logMessage=lambda e, st, c, m: seen.append(m.decode()), **options)
        assert any(text in m for m in seen), seen
        fmu.freeLibrary()
    for token, text in (("{not-this-fmu}", "instantiationToken {not-this-fmu} is not this FMU's"),):
        seen = []
        fmu = FMU3Slave(guid=token, unzipDirectory=folder, modelIdentifier="two_link",
                        instanceName="token")
        with pytest.raises(Exception, match="Failed to instantiate"):
            fmu.instantiate(logMessage=lambda e, st, c, m: seen.append(m.decode()))
        assert any(text in m for m in seen), seen
        fmu.freeLibrary()
    se = fmpy.fmi3.FMU3ScheduledExecution(guid=md.guid, unzipDirectory=folder,
                                          modelIdentifier="two_link", instanceName="se")
    seen = []
    with pytest.raises(Exception, match="Failed to instantiate"):
        se.instantiate(logMessage=lambda e, st, c, m: seen.append(m.decode()))
    assert any("no Scheduled Execution interface" in m for m in seen), seen
    se.freeLibrary()

    # an early return allowed and an intermediate update callback: never used
    updates = []
    s = Slave3(fmu_path("two_link", 3), "unused", earlyReturnAllowed=True,
               intermediateUpdate=lambda *a: updates.append(a)).init()
    assert s.do_step(0.0, 0.01)[1:4] == (False, False, False) and updates == []
    f, c = s.fmu, s.fmu.component
    vr = (fmi3ValueReference * 1)(s.vr["joint1.angle"])
    out = (fmi3Float64 * 1)()
    refused = {
        "fmi3GetIntervalDecimal": lambda: f.fmi3GetIntervalDecimal(c, vr, 1, out, None),
        "fmi3SetShiftDecimal": lambda: f.fmi3SetShiftDecimal(c, vr, 1, out),
        "fmi3ActivateModelPartition": lambda: f.fmi3ActivateModelPartition(c, 0, 0.0),
        "fmi3EnterConfigurationMode": lambda: f.fmi3EnterConfigurationMode(c),
        "fmi3ExitConfigurationMode": lambda: f.fmi3ExitConfigurationMode(c),
        "fmi3EvaluateDiscreteStates": lambda: f.fmi3EvaluateDiscreteStates(c),
        "fmi3GetOutputDerivatives": lambda: f.getOutputDerivatives([s.vr["joint1.angle"]], [1]),
        "fmi3GetAdjointDerivative":
            lambda: f.getAdjointDerivative([s.vr["joint1.angle"]], [s.vr["gravity"]], [1.0]),
    }
    t = 0.01
    for name, call in refused.items():
        n = len(s.errors())
        assert status_of(call) == ERROR, name
        assert len(s.errors()) == n + 1 and s.errors()[-1].split(": ", 1)[1].startswith(name)
        assert s.step(t, H) == OK  # the next call works
        t += H
    assert s.get(["time"]) == [t]
    s.free()


def test_variable_dependencies_are_those_of_the_model_structure():
    s = Slave3(fmu_path("two_link_torque", 3), "dependencies")
    md, f, c = s.md, s.fmu, s.fmu.component
    n = ctypes.c_size_t()
    checked = 0
    for unknown in md.outputs + md.derivatives:
        # FMPy 0.3's getNumberOfVariableDependencies passes the type c_size_t, not an
        # instance: these are the plain calls
        vr = unknown.variable.valueReference
        f.fmi3GetNumberOfVariableDependencies(c, vr, byref(n))
        expected = [d.valueReference for d in unknown.dependencies]
        assert n.value == len(expected) > 0
        elements, others = (ctypes.c_size_t * n.value)(), (ctypes.c_size_t * n.value)()
        independents, kinds = (fmi3ValueReference * n.value)(), (fmi3DependencyKind * n.value)()
        f.fmi3GetVariableDependencies(c, vr, elements, independents, others, kinds, n.value)
        assert list(independents) == expected
        assert set(kinds) == {5} and set(elements) == set(others) == {0}  # fmi3Dependent; scalars
        checked += 1
    assert checked == len(md.outputs) + len(md.derivatives) > 0
    gravity = s.vr["gravity"]
    assert status_of(f.fmi3GetNumberOfVariableDependencies, c, gravity, byref(n)) == ERROR
    assert any("fmi3GetNumberOfVariableDependencies: gravity (value reference "
               f"{gravity}) is a parameter" in m for m in s.errors()), s.errors()
    refs = (fmi3ValueReference * 1)()
    sizes = (ctypes.c_size_t * 1)()
    kinds = (fmi3DependencyKind * 1)()
    assert status_of(f.fmi3GetVariableDependencies, c, 0, sizes, refs, sizes, kinds, 1) == ERROR
    assert any("nDependencies is 1, but value reference 0 has" in m for m in s.errors())
    s.init()
    assert_goes_on(s, k0=0, scene="two_link_torque")
    s.free()


# -- directional derivatives ------------------------------------------------------------------
def test_directional_derivatives_are_the_fmi2_fmus():
    """The outputs (co-simulation) and the state derivatives (Model Exchange, at the
    master's states) with respect to states and inputs. The same
    slave computes them for both versions (tests/test_model_exchange.py checks its
    numbers against central differences and model.linearize)."""
    s2 = Slave(fmu_path("two_link_torque"), "jacobian2").init()
    s3 = Slave3(fmu_path("two_link_torque", 3), "jacobian3").init()
    names = output_names(s2.md)
    run_loop(s2, names, H, 10)
    run_loop(s3, names, H, 10)
    outputs = [s3.vr[n] for n in names]
    knowns = [u.variable.derivative.valueReference for u in s3.md.derivatives[:4]] + \
        [s3.vr["joint1.torque"], s3.vr["joint2.torque"]]
    columns = [s3.fmu.getDirectionalDerivative(outputs, [k], [1.0]) for k in knowns]
    assert columns == [s2.fmu.getDirectionalDerivative(outputs, [k], [1.0]) for k in knowns]
    assert any(any(c) for c in columns)
    # nSeed and nSensitivity count the values; a known must be a state or an input
    f, c = s3.fmu, s3.fmu.component
    refs = (fmi3ValueReference * 1)(outputs[0])
    seed, out = (fmi3Float64 * 1)(1.0), (fmi3Float64 * 1)()
    assert status_of(f.fmi3GetDirectionalDerivative, c, refs, 1, refs, 1, seed, 2, out, 1) == ERROR
    assert any("nSeed is 2 for 1 knowns" in m for m in s3.errors()), s3.errors()
    gravity = s3.vr["gravity"]
    assert status_of(f.getDirectionalDerivative, outputs[:1], [gravity], [1.0]) == ERROR
    assert any(f"fmi3GetDirectionalDerivative: gravity (value reference {gravity}) is not a "
               "continuous state or input" in m for m in s3.errors()), s3.errors()
    assert np.array_equal(run_loop(s3, names, H, 5, k0=10), run_loop(s2, names, H, 5, k0=10))
    s2.free()
    s3.free()

    md, folder = unpacked(fmu_path("two_link_torque", 3))
    md2, folder2 = unpacked(fmu_path("two_link_torque"))
    m3 = FMU3Model(guid=md.guid, unzipDirectory=folder, modelIdentifier=md.modelExchange.modelIdentifier,
                   instanceName="jacobian_me3")
    m3.instantiate()
    m2 = fmpy.fmi2.FMU2Model(guid=md2.guid, unzipDirectory=folder2,
                             modelIdentifier=md2.modelExchange.modelIdentifier,
                             instanceName="jacobian_me2")
    m2.instantiate()
    m2.setupExperiment(startTime=0.0)
    m3.enterInitializationMode(startTime=0.0)
    m2.enterInitializationMode()
    m3.exitInitializationMode()
    m2.exitInitializationMode()
    m3.updateDiscreteStates()
    m2.newDiscreteStates()
    m3.enterContinuousTimeMode()
    m2.enterContinuousTimeMode()
    nx = md.numberOfContinuousStates
    x = (fmi3Float64 * nx)()
    m3.getContinuousStates(x, nx)
    x[0] += 1e-3  # off the rest position, the same in both
    m3.setContinuousStates(x, nx)
    m2.setContinuousStates(x, nx)
    ders = [u.variable.valueReference for u in md.derivatives]
    known = [u.variable.derivative.valueReference for u in md.derivatives[:4]] + \
        [v.valueReference for v in md.modelVariables if v.causality == "input"]
    for k in known:
        d3 = m3.getDirectionalDerivative(ders, [k], [1.0])
        assert d3 == m2.getDirectionalDerivative(ders, [k], [1.0]) and any(d3)
    for m in (m3, m2):
        m.terminate()
        m.freeInstance()


# -- Model Exchange ---------------------------------------------------------------------------
def test_model_exchange_gives_the_fmi2_results_and_the_co_simulations():
    """FMPy's own integrator (CVode) on the 3.0 FMU's states and derivatives: the same as
    on the 2.0 FMU's, and the co-simulation's adaptive method at tight tolerances to
    1e-6 rad (CVode at rtol 1e-8 and dopri5 at 1e-10 agree to a few 1e-8 here:
    measured with these settings, max 2.4e-8 rad on the joint angles)."""
    kw = dict(stop_time=0.05, output_interval=H)
    me = dict(fmi_type="ModelExchange", relative_tolerance=1e-8, **kw)
    me2 = fmpy.simulate_fmu(str(fmu_path("two_link")), **me)
    me3 = fmpy.simulate_fmu(str(fmu_path("two_link", 3)), **me)
    assert me3.dtype.names == me2.dtype.names
    assert max(np.max(np.abs(me3[n] - me2[n])) for n in me2.dtype.names) <= SAME
    cs3 = fmpy.simulate_fmu(str(fmu_path("two_link", 3)), start_values={
        "solver.method": "dopri5", "solver.rtol": 1e-10, "solver.atol": 1e-12}, **kw)
    for name in ("joint1.angle", "joint2.angle"):
        assert np.ptp(cs3[name]) > 1e-3  # it swings
        assert np.max(np.abs(me3[name] - cs3[name])) < 1e-6, name


def test_model_exchange_refusals_leave_the_instance_usable():
    md, folder = unpacked(fmu_path("two_link", 3))
    seen = []
    m = FMU3Model(guid=md.guid, unzipDirectory=folder, modelIdentifier="two_link",
                  instanceName="me3")
    m.instantiate(loggingOn=True, logMessage=lambda e, st, c, t: seen.append((st, t.decode())))
    nx = m.getNumberOfContinuousStates()
    assert nx == md.numberOfContinuousStates > 0 and m.getNumberOfEventIndicators() == 0
    m.enterInitializationMode(startTime=0.0)
    m.exitInitializationMode()
    assert m.updateDiscreteStates() == (False, False, False, False, False, 0.0)
    m.enterContinuousTimeMode()
    x, dx, again = (fmi3Float64 * nx)(), (fmi3Float64 * nx)(), (fmi3Float64 * nx)()
    m.getContinuousStates(x, nx)
    m.getContinuousStateDerivatives(dx, nx)
    bad = (fmi3Float64 * nx)(*x)
    bad[3] = float("nan")
    for call, args, text in ((m.setContinuousStates, (bad, nx), "is nan; give finite states"),
                             (m.setContinuousStates, (x, nx - 1), f"{nx - 1} states, but the FMU has {nx}"),
                             (m.getContinuousStateDerivatives, (dx, nx + 1), "derivatives, but"),
                             (m.getEventIndicators, (dx, 1), "the FMU has none"),
                             (m.setTime, (float("inf"),), "is not finite; nothing set")):
        assert status_of(call, *args) == ERROR
        assert any(text in t for st, t in seen if st == ERROR), (text, seen)
    # finite states far from any motion: the slave's message names the FMI 3.0 call
    m.setContinuousStates((fmi3Float64 * nx)(*[1e300] * nx), nx)
    assert status_of(m.getContinuousStateDerivatives, again, nx) == ERROR
    assert seen[-1][1].startswith("two_link 'me3': fmi3GetContinuousStateDerivatives"), seen[-1]
    m.setContinuousStates(x, nx)
    m.getContinuousStateDerivatives(again, nx)  # the states and time stayed
    assert list(again) == list(dx)
    assert status_of(m.fmi3DoStep, m.component, 0.0, H, fmi3Boolean(True), None, None, None,
                     None) == ERROR
    assert any("fmi3DoStep is a function of co-simulation, and this is a Model Exchange "
               "instance" in t for _, t in seen)
    m.terminate()
    m.freeInstance()
    assert not any("fmi2" in t for _, t in seen)


# -- a C host, and exits ----------------------------------------------------------------------
@pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc")
def test_c_host_runs_the_fmu_in_an_empty_environment(tmp_path):
    exe = compile_native(tmp_path, "fmu3_harness")
    unzip = tmp_path / "two_link"
    with zipfile.ZipFile(fmu_path("two_link", 3)) as z:
        z.extractall(unzip)
    md = fmpy.read_model_description(str(unzip / "modelDescription.xml"))
    names = ["joint1.angle", "joint2.angle", "energy.total"]
    vr = {v.name: v.valueReference for v in md.modelVariables}
    r = subprocess.run([str(exe), str(unzip), "two_link", md.guid, "200", str(H)] +
                       [str(vr[n]) for n in names], cwd=tmp_path, env={"PATH": "/usr/bin:/bin"},
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, (r.returncode, r.stdout[-3000:], r.stderr[-2000:])
    assert "fmi3DoStep is not allowed in state instantiated" in r.stdout
    assert "roundtrip identical" in r.stdout and "done" in r.stdout
    got = {int(line.split()[1]): float(line.split()[2])
           for line in r.stdout.splitlines() if line.startswith("value ")}
    # the same compiled code in another process, started by the FMU itself: the 2.0
    # FMU's values here after the same 400 steps
    s2 = Slave(fmu_path("two_link"), "c_host_ref").init()
    expected = run_loop(s2, names, H, 400)[-1]
    s2.free()
    assert np.max(np.abs(np.array([got[vr[n]] for n in names]) - expected)) <= SAME


def test_scripts_of_many_runs_and_spawned_pools_exit_cleanly(tmp_path):
    (tmp_path / "runs.py").write_text(EXIT_SCRIPT)
    (tmp_path / "pool.py").write_text(POOL_SCRIPT)
    fmu = fmu_path("two_link", 3)
    scripts = exit_failures(tmp_path / "runs.py", fmu, 15, SCRIPT_RUNS, tmp_path)
    pools = exit_failures(tmp_path / "pool.py", fmu, 10, POOL_RUNS, tmp_path)
    print(f"STRESS fmi3 scripts={SCRIPT_RUNS}x15 script_failures={len(scripts)} "
          f"pools={POOL_RUNS}x2x10 pool_failures={len(pools)}")
    assert scripts == [] and pools == []


# -- the clients --------------------------------------------------------------------------------
def test_flexbeam_run_and_the_sweeps_take_an_fmi3_fmu(tmp_path, capsys):
    from flexbeam_tools.run_fmu import main as run_main
    from flexbeam_tools.sweep import run_sweep
    path = str(fmu_path("two_link", 3))
    out = tmp_path / "run.csv"
    assert run_main([path, "--stop-time", "0.05", "--set", "beam1.EI=2e3",
                     "--set", "solver.method=dopri5", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "simulated 0 to 0.05 s in 50 steps" in text and out.is_file()
    assert run_main([path, "--stop-time", "0.05", "--set", "solver.dt=2e-3"]) == 1
    assert "largest stable step" in capsys.readouterr().err  # the FMU's message
    kw = dict(params={"beam1.EI": "1e2:1e3:2", "solver.dt": [0.0, 2e-3]},
              outputs=["joint2.angle"], t_end=0.02, backend="serial", progress=False)
    r3 = run_sweep(path, **kw)
    r2 = run_sweep(str(fmu_path("two_link")), **kw)
    assert list(r3["status"]) == list(r2["status"]) == ["ok", "failed", "ok", "failed"]
    ok = r3["status"] == "ok"
    assert np.array_equal(r3["joint2.angle.final"][ok], r2["joint2.angle.final"][ok])
    assert "largest stable step" in r3.failure_report()
