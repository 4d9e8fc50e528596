"""The FMU of a scene (build_fmu.py, fmu_src/flexbeam_slave.py): its description,
its results against a direct `model` simulation, parameters, instances, reset,
memory, and running where the project is not importable."""
import gc
import json
import os
import shutil
import subprocess
import sys
import textwrap
import zipfile
from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmpy.validation import validate_fmu

import model
from model.scene.parameters import model_parameters
from support.fmu import (CHILD_CACHE, OK, ROOT, SCENES, Slave, fmu_path, output_names, pd_controller_path,
                          run_loop, slave_module)
from flexbeam_tools.blas_threads import SINGLE_THREAD

SCENE_NAMES = ["two_link", "two_link_torque", "cantilever", "four_bar", "spin_up"]
PY = sys.executable


def direct(scene, overrides=None):
    m = model.assemble(model.load_scene(SCENES / f"{scene}.toml", overrides=overrides or {}))
    return m, model.Simulation(m)


# -- description --------------------------------------------------------------------
@pytest.mark.parametrize("scene", SCENE_NAMES)
def test_validate_fmu_reports_nothing(scene):
    assert validate_fmu(str(fmu_path(scene))) == []


def test_pd_controller_fmu_validates():
    assert validate_fmu(str(pd_controller_path())) == []


