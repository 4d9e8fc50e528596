"""What the Model Exchange interface costs: a derivatives call in a C host against the
compiled evaluation, and FMPy's CVODE on the Model Exchange interface against the
co-simulation interface of the same FMU.

    python benchmarks/fmu/me_cost.py [--repeats N] [--fmu FMU]

On the two_link FMU (build_fmu.py writes both interfaces; or ``--fmu``):

- (a) a derivatives call in a C host (benchmarks/fmu/native/derivative_timer.c):
  fmi2SetTime, fmi2SetContinuousStates and fmi2GetDerivatives, as an integrator's
  stage does, per call;
- (b) the compiled work of that call: ``model.analysis.exchange.state_derivatives`` (take the
  states, one force evaluation with the mass solve) in a compiled loop, per call;
- (c) the same compiled call made from Python through its typed entry point, as the
  slave makes it: (c) - (b) is numba's call boundary (unboxing the model's, the work's
  and the segment's arrays), (a) - (c) what the runtime and the slave add around it;
- whole runs, 2 s with outputs every 1 ms, in ``fmpy.simulate_fmu``: Model Exchange
  with FMPy's CVODE at relative tolerances 1e-6 and 1e-8, against co-simulation as
  built (RK4) and with dopri5 at the same tolerances (``relative_tolerance``, which
  the FMU hands to dopri5); CPU seconds and each run's largest beam2 tip difference
  from co-simulation with dopri5 at 1e-10.

Times are the CPU time of the working thread, best of ``--repeats``, runs interleaved.
"""
import argparse
import math
import tempfile
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "lib"))  # _setup does the rest
import _setup  # noqa: E402,F401,I001  (the environment: before numpy loads BLAS)
from _results import recorded, results_option  # noqa: E402
import fmpy
import numpy as np
from numba import njit

import model
from _models import SCENE, two_link_fmu
from _setup import CLOCK
from model.physics.compiled import entry_point
from model.analysis.exchange import state_derivatives
from native_fmus import c_host_derivatives

T_END, H = 2.0, 1e-3
TIP = ("beam2.tip.x", "beam2.tip.y")
CALLS = 20_000


@njit(cache=False)
def _derivative_calls(A, W, y, S, x, dx, calls):
    """``calls`` derivative evaluations at x, its first entry moved every other call as
    the C host does."""
    x0 = x[0]
    nudge = 1e-12 * (x0 if x0 != 0.0 else 1.0)
    status = 0
    for k in range(calls):
        x[0] = x0 + nudge if k & 1 else x0
        status |= state_derivatives(A, W, y, S, x, dx)
    return status


def compiled_derivatives(repeats):
    """CPU seconds of one compiled derivatives call on two_link (best of ``repeats``): in
    a compiled loop, and from Python through its typed entry point."""
    sim = model.Simulation(model.assemble(model.load_scene(SCENE)))
    n = sim.n_continuous  # the continuous states (model.physics.layout.motion)
    x, dx = sim.state[:n].copy(), np.zeros(n)
    args = (sim.model.arrays, sim.work, sim.state, sim.record, x, dx)
    if _derivative_calls(*args, 10) != 0:
        raise RuntimeError("the compiled derivatives refused two_link's initial state")
    entry = entry_point(state_derivatives, *args)
    x0, nudge = x[0], 1e-12 * (x[0] if x[0] != 0.0 else 1.0)

    def from_python():
        for k in range(CALLS):
            x[0] = x0 + nudge if k & 1 else x0
            entry(*args)

    loop, python = math.inf, math.inf
    for _ in range(repeats):
        t = CLOCK()
        _derivative_calls(*args, CALLS)
        loop = min(loop, (CLOCK() - t) / CALLS)
        t = CLOCK()
        from_python()
        python = min(python, (CLOCK() - t) / CALLS)
    return loop, python


def whole_runs(fmu, repeats):
    """{label: (CPU seconds of simulate_fmu, its beam2 tip difference from the reference
    [m])}."""
    def run(fmi_type, rtol=None, **start):
        res = fmpy.simulate_fmu(str(fmu), fmi_type=fmi_type, stop_time=T_END,
                                output_interval=H, relative_tolerance=rtol,
                                start_values=start, validate=False)
        return np.column_stack([res[n] for n in TIP])

    runs = {"co-simulation, as built (rk4)": lambda: run("CoSimulation")}
    for rtol in (1e-6, 1e-8):
        runs[f"Model Exchange, FMPy CVODE, rtol {rtol:g}"] = (
            lambda r=rtol: run("ModelExchange", r))
        runs[f"co-simulation, dopri5, rtol {rtol:g}"] = (
            lambda r=rtol: run("CoSimulation", r, **{"solver.method": "dopri5"}))
    reference = run("CoSimulation", 1e-10, **{"solver.method": "dopri5"})
    tips = {label: fn() for label, fn in runs.items()}  # warm, and the differences
    best = {label: math.inf for label in runs}
    for _ in range(repeats):
        for label, fn in runs.items():
            t = CLOCK()
            fn()
            best[label] = min(best[label], CLOCK() - t)
    return {label: (best[label], float(np.max(np.hypot(*(tips[label] - reference).T))))
            for label in runs}


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--fmu", help="use this two_link FMU instead of building one")
    results_option(p, "me_cost")
    args = p.parse_args(argv)
    with recorded(args.results, "me_cost"):
        with tempfile.TemporaryDirectory(prefix="flexbeam_me_") as tmp:
            fmu = two_link_fmu(tmp, args.fmu)
            host = c_host_derivatives(tmp, fmu, CALLS, args.repeats)
            compiled, python = compiled_derivatives(args.repeats)
            runs = whole_runs(fmu, args.repeats)
        print(f"{'quantity':<58}  {'value':>9}  unit  note")
        print(f"{'(a) derivatives call, C host':<58}  {host * 1e6:>9.3g}  us    "
              f"SetTime + SetContinuousStates + GetDerivatives")
        print(f"{'(b) compiled derivatives':<58}  {compiled * 1e6:>9.3g}  us    "
              f"model.analysis.exchange.state_derivatives in a compiled loop")
        print(f"{'(c) compiled derivatives called from Python':<58}  {python * 1e6:>9.3g}  us    "
              f"its typed entry point, as the slave calls it")
        print(f"{'(c) - (b) numba call boundary':<58}  {(python - compiled) * 1e6:>9.3g}  us    "
              f"unboxing the arrays of the model, work and segment")
        print(f"{'(a) - (c) runtime and slave around the compiled call':<58}  "
              f"{(host - python) * 1e6:>9.3g}  us")
        print(f"{'(a) - (b) besides the evaluation, per derivatives call':<58}  "
              f"{(host - compiled) * 1e6:>9.3g}  us    goal <= 2")
        for label, (seconds, error) in runs.items():
            print(f"{'simulate_fmu 2 s, ' + label:<58}  {seconds * 1e3:>9.3g}  ms    "
                  f"tip difference {error:.2g} m from co-simulation, dopri5, rtol 1e-10")


if __name__ == "__main__":
    main()
