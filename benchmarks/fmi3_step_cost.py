"""What a doStep of the FMI 3.0 FMU costs against the FMI 2.0 FMU of the same scene.

    python benchmarks/fmi3_step_cost.py [--repeats N] [--steps N] [--scene SCENE]

Builds both FMUs of the scene (default scenes/two_link.toml; build_fmu.py), runs them
in this one process and times runs of STEPS steps of 1e-3 s from t = 0, each step a
doStep and a get of all the outputs, two ways:

(a) FMPy's ``FMU2Slave.doStep`` + ``getReal`` against ``FMU3Slave.doStep`` +
    ``getFloat64``, in a tight Python loop (what a Python master pays; FMPy's FMI 3.0
    wrapper builds four ctypes results per doStep, its FMI 2.0 one none);
(b) the FMUs' own functions called through ctypes with their arguments made once
    (fmi2DoStep + fmi2GetReal against fmi3DoStep + fmi3GetFloat64): what the FMU
    itself costs per step, with the least of the host around it.

The runs of the two FMUs alternate, every run starts from a reset, and each figure is
the best CPU time (this thread) of the repeats. The ratio 3.0 / 2.0 is the goal's
number (within 5 %).
"""
import argparse
import ctypes
import tempfile
from ctypes import byref
from pathlib import Path

import _setup  # noqa: F401,I001  (the environment: before numpy loads BLAS)
import fmpy
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave

import build_fmu
from _setup import CLOCK, ROOT

H = 1e-3


def slaves(scene, workdir):
    """(FMU2Slave, FMU3Slave) of the scene, initialized, and the output value references."""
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


def fmpy_loop(s, outputs, steps):
    get = s.getReal if isinstance(s, FMU2Slave) else s.getFloat64
    for k in range(steps):
        t = k * H
        s.doStep(t, (k + 1) * H - t)
        get(outputs)


def ctypes_loop(s, outputs, steps):
    """The library's doStep and get with their arguments made once (the status checked)."""
    n = len(outputs)
    refs, values = (ctypes.c_uint32 * n)(*outputs), (ctypes.c_double * n)()
    dll, c = s.dll, s.component
    if isinstance(s, FMU2Slave):
        do_step, get = dll.fmi2DoStep, dll.fmi2GetReal
        for k in range(steps):
            t = k * H
            if do_step(c, t, (k + 1) * H - t, 1) or get(c, refs, n, values):
                raise RuntimeError(f"fmi2 step {k} failed")
    else:
        flags = [ctypes.c_bool() for _ in range(3)]
        last = ctypes.c_double()
        results = [byref(f) for f in flags] + [byref(last)]
        do_step, get = dll.fmi3DoStep, dll.fmi3GetFloat64
        for k in range(steps):
            t = k * H
            if do_step(c, t, (k + 1) * H - t, True, *results) or get(c, refs, n, values, n):
                raise RuntimeError(f"fmi3 step {k} failed")


def best_per_step(loop, s, outputs, steps):
    start(s)
    t0 = CLOCK()
    loop(s, outputs, steps)
    return (CLOCK() - t0) / steps


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--scene", default="two_link")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="flexbeam_fmi3_cost_") as tmp:
        (s2, s3), outputs = slaves(args.scene, tmp)
        for label, loop in (("(a) FMPy FMU2Slave / FMU3Slave", fmpy_loop),
                            ("(b) the FMU's functions through ctypes", ctypes_loop)):
            best = {2: float("inf"), 3: float("inf")}
            for _ in range(args.repeats):  # alternating, so that both see the same load
                for version, s in ((2, s2), (3, s3)):
                    best[version] = min(best[version], best_per_step(loop, s, outputs,
                                                                     args.steps))
            print(f"{label}: FMI 2.0 {best[2] * 1e6:.2f} us, FMI 3.0 {best[3] * 1e6:.2f} us "
                  f"per doStep + get of {len(outputs)} outputs; ratio 3.0 / 2.0 = "
                  f"{best[3] / best[2]:.3f}")
        for s in (s2, s3):
            s.terminate()
            s.freeInstance()


if __name__ == "__main__":
    main()
