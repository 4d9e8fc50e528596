"""The FMU's own runtime (fmu_src/runtime) under wrong calls: each refusal is fmi2Error
with a message that names the call and what is wrong, nothing changes, and the next call
on the instance works. Also: threads, memory, exits, and two FMUs of different sources
in one process."""
import ctypes
import gc
import io
import json
import os
import subprocess
import sys
import textwrap
import threading

import fmpy
import numpy as np
import pytest
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave, fmi2String, fmi2ValueReference

import build_fmu
import support.fmu
from support.fmu import (CHILD_CACHE, ERROR, HAS_MALLINFO2, OK, ROOT, SCENES, Slave, assert_goes_on,
                         fmu_path, heap_in_use, output_names, run_loop, status_of, unpacked)

H = 1e-3
PY = sys.executable


def stepped(name, n=20, reals=None):
    return support.fmu.stepped(name, n, reals=reals)


# -- FMU states --------------------------------------------------------------------------
# FMPy's names of the state functions: get, serialize, deserialize, set
STATE_API = {2: ("getFMUstate", "serializeFMUstate", "deSerializeFMUstate", "setFMUstate"),
             3: ("getFMUState", "serializeFMUState", "deserializeFMUState", "setFMUState")}


@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("kind", ["junk", "truncated", "empty", "foreign"])
def test_bad_state_bytes_are_refused_and_the_instance_goes_on(kind, version):
    s = support.fmu.stepped(f"bytes_{kind}", fmi_version=version)
    get, serialize, deserialize, restore = (getattr(s.fmu, n) for n in STATE_API[version])
    good = serialize(get())
    if kind == "foreign":
        other = support.fmu.stepped("bytes_other", 0, "two_link_torque", fmi_version=version)
        get_other, serialize_other = (getattr(other.fmu, n) for n in STATE_API[version][:2])
        data = serialize_other(get_other())
        other.free()
    else:
        data = {"junk": b"\x80\x05not a state at all" * 7, "truncated": good[:len(good) // 2],
                "empty": b""}[kind]
    before = s.get(output_names(s.md))
    try:
        state = deserialize(data)
        assert status_of(restore, state) == ERROR
        call = STATE_API[version][3]
    except FMICallException as exc:
        assert exc.status == ERROR
        call = STATE_API[version][2]
    refused = f"fmi{version}{call[0].upper()}{call[1:]} refused"
    assert any(refused in m for m in s.errors()), s.errors()
    assert np.array_equal(s.get(output_names(s.md)), before)
    assert_goes_on(s)
    s.free()


def test_set_fmu_state_null_or_foreign_is_refused():
    s = stepped("state_null")
    assert status_of(s.fmu.fmi2SetFMUstate, s.fmu.component, None) == ERROR
    assert any("fmi2SetFMUstate: the state is NULL" in m for m in s.errors()), s.errors()
    other = stepped("state_owner")
    foreign = other.fmu.getFMUstate()
    assert status_of(s.fmu.fmi2SetFMUstate, s.fmu.component, foreign) == ERROR
    assert any("is not a state of this instance" in m for m in s.errors()), s.errors()
    other.fmu.freeFMUstate(foreign)
    # a freed state is refused too
    mine = s.fmu.getFMUstate()
    s.fmu.freeFMUstate(mine)
    assert not mine  # fmi2FreeFMUstate sets it to NULL
    assert status_of(s.fmu.fmi2SetFMUstate, s.fmu.component, ctypes.c_void_p(id(s))) == ERROR
    other.free()
    assert_goes_on(s)
    s.free()


# -- value references and types ---------------------------------------------------------------
def test_value_references_out_of_range_or_negative_are_refused():
    s = stepped("vr_range")
    n_vars = len(s.md.modelVariables)
    for vr in (n_vars, 4294967295, 4294967275, -1 & 0xFFFFFFFF):  # unsigned: -1 is 4294967295
        assert status_of(s.fmu.getReal, [vr]) == ERROR
        assert any(f"value reference {vr} does not exist" in m for m in s.errors()), s.errors()
        assert status_of(s.fmu.setReal, [vr], [1.0]) == ERROR
        assert status_of(s.fmu.getInteger, [vr]) == ERROR
        assert status_of(s.fmu.getString, [vr]) == ERROR
    # a valid reference in the same call does not make it pass, nor is it written
    energy = s.vr["energy.dissipated"]
    assert status_of(s.fmu.getReal, [energy, 4294967295]) == ERROR
    assert_goes_on(s)
    s.free()


def test_value_references_of_the_wrong_type_are_refused():
    s = Slave(fmu_path("two_link"), "vr_type")
    s.fmu.setupExperiment(startTime=0.0)
    s.fmu.enterInitializationMode()
    elements, method, gravity = s.vr["beam1.elements"], s.vr["solver.method"], s.vr["gravity"]
    assert status_of(s.fmu.getReal, [elements]) == ERROR
    assert any(f"value reference {elements} (beam1.elements) is an Integer parameter, not a Real"
               in m for m in s.errors()), s.errors()
    assert status_of(s.fmu.getInteger, [gravity]) == ERROR
    assert status_of(s.fmu.setString, [gravity], ["rk4"]) == ERROR
    assert status_of(s.fmu.setInteger, [method], [3]) == ERROR
    assert status_of(s.fmu.getBoolean, [gravity]) == ERROR
    assert any("is a Real parameter, not a Boolean variable" in m for m in s.errors())
    assert status_of(s.fmu.setReal, [s.vr["energy.total"]], [1.0]) == ERROR
    assert any("cannot set output energy.total" in m for m in s.errors())
    # nothing was changed, and the instance initializes and steps
    assert s.fmu.getReal([gravity]) == [9.81] and s.fmu.getString([method]) == [b"rk4"]
    s.fmu.exitInitializationMode()
    assert_goes_on(s, k0=0)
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
def test_calls_out_of_sequence_are_refused_with_the_state_named():
    s = Slave(fmu_path("two_link"), "sequence")
    assert status_of(s.fmu.doStep, 0.0, H) == ERROR
    assert any("fmi2DoStep is not allowed in state instantiated" in m for m in s.errors())
    assert status_of(s.fmu.exitInitializationMode) == ERROR
    assert any("fmi2ExitInitializationMode is not allowed in state instantiated" in m
               for m in s.errors())
    assert status_of(s.fmu.getReal, [0]) == ERROR
    assert status_of(s.fmu.terminate) == ERROR
    s.fmu.setupExperiment(startTime=0.0)
    s.fmu.enterInitializationMode()
    assert status_of(s.fmu.enterInitializationMode) == ERROR
    assert status_of(s.fmu.setupExperiment, None, 0.0) == ERROR
    assert status_of(s.fmu.doStep, 0.0, H) == ERROR
    assert any("in state initializationMode (only in: stepComplete)" in m for m in s.errors())
    s.fmu.exitInitializationMode()
    assert s.step(0.0, H) == OK  # the proper sequence still works
    s.fmu.terminate()
    assert status_of(s.fmu.doStep, H, H) == ERROR
    assert any("fmi2DoStep is not allowed in state terminated" in m for m in s.errors())
    s.fmu.reset()  # and fmi2Reset brings it back
    s.init()
    assert s.step(0.0, H) == OK
    s.free()


def test_a_wrong_guid_fails_instantiation_with_a_message():
    md, unzip = unpacked(fmu_path("two_link"))
    seen = []
    from support.fmu import _callbacks, _LOGS
    _LOGS["wrong_guid"] = seen
    s = FMU2Slave(guid="{not-this-fmu}", unzipDirectory=unzip, modelIdentifier="two_link",
                  instanceName="wrong_guid")
    with pytest.raises(Exception, match="nstantiate"):
        s.instantiate(callbacks=_callbacks())
    assert any("GUID {not-this-fmu} is not this FMU's" in m for _, _, m in seen), seen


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


# CI counts; benchmarks/fmu/fmu_stress.py sets the full ones through these variables
CYCLES = int(os.environ.get("FLEXBEAM_STRESS_CYCLES", 300))
SCRIPT_RUNS = int(os.environ.get("FLEXBEAM_STRESS_SCRIPTS", 4))
POOL_RUNS = int(os.environ.get("FLEXBEAM_STRESS_POOLS", 2))


@pytest.mark.skipif(not HAS_MALLINFO2, reason="needs glibc >= 2.33")
def test_instantiate_free_cycles_and_unfreed_states_leak_nothing():
    """Full cycles through FMPy (which also unloads the library each time), freed with
    three FMU states still held: fmi2FreeInstance frees them."""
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

    for _ in range(max(100, CYCLES)):  # warm-up: caches, allocator pools
        cycle()
    gc.collect()
    before, objects, rss = heap_in_use() / 2**20, len(gc.get_objects()), _rss_mb()
    for _ in range(CYCLES):
        cycle()
    gc.collect()
    growth, left = heap_in_use() / 2**20 - before, len(gc.get_objects()) - objects
    print(f"STRESS cycles={CYCLES} malloc_growth_mb={growth:.4f} rss_growth_mb={_rss_mb() - rss:.3f}")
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
HEAP_CORRUPTION = ("corrupted", "double free", "free(): invalid", "malloc(): ", "Aborted")


def exit_failures(script, fmu, calls, runs, cwd):
    """Non-zero exits or heap messages over ``runs`` processes of ``script``."""
    env = {"PATH": os.environ["PATH"], "HOME": os.environ.get("HOME", "/tmp"),
           "XDG_CACHE_HOME": str(CHILD_CACHE), "OPENBLAS_NUM_THREADS": "1"}
    bad = []
    for _ in range(runs):
        r = subprocess.run([PY, str(script), str(fmu), str(calls)], cwd=cwd, env=env,
                           capture_output=True, text=True, timeout=600)
        if r.returncode != 0 or any(s in r.stderr for s in HEAP_CORRUPTION):
            bad.append((r.returncode, r.stderr[-800:]))
    return bad


def test_scripts_of_many_runs_and_spawned_pools_exit_cleanly(tmp_path):
    (tmp_path / "runs.py").write_text(EXIT_SCRIPT)
    (tmp_path / "pool.py").write_text(POOL_SCRIPT)
    fmu = fmu_path("two_link")
    scripts = exit_failures(tmp_path / "runs.py", fmu, 15, SCRIPT_RUNS, tmp_path)
    pools = exit_failures(tmp_path / "pool.py", fmu, 10, POOL_RUNS, tmp_path)
    print(f"STRESS scripts={SCRIPT_RUNS}x15 script_failures={len(scripts)} "
          f"pools={POOL_RUNS}x2x10 pool_failures={len(pools)}")
    assert scripts == [] and pools == []


# -- a first run from the compiled cache the FMU carries ---------------------------------------
FIRST_RUN = textwrap.dedent("""
    import json, sys, time
    import fmpy
    t = time.perf_counter()
    r = fmpy.simulate_fmu(sys.argv[1], stop_time=0.01)
    print(json.dumps({"seconds": time.perf_counter() - t, "final": float(r["joint1.angle"][-1])}))
""")


def test_a_first_run_on_an_empty_cache_starts_from_the_fmus_compiled_cache(tmp_path):
    """The FMU carries the numba cache of its build; with an empty user cache, a first
    run on this machine (same CPU) compiles nothing: the cache files after it are the
    shipped ones, byte for byte."""
    import zipfile
    fmu = fmu_path("two_link")
    with zipfile.ZipFile(fmu) as z, z.open("resources/flexbeam_numba_cache.zip") as f:
        with zipfile.ZipFile(io.BytesIO(f.read())) as inner:
            seed = {n: inner.read(n) for n in inner.namelist()}
    assert any(n.endswith(".nbc") for n in seed) and any(n.endswith(".nbi") for n in seed)
    (tmp_path / "first.py").write_text(FIRST_RUN)
    env = {"PATH": os.environ["PATH"], "HOME": os.environ.get("HOME", "/tmp"),
           "XDG_CACHE_HOME": str(tmp_path / "empty-cache"), "OPENBLAS_NUM_THREADS": "1"}
    r = subprocess.run([PY, str(tmp_path / "first.py"), str(fmu)], cwd=tmp_path, env=env,
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    print(f"first run on an empty cache: {json.loads(r.stdout.splitlines()[-1])['seconds']:.2f} s")
    (copy,) = (tmp_path / "empty-cache" / "flexbeam").glob("model-*")
    after = {}
    for path in (copy / "model").rglob("__pycache__/*"):
        if path.suffix in (".nbi", ".nbc"):
            folder = path.parent.parent.relative_to(copy / "model").as_posix()
            after[path.name if folder == "." else f"{folder}/{path.name}"] = path.read_bytes()
    assert after == {n: b for n, b in seed.items() if n.endswith((".nbi", ".nbc"))}
