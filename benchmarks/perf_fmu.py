"""Part ``fmu``: two_link at the paper's settings (RK4, dt 2.5e-4, 4 elements per
beam), 2 s, communication step 1e-3 s, through ``fmpy.simulate_fmu`` against
``model.simulate`` in-process; the per-doStep overhead and its split (FMPy's loop,
the C call, pythonfmu, the slave's own Python), timed against a trivial FMU with as
many outputs whose doStep does nothing.
"""
import math
import shutil
import sys
from pathlib import Path

import _setup  # noqa: F401,I001  (the environment: before numpy loads BLAS)
import numpy as np  # noqa: E402

import model
from _models import load, two_link_fmu
from _setup import CLOCK, ROOT
from _timing import best_of

TRIVIAL_SLAVE = '''
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real
from pythonfmu.enums import Fmi2Initial

N_OUT = {n_out}

class Trivial(Fmi2Slave):
    """As many Real outputs as the flexbeam FMU; doStep does nothing."""
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.values = [0.0] * N_OUT
        for i in range(N_OUT):
            self.register_variable(Real(f"y{{i}}", causality=Fmi2Causality.output,
                                        variability=Fmi2Variability.continuous,
                                        initial=Fmi2Initial.exact, start=0.0,
                                        getter=lambda: 0.0), nested=False)

    def do_step(self, current_time, step_size):
        return True

    def get_real(self, vrs):
        return [0.0] * len(vrs)
'''


def build_fmus(workdir, fmu=None):
    """(flexbeam FMU, trivial FMU) paths, built into workdir."""
    workdir = Path(workdir)
    fmu = two_link_fmu(workdir, fmu)
    n_out = len(model.Simulation(load()).output_names)
    src = workdir / "trivial_src"
    src.mkdir(exist_ok=True)
    (src / "trivial.py").write_text(TRIVIAL_SLAVE.format(n_out=n_out))
    from pythonfmu.builder import FmuBuilder
    trivial = FmuBuilder.build_FMU(src / "trivial.py", dest=workdir)
    return fmu, Path(trivial)


class Timers:
    """Wall-time accumulators wrapped around methods (restored by close())."""

    def __init__(self):
        self.total, self.calls, self._undo = {}, {}, []

    def wrap(self, owner, name, key):
        original = getattr(owner, name)
        total, calls = self.total, self.calls
        total[key], calls[key] = 0.0, 0
        clock = CLOCK

        def timed(*args, **kwargs):
            t = clock()
            try:
                return original(*args, **kwargs)
            finally:
                total[key] += clock() - t
                calls[key] += 1

        setattr(owner, name, timed)
        self._undo.append((owner, name, original))

    def close(self):
        for owner, name, original in reversed(self._undo):
            setattr(owner, name, original)
        self._undo.clear()


