"""What an adversarial round sends the FMU, beyond wrong calls (test_fmu_runtime.py) and
random call sequences (test_fmu_fuzz.py): very long names on the paths that refuse an
instantiation early (also under AddressSanitizer), first instantiations racing in threads,
Ctrl-C in a long step (FMI 2.0 and 3.0), read-only folders, stale handles whose address
malloc gave to a new instance, a libcosim execution alive at interpreter exit, an
interpreter that never answers (also behind a wrapper script), a recorded interpreter that
is gone, the master's tolerance, start times no step could move on from, resource folders
that are files or missing, instance names that are not UTF-8, a logger that calls the
instance back, and the memory and per-call cost of many FMU states."""
import ctypes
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
from support.fmu import (ERROR, OK, ROOT, SCENES, Slave, clean_env, compile_native, fmu_path,
                         run_loop, status_of, unpacked)
from support.stress import at_counts

pytestmark = pytest.mark.slow  # the quick subset, -m "not slow", leaves it to CI

PY = sys.executable
HAVE_GCC = shutil.which("gcc") is not None


def _unpack(tmp_path, scene="two_link"):
    folder = tmp_path / scene
    with zipfile.ZipFile(fmu_path(scene)) as z:
        z.extractall(folder)
    return folder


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
                       env=clean_env(), capture_output=True, text=True, timeout=600)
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


