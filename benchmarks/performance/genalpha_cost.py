"""genalpha's cost per step against Exudyn's trapezoidal rule on two_link, at equal
elements per beam and dt = 1 ms over 2 s (benchmarks/studies/exudyn_two_link.py drives Exudyn).

For each element count it prints, in one run (CPU time of this thread):

- ours direct: ``model.simulate`` with 1 ms outputs (a segment, and the Python around
  it, per step);
- ours compiled: the same 2000 steps as one segment (the compiled loop alone);
- Exudyn: ``SolveDynamic`` with the index-2 trapezoidal rule, its sensor every 1 ms;
- Newton iterations and Jacobians per 1000 steps of both, and the CPU ratios.

    python benchmarks/performance/genalpha_cost.py [--elements 2 4 8] [--repeat 3]
"""
import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "lib"))  # _setup does the rest
import _setup  # noqa: E402,F401,I001  (the environment: before numpy loads BLAS)
from _results import recorded, results_option  # noqa: E402
import numpy as np  # noqa: E402

import model
from _setup import CLOCK, ROOT

SCENES = ROOT / "scenes"

STEPS, DT = 2000, 1e-3


def two_link(elements):
    return model.assemble(model.load_scene(SCENES / "two_link.toml", overrides={
        "beam1.elements": elements, "beam2.elements": elements,
        "solver.method": "genalpha", "solver.dt": DT}))


def ours(elements, one_segment):
    """(CPU seconds, Newton iterations, Jacobians, steps, tip at the end)."""
    m = two_link(elements)
    sim = model.Simulation(m)
    start = CLOCK()
    if one_segment:
        sim.advance(STEPS * DT)
    else:
        for k in range(1, STEPS + 1):
            sim.advance(k * DT)
    cpu = CLOCK() - start
    g = sim.integrator
    tip = (sim.output("beam2.tip.x"), sim.output("beam2.tip.y"))
    return cpu, g.newton_iterations, g.jacobian_builds, g.steps_taken, tip


def exudyn(elements):
    import exudyn as exu
    import exudyn_two_link as ex
    SC, mbs, tip, sensor, _ = ex.build(elements)  # the last: the beam2 start sensor
    s = ex.settings(STEPS, "trap2")
    start = CLOCK()
    ok = exu.SolveDynamic(mbs, s, solverType=ex.solver_type("trap2"), storeSolver=True)
    cpu = CLOCK() - start
    if not ok:
        raise RuntimeError("Exudyn failed")
    it = mbs.sys["dynamicSolver"].it
    return cpu, it.newtonStepsCount, it.newtonJacobiCount, STEPS, \
        tuple(mbs.GetSensorStoredData(sensor)[-1, 1:3])


def best(run, repeat):
    runs = [run() for _ in range(repeat)]
    return min(runs, key=lambda r: r[0])


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--elements", type=int, nargs="+", default=[2, 4, 8])
    p.add_argument("--repeat", type=int, default=3)
    results_option(p, "genalpha_cost")
    a = p.parse_args()
    with recorded(a.results, "genalpha_cost"):
        for el in a.elements:
            ours(el, True)  # compile / load the cache
            rows = {"ours direct": best(lambda: ours(el, False), a.repeat),
                    "ours compiled": best(lambda: ours(el, True), a.repeat),
                    "Exudyn trap": best(lambda: exudyn(el), a.repeat)}
            ref = rows["Exudyn trap"][0] / STEPS
            print(f"-- two_link, {el} elements per beam, dt = 1 ms, 2 s")
            for name, (cpu, it, jac, steps, tip) in rows.items():
                us = 1e6 * cpu / steps
                print(f"  {name:14s} {us:7.1f} us/step ({us / (1e6 * ref):.2f} x Exudyn)  "
                      f"{1000 * it / steps:6.0f} Newton iterations and {1000 * jac / steps:5.1f} "
                      f"Jacobians per 1000 steps; tip {np.round(tip, 5)}")


if __name__ == "__main__":
    main()
