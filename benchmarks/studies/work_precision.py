"""Speed against accuracy: method x step (or tolerance) x elements per beam.

For each scene (two_link, two_link_torque with a torque profile, spin_up at
Omega = 4 rad/s) every configuration is run once and compared with a converged
reference: the default discretisation at 64 elements per beam, RK4 at a
quarter of its stability limit (converged: 32 elements at the same step are
within ~1e-6 m of it on two_link, see the mesh table). The error of a run is the
largest distance of the tip trajectory (every output sample) from the
reference. It is split into

- time error: against the same mesh at a tiny step (RK4 at 1/16 of the limit),
- space error: the same-mesh tiny-step run against the reference.

Prints the tables, writes docs/work_precision.png (error vs wall time, one
curve per method: the cheapest run reaching each error), docs/mesh_convergence.png
(space error vs elements, paper vs default discretisation) and the "which
settings should I use" table. Wall times are single runs on a shared machine:
compare them within one run of this script.

    python benchmarks/studies/work_precision.py            # everything (~15 min on 2 cores)
    python benchmarks/studies/work_precision.py --quick    # two_link only, fewer points
"""
import argparse
import math
import time
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "lib"))  # _setup does the rest
import _setup  # noqa: E402,F401,I001  (the environment: before numpy loads BLAS)
from _results import recorded, results_option  # noqa: E402
import numpy as np  # noqa: E402

import model
from _models import limit
from _setup import ROOT
from model.run.integrators import METHODS
from model.scene.profiles import spin_up
from model.run.stability import omega_max

DOCS = ROOT / "docs"
PAPER = {"bending": "paper", "mass_matrix": "consistent"}


class Case:
    """A scene with its inputs, end time and the tip whose trajectory is compared."""

    def __init__(self, name, t_end, tip, signals=None):
        self.name, self.t_end, self.tip, self.signals = name, t_end, tip, signals
        self.scene = model.load_scene(ROOT / "scenes" / f"{name}.toml")

    def model(self, elements, **overrides):
        settings = {f"{b}.elements": elements for b in self.scene.beams}
        return model.assemble(model.load_scene(ROOT / "scenes" / f"{self.name}.toml",
                                               overrides={**settings, **overrides}))

    def run(self, m, method, dt, **options):
        start = time.perf_counter()
        t, rows, sim = model.simulate(m, self.t_end, method=method, dt=dt, interval=1e-3,
                                      signals=self.signals, **options)
        wall = time.perf_counter() - start
        o = sim.output_index
        path = rows[:, [o[f"{self.tip}.tip.x"], o[f"{self.tip}.tip.y"]]]
        return path, wall, sim


def cases(quick):
    times = np.arange(0.0, 2.0 + 1e-9, 1e-3)
    torque = model.InputSignals(times, {"joint1.torque": 20 * np.sin(3 * times),
                                        "joint2.torque": -8 * np.cos(5 * times)})
    spin_t = np.arange(0.0, 10.0 + 1e-9, 1e-3)
    a, r, acc = spin_up(spin_t, 4.0)
    spin = model.InputSignals(spin_t, {"joint1.angle": a, "joint1.rate": r,
                                       "joint1.acceleration": acc})
    out = [Case("two_link", 2.0, "beam2")]
    if not quick:
        out += [Case("two_link_torque", 2.0, "beam2", torque), Case("spin_up", 10.0, "beam1", spin)]
    return out


def distance(a, b):
    return float(np.max(np.linalg.norm(a - b, axis=1)))


def configurations(m, quick):
    """(method, dt, options, label) around the explicit stability limits of model m."""
    rk4, verlet = limit(m, "rk4"), limit(m, "verlet")
    fractions = (0.9, 0.3) if quick else (0.9, 0.5, 0.25, 0.1)
    configs = [("rk4", f * rk4, {}, f"{f:g} x limit") for f in fractions]
    configs += [("verlet", f * verlet, {}, f"{f:g} x limit") for f in fractions]
    tolerances = (1e-4, 1e-7) if quick else (1e-3, 1e-5, 1e-7, 1e-9)
    configs += [("dopri5", 0.0, {"rtol": tol, "atol": tol * 1e-3}, f"rtol {tol:g}")
                for tol in tolerances]
    if "genalpha" in METHODS:
        multiples = (3, 30) if quick else (1, 3, 10, 30, 100)
        configs += [("genalpha", k * rk4, {"rho_inf": 0.8}, f"{k} x RK4 limit")
                    for k in multiples]
    return configs


