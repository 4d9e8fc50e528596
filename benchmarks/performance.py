"""Performance benchmark (issue 5): cost per evaluation, scaling with the mesh, the FMU
through FMPy, compilation, a peer code (Exudyn) at equal accuracy, memory.

    python benchmarks/performance.py [--quick] [--parts eval,scaling,fmu,compile,exudyn,memory]
                                     [--fmu FMU] [--json OUT.json] [--plot docs/scaling.png]

Prints one table of everything it measured (and writes the scaling plot). The machine
is shared and noisy: every time is the best of several repeats, and every ratio is
between times measured in the same run, interleaved. Times are the CPU time of the one
thread that does all the work (numba loops, the FMU's Python through pythonfmu,
Exudyn's C++ with one thread): on a loaded machine that leaves out the time spent
waiting for a core (the eval part notes the wall time too). Only ``compile`` (in
fresh processes) is wall time.

Parts:

- ``eval``: one evaluation (forces + mass solve) inside the compiled fixed-step loops
  (RK4 and Verlet, called through their compiled entry points), at 8 and 32 elements
  per beam, for the paper's discretisation (three-point slopes, consistent mass, chord
  axial measure) and the default one (five-point slopes, Hermite mass, stretch);
  and one ``kernels.evaluate`` called from Python.
- ``scaling``: cost per evaluation and per simulated second at one fixed step (the
  automatic step of the finest mesh) from 4 to 256 elements per beam; the plot
  (log-log, with a line proportional to the number of nodes).
- ``fmu``: two_link at the paper's settings (RK4, dt 2.5e-4, 4 elements per beam), 2 s,
  communication step 1e-3 s, through ``fmpy.simulate_fmu`` against ``model.simulate``
  in-process; the per-doStep overhead and its split (FMPy's loop, the C call,
  pythonfmu, the slave's own Python).
- ``compile``: import and first Simulation with a fresh and with a warm numba cache, in
  process and as the first FMU instance.
- ``exudyn``: accuracy-matched comparison with Exudyn (``benchmarks/exudyn_two_link.py``):
  a converged reference, the cheapest settings of each code reaching a beam2 tip error
  of 1e-3, 1e-4, 1e-5 m (max over 2 s), and the wall-time ratios.
- ``memory``: bytes of state and work arrays per instance; RSS of 200 FMU instances
  instantiated, initialised, stepped once, terminated and freed one after another.
"""
from __future__ import annotations

import argparse
import gc
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
ROOT = Path(__file__).resolve().parents[1]


def _model_digest():
    import hashlib
    h = hashlib.sha256()
    for path in sorted((ROOT / "model").rglob("*.py")):
        h.update(path.relative_to(ROOT).as_posix().encode() + b"\0" + path.read_bytes() + b"\0")
    return h.hexdigest()[:16]


# numba's cache is keyed to each file's own timestamp, not to the files it calls into
# (a kernel compiled against an older massmatrix.py is reused after that file changed):
# a cache folder per content of model/ keeps every number here from stale machine code
os.environ.setdefault("NUMBA_CACHE_DIR", str(ROOT / "build" / "numba-cache" / _model_digest()))
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

import numpy as np  # noqa: E402

import model  # noqa: E402
from model.compiled import entry_point  # noqa: E402
from model.integrators.rk4 import rk4_loop  # noqa: E402
from model.integrators.verlet import verlet_loop  # noqa: E402
from model.kernels import evaluate  # noqa: E402
from model.stability import omega_max  # noqa: E402

SCENE = ROOT / "scenes" / "two_link.toml"
PYTHON = sys.executable
DISCRETISATIONS = {
    "paper": {"bending": "paper", "mass_matrix": "consistent", "axial": "chord"},
    "default": {},  # five_point, hermite, stretch
}
TIP = ("beam2.tip.x", "beam2.tip.y")
TARGET_US = {8: 1.5, 32: 2.7}  # 1.5x and ~1.5x a prototype's 1.0 and 1.8 us
TOLERANCES = (1e-3, 1e-4, 1e-5)
#: the clock of whole runs (fmu, exudyn): CPU time of this thread. Everything measured
#: runs in it (numba code, the FMU's Python through pythonfmu, Exudyn's C++ with one
#: thread), and on a loaded machine it leaves out the time spent waiting for a core
CLOCK = time.thread_time


