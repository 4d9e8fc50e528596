"""Conservation figures of the paper's example and of a free network, per integrator.

Prints, for two_link over 2 s (both discretisations): the largest relative
energy change, wall time (best of 3), steps and force evaluations; for a free,
spinning and vibrating network over 1 s: the linear and angular momentum drift;
and the rigid-limit distance of the beam2 tip (EI, EA x100) from the rigid
double pendulum over 1 s. The tests assert bounds on the same quantities.

    python benchmarks/studies/conservation.py [--results]
"""
import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "lib"))  # _setup does the rest
import _setup  # noqa: E402,F401,I001  (the environment: before numpy loads BLAS)
from _results import recorded, results_option  # noqa: E402
import numpy as np  # noqa: E402

import model
from _models import load
from _setup import ROOT
from support.diagnostics import momenta, rigid_double_pendulum, spin_and_shake

PAPER = {"bending": "paper", "mass_matrix": "consistent"}


def rigid_limit_distance(scale, dt):
    """Largest distance over 1 s of the beam2 tip of two_link, with EI and EA times
    ``scale``, from the rigid double pendulum of two uniform rods."""
    m = load(**{f"{b}.{k}": v * scale for b in ("beam1", "beam2")
                for k, v in (("EI", 1e3), ("EA", 2.5e6))})
    times, rows, sim = model.simulate(m, 1.0, dt=dt, interval=1e-3)
    x, y = rigid_double_pendulum(times, 0.0, np.radians(15.0))
    tip = rows[:, [sim.output_index[n] for n in ("beam2.tip.x", "beam2.tip.y")]]
    return float(np.max(np.hypot(tip[:, 0] - x, tip[:, 1] - y)))


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    results_option(parser, "conservation")
    args = parser.parse_args()
    with recorded(args.results, "conservation"):
        print("two_link, 2 s: max |E - E0| / E0")
        for method, dt in (("rk4", 2.5e-4), ("verlet", 1e-4), ("dopri5", None), ("genalpha", 2.5e-4)):
            for variant, overrides in (("default", {}), ("paper", PAPER)):
                m = load(**overrides)
                kw = {} if dt is None else {"dt": dt}
                model.simulate(m, 0.01, method=method, **kw)  # compiled code loaded
                best = np.inf
                for _ in range(3):
                    start = time.perf_counter()
                    t, rows, sim = model.simulate(m, 2.0, method=method, **kw)
                    best = min(best, time.perf_counter() - start)
                E = rows[:, sim.output_index["energy.total"]]
                print(f"  {method:8s} {variant:7s} dt {sim.integrator.dt:<9.3g} "
                      f"{np.max(np.abs(E - E[0])) / E[0]:.2e}  wall {best * 1e3:6.1f} ms  "
                      f"steps {sim.steps:6d}  evaluations {sim.evaluations}")
        print("free network, 1 s: momentum drift")
        for method, dt in (("verlet", 2e-4), ("rk4", 5e-5)):
            m = load(scene=ROOT / "scenes" / "free_network.toml")
            sim = model.Simulation(m, method=method, dt=dt)
            spin_and_shake(m, sim)
            P0, L0 = momenta(m, sim.state)
            for k in range(1, 201):
                sim.advance(k * 5e-3)
            P, L = momenta(m, sim.state)
            print(f"  {method:8s} |dP| {np.max(np.abs(P - P0)):.1e} (|P| {np.linalg.norm(P0):.3g})"
                  f"  |dL|/|L| {abs(L - L0) / abs(L0):.1e}")
        print(f"rigid limit, 1 s: beam2 tip from the rigid double pendulum: EI, EA x100 "
              f"{rigid_limit_distance(100.0, 2.5e-5):.2e} m, the paper's beams "
              f"{rigid_limit_distance(1.0, 2.5e-4):.2e} m")


if __name__ == "__main__":
    main()
