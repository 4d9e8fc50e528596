"""The numbers behind the work limits: assembly time against elements per beam (the
element limit) and the cost of one internal step per method (solver.max_steps).

Prints, for two_link with n elements on each beam up to model.scene.limits.MAX_ELEMENTS
(the scene reader refuses more, so the curve stops at the limit): loading, assembly,
and building a Simulation (rk4; genalpha, whose Newton data is set up at binding); then the
wall time per internal step of each method on each shipped scene at its defaults
(verlet at its automatic step), and of rk4 on two_link against elements per beam.
Wall times are single runs on a shared machine.

    python benchmarks/performance/work_limits.py [--results]
"""
import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "lib"))  # _setup does the rest
import _setup  # noqa: E402,F401,I001  (the environment: before numpy loads BLAS)

import model  # noqa: E402
from _results import recorded, results_option  # noqa: E402
from _setup import ROOT  # noqa: E402
from model.assembly.network import Model  # noqa: E402

SCENES = ROOT / "scenes"


def load(scene, **overrides):
    return model.load_scene(SCENES / f"{scene}.toml", overrides=overrides)


def assembly_curve(counts=(256, 1024, 2048, 4096)):
    print("two_link, n elements per beam: load / assemble / Simulation(rk4) / "
          "Simulation(genalpha) [s]")
    model.Simulation(model.assemble(load("two_link", **{"solver.method": "genalpha"})))
    for n in counts:
        both = {"beam1.elements": n, "beam2.elements": n}
        t0 = time.perf_counter()
        scene = load("two_link", **both)
        t1 = time.perf_counter()
        m = Model(scene)
        t2 = time.perf_counter()
        model.Simulation(m)
        t3 = time.perf_counter()
        g = Model(load("two_link", **both, **{"solver.method": "genalpha"}))
        t4 = time.perf_counter()
        model.Simulation(g)
        implicit = f"{time.perf_counter() - t4:8.3f}"
        print(f"{n:7d} {t1 - t0:8.3f} {t2 - t1:8.3f} {t3 - t2:8.3f} {implicit}", flush=True)


def per_step(sim, duration):
    sim.advance(sim.time + duration / 20)  # compiled, warmed up
    steps = sim.steps
    start = time.perf_counter()
    sim.advance(sim.time + duration)
    return (time.perf_counter() - start) / (sim.steps - steps)


def step_costs():
    print("\nwall time per internal step [us], shipped scenes at their defaults")
    for path in sorted(SCENES.glob("*.toml")):
        name = path.stem
        row = []
        for method in ("rk4", "verlet", "genalpha", "dopri5"):
            overrides = {"solver.method": method, **({"solver.dt": 0.0} if method == "verlet"
                                                     else {})}
            try:
                sim = model.Simulation(model.assemble(load(name, **overrides)))
                row.append(f"{method} {per_step(sim, 0.2) * 1e6:6.2f}")
            except model.DivergenceError:  # dopri5 on spin_up at rest (no motion to track)
                row.append(f"{method}    n/a")
        print(f"{name:16s} " + "  ".join(row), flush=True)
    print("\nrk4 on two_link, wall time per internal step against elements per beam [us]")
    for n in (8, 64, 512, 4096):
        sim = model.Simulation(model.assemble(load(
            "two_link", **{"beam1.elements": n, "beam2.elements": n, "solver.dt": 1e-12})))
        print(f"{n:5d} {per_step(sim, 1e-9) * 1e6:9.1f}", flush=True)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    results_option(parser, "work_limits")
    args = parser.parse_args()
    with recorded(args.results, "work_limits"):
        assembly_curve()
        step_costs()


if __name__ == "__main__":
    main()
