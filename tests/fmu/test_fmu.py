"""The FMU of a scene (build_fmu.py, fmu_src/flexbeam_slave.py): its description (the
FMI 3.0 one: the FMI 2.0 one's variables in an FMI 3.0 model description), its package,
its results in both FMI versions against a direct `model` simulation, parameters,
instances, reset, memory, and running where the project is not importable.

The 2.0 and 3.0 FMUs run one slave (fmu_src/flexbeam_fmu/slave.py) through two sets of C
functions over the same buffers."""
import ctypes
import gc
import io
import json
import math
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
from fmpy.fmi3 import fmi3DependencyKind, fmi3ValueReference
from fmpy.validation import validate_fmu

import build_fmu
import model
from model.scene.parameters import model_parameters
from support.fmu import (ERROR, EVERY_FEATURE, OK, ROOT, SCENES, Slave, Slave3, assert_goes_on,
                          fmu_path, output_names, pd_controller_path, run_loop, slave_module,
                          status_of)
from flexbeam_tools.blas_threads import SINGLE_THREAD

SCENE_NAMES = ["two_link", "two_link_torque", "cantilever", "four_bar", "spin_up"]
#: the scenes both FMI versions are run in (every kind of part, with inputs and without)
BOTH_VERSIONS = ["two_link", "two_link_torque", "single_link", "two_link_payload", "four_bar"]
PY = sys.executable
H = 1e-3
FMI3_TYPES = {"Float64": "Real", "Int32": "Integer", "String": "String"}


def direct(scene, overrides=None):
    m = model.assemble(model.load_scene(SCENES / f"{scene}.toml", overrides=overrides or {}))
    return m, model.Simulation(m)


# -- description --------------------------------------------------------------------
@pytest.mark.parametrize("scene", SCENE_NAMES)
@pytest.mark.slow
def test_validate_fmu_reports_nothing(scene):
    assert validate_fmu(str(fmu_path(scene))) == []


def test_pd_controller_fmu_validates():
    assert validate_fmu(str(pd_controller_path())) == []


@pytest.mark.slow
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
@pytest.mark.slow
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


@pytest.mark.slow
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
            "resources/flexbeam_fmu/loader.py", "resources/flexbeam_python.zip",
            "resources/flexbeam_runtime.cfg", "resources/flexbeam_model.zip",
            "binaries/linux64/two_link.so", "binaries/win64/two_link.dll"} <= names
    assert not [n for n in names if "__pycache__" in n or n.endswith(".pyc")]
    assert not [n for n in names if n.endswith((".nbi", ".nbc"))]
    # the model package as one archive (a master unpacks the FMU at every run), whole
    assert not [n for n in names if n.startswith("resources/model/")]
    with zipfile.ZipFile(fmu_path("two_link")) as z, \
            zipfile.ZipFile(io.BytesIO(z.read("resources/flexbeam_model.zip"))) as archive:
        packed = set(archive.namelist())
    assert packed == {p.relative_to(ROOT / "model").as_posix()
                      for p in (ROOT / "model").rglob("*.py")}
    # the slave package and pythonfmu's as one archive too, whole; the files that run
    # before anything is imported (the bootstrap) beside it
    assert not [n for n in names if n.startswith("resources/pythonfmu/")]
    assert {n for n in names if n.startswith("resources/flexbeam_fmu/")} == \
        {"resources/flexbeam_fmu/loader.py", "resources/flexbeam_fmu/interpreter.py",
         "resources/flexbeam_fmu/requirements.py"}
    with zipfile.ZipFile(fmu_path("two_link")) as z, \
            zipfile.ZipFile(io.BytesIO(z.read("resources/flexbeam_python.zip"))) as archive:
        packed = set(archive.namelist())
    assert {n for n in packed if n.startswith("flexbeam_fmu/")} == \
        {f"flexbeam_fmu/{p.name}" for p in (ROOT / "fmu_src" / "flexbeam_fmu").glob("*.py")}
    assert "pythonfmu/fmi2slave.py" in packed
    assert all(n.startswith(("flexbeam_fmu/", "pythonfmu/")) for n in packed)
    # compiled code only as the build's numba cache (one file), for a new user cache
    assert "resources/flexbeam_numba_cache.tar.xz" in names
    # what a master that unpacks the FMU at every run writes: few files (each costs
    # fmpy.extract and shutil.rmtree 0.15 ms)
    assert len(names) == 14


