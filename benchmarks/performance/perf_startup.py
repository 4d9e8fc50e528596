"""Part ``startup``: what a user waits for that is not a step, from a fresh copy
of the checkout with empty caches, in CPU seconds (user + sys of the processes, the
machine being shared):

- the first command-line run of two_link (``python -m model simulate scenes/two_link.toml
  --t-end 0.1``), and the first ``flexbeam-build`` of it;
- the first FMU instance to its first doStep (an empty kernel cache, seeded from the
  kernels the FMU carries);
- the fixed cost of one ``fmpy.simulate_fmu`` run (one communication step), without and
  with start values;
- a sweep of 200 short cases (two_link, 0.2 s each, beam1.EI over 100 values x
  solver.method rk4 and verlet at solver.dt = 1e-4 s, within both methods' stability
  limits, 2 workers), run twice: cases per CPU second of all its processes (the wall
  time depends on what else the machine runs) and whether any case compiled after the
  first, beside ``simulate_fmu`` per case in one process and
  Exudyn (``benchmarks/studies/exudyn_two_link.py``, 4 elements, 0.2 s at 1 ms, a pool of
  2 worker processes) on the same 200 cases (EI x its two implicit solvers).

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
from _setup import PYTHON, ROOT
from perf_compile import FMU_PROBE

CASES, T_CASE, WORKERS = 200, 0.2, 2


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
import json, shutil, sys, time
import fmpy
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
fmu = sys.argv[1]
fmpy.simulate_fmu(fmu, stop_time=1e-3, output_interval=1e-3)  # loads the kernels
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
case = lambda: fmpy.simulate_fmu(fmu, stop_time=0.2, output_interval=1e-3,
                                 start_values={"beam1.EI": 1.2e3, "solver.method": "verlet",
                                               "solver.dt": 1e-4})
case()
t = time.process_time()
for _ in range(5):
    case()
print(json.dumps({"plain": best(lambda: fmpy.simulate_fmu(fmu, stop_time=1e-3,
                                                          output_interval=1e-3)),
                  "start_values": best(lambda: fmpy.simulate_fmu(
                      fmu, stop_time=1e-3, output_interval=1e-3, start_values=SV)),
                  "unpacked": best(lambda: fmpy.simulate_fmu(
                      folder, stop_time=1e-3, output_interval=1e-3, start_values=SV,
                      model_description=md)),
                  "reused": best(reused), "split": split,
                  "case": (time.process_time() - t) / 5}))
'''

SWEEP = r'''
import json, sys, time
from flexbeam_tools.sweep import run_sweep
t = time.perf_counter()
r = run_sweep(sys.argv[1], {"beam1.EI": "5e2:2e3:%d", "solver.method": "rk4,verlet"},
              outputs=["beam2.tip.x"], t_end=%g, workers=%d, progress=False,
              start_values={"solver.dt": 1e-4})
wall = time.perf_counter() - t
print(json.dumps({"wall": wall, "failed": r.info["failed"], "cases": r.info["cases"]}))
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
    SC, mbs, tip, sensor, _ = ex.build(4, EI=EI)
    s = ex.settings(int(round(%g / 1e-3)), solver, t_end=%g)
    if not exu.SolveDynamic(mbs, s, solverType=ex.solver_type(solver)):
        raise RuntimeError("Exudyn failed")
    return mbs.GetSensorStoredData(sensor)[-1, 1]

cases = [(EI, s) for EI in np.linspace(5e2, 2e3, %d) for s in ("ga", "trap2")]
t = time.perf_counter()
with ProcessPoolExecutor(%d) as pool:
    list(pool.map(case, cases))
print(json.dumps({"wall": time.perf_counter() - t, "cases": len(cases)}))
'''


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
    sweeps = []
    for run_name in ("first", "second"):  # verlet compiled in the first, once per machine
        cpu, out = cpu_of([PYTHON, "-c", SWEEP % (CASES // 2, T_CASE, WORKERS), str(fmu)], ROOT,
                          env)
        sweeps.append((run_name, cpu, json.loads(out.stdout.strip().splitlines()[-1])))
    _, out = cpu_of([PYTHON, "-c", FIXED, str(fmu)], ROOT, env)
    fixed = json.loads(out.stdout.strip().splitlines()[-1])
    table.add("startup", "simulate_fmu fixed cost (one 1 ms step)", fixed["plain"] * 1e3, "ms",
              "CPU, best of 15, the kernels loaded")
    table.add("startup", "simulate_fmu fixed cost with start values", fixed["start_values"] * 1e3,
              "ms", "beam1.EI = 1.2e3: the model assembled anew")
    for name, seconds in fixed["split"].items():
        table.add("startup", f"  of which: {name}", seconds * 1e3, "ms",
                  "fmpy's calls one by one, with the start value")
    table.add("startup", "simulate_fmu fixed cost, the FMU unpacked once", fixed["unpacked"] * 1e3,
              "ms", "simulate_fmu(folder, model_description=md), with the start value")
    table.add("startup", "simulate_fmu fixed cost, an instance kept and reset",
              fixed["reused"] * 1e3, "ms", "fmu_instance=..., terminate=False, then reset()")
    per_case = fixed["case"]
    table.add("startup", "simulate_fmu, one 0.2 s case (verlet, dt 1e-4 s, start values)",
              per_case, "s", f"{1 / per_case:.1f} cases per CPU second in one process")
    for run_name, cpu, sweep in sweeps:
        table.add("startup", f"sweep of {sweep['cases']} cases, {WORKERS} workers (rk4, "
                  f"verlet), {run_name} on the machine", sweep["cases"] / cpu,
                  "cases/CPU s", f"{sweep['cases'] / sweep['wall']:.1f} cases/s wall "
                  f"({sweep['wall']:.1f} s), {sweep['failed']} failed; "
                  f"{sweep['cases'] * per_case / cpu:.2f} x simulate_fmu per case"
                  + ("; the FMU carries rk4 only: verlet compiled by one worker"
                     if run_name == "first" else "; nothing compiled"))
    try:
        cpu, out = cpu_of([PYTHON, "-c", EXUDYN % (T_CASE, T_CASE, CASES // 2, WORKERS),
                           str(ROOT / "benchmarks" / "studies")], ROOT, env)
        exu = json.loads(out.stdout.strip().splitlines()[-1])
        table.add("startup", f"Exudyn: the same {exu['cases']} cases, a pool of {WORKERS}",
                  exu["cases"] / cpu, "cases/CPU s",
                  f"{exu['cases'] / exu['wall']:.1f} cases/s wall ({exu['wall']:.1f} s); 4 "
                  f"elements, ga and trap2, 1 ms steps")
    except RuntimeError as exc:
        table.add("startup", "Exudyn sweep", float("nan"), "cases/s", f"not run: {exc}"[:120])
    return results