# -- helpers ----------------------------------------------------------------------
class Table:
    """Rows (part, quantity, value, unit, note), printed at the end."""

    def __init__(self):
        self.rows = []

    def add(self, part, quantity, value, unit="", note=""):
        self.rows.append((part, quantity, value, unit, note))
        print(f"  [{part}] {quantity}: {fmt(value)} {unit} {note}".rstrip(), flush=True)

    def render(self):
        w0 = max(len(r[0]) for r in self.rows)
        w1 = max(len(r[1]) for r in self.rows)
        w2 = max(len(fmt(r[2])) for r in self.rows)
        w3 = max(len(r[3]) for r in self.rows)
        lines = [f"{'part':<{w0}}  {'quantity':<{w1}}  {'value':>{w2}}  {'unit':<{w3}}  note",
                 "-" * (w0 + w1 + w2 + w3 + 12)]
        for part, q, v, unit, note in self.rows:
            lines.append(f"{part:<{w0}}  {q:<{w1}}  {fmt(v):>{w2}}  {unit:<{w3}}  {note}".rstrip())
        return "\n".join(lines)


def fmt(v):
    if isinstance(v, str):
        return v
    if v is None:
        return "-"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if v == 0 or not math.isfinite(v):
        return str(v)
    a = abs(v)
    if a >= 1e5 or a < 1e-3:
        return f"{v:.3g}"
    return f"{v:.4g}" if a < 100 else f"{v:.0f}"


def best_of(fn, repeats):
    """min wall time of fn() over repeats, and the last result."""
    best, out = math.inf, None
    for _ in range(repeats):
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
    return best, out


def best_cpu_of(fn, repeats):
    """min CPU time of this thread in fn() over repeats (and min wall time), and the
    last result: on a loaded machine the thread's CPU time leaves out the time it
    waits for a core, so single-thread compute costs come out far less noisy."""
    best_cpu = best_wall = math.inf
    out = None
    for _ in range(repeats):
        w, c = time.perf_counter(), time.thread_time()
        out = fn()
        best_cpu = min(best_cpu, time.thread_time() - c)
        best_wall = min(best_wall, time.perf_counter() - w)
    return best_cpu, best_wall, out


def load(elements=None, disc="default", **overrides):
    ov = dict(DISCRETISATIONS[disc])
    if elements is not None:
        ov.update({"beam1.elements": elements, "beam2.elements": elements})
    ov.update(overrides)
    return model.assemble(model.load_scene(SCENE, overrides=ov))


def rk4_limit(m):
    """Largest stable RK4 step at the initial state (2.828 / omega_max)."""
    work, state = m.new_work(), m.initial_state()
    return 2.828 / omega_max(m, work, state)


def tip_error(t, tip, ref):
    """max |tip - tip_ref| over the samples of t (times on the reference's 1e-3 grid)."""
    idx = np.rint((t - ref["t"][0]) / 1e-3).astype(int)
    ok = (idx >= 0) & (idx < len(ref["t"])) & np.isclose(ref["t"][np.clip(idx, 0, len(ref["t"]) - 1)], t, atol=1e-9)
    if np.count_nonzero(ok) < 0.9 * len(t) or len(t) < 2:
        raise ValueError("samples off the reference grid")
    return float(np.max(np.hypot(*(tip[ok] - ref["tip"][idx[ok]]).T)))


# -- eval: one evaluation in the compiled loops -------------------------------------
def loop_cost(m, loop_fn, dt, target_seconds=0.05, repeats=7):
    """Seconds per step of a compiled loop (best of repeats), and the steps per call."""
    sim = model.Simulation(m, "rk4", dt)
    A, W, u = m.arrays, sim.work, sim.u
    y = sim.state
    loop = entry_point(loop_fn, A, W, y, 1, 1.0, u)
    t = time.perf_counter()
    loop(A, W, y, 100, dt, u)
    per = max((time.perf_counter() - t) / 100, 1e-8)
    n = max(50, int(target_seconds / per))
    y0 = y.copy()

    def once():
        y[:] = y0
        return loop(A, W, y, n, dt, u)

    cpu, wall, status = best_cpu_of(once, repeats)
    if status != 0:
        raise RuntimeError("the benchmark loop diverged")
    return cpu / n, wall / n


