"""Part ``startup``: what a user waits for that is not a step, from a fresh copy
of the checkout with empty caches, in CPU seconds (user + sys of the processes, the
machine being shared):

- the first command-line run of two_link (``python -m model simulate scenes/two_link.toml
  --t-end 0.1``), and the first ``flexbeam-build`` of it;
- the first FMU instance to its first doStep (an empty kernel cache, seeded from the
  kernels the FMU carries);
- the fixed cost of one ``fmpy.simulate_fmu`` run (one 1 ms communication step, FMPy's
  defaults otherwise), without and with a start value (beam1.EI: the same value at every
  run, whose model a process assembles once, and a new one at every run, assembled
  anew), and where it goes (FMPy's calls one by one); beside it FMPy's floor, the same
  ``simulate_fmu`` of a native FMU that does no work (benchmarks/fmu/native/floor_fmu.c)
  with two_link's modelDescription.xml, and the FMU's files and bytes (the kernel
  seed's share of them, and of the unpacking);
- a sweep of 200 cases at equal accuracy: two_link over 0.2 s, both beams' EI over 100
  values in [5e2, 2e3] N m^2 (Exudyn's model takes one EI for both) x two settings of
  ours (OURS: verlet with 6 elements per beam at 1.25e-4 s, within its stability limit,
  and the implicit genalpha with 5 at 1 ms) and Exudyn's two implicit solvers
  (``benchmarks/studies/exudyn_two_link.py``, 4 elements, 1 ms steps). Each setting's
  beam2 tip error (max over the 0.2 s on the 1 ms grid) against a converged reference
  (32 elements, RK4 at half its stability limit) at five EI values: ours at least as
  accurate as Exudyn's at each. Ours runs twice (``flexbeam_tools.sweep.run_sweep``, 2
  workers): cases per CPU second of all its processes (the wall time depends on what
  else the machine runs) and whether any case compiled after the first on the machine,
  beside ``simulate_fmu`` per case in one process, a worker's start (imports, the
  kernels loaded) and Exudyn's pool of 2 worker processes on the same cases.

``--baseline REV`` also measures the first runs of git revision REV, interleaved.
"""
import io
import json
import os
import resource
import subprocess
import tarfile
from pathlib import Path

import _setup  # noqa: F401,I001  (the environment: before numpy loads BLAS)
import numpy as np  # noqa: E402
from _setup import PYTHON, ROOT
from perf_compile import FMU_PROBE

T_CASE, WORKERS = 0.2, 2
#: both beams' EI over the sweep: np.linspace(*EI_RANGE)
EI_RANGE = (5e2, 2e3, 100)
#: our two settings (solver.method, elements per beam, solver.dt), each at least as
#: accurate as Exudyn's (measured here: ACCURACY); Exudyn's: its solvers, its elements
OURS = (("verlet", 6, 1.25e-4), ("genalpha", 5, 1e-3))
EXUDYN_SOLVERS, EXUDYN_ELEMENTS = ("ga", "trap2"), 4
#: the EI values the tip errors are measured at
ACCURACY_EIS = (5e2, 8.75e2, 1.25e3, 1.625e3, 2e3)


def case_values(EI, method, elements, dt):
    """The start values of one case of ours."""
    return {"beam1.EI": EI, "beam2.EI": EI, "solver.method": method, "solver.dt": dt,
            "beam1.elements": elements, "beam2.elements": elements}


def children_cpu():
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def fresh_copy(rev, folder):
    """The sources of git revision ``rev`` (HEAD: this checkout's files as they are)
    in ``folder``, with no compiled cache."""
    folder.mkdir(parents=True)
    if rev == "HEAD":
        files = subprocess.run(["git", "ls-files", "-co", "--exclude-standard"], cwd=ROOT,
                               capture_output=True, text=True, check=True).stdout.split()
        for name in files:
            src = ROOT / name
            if src.is_file():
                (folder / name).parent.mkdir(parents=True, exist_ok=True)
                (folder / name).write_bytes(src.read_bytes())
    else:
        data = subprocess.run(["git", "archive", rev], cwd=ROOT, capture_output=True,
                              check=True).stdout
        tarfile.open(fileobj=io.BytesIO(data)).extractall(folder)
    return folder


