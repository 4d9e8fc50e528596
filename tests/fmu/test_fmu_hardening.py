"""What an adversarial round sends the FMU, beyond wrong calls (test_fmu_runtime.py): very
long names on the paths that refuse an instantiation early (also under AddressSanitizer),
first instantiations racing in threads, Ctrl-C in a long step, read-only folders, stale
handles whose address malloc gave to a new instance, a libcosim execution alive at
interpreter exit, an interpreter that never answers, a recorded interpreter that is gone,
and the master's tolerance."""
import os
import shutil
import subprocess
import sys
import textwrap
import zipfile

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

import build_fmu
import model
from support.fmu import (CHILD_CACHE, OK, ROOT, SCENES, Slave, compile_native, fmu_path, run_loop,
                         unpacked)

PY = sys.executable
HAVE_GCC = shutil.which("gcc") is not None


def _unpack(tmp_path, scene="two_link"):
    folder = tmp_path / scene
    with zipfile.ZipFile(fmu_path(scene)) as z:
        z.extractall(folder)
    return folder


def _clean_env(**extra):
    """The environment of a child that runs FMUs without this checkout's variables."""
    env = {"PATH": os.environ["PATH"], "HOME": os.environ.get("HOME", "/tmp"),
           "XDG_CACHE_HOME": str(CHILD_CACHE), "OPENBLAS_NUM_THREADS": "1"}
    env.update(extra)
    return env


# -- 1: long names on the early refusals ---------------------------------------------------------
@pytest.fixture(scope="module")
def refusals(tmp_path_factory):
    """(the early_refusals program, an unpacked two_link FMU, its GUID)."""
    if not HAVE_GCC:
        pytest.skip("needs gcc")
    d = tmp_path_factory.mktemp("refusals")
    md, _ = unpacked(fmu_path("two_link"))
    return compile_native(d, "early_refusals"), _unpack(d), md.guid


def _cases(stdout):
    return {line.split()[1]: line.split()[2:] for line in stdout.splitlines()
            if line.startswith("case ")}


