"""What a doStep of the two_link FMU costs besides its compiled loop, through FMPy.

    python benchmarks/fmu_overhead.py [--repeats N]

Builds the FMU of scenes/two_link.toml (build_fmu.py) and runs it 2 s with a
communication step of 1e-3 s in this process. Prints one table:

- whole runs: ``fmpy.simulate_fmu`` against the direct ``model.simulate`` of the same
  scene and settings, and their ratio (the stepping alone: a 2 s run minus a 1-step run);
- the split of one doStep + getReal(all outputs) through FMPy's ``FMU2Slave``:
  ``Simulation.advance`` (the compiled loop and its Python wrapper, the same in the
  direct run), the runtime and the slave besides it (also measured with ``advance``
  stubbed), the ctypes calls, FMPy's wrappers, and FMPy's simulate_fmu loop (inputs,
  recorder).

Each part is a difference of loops timed in this process (the CPU time of this thread,
best of several repeats, interleaved): bare ctypes calls into the FMU's library
(fmi2GetVersion), the same doStep/getReal through ctypes with prepared arguments,
through FMU2Slave, and inside simulate_fmu; ``advance`` alone on a Simulation of the
same model.
"""
import argparse
import ctypes
import math
import shutil
import sys
import tempfile
from pathlib import Path

import _setup  # noqa: F401,I001  (the environment: before numpy loads BLAS)
import fmpy
from fmpy.fmi2 import FMU2Slave

import build_fmu
import model
from _setup import CLOCK, ROOT

SCENE = ROOT / "scenes" / "two_link.toml"
T_END, H = 2.0, 1e-3
N = int(round(T_END / H))


def best(fn, repeats):
    t_best = math.inf
    for _ in range(repeats):
        t = CLOCK()
        fn()
        t_best = min(t_best, CLOCK() - t)
    return t_best


def _advance_stub(self, t_end):
    self.time = t_end


def measure(fmu, repeats):
    md = fmpy.read_model_description(str(fmu))
    outputs = [v.valueReference for v in md.modelVariables if v.causality == "output"]
    unzip = fmpy.extract(str(fmu))
    m = model.assemble(model.load_scene(SCENE))

    def direct(stop=T_END):  # as the FMU does: scene, model, Simulation, segments
        model.simulate(model.assemble(model.load_scene(SCENE)), stop, interval=H)

    def via_fmpy(stop=T_END):
        fmpy.simulate_fmu(str(fmu), stop_time=stop, output_interval=H, validate=False)

    slave = FMU2Slave(guid=md.guid, unzipDirectory=unzip,
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName="overhead")
    slave.instantiate()
    lib = slave.dll
    do_step, get_real, get_version = lib.fmi2DoStep, lib.fmi2GetReal, lib.fmi2GetVersion
    do_step.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int]
    get_real.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_size_t, ctypes.c_void_p]
    vr = (ctypes.c_uint * len(outputs))(*outputs)
    values = (ctypes.c_double * len(outputs))()
    component = slave.component

    def restart():
        slave.reset()
        slave.setupExperiment(startTime=0.0)
        slave.enterInitializationMode()
        slave.exitInitializationMode()

    def wrapped():
        restart()
        t = 0.0
        for k in range(N):
            slave.doStep(currentCommunicationPoint=t, communicationStepSize=(k + 1) * H - t)
            t = (k + 1) * H
            slave.getReal(outputs)

    def raw():
        restart()
        n_out = len(outputs)
        for k in range(N):
            t = k * H
            assert do_step(component, t, (k + 1) * H - t, 1) == 0
            get_real(component, vr, n_out, values)

    def bare():
        for _ in range(N):
            get_version()
            get_version()

    def advance_only():
        sim = model.Simulation(m)
        for k in range(N):
            sim.advance((k + 1) * H)

    def restart_only():
        restart()

    def stubbed():
        """raw() with the FMU's Simulation.advance replaced by a stub that only moves the
        time on: what is left is the runtime and the slave."""
        simulation = [mod for name, mod in sys.modules.items()
                      if name.startswith("flexbeam_model_") and name.endswith(".simulation")]
        cls = simulation[0].Simulation
        original = cls.advance
        cls.advance = _advance_stub
        try:
            raw()
        finally:
            cls.advance = original

    for fn in (direct, via_fmpy, wrapped, raw):
        fn()  # warm: compiled code, model copies in the FMU cache, imports
    keys = {"direct": direct, "direct_1": lambda: direct(H), "fmpy": via_fmpy,
            "fmpy_1": lambda: via_fmpy(H), "wrapped": wrapped, "raw": raw, "bare": bare,
            "advance": advance_only, "restart": restart_only, "stubbed": stubbed,
            "sim_new": lambda: model.Simulation(m)}
    t = {k: math.inf for k in keys}
    for _ in range(repeats):  # interleaved: the machine's load affects all alike
        for k, fn in keys.items():
            t[k] = min(t[k], best(fn, 1))
    slave.terminate()
    slave.freeInstance()
    shutil.rmtree(unzip, ignore_errors=True)
    return t, len(outputs)


