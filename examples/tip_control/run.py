"""Tip-vibration control of single_link, end to end: a controller designed with
python-control on ``model.linearize`` (design.py: modal truncation to the rigid
rotation and two bending modes, the torque's sample delay, state feedback and a
current estimator by pole placement), exported as its own FMU (tip_controller.py,
pythonfmu, validated), and run with the arm's FMU as a system in two masters: FMPy and
OSP libcosim (from the OspSystemStructure.xml written next to the FMUs), Jacobi at
1 ms (flexbeam_tools/cosim.py).

    python examples/tip_control/run.py [--master fmpy|libcosim|both] [--t-end 2]
                                       [--target 0.2] [--plot tip_control.png]

The hub moves from 0 to the target (a step of the target at t = 0) and the controller
measures the hub angle and the tip's flexural displacement (``link.flex.displacement``,
the tip relative to the tangent at the hub). Without it, the same move under the plain
collocated PD of examples/single_link_pd (same gains, same target, same masters): the
fair baseline, since the PD already damps the bending through the hub (an open-loop
move would leave the link's 0.3 % structural damping only).

Measured on 2026-12-22 with ``python examples/tip_control/run.py`` (the defaults: 2 s,
0.2 rad; 43 s on a shared 2-core machine, the FMUs built, the kernels cached):

- the two masters agree on the tip to 1.0e-14 m (3.6e-14 on every watched value):
  round-off, both Jacobi at the same step on the same FMUs (FMPy's communication
  points are k h, libcosim's integer nanoseconds);
- the tip's flexural displacement stays within 1 mm of zero from 0.50 s under the tip
  controller and from 1.46 s under the PD (2.9 times sooner); after 0.5 s its largest
  excursion is 1.05 mm against 15.3 mm (15 times smaller), for a peak torque of
  0.83 N m against 0.80 N m;
- the co-simulation follows the design's linear prediction (python-control's
  simulation of the full 32-state linear model, sampled, with the delay and the
  controller) within 0.089 mm on the tip (0.15 % of its largest excursion, 60.6 mm)
  and 9.7e-5 rad on the hub: the linearization error of the move. It grows with the
  cube of the target (--target 0.1: 0.011 mm and 1.2e-5 rad; --target 0.4: 0.71 mm
  and 7.7e-4 rad): the arm is symmetric about its straight line, so the first terms
  the linear model about rest leaves out (the rotation's centripetal and Coriolis
  forces, the link's geometry) are cubic.
"""
import argparse
import importlib.util
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
sys.path[:0] = [str(ROOT), str(HERE)]

import design  # noqa: E402

TARGET = 0.2  # rad, the move
TIP = "link.flex.displacement"
WATCH = ["hub.angle", TIP, "hub.torque"]
#: the tip has settled once it stays within this of zero [m]
SETTLED = 1e-3
#: after the move's start: the tip's vibration is measured from here on [s]
LATE = 0.5