def cpu_of(command, cwd, env):
    """CPU seconds (user + sys, the process and its children) of a command."""
    before = children_cpu()
    out = subprocess.run(command, cwd=cwd, env=env, capture_output=True, text=True)
    if out.returncode != 0:
        raise RuntimeError(f"{command} failed:\n{out.stderr[-2000:]}")
    return children_cpu() - before, out


def empty_caches(base, name):
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "XDG_CACHE_HOME")}
    env["XDG_CACHE_HOME"] = str(base / f"xdg_{name}")
    env["PYTHONPATH"] = ""
    return env


def first_runs(rev, base):
    """(CPU of the first CLI run, CPU of the first build, the FMU) of a fresh copy of rev."""
    copy = fresh_copy(rev, base / f"src_{rev.replace('/', '_')}")
    env = empty_caches(base, f"cli_{rev}")
    cli, _ = cpu_of([PYTHON, "-m", "model", "simulate", "scenes/two_link.toml", "--t-end",
                     "0.1", "--quiet"] if rev == "HEAD" else
                    [PYTHON, "-m", "model", "simulate", "scenes/two_link.toml", "--t-end",
                     "0.1"], copy, env)
    env = empty_caches(base, f"build_{rev}")
    fmu = base / f"two_link_{rev.replace('/', '_')}.fmu"
    build, _ = cpu_of([PYTHON, "build_fmu.py", "scenes/two_link.toml", "-o", str(fmu)], copy,
                      env)
    return cli, build, fmu


FIXED = r'''
import itertools, json, os, shutil, sys, tempfile, time, zipfile
import fmpy
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
fmu, floor, cases = sys.argv[1], sys.argv[2], json.loads(sys.argv[3])
fmpy.simulate_fmu(fmu, stop_time=1e-3, output_interval=1e-3)  # loads the kernels
fmpy.simulate_fmu(floor, stop_time=1e-3, output_interval=1e-3)
SV = {"beam1.EI": 1.2e3}
def best(run, n=15):
    times = []
    for _ in range(n):
        t = time.process_time()
        run()
        times.append(time.process_time() - t)
    return min(times)
md, folder = read_model_description(fmu), extract(fmu)
kept = FMU2Slave(guid=md.guid, unzipDirectory=folder, instanceName="kept",
                 modelIdentifier=md.coSimulation.modelIdentifier)
kept.instantiate()
def reused():
    fmpy.simulate_fmu(folder, stop_time=1e-3, output_interval=1e-3, start_values=SV,
                      model_description=md, fmu_instance=kept, terminate=False)
    kept.reset()
fresh = itertools.count(1)  # a new beam1.EI at every run: its model assembled anew
split = {}  # where one simulate_fmu's fixed cost goes, the calls it makes one by one
for _ in range(15):
    stamps = [time.process_time()]
    read_model_description(fmu); stamps.append(time.process_time())
    unzipped = extract(fmu); stamps.append(time.process_time())
    s = FMU2Slave(guid=md.guid, unzipDirectory=unzipped, instanceName="split",
                  modelIdentifier=md.coSimulation.modelIdentifier); stamps.append(time.process_time())
    s.instantiate(); stamps.append(time.process_time())
    s.setupExperiment(startTime=0.0); s.enterInitializationMode()
    s.setReal([v.valueReference for v in md.modelVariables if v.name == "beam1.EI"], [1.2e3])
    s.exitInitializationMode(); s.doStep(0.0, 1e-3); stamps.append(time.process_time())
    s.terminate(); s.freeInstance(); s.freeLibrary(); shutil.rmtree(unzipped)
    stamps.append(time.process_time())
    for name, a, b in zip(("read the XML", "unpack", "load the binary", "instantiate",
                           "initialize and one step", "free and remove"), stamps, stamps[1:]):
        split[name] = min(split.get(name, 1.0), b - a)
# the unpacking with and without the kernel seed (fmpy's extract, then the removal)
seed = next(n for n in zipfile.ZipFile(fmu).namelist() if "numba_cache" in n)
no_seed = os.path.join(tempfile.mkdtemp(), "no_seed.fmu")
with zipfile.ZipFile(fmu) as a, zipfile.ZipFile(no_seed, "w") as b:
    for item in a.infolist():
        if item.filename != seed:
            b.writestr(item, a.read(item))
unpack = lambda path: shutil.rmtree(extract(path))
with zipfile.ZipFile(fmu) as z:
    sizes = {i.filename: i.file_size for i in z.infolist()}
per_case = {}
for values in cases:
    run = lambda: fmpy.simulate_fmu(fmu, stop_time=0.2, output_interval=1e-3, start_values=values)
    run()
    per_case[values["solver.method"]] = best(run, 3)
print(json.dumps({"plain": best(lambda: fmpy.simulate_fmu(fmu, stop_time=1e-3,
                                                          output_interval=1e-3)),
                  "start_values": best(lambda: fmpy.simulate_fmu(
                      fmu, stop_time=1e-3, output_interval=1e-3, start_values=SV)),
                  "fresh_start_values": best(lambda: fmpy.simulate_fmu(
                      fmu, stop_time=1e-3, output_interval=1e-3,
                      start_values={"beam1.EI": 1.2e3 + next(fresh)})),
                  "floor": best(lambda: fmpy.simulate_fmu(floor, stop_time=1e-3,
                                                          output_interval=1e-3)),
                  "unpacked": best(lambda: fmpy.simulate_fmu(
                      folder, stop_time=1e-3, output_interval=1e-3, start_values=SV,
                      model_description=md)),
                  "reused": best(reused), "split": split,
                  "unpack": best(lambda: unpack(fmu)), "unpack_no_seed": best(lambda: unpack(no_seed)),
                  "files": len(sizes), "bytes": sum(sizes.values()), "seed_bytes": sizes[seed],
                  "case": per_case}))
'''