def rows(t, n_out):
    """(quantity, value, unit, note) rows of the times ``measure`` returned."""
    us = lambda seconds: seconds / N * 1e6  # noqa: E731
    advance = us(t["advance"] - t["sim_new"])
    raw = us(t["raw"] - t["restart"])
    wrapped = us(t["wrapped"] - t["restart"])
    loop_fmpy = us(t["fmpy"] - t["fmpy_1"])
    loop_direct = us(t["direct"] - t["direct_1"])
    runtime = raw - advance - us(t["bare"])
    return [
        ("fmpy.simulate_fmu, 2 s", t["fmpy"] * 1e3, "ms", "extract + instantiate + 2000 doStep"),
        ("direct model.simulate, 2 s", t["direct"] * 1e3, "ms", "Simulation + 2000 segments"),
        ("ratio simulate_fmu / direct (whole run)", t["fmpy"] / t["direct"], "", "goal <= 1.3"),
        ("ratio simulate_fmu / direct (stepping)", loop_fmpy / loop_direct, "",
         "2 s run minus a 1-step run"),
        ("per step: simulate_fmu", loop_fmpy, "us", ""),
        ("per step: direct", loop_direct, "us", ""),
        ("split: Simulation.advance (compiled loop)", advance, "us/step", "the same in both"),
        ("split: runtime + slave besides advance", runtime, "us/step",
         f"doStep + getReal({n_out}) by ctypes, minus advance and bare calls"),
        ("  the same, advance stubbed", us(t["stubbed"] - t["restart"] - t["bare"]), "us/step",
         "advance replaced by a stub that sets the time"),
        ("split: ctypes (2 bare calls)", us(t["bare"]), "us/step", "fmi2GetVersion x 2"),
        ("split: FMPy FMU2Slave wrappers", wrapped - raw, "us/step", "doStep, getReal"),
        ("split: FMPy simulate_fmu loop", loop_fmpy - wrapped, "us/step", "inputs, recorder"),
        ("overhead besides the compiled loop, FMPy's loop excluded", wrapped - advance, "us/step",
         "goal <= 3"),
    ]


def table(t, n_out):
    lines = rows(t, n_out)
    w = max(len(r[0]) for r in lines)
    text = [f"{'quantity':<{w}}  {'value':>9}  {'unit':<7}  note", "-" * (w + 40)]
    text += [f"{q:<{w}}  {v:>9.3g}  {u:<7}  {note}".rstrip() for q, v, u, note in lines]
    return "\n".join(text)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--repeats", type=int, default=5)
    args = p.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="flexbeam_overhead_") as tmp:
        fmu = build_fmu.build_fmu(SCENE, Path(tmp) / "two_link.fmu")
        t, n_out = measure(fmu, args.repeats)
    print(table(t, n_out))


if __name__ == "__main__":
    main()
