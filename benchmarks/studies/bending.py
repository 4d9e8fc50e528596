"""The bending measures at small and large deflection: mesh convergence against an
independent reference, the elastica, the chord-frame validity bound, and the cost.

- reference: Exudyn's ANCF cable elements (benchmarks/studies/exudyn_two_link.py, trapezoidal
  rule) at 64 elements per beam for three cases of two_link: as shipped over 0.1 s
  (small deflection), and made soft (EI = 5 or 20 N m^2, EA = 2500 EI) and released
  from horizontal over 1 s (flexural tip displacement 0.31 and 0.12 m). Cached under
  results/bending/ (gitignored); its own convergence is printed: against 128 elements
  and against twice the time steps;
- convergence: beam2's tip path (largest distance over the run) and its flexural tip
  displacement against the reference, every bending measure at 8/16/32/64 elements per
  beam (dopri5, rtol 1e-9), with the observed orders;
- elastica: the static tip deflection and rotation of a clamped cantilever under its
  weight (q L^3 / EI) and under a tip force (P L^2 / EI), and the flexural tip
  displacement (the tip's distance from the clamp's tangent), relative errors against
  the boundary-value solution with the cantilever's own axial compliance
  (tests/support/elastica.py), at 8/16/32/64 elements, with the orders;
- bound: five_point at 32 elements on the heavy and tip-loaded cantilever: its tip
  error against the chord-frame deflection (largest |Y| / L), where it passes 1 %
  (model.run.simulation.CHORD_DEFLECTION_BOUND);
- cost: CPU time per evaluation inside the compiled RK4 segment, two_link at 8 and 32
  elements per beam, every measure relative to five_point (interleaved rounds, the
  best of each);
- self: the model's own successive differences (beam2's tip path and flexural
  displacement, 16 to 128 elements) on the soft EI = 5 case, as shipped (EA = 2500 EI)
  and with EA ten times higher: whether an order below the elastica's is the model's
  or the reference's, and how much of it the axial bars carry.

    python benchmarks/studies/bending.py [--parts reference,convergence,elastica,bound,cost,self]
                                 [--elements 8,16,32,64] [--measures ...]
"""
import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "lib"))  # _setup does the rest
import _setup  # noqa: E402,F401,I001  (the environment: before numpy loads BLAS)
from _results import named, recorded, results_option  # noqa: E402
import numpy as np

import model
from _models import limit, load
from _setup import CLOCK, ROOT

from support.elastica import EA, EI, L, cantilever, elastica, static_tip  # noqa: E402

SCENE = ROOT / "scenes" / "two_link.toml"
CACHE = ROOT / "results" / "bending"
MEASURES = ("paper", "five_point", "exact", "corotational")
ALL_PARTS = ("reference", "convergence", "elastica", "bound", "cost", "self")
DEFAULT_PARTS = "convergence,elastica,bound,cost"


def soft(EI):
    """two_link made soft (EA = 2500 EI) and released from horizontal."""
    return {"beam1.EI": EI, "beam2.EI": EI, "beam1.EA": 2500 * EI, "beam2.EA": 2500 * EI,
            "joint1.angle0": np.pi / 2, "joint2.angle0": 0.0}


#: name -> (description, duration [s], overrides of two_link, Exudyn's time steps at 64
#: elements and its Newton tolerance). The error of the trapezoidal rule falls at second
#: order; these steps keep it below 1e-6 m on the tip. Stiff as shipped (EA = 2.5e6 N),
#: the residual stalls near 1e-8 of its scale, above Exudyn's default tolerance: its
#: Newton iteration then fails and the step is cut down to 4e-7 s (165 s of CPU for
#: 0.1 s, off the 1e-3 s sampling grid); at 1e-5 it converges in about two iterations
#: a step at 64 and at 128 elements (1e-6: at 64 only).
CASES = {
    "small": ("two_link as shipped (small deflection), 0.1 s", 0.1, {}, 8000, 1e-5),
    "soft5": ("two_link, EI = 5, released from horizontal, 1 s", 1.0, soft(5.0), 64000, None),
    "soft20": ("two_link, EI = 20, released from horizontal, 1 s", 1.0, soft(20.0), 64000,
               None),
}