@at_counts("race")
def test_first_instantiations_in_threads_of_fresh_processes_all_succeed(tmp_path, counts):
    """Each process instantiates the FMU for the first time in 4 threads at once (the
    import of the slave and model packages happens once, under a lock): every thread
    steps, and all give the same output."""
    script = tmp_path / "race.py"
    script.write_text(RACE)
    fmu = fmu_path("two_link")
    outcomes = []
    for _ in range(counts["race"]):
        r = subprocess.run([PY, str(script), str(fmu), "4"], env=clean_env(), cwd=tmp_path,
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
    from fmpy.fmi2 import FMU2Slave
    from fmpy.fmi3 import FMU3Slave
    path, version = sys.argv[1], int(sys.argv[2])
    md = read_model_description(path)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    s = (FMU2Slave if version == 2 else FMU3Slave)(
        guid=md.guid, unzipDirectory=extract(path),
        modelIdentifier=md.coSimulation.modelIdentifier, instanceName="long")
    s.instantiate(loggingOn=True)  # FMPy prints the FMU's messages: a failure shows them
    if version == 2:
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        get, get_state, set_state = s.getReal, s.getFMUstate, s.setFMUstate
    else:
        s.enterInitializationMode(startTime=0.0)
        get, get_state, set_state = s.getFloat64, s.getFMUState, s.setFMUState
    s.exitInitializationMode()
    s.doStep(0.0, 1e-3)
    before = get([vr["beam2.tip.x"], vr["energy.total"]])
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
    after = get([vr["beam2.tip.x"], vr["energy.total"]])
    state = get_state()
    s.doStep(1e-3, 1e-3)
    going_on = get([vr["beam2.tip.x"]])
    set_state(state)
    print(json.dumps({"raised": raised, "waited": waited, "before": before, "after": after,
                      "going_on": going_on}))
""")


@pytest.mark.parametrize("version", [2, 3])
def test_ctrl_c_in_a_long_step_stops_it_within_a_chunk_and_undoes_it(tmp_path, version):
    """The interrupt reaches the script (KeyboardInterrupt, after the step's error; in FMI
    3.0 too: before, the time the step reports was asked of Python, which took the
    interrupt), within well under a second of computing; the step is undone (outputs as
    before it, time where it was: the next step from t = 1 ms is accepted) and a state
    saved after it is the state before it."""
    script = tmp_path / "interrupt.py"
    script.write_text(INTERRUPT)
    r = subprocess.run([PY, str(script), str(fmu_path("two_link", version)), str(version)],
                       env=clean_env(), cwd=tmp_path, capture_output=True, text=True,
                       timeout=600)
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
    env = clean_env(XDG_CACHE_HOME=str(_unwritable(tmp_path, "cache")))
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
                       env=clean_env(FLEXBEAM_NO_CACHE="1"), cwd=ROOT, capture_output=True,
                       text=True, timeout=300)
    assert r.stdout.split() == ["False", "NullCache"], r.stderr[-2000:]



def _archive(folder, package=ROOT / "model"):
    """``folder``/flexbeam_model.zip of the package's sources, as build_fmu packs them."""
    folder.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(folder / "flexbeam_model.zip", "w", zipfile.ZIP_DEFLATED) as z:
        for path in package.rglob("*.py"):
            z.write(path, path.relative_to(package).as_posix())
    return folder / "flexbeam_model.zip"


def test_with_no_writable_cache_the_archive_is_unpacked_in_the_fmus_folder(tmp_path, monkeypatch):
    """An FMU's model package is one archive: with neither cache writable it is unpacked
    beside itself (the folder the master unpacked the FMU to) and imported from there
    uncached; where that cannot be written either, an ImportError says what to fix."""
    loader = _loader()
    monkeypatch.setattr(loader, "cache_root", lambda: _unwritable(tmp_path, "cache"))
    monkeypatch.setattr(loader, "private_root", lambda: _unwritable(tmp_path, "tmp"))
    monkeypatch.delenv("FLEXBEAM_NO_CACHE", raising=False)
    archive = _archive(tmp_path / "resources")
    assert loader.model_sources(archive.parent) == archive
    folder, note = loader.model_folder(archive, "0" * 64, None)
    assert folder == archive.parent / "model" and "compiled afresh" in note
    assert {p.relative_to(folder) for p in folder.rglob("*.py")} == \
        {p.relative_to(ROOT / "model") for p in (ROOT / "model").rglob("*.py")}
    assert os.environ.pop("FLEXBEAM_NO_CACHE") == "1"
    blocked = _archive(tmp_path / "blocked")
    (blocked.parent / "model").write_text("")  # a file where the package would go
    with pytest.raises(ImportError, match="no folder to unpack the model package.*Fix: make"):
        loader.model_folder(blocked, "0" * 64, None)


@pytest.mark.parametrize("damage", ["intact", "not an archive", "truncated"])
def test_a_seed_the_loader_cannot_read_only_means_compiling(tmp_path, damage):
    """The compiled cache an FMU carries (a tar in one LZMA stream) that this Python cannot
    read: the copy of the package is made, with no cache file in it, rather than
    refusing the instance (an intact one: its files in the package's __pycache__)."""
    loader = _loader()
    seed = tmp_path / loader.SEED
    data = build_fmu.seed_archive({"physics/kernels.evaluate-1.py311.nbi": os.urandom(50_000),
                                   "physics/kernels.evaluate-1.py311.1.nbc": os.urandom(50_000)})
    seed.write_bytes(data if damage == "intact" else b"garbage" if damage == "not an archive"
                     else data[:200] + bytes(len(data) - 400) + data[-200:])
    archive = _archive(tmp_path / "resources")
    final = loader.cached_model_dir(archive, "1" * 64, seed, tmp_path / "cache")
    assert (final / "model" / "__init__.py").is_file()
    cached = sorted(p.name for p in final.rglob("*.nb[ic]"))
    assert cached == ([] if damage != "intact" else
                      ["kernels.evaluate-1.py311.1.nbc", "kernels.evaluate-1.py311.nbi"])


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
    r = subprocess.run([PY, str(script), str(fmu_path("two_link"))], env=clean_env(),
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


def _running(pid):
    """The process is there and not a zombie (this container's init may never reap)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False


def test_an_interpreter_query_that_times_out_ends_its_whole_process_group(harness, tmp_path):
    """A wrapper script whose child never answers: the child goes with the script (before,
    it held the host's stderr open, so that a `host | tee log` never returned, and it was
    left running: here the harness's run would wait for it for 120 s)."""
    pid_file = tmp_path / "child.pid"
    wrapper = tmp_path / "wrapper"
    wrapper.write_text(f"#!/bin/sh\nsleep 120 &\necho $! > {pid_file}\nwait\n")
    wrapper.chmod(0o755)
    r = _harness(harness, _unpack(tmp_path), {"PATH": "/usr/bin:/bin",
                                              "FLEXBEAM_PYTHON": str(wrapper),
                                              "FLEXBEAM_PYTHON_TIMEOUT": "2"}, timeout=60)
    assert r.returncode == 2 and "did not answer within 2 s (killed)" in r.stdout, r.stdout
    assert not _running(int(pid_file.read_text()))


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
    r = _harness(harness, unzip, clean_env(PATH=f"{os.path.dirname(PY)}:/usr/bin:/bin"))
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
    r = subprocess.run([PY, str(script), str(fmu_path("two_link"))], env=clean_env(),
                       cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert "raised" in r.stdout, r.stdout + r.stderr[-2000:]
    message = [line for line in r.stdout.splitlines() if "numba" in line]
    assert message and "numba is missing" in message[0] and "pip install" in message[0], r.stdout
    assert "Traceback" not in r.stdout


# -- 11: the master's tolerance ---------------------------------------------------------------
def test_the_setup_tolerance_sets_the_adaptive_methods_rtol(client, fmu):
    """fmi2SetupExperiment's tolerance (fmi3EnterInitializationMode's) is solver.rtol for
    dopri5 (solver.atol in the scene's ratio to it), as the same run of the model with
    those settings; a fixed-step method says it does not apply."""
    names = ["beam2.tip.x", "beam2.tip.y"]
    s = client(fmu("two_link"), "tolerance").init(strings={"solver.method": "dopri5"},
                                                   tolerance=1e-3)
    assert s.get(["solver.rtol", "solver.atol"]).tolist() == [1e-3, 1e-3 * (1e-9 / 1e-6)]
    rows = run_loop(s, names, 1e-3, 200)
    s.free()
    m = model.assemble(model.load_scene(SCENES / "two_link.toml", overrides={
        "solver.method": "dopri5", "solver.rtol": 1e-3, "solver.atol": 1e-6}))
    sim = model.Simulation(m)
    for k in range(200):
        sim.advance((k + 1) * 1e-3)
    assert np.array_equal(rows[-1], [sim.output(n) for n in names])
    fixed = client(fmu("two_link"), "tolerance_fixed").init(tolerance=1e-3)
    assert any("does not apply to solver.method = 'rk4'" in m for _, _, m in fixed.messages)
    fixed.free()


# -- 12: start times ----------------------------------------------------------------------------
BAD_STARTS = [float("nan"), float("inf"), -float("inf"), 1e300, -1e300, 2e9]
START_BOUND = "give a finite start time within +-1e9 s"


def test_start_times_past_a_billion_seconds_are_refused_with_the_bound(client, fmu):
    """fmi2SetupExperiment and fmi3EnterInitializationMode refuse them (before: accepted,
    and from 1e15 s on no step of 1 ms could move the time), saying what is accepted; the
    instance stays instantiated, takes either bound itself and steps from there."""
    s = client(fmu("two_link"), "start")
    for t in BAD_STARTS:
        assert status_of(s.enter_initialization, t) == ERROR, t
        assert START_BOUND in s.errors()[-1], s.errors()
    for bound in (1e9, -1e9):
        s.init(start_time=bound)
        assert s.step(bound, 1e-3) == OK
        s.fmu.reset()
    s.free()


# -- 13: messages of instantiation and of the logger ---------------------------------------------
def _instantiate3(name, resources, seen):
    """fmi3InstantiateCoSimulation through FMPy's library handle, with a logger that keeps
    the raw messages: (library, instance handle or None, logger)."""
    from fmpy.fmi3 import FMU3Slave, fmi3IntermediateUpdateCallback, fmi3LogMessageCallback
    md, folder = unpacked(fmu_path("two_link", 3))
    f = FMU3Slave(guid=md.guid, unzipDirectory=folder, modelIdentifier="two_link",
                  instanceName="probe")
    logger = fmi3LogMessageCallback(lambda env, status, category, message: seen.append(message))
    c = f.fmi3InstantiateCoSimulation(name, md.guid.encode(), str(resources).encode(), False,
                                      True, False, False, None, 0, None, logger,
                                      fmi3IntermediateUpdateCallback())
    return f, c, logger


def test_a_resource_folder_that_is_a_file_or_missing_says_so():
    """Before: "names no slave.package", whatever was wrong with the folder."""
    _, folder = unpacked(fmu_path("two_link", 3))
    for resources, text in ((f"{folder}/resources/flexbeam_runtime.cfg",
                             "is a file, not the resources folder of the unpacked FMU"),
                            (f"{folder}/no_such_folder", "does not exist: give the resources "
                                                         "folder of the unpacked FMU"),
                            (folder, "is not the resources folder of a flexbeam FMU")):
        seen = []
        f, c, _ = _instantiate3(b"uri", resources, seen)
        assert not c, resources
        assert any(text in m.decode() for m in seen), (resources, seen)
        f.freeLibrary()


def test_an_instance_name_that_is_not_utf8_gets_a_readable_label():
    """Taken, each byte that is not UTF-8 written \\xNN in every message (before: the
    instantiation failed with a UnicodeDecodeError)."""
    from fmpy.fmi3 import fmi3Boolean, fmi3Float64
    seen = []
    f, c, logger = _instantiate3(b"bad \xff\xfe name",
                                 f"{unpacked(fmu_path('two_link', 3))[1]}/resources", seen)
    assert c, seen
    out = [fmi3Boolean(), fmi3Boolean(), fmi3Boolean(), fmi3Float64()]
    assert f.dll.fmi3DoStep(c, fmi3Float64(0.0), fmi3Float64(1e-3), fmi3Boolean(True),
                            *[ctypes.byref(o) for o in out]) == ERROR
    f.dll.fmi3EnterInitializationMode(c, fmi3Boolean(False), fmi3Float64(0.0),
                                      fmi3Float64(float("nan")), fmi3Boolean(False),
                                      fmi3Float64(0.0))
    texts = [m.decode("utf-8") for m in seen]  # strict: every message is UTF-8
    assert texts[-2] == ("two_link 'bad \\xff\\xfe name': fmi3DoStep is not allowed in state "
                         "instantiated (only in: stepMode)"), texts
    assert texts[-1].startswith("two_link 'bad \\xff\\xfe name': fmi3EnterInitializationMode: "
                                "start time nan s refused"), texts
    f.dll.fmi3FreeInstance(c)
    f.freeLibrary()


def test_a_logger_that_calls_the_instance_back_gets_every_message_once():
    """The logger reads an Integer parameter (a call into the slave, which drains the
    slave's messages) while the messages of a failed initialization are delivered: each
    arrives once, with its text (before: "(no text)" for the ones taken by the call
    back), and the messages after it still name the outer call."""
    from fmpy.fmi3 import (FMU3Slave, fmi3Boolean, fmi3Float64, fmi3Int32,
                           fmi3IntermediateUpdateCallback, fmi3LogMessageCallback,
                           fmi3ValueReference)
    md, folder = unpacked(fmu_path("two_link", 3))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    f = FMU3Slave(guid=md.guid, unzipDirectory=folder, modelIdentifier="two_link",
                  instanceName="reentrant")
    seen, answers, handle = [], [], []

    def log(env, status, category, message):
        seen.append(message.decode("utf-8"))
        if len(seen) == 1:  # inside the first message: call the instance back
            refs, values = (fmi3ValueReference * 1)(vr["beam1.elements"]), (fmi3Int32 * 1)()
            answers.append((f.dll.fmi3GetInt32(handle[0], refs, 1, values, 1), values[0]))

    logger = fmi3LogMessageCallback(log)
    handle.append(f.fmi3InstantiateCoSimulation(b"reentrant", md.guid.encode(),
                                                f"{folder}/resources".encode(), False, True,
                                                False, False, None, 0, None, logger,
                                                fmi3IntermediateUpdateCallback()))
    c = handle[0]
    seen.clear()
    # a tolerance that does not apply to rk4 (a note) and an invalid EI (an error)
    f.dll.fmi3EnterInitializationMode(c, fmi3Boolean(True), fmi3Float64(1e-3),
                                      fmi3Float64(0.0), fmi3Boolean(False), fmi3Float64(0.0))
    refs, values = (fmi3ValueReference * 1)(vr["beam1.EI"]), (fmi3Float64 * 1)(-5.0)
    f.dll.fmi3SetFloat64(c, refs, 1, values, 1)
    assert f.dll.fmi3ExitInitializationMode(c) == ERROR
    start = {v.name: v.start for v in md.modelVariables}["beam1.elements"]
    assert answers == [(OK, int(start))]
    assert not any("(no text)" in m or "not text" in m for m in seen), seen
    assert sum("does not apply to solver.method = 'rk4'" in m for m in seen) == 1, seen
    assert sum("fmi3ExitInitializationMode: invalid parameters" in m for m in seen) == 1, seen
    f.dll.fmi3FreeInstance(c)
    f.freeLibrary()


# -- 14: the memory and per-call cost of handles -------------------------------------------------
HANDLE_COST = textwrap.dedent("""
    import ctypes, json, sys, time
    sys.path[:0] = sys.argv[1:3]
    from fmpy.fmi2 import fmi2Real, fmi2ValueReference
    from support.fmu import Slave, heap_in_use
    path, n_states, n_live, n_cycles = sys.argv[3], *map(int, sys.argv[4:7])
    s = Slave(path, "cost", logging=False).init()
    s.step(0.0, 1e-3)
    f, c = s.fmu, s.fmu.component
    def save_and_free(n):
        for _ in range(n):
            state = ctypes.c_void_p()
            f.fmi2GetFMUstate(c, ctypes.byref(state))
            f.fmi2FreeFMUstate(c, ctypes.byref(state))
    save_and_free(2000)  # warm-up: allocator pools, caches
    before = heap_in_use()
    save_and_free(n_states)
    per_state = (heap_in_use() - before) / n_states
    refs, out = (fmi2ValueReference * 1)(0), (fmi2Real * 1)()
    def call_cost():  # seconds per fmi2GetReal, the least of 7 runs of 2000
        best = 1e9
        for _ in range(7):
            t = time.perf_counter()
            for _ in range(2000):
                f.fmi2GetReal(c, refs, 1, out)
            best = min(best, (time.perf_counter() - t) / 2000)
        return best
    alone = call_cost()
    live = [ctypes.c_void_p() for _ in range(n_live)]
    for state in live:
        f.fmi2GetFMUstate(c, ctypes.byref(state))
    crowded = call_cost()
    for state in live:
        f.fmi2FreeFMUstate(c, ctypes.byref(state))
    location = f"file://{f.unzipDirectory}/resources".encode()
    def cycles(n):
        for _ in range(n):
            f.fmi2FreeInstance(f.fmi2Instantiate(b"cycle", 1, f.guid.encode(), location,
                                                 ctypes.byref(f.callbacks), 0, 0))
    cycles(n_cycles // 3)  # warm-up: Python's own caches settle over ~1000 cycles
    before = heap_in_use()
    cycles(n_cycles)
    per_cycle = (heap_in_use() - before) / max(n_cycles, 1)
    print(json.dumps({"per_state": per_state, "alone": alone, "crowded": crowded,
                      "per_cycle": per_cycle}))
""")
@at_counts("states", "live", "handle_cycles")
def test_handles_cost_no_memory_once_freed_and_no_time_per_live_one(tmp_path, counts):
    """From a fresh process: FMU states saved and freed keep no memory (before: 32 bytes
    each), nor do instance cycles (before: ~40 bytes each, measured after 1000), and a call
    costs the same with thousands of states live (before: a walk of every live handle, 270
    times the cost with 10 000 live). Wall times only as the ratio of two measurements of
    the same call in one process."""
    script = tmp_path / "cost.py"
    script.write_text(HANDLE_COST)
    states, live, cycles = counts["states"], counts["live"], counts["handle_cycles"]
    r = subprocess.run([PY, str(script), str(ROOT), str(ROOT / "tests"),
                        str(fmu_path("two_link")), str(states), str(live), str(cycles)], env=clean_env(), cwd=tmp_path,
                       capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr[-3000:]
    import json
    out = json.loads(r.stdout.strip().splitlines()[-1])
    print(f"STRESS states={states} bytes_per_state={out['per_state']:.3f} "
          f"live={live} call_us={out['alone'] * 1e6:.2f} "
          f"call_us_crowded={out['crowded'] * 1e6:.2f} cycles={cycles} "
          f"bytes_per_cycle={out['per_cycle']:.1f}")
    assert out["per_state"] < 1.0, out
    assert out["crowded"] < 2.0 * out["alone"], out
    assert out["per_cycle"] < 4.0, out
