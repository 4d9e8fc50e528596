"""Pick and place through the FMU in FMPy: the pick_place arm (scenes/pick_place.toml)
swings up under a PD controller, grasps a 0.5 kg payload on the way by setting the
gripper's tunable mass and inertia between two communication steps, carries it against
the shoulder's end stop at 60 deg and holds it there, puts it down by setting them back,
and swings down again.

    python examples/pick_place/run.py [--t-end 2.5] [--plot pick_place.png]

What the FMU books (docs/fmu.md): the grasp keeps the arm's momentum M qdot, so the
arm slows and the kinetic energy lost in the inelastic grasp goes to energy.dissipated;
the payload's gravitational energy at the grasp comes in as energy.input_work; the
release keeps the velocities, and what the payload carries away leaves as negative
energy.input_work. The balance E - E0 - W_in + W_diss stays closed through both.

The controller, sampled every 1 ms: tau = kp (target - angle) - kd rate + the gravity
torque of the link and of the gripper with what it holds (the controller knows the
payload). Against the stop the target lies beyond the limit, so the arm presses on it
with kp (target - limit), about 10 N m.
"""
import argparse
import math
import shutil
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
sys.path[:0] = [str(ROOT)]

STEP = 1e-3                     # s, the communication step
G, LENGTH, LINK_MASS = 9.81, 0.8, 2.0
REACH = LENGTH + 0.03           # the gripper's centre of mass from the shoulder
GRIPPER = {"gripper.mass": 0.2, "gripper.inertia": 2e-4}
LOADED = {"gripper.mass": 0.7, "gripper.inertia": 1e-3}   # with the 0.5 kg payload
# N m/rad, N m s/rad: about 5.9 rad/s, damping 0.7 on the loaded arm's rigid inertia
# about the shoulder (link 0.43, gripper and payload 0.48, rotor 0.25 kg m^2)
KP, KD = 40.0, 10.0
LIMIT = math.radians(60.0)
#: (from this time, target angle [rad], what the gripper holds), in order
PLAN = [(0.0, 1.3, GRIPPER),    # swing up towards (beyond) the stop
        (0.3, 1.3, LOADED),     # grasp on the way (the arm moving: an inelastic grasp)
        (1.2, 1.3, GRIPPER),    # put it down against the stop
        (1.6, 0.3, GRIPPER)]    # swing back down
WATCH = ["shoulder.angle", "shoulder.rate", "shoulder.limit.torque", "link.tip.x",
         "link.tip.y", "energy.kinetic", "energy.total", "energy.input_work",
         "energy.dissipated"]


def build(out_dir):
    """The pick_place FMU (FMI 2.0), built into out_dir."""
    from build_fmu import build_fmu

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    return build_fmu(ROOT / "scenes" / "pick_place.toml", out_dir / "pick_place.fmu")


def phase(t):
    """The target and the gripper's values of the plan at time t."""
    return [(target, held) for start, target, held in PLAN if t >= start - 1e-12][-1]


def torque(angle, rate, target, held):
    gravity = (LINK_MASS * LENGTH / 2 + held["gripper.mass"] * REACH) * G * math.sin(angle)
    return KP * (target - angle) - KD * rate + gravity