def python_evaluate_cost(m, repeats=7, n=20000):
    """Seconds per kernels.evaluate called from Python through its compiled entry point."""
    sim = model.Simulation(m, "rk4", 1e-4)
    A, W, y, u = m.arrays, sim.work, sim.state, sim.u
    q, v, phi = y[m.slice_q].copy(), y[m.slice_v].copy(), y[m.slice_phi].copy()
    ev = entry_point(evaluate, A, W, 0.0, q, v, u, phi, False)

    def once():
        for _ in range(n):
            ev(A, W, 0.0, q, v, u, phi, False)

    cpu, _, _ = best_cpu_of(once, repeats)
    return cpu / n


def part_eval(table, quick):
    repeats = 3 if quick else 15
    out = {}
    for el in (8, 32):
        for disc in DISCRETISATIONS:
            m = load(el, disc)
            dt = 0.5 * rk4_limit(m)
            rk4, rk4_wall = loop_cost(m, rk4_loop, dt, repeats=repeats)
            verlet, _ = loop_cost(m, verlet_loop, 0.7 * dt, repeats=repeats)
            py = python_evaluate_cost(m, repeats=repeats, n=5000 if quick else 20000)
            us = rk4 / 4 * 1e6
            out[(el, disc)] = us
            target = TARGET_US[el]
            table.add("eval", f"RK4 loop, {el} el/beam, {disc}", us, "us/eval",
                      f"target <= {target} ({'met' if us <= target else 'MISSED'}); "
                      f"wall {rk4_wall / 4 * 1e6:.3g}")
            table.add("eval", f"Verlet loop, {el} el/beam, {disc}", verlet * 1e6, "us/eval")
            table.add("eval", f"evaluate() from Python, {el} el/beam, {disc}", py * 1e6,
                      "us/call", "one call through the entry point")
    return out


# -- scaling ------------------------------------------------------------------------
SCALING_ELEMENTS = (4, 8, 16, 32, 64, 128, 256)


def part_scaling(table, quick, plot_path):
    elements = (4, 8, 16, 32, 64) if quick else SCALING_ELEMENTS
    repeats = 3 if quick else 9
    finest = load(elements[-1])
    dt_fixed = 0.9 * rk4_limit(finest)
    results = {}
    for disc in DISCRETISATIONS:
        rows = []
        for el in elements:
            m = load(el, disc)
            per_step, _ = loop_cost(m, rk4_loop, dt_fixed, target_seconds=0.05, repeats=repeats)
            own_dt = 0.9 * rk4_limit(m)
            nodes = m.arrays.n_nodes
            rows.append((el, nodes, per_step / 4, per_step / dt_fixed, per_step / own_dt, own_dt))
            table.add("scaling", f"{disc}, {el} el/beam ({nodes} nodes)", per_step / 4 * 1e6,
                      "us/eval", f"{per_step / dt_fixed:.3g} s per simulated s at dt "
                      f"{dt_fixed:.3g}; {per_step / own_dt:.3g} s at its own dt {own_dt:.3g}")
        results[disc] = rows
    for disc, rows in results.items():
        nodes = np.array([r[1] for r in rows], float)
        cost = np.array([r[3] for r in rows])
        slope = np.polyfit(np.log(nodes[1:]), np.log(cost[1:]), 1)[0]
        per_node = cost[-1] / nodes[-1]
        table.add("scaling", f"{disc}: log-log slope of cost vs nodes ({int(nodes[1])}-"
                  f"{int(nodes[-1])})", slope, "", "1 = linear")
        table.add("scaling", f"{disc}: cost per node per simulated s (finest)", per_node * 1e3,
                  "ms", f"at dt {dt_fixed:.3g} s")
    if plot_path:
        write_scaling_plot(results, dt_fixed, plot_path)
        table.add("scaling", "plot", str(Path(plot_path).resolve().relative_to(ROOT))
                  if Path(plot_path).resolve().is_relative_to(ROOT) else str(plot_path))
    return results, dt_fixed