SWEEP = r'''
import json, sys, time
from flexbeam_tools.sweep import run_sweep
t = time.perf_counter()
r = run_sweep(sys.argv[1], cases=json.loads(sys.argv[2]), outputs=["beam2.tip.x", "beam2.tip.y"],
              t_end=%g, workers=%d, progress=False)
wall = time.perf_counter() - t
print(json.dumps({"wall": wall, "failed": r.info["failed"], "cases": r.info["cases"]}))
'''

#: a sweep worker alone: what every worker process of a sweep does before its cases (the
#: imports, the FMU unpacked and instantiated, a 1 ms case of each setting: their kernels
#: loaded from the cache), its CPU time printed; then the CPU of a 0.2 s case of each
#: setting on the worker's instance (the median of 10, EI across the sweep's range)
WORKER = r'''
import json, sys, time
import numpy as np
from flexbeam_tools.sweep.runner import cached_runner, make_settings
start = time.process_time()
runner = cached_runner(sys.argv[1])
settings = make_settings(runner.model_description, outputs=["beam2.tip.x"], t_end=1e-3)
cases = json.loads(sys.argv[2])
for k, values in enumerate(cases):
    assert runner.run_case(k, values, settings)["status"] == "ok"
started = time.process_time() - start
settings = make_settings(runner.model_description, outputs=["beam2.tip.x", "beam2.tip.y"],
                         t_end=%g)
per_case = {}
for values in cases:
    times = []
    for k, EI in enumerate(np.linspace(*json.loads(sys.argv[3]))[::11]):
        t = time.process_time()
        assert runner.run_case(k, {**values, "beam1.EI": EI, "beam2.EI": EI},
                               settings)["status"] == "ok"
        times.append(time.process_time() - t)
    per_case[values["solver.method"]] = float(np.median(times))
print(json.dumps({"start": started, "case": per_case}))
'''