def exudyn_path(case, elements, steps, newton_rtol):
    """Exudyn's beam2 tip path and flexural displacement for a case, cached."""
    _, t_end, overrides, _, _ = CASES[case]
    path = CACHE / f"exudyn_{case}_{elements}_{steps}_{newton_rtol}.npz"
    if not path.exists():
        import exudyn_two_link as ex
        scene = model.load_scene(SCENE, overrides=overrides)
        beam = scene.beams["beam1"]
        joints = scene.joints
        # absolute angles from the downward vertical of the two beams
        a1 = joints["joint1"].angle0
        angles = (a1, a1 + joints["joint2"].angle0)
        t0 = CLOCK()
        t, tip, flex = ex.beam2_path(elements, steps, t_end, beam.EI, beam.EA, angles,
                                     newton_rtol=newton_rtol)
        if not np.allclose(t, np.arange(len(t)) * 1e-3, atol=1e-9):
            raise RuntimeError(f"Exudyn ({case}, {elements} el, {steps} steps) cut its steps: "
                               f"its samples are off the 1e-3 s grid")
        CACHE.mkdir(parents=True, exist_ok=True)
        np.savez(path, t=t, tip=tip, flex=flex, cpu=CLOCK() - t0)
    data = np.load(path)
    return data["t"], data["tip"], data["flex"]


def reference(case):
    """The reference (Exudyn at 64 elements), after printing how far it is from 128
    elements, from twice the time steps and from a tighter Newton tolerance."""
    steps, rtol = CASES[case][3:]
    t, tip, flex = exudyn_path(case, 64, steps, rtol)
    checks = [("128 elements", 128, steps, rtol), ("2x time steps", 64, 2 * steps, rtol)]
    if rtol is not None:
        checks.append(("a 10x tighter Newton tolerance", 64, steps, rtol / 10))
    for label, el, n, tol in checks:
        _, tip2, flex2 = exudyn_path(case, el, n, tol)
        print(f"  {case}: Exudyn 64 el, {steps} steps against {label}: tip "
              f"{np.max(np.linalg.norm(tip - tip2, axis=1)):.1e} m, flex.displacement "
              f"{np.max(np.abs(flex - flex2)):.1e} m", flush=True)
    return t, tip, flex


def run(case, bending, elements, **extra):
    """(times, beam2 tip path, beam2 flexural displacement, evaluations) of the model,
    with ``extra`` overrides on top of the case's."""
    _, t_end, overrides, _, _ = CASES[case]
    overrides = {**overrides, **extra}
    m = model.assemble(model.load_scene(SCENE, overrides={
        "beam1.elements": elements, "beam2.elements": elements, "bending": bending,
        **overrides}))
    t, rows, sim = model.simulate(m, t_end, method="dopri5", interval=1e-3, rtol=1e-9,
                                  atol=1e-12)
    o = sim.output_index
    return (t, rows[:, [o["beam2.tip.x"], o["beam2.tip.y"]]],
            rows[:, o["beam2.flex.displacement"]], sim.evaluations)


def order(previous, error):
    return f"{np.log2(previous / error):5.2f}" if previous else "     "


def convergence(cases, measures, meshes):
    for case in cases:
        t_ref, tip_ref, flex_ref = reference(case)
        print(f"\n{CASES[case][0]}: largest flexural tip displacement "
              f"{np.max(np.abs(flex_ref)):.4f} m; errors against Exudyn at 64 elements")
        print(f"{'bending':12s} {'el':>3s} | {'tip error':>9s} {'order':>5s} | "
              f"{'flex error':>10s} {'order':>5s} | evaluations")
        for b in measures:
            last = {}
            for n in meshes:
                t, tip, flex, evals = run(case, b, n)
                assert np.allclose(t, t_ref, atol=1e-9), "the samples differ from the reference's"
                tip_err = np.max(np.linalg.norm(tip - tip_ref, axis=1))
                flex_err = np.max(np.abs(flex - flex_ref))
                print(f"{b:12s} {n:3d} | {tip_err:9.2e} {order(last.get('tip'), tip_err)} | "
                      f"{flex_err:10.2e} {order(last.get('flex'), flex_err)} | {evals}",
                      flush=True)
                last = {"tip": tip_err, "flex": flex_err}


def elastica_table(measures, meshes):
    compliance = EI / (EA * L * L)
    print("\nelastica (axial compliance EI / (EA L^2) = "
          f"{compliance:g}): relative errors of tip deflection, tip rotation and "
          "flexural tip displacement")
    for kind in ("heavy", "tip"):
        for alpha in (1.0, 3.0, 10.0):
            d_ref, r_ref = elastica(alpha, kind, compliance)
            print(f"{kind} load, alpha = {alpha:g}: deflection/L {d_ref:.5f}, rotation "
                  f"{r_ref:.5f} rad")
            for b in measures:
                cells, last = [], {}
                for n in meshes:
                    d, r, _ = static_tip(cantilever(n, alpha, kind, b),
                                         tip_force=alpha if kind == "tip" else 0.0)
                    errs = {"d": abs(d / d_ref - 1), "r": abs(r / r_ref - 1),
                            "f": abs(-static_tip.flex / d_ref - 1)}
                    cells.append(f"{n:2d}: {errs['d']:.1e} {order(last.get('d'), errs['d'])} "
                                 f"{errs['r']:.1e} {errs['f']:.1e}")
                    last = errs
                print(f"  {b:12s} " + " | ".join(cells), flush=True)