def write_scaling_plot(results, dt_fixed, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    for disc, marker, colour in zip(results, "os", ("C0", "C1")):
        rows = results[disc]
        nodes = np.array([r[1] for r in rows], float)
        ax.loglog(nodes, [r[3] for r in rows], marker + "-", color=colour,
                  label=f"{disc}: fixed step {dt_fixed:.2g} s")
        ax.loglog(nodes, [r[4] for r in rows], marker + ":", color=colour, alpha=0.6,
                  label=f"{disc}: each mesh at its own stable step (~nodes^3)")
    rows = results["default"]
    nodes = np.array([r[1] for r in rows], float)
    ref = rows[-1][3] * nodes / nodes[-1]
    ax.loglog(nodes, ref, "k--", lw=1, label="proportional to nodes")
    ax.set_xlabel("nodes (two beams, 4 to 256 elements per beam)")
    ax.set_ylabel("CPU time per simulated second [s]")
    ax.set_title("two_link, RK4 compiled loop")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)


# -- fmu ----------------------------------------------------------------------------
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
    if fmu is None:
        fmu = workdir / "two_link.fmu"
        subprocess.run([PYTHON, str(ROOT / "build_fmu.py"), str(SCENE), "-o", str(fmu)],
                       check=True, capture_output=True, text=True)
    n_out = len(model.Simulation(load()).output_names)
    src = workdir / "trivial_src"
    src.mkdir(exist_ok=True)
    (src / "trivial.py").write_text(TRIVIAL_SLAVE.format(n_out=n_out))
    from pythonfmu.builder import FmuBuilder
    trivial = FmuBuilder.build_FMU(src / "trivial.py", dest=workdir)
    return Path(fmu), Path(trivial)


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


def part_fmu(table, quick, fmu_path, workdir):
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


# -- compile ------------------------------------------------------------------------
COMPILE_PROBE = r'''
import json, sys, time
t0 = time.perf_counter()
import model
t1 = time.perf_counter()
m = model.assemble(model.load_scene(sys.argv[1]))
sim = model.Simulation(m)
sim.advance(1e-3)
t2 = time.perf_counter()
print(json.dumps({"import": t1 - t0, "first": t2 - t1}))
'''