EXUDYN = r'''
import json, sys, time
from concurrent.futures import ProcessPoolExecutor
sys.path.insert(0, sys.argv[1])
import numpy as np
import exudyn_two_link as ex

def case(args):
    import exudyn as exu
    EI, solver = args
    SC, mbs, tip, sensor, _ = ex.build(%d, EI=EI)
    s = ex.settings(int(round(%g / 1e-3)), solver, t_end=%g)
    if not exu.SolveDynamic(mbs, s, solverType=ex.solver_type(solver)):
        raise RuntimeError("Exudyn failed")
    return mbs.GetSensorStoredData(sensor)[-1, 1]

cases = [(EI, s) for EI in np.linspace(*json.loads(sys.argv[2])) for s in json.loads(sys.argv[3])]
t = time.perf_counter()
with ProcessPoolExecutor(%d) as pool:
    list(pool.map(case, cases))
print(json.dumps({"wall": time.perf_counter() - t, "cases": len(cases)}))
'''

#: each setting's beam2 tip error, max over the case on the 1 ms grid, against the
#: converged reference (32 elements, RK4 at half its stability limit), at ACCURACY_EIS:
#: ours through the FMU (simulate_fmu, the sweep's start values), Exudyn's as its sweep
ACCURACY = r'''
import json, sys
sys.path.insert(0, sys.argv[1])
import _setup  # noqa: F401
import fmpy
import numpy as np
import model
import exudyn as exu
import exudyn_two_link as ex
from _models import TIP, limit, load
fmu, T = sys.argv[2], float(sys.argv[3])
cases, solvers, exudyn_elements = (json.loads(a) for a in sys.argv[4:7])
def error(t, tip, ref_tip):
    return float(np.max(np.hypot(*(tip - ref_tip[np.rint(t / 1e-3).astype(int)]).T)))
out = {"ours": {}, "exudyn": {}}
for EI in json.loads(sys.argv[7]):
    m = load(32, **{"beam1.EI": EI, "beam2.EI": EI})
    t, y, sim = model.simulate(m, T, "rk4", 0.5 * limit(m), 1e-3)
    ref = y[:, [sim.output_index[n] for n in TIP]]
    for values in cases:
        r = fmpy.simulate_fmu(fmu, stop_time=T, output_interval=1e-3,
                              start_values={**values, "beam1.EI": EI, "beam2.EI": EI})
        out["ours"].setdefault(values["solver.method"], []).append(
            error(r["time"], np.column_stack([r[n] for n in TIP]), ref))
    for solver in solvers:
        SC, mbs, tip, sensor, _ = ex.build(exudyn_elements, EI=EI)
        if not exu.SolveDynamic(mbs, ex.settings(int(round(T / 1e-3)), solver, t_end=T),
                                solverType=ex.solver_type(solver)):
            raise RuntimeError("Exudyn failed")
        data = mbs.GetSensorStoredData(sensor)
        out["exudyn"].setdefault(solver, []).append(error(data[:, 0], data[:, 1:3], ref))
print(json.dumps(out))
'''


def floor_with_description(fmu, workdir):
    """FMPy's floor FMU (benchmarks/fmu/native/floor_fmu.c: as many Real outputs as
    ``fmu``, no work) carrying ``fmu``'s modelDescription.xml (its GUID and model
    identifier the floor's): what simulate_fmu costs an FMU of this description that
    does nothing."""
    import zipfile

    import fmpy
    from native_fmus import FLOOR_ID, build_floor
    md = fmpy.read_model_description(str(fmu))
    floor = build_floor(workdir, sum(v.causality == "output" for v in md.modelVariables))
    guid = fmpy.read_model_description(str(floor)).guid
    with zipfile.ZipFile(fmu) as z:
        xml = z.read("modelDescription.xml").decode("utf-8")
    identifier = md.coSimulation.modelIdentifier
    xml = xml.replace(md.guid, guid).replace(f'modelIdentifier="{identifier}"',
                                             f'modelIdentifier="{FLOOR_ID}"')
    out = Path(workdir) / "floor_with_two_links_description.fmu"
    with zipfile.ZipFile(floor) as src, zipfile.ZipFile(out, "w") as dst:
        for item in src.infolist():
            dst.writestr(item, xml if item.filename == "modelDescription.xml" else src.read(item))
    return out


