"""Collocated PD control of single_link: the PD-controller FMU (examples/pd_controller)
reads the hub's angle and rate and drives the hub torque, which turns the flexible
link with its tip payload from 0 to the target angle. Two masters run the same loop:
FMPy and OSP libcosim (libcosimpy, from an OSP system structure file), through
flexbeam_tools/cosim.py.

    python examples/single_link_pd/run.py [--master fmpy|libcosim|both] [--t-end 4]
                                          [--plot single_link_pd.png]

Both masters step the two FMUs side by side (Jacobi) every 1 ms and then exchange the
connected values, so the controller's torque reaches the hub one step later: a
sampled controller. Collocated (sensor and actuator at the hub), the PD loop damps the
link's bending too, through the hub. The sample delay bounds the derivative gain: the
hub's fastest motion has only the rotor's inertia J_rotor behind it, and kd h / J_rotor
must stay below about 1 (kd = 0.95 diverged at h = 1 ms; 0.5 settles).
"""
import argparse
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "examples" / "pd_controller")]

STEP = 1e-3  # s, the communication step of both masters
# Gains for a closed-loop frequency of 7.7 rad/s, damping ratio 0.48, on the rigid
# inertia about the hub (J_hub + m L^2 / 3 + m_payload L^2 = 0.0676 kg m^2)
CONTROLLER = {"kp": 4.0, "kd": 0.5, "target": 0.5, "filter_time": 0.0}
# a little structural damping of the link (stiffness-proportional): the scene's is zero
PLANT = {"link.damping": 1e-4}
WATCH = ["hub.angle", "hub.rate", "link.tip.y", "link.flex.displacement", "link.gauge1.moment"]


def build(out_dir):
    """The single_link and PD-controller FMUs, built into out_dir."""
    from build import build_pd_controller
    from build_fmu import build_fmu

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    return (build_fmu(ROOT / "scenes" / "single_link.toml", out_dir / "single_link.fmu"),
            build_pd_controller(out_dir / "PDController.fmu"))


def system(plant_fmu, controller_fmu):
    """The loop: the hub's angle and rate to the controller, its torque to the hub."""
    from flexbeam_tools.cosim import System
    return System(fmus={"plant": plant_fmu, "pd": controller_fmu},
                  connections=[("plant", "hub.angle", "pd", "angle"),
                               ("plant", "hub.rate", "pd", "rate"),
                               ("pd", "torque", "plant", "hub.torque")],
                  step=STEP, start_values={"plant": PLANT, "pd": CONTROLLER})


def run_fmpy(plant_fmu, controller_fmu, t_end):
    """The loop in FMPy; returns the times and the rows of WATCH after each step."""
    from flexbeam_tools.cosim import run_fmpy
    return run_fmpy(system(plant_fmu, controller_fmu), t_end, [("plant", n) for n in WATCH])


def run_libcosim(plant_fmu, controller_fmu, t_end, osp_dir=None):
    """The same loop in libcosim, from its OSP system structure file (written into
    osp_dir, default next to the plant's FMU); returns the times and the rows of WATCH
    after each step."""
    from flexbeam_tools.cosim import run_libcosim, write_osp
    osp = write_osp(system(plant_fmu, controller_fmu), osp_dir or Path(plant_fmu).parent)
    return run_libcosim(osp, t_end, [("plant", n) for n in WATCH])


def plot(results, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 1, figsize=(7, 7), sharex=True)
    for master, (t, rows) in results.items():
        style = "-" if master == "fmpy" else "--"
        axes[0].plot(t, rows[:, 0], style, label=f"hub.angle ({master})")
        axes[1].plot(t, rows[:, 3] * 1e3, style, label=f"link.flex.displacement ({master})")
        axes[2].plot(t, rows[:, 4], style, label=f"link.gauge1.moment ({master})")
    axes[0].axhline(CONTROLLER["target"], color="grey", lw=0.5)
    for ax, label in zip(axes, ("rad", "mm", "N m")):
        ax.set_ylabel(label)
        ax.legend(fontsize=8)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle("single_link under collocated PD control")
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--master", choices=("fmpy", "libcosim", "both"), default="both")
    p.add_argument("--t-end", type=float, default=4.0)
    p.add_argument("--plot", default="single_link_pd.png")
    p.add_argument("--build-dir", default=str(ROOT / "build"))
    args = p.parse_args(argv)
    plant_fmu, controller_fmu = build(args.build_dir)
    masters = {"fmpy": run_fmpy, "libcosim": run_libcosim}
    chosen = list(masters) if args.master == "both" else [args.master]
    results = {m: masters[m](plant_fmu, controller_fmu, args.t_end) for m in chosen}
    for master, (t, rows) in results.items():
        print(f"{master}: hub.angle at {t[-1]:g} s = {rows[-1, 0]:.6f} rad "
              f"(target {CONTROLLER['target']}), largest |link.flex.displacement| "
              f"{np.abs(rows[:, 3]).max() * 1e3:.3g} mm")
    if args.plot:
        plot(results, args.plot)
        print("plot:", args.plot)
    return results


if __name__ == "__main__":
    main()
