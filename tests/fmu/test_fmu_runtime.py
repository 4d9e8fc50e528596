"""The FMU's own runtime (fmu_src/runtime) under wrong calls, in both FMI versions: each
refusal is fmi2Error (fmi3Error) with a message that names the call and what is wrong,
nothing changes, and the next call on the instance works; what the FMI 3.0 FMU does not
declare, and each version's handles passed to the other's functions, are refused too.
Also: threads, memory, exits, and two FMUs of different sources in one process."""
import ctypes
import gc
import io
import json
import os
import subprocess
import sys
import textwrap
import threading
import zipfile
from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave, fmi2String, fmi2ValueReference
from fmpy.fmi3 import fmi3Boolean, fmi3Float64, fmi3ValueReference

import build_fmu
from support.fmu import (ERROR, HAS_MALLINFO2, HEAP_CORRUPTION, OK, ROOT, SCENES, Slave, Slave3,
                         assert_goes_on, clean_env, fmu_path, heap_in_use, messages_of,
                         output_names, run_loop, status_of, stepped, unpacked)
from support.stress import at_counts

H = 1e-3
PY = sys.executable
#: the state of an initialized co-simulation instance, as the messages name it
RUNNING = {2: "stepComplete", 3: "stepMode"}


# -- FMU states --------------------------------------------------------------------------
@pytest.mark.parametrize("kind", ["junk", "truncated", "empty", "foreign"])
def test_bad_state_bytes_are_refused_and_the_instance_goes_on(kind, fmi_version):
    s = stepped(f"bytes_{kind}", fmi_version=fmi_version)
    good = s.serialize(s.get_state())
    if kind == "foreign":
        other = stepped("bytes_other", 0, "two_link_torque", fmi_version=fmi_version)
        data = other.serialize(other.get_state())
        other.free()
    else:
        data = {"junk": b"\x80\x05not a state at all" * 7, "truncated": good[:len(good) // 2],
                "empty": b""}[kind]
    before = s.get(output_names(s.md))
    try:
        state = s.deserialize(data)
        assert status_of(s.set_state, state) == ERROR
        call = s.call("SetFMUState")
    except FMICallException as exc:
        assert exc.status == ERROR
        call = s.call("DeserializeFMUState")
    assert any(f"{call} refused" in m for m in s.errors()), s.errors()
    assert np.array_equal(s.get(output_names(s.md)), before)
    assert_goes_on(s)
    s.free()


def test_a_state_that_is_null_foreign_or_freed_is_refused(fmi_version):
    s = stepped("state_null", fmi_version=fmi_version)
    assert status_of(s.raw, "SetFMUState", None) == ERROR
    assert any(f"{s.call('SetFMUState')}: the state is NULL" in m for m in s.errors()), \
        s.errors()
    other = stepped("state_owner", fmi_version=fmi_version)
    foreign = other.get_state()
    assert status_of(s.set_state, foreign) == ERROR
    assert any("is not a state of this instance" in m for m in s.errors()), s.errors()
    other.free_state(foreign)
    # a freed state is refused too
    mine = s.get_state()
    s.free_state(mine)
    assert not mine  # fmi2FreeFMUstate (fmi3FreeFMUState) sets it to NULL
    assert status_of(s.raw, "SetFMUState", ctypes.c_void_p(id(s))) == ERROR
    other.free()
    assert_goes_on(s)
    s.free()


# -- value references and types ---------------------------------------------------------------
def test_value_references_out_of_range_or_negative_are_refused(fmi_version):
    s = stepped("vr_range", fmi_version=fmi_version)
    names = output_names(s.md)
    before = s.get(names)
    n_vars = len(s.md.modelVariables)  # FMI 3.0: the last one is the time, n_vars - 1
    for vr in (n_vars, 4294967275, -1 & 0xFFFFFFFF):  # unsigned: -1 is 4294967295
        assert status_of(s.api("GetFloat64"), [vr]) == ERROR
        assert any(f"value reference {vr} does not exist" in m for m in s.errors()), s.errors()
        assert status_of(s.api("SetFloat64"), [vr], [1.0]) == ERROR
        assert status_of(s.api("GetInt32"), [vr]) == ERROR
        assert status_of(s.fmu.getString, [vr]) == ERROR
    # a valid reference in the same call does not make it pass, nor is it written
    energy = s.vr["energy.dissipated"]
    assert status_of(s.api("GetFloat64"), [energy, 4294967295]) == ERROR
    # nothing was changed, and the instance steps on
    assert np.array_equal(s.get(names), before)
    assert s.get(["gravity"]) == [9.81]
    assert_goes_on(s)
    s.free()


def test_value_references_of_the_wrong_type_are_refused(client, fmu):
    s = client(fmu("two_link"), "vr_type")
    s.enter_initialization()
    real, integer = s.TYPES["Float64"], s.TYPES["Int32"]
    elements, method, gravity = s.vr["beam1.elements"], s.vr["solver.method"], s.vr["gravity"]
    assert status_of(s.api("GetFloat64"), [elements]) == ERROR
    assert any(f"value reference {elements} (beam1.elements) is an {integer} parameter, not a "
               f"{real} variable" in m for m in s.errors()), s.errors()
    assert status_of(s.api("GetInt32"), [gravity]) == ERROR
    assert any(f"is a {real} parameter, not an {integer} variable" in m for m in s.errors())
    assert status_of(s.fmu.setString, [gravity], ["rk4"]) == ERROR
    assert status_of(s.api("SetInt32"), [method], [3]) == ERROR
    assert status_of(s.fmu.getBoolean, [gravity]) == ERROR
    assert any(f"is a {real} parameter, not a Boolean variable" in m for m in s.errors())
    assert status_of(s.api("SetFloat64"), [s.vr["energy.total"]], [1.0]) == ERROR
    assert any("cannot set output energy.total" in m for m in s.errors())
    # nothing was changed, and the instance initializes and steps
    assert s.get(["gravity"]) == [9.81] and s.get_string("solver.method") == "rk4"
    s.fmu.exitInitializationMode()
    assert_goes_on(s, k0=0)
    s.free()


def test_fmi3s_other_types_the_time_and_value_counts_are_refused():
    """The FMI 3.0 types the FMU has no variables of, the independent variable time, and
    nValues that is not the number of values (every variable is a scalar)."""
    s = stepped("refs", fmi_version=3)
    names = output_names(s.md)
    before = s.get(names)
    gravity, angle = s.vr["gravity"], s.vr["joint1.angle"]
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
    assert status_of(s.fmu.getFloat64, [angle, gravity], 1) == ERROR  # nValues = 1
    assert any("nValues is 1 for 2 value references" in m for m in s.errors()), s.errors()
    refs = (fmi3ValueReference * 2)(angle, angle)
    values = (fmi3Float64 * 2)()
    assert status_of(s.fmu.fmi3SetFloat64, s.fmu.component, refs, 2, values, 3) == ERROR
    assert status_of(s.fmu.fmi3GetInt32, s.fmu.component, refs, 2, None, 0) == ERROR
    # nothing was changed, and the instance steps on
    assert np.array_equal(s.get(names), before)
    assert_goes_on(s)
    s.free()


def test_invalid_utf8_in_set_string_is_refused():
    s = Slave(fmu_path("two_link"), "utf8")
    s.fmu.setupExperiment(startTime=0.0)
    s.fmu.enterInitializationMode()
    method = s.vr["solver.method"]
    refs = (fmi2ValueReference * 1)(method)
    for raw in (b"\xff\xfe", b"rk\xc3", b"\xed\xa0\x80"):  # bad byte, truncated, surrogate
        values = (fmi2String * 1)(raw)
        assert status_of(s.fmu.fmi2SetString, s.fmu.component, refs, 1, values) == ERROR
        assert any("solver.method is not valid UTF-8" in m for m in s.errors()), s.errors()
    assert s.fmu.getString([method]) == [b"rk4"]
    s.fmu.setString([method], ["verlet"])  # a valid one goes through
    assert s.fmu.getString([method]) == [b"verlet"]
    s.fmu.exitInitializationMode()
    assert s.step(0.0, H) == OK
    s.free()


# -- sequence -------------------------------------------------------------------------------
def test_calls_out_of_sequence_are_refused_with_the_state_named(client, fmu):
    s = client(fmu("two_link"), "sequence")
    step, running = s.call("DoStep"), RUNNING[s.fmi_version]
    assert s.step(0.0, H) == ERROR
    assert any(f"{step} is not allowed in state instantiated (only in: {running})" in m
               for m in s.errors()), s.errors()
    assert status_of(s.fmu.exitInitializationMode) == ERROR
    assert any(f"{s.call('ExitInitializationMode')} is not allowed in state instantiated" in m
               for m in s.errors())
    assert status_of(s.api("GetFloat64"), [0]) == ERROR
    assert status_of(s.fmu.terminate) == ERROR
    s.enter_initialization()
    assert status_of(s.fmu.enterInitializationMode) == ERROR
    assert any("not allowed in state initializationMode" in m for m in s.errors())
    if s.fmi_version == 2:  # FMI 3.0 has no setupExperiment
        assert status_of(s.fmu.setupExperiment, None, 0.0) == ERROR
    assert s.step(0.0, H) == ERROR
    assert any(f"in state initializationMode (only in: {running})" in m for m in s.errors())
    s.fmu.exitInitializationMode()
    assert status_of(s.fmu.exitInitializationMode) == ERROR
    assert any(f"not allowed in state {running}" in m for m in s.errors())
    assert s.step(0.0, H) == OK  # the proper sequence still works
    s.fmu.terminate()
    assert s.step(H, H) == ERROR
    assert any(f"{step} is not allowed in state terminated" in m for m in s.errors())
    s.fmu.reset()  # and a reset brings it back
    s.init()
    assert_goes_on(s, k0=0)
    s.free()


def test_fmi3_calls_of_event_mode_and_model_exchange_are_refused_in_co_simulation():
    """A co-simulation without event mode: the event-mode calls are refused, saying so, as
    is a Model Exchange function; the instance goes on."""
    s = Slave3(fmu_path("two_link", 3), "no_events")
    s.fmu.enterInitializationMode(startTime=0.0)
    x = (fmi3Float64 * 4)()
    assert status_of(s.fmu.fmi3GetContinuousStates, s.fmu.component, x, 4) == ERROR
    assert any("fmi3GetContinuousStates is a function of Model Exchange, and this is a "
               "co-simulation instance" in m for m in s.errors())
    s.fmu.exitInitializationMode()
    for call in (s.fmu.enterEventMode, s.fmu.enterStepMode, s.fmu.updateDiscreteStates):
        assert status_of(call) == ERROR
    assert sum("no event mode" in m for m in s.errors()) == 3, s.errors()
    assert_goes_on(s, k0=0)
    s.free()


TOKEN = {2: "GUID", 3: "instantiationToken"}


def test_a_wrong_guid_fails_instantiation_with_a_message(client, fmu):
    with pytest.raises(Exception, match="nstantiate"):
        client(fmu("two_link"), "wrong_guid", guid="{not-this-fmu}")
    seen = [m for _, _, m in messages_of("wrong_guid")]
    assert any(f"{TOKEN[client.fmi_version]} {{not-this-fmu}} is not this FMU's" in m
               for m in seen), seen


def test_what_the_fmi3_fmu_does_not_declare_is_refused_with_a_message():
    md, folder = unpacked(fmu_path("two_link", 3))
    for options, text in ((dict(eventModeUsed=True), "eventModeUsed is true, but the "
                           "co-simulation has no event mode"),
                          (dict(requiredIntermediateVariables=[0]), "requiredIntermediateVariables "
                           "given, but the FMU provides no intermediate update")):
        with pytest.raises(Exception, match="Failed to instantiate"):
            Slave3(fmu_path("two_link", 3), "refused", **options)
        assert any(text in m for _, _, m in messages_of("refused")), messages_of("refused")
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
    assert s.step_result(0.0, 0.01)[1:4] == (False, False, False) and updates == []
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


def _library(folder):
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
    lib, seen2 = _library(folder), []
    callbacks = fmi2_callbacks(lambda instance, status, category, text: seen2.append(text))
    uri = f"file://{folder}/resources".encode()
    assert not lib.fmi2Instantiate(b"cross2", 1, b"{not-this-fmu}", uri, ctypes.byref(callbacks),
                                   0, 1)
    assert any("GUID {not-this-fmu} is not this FMU's" in m for m in seen2), seen2
    c2 = lib.fmi2Instantiate(b"cross2", 1, md.guid.encode(), uri, ctypes.byref(callbacks), 0, 1)
    assert c2, seen2
    refs, value = (ctypes.c_uint * 1)(s3.vr["beam1.EI"]), (ctypes.c_double * 1)(-5.0)
    assert lib.fmi2SetupExperiment(c2, 0, 0.0, 0.0, 0, 0.0) == OK
    assert lib.fmi2EnterInitializationMode(c2) == OK and lib.fmi2SetReal(c2, refs, 1, value) == OK
    assert lib.fmi2ExitInitializationMode(c2) == ERROR  # the error state
    out = [fmi3Boolean(), fmi3Boolean(), fmi3Boolean(), fmi3Float64()]
    assert lib.fmi3DoStep(c2, 0.0, H, fmi3Boolean(True), *map(ctypes.byref, out)) == ERROR
    assert "fmi3DoStep on an instance of the FMI 2.0 functions" in seen2[-1], seen2
    assert lib.fmi2GetReal(s3.fmu.component, refs, 1, value) == ERROR
    assert "fmi2GetReal on an instance of the FMI 3.0 functions" in s3.errors()[-1]
    s3.messages.clear()  # that one names an FMI 2.0 function, on purpose
    state = s3.fmu.getFMUState()
    assert lib.fmi3DoStep(state, 0.0, H, fmi3Boolean(True), *map(ctypes.byref, out)) == ERROR
    s3.fmu.freeFMUState(state)
    assert lib.fmi2Reset(c2) == OK  # the 2.0 instance recovers, the 3.0 one steps on
    lib.fmi2FreeInstance(c2)
    assert s3.step(0.0, H) == OK
    s3.free()


def test_a_second_free_and_calls_on_a_freed_instance_are_refused(capfd):
    s = stepped("freed")
    other = stepped("still_alive")
    c = s.fmu.component
    s.fmu.fmi2FreeInstance(c)  # FMPy's freeInstance also unloads the library: call it bare
    s.fmu.fmi2FreeInstance(c)
    assert "fmi2FreeInstance" in capfd.readouterr().err
    assert status_of(s.fmu.doStep, 20 * H, H) == ERROR
    assert "fmi2DoStep on" in capfd.readouterr().err
    assert_goes_on(other)  # the process and the other instance are fine
    other.free()


def test_debug_logging_categories():
    s = Slave(fmu_path("two_link"), "categories", logging=False)
    assert status_of(s.fmu.setDebugLogging, True, ["logNoSuchThing"]) == ERROR
    assert any("unknown log category 'logNoSuchThing'" in m for m in s.errors())
    s.fmu.setDebugLogging(True, ["logStatusError"])
    s.init()
    assert s.step(0.5, H) == ERROR
    assert any("but the FMU is at t = 0.0" in m for m in s.errors())
    s.free()


# -- threads, memory --------------------------------------------------------------------------
@pytest.mark.parametrize("n", [2, 4])
@pytest.mark.slow
def test_instances_stepping_in_threads_match_serial_runs(n):
    """n instances (each its own gravity) stepping in n threads at once give exactly the
    rows of stepping them one after the other: the compiled steps run without the GIL
    and share nothing."""
    names = output_names(fmpy.read_model_description(str(fmu_path("two_link"))))
    gravities = [9.81, 3.0, 1.6, 24.8][:n]

    def run(name, gravity, out):
        s = Slave(fmu_path("two_link"), name).init(reals={"gravity": gravity})
        out[name] = run_loop(s, names, H, 300)
        s.free()

    serial, threaded = {}, {}
    for k, g in enumerate(gravities):
        run(f"serial{n}_{k}", g, serial)
    threads = [threading.Thread(target=run, args=(f"thread{n}_{k}", g, threaded))
               for k, g in enumerate(gravities)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=300)
    for k in range(n):
        assert np.array_equal(threaded[f"thread{n}_{k}"], serial[f"serial{n}_{k}"])
    assert not np.array_equal(serial[f"serial{n}_0"], serial[f"serial{n}_1"])


def _rss_mb():
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


@pytest.mark.skipif(not HAS_MALLINFO2, reason="needs glibc >= 2.33")
@at_counts("cycles")
@pytest.mark.slow
def test_instantiate_free_cycles_and_unfreed_states_leak_nothing(counts):
    """Full cycles through FMPy (which also unloads the library each time), freed with
    three FMU states still held: fmi2FreeInstance frees them."""
    cycles = counts["cycles"]
    path = fmu_path("two_link")
    md, unzip = unpacked(path)

    def cycle():
        s = FMU2Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier="two_link",
                      instanceName="cycle")
        s.instantiate()
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.exitInitializationMode()
        s.doStep(0.0, H)
        for _ in range(3):
            s.getFMUstate()
        s.terminate()
        s.freeInstance()

    for _ in range(max(100, cycles)):  # warm-up: caches, allocator pools
        cycle()
    gc.collect()
    before, objects, rss = heap_in_use() / 2**20, len(gc.get_objects()), _rss_mb()
    for _ in range(cycles):
        cycle()
    gc.collect()
    growth, left = heap_in_use() / 2**20 - before, len(gc.get_objects()) - objects
    print(f"STRESS cycles={cycles} malloc_growth_mb={growth:.4f} rss_growth_mb={_rss_mb() - rss:.3f}")
    assert left <= 0  # no Python object outlives its instance
    assert growth < 0.2, growth  # a leaked slave is ~0.3 MB, a leaked state ~10 kB