def warm_up(case, quick):
    """Compile (or load) every method's loop once, so that no timing includes it."""
    m = case.model(4)
    for method, dt, options, _ in configurations(m, quick):
        case.t_end, t_end = 2e-3, case.t_end
        try:
            case.run(m, method, dt, **options)
        finally:
            case.t_end = t_end


def sweep(case, meshes, quick):
    warm_up(case, quick)
    ref_model = case.model(64)
    ref_dt = 0.25 * limit(ref_model)
    reference, ref_wall, _ = case.run(ref_model, "rk4", ref_dt)
    print(f"\n== {case.name}: reference 64 elements, rk4 dt = {ref_dt:.3g} s "
          f"({ref_wall:.1f} s wall)")
    rows = []
    mesh_rows = []
    for n in meshes:
        for variant, overrides in (("default", {}), ("paper", PAPER)):
            m = case.model(n, **overrides)
            rk4 = limit(m)
            fine, _, _ = case.run(m, "rk4", rk4 / 16)
            space = distance(fine, reference)
            mesh_rows.append((variant, n, rk4, space))
            if variant != "default":
                continue
            for method, dt, options, label in configurations(m, quick):
                try:
                    path, wall, sim = case.run(m, method, dt, **options)
                except model.DivergenceError:
                    rows.append((method, n, label, dt, math.nan, math.nan, space, math.nan, 0))
                    continue
                rows.append((method, n, label, case.t_end / sim.steps, distance(path, reference),
                             distance(path, fine), space, wall, sim.evaluations))
    print("(dt: the mean internal step; outputs every 1 ms, so no step is longer)")
    print(f"{'method':9s} {'el':>3s} {'setting':16s} {'dt [s]':>9s} {'error [m]':>10s} "
          f"{'time err':>9s} {'space err':>9s} {'wall [s]':>8s} {'evals':>9s}")
    for method, n, label, dt, err, terr, serr, wall, evals in rows:
        print(f"{method:9s} {n:3d} {label:16s} {dt:9.3g} {err:10.3g} {terr:9.2g} {serr:9.2g} "
              f"{wall:8.3f} {evals:9d}")
    return rows, mesh_rows


def pareto(rows, method):
    """Per method: the cheapest wall time reaching each error (the lower-left front)."""
    points = sorted((wall, err) for m, _, _, _, err, _, _, wall, _ in rows
                    if m == method and np.isfinite(err))
    front, best = [], math.inf
    for wall, err in points:
        if err < best:
            front.append((wall, err))
            best = err
    return front


def settings_table(all_rows):
    print("\n== Which settings should I use (fastest run reaching the tip accuracy)")
    print(f"{'scene':16s} {'accuracy':>9s}  {'method':9s} {'elements':>8s} {'setting':16s} "
          f"{'dt [s]':>9s} {'wall [s]':>8s} {'evals':>9s}")
    for case_name, rows in all_rows.items():
        for target in (1e-2, 1e-3, 1e-4):
            ok = [r for r in rows if np.isfinite(r[4]) and r[4] <= target]
            if not ok:
                print(f"{case_name:16s} {target:9.0e}  none of the runs")
                continue
            method, n, label, dt, err, _, _, wall, evals = min(ok, key=lambda r: r[7])
            print(f"{case_name:16s} {target:9.0e}  {method:9s} {n:8d} {label:16s} {dt:9.3g} "
                  f"{wall:8.3f} {evals:9d}")