@pytest.mark.skipif(not HAVE_GCC, reason="needs gcc")
def test_a_50000_character_name_on_every_early_refusal_is_refused_with_a_bounded_message(
        refusals):
    exe, unzip, guid = refusals
    r = subprocess.run([str(exe), str(unzip), "two_link", guid, "50000", "0"],
                       env={"PATH": "/usr/bin:/bin", "FLEXBEAM_PYTHON": "/nonexistent/python3"},
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
    cases = _cases(r.stdout)
    assert set(cases) == {"wrong_guid", "wrong_type", "not_a_file_uri", "no_python"}
    for null, longest in cases.values():
        assert null == "1" and 0 < int(longest) < 10_000  # the name is cut in messages
    # and a successful instantiation under that name: its messages are bounded too
    r = subprocess.run([str(exe), str(unzip), "two_link", guid, "50000", "1"],
                       env=_clean_env(), capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr[-2000:]
    assert 0 < int(_cases(r.stdout)["refused_call"][1]) < 10_000


def _asan_runtime(tmp_path):
    """The runtime built with -fsanitize=address, or None if this gcc cannot."""
    target = tmp_path / "runtime_asan.so"
    problem = build_fmu.compile_runtime(target, ["-fsanitize=address", "-fno-omit-frame-pointer",
                                                 "-g", "-O1"])
    return None if problem else target


@pytest.mark.skipif(not HAVE_GCC, reason="needs gcc")
def test_the_early_refusals_are_clean_under_address_sanitizer(refusals, tmp_path):
    exe, unzip, guid = refusals
    asan = _asan_runtime(tmp_path)
    probe = tmp_path / "probe"
    built = subprocess.run(["gcc", "-fsanitize=address", "-o", str(probe), "-x", "c", "-",
                            "-ldl"], input="int main(void){return 0;}", text=True,
                           capture_output=True)
    if asan is None or built.returncode != 0:
        pytest.skip("this gcc has no AddressSanitizer runtime")
    copy = tmp_path / "fmu"
    shutil.copytree(unzip, copy)
    shutil.copy(asan, copy / "binaries" / "linux64" / "two_link.so")
    harness = compile_native(tmp_path, "early_refusals", "-fsanitize=address", "-g")
    for length in (9000, 30000, 50000):
        r = subprocess.run([str(harness), str(copy), "two_link", guid, str(length), "0"],
                           env={"PATH": "/usr/bin:/bin", "FLEXBEAM_PYTHON": "/nonexistent/py",
                                "ASAN_OPTIONS": "detect_leaks=0:abort_on_error=0"},
                           capture_output=True, text=True, timeout=120)
        assert "AddressSanitizer" not in r.stderr, r.stderr[-4000:]
        assert r.returncode == 0, r.stdout + r.stderr[-2000:]


# -- 2: first instantiations racing in threads ---------------------------------------------------
RACE = textwrap.dedent("""
    import sys, threading
    import numpy as np
    from fmpy import read_model_description, extract
    from fmpy.fmi2 import FMU2Slave
    path, n = sys.argv[1], int(sys.argv[2])
    md = read_model_description(path)
    folder = extract(path)
    barrier = threading.Barrier(n)
    results = {}
    def run(k):
        try:
            s = FMU2Slave(guid=md.guid, unzipDirectory=folder,
                          modelIdentifier=md.coSimulation.modelIdentifier, instanceName=f"i{k}")
            barrier.wait()
            s.instantiate()
            s.setupExperiment(startTime=0.0)
            s.enterInitializationMode()
            s.exitInitializationMode()
            for j in range(20):
                s.doStep(j * 1e-3, 1e-3)
            results[k] = s.getReal([0])[0]
            s.terminate()
            s.freeInstance()
        except BaseException as exc:
            results[k] = repr(exc)
    threads = [threading.Thread(target=run, args=(k,)) for k in range(n)]
    for t in threads: t.start()
    for t in threads: t.join()
    print(sorted(set(map(str, results.values()))))
""")


def test_first_instantiations_in_threads_of_fresh_processes_all_succeed(tmp_path):
    """Each process instantiates the FMU for the first time in 4 threads at once (the
    import of the slave and model packages happens once, under a lock): every thread
    steps, and all give the same output."""
    script = tmp_path / "race.py"
    script.write_text(RACE)
    fmu = fmu_path("two_link")
    outcomes = []
    for _ in range(int(os.environ.get("FLEXBEAM_STRESS_RACE", 6))):
        r = subprocess.run([PY, str(script), str(fmu), "4"], env=_clean_env(), cwd=tmp_path,
                           capture_output=True, text=True, timeout=600)
        assert r.returncode == 0, r.stderr[-3000:]
        outcomes.append(r.stdout.strip().splitlines()[-1])
    values = {o for o in outcomes}
    assert len(values) == 1 and "Error" not in outcomes[0] and "'" in outcomes[0], outcomes


# -- 3: Ctrl-C in a long step --------------------------------------------------------------------
INTERRUPT = textwrap.dedent("""
    import os, signal, sys, threading, time, json
    # Ctrl-C raises KeyboardInterrupt, as in a terminal: a process started in the
    # background (nohup, `&` without job control) inherits SIGINT ignored
    signal.signal(signal.SIGINT, signal.default_int_handler)
    from fmpy import read_model_description, extract
    from fmpy.fmi1 import FMICallException
    from fmpy.fmi2 import FMU2Slave
    path = sys.argv[1]
    md = read_model_description(path)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    s = FMU2Slave(guid=md.guid, unzipDirectory=extract(path),
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName="long")
    s.instantiate(loggingOn=True)  # FMPy prints the FMU's messages: a failure shows them
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    s.doStep(0.0, 1e-3)
    before = s.getReal([vr["beam2.tip.x"], vr["energy.total"]])
    threading.Timer(0.5, lambda: os.kill(os.getpid(), signal.SIGINT)).start()
    start = time.monotonic()
    raised = []
    try:
        s.doStep(1e-3, 200.0)  # 800 000 RK4 steps: a minute of computing
        raised.append("none")
    except BaseException as exc:
        raised.append(type(exc).__name__)
    try:
        time.sleep(0.2)  # an interrupt still pending would arrive here
    except BaseException as exc:
        raised.append(type(exc).__name__)
    waited = time.monotonic() - start
    after = s.getReal([vr["beam2.tip.x"], vr["energy.total"]])
    state = s.getFMUstate()
    s.doStep(1e-3, 1e-3)
    going_on = s.getReal([vr["beam2.tip.x"]])
    s.setFMUstate(state)
    print(json.dumps({"raised": raised, "waited": waited, "before": before, "after": after,
                      "time_after": s.getRealStatus(2) if False else None,
                      "going_on": going_on}))
""")


def test_ctrl_c_in_a_long_step_stops_it_within_a_chunk_and_undoes_it(tmp_path):
    """The interrupt reaches the script (KeyboardInterrupt, after the step's fmi2Error),
    within well under a second of computing; the step is undone (outputs as before it,
    time where it was: the next step from t = 1 ms is accepted) and a state saved after
    it is the state before it."""
    script = tmp_path / "interrupt.py"
    script.write_text(INTERRUPT)
    r = subprocess.run([PY, str(script), str(fmu_path("two_link"))], env=_clean_env(),
                       cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    import json
    out = json.loads(r.stdout.strip().splitlines()[-1])
    assert "KeyboardInterrupt" in out["raised"], out
    assert out["waited"] < 5.0, out  # a chunk is ~0.05 s of work; the whole step ~60 s
    assert out["after"] == out["before"]
    reference = Slave(fmu_path("two_link"), "interrupt_ref").init()
    names = ["beam2.tip.x"]
    rows = run_loop(reference, names, 1e-3, 2)
    reference.free()
    assert out["going_on"] == [rows[-1][0]]  # it steps on from t = 1 ms as if untouched


# -- 4: read-only FMU folder and cache ----------------------------------------------------------
READ_ONLY = textwrap.dedent("""
    import sys
    from fmpy import read_model_description
    from fmpy.fmi2 import FMU2Slave
    folder = sys.argv[1]
    md = read_model_description(folder + "/modelDescription.xml")
    s = FMU2Slave(guid=md.guid, unzipDirectory=folder,
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName="ro")
    s.instantiate(loggingOn=True)  # FMPy's own logger prints the messages
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    for k in range(10):
        s.doStep(k * 1e-3, 1e-3)
    print("final", s.getReal([0])[0])
""")


def _unwritable(tmp_path, name):
    """A folder path no one can create, root included: below a regular file."""
    blocker = tmp_path / f"{name}-is-a-file"
    blocker.write_text("")
    return blocker / name


def test_an_unwritable_cache_falls_back_to_the_private_one_and_says_so_once(tmp_path):
    """A user cache that cannot be written: the kernels are cached in the private
    temporary folder, seeded from the FMU; the run works, one message says so, and no
    compiled kernel is cached in the (read-only) FMU folder."""
    unzip = _unpack(tmp_path)
    for path in unzip.rglob("*"):
        path.chmod(0o555 if path.is_dir() else 0o444)
    env = _clean_env(XDG_CACHE_HOME=str(_unwritable(tmp_path, "cache")))
    script = tmp_path / "ro.py"
    script.write_text(READ_ONLY)
    r = subprocess.run([PY, str(script), str(unzip)], env=env, capture_output=True, text=True,
                       timeout=900)
    assert r.returncode == 0, r.stderr[-3000:]
    assert "final" in r.stdout
    notes = [line for line in r.stdout.splitlines() + r.stderr.splitlines()
             if "compiled kernels" in line]
    assert len(notes) == 1, r.stdout + r.stderr
    assert "cached in" in notes[0] and "cannot be written" in notes[0]
    assert not [p for p in unzip.rglob("*") if p.suffix in (".nbi", ".nbc")]


def _loader():
    import importlib.util
    spec = importlib.util.spec_from_file_location("flexbeam_loader_test",
                                                  ROOT / "fmu_src" / "flexbeam_fmu" / "loader.py")
    loader = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(loader)
    return loader


def test_with_no_writable_folder_the_kernels_compile_without_caching(tmp_path, monkeypatch):
    """Neither the user cache nor a private folder: the model package is imported from
    the resources with numba's caching off (FLEXBEAM_NO_CACHE, which model.physics.compiled
    reads), and the note says what to fix."""
    loader = _loader()
    monkeypatch.setattr(loader, "cache_root", lambda: _unwritable(tmp_path, "cache"))
    monkeypatch.setattr(loader, "private_root", lambda: _unwritable(tmp_path, "tmp"))
    monkeypatch.delenv("FLEXBEAM_NO_CACHE", raising=False)
    package = ROOT / "model"
    folder, note = loader.model_folder(package, loader.source_digest(package), None)
    assert folder == package
    assert "compiled afresh" in note and "Fix: make" in note
    assert os.environ.pop("FLEXBEAM_NO_CACHE") == "1"
    r = subprocess.run([PY, "-c", "import model.physics.kernels as k, model.physics.compiled as c; "
                        "print(c.CACHE, type(k.evaluate._cache).__name__)"],
                       env=_clean_env(FLEXBEAM_NO_CACHE="1"), cwd=ROOT, capture_output=True,
                       text=True, timeout=300)
    assert r.stdout.split() == ["False", "NullCache"], r.stderr[-2000:]


# -- 5: stale handles ------------------------------------------------------------------------
def test_a_freed_instance_handle_stays_refused_whatever_is_allocated_after_it(capfd):
    first = Slave(fmu_path("two_link"), "stale").init()
    stale = first.fmu.component
    first.fmu.fmi2FreeInstance(stale)
    live = [Slave(fmu_path("two_link"), f"after_{k}").init() for k in range(8)]
    assert stale not in [s.fmu.component for s in live]  # never given out again
    with pytest.raises(FMICallException):
        live[0].fmu.fmi2DoStep(stale, 0.0, 1e-3, 1)
    first.fmu.fmi2FreeInstance(stale)  # a second free: refused, nothing freed
    assert "not a live instance" in capfd.readouterr().err
    for s in live:
        assert s.step(0.0, 1e-3) == OK
        s.free()


# -- 6: libcosim alive at interpreter exit ---------------------------------------------------
LIBCOSIM_EXIT = textwrap.dedent("""
    import sys
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    log_output_level(CosimLogLevel.WARNING)
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimSlave import CosimLocalSlave
    ex = CosimExecution.from_step_size(1_000_000)
    ex.add_local_slave(CosimLocalSlave(fmu_path=sys.argv[1], instance_name="plant"))
    assert ex.simulate_until(10_000_000)
    print("simulated")
    # the execution is still alive when the interpreter exits
""")


def test_a_libcosim_execution_alive_at_exit_ends_quietly(tmp_path):
    pytest.importorskip("libcosimpy")
    script = tmp_path / "exit.py"
    script.write_text(LIBCOSIM_EXIT)
    r = subprocess.run([PY, str(script), str(fmu_path("two_link"))], env=_clean_env(),
                       cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0 and "simulated" in r.stdout, r.stderr[-3000:]
    assert "fatal" not in (r.stdout + r.stderr).lower(), r.stdout + r.stderr


# -- 8, 9: the interpreter of a native host -------------------------------------------------
@pytest.fixture(scope="module")
def harness(tmp_path_factory):
    if not HAVE_GCC:
        pytest.skip("needs gcc")
    return compile_native(tmp_path_factory.mktemp("harness"), "fmu_harness", "-DQUICK_EXIT")


def _harness(exe, unzip, env, timeout=600):
    md, _ = unpacked(fmu_path("two_link"))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    return subprocess.run([str(exe), str(unzip), "two_link", md.guid, "10", "0.001",
                           str(vr["joint1.angle"])], env=env, capture_output=True, text=True,
                          timeout=timeout)


def test_an_interpreter_that_never_answers_is_killed_and_reported(harness, tmp_path):
    hang = tmp_path / "hangs"
    hang.write_text("#!/bin/sh\nexec sleep 1000\n")
    hang.chmod(0o755)
    r = _harness(harness, _unpack(tmp_path), {"PATH": "/usr/bin:/bin", "FLEXBEAM_PYTHON": str(hang),
                                              "FLEXBEAM_PYTHON_TIMEOUT": "2"}, timeout=60)
    assert r.returncode == 2, r.stdout
    assert "did not answer within 2 s (killed)" in r.stdout, r.stdout


def test_a_gone_recorded_interpreter_falls_back_to_a_python_on_path(harness, tmp_path):
    unzip = _unpack(tmp_path)
    cfg = unzip / "resources" / "flexbeam_runtime.cfg"
    lines = [("python.library=/gone/libpython3.11.so.1.0" if line.startswith("python.library=")
              else line) for line in cfg.read_text().splitlines()]
    cfg.write_text("\n".join(lines) + "\n")
    # a PATH whose python3 lacks the packages: the message names them and the pip line
    bare = subprocess.run(["/usr/bin/python3", "-c", "import numba"], capture_output=True) \
        if os.path.exists("/usr/bin/python3") else None
    if bare is not None and bare.returncode != 0:
        r = _harness(harness, unzip, {"PATH": "/usr/bin:/bin"})
        assert r.returncode == 2, r.stdout
        assert "is gone" in r.stdout and "pip install" in r.stdout, r.stdout
    # this interpreter's folder first on PATH: found, and it runs
    r = _harness(harness, unzip, _clean_env(PATH=f"{os.path.dirname(PY)}:/usr/bin:/bin"))
    assert r.returncode == 0, r.stdout + r.stderr[-2000:]
    assert "value" in r.stdout


NO_NUMBA = textwrap.dedent("""
    import sys
    sys.modules["numba"] = None  # a Python without numba (an import of it fails)
    from fmpy import simulate_fmu
    logs = []
    try:
        simulate_fmu(sys.argv[1], stop_time=0.01,
                     logger=lambda env, name, status, category, message:
                         logs.append(message.decode()))
    except Exception as exc:
        print("raised", type(exc).__name__)
    print("\\n".join(logs))
""")


def test_a_python_without_numba_gets_one_message_with_the_fix(tmp_path):
    script = tmp_path / "no_numba.py"
    script.write_text(NO_NUMBA)
    r = subprocess.run([PY, str(script), str(fmu_path("two_link"))], env=_clean_env(),
                       cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert "raised" in r.stdout, r.stdout + r.stderr[-2000:]
    message = [line for line in r.stdout.splitlines() if "numba" in line]
    assert message and "numba is missing" in message[0] and "pip install" in message[0], r.stdout
    assert "Traceback" not in r.stdout


# -- 11: the master's tolerance ---------------------------------------------------------------
def test_the_setup_tolerance_sets_the_adaptive_methods_rtol():
    """fmi2SetupExperiment(tolerance) is solver.rtol for dopri5 (solver.atol in the scene's
    ratio to it), as the same run of the model with those settings; a fixed-step method
    says it does not apply."""
    names = ["beam2.tip.x", "beam2.tip.y"]
    s = Slave(fmu_path("two_link"), "tolerance")
    s.fmu.setupExperiment(tolerance=1e-3, startTime=0.0)
    s.fmu.enterInitializationMode()
    s.set(strings={"solver.method": "dopri5"})
    s.fmu.exitInitializationMode()
    assert s.get(["solver.rtol", "solver.atol"]).tolist() == [1e-3, 1e-3 * (1e-9 / 1e-6)]
    rows = run_loop(s, names, 1e-3, 200)
    s.free()
    m = model.assemble(model.load_scene(SCENES / "two_link.toml", overrides={
        "solver.method": "dopri5", "solver.rtol": 1e-3, "solver.atol": 1e-6}))
    sim = model.Simulation(m)
    for k in range(200):
        sim.advance((k + 1) * 1e-3)
    assert np.array_equal(rows[-1], [sim.output(n) for n in names])
    fixed = Slave(fmu_path("two_link"), "tolerance_fixed")
    fixed.fmu.setupExperiment(tolerance=1e-3, startTime=0.0)
    fixed.fmu.enterInitializationMode()
    fixed.fmu.exitInitializationMode()
    assert any("does not apply to solver.method = 'rk4'" in m for _, _, m in fixed.messages)
    fixed.free()