# -- two FMUs of different sources, a user's own `model` ---------------------------------------
COLLISION = textwrap.dedent("""
    import json, sys
    sys.path.insert(0, sys.argv[1])
    import model  # the user's own package called `model`
    assert model.USERS_OWN
    import fmpy
    out = {}
    for path in sys.argv[2:]:
        r = fmpy.simulate_fmu(path, stop_time=0.05, output_interval=1e-3)
        out[path] = float(r["joint1.angle"][-1])
    again = fmpy.simulate_fmu(sys.argv[2], stop_time=0.05, output_interval=1e-3)
    packages = {n: m.__file__ for n, m in sys.modules.items()
                if n.startswith("flexbeam_model_") and "." not in n}
    print(json.dumps({"out": out, "again": float(again["joint1.angle"][-1]),
                      "packages": packages, "marked": [n for n in packages
                                                        if hasattr(sys.modules[n], "COPY_MARK")],
                      "model": model.__file__}))
""")


@pytest.mark.slow
def test_fmus_of_different_sources_and_a_users_model_package_in_one_process(tmp_path):
    copy = tmp_path / "model_copy"
    import shutil
    shutil.copytree(ROOT / "model", copy, ignore=build_fmu.SOURCES_ONLY)
    with open(copy / "__init__.py", "a") as f:
        f.write("\nCOPY_MARK = True  # a harmless change: other sources, another package\n")
    other = build_fmu.build_fmu(SCENES / "two_link.toml", tmp_path / "two_link_copy.fmu",
                                model_package=copy)
    user = tmp_path / "user"
    (user / "model").mkdir(parents=True)
    (user / "model" / "__init__.py").write_text("USERS_OWN = True\n")
    script = tmp_path / "collision.py"
    script.write_text(COLLISION)
    env = dict(os.environ)  # the cache the build compiled the copy into
    env.pop("PYTHONPATH", None)
    first = str(fmu_path("two_link"))
    r = subprocess.run([PY, str(script), str(user), first, str(other)], cwd=tmp_path, env=env,
                       capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    got = json.loads(r.stdout.strip().splitlines()[-1])
    assert got["model"] == str(user / "model" / "__init__.py")  # untouched
    assert len(got["packages"]) == 2 and len(got["marked"]) == 1, got
    # each FMU ran its own package; the results are the same physics
    assert got["out"][first] == got["out"][str(other)] == got["again"]



REUSE = textwrap.dedent("""
    import json, shutil, sys
    import fmpy
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    md = read_model_description(sys.argv[1])
    out, folders = [], [extract(sys.argv[1]) for _ in range(3)]
    for k, folder in enumerate(folders):
        s = FMU2Slave(guid=md.guid, unzipDirectory=folder, instanceName=f"run{k}",
                      modelIdentifier=md.coSimulation.modelIdentifier)
        s.instantiate()
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.exitInitializationMode()
        s.doStep(0.0, 1e-3)
        out.append(s.getReal([0])[0])
        s.terminate()
        s.freeInstance()
        s.freeLibrary()
        shutil.rmtree(folder)  # gone before the next one: nothing of it may be needed
    loaders = {k: str(m.__file__) for k, m in sys.modules.items()
               if k.startswith("flexbeam_fmu_") and k.endswith("_bootstrap")}
    print(json.dumps({"out": out, "loaders": loaders, "first": str(folders[0])}))
""")


def test_an_fmu_unpacked_again_reuses_the_processs_loader(tmp_path):
    """A master that unpacks the FMU for every run (fmpy.simulate_fmu) runs the loader
    once per process: later instances, from other folders, take it from sys.modules (it
    was 1.8 ms of each instance), and run as the first did after its folder is gone."""
    script = tmp_path / "reuse.py"
    script.write_text(REUSE)
    r = subprocess.run([PY, str(script), str(fmu_path("two_link"))], cwd=tmp_path,
                       env=clean_env(), capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    got = json.loads(r.stdout.strip().splitlines()[-1])
    assert len(set(got["out"])) == 1, got["out"]
    (name, path), = got["loaders"].items()
    assert name.startswith("flexbeam_fmu_") and path.startswith(got["first"])


# -- exits ----------------------------------------------------------------------------------------
EXIT_SCRIPT = textwrap.dedent("""
    import sys
    import fmpy
    for k in range(int(sys.argv[2])):  # each run unpacks and loads its own copy of the binary
        fmpy.simulate_fmu(sys.argv[1], stop_time=0.02)
""")
POOL_SCRIPT = textwrap.dedent("""
    import multiprocessing, sys
    import fmpy

    def run(path):
        return float(fmpy.simulate_fmu(path, stop_time=0.02)["energy.total"][-1])

    if __name__ == "__main__":
        with multiprocessing.get_context("spawn").Pool(2) as pool:
            print(pool.map(run, [sys.argv[1]] * int(sys.argv[2])))
""")


def exit_failures(script, fmu, calls, runs, cwd):
    """Non-zero exits or heap messages over ``runs`` processes of ``script``."""
    bad = []
    for _ in range(runs):
        r = subprocess.run([PY, str(script), str(fmu), str(calls)], cwd=cwd, env=clean_env(),
                           capture_output=True, text=True, timeout=600)
        if r.returncode != 0 or any(s in r.stderr for s in HEAP_CORRUPTION):
            bad.append((r.returncode, r.stderr[-800:]))
    return bad


@at_counts("scripts", "pools")
@pytest.mark.slow
def test_scripts_of_many_runs_and_spawned_pools_exit_cleanly(tmp_path, fmi_version, fmu, counts):
    (tmp_path / "runs.py").write_text(EXIT_SCRIPT)
    (tmp_path / "pool.py").write_text(POOL_SCRIPT)
    runs, pools = counts["scripts"], counts["pools"]
    script_failures = exit_failures(tmp_path / "runs.py", fmu("two_link"), 15, runs, tmp_path)
    pool_failures = exit_failures(tmp_path / "pool.py", fmu("two_link"), 10, pools, tmp_path)
    print(f"STRESS fmi{fmi_version} scripts={runs}x15 script_failures={len(script_failures)} "
          f"pools={pools}x2x10 pool_failures={len(pool_failures)}")
    assert script_failures == [] and pool_failures == []


# -- a first run from the compiled cache the FMU carries ---------------------------------------
FIRST_RUN = textwrap.dedent("""
    import json, sys, time
    import fmpy
    t = time.perf_counter()
    r = fmpy.simulate_fmu(sys.argv[1], stop_time=0.01, fmi_type=sys.argv[2])
    print(json.dumps({"seconds": time.perf_counter() - t, "final": float(r["joint1.angle"][-1])}))
""")


def seed_of(fmu):
    """{<folder in the model package>/<file>: bytes} of the compiled cache an FMU carries."""
    loader = build_fmu.slave_module("loader")
    with zipfile.ZipFile(fmu) as z:
        return loader.seed_files(io.BytesIO(z.read(f"resources/{loader.SEED}")))


def assert_first_run_compiles_nothing(fmu, folder, interface="CoSimulation"):
    """A first run of the FMU (through ``interface``) with an empty user cache (in
    ``folder``) compiles nothing: the cache files after it are the ones the FMU carries,
    byte for byte."""
    seed = seed_of(fmu)
    assert any(n.endswith(".nbc") for n in seed) and any(n.endswith(".nbi") for n in seed)
    folder.mkdir(exist_ok=True)
    (folder / "first.py").write_text(FIRST_RUN)
    env = clean_env(XDG_CACHE_HOME=str(folder / "empty-cache"))
    r = subprocess.run([PY, str(folder / "first.py"), str(fmu), interface], cwd=folder, env=env,
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    print(f"first run on an empty cache: {json.loads(r.stdout.splitlines()[-1])['seconds']:.2f} s")
    (copy,) = (folder / "empty-cache" / "flexbeam").glob("model-*")
    after = {}
    for path in (copy / "model").rglob("__pycache__/*"):
        if path.suffix in (".nbi", ".nbc"):
            place = path.parent.parent.relative_to(copy / "model").as_posix()
            after[path.name if place == "." else f"{place}/{path.name}"] = path.read_bytes()
    assert after == {n: b for n, b in seed.items() if n.endswith((".nbi", ".nbc"))}


@pytest.mark.slow
def test_a_first_run_on_an_empty_cache_starts_from_the_fmus_compiled_cache(tmp_path):
    """The FMU carries the numba cache of its build; with an empty user cache, a first
    run on this machine (same CPU) compiles nothing."""
    assert_first_run_compiles_nothing(fmu_path("two_link"), tmp_path)


@pytest.mark.slow
def test_a_first_model_exchange_run_on_an_empty_cache_compiles_nothing(tmp_path):
    """The build compiles the Model Exchange kernels too (its slave, a co-simulation
    instance, binds them on first use only): the FMU carries them, and a first Model
    Exchange run on this machine compiles nothing."""
    assert_first_run_compiles_nothing(fmu_path("two_link"), tmp_path, "ModelExchange")


@pytest.mark.slow
def test_an_fmu_built_beside_another_configuration_carries_its_own_kernels_only(tmp_path):
    """A builder's kernel cache holds what every FMU of the same sources compiled there
    (a two_link_torque FMU built against the suite's carried 11.2 MB, 3 MB built alone):
    two_link built (build_fmu.py) in a cache that holds its own kernels (two_link's FMU,
    as fmu_path built it, seeded it) and another configuration's (two_link under
    five_point, built there first) carries two_link's kernels, all of them, is no larger
    than two_link's FMU within 3 %, and its first run still compiles nothing."""
    loader = build_fmu.slave_module("loader")
    own = fmu_path("two_link")
    resources = Path(unpacked(own)[1]) / "resources"
    cache = tmp_path / "cache"
    loader.cached_model_dir(loader.model_sources(resources),
                            loader.runtime_setting(resources, "model.digest"),
                            seed=resources / loader.SEED,
                            root=cache / "flexbeam")
    other = tmp_path / "five_point.toml"
    other.write_text('bending = "five_point"\n' + (SCENES / "two_link.toml").read_text())
    env = dict(os.environ, XDG_CACHE_HOME=str(cache))  # the suite's configurations
    for scene, out in ((other, "five_point.fmu"), (SCENES / "two_link.toml", "two_link.fmu")):
        r = subprocess.run([PY, str(ROOT / "build_fmu.py"), str(scene), "-o", str(tmp_path / out)],
                           env=env, capture_output=True, text=True, timeout=900)
        assert r.returncode == 0, r.stderr[-3000:]
    built, cached = tmp_path / "two_link.fmu", list(cache.rglob("__pycache__/*.nb[ic]"))
    sizes = {"two_link (fmu_path)": own.stat().st_size, "two_link beside five_point":
             built.stat().st_size, "five_point": (tmp_path / "five_point.fmu").stat().st_size,
             "the cache's kernels": sum(p.stat().st_size for p in cached)}
    print(", ".join(f"{name} {size / 1e6:.2f} MB" for name, size in sizes.items()))
    # the other configuration is there: the whole cache, uncompressed, is far larger
    assert sizes["the cache's kernels"] > 2 * sizes["two_link (fmu_path)"]
    kernels = {n: b for n, b in seed_of(own).items() if n.endswith(".nbc")}
    assert kernels.items() <= seed_of(built).items()
    assert sizes["two_link beside five_point"] <= 1.03 * sizes["two_link (fmu_path)"]
    assert_first_run_compiles_nothing(built, tmp_path / "first")