def test_validation_would_catch_pythonfmus_missing_initial_unknowns(tmp_path):
    """The check above can fail: the same FMU with pythonfmu's ModelStructure (no
    InitialUnknowns) is reported."""
    src = fmu_path("two_link")
    bad = tmp_path / "two_link.fmu"
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(bad, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == "modelDescription.xml":
                text = data.decode()
                a, b = text.index("<InitialUnknowns>"), text.index("</InitialUnknowns>")
                data = (text[:a] + text[b + len("</InitialUnknowns>"):]).encode()
            zout.writestr(item, data)
    problems = validate_fmu(str(bad))
    assert problems and any("InitialUnknowns" in str(p) for p in problems)


@pytest.mark.parametrize("scene", SCENE_NAMES)
def test_variables_are_the_model_names_with_units_and_descriptions(scene):
    md = fmpy.read_model_description(str(fmu_path(scene)))
    m, sim = direct(scene)
    by_causality = lambda c: [v for v in md.modelVariables if v.causality == c]
    assert md.modelName == md.coSimulation.modelIdentifier == m.scene.name
    assert [v.name for v in by_causality("output")] == sim.output_names
    assert [v.name for v in by_causality("input")] == m.input_names
    params = model_parameters(m)
    assert [v.name for v in by_causality("parameter")] == [p.name for p in params]
    units = {q.name: q.unit for q in list(sim.quantities) + list(m.input_quantities)}
    units.update({p.name: p.unit for p in params})
    for v in md.modelVariables:
        assert v.description, v.name
        if v.causality == "local":  # Model Exchange's states (tests/test_model_exchange.py)
            continue
        if v.type == "Real":  # dimensionless Reals (unit "" in the model) have no unit
            assert (v.unit or "") == units[v.name], v.name
            assert v.unit or v.causality == "parameter", v.name
    for v, p in zip(by_causality("parameter"), params):
        assert v.type == p.type and v.variability == "fixed", v.name
        start = {"Real": float, "Integer": int, "String": str}[p.type](v.start)
        assert start == p.value, v.name  # exact: Real starts are written with 17 digits
    for v in by_causality("output") + by_causality("input"):
        assert v.variability == "continuous"
    ex = m.scene.experiment
    assert (md.defaultExperiment.startTime, md.defaultExperiment.stopTime,
            md.defaultExperiment.stepSize) == (str(ex.start_time), str(ex.stop_time), str(ex.step)) \
        or (float(md.defaultExperiment.startTime), float(md.defaultExperiment.stopTime),
            float(md.defaultExperiment.stepSize)) == (ex.start_time, ex.stop_time, ex.step)
    assert md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate


def test_build_cli_defaults_and_bad_scene(tmp_path):
    out = tmp_path / "c.fmu"
    r = subprocess.run([PY, "build_fmu.py", "scenes/cantilever.toml", "-o", str(out)], cwd=ROOT,
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert fmpy.read_model_description(str(out)).modelName == "cantilever"
    bad = tmp_path / "bad.toml"
    bad.write_text((SCENES / "two_link.toml").read_text().replace("EI = 1.0e3", "EI = -5", 1))
    r = subprocess.run([PY, "build_fmu.py", str(bad), "-o", str(tmp_path / "bad.fmu")], cwd=ROOT,
                       capture_output=True, text=True)
    assert r.returncode == 1 and "beam1.EI must be > 0" in r.stderr
    assert not (tmp_path / "bad.fmu").exists()


def test_fmu_carries_scene_model_and_slave():
    with zipfile.ZipFile(fmu_path("two_link")) as z:
        names = set(z.namelist())
    assert {"resources/flexbeam_scene.toml", "resources/flexbeam_slave.py",
            "resources/flexbeam_fmu/slave.py", "resources/flexbeam_fmu/loader.py",
            "resources/flexbeam_runtime.cfg", "resources/model/__init__.py",
            "resources/model/run/integrators/rk4.py", "binaries/linux64/two_link.so",
            "binaries/win64/two_link.dll"} <= names
    assert not [n for n in names if "__pycache__" in n or n.endswith(".pyc")]
    assert not [n for n in names if n.endswith((".nbi", ".nbc"))]
    # compiled code only as the build's numba cache (one file), for a new user cache
    assert "resources/flexbeam_numba_cache.zip" in names


# -- results ------------------------------------------------------------------------
def test_simulate_fmu_reproduces_direct_simulation():
    path = fmu_path("two_link")
    res = fmpy.simulate_fmu(str(path), output_interval=1e-3)  # default experiment: 0..2 s
    m, sim = direct("two_link")
    names = sim.output_names
    fmu = np.column_stack([res[n] for n in names])
    # 1. bit-identical to a direct Simulation stepped to FMPy's communication points
    #    (t_k = k * 1e-3): the FMU adds nothing and loses nothing.
    loop = [sim.outputs.copy()]
    for k in range(2000):
        sim.advance((k + 1) * 1e-3)
        loop.append(sim.outputs.copy())
    assert np.array_equal(res["time"], np.arange(2001) * 1e-3)
    assert np.array_equal(fmu, np.array(loop))
    # 2. model.simulate, the direct run of the same scene and settings, to 1e-12
    times, rows, _ = model.simulate(m, 2.0, interval=1e-3)
    assert np.array_equal(times, res["time"])
    err = np.abs(fmu - rows).max(axis=0)
    print("FMU vs model.simulate, max abs difference per output:",
          {n: float(f"{e:.2g}") for n, e in zip(names, err)})
    assert np.all(err <= 1e-12), dict(zip(names, err))


def test_input_torque_profile_drives_two_link_torque():
    path = fmu_path("two_link_torque")
    h, n = 1e-3, 1000
    t = np.arange(n + 1) * h
    torque = 20.0 * np.sin(2 * np.pi * t)
    signal = np.array(list(zip(t, torque)), dtype=[("time", float), ("joint1.torque", float)])
    res = fmpy.simulate_fmu(str(path), stop_time=1.0, output_interval=h, input=signal)
    free = fmpy.simulate_fmu(str(path), stop_time=1.0, output_interval=h)
    m, sim = direct("two_link_torque")
    # direct reference: the FMU holds each input over the step (zero-order hold); FMPy sets
    # the signal's value at the step start. Same arithmetic: identical to rounding of
    # FMPy's interpolation at the sample points (1e-12 on angles of order 1).
    angle = [sim.output("joint1.angle")]
    for k in range(n):
        sim.set_input("joint1.torque", torque[k])
        sim.advance((k + 1) * h)
        angle.append(sim.output("joint1.angle"))
    assert np.abs(res["joint1.angle"] - np.array(angle)).max() < 1e-12
    # physics: a positive (counter-clockwise) torque over the first half period turns
    # joint1 counter-clockwise relative to the free swing, and the torque did work
    k = int(0.25 / h)
    assert res["joint1.angle"][k] > free["joint1.angle"][k] + 0.05
    assert res["energy.input_work"][k] > 1.0 and np.all(free["energy.input_work"] == 0)


def test_start_values_change_the_physics():
    path = str(fmu_path("two_link"))
    kw = dict(stop_time=1.0, output_interval=1e-3)
    base = fmpy.simulate_fmu(path, **kw)
    stiff = fmpy.simulate_fmu(path, start_values={"beam1.EI": 1e4, "beam2.EI": 1e4}, **kw)
    heavy = fmpy.simulate_fmu(path, start_values={"gravity": 4 * 9.81}, **kw)
    # ten times the bending stiffness: much smaller flexural tip displacement (static
    # deflection scales like 1/EI; allow dynamics a factor 3 of slack)
    for b in ("beam1", "beam2"):
        d0 = np.abs(base[f"{b}.flex.displacement"]).max()
        d1 = np.abs(stiff[f"{b}.flex.displacement"]).max()
        assert d1 < d0 / 3, (b, d0, d1)

    # four times gravity: the pendulum swings twice as fast (time scales like 1/sqrt(g) for
    # the rigid motion): joint2 (released at 15 deg) first crosses zero about 2x earlier
    def first_crossing(res):
        a = res["joint2.angle"]
        return res["time"][np.argmax(a < 0)]
    t0, t1 = first_crossing(base), first_crossing(heavy)
    assert 0 < t1 and 0.4 < t1 / t0 < 0.6, (t0, t1)
    # and the same parameters in a direct simulation give the same result
    m, sim = direct("two_link", {"gravity": 4 * 9.81})
    _, rows, _ = model.simulate(m, 1.0, interval=1e-3)
    assert np.abs(heavy["joint2.angle"] - rows[:, sim.output_index["joint2.angle"]]).max() < 1e-10


def test_only_parameters_that_differ_from_their_defaults_are_applied():
    """spin_up gives mass_per_length: a master that writes every parameter's start value
    back and changes only the length must get a mass that scales with the length."""
    path = fmu_path("spin_up")
    s = Slave(path, "spin_all_params")
    md = s.md
    reals = {v.name: float(v.start) for v in md.modelVariables
             if v.causality == "parameter" and v.type == "Real"}
    ints = {v.name: int(v.start) for v in md.modelVariables
            if v.causality == "parameter" and v.type == "Integer"}
    strs = {v.name: v.start for v in md.modelVariables
            if v.causality == "parameter" and v.type == "String"}
    reals["beam1.length"] = 20.0
    reals["joint1.rate"] = 0.5  # the hub turns from the start: the beam starts turning with it
    s.init(reals=reals, integers=ints, strings=strs)
    names = ["energy.kinetic", "beam1.tip.x", "beam1.tip.y"]
    rows = run_loop(s, names, 1e-3, 20, inputs=lambda t: {"joint1.rate": 0.5})
    s.free()
    m, sim = direct("spin_up", {"beam1.length": 20.0})
    assert m.scene.beams["beam1"].mass == pytest.approx(24.0)  # 1.2 kg/m * 20 m
    sim.reset(inputs=[0.0, 0.5, 0.0])
    ref = [[sim.output(n) for n in names]]
    for k in range(20):
        sim.set_input("joint1.rate", 0.5)
        sim.advance((k + 1) * 1e-3)
        ref.append([sim.output(n) for n in names])
    assert np.array_equal(rows, np.array(ref))
    assert rows[-1, 0] > 0


@pytest.mark.parametrize("steps", [[0.5], [0.0137] * 7 + [1e-5, 0.3, 2.5e-4, 3.1e-4]])
def test_a_step_of_any_length(steps):
    s = Slave(fmu_path("two_link"), "steps")
    s.init()
    m, sim = direct("two_link")
    names = output_names(s.md)
    t = 0.0
    for h in steps:
        assert s.step(t, h) == OK
        t += h
        sim.advance(t)
        assert np.array_equal(s.get(names), sim.outputs), h
    s.free()


# -- instances ----------------------------------------------------------------------
def test_instances_in_one_process_are_independent():
    a = Slave(fmu_path("two_link"), "ind_a")
    b = Slave(fmu_path("two_link"), "ind_b")
    c = Slave(fmu_path("two_link_torque"), "ind_c")
    a.init()
    b.init(reals={"gravity": 3.0})
    c.init()
    names = ["joint1.angle", "joint2.angle", "energy.total"]
    rows = {x: [] for x in "abc"}
    for k in range(300):  # interleaved stepping
        c.set({"joint1.torque": 5.0})
        for key, s in zip("abc", (a, b, c)):
            assert s.step(k * 1e-3, 1e-3) == OK
            rows[key].append(s.get(names))
    for s in (a, b, c):
        s.free()

    def alone(scene, overrides, torque=None):
        m, sim = direct(scene, overrides)
        out = []
        for k in range(300):
            if torque is not None:
                sim.set_input("joint1.torque", torque)
            sim.advance(k * 1e-3 + 1e-3)  # the master's t + h
            out.append([sim.output(n) for n in names])
        return np.array(out)
    assert np.array_equal(np.array(rows["a"]), alone("two_link", {}))
    assert np.array_equal(np.array(rows["b"]), alone("two_link", {"gravity": 3.0}))
    assert np.array_equal(np.array(rows["c"]), alone("two_link_torque", {}, torque=5.0))
    assert not np.array_equal(rows["a"], rows["b"])


def test_reset_returns_to_the_start():
    s = Slave(fmu_path("two_link"), "reset")
    names = output_names(s.md)
    s.init(reals={"gravity": 5.0})
    first = run_loop(s, names, 1e-3, 200)
    s.fmu.reset()
    s.fmu.setupExperiment(startTime=0.0)
    s.fmu.enterInitializationMode()  # values can be read from here on (FMI 2.0, 4.2.4)
    assert s.fmu.getReal([s.vr["gravity"]]) == [9.81]  # parameters back to their defaults
    s.set(reals={"gravity": 5.0})
    s.fmu.exitInitializationMode()
    again = run_loop(s, names, 1e-3, 200)
    assert np.array_equal(first, again)
    s.fmu.reset()
    s.init()
    default = run_loop(s, names, 1e-3, 200)
    s.free()
    m, sim = direct("two_link")
    assert np.array_equal(default[0], sim.outputs) and not np.array_equal(default, first)


def _rss_mb():
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


def test_instantiate_terminate_free_200_times_leaks_nothing():
    path = fmu_path("two_link")

    def cycle(i):
        s = Slave(path, f"leak{i}", logging=False)
        s.init()
        assert s.step(0.0, 1e-3) == OK
        s.free()

    for i in range(20):  # warm-up: libraries, caches, allocator pools
        cycle(i)
    slave_class = slave_module().slave.Slave  # the FMU's slave (FMPy's interpreter)
    gc.collect()
    before, refs, path_len = _rss_mb(), sys.getrefcount(slave_class), len(sys.path)
    for i in range(200):
        cycle(i)
    gc.collect()
    growth = _rss_mb() - before
    print(f"RSS growth over 200 instantiate/init/step/terminate/free cycles: {growth:.2f} MB")
    # work counts: no slave object survives its instance; sys.path does not grow; the
    # class keeps its reference count
    assert [o for o in gc.get_objects()  # the sweeps' cached instance may live on
            if isinstance(o, slave_class) and o.instance_name.startswith("leak")] == []
    assert len(sys.path) == path_len
    assert sys.getrefcount(slave_class) == refs
    # an instance's model and simulation take ~0.3 MB, so 200 leaked instances are > 50 MB
    assert growth < 2, growth


# -- runs where the project is not importable -----------------------------------------
CHILD = textwrap.dedent("""
    import importlib.util, json, sys, time
    # the venv has the project installed in editable mode: remove that finder, so that
    # `model` can only come from the FMU
    sys.meta_path[:] = [f for f in sys.meta_path if "editable" not in repr(f).lower()]
    assert importlib.util.find_spec("model") is None, "the project is importable"
    import fmpy
    from fmpy.fmi2 import FMU2Slave
    path = sys.argv[1]
    md = fmpy.read_model_description(path)
    unzip = fmpy.extract(path)
    t = time.perf_counter()
    s = FMU2Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier="two_link",
                  instanceName="clean")
    s.instantiate(loggingOn=True)
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    s.doStep(0.0, 1e-3)
    first = time.perf_counter() - t
    vr = {v.name: v.valueReference for v in md.modelVariables}
    for k in range(1, 500):
        s.doStep(k * 1e-3, 1e-3)
    out = s.getReal([vr["joint1.angle"], vr["joint2.angle"], vr["energy.total"]])
    s.terminate()
    s.freeInstance()
    t = time.perf_counter()
    s2 = FMU2Slave(guid=md.guid, unzipDirectory=fmpy.extract(path), modelIdentifier="two_link",
                   instanceName="clean2")
    s2.instantiate()
    s2.setupExperiment(startTime=0.0)
    s2.enterInitializationMode()
    s2.exitInitializationMode()
    s2.doStep(0.0, 1e-3)
    second = time.perf_counter() - t
    s2.terminate()
    s2.freeInstance()
    model = [m for n, m in sys.modules.items() if n.startswith("flexbeam_model_") and "." not in n]
    print(json.dumps({"out": out, "model": model[0].__file__, "models": len(model),
                      "first_instance_s": first, "second_instance_s": second}))
""")


def _run_child(script, fmu, cwd, cache):
    env = {"PATH": os.environ.get("PATH", "/usr/bin:/bin"), "HOME": os.environ.get("HOME", "/tmp"),
           "XDG_CACHE_HOME": str(cache), **SINGLE_THREAD}
    r = subprocess.run([PY, str(script), str(fmu)], cwd=cwd, env=env, capture_output=True,
                       text=True, timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    return json.loads(r.stdout.strip().splitlines()[-1])


def test_fmu_runs_where_the_project_is_not_importable(tmp_path):
    """A clean environment (no PYTHONPATH, cwd elsewhere, project not importable) with a
    cache folder fresh for the session: the first process compiles the kernels cold
    (~25-60 s on 2 cores; unless test_fmu_native ran first), a second process with the
    same cache compiles nothing."""
    work = tmp_path / "elsewhere"
    work.mkdir()
    fmu = work / "two_link.fmu"
    shutil.copy(fmu_path("two_link"), fmu)
    script = work / "child.py"
    script.write_text(CHILD)
    cache = CHILD_CACHE  # fresh for this test session

    cold = _run_child(script, fmu, work, cache)
    copies = list((cache / "flexbeam").glob("model-*"))
    assert len(copies) == 1 and Path(cold["model"]).is_relative_to(copies[0])
    assert cold["models"] == 1
    compiled = {p: p.stat().st_mtime_ns for p in copies[0].rglob("*.nb[ic]")}
    assert compiled  # the numba cache went next to the cached copy
    warm = _run_child(script, fmu, work, cache)
    assert {p: p.stat().st_mtime_ns for p in copies[0].rglob("*.nb[ic]")} == compiled
    print(f"instantiation to first step: cold {cold['first_instance_s']:.1f} s, "
          f"second instance in the cold process {cold['second_instance_s']:.3f} s, "
          f"warm process {warm['first_instance_s']:.2f} s")

    m, sim = direct("two_link")
    for k in range(500):
        sim.advance((k + 1) * 1e-3)
    expected = [sim.output("joint1.angle"), sim.output("joint2.angle"), sim.output("energy.total")]
    # same sources, same compiled code: identical (1e-12 only guards against a different
    # CPU feature set picked by a cold compile)
    assert np.allclose(cold["out"], expected, rtol=0, atol=1e-12)
    assert warm["out"] == cold["out"]


CACHE_RACE = textwrap.dedent("""
    import sys
    from pathlib import Path
    sys.path.insert(0, sys.argv[1])
    import loader
    print(loader.cached_model_dir(Path(sys.argv[2])))
""")


def test_model_cache_copy_is_atomic_under_concurrent_processes(tmp_path):
    import importlib.util
    spec = importlib.util.spec_from_file_location("flexbeam_loader_src",
                                                  ROOT / "fmu_src" / "flexbeam_fmu" / "loader.py")
    loader = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(loader)
    script = tmp_path / "race.py"
    script.write_text(CACHE_RACE)
    env = dict(os.environ, XDG_CACHE_HOME=str(tmp_path / "cache"))
    procs = [subprocess.Popen([PY, str(script), str(ROOT / "fmu_src" / "flexbeam_fmu"),
                               str(ROOT / "model")],
                              env=env, stdout=subprocess.PIPE, text=True) for _ in range(4)]
    outs = [p.communicate(timeout=300)[0].strip() for p in procs]
    assert all(p.returncode == 0 for p in procs)
    assert len(set(outs)) == 1
    final = Path(outs[0])
    assert final.name == f"model-{loader.source_digest(ROOT / 'model')}"
    assert sorted(p.name for p in final.parent.iterdir()) == [final.name]  # no temp leftovers
    for src in (ROOT / "model").rglob("*.py"):
        copy = final / "model" / src.relative_to(ROOT / "model")
        assert copy.read_bytes() == src.read_bytes()
        assert copy.stat().st_mtime == loader.FIXED_MTIME  # numba keys on mtime: the same everywhere
