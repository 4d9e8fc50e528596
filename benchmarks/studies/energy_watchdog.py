"""The accuracy watchdog's margins: the largest energy balance residual relative to
the energy scale, per run, against solver.energy_tolerance.

Runs every shipped scene at its defaults (spin_up also with the Omega = 4 rad/s
spin-up), every row of the README's "which settings" table (the torque and spin
profiles of benchmarks/studies/work_precision.py), genalpha's numerical damping over
rho_inf, and the torque step that must warn (1e4 N.m on joint1 of
two_link_torque) at the default step and at 2.5e-6 s. Prints, per run, the largest
|E - E0 - W_in + W_diss| / scale over the output samples (residuals below the
watchdog's floor skipped), its sign, and the warning the run gave, if any; for the torque step also the balance over the
input work and the distance of beam2's tip from the fine-step run.

    python benchmarks/studies/energy_watchdog.py [--results]
"""
import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "lib"))  # _setup does the rest
import _setup  # noqa: E402,F401,I001  (the environment: before numpy loads BLAS)
import numpy as np  # noqa: E402

import model  # noqa: E402
from _results import recorded, results_option  # noqa: E402
from _setup import ROOT  # noqa: E402
from model.scene.profiles import spin_up_signals, swing_torques  # noqa: E402
from model.run.simulation import ENERGY_FLOOR  # noqa: E402

SCENES = ROOT / "scenes"


def torque_step(torque, t_end):
    return model.InputSignals([0.0, t_end], {"joint1.torque": [torque, torque]})


def elements(n, scene):
    return {f"{b}.elements": n for b in model.load_scene(SCENES / f"{scene}.toml").beams}


def largest_residual(scene, t_end, signals=None, **overrides):
    """(largest signed residual / scale, warnings) of one run."""
    m = model.assemble(model.load_scene(SCENES / f"{scene}.toml", overrides=overrides))
    t, rows, sim = model.simulate(m, t_end, signals=signals)
    o = sim.output_index
    kinetic, elastic, gravity, total, work, dissipated = (
        rows[:, o[f"energy.{k}"]] for k in ("kinetic", "elastic", "gravity", "total",
                                             "input_work", "dissipated"))
    residual = total - total[0] - work + dissipated
    scale = np.maximum.accumulate(np.abs(kinetic) + np.abs(elastic) + np.abs(gravity) +
                                  np.abs(work) + np.abs(dissipated))
    judged = np.abs(residual) > ENERGY_FLOOR
    ratio = np.where(judged, residual / np.where(scale > 0, scale, 1.0), 0.0)
    return ratio[np.argmax(np.abs(ratio))], sim.warnings


def step_run(t_end, dt):
    """(balance / input work at the end, beam2 tip path) of the torque step."""
    m = model.assemble(model.load_scene(SCENES / "two_link_torque.toml",
                                        overrides={"solver.dt": dt}))
    t, rows, sim = model.simulate(m, t_end, signals=torque_step(1e4, t_end))
    o = sim.output_index
    return (abs(sim.energy_balance()) / sim.output("energy.input_work"),
            rows[:, [o["beam2.tip.x"], o["beam2.tip.y"]]])


def report(label, scene, t_end, signals=None, **overrides):
    """One line per run: its largest residual and every warning it gave (or how it
    diverged: a step above the stability limit stops the run)."""
    try:
        ratio, warnings = largest_residual(scene, t_end, signals, **overrides)
    except model.DivergenceError as error:
        print(f"{label:58s} DIVERGED: {str(error)[:150]}...", flush=True)
        return False
    said = "; ".join(f"WARNED: {w[:90]}..." for w in warnings) or "silent"
    print(f"{label:58s} {ratio:+.2e}  {said}", flush=True)
    return True


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    results_option(parser, "energy_watchdog")
    args = parser.parse_args()
    with recorded(args.results, "energy_watchdog"):
        tolerance = model.scene.reader.Solver.energy_tolerance
        print(f"largest residual / energy scale (solver.energy_tolerance = {tolerance:g})")
        print("\n-- shipped scenes at their defaults")
        for path in sorted(SCENES.glob("*.toml")):
            scene = model.load_scene(path)
            report(scene.name, scene.name, scene.experiment.stop_time)
        report("spin_up, Omega = 4 rad/s", "spin_up", 20.0, spin_up_signals(20.0, 4.0))

        print("\n-- README which-settings table")
        torques, spin = swing_torques(), spin_up_signals(10.0, 4.0)
        for label, scene, t_end, signals, n, method, dt in (
                ("two_link, verlet, 2 el", "two_link", 2.0, None, 2, "verlet", 0.0),
                ("two_link, verlet, 8 el", "two_link", 2.0, None, 8, "verlet", 0.0),
                ("two_link_torque, verlet, 2 el", "two_link_torque", 2.0, torques, 2, "verlet", 0.0),
                ("two_link_torque, genalpha, 4 el, 1 ms", "two_link_torque", 2.0, torques, 4,
                 "genalpha", 1e-3),
                ("two_link_torque, verlet, 16 el", "two_link_torque", 2.0, torques, 16, "verlet",
                 0.0),
                ("spin_up Omega 4, verlet, 4 el", "spin_up", 10.0, spin, 4, "verlet", 0.0),
                ("spin_up Omega 4, genalpha, 16 el, 1 ms", "spin_up", 10.0, spin, 16, "genalpha",
                 1e-3),
                ("spin_up Omega 4, genalpha, 32 el, 1 ms", "spin_up", 10.0, spin, 32, "genalpha",
                 1e-3)):
            report(label, scene, t_end, signals, **elements(n, scene),
                   **{"solver.method": method, "solver.dt": dt})

        print("\n-- genalpha's numerical damping (two_link_torque, benchmark torques, 1 ms)")
        for rho in (0.0, 0.5, 0.8, 1.0):
            report(f"rho_inf = {rho:g}", "two_link_torque", 2.0, torques,
                   **{"solver.method": "genalpha", "solver.dt": 1e-3, "solver.rho_inf": rho})

        print("\n-- 1e4 N.m torque step on joint1 of two_link_torque")
        for t_end in (0.05, 0.2):
            ran = [report(f"{t_end:g} s at dt = {dt:g} s", "two_link_torque", t_end,
                          torque_step(1e4, t_end), **{"solver.dt": dt}) for dt in (2.5e-4, 2.5e-6)]
            if not all(ran):
                continue
            coarse, fine = (step_run(t_end, dt) for dt in (2.5e-4, 2.5e-6))
            print(f"  at {t_end:g} s, dt = 2.5e-4 s: balance / input work {coarse[0]:.3f}, beam2 "
                  f"tip {np.max(np.hypot(*(coarse[1] - fine[1]).T)):.3f} m from the 2.5e-6 s run")


if __name__ == "__main__":
    main()
