"""Collocated PD control of single_link: the PD-controller FMU (examples/pd_controller)
reads the hub's angle and rate and drives the hub torque, which turns the flexible
link with its tip payload from 0 to the target angle. Two masters run the same loop:
FMPy (a fixed-step master loop written here) and OSP libcosim (libcosimpy).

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


def run_fmpy(plant_fmu, controller_fmu, t_end):
    """The loop in FMPy; returns the times and the rows of WATCH after each step."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    def instance(path, name):
        md = read_model_description(str(path))
        fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path)),
                        modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        fmu.instantiate()
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        return fmu, {v.name: v.valueReference for v in md.modelVariables}

    plant, vp = instance(plant_fmu, "plant")
    ctrl, vc = instance(controller_fmu, "pd")
    ctrl.setReal([vc[n] for n in CONTROLLER], list(CONTROLLER.values()))
    plant.setReal([vp[n] for n in PLANT], list(PLANT.values()))
    plant.exitInitializationMode()

    def measure():
        angle, rate = plant.getReal([vp["hub.angle"], vp["hub.rate"]])
        ctrl.setReal([vc["angle"], vc["rate"]], [angle, rate])

    measure()
    ctrl.exitInitializationMode()
    n = int(round(t_end / STEP))
    rows = []
    for k in range(n):
        plant.setReal([vp["hub.torque"]], ctrl.getReal([vc["torque"]]))
        t = k * STEP
        plant.doStep(currentCommunicationPoint=t, communicationStepSize=STEP)
        ctrl.doStep(currentCommunicationPoint=t, communicationStepSize=STEP)
        rows.append(plant.getReal([vp[name] for name in WATCH]))
        measure()
    for fmu in (plant, ctrl):
        fmu.terminate()
        fmu.freeInstance()
    return STEP * np.arange(1, n + 1), np.array(rows)


def run_libcosim(plant_fmu, controller_fmu, t_end):
    """The same loop in libcosim; returns the times and the rows of WATCH after each step."""
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    log_output_level(CosimLogLevel.WARNING)  # else it prints debug lines per FMU
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    step_ns = int(round(STEP * 1e9))  # libcosim's time is integer nanoseconds
    n = int(round(t_end / STEP))
    ex = CosimExecution.from_step_size(step_ns)
    obs = CosimObserver.create_time_series()
    ex.add_observer(obs)
    ex.add_local_slave(CosimLocalSlave(fmu_path=str(plant_fmu), instance_name="plant"))
    ex.add_local_slave(CosimLocalSlave(fmu_path=str(controller_fmu), instance_name="pd"))
    ip, ic = ex.slave_index_from_instance_name("plant"), ex.slave_index_from_instance_name("pd")
    vp, vc = ({v.name.decode(): v.reference for v in ex.slave_variables(i)} for i in (ip, ic))
    for name, value in CONTROLLER.items():
        ex.real_initial_value(ic, vc[name], value)
    for name, value in PLANT.items():
        ex.real_initial_value(ip, vp[name], value)
    for source, sv, target, tv in ((ip, vp["hub.angle"], ic, vc["angle"]),
                                   (ip, vp["hub.rate"], ic, vc["rate"]),
                                   (ic, vc["torque"], ip, vp["hub.torque"])):
        if ex.connect_real_variables(source, sv, target, tv) != 0:
            raise RuntimeError("libcosim refused a connection")
    for name in WATCH:
        obs.start_time_series(ip, vp[name], CosimVariableType.REAL)
    if not ex.simulate_until(n * step_ns):
        raise RuntimeError("libcosim stopped before t_end")
    columns = []
    for name in WATCH:  # from step 1: from step 0 libcosim drops the last sample
        times, _, values = obs.time_series_real_samples(ip, vp[name], from_step=1,
                                                        sample_count=n + 10)
        columns.append(values)
    return np.array(times) / 1e9, np.array(columns).T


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