def bound_table():
    print("\nfive_point at 32 elements: tip deflection error against the chord-frame "
          "deflection")
    print(f"{'load':5s} {'alpha':>5s} {'chord defl/L':>12s} {'tip err':>8s}")
    for kind in ("heavy", "tip"):
        for alpha in (0.5, 1.0, 2.0, 2.5, 2.75, 3.0, 4.0) if kind == "heavy" else \
                (0.5, 1.0, 1.5, 1.75, 2.0, 3.0):
            d, _, _ = static_tip(cantilever(32, alpha, kind, "five_point"),
                                 tip_force=alpha if kind == "tip" else 0.0)
            err = d / elastica(alpha, kind)[0] - 1
            print(f"{kind:5s} {alpha:5g} {static_tip.chord:12.4f} {err:+8.4f}", flush=True)


def cost_table(measures, rounds=15, evaluations=20000):
    """CPU time per evaluation in the compiled RK4 segment (two_link from rest), the
    best of interleaved rounds, relative to five_point."""
    sims = {}
    for el in (8, 32):
        for b in measures:
            m = load(el, "default", bending=b)
            dt = 0.5 * limit(m)
            sim = model.Simulation(m, "rk4", dt)
            sim.advance(10 * dt)  # compiled (or loaded from the cache) before any timing
            sims[(el, b)] = (sim, dt)
    best = {}
    for _ in range(rounds):
        for key, (sim, dt) in sims.items():
            sim.reset()
            start, t0 = sim.evaluations, time.thread_time()
            sim.advance(evaluations / 4 * dt)
            us = (time.thread_time() - t0) / (sim.evaluations - start) * 1e6
            best[key] = min(best.get(key, np.inf), us)
    print("\ncost per evaluation in the RK4 segment (us, best of "
          f"{rounds} interleaved rounds), relative to five_point")
    for el in (8, 32):
        base = best[(el, "five_point")]
        print(f"  {el:2d} el/beam: " + "  ".join(
            f"{b} {best[(el, b)]:.2f} ({best[(el, b)] / base:.2f})" for b in measures))


def self_convergence(measures, meshes=(16, 32, 64, 128)):
    print("\nsuccessive differences on two_link, EI = 5, released from horizontal, 1 s "
          "(tip path, flexural displacement; largest over the run)")
    for b in measures:
        for factor in (2500, 25000):
            ea = {"beam1.EA": factor * 5.0, "beam2.EA": factor * 5.0}
            paths = {n: run("soft5", b, n, **ea) for n in meshes}
            last = {}
            for a, c in zip(meshes[:-1], meshes[1:]):
                tip = np.max(np.linalg.norm(paths[a][1] - paths[c][1], axis=1))
                flex = np.max(np.abs(paths[a][2] - paths[c][2]))
                print(f"  {b:12s} EA = {factor} EI, {a:3d} to {c:3d} el: tip {tip:.2e} m "
                      f"{order(last.get('tip'), tip)}, flex {flex:.2e} m "
                      f"{order(last.get('flex'), flex)}", flush=True)
                last = {"tip": tip, "flex": flex}


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--parts", default=DEFAULT_PARTS)
    parser.add_argument("--cases", default=",".join(CASES))
    parser.add_argument("--measures", default=",".join(MEASURES))
    parser.add_argument("--elements", default="8,16,32,64")
    results_option(parser, "bending")
    a = parser.parse_args()
    parts, measures = a.parts.split(","), a.measures.split(",")
    with recorded(a.results, "bending" if a.parts == DEFAULT_PARTS else
                  named("bending", parts, ALL_PARTS)):
        meshes = [int(n) for n in a.elements.split(",")]
        cases = a.cases.split(",")
        if "reference" in parts:
            for case in cases:
                reference(case)
        if "convergence" in parts:
            convergence(cases, measures, meshes)
        if "elastica" in parts:
            elastica_table(measures, meshes)
        if "bound" in parts:
            bound_table()
        if "cost" in parts:
            cost_table(measures)
        if "self" in parts:
            self_convergence(measures)


if __name__ == "__main__":
    main()