def single_link_pd():
    """examples/single_link_pd/run.py: the PD baseline's loop and FMUs."""
    spec = importlib.util.spec_from_file_location("single_link_pd",
                                                  ROOT / "examples" / "single_link_pd" / "run.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def build_controller(controller, out_dir):
    """The tip controller's FMU (TipController.fmu, its design in its resources as
    controller.json) built into out_dir and validated."""
    from flexbeam_tools.cosim import build_python_fmu
    json = design.write(controller, Path(out_dir) / "controller.json")
    return build_python_fmu(HERE / "tip_controller.py", Path(out_dir) / "TipController.fmu",
                            project_files=[json])


def build(out_dir, lm):
    """The design on the linear model ``lm`` and the FMUs: the arm's, the tip
    controller's and the PD controller's, built into out_dir. Returns (controller,
    {name: path})."""
    controller, _ = design.design(lm)
    plant, pd = single_link_pd().build(out_dir)
    return controller, {"plant": plant, "pd": pd, "tip": build_controller(controller, out_dir)}


def system(fmus, target=TARGET):
    """The arm with the tip controller: its measurements in, its torque out."""
    from flexbeam_tools.cosim import System
    return System(fmus={"plant": fmus["plant"], "tip": fmus["tip"]},
                  connections=[("plant", n, "tip", n) for n in design.MEASURED]
                  + [("tip", design.INPUT, "plant", design.INPUT)],
                  step=design.STEP,
                  start_values={"plant": design.PLANT, "tip": {"target": target}})


def baseline(fmus, target=TARGET):
    """The arm with the PD of examples/single_link_pd, moving to the same target."""
    pd = single_link_pd()
    loop = pd.system(fmus["plant"], fmus["pd"])
    loop.start_values = {**loop.start_values, "pd": {**pd.CONTROLLER, "target": target}}
    return loop


def run(loop, master, t_end, osp_dir):
    """The loop in a master: the times after each step and the rows of WATCH there."""
    from flexbeam_tools import cosim
    watch = [("plant", n) for n in WATCH]
    if master == "fmpy":
        return cosim.run_fmpy(loop, t_end, watch)
    return cosim.run_libcosim(cosim.write_osp(loop, osp_dir), t_end, watch)


def settling_time(t, tip, tolerance=SETTLED):
    """The time from which |tip| stays within tolerance (inf: not by the run's end)."""
    outside = np.nonzero(np.abs(tip) > tolerance)[0]
    if outside.size == 0:
        return t[0]
    return t[outside[-1] + 1] if outside[-1] + 1 < t.size else np.inf


def compare(lm, controller, t, rows, target):
    """The co-simulation against the design's linear prediction over the run: the
    largest differences of the hub angle [rad] and the tip [m]."""
    _, predicted = design.predict(lm, controller, target, t[-1])
    # the rows are after each step: sample k + 1 of the prediction
    predicted = predicted[1:]
    return (np.abs(rows[:, 0] - predicted[:, 0]).max(),
            np.abs(rows[:, 1] - predicted[:, 1]).max(), predicted)


def plot(path, t, controlled, uncontrolled, predicted, target):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 1, figsize=(6.4, 6.4), sharex=True)
    for rows, label, style in ((uncontrolled, "collocated PD (single_link_pd)", "-"),
                               (controlled, "tip controller", "-")):
        axes[0].plot(t, rows[:, 0], style, label=label)
        axes[1].plot(t, rows[:, 1] * 1e3, style, label=label)
        axes[2].plot(t, rows[:, 2], style, label=label)
    axes[1].plot(t, predicted[:, 1] * 1e3, "k:", lw=1, label="tip controller, linear prediction")
    axes[0].axhline(target, color="grey", lw=0.5)
    for ax, label in zip(axes, ("hub.angle [rad]", f"{TIP} [mm]", "hub.torque [N m]")):
        ax.set_ylabel(label)
    axes[1].legend(fontsize=8)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(f"single_link: a {target:g} rad move, with and without tip control",
                 fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=80)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--master", choices=("fmpy", "libcosim", "both"), default="both")
    p.add_argument("--t-end", type=float, default=2.0)
    p.add_argument("--target", type=float, default=TARGET)
    p.add_argument("--plot", default=str(HERE / "tip_control.png"))
    p.add_argument("--build-dir", default=str(ROOT / "build" / "tip_control"))
    args = p.parse_args(argv)
    lm = design.linear_model()
    controller, fmus = build(args.build_dir, lm)
    masters = ["fmpy", "libcosim"] if args.master == "both" else [args.master]
    # each loop's OSP system structure in a folder of its own: the tip's next to the FMUs
    folders = {"tip": Path(args.build_dir), "pd": Path(args.build_dir) / "pd_baseline"}
    results = {m: {name: run(loop(fmus, args.target), m, args.t_end, folders[name])
                   for name, loop in (("tip", system), ("pd", baseline))} for m in masters}
    if len(masters) == 2:
        for name in ("tip", "pd"):
            (_, a), (_, b) = results["fmpy"][name], results["libcosim"][name]
            print(f"{name}: the masters differ by at most {np.abs(a[:, 1] - b[:, 1]).max():.3g} m "
                  f"on the tip, {np.abs(a - b).max():.3g} in all")
    t, tip = results[masters[0]]["tip"]
    _, pd = results[masters[0]]["pd"]
    late = t >= LATE
    for name, rows in (("tip controller", tip), ("PD", pd)):
        settled = settling_time(t, rows[:, 1])
        when = f"from {settled:.3g} s" if np.isfinite(settled) else "not by the end"
        print(f"{name}: the tip within {SETTLED * 1e3:g} mm {when}, largest after {LATE:g} s "
              f"{np.abs(rows[late, 1]).max() * 1e3:.3g} mm; peak torque "
              f"{np.abs(rows[:, 2]).max():.3g} N m; hub at {rows[-1, 0]:.5f} rad at "
              f"{t[-1]:g} s")
    angle, tip_error, predicted = compare(lm, controller, t, tip, args.target)
    print(f"co-simulation against the linear prediction: the hub within {angle:.3g} rad, "
          f"the tip within {tip_error * 1e3:.3g} mm (its largest excursion "
          f"{np.abs(tip[:, 1]).max() * 1e3:.3g} mm)")
    if args.plot:
        plot(args.plot, t, tip, pd, predicted, args.target)
        print("plot:", args.plot)
    return results


if __name__ == "__main__":
    main()
