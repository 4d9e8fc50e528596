"""Obstacles (model/physics/contact.py): what an obstacle out of reach costs, and
arm_wall at its defaults.

- cost: the CPU time per evaluation inside the compiled RK4 loop (perf_evaluation's
  loop_cost) of two_link as shipped (4 elements per beam) and at 8 elements per beam,
  with a floor 1 m below the arm's lowest reach (every node out of contact through the
  run: one dot product per node and evaluation) against the same scene without it, in
  interleaved rounds, the best of each (goal: at most 1.05 x);
- arm_wall: scenes/arm_wall.toml at its defaults (dopri5, rtol 1e-8) over its 2 s at rest
  inputs, through the Simulation the FMU's co-simulation steps (every 1 ms): the
  impacts (contact onsets of the wall and engagements of each joint's stops, from the
  outputs at every communication point), the largest energy balance
  |E - E0 - W_in + W_diss| relative to the energy in play (the run's energy scale), the
  energy dissipated, the largest wall force, the internal steps and the CPU time;
- fmu: the same through its FMU (FMI 2.0, built by build_fmu.py) in FMPy's co-simulation
  at its default experiment, the outputs at every communication step of 1 ms.

    python benchmarks/studies/contact.py [--parts cost arm_wall fmu] [--results]
"""
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "lib"))  # _setup does the rest
import _setup  # noqa: E402,F401,I001  (the environment: before numpy loads BLAS)
import numpy as np  # noqa: E402

import model  # noqa: E402
from _results import run_parts  # noqa: E402
from _setup import ROOT  # noqa: E402
from perf_evaluation import out_of_reach_cost  # noqa: E402

ARM_WALL = ROOT / "scenes" / "arm_wall.toml"
COST_GOAL = 1.05
BALANCE_GOAL = 1e-3  # of the energy in play
IMPACTS_GOAL = 10


FLOOR = {"point": [0.0, -3.0], "normal": [0.0, 1.0], "stiffness": 1e6, "damping": 10.0,
         "friction": 0.3}


def cost(table):
    def add_floor(raw):
        raw["obstacles"] = {"floor": dict(FLOOR)}

    def idle(sim):
        assert sim.outputs[sim.output_index["floor.contacts"]] == 0.0

    out_of_reach_cost(table, lambda m: f"a floor out of reach ({m.arrays.o_node.shape[0]} "
                                       f"nodes)", add_floor, idle, COST_GOAL)


def onsets(values):
    """How often a column goes from zero to non-zero."""
    on = values != 0.0
    return int(np.sum(on[1:] & ~on[:-1]))


def impacts_and_balance(table, part, out, joints):
    """The impacts and the largest energy balance of a run's outputs (by name); the
    energy in play is the largest of the total and the kinetic energy."""
    impacts = {"wall": onsets(out["wall.contacts"])}
    impacts.update({j: onsets(out[f"{j}.limit.torque"]) for j in joints})
    total = sum(impacts.values())
    balance = out["energy.total"] - out["energy.total"][0] - out["energy.input_work"] + \
        out["energy.dissipated"]
    scale = max(float(np.abs(out["energy.total"]).max()), float(out["energy.kinetic"].max()))
    relative = float(np.abs(balance).max()) / scale
    table.add(part, "impacts in 2 s", total, "", ", ".join(
        f"{name} {n}" for name, n in impacts.items()) +
        f" (goal >= {IMPACTS_GOAL}: {'met' if total >= IMPACTS_GOAL else 'MISSED'})")
    table.add(part, "largest energy balance / energy in play", relative, "",
              f"energy in play {scale:.4g} J (goal <= {BALANCE_GOAL:g}: "
              f"{'met' if relative <= BALANCE_GOAL else 'MISSED'})")
    table.add(part, "energy dissipated", float(out["energy.dissipated"][-1]), "J",
              "the wall's damper and friction, the stops' restitution law")


def arm_wall(table):
    m = model.assemble(model.load_scene(ARM_WALL))
    model.simulate(m, 0.01)  # compiled (or loaded) before the clock starts
    start = time.process_time()
    t, rows, sim = model.simulate(m, m.scene.experiment.stop_time,
                                  interval=m.scene.experiment.step)
    cpu = time.process_time() - start
    out = dict(zip(sim.output_names, rows.T))
    impacts_and_balance(table, "arm_wall", out, m.joint_names)
    table.add("arm_wall", "largest wall force",
              float(np.hypot(out["wall.force.x"], out["wall.force.y"]).max()), "N")
    table.add("arm_wall", "internal steps (dopri5)", sim.steps, "",
              f"{sim.evaluations} evaluations; warnings: {len(sim.warnings)}")
    table.add("arm_wall", "CPU time of the run", cpu, "s")


def fmu(table):
    from fmpy import simulate_fmu
    scene = model.load_scene(ARM_WALL)
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "arm_wall.fmu"
        subprocess.run([sys.executable, str(ROOT / "build_fmu.py"), str(ARM_WALL), "-o",
                        str(path)], check=True, capture_output=True, text=True)
        start = time.perf_counter()
        result = simulate_fmu(str(path), fmi_type="CoSimulation",
                              output_interval=scene.experiment.step)
        wall = time.perf_counter() - start
    out = {name: result[name] for name in result.dtype.names}
    impacts_and_balance(table, "fmu", out, list(scene.joints))
    table.add("fmu", "wall time of simulate_fmu", wall, "s",
              f"{len(result)} rows, to t = {result['time'][-1]:g} s")


def main():
    run_parts("contact", __doc__, {"cost": cost, "arm_wall": arm_wall, "fmu": fmu})


if __name__ == "__main__":
    main()