def run(table, args, workdir):
    base = Path(workdir) / "startup"
    revs = ["HEAD"] + ([args.baseline] if getattr(args, "baseline", None) else [])
    results = {}
    for rev in revs:
        cli, build, fmu = first_runs(rev, base)
        results[rev] = (cli, build, fmu)
        label = "this checkout" if rev == "HEAD" else rev
        table.add("startup", f"first CLI run of two_link, empty caches ({label})", cli, "s",
                  "CPU, user + sys: python -m model simulate scenes/two_link.toml --t-end 0.1")
        table.add("startup", f"first flexbeam-build of two_link, empty caches ({label})",
                  build, "s", "CPU, user + sys")
    fmu = results["HEAD"][2]
    env = empty_caches(base, "instance")
    cpu, out = cpu_of([PYTHON, "-c", FMU_PROBE, str(fmu)], ROOT, env)
    table.add("startup", "first FMU instance to its first doStep, empty kernel cache", cpu, "s",
              "CPU of the process: the kernels seeded from those the FMU carries")
    cases = [case_values(float(EI), *setting) for EI in np.linspace(*EI_RANGE)
             for setting in OURS]
    sweeps = []
    for run_name in ("first", "second"):  # verlet, genalpha compiled in the first, once
        cpu, out = cpu_of([PYTHON, "-c", SWEEP % (T_CASE, WORKERS), str(fmu), json.dumps(cases)],
                          ROOT, env)
        sweeps.append((run_name, cpu, json.loads(out.stdout.strip().splitlines()[-1])))
    floor = floor_with_description(fmu, base)
    one_each = [case_values(1.2e3, *setting) for setting in OURS]
    _, out = cpu_of([PYTHON, "-c", FIXED, str(fmu), str(floor), json.dumps(one_each)], ROOT, env)
    fixed = json.loads(out.stdout.strip().splitlines()[-1])
    table.add("startup", "simulate_fmu fixed cost (one 1 ms step)", fixed["plain"] * 1e3, "ms",
              "CPU, best of 15, the kernels loaded")
    table.add("startup", "simulate_fmu fixed cost with start values", fixed["start_values"] * 1e3,
              "ms", "beam1.EI = 1.2e3 at every run: its model assembled once per process")
    table.add("startup", "simulate_fmu fixed cost, a new start value at every run",
              fixed["fresh_start_values"] * 1e3, "ms", "beam1.EI: the model assembled anew")
    for name, seconds in fixed["split"].items():
        table.add("startup", f"  of which: {name}", seconds * 1e3, "ms",
                  "fmpy's calls one by one, with the start value")
    table.add("startup", "FMPy's floor: simulate_fmu of a native FMU with two_link's XML",
              fixed["floor"] * 1e3, "ms", "benchmarks/fmu/native/floor_fmu.c, no work: FMPy's "
              "own part (reading the XML, loading a binary, its loop)")
    table.add("startup", "the FMU's files and bytes", fixed["files"], "files",
              f"{fixed['bytes'] / 1e6:.2f} MB unpacked, of which the kernel seed "
              f"{fixed['seed_bytes'] / 1e6:.2f} MB ({fixed['seed_bytes'] / fixed['bytes']:.0%})")
    table.add("startup", "  unpack and remove it (fmpy.extract, shutil.rmtree)",
              fixed["unpack"] * 1e3, "ms", f"{fixed['unpack_no_seed'] * 1e3:.2f} ms without the "
              f"seed: the seed {1 - fixed['unpack_no_seed'] / fixed['unpack']:.0%} of it")
    table.add("startup", "simulate_fmu fixed cost, the FMU unpacked once", fixed["unpacked"] * 1e3,
              "ms", "simulate_fmu(folder, model_description=md), with the start value")
    table.add("startup", "simulate_fmu fixed cost, an instance kept and reset",
              fixed["reused"] * 1e3, "ms", "fmu_instance=..., terminate=False, then reset()")
    per_case = float(np.mean(list(fixed["case"].values())))
    for (method, elements, dt) in OURS:
        table.add("startup", f"simulate_fmu, one 0.2 s case ({method}, {elements} el, dt {dt:g} s)",
                  fixed["case"][method], "s", f"{1 / fixed['case'][method]:.1f} cases per CPU "
                  f"second in one process")
    cpu, out = cpu_of([PYTHON, "-c", WORKER % T_CASE, str(fmu), json.dumps(one_each),
                       json.dumps(EI_RANGE)], ROOT, env)
    worker = json.loads(out.stdout.strip().splitlines()[-1])
    table.add("startup", "a sweep worker's start", worker["start"], "s", "CPU of a process "
              "that imports, unpacks and instantiates the FMU and runs one 1 ms case of each "
              "setting")
    for (method, elements, dt) in OURS:
        table.add("startup", f"  then a case of the worker ({method}, {elements} el)",
                  worker["case"][method] * 1e3, "ms", "CPU, the median of 10: FMURunner.run_case "
                  "on its instance")
    for run_name, cpu, sweep in sweeps:
        table.add("startup", f"sweep of {sweep['cases']} cases, {WORKERS} workers (verlet, "
                  f"genalpha), {run_name} on the machine", sweep["cases"] / cpu,
                  "cases/CPU s", f"{sweep['cases'] / sweep['wall']:.1f} cases/s wall "
                  f"({sweep['wall']:.1f} s), {sweep['failed']} failed; "
                  f"{sweep['cases'] * per_case / cpu:.2f} x simulate_fmu per case"
                  + ("; the FMU carries rk4 only: verlet and genalpha compiled by the workers"
                     if run_name == "first" else "; nothing compiled"))
    try:
        cpu, out = cpu_of([PYTHON, "-c", EXUDYN % (EXUDYN_ELEMENTS, T_CASE, T_CASE, WORKERS),
                           str(ROOT / "benchmarks" / "studies"), json.dumps(EI_RANGE),
                           json.dumps(EXUDYN_SOLVERS)], ROOT, env)
        exu = json.loads(out.stdout.strip().splitlines()[-1])
        table.add("startup", f"Exudyn: the same {exu['cases']} cases, a pool of {WORKERS}",
                  exu["cases"] / cpu, "cases/CPU s",
                  f"{exu['cases'] / exu['wall']:.1f} cases/s wall ({exu['wall']:.1f} s); "
                  f"{EXUDYN_ELEMENTS} elements, {' and '.join(EXUDYN_SOLVERS)}, 1 ms steps")
        _, out = cpu_of([PYTHON, "-c", ACCURACY, str(ROOT / "benchmarks" / "lib"), str(fmu),
                         repr(T_CASE), json.dumps(one_each), json.dumps(EXUDYN_SOLVERS),
                         json.dumps(EXUDYN_ELEMENTS), json.dumps(ACCURACY_EIS)], ROOT, env)
        errors = json.loads(out.stdout.strip().splitlines()[-1])
        eis = ", ".join(f"{EI:g}" for EI in ACCURACY_EIS)
        for (method, elements, dt) in OURS:
            e = errors["ours"][method]
            table.add("startup", f"tip error, ours: {method}, {elements} el, dt {dt:g} s", max(e),
                      "m", f"max over EI = {eis}: " + ", ".join(f"{x:.3g}" for x in e))
        for solver in EXUDYN_SOLVERS:
            e = errors["exudyn"][solver]
            table.add("startup", f"tip error, Exudyn: {solver}, {EXUDYN_ELEMENTS} el, dt 1 ms",
                      max(e), "m", f"max over EI = {eis}: " + ", ".join(f"{x:.3g}" for x in e))
    except RuntimeError as exc:
        table.add("startup", "Exudyn sweep", float("nan"), "cases/s", f"not run: {exc}"[:120])
    return results