FMU_PROBE = r'''
import json, sys, time
t0 = time.perf_counter()
import fmpy
from fmpy.fmi2 import FMU2Slave
md = fmpy.read_model_description(sys.argv[1])
d = fmpy.extract(sys.argv[1])
t1 = time.perf_counter()
s = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier,
              instanceName="probe")
s.instantiate()
s.setupExperiment(startTime=0.0)
s.enterInitializationMode()
s.exitInitializationMode()
s.doStep(currentCommunicationPoint=0.0, communicationStepSize=1e-3)
t2 = time.perf_counter()
print(json.dumps({"import": t1 - t0, "first": t2 - t1}), flush=True)
import os
os._exit(0)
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


def part_compile(table, quick, fmu_path, workdir):
    workdir = Path(workdir)
    repeats = 1 if quick else 2
    env0 = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "XDG_CACHE_HOME")}
    cold, warm = _cold_and_warm(COMPILE_PROBE, [str(SCENE)], env0, "NUMBA_CACHE_DIR",
                                workdir / "numba_cache", repeats)
    pick = lambda runs, k: min(x[k] for x in runs)  # noqa: E731
    table.add("compile", "import model", pick(warm, "import"), "s", "warm cache")
    table.add("compile", "first Simulation + advance, cold numba cache", pick(cold, "first"), "s",
              "fresh NUMBA_CACHE_DIR: compiles every kernel")
    table.add("compile", "first Simulation + advance, warm numba cache", pick(warm, "first"), "s",
              "kernels loaded from the cache")
    fmu = Path(fmu_path) if fmu_path else workdir / "two_link.fmu"
    if not fmu.exists():
        build_fmus(workdir, None)
    fcold, fwarm = _cold_and_warm(FMU_PROBE, [str(fmu)], env0, "XDG_CACHE_HOME", workdir / "xdg",
                                  repeats)
    table.add("compile", "FMU: first instance to first doStep, cold cache", pick(fcold, "first"),
              "s", "fresh XDG_CACHE_HOME: model copied, compiled")
    table.add("compile", "FMU: first instance to first doStep, warm cache", pick(fwarm, "first"),
              "s", "a new process, the cached compiled model")
    return {"cold": cold, "warm": warm, "fmu_cold": fcold, "fmu_warm": fwarm}


# -- exudyn: equal accuracy ---------------------------------------------------------
def reference(cache_dir, quick):
    """The converged reference: default discretisation, 64 el/beam, RK4 at half the
    stability limit; plus the runs that show it converged. Cached in cache_dir."""
    cache_dir = Path(cache_dir)
    cache_dir.mkdir(parents=True, exist_ok=True)
    runs = {}
    specs = [("ref", 64, 0.5), ("ref_dt2", 64, 0.25), ("el32", 32, 0.5), ("el16", 16, 0.5)]
    for key, el, frac in specs:
        path = cache_dir / f"reference_{el}_{frac}.npz"
        if not path.exists():
            m = load(el)
            dt = frac * rk4_limit(m)
            t0 = time.perf_counter()
            t, y, sim = model.simulate(m, 2.0, "rk4", dt, 1e-3)
            wall = time.perf_counter() - t0
            i = [sim.output_index[n] for n in TIP]
            np.savez(path, t=t, tip=y[:, i], dt=dt, wall=wall)
        runs[key] = dict(np.load(path))
    return runs


def exudyn_available():
    try:
        import exudyn  # noqa: F401
        return True
    except ImportError:
        return False


def ours_candidates(quick):
    """Settings of ours to try: dicts of discretisation, method, elements per beam and
    step: ``factor`` x the automatic step (explicit methods: 0.9 x the stability
    limit) or a fixed ``dt`` (implicit genalpha), plus solver options. Methods that
    this checkout does not have are skipped."""
    from model.integrators import METHODS
    els = (2, 3, 4, 6, 8, 12, 16) if quick else (2, 3, 4, 5, 6, 8, 10, 12, 16, 24, 32)
    out = []
    for disc in DISCRETISATIONS:
        for el in els:
            out.append(dict(disc=disc, method="rk4", el=el, factor=1.0))
            for f in (1.0, 0.5, 0.25):
                out.append(dict(disc=disc, method="verlet", el=el, factor=f))
            if "dopri5" in METHODS:
                for rtol in (1e-6, 1e-8):
                    out.append(dict(disc=disc, method="dopri5", el=el, factor=0.0,
                                    options=dict(rtol=rtol, atol=rtol)))
            if "genalpha" in METHODS and disc == "default":
                for dt in (1e-3, 5e-4, 2.5e-4, 1.25e-4, 6.25e-5):
                    for rho in (0.9, 0.6):
                        out.append(dict(disc=disc, method="genalpha", el=el, dt=dt,
                                        options=dict(rho_inf=rho)))
    return out


def describe(c):
    opts = ", ".join(f"{k} {v:g}" for k, v in c.get("options", {}).items())
    return (f"{c['disc']}, {c['method']}, {c['el']} el, dt {c['dt_used']:.3g}"
            + (f", {opts}" if opts else ""))


def run_ours(c, t_end=2.0):
    """Run candidate c directly (assemble + simulate, 1e-3 s sampling): (t, tip, wall, dt)."""
    options = c.get("options", {})
    t0 = CLOCK()
    m = load(c["el"], c["disc"])
    if "dt" in c:
        dt = c["dt"]
    elif c["factor"] == 0.0:
        dt = 0.0
    else:
        sim = model.Simulation(m, c["method"], 0.0, **options)  # the automatic step
        dt = c["factor"] * sim.integrator.dt
    t, y, sim = model.simulate(m, t_end, c["method"], dt, 1e-3, **options)
    wall = CLOCK() - t0
    i = [sim.output_index[n] for n in TIP]
    return t, y[:, i], wall, dt


def run_ours_fmu(fmu, c, t_end=2.0):
    import fmpy
    start = {"beam1.elements": c["el"], "beam2.elements": c["el"], "solver.method": c["method"],
             "solver.dt": c["dt_used"], **DISCRETISATIONS[c["disc"]],
             **{f"solver.{k}": v for k, v in c.get("options", {}).items()}}
    t0 = CLOCK()
    res = fmpy.simulate_fmu(str(fmu), stop_time=t_end, output_interval=1e-3, start_values=start,
                            validate=False)
    wall = CLOCK() - t0
    return res["time"], np.column_stack([res[n] for n in TIP]), wall


def exudyn_series(quick):
    """Exudyn settings, in series of increasing steps per (solver, reduced, elements).
    Only reduced integration (``useReducedOrderIntegration=1``): in a survey it gave
    the same tip errors as full integration at 1.1-2x less cost."""
    els = (2, 4, 8, 16) if quick else (2, 3, 4, 6, 8, 12, 16, 24)
    steps = (250, 500, 1000, 2000, 4000, 8000, 16000, 32000)
    solvers = (("trap2", None), ("ga", 0.9)) if not quick else (("trap2", None),)
    for solver, rho in solvers:
        for reduced in (True,):
            for el in els:
                yield (solver, rho, reduced, el), steps


def part_exudyn(table, quick, fmu_path, workdir, cache_dir):
    import exudyn_two_link as ex

    refs = reference(cache_dir, quick)
    ref = refs["ref"]
    table.add("exudyn", "reference: ours default, 64 el/beam, RK4 dt", float(ref["dt"]), "s",
              f"computed in {float(ref['wall']):.1f} s")
    d_dt = tip_error(refs["ref_dt2"]["t"], refs["ref_dt2"]["tip"], ref)
    d32 = tip_error(refs["el32"]["t"], refs["el32"]["tip"], ref)
    d16 = tip_error(refs["el16"]["t"], refs["el16"]["tip"], ref)
    rate = math.log2(d16 / d32) if d32 > 0 else float("nan")
    est = d32 / (2 ** rate - 1) if rate > 0 else float("nan")
    table.add("exudyn", "reference: change with dt/2", d_dt, "m", "time-step error of the reference")
    table.add("exudyn", "reference: 16 el and 32 el vs 64 el", f"{d16:.2g} / {d32:.2g}", "m",
              f"observed order {rate:.2f}; 64-el error estimate {est:.2g} m (Richardson)")

    # -- ours: every candidate once, sorted by wall time
    from model.integrators import METHODS
    for disc in DISCRETISATIONS:  # compile (or load) every method first: no JIT in the timings
        for method in METHODS:
            model.simulate(load(4, disc), 2e-3, method, 1e-4, 1e-3)
    ours = []
    done = set()  # series (all but the mesh) that already reached the finest tolerance
    for c in ours_candidates(quick):
        series = (c["disc"], c["method"], c.get("factor"), c.get("dt"),
                  tuple(sorted(c.get("options", {}).items())))
        if series in done or (c["disc"] == "paper" and c["el"] > 8):
            continue  # the paper's chord measure converges elsewhere (METHOD.md)
        try:
            t, tip, wall, dt = run_ours(c)
            err = tip_error(t, tip, ref)
        except Exception as exc:  # a divergence, a step the method refuses
            print(f"    ours {c}: {type(exc).__name__}: {str(exc)[:120]}", flush=True)
            continue
        ours.append(dict(c, dt_used=dt, wall=wall, err=err))
        if err < 0.5 * min(TOLERANCES):
            done.add(series)
        print(f"    ours {describe(ours[-1])}: err {err:.3g} m, {wall:.3f} s", flush=True)

    # -- exudyn: each series until its error stops improving
    exu_runs = []
    if exudyn_available():
        floor = {}
        budget = 3.0 if quick else 10.0  # CPU s per run
        for (solver, rho, reduced, el), steps in exudyn_series(quick):
            key = (solver, reduced)
            if floor.get(key, math.inf) < min(TOLERANCES) * 0.5:
                continue  # a coarser mesh of this series already reached the finest tolerance
            for n in steps:
                try:
                    t, tip, wall, setup = ex.run(el, n, solver, rho if rho else 0.9, reduced)
                    err = tip_error(t, tip, ref)
                except Exception as exc:  # Newton failure at a large step
                    print(f"    exudyn {solver} {el} el {n} steps: {exc}", flush=True)
                    continue
                exu_runs.append(dict(solver=solver, rho=rho, reduced=reduced, el=el, steps=n,
                                     wall=wall + setup, err=err))
                print(f"    exudyn {solver:5s} red={int(reduced)} {el:3d} el {n:6d} steps: "
                      f"err {err:.3g} m, {wall + setup:.3f} s", flush=True)
                # the error of the implicit steps falls unevenly (a plateau from 500 to 2000
                # steps, then second order): go on to the finest step unless the finest
                # tolerance is reached or a run costs more than the budget
                if err < min(TOLERANCES) * 0.5 or wall + setup > budget:
                    break
            best_err = min((r["err"] for r in exu_runs if (r["solver"], r["reduced"]) == key
                            and r["el"] == el), default=math.inf)
            floor[key] = min(floor.get(key, math.inf), best_err)
        # Exudyn's finest mesh against the reference
        fine_el = 16 if quick else 32
        fine_steps = 8000 if quick else 32000
        try:
            t, tip, wall, setup = ex.run(fine_el, fine_steps, "trap2")
            fine_err = tip_error(t, tip, ref)
            table.add("exudyn", f"Exudyn finest ({fine_el} el, {fine_steps} steps, trap2) vs "
                      "reference", fine_err, "m", f"{wall + setup:.1f} s")
        except ValueError as exc:  # TODO: sensor samples of some runs miss the 1e-3 grid
            table.add("exudyn", f"Exudyn finest ({fine_el} el, {fine_steps} steps)", "n/a", "",
                      str(exc))
    else:
        table.add("exudyn", "Exudyn", "not installed", "", "pip install exudyn")

    # -- cheapest per tolerance, then re-timed, interleaved
    fmu = Path(fmu_path) if fmu_path else Path(workdir) / "two_link.fmu"
    if not fmu.exists():
        build_fmus(workdir, None)
    repeats = 2 if quick else 5
    summary = []
    for tol in TOLERANCES:
        ok_ours = [r for r in ours if r["err"] <= tol]
        ok_exu = [r for r in exu_runs if r["err"] <= tol]
        if not ok_ours:
            table.add("exudyn", f"tol {tol:g}: ours", "not reached")
            continue
        # the two cheapest of each code in the search, re-timed interleaved: best of repeats
        cand_o = sorted(ok_ours, key=lambda r: r["wall"])[:2]
        cand_e = sorted(ok_exu, key=lambda r: r["wall"])[:2]
        t_co = [math.inf] * len(cand_o)
        t_ce = [math.inf] * len(cand_e)
        for _ in range(repeats):
            for k, c in enumerate(cand_o):
                t_co[k] = min(t_co[k], run_ours(c)[2])
            for k, c in enumerate(cand_e):
                t_ce[k] = min(t_ce[k], sum(ex.run(c["el"], c["steps"], c["solver"],
                                                  c["rho"] or 0.9, c["reduced"])[2:]))
        k = int(np.argmin(t_co))
        o, t_o = cand_o[k], t_co[k]
        e, t_e = (cand_e[int(np.argmin(t_ce))], min(t_ce)) if cand_e else (None, math.inf)
        t_f = min(run_ours_fmu(fmu, o)[2] for _ in range(repeats))
        table.add("exudyn", f"tol {tol:g}: ours cheapest", describe(o), "", f"err {o['err']:.2g} m")
        table.add("exudyn", f"tol {tol:g}: ours direct per simulated s", t_o / 2, "s")
        table.add("exudyn", f"tol {tol:g}: ours via FMPy per simulated s", t_f / 2, "s")
        if e is None:
            table.add("exudyn", f"tol {tol:g}: Exudyn", "not reached" if exu_runs else "-")
            summary.append((tol, o, None, t_o, t_f, None))
            continue
        table.add("exudyn", f"tol {tol:g}: Exudyn cheapest", f"{e['solver']}"
                  f"{'' if e['rho'] is None else ' rho ' + str(e['rho'])}, "
                  f"{'reduced' if e['reduced'] else 'full'} integration, {e['el']} el, "
                  f"{e['steps']} steps", "", f"err {e['err']:.2g} m")
        table.add("exudyn", f"tol {tol:g}: Exudyn per simulated s", t_e / 2, "s")
        table.add("exudyn", f"tol {tol:g}: ratio ours direct / Exudyn", t_o / t_e, "",
                  f"goal < 1 ({'met' if t_o < t_e else 'MISSED'})")
        table.add("exudyn", f"tol {tol:g}: ratio ours FMPy / Exudyn", t_f / t_e, "",
                  f"goal < 1 ({'met' if t_f < t_e else 'MISSED'})")
        summary.append((tol, o, e, t_o, t_f, t_e))
    return {"ours": ours, "exudyn": exu_runs, "summary": summary}


# -- memory -------------------------------------------------------------------------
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


def part_memory(table, quick, fmu_path, workdir):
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
    fmu = Path(fmu_path) if fmu_path else Path(workdir) / "two_link.fmu"
    if not fmu.exists():
        build_fmus(workdir, None)
    n = 50 if quick else 200
    out = subprocess.run([PYTHON, "-c", RSS_PROBE, str(fmu), str(n)], capture_output=True,
                         text=True, check=True, cwd=str(ROOT))
    r = json.loads(out.stdout.strip().splitlines()[-1])
    marks = {int(k): v for k, v in r["marks"].items()}
    table.add("memory", f"FMU loop: RSS after 1 instance", marks[1] / 2 ** 20, "MiB",
              f"process with fmpy before: {r['base'] / 2 ** 20:.1f} MiB")
    table.add("memory", f"FMU loop: RSS after {n} instances", marks[n] / 2 ** 20, "MiB",
              f"peak (VmHWM) {r['peak'] / 2 ** 20:.1f} MiB")
    ten = marks.get(10, marks[1])
    table.add("memory", f"FMU loop: growth per instance (10 -> {n})",
              (marks[n] - ten) / max(n - 10, 1) / 1024, "KiB")
    return r


# -- main ---------------------------------------------------------------------------
PARTS = ("eval", "scaling", "fmu", "compile", "exudyn", "memory")


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true", help="fewer repeats, smaller meshes and searches")
    p.add_argument("--parts", default=",".join(PARTS), help=f"comma-separated: {','.join(PARTS)}")
    p.add_argument("--fmu", help="use this two_link FMU instead of building one")
    p.add_argument("--plot", default=str(ROOT / "docs" / "scaling.png"),
                   help="scaling plot ('' for none)")
    p.add_argument("--cache", default=str(ROOT / "build" / "benchmarks"),
                   help="where the reference trajectories are cached")
    p.add_argument("--json", help="also write the table as JSON")
    a = p.parse_args(argv)
    parts = [x.strip() for x in a.parts.split(",") if x.strip()]
    unknown = set(parts) - set(PARTS)
    if unknown:
        p.error(f"unknown part(s) {', '.join(sorted(unknown))}; parts: {', '.join(PARTS)}")
    table = Table()
    started = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="flexbeam_bench_") as work:
        if "eval" in parts:
            part_eval(table, a.quick)
        if "scaling" in parts:
            part_scaling(table, a.quick, a.plot)
        if "fmu" in parts:
            part_fmu(table, a.quick, a.fmu, work)
        if "compile" in parts:
            part_compile(table, a.quick, a.fmu, work)
        if "exudyn" in parts:
            part_exudyn(table, a.quick, a.fmu, work, a.cache)
        if "memory" in parts:
            part_memory(table, a.quick, a.fmu, work)
    print()
    print(f"flexbeam performance ({'quick' if a.quick else 'full'} run, "
          f"{time.perf_counter() - started:.0f} s; {os.cpu_count()} cores, load "
          f"{os.getloadavg()[0]:.2f}; numba {__import__('numba').__version__})")
    print(table.render())
    if a.json:
        Path(a.json).write_text(json.dumps([list(map(str, r)) for r in table.rows], indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
