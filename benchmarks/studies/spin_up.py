"""The spin-up benchmark (Kane-Ryan-Banerjee 1987, Simo-Vu-Quoc 1986): a 10 m beam
(rho A = 1.2 kg/m, EA = 2.8e7 N, EI = 1.4e4 N m^2) clamped to a hub spun up to
Omega over T = 15 s, run to 20 s. The tip deflection in the hub frame
(perpendicular to the hub direction) is compared with an independent
geometrically exact code: minimum -0.400 m at t = 6.95 s for Omega = 4 rad/s.

Prints, per Omega, discretisation and elements per beam: the minimum
deflection, its time, the residual vibration after the spin-up (half the peak
to peak for t > 16 s), wall time and force evaluations; writes
docs/spin_up.png (deflection over time, the default discretisation at 16
elements, for each Omega).

    python benchmarks/studies/spin_up.py [--omegas 4,6,10] [--elements 4,8,16,32]
"""
import argparse
import time
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "lib"))  # _setup does the rest
import _setup  # noqa: E402,F401,I001  (the environment: before numpy loads BLAS)
from _results import recorded, results_option  # noqa: E402
import numpy as np  # noqa: E402

import model
from _setup import ROOT
from model.scene.profiles import spin_up

VARIANTS = {"default": {}, "paper": {"bending": "paper", "mass_matrix": "consistent"},
            "chord": {"axial": "chord"}}
DT_16 = 8e-5  # the scene's RK4 step at 16 elements; scaled with the element length


def run(omega, elements, overrides, t_end=20.0):
    m = model.assemble(model.load_scene(ROOT / "scenes" / "spin_up.toml", overrides={
        "beam1.elements": elements, "solver.dt": DT_16 * 16 / max(elements, 16), **overrides}))
    times = np.arange(0.0, t_end + 1e-9, 1e-3)
    angle, rate, acc = spin_up(times, omega)
    signals = model.InputSignals(times, {"joint1.angle": angle, "joint1.rate": rate,
                                         "joint1.acceleration": acc})
    start = time.perf_counter()
    t, rows, sim = model.simulate(m, t_end, interval=1e-3, signals=signals)
    wall = time.perf_counter() - start
    x, y = rows[:, sim.output_index["beam1.tip.x"]], rows[:, sim.output_index["beam1.tip.y"]]
    return t, -np.sin(angle) * x + np.cos(angle) * y, wall, sim.evaluations


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--omegas", default="4,6,10")
    parser.add_argument("--elements", default="4,8,16,32")
    results_option(parser, "spin_up")
    args = parser.parse_args()
    with recorded(args.results, "spin_up"):
        omegas = [float(w) for w in args.omegas.split(",")]
        meshes = [int(n) for n in args.elements.split(",")]
        curves = {}
        print(f"{'Omega':>5s} {'variant':8s} {'el':>3s} {'min defl [m]':>12s} {'at t [s]':>8s} "
              f"{'residual [m]':>12s} {'wall [s]':>8s} {'evals':>9s}")
        for omega in omegas:
            for variant, overrides in VARIANTS.items():
                for n in meshes:
                    t, d, wall, evals = run(omega, n, overrides)
                    k = int(np.argmin(d))
                    print(f"{omega:5g} {variant:8s} {n:3d} {d[k]:12.5f} {t[k]:8.3f} "
                          f"{np.ptp(d[t > 16]) / 2:12.5f} {wall:8.2f} {evals:9d}", flush=True)
                    if variant == "default" and n == 16:
                        curves[omega] = (t, d)
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        fig, ax = plt.subplots(figsize=(8, 4.5))
        for omega, (t, d) in curves.items():
            ax.plot(t, d, label=f"Omega = {omega:g} rad/s")
        ax.axhline(-0.400, color="k", lw=0.6, ls=":")
        ax.set(xlabel="time [s]", ylabel="tip deflection in the hub frame [m]",
               title="spin-up beam, 16 elements (dotted: -0.400 m, the reference minimum at 4 rad/s)")
        ax.legend()
        fig.tight_layout()
        (ROOT / "docs").mkdir(exist_ok=True)
        fig.savefig(ROOT / "docs" / "spin_up.png", dpi=110)
        print(f"wrote {ROOT / 'docs' / 'spin_up.png'}")


if __name__ == "__main__":
    main()
