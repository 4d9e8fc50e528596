"""Part ``compile``: import and first Simulation with a fresh and with a warm numba
cache, in a fresh process each, in-process and as the first FMU instance (wall
time: compiling and loading are what a user waits for).
"""
import json
import os
import shutil
import subprocess
from pathlib import Path

import _setup  # noqa: F401,I001  (the environment: before numpy loads BLAS)
from _models import SCENE, two_link_fmu
from _setup import PYTHON, ROOT

COMPILE_PROBE = r'''
import json, sys, time
t0 = time.perf_counter()
import model
t1, c1 = time.perf_counter(), time.process_time()
m = model.assemble(model.load_scene(sys.argv[1]))
sim = model.Simulation(m)
sim.advance(1e-3)
t2, c2 = time.perf_counter(), time.process_time()
print(json.dumps({"import": t1 - t0, "first": t2 - t1, "cpu": c2 - c1}))
'''

FMU_PROBE = r'''
import json, sys, time
t0 = time.perf_counter()
import fmpy
from fmpy.fmi2 import FMU2Slave
md = fmpy.read_model_description(sys.argv[1])
d = fmpy.extract(sys.argv[1])
t1, c1 = time.perf_counter(), time.process_time()
s = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier,
              instanceName="probe")
s.instantiate()
s.setupExperiment(startTime=0.0)
s.enterInitializationMode()
s.exitInitializationMode()
s.doStep(currentCommunicationPoint=0.0, communicationStepSize=1e-3)
t2, c2 = time.perf_counter(), time.process_time()
print(json.dumps({"import": t1 - t0, "first": t2 - t1, "cpu": c2 - c1}))
'''


def _probe(code, args, env):
    out = subprocess.run([PYTHON, "-c", code, *args], env=env, capture_output=True, text=True,
                         check=True, cwd=str(ROOT))
    return json.loads(out.stdout.strip().splitlines()[-1])


def _cold_and_warm(code, args, env0, variable, folder, repeats):
    """Runs of a probe in a fresh process with a fresh cache folder in ``variable`` (cold),
    then again with the same folder (warm); returns (cold runs, warm runs)."""
    cold, warm = [], []
    for r in range(repeats):
        cache = folder.with_name(f"{folder.name}_{r}")
        env = dict(env0, **{variable: str(cache)})
        cold.append(_probe(code, args, env))
        warm.append(_probe(code, args, env))
        shutil.rmtree(cache, ignore_errors=True)
    return cold, warm


def run(table, args, workdir):
    quick, workdir = args.quick, Path(workdir)
    repeats = 1 if quick else 2
    env0 = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "XDG_CACHE_HOME")}
    cold, warm = _cold_and_warm(COMPILE_PROBE, [str(SCENE)], env0, "NUMBA_CACHE_DIR",
                                workdir / "numba_cache", repeats)
    pick = lambda runs, k: min(x[k] for x in runs)  # noqa: E731
    # wall time is what a user waits for; the CPU time beside it shows what the
    # machine's load added
    cpu = lambda runs: f"CPU {pick(runs, 'cpu'):.2f} s; "  # noqa: E731
    table.add("compile", "import model", pick(warm, "import"), "s", "warm cache")
    table.add("compile", "first Simulation + advance, cold numba cache", pick(cold, "first"), "s",
              cpu(cold) + "fresh NUMBA_CACHE_DIR: compiles what the scene's method needs")
    table.add("compile", "first Simulation + advance, warm numba cache", pick(warm, "first"), "s",
              cpu(warm) + "kernels loaded from the cache")
    fmu = two_link_fmu(workdir, args.fmu)
    fcold, fwarm = _cold_and_warm(FMU_PROBE, [str(fmu)], env0, "XDG_CACHE_HOME", workdir / "xdg",
                                  repeats)
    table.add("compile", "FMU: first instance to first doStep, cold cache", pick(fcold, "first"),
              "s", cpu(fcold) + "fresh XDG_CACHE_HOME: seeded from the kernels the FMU carries")
    table.add("compile", "FMU: first instance to first doStep, warm cache", pick(fwarm, "first"),
              "s", cpu(fwarm) + "a new process, the cached compiled model")
    return {"cold": cold, "warm": warm, "fmu_cold": fcold, "fmu_warm": fwarm}