PYTHONFMU_BINARY = textwrap.dedent("""
    import importlib.util, sys, zipfile
    from pathlib import Path
    import fmpy
    src, out = sys.argv[1:3]
    binary = (Path(importlib.util.find_spec("pythonfmu").origin).parent /
              "resources/binaries/linux64/libpythonfmu-export.so").read_bytes()
    with zipfile.ZipFile(src) as a, zipfile.ZipFile(out, "w") as b:
        for item in a.infolist():
            b.writestr(item, binary if item.filename == "binaries/linux64/two_link.so"
                       else a.read(item))
    r = fmpy.simulate_fmu(out, stop_time=0.01, start_values={"beam1.EI": 1.2e3})
    print(float(r["beam2.tip.x"][-1]), sys.modules["pythonfmu"].__file__)
""")


@pytest.mark.slow
def test_pythonfmus_binary_runs_the_fmu_with_pythonfmu_from_its_archive(tmp_path):
    """pythonfmu's binary (win64's, and linux64's in a build without a C compiler) runs the
    FMU: the entry script puts resources/flexbeam_python.zip on the path, and pythonfmu
    comes from there (this Python has its own pythonfmu too), with the project's
    runtime's result."""
    (tmp_path / "run.py").write_text(PYTHONFMU_BINARY)
    r = subprocess.run([PY, str(tmp_path / "run.py"), str(fmu_path("two_link")),
                        str(tmp_path / "pythonfmu_binary.fmu")], cwd=tmp_path,
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    tip, origin = r.stdout.split()[-2:]
    assert origin.endswith("resources/flexbeam_python.zip/pythonfmu/__init__.py")
    ours = fmpy.simulate_fmu(str(fmu_path("two_link")), stop_time=0.01,
                             start_values={"beam1.EI": 1.2e3})
    assert float(tip) == float(ours["beam2.tip.x"][-1])


# -- the FMI 3.0 FMU: its description and package ----------------------------------------
def typed_start(v):
    """A variable's start value as a number or string (FMPy keeps the XML's text)."""
    if v.start is None:
        return None
    kind = FMI3_TYPES.get(v.type, v.type)
    return float(v.start) if kind == "Real" else int(v.start) if kind == "Integer" \
        else str(v.start)


@pytest.mark.parametrize("scene", BOTH_VERSIONS)
@pytest.mark.slow
def test_the_fmi3_model_description_has_the_variables_of_the_fmi2_one(scene):
    md2 = fmpy.read_model_description(str(fmu_path(scene)))
    md3 = fmpy.read_model_description(str(fmu_path(scene, 3)))
    assert md3.fmiVersion == "3.0" and md3.guid.startswith("{")
    assert validate_fmu(str(fmu_path(scene, 3))) == []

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


def test_the_fmi3_variable_dependencies_are_those_of_the_model_structure():
    s = Slave3(fmu_path("two_link_torque", 3), "dependencies")
    md, f, c = s.md, s.fmu, s.fmu.component
    n = ctypes.c_size_t()
    checked = 0
    for unknown in md.outputs + md.derivatives:
        # FMPy 0.3's getNumberOfVariableDependencies passes the type c_size_t, not an
        # instance: these are the plain calls
        vr = unknown.variable.valueReference
        f.fmi3GetNumberOfVariableDependencies(c, vr, ctypes.byref(n))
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
    assert status_of(f.fmi3GetNumberOfVariableDependencies, c, gravity, ctypes.byref(n)) == ERROR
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


def test_the_fmi3_package_holds_the_runtime_and_the_fmi2_fmus_resources():
    identifier = "two_link"
    with zipfile.ZipFile(fmu_path("two_link")) as z2, zipfile.ZipFile(fmu_path("two_link", 3)) as z3:
        names2, names3 = set(z2.namelist()), set(z3.namelist())
        pythonfmu = {"resources/flexbeam_slave.py", "resources/slavemodule.txt"}
        resources2 = {n for n in names2 if n.startswith("resources/")} - pythonfmu
        assert {n for n in names3 if n.startswith("resources/")} == resources2
        assert {n for n in names3 if n.startswith("binaries/")} == \
            {f"binaries/x86_64-linux/{identifier}.so"}
        for name in resources2 - {"resources/flexbeam_numba_cache.tar.xz",
                                  "resources/flexbeam_python.zip"}:
            assert z3.read(name) == z2.read(name), name
        # the slave package alike, without pythonfmu's (FMI 3.0 has no pythonfmu binary)
        with zipfile.ZipFile(io.BytesIO(z2.read("resources/flexbeam_python.zip"))) as p2, \
                zipfile.ZipFile(io.BytesIO(z3.read("resources/flexbeam_python.zip"))) as p3:
            assert {n: p3.read(n) for n in p3.namelist()} == \
                {n: p2.read(n) for n in p2.namelist() if n.startswith("flexbeam_fmu/")}
        # the numba cache the build compiled, and the runtime (fmi2* and fmi3* in one)
        assert len(z3.read("resources/flexbeam_numba_cache.tar.xz")) > 100_000
        assert z3.read(f"binaries/x86_64-linux/{identifier}.so") == \
            z2.read(f"binaries/linux64/{identifier}.so")


@pytest.mark.slow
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


def sines(names):
    """Input signals: a sine of 1 (SI units) on each input, a period of 0.2 s, a phase per
    input; {name: value} at t."""
    return lambda t: {n: math.sin(2 * math.pi * t / 0.2 + k) for k, n in enumerate(names)}


def direct_rows(scene, h, n, inputs=None):
    """The outputs of a direct simulation on the grid t_k = k h, each input held over a
    step at its value at the step's start (zero-order hold, as the FMU does), from the
    inputs at t = 0 (a master sets them in initialization mode)."""
    m, sim = direct(scene)
    if inputs:
        sim.reset(inputs=[inputs(0.0)[name] for name in m.input_names])
    rows = [sim.outputs.copy()]
    for k in range(n):
        for name, value in (inputs(k * h) if inputs else {}).items():
            sim.set_input(name, value)
        sim.advance((k + 1) * h)
        rows.append(sim.outputs.copy())
    return np.array(rows)


@pytest.mark.parametrize("scene", BOTH_VERSIONS)
@pytest.mark.slow
def test_simulate_fmu_and_a_masters_own_loop_give_the_direct_simulations_results(
        scene, fmu, client):
    """FMPy's simulate_fmu and a master's own loop (the inputs set before every step,
    every output read after) against the direct simulation: identical up to the rounding
    of FMPy's interpolation of the input table at its sample points (1e-12)."""
    md = fmpy.read_model_description(str(fmu(scene)))
    names = output_names(md)
    inputs = [v.name for v in md.modelVariables if v.causality == "input"]
    signal = sines(inputs) if inputs else None
    expected = direct_rows(scene, H, 300, signal)
    moved = np.ptp(expected, axis=0) > 1e-6
    assert moved.any(), "the scene does not move: the comparison would show nothing"
    table = None if not inputs else np.array(
        [(t, *signal(t).values()) for t in np.arange(301) * H],
        dtype=[("time", float)] + [(n, float) for n in inputs])
    res = fmpy.simulate_fmu(str(fmu(scene)), stop_time=0.3, output_interval=H, input=table)
    assert res.dtype.names == ("time", *names) and len(res) == 301
    got = np.column_stack([res[n] for n in names])
    assert np.max(np.abs(got - expected)) <= 1e-12
    s = client(fmu(scene), f"loop_{scene}").init(reals=signal(0.0) if inputs else None)
    rows = run_loop(s, names, H, 100, signal)
    s.free()
    assert np.max(np.abs(rows - expected[:101])) <= 1e-12


def test_the_fmi3_do_step_reports_no_events_and_its_end_as_the_last_successful_time():
    s = Slave3(fmu_path("two_link", 3), "do_step").init()
    time_vr = s.vr["time"]
    for k in range(20):
        t = k * H
        status, event, terminate, early, last = s.step_result(t, (k + 1) * H - t)
        assert (status, event, terminate, early) == (OK, False, False, False)
        assert last == t + ((k + 1) * H - t)
        # the FMU's own time (the independent variable) is where the step ended
        assert s.fmu.getFloat64([time_vr]) == [last]
    assert s.step_result(20 * H, 0.0).status == OK  # a step of zero does nothing
    assert s.fmu.getFloat64([time_vr, s.vr["joint1.angle"], time_vr])[::2] == [20 * H] * 2
    s.free()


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


@pytest.mark.slow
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


@pytest.mark.slow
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
           "XDG_CACHE_HOME": str(cache), **SINGLE_THREAD, **EVERY_FEATURE}
    r = subprocess.run([PY, str(script), str(fmu)], cwd=cwd, env=env, capture_output=True,
                       text=True, timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    return json.loads(r.stdout.strip().splitlines()[-1])


@pytest.mark.slow
def test_fmu_runs_where_the_project_is_not_importable(tmp_path):
    """A clean environment (no PYTHONPATH, cwd elsewhere, project not importable) with a
    cache folder of its own (the session's, CHILD_CACHE, has writers in the other
    pytest-xdist worker): the first process copies the model package there and starts
    from the FMU's compiled kernels, a second process with the same cache compiles
    nothing."""
    work = tmp_path / "elsewhere"
    work.mkdir()
    fmu = work / "two_link.fmu"
    shutil.copy(fmu_path("two_link"), fmu)
    script = work / "child.py"
    script.write_text(CHILD)
    cache = tmp_path / "cache"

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


@pytest.mark.slow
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
