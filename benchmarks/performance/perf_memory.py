"""Part ``memory``: bytes of state, work and model arrays per instance; the RSS of
200 FMU instances instantiated, initialised, stepped once, terminated and freed one
after another (in a fresh process).
"""
import json
import subprocess

import _setup  # noqa: F401,I001  (the environment: before numpy loads BLAS)
import numpy as np  # noqa: E402

import model
from _models import load, two_link_fmu
from _setup import PYTHON, ROOT

RSS_PROBE = r'''
import json, os, sys
import fmpy
from fmpy.fmi2 import FMU2Slave

def rss():
    status = open("/proc/self/status").read().split("\n")
    get = lambda key: int([l for l in status if l.startswith(key)][0].split()[1]) * 1024
    return get("VmRSS:"), get("VmHWM:")

md = fmpy.read_model_description(sys.argv[1])
d = fmpy.extract(sys.argv[1])
n = int(sys.argv[2])
marks = {}
base = rss()[0]
for k in range(n):
    s = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName=f"i{k}")
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    s.doStep(currentCommunicationPoint=0.0, communicationStepSize=1e-3)
    s.terminate()
    s.freeInstance()
    if k + 1 in (1, 10, 50, 100, 150, n):
        marks[k + 1] = rss()[0]
print(json.dumps({"base": base, "marks": marks, "peak": rss()[1]}), flush=True)
os._exit(0)
'''


def run(table, args, workdir):
    quick = args.quick
    m = load()
    sim = model.Simulation(m)
    nbytes = lambda tup: sum(a.nbytes for a in tup if isinstance(a, np.ndarray))  # noqa: E731
    table.add("memory", "two_link state vector", sim.state.nbytes, "B",
              f"{sim.state.size} floats")
    table.add("memory", "two_link work arrays (Work, incl. RK4 stages)", nbytes(sim.work), "B")
    table.add("memory", "two_link model arrays (Arrays, constant)", nbytes(m.arrays), "B")
    m32 = load(32)
    sim32 = model.Simulation(m32, "rk4", 1e-5)
    table.add("memory", "32 el/beam: state + work + model arrays",
              sim32.state.nbytes + nbytes(sim32.work) + nbytes(m32.arrays), "B")
    fmu = two_link_fmu(workdir, args.fmu)
    n = 50 if quick else 200
    out = subprocess.run([PYTHON, "-c", RSS_PROBE, str(fmu), str(n)], capture_output=True,
                         text=True, check=True, cwd=str(ROOT))
    r = json.loads(out.stdout.strip().splitlines()[-1])
    marks = {int(k): v for k, v in r["marks"].items()}
    table.add("memory", "FMU loop: RSS after 1 instance", marks[1] / 2 ** 20, "MiB",
              f"process with fmpy before: {r['base'] / 2 ** 20:.1f} MiB")
    table.add("memory", f"FMU loop: RSS after {n} instances", marks[n] / 2 ** 20, "MiB",
              f"peak (VmHWM) {r['peak'] / 2 ** 20:.1f} MiB")
    ten = marks.get(10, marks[1])
    table.add("memory", f"FMU loop: growth per instance (10 -> {n})",
              (marks[n] - ten) / max(n - 10, 1) / 1024, "KiB")
    return r
