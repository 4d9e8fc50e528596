"""What a doStep of the FMI 3.0 FMU costs against the FMI 2.0 FMU of the same scene.

    python benchmarks/fmu/fmi3_step_cost.py [--repeats N] [--steps N] [--scene SCENE]

Builds both FMUs of the scene (default scenes/two_link.toml; build_fmu.py), runs them
in this one process and times steps of 1e-3 s from t = 0, each a doStep and a get of
all the outputs, three ways:

(a) FMPy's ``FMU2Slave.doStep`` + ``getReal`` against ``FMU3Slave.doStep`` +
    ``getFloat64`` (what a Python master pays);
(b) the FMUs' own functions called through ctypes with their arguments made once
    (fmi2DoStep + fmi2GetReal against fmi3DoStep + fmi3GetFloat64): what the FMU
    itself costs per step, with the least of the host around it;
(c) as (a), with steps of zero length: FMPy's wrappers and the runtime's C around a
    step, without the slave.

The two FMUs take their steps in turn, in alternating order, each timed on its own
(the CPU time of this thread), so that both see the same load; the ratio 3.0 / 2.0
(the goal's number: within 5 %) is that of the total times over REPEATS runs of STEPS
steps, each run from a reset, with the median and range of the runs' ratios.
"""
import argparse
import ctypes
import statistics
import tempfile
import time
from ctypes import byref
from pathlib import Path
import sys

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "lib"))  # _setup does the rest
import _setup  # noqa: E402,F401,I001  (the environment: before numpy loads BLAS)
from _results import recorded, results_option  # noqa: E402
import fmpy
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave

import build_fmu
from _setup import ROOT

H = 1e-3
CLOCK_NS = time.thread_time_ns


def slaves(scene, workdir):
    """(FMU2Slave, FMU3Slave) of the scene, instantiated, and the output value references."""
    out = []
    for version in (2, 3):
        path = build_fmu.build_fmu(ROOT / "scenes" / f"{scene}.toml",
                                   Path(workdir) / f"{scene}-{version}.fmu", fmi_version=version)
        md = fmpy.read_model_description(str(path))
        cls = FMU2Slave if version == 2 else FMU3Slave
        s = cls(guid=md.guid, unzipDirectory=fmpy.extract(str(path)),
                modelIdentifier=md.coSimulation.modelIdentifier, instanceName=f"cost{version}")
        s.instantiate()
        out.append(s)
    outputs = [v.valueReference for v in md.modelVariables if v.causality == "output"]
    return out, outputs


def start(s):
    """Back to t = 0, initialized."""
    s.reset()
    if isinstance(s, FMU2Slave):
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
    else:
        s.enterInitializationMode(startTime=0.0)
    s.exitInitializationMode()


def fmpy_step(s, outputs, h):
    """A step of size h of FMPy's slave: fn(k)."""
    get = s.getReal if isinstance(s, FMU2Slave) else s.getFloat64

    def step(k):
        t = k * h
        s.doStep(t, (k + 1) * h - t)
        get(outputs)
    return step


def ctypes_step(s, outputs, h):
    """A step of the library's doStep and get, their arguments made once (the status
    checked)."""
    n = len(outputs)
    refs, values = (ctypes.c_uint32 * n)(*outputs), (ctypes.c_double * n)()
    dll, c = s.dll, s.component
    if isinstance(s, FMU2Slave):
        do_step, get = dll.fmi2DoStep, dll.fmi2GetReal

        def step(k):
            t = k * h
            if do_step(c, t, (k + 1) * h - t, 1) or get(c, refs, n, values):
                raise RuntimeError(f"fmi2 step {k} failed")
    else:
        results = [byref(ctypes.c_bool()) for _ in range(3)] + [byref(ctypes.c_double())]
        do_step, get = dll.fmi3DoStep, dll.fmi3GetFloat64

        def step(k):
            t = k * h
            if do_step(c, t, (k + 1) * h - t, True, *results) or get(c, refs, n, values, n):
                raise RuntimeError(f"fmi3 step {k} failed")
    return step


def run(make, s2, s3, outputs, steps, h):
    """(ns of the FMI 2.0 steps, ns of the FMI 3.0 steps) of one run, steps taken in turn."""
    for s in (s2, s3):
        start(s)
    step2, step3 = make(s2, outputs, h), make(s3, outputs, h)
    total = {step2: 0, step3: 0}
    for k in range(steps):
        first, second = (step2, step3) if k % 2 else (step3, step2)
        a = CLOCK_NS()
        first(k)
        b = CLOCK_NS()
        second(k)
        c = CLOCK_NS()
        total[first] += b - a
        total[second] += c - b
    return total[step2], total[step3]


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=10)
    parser.add_argument("--steps", type=int, default=1000)
    parser.add_argument("--scene", default="two_link")
    results_option(parser, "fmi3_step_cost")
    args = parser.parse_args(argv)
    with recorded(args.results, "fmi3_step_cost"):
        with tempfile.TemporaryDirectory(prefix="flexbeam_fmi3_cost_") as tmp:
            (s2, s3), outputs = slaves(args.scene, tmp)
            for label, make, h in (("(a) FMPy FMU2Slave / FMU3Slave", fmpy_step, H),
                                   ("(b) the FMU's functions through ctypes", ctypes_step, H),
                                   ("(c) as (a), steps of zero length", fmpy_step, 0.0)):
                runs = [run(make, s2, s3, outputs, args.steps, h) for _ in range(args.repeats)]
                t2, t3 = (sum(r[i] for r in runs) / (args.steps * args.repeats) / 1e3 for i in (0, 1))
                ratios = [r3 / r2 for r2, r3 in runs]
                print(f"{label}: FMI 2.0 {t2:.2f} us, FMI 3.0 {t3:.2f} us per doStep + get of "
                      f"{len(outputs)} outputs; ratio 3.0 / 2.0 = {t3 / t2:.3f} (runs: median "
                      f"{statistics.median(ratios):.3f}, {min(ratios):.3f} to {max(ratios):.3f})")
            for s in (s2, s3):
                s.terminate()
                s.freeInstance()


if __name__ == "__main__":
    main()