def run(table, args, workdir):
    quick, fmu_path = args.quick, args.fmu
    import fmpy
    from fmpy.fmi2 import FMU2Slave

    repeats = 3 if quick else 7
    t_end, interval = 2.0, 1e-3
    n_steps = int(round(t_end / interval))
    fmu, trivial = build_fmus(workdir, fmu_path)
    table.add("fmu", "FMU", fmu.name if fmu_path is None else str(fmu))
    # the slave class the FMU instantiates: imported here first, so that it can be timed
    sys.path.insert(0, str(ROOT / "fmu_src"))
    import flexbeam_fmu

    def direct():
        return model.simulate(load(), t_end, interval=interval)

    def direct_one():
        return model.simulate(load(), interval, interval=interval)

    def via_fmpy(path, stop=t_end):
        return fmpy.simulate_fmu(str(path), stop_time=stop, output_interval=interval,
                                 validate=False)

    for f in (direct, lambda: via_fmpy(fmu), lambda: via_fmpy(trivial)):
        f()  # warm: compiled code, model copies in the FMU cache, imports
    times = {k: math.inf for k in ("direct", "direct_1", "fmpy", "fmpy_1", "trivial", "trivial_1")}
    for _ in range(repeats):  # interleaved
        for key, fn in (("direct", direct), ("direct_1", direct_one),
                        ("fmpy", lambda: via_fmpy(fmu)),
                        ("fmpy_1", lambda: via_fmpy(fmu, interval)),
                        ("trivial", lambda: via_fmpy(trivial)),
                        ("trivial_1", lambda: via_fmpy(trivial, interval))):
            t = CLOCK()
            fn()
            times[key] = min(times[key], CLOCK() - t)
    res_d, res_f = direct(), via_fmpy(fmu)
    same = np.allclose(res_d[1][:, res_d[2].output_index["beam2.tip.x"]], res_f["beam2.tip.x"],
                       rtol=0, atol=1e-12)
    loop_direct = times["direct"] - times["direct_1"]
    loop_fmpy = times["fmpy"] - times["fmpy_1"]
    loop_trivial = times["trivial"] - times["trivial_1"]
    table.add("fmu", "direct model.simulate, 2 s (interval 1e-3)", times["direct"], "s",
              "assemble + Simulation + 2000 segments")
    table.add("fmu", "fmpy.simulate_fmu, 2 s (step 1e-3)", times["fmpy"], "s",
              "extract + instantiate + 2000 doStep")
    table.add("fmu", "ratio FMPy / direct (whole run)", times["fmpy"] / times["direct"], "",
              f"target <= 2 ({'met' if times['fmpy'] <= 2 * times['direct'] else 'MISSED'})")
    table.add("fmu", "ratio FMPy / direct (stepping only)", loop_fmpy / loop_direct, "",
              "2 s run minus a 1-step run")
    table.add("fmu", "fixed cost direct / FMPy (1-step run)",
              f"{times['direct_1'] * 1e3:.1f} / {times['fmpy_1'] * 1e3:.1f}", "ms")
    table.add("fmu", "per step: direct", loop_direct / n_steps * 1e6, "us")
    table.add("fmu", "per step: FMPy", loop_fmpy / n_steps * 1e6, "us")
    table.add("fmu", "per-doStep overhead FMPy - direct", (loop_fmpy - loop_direct) / n_steps * 1e6,
              "us")
    table.add("fmu", "same tip trajectory direct vs FMPy", "yes" if same else "NO")

    # -- split of the overhead: time the slave's Python methods inside simulate_fmu
    tm = Timers()
    tm.wrap(flexbeam_fmu.FlexBeamSlave, "do_step", "do_step")
    tm.wrap(flexbeam_fmu.FlexBeamSlave, "get_real", "get_real")
    tm.wrap(model.Simulation, "advance", "advance")
    try:
        via_fmpy(fmu)
        split = {k: (tm.total[k], tm.calls[k]) for k in tm.total}
    finally:
        tm.close()
    # the same in the direct run (advance is all it calls per segment)
    tm = Timers()
    tm.wrap(model.Simulation, "advance", "advance")
    try:
        t = CLOCK()
        direct()
        t_direct_timed = CLOCK() - t
        adv_direct = tm.total["advance"]
    finally:
        tm.close()

    # bare calls on the trivial FMU through FMPy's FMU2Slave (ctypes + pythonfmu + Python)
    md = fmpy.read_model_description(str(trivial))
    unzipdir = fmpy.extract(str(trivial))
    vrs = [v.valueReference for v in md.modelVariables if v.causality == "output"]
    slave = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir,
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName="bare")
    slave.instantiate()
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    dll = slave.dll

    def fmpy_calls():
        tt = 0.0
        for _ in range(n_steps):
            slave.doStep(currentCommunicationPoint=tt, communicationStepSize=interval)
            tt += interval
            slave.getReal(vrs)

    get_version = dll.fmi2GetVersion

    def c_calls():
        for _ in range(n_steps):
            get_version()
            get_version()

    t_calls, _ = best_of(fmpy_calls, repeats)
    t_c, _ = best_of(c_calls, repeats)
    slave.terminate()
    slave.freeInstance()
    shutil.rmtree(unzipdir, ignore_errors=True)

    per = lambda seconds: seconds / n_steps * 1e6  # noqa: E731
    slave_py = split["do_step"][0] + split["get_real"][0] - split["advance"][0]
    # direct's own per-segment Python besides advance (output copies, loop)
    direct_rest = loop_direct - adv_direct * (loop_direct / t_direct_timed)
    fmpy_loop = loop_trivial - t_calls  # simulate_fmu's Python per step (input, recorder, ...)
    pythonfmu = t_calls - t_c  # FMPy wrapper + ctypes + pythonfmu C++ + Python dispatch
    table.add("fmu", "split: Simulation.advance (both runs)", per(split["advance"][0]), "us/step",
              f"direct run: {per(adv_direct):.1f}")
    table.add("fmu", "split: slave do_step + get_real besides advance", per(slave_py), "us/step",
              "ours (fmu_src/flexbeam_fmu.py)")
    table.add("fmu", "split: FMPy simulate_fmu loop (input, recorder)", per(fmpy_loop), "us/step",
              "trivial FMU run minus its bare calls")
    table.add("fmu", "split: FMPy call wrappers + ctypes + pythonfmu", per(pythonfmu), "us/step",
              "doStep + getReal(20 outputs) on the trivial FMU, minus bare C calls")
    table.add("fmu", "split: bare C calls (2 per step, ctypes)", per(t_c), "us/step",
              "fmi2GetVersion through ctypes")
    table.add("fmu", "split: direct's own loop besides advance", per(max(direct_rest, 0.0)),
              "us/step", "subtracted: the direct run has it too")
    return {"times": times, "split": split}
