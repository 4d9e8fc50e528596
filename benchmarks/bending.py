"""The bending measures at small and large deflection: mesh convergence, the
elastica, and the chord-frame validity bound.

- convergence: two_link's beam2 tip path (largest distance over the run) and flexural
  tip displacement at 16/32/64 elements per beam, for bending = "exact" and the
  default five_point, against both at 128 elements (dopri5, rtol 1e-9): the scene
  itself over 0.1 s (small deflection), and made soft (EI = 5, EA = 2500 EI) and
  released from horizontal over 1 s (large deflection);
- elastica: the static tip deflection and rotation of a clamped cantilever under
  its weight (q L^3 / EI) and under a tip force (P L^2 / EI), relative error against
  the boundary-value solution (tests/elastica.py), at 16 and 32 elements;
- bound: five_point at 32 elements on the heavy and tip-loaded cantilever: its tip
  error against the chord-frame deflection (largest |Y| / L), where it passes 1 %
  (model.simulation.CHORD_DEFLECTION_BOUND).

    python benchmarks/bending.py [--parts convergence,elastica,bound]
"""
import argparse
import sys

import _setup  # noqa: F401,I001  (the environment: before numpy loads BLAS)
import numpy as np

import model
from _setup import ROOT

sys.path.insert(0, str(ROOT / "tests"))
from elastica import cantilever, elastica, static_tip  # noqa: E402

SCENE = ROOT / "scenes" / "two_link.toml"
LARGE = {"beam1.EI": 5.0, "beam2.EI": 5.0, "beam1.EA": 12500.0, "beam2.EA": 12500.0,
         "joint1.angle0": np.pi / 2, "joint2.angle0": 0.0}
MEASURES = ("exact", "five_point")


def run(elements, bending, t_end, overrides):
    m = model.assemble(model.load_scene(SCENE, overrides={
        "beam1.elements": elements, "beam2.elements": elements, "bending": bending,
        **overrides}))
    t, rows, sim = model.simulate(m, t_end, method="dopri5", interval=1e-3, rtol=1e-9,
                                  atol=1e-12)
    o = sim.output_index
    return (rows[:, [o["beam2.tip.x"], o["beam2.tip.y"]]], rows[:, o["beam2.flex.displacement"]],
            sim.evaluations)


def convergence(name, t_end, overrides):
    refs = {b: run(128, b, t_end, overrides) for b in MEASURES}
    print(f"\n{name}: largest flexural tip displacement {np.max(np.abs(refs['exact'][1])):.4f} m; "
          f"the two references (128 el) {np.max(np.linalg.norm(refs['exact'][0] - refs['five_point'][0], axis=1)):.2e} m apart")
    print(f"{'bending':10s} {'el':>3s} | {'tip err vs exact128':>19s} {'order':>5s} "
          f"{'flex err':>9s} | {'tip err vs 5pt128':>17s} {'order':>5s} {'flex err':>9s} | evals")
    previous = {}
    for b in MEASURES:
        for n in (16, 32, 64):
            tip, flex, evals = run(n, b, t_end, overrides)
            cells = []
            for r, (rtip, rflex, _) in refs.items():
                err = np.max(np.linalg.norm(tip - rtip, axis=1))
                order = f"{np.log2(previous[(b, r)] / err):5.2f}" if (b, r) in previous else "     "
                previous[(b, r)] = err
                cells.append(f"{err:19.3e} {order} {np.max(np.abs(flex - rflex)):9.2e}")
            print(f"{b:10s} {n:3d} | {cells[0]} | {cells[1][2:]} | {evals}", flush=True)


def elastica_table():
    print(f"\nelastica, relative errors of tip deflection / tip rotation")
    print(f"{'load':5s} {'alpha':>5s} {'deflection/L':>12s} {'rotation':>8s} | "
          + " | ".join(f"{b} {n} el".ljust(19) for b in MEASURES for n in (16, 32)))
    for kind in ("heavy", "tip"):
        for alpha in (1.0, 3.0, 10.0):
            d_ref, r_ref = elastica(alpha, kind)
            cells = []
            for b in MEASURES:
                for n in (16, 32):
                    d, r, _ = static_tip(cantilever(n, alpha, kind, b),
                                         tip_force=alpha if kind == "tip" else 0.0)
                    cells.append(f"{d / d_ref - 1:+.2e} {r / r_ref - 1:+.2e}")
            print(f"{kind:5s} {alpha:5g} {d_ref:12.5f} {r_ref:8.5f} | " + " | ".join(cells),
                  flush=True)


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


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--parts", default="convergence,elastica,bound")
    parts = parser.parse_args().parts.split(",")
    if "elastica" in parts:
        elastica_table()
    if "bound" in parts:
        bound_table()
    if "convergence" in parts:
        convergence("small deflection (two_link, 0.1 s)", 0.1, {})
        convergence("large deflection (two_link, EI = 5, from horizontal, 1 s)", 1.0, LARGE)


if __name__ == "__main__":
    main()