def run_fmpy(fmu_path, t_end=2.5):
    """The loop in FMPy. Returns (times, rows of WATCH after each step, the times at
    which the gripper's mass was set, and the rows just before and after each)."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(str(fmu_path))
    folder = extract(str(fmu_path))
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=folder,
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="arm")
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    read = [vr[n] for n in WATCH]
    held = GRIPPER
    times, rows, changes = [], [], []
    for k in range(int(round(t_end / STEP))):
        t = k * STEP
        target, wanted = phase(t)
        if wanted is not held:  # between two steps: the FMU is in stepComplete
            before = fmu.getReal(read)
            fmu.setReal([vr[n] for n in wanted], list(wanted.values()))
            changes.append((t, before, fmu.getReal(read)))
            held = wanted
        angle, rate = fmu.getReal([vr["shoulder.angle"], vr["shoulder.rate"]])
        fmu.setReal([vr["shoulder.torque"]], [torque(angle, rate, target, held)])
        fmu.doStep(currentCommunicationPoint=t, communicationStepSize=STEP)
        times.append(t + STEP)
        rows.append(fmu.getReal(read))
    fmu.terminate()
    fmu.freeInstance()  # and unloads the binary
    shutil.rmtree(folder, ignore_errors=True)
    return np.array(times), np.array(rows), changes


def report(times, rows, changes):
    """The key numbers, as printed; returns them."""
    col = {n: rows[:, i] for i, n in enumerate(WATCH)}
    i = {n: WATCH.index(n) for n in WATCH}
    (t_pick, before, after), (t_place, held, left) = changes
    grasp_loss = after[i["energy.dissipated"]] - before[i["energy.dissipated"]]
    kinetic_drop = before[i["energy.kinetic"]] - after[i["energy.kinetic"]]
    brought = after[i["energy.input_work"]] - before[i["energy.input_work"]]
    carried = held[i["energy.input_work"]] - left[i["energy.input_work"]]
    balance = col["energy.total"] - col["energy.input_work"] + col["energy.dissipated"]
    # E0 = 0: the arm starts at rest hanging down, the datum of the gravitational energy
    scale = np.max(np.abs(rows[:, [i["energy.kinetic"], i["energy.total"]]]))
    pressing = (times > t_pick) & (times < t_place)
    numbers = {
        "grasp at [s]": t_pick, "rate before the grasp [rad/s]": before[i["shoulder.rate"]],
        "rate after the grasp [rad/s]": after[i["shoulder.rate"]],
        "kinetic energy lost in the grasp [J]": kinetic_drop,
        "dissipated in the grasp [J]": grasp_loss,
        "gravitational energy the payload brought [J]": brought,
        "largest penetration of the stop [mrad]": 1e3 * (col["shoulder.angle"].max() - LIMIT),
        "largest stop torque [N m]": -col["shoulder.limit.torque"][pressing].min(),
        "stop torque while holding, before the release [N m]": -held[i["shoulder.limit.torque"]],
        "release at [s]": t_place,
        "energy the payload carried away [J]": carried,
        "energy balance at the end [J]": balance[-1],
        "largest |energy balance| / energy scale": np.abs(balance).max() / scale,
    }
    for name, value in numbers.items():
        print(f"{name:>55}: {value:.6g}")
    return numbers


def plot(times, rows, changes, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    col = {n: rows[:, i] for i, n in enumerate(WATCH)}
    fig, axes = plt.subplots(3, 1, figsize=(7, 8), sharex=True)
    axes[0].plot(times, np.degrees(col["shoulder.angle"]), label="shoulder.angle")
    axes[0].axhline(math.degrees(LIMIT), color="grey", lw=0.5, label="limit_max")
    axes[0].set_ylabel("deg")
    axes[1].plot(times, col["shoulder.limit.torque"], label="shoulder.limit.torque")
    axes[1].set_ylabel("N m")
    for name in ("energy.total", "energy.input_work", "energy.dissipated"):
        axes[2].plot(times, col[name], label=name)
    axes[2].plot(times, col["energy.total"] - col["energy.input_work"] +
                 col["energy.dissipated"], "k--", label="balance E - W_in + W_diss")
    axes[2].set_ylabel("J")
    for ax in axes:
        for t, *_ in changes:
            ax.axvline(t, color="tab:red", lw=0.5)
        ax.legend(fontsize=8)
    axes[-1].set_xlabel("time [s] (red: grasp, release)")
    fig.suptitle("pick_place: grasp, carry against the stop, release")
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--t-end", type=float, default=2.5)
    p.add_argument("--plot", default="pick_place.png")
    p.add_argument("--build-dir", default=str(ROOT / "build"))
    args = p.parse_args(argv)
    times, rows, changes = run_fmpy(build(args.build_dir), args.t_end)
    numbers = report(times, rows, changes)
    if args.plot:
        plot(times, rows, changes, args.plot)
        print("plot:", args.plot)
    return numbers


if __name__ == "__main__":
    main()