def stability_table(quick):
    """Measured largest stable step of the explicit methods against the estimate."""
    print("\n== Explicit stability limit on two_link: measured vs 2.83/omega_max (RK4), "
          "2/omega_max (Verlet)")
    print(f"{'elements':>8s} {'EA/EI':>8s} {'omega_max':>10s} {'rk4 est':>9s} {'rk4 meas':>9s} "
          f"{'verlet est':>10s} {'verlet meas':>11s}")
    case = Case("two_link", 0.3, "beam2")
    for n in ((4, 16) if quick else (2, 4, 8, 16, 32)):
        for ratio in ((2500,) if quick else (100, 2500, 1e5)):
            m = case.model(n, **{"beam1.EA": 1e3 * ratio, "beam2.EA": 1e3 * ratio})
            sim = model.Simulation(m)
            w = omega_max(m, sim.work, sim.state)
            est = {meth: METHODS[meth].stability_bound / w for meth in ("rk4", "verlet")}
            measured = {meth: measured_limit(case, m, meth, est[meth]) for meth in est}
            print(f"{n:8d} {ratio:8g} {w:10.4g} {est['rk4']:9.3g} {measured['rk4']:9.3g} "
                  f"{est['verlet']:10.3g} {measured['verlet']:11.3g}")


def measured_limit(case, m, method, estimate):
    """Bisection on the step between stable and diverging runs of 0.3 s."""
    lo, hi = 0.7 * estimate, 1.3 * estimate
    for _ in range(7):
        mid = 0.5 * (lo + hi)
        try:
            case.run(m, method, mid)
            lo = mid
        except model.DivergenceError:
            hi = mid
    return lo


def plots(all_rows, all_mesh):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    DOCS.mkdir(exist_ok=True)
    fig, axes = plt.subplots(1, len(all_rows), figsize=(5 * len(all_rows), 4.2), squeeze=False)
    for ax, (name, rows) in zip(axes[0], all_rows.items()):
        for method in METHODS:
            front = pareto(rows, method)
            if front:
                w, e = zip(*front)
                ax.loglog(w, e, "o-", label=method)
        ax.set(xlabel="wall time [s]", ylabel="max tip error [m]", title=name)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend()
    fig.tight_layout()
    fig.savefig(DOCS / "work_precision.png", dpi=110)
    fig, axes = plt.subplots(1, len(all_mesh), figsize=(5 * len(all_mesh), 4.2), squeeze=False)
    for ax, (name, mesh_rows) in zip(axes[0], all_mesh.items()):
        for variant in ("paper", "default"):
            pts = [(n, s) for v, n, _, s in mesh_rows if v == variant]
            n, s = zip(*pts)
            ax.loglog(n, s, "o-", label=variant)
        n = np.array(n, float)
        ax.loglog(n, s[0] * (n / n[0]) ** -2, "k:", lw=0.8, label="order 2")
        ax.loglog(n, s[0] * (n / n[0]) ** -4, "k--", lw=0.8, label="order 4")
        ax.set_xticks(n, [f"{int(k)}" for k in n])
        ax.minorticks_off()
        ax.set(xlabel="elements per beam", ylabel="space error of the tip [m]", title=name)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend()
    fig.tight_layout()
    fig.savefig(DOCS / "mesh_convergence.png", dpi=110)
    print(f"\nwrote {DOCS / 'work_precision.png'} and {DOCS / 'mesh_convergence.png'}")


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="two_link only, fewer points")
    results_option(parser, "work_precision")
    args = parser.parse_args()
    with recorded(args.results, "work_precision"):
        meshes = (4, 8, 16) if args.quick else (2, 4, 8, 16, 32)
        all_rows, all_mesh = {}, {}
        for case in cases(args.quick):
            rows, mesh_rows = sweep(case, meshes, args.quick)
            all_rows[case.name], all_mesh[case.name] = rows, mesh_rows
            print(f"\n-- {case.name}: space error of the tip (same mesh, tiny step) vs the reference")
            print(f"{'variant':8s} {'elements':>8s} {'rk4 limit [s]':>14s} {'space error [m]':>16s}")
            for variant, n, rk4, space in mesh_rows:
                print(f"{variant:8s} {n:8d} {rk4:14.3g} {space:16.3g}")
        settings_table(all_rows)
        stability_table(args.quick)
        plots(all_rows, all_mesh)


if __name__ == "__main__":
    main()
