"""Joint end stops (model/physics/stops.py): the restitution law's table, and what a stop
out of reach costs.

- restitution: the rigid pendulum of tests/support/stop_pendulum.py (a stiff link on a
  free joint striking a stop of 100 N.m/rad) at impact rates of 0.3, 1 and 3 rad/s, for
  limit_restitution = e from 0.1 to 1: the measured rebound rate over the impact rate
  (the link's chord-angle rate, fitted over the free flight before and after the
  contact), under RK4 at 1e-4 s and dopri5 at its defaults, and the largest energy
  balance of the run relative to its energy;
- cost: the CPU time per evaluation inside the compiled RK4 loop (perf_evaluation's
  loop_cost) of two_link as shipped (4 elements per beam) and at 8 elements per beam,
  with stops on both joints out of reach (limits at +-3 rad: no contact in the run)
  against the same scene without stops, in interleaved rounds, the best of each
  (goal: at most 1.05 x).

    python benchmarks/studies/stops.py [--parts restitution cost] [--results]
"""
import copy
import sys
import tomllib
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "lib"))  # _setup does the rest
import _setup  # noqa: E402,F401,I001  (the environment: before numpy loads BLAS)
import numpy as np  # noqa: E402

import model  # noqa: E402
from _results import run_parts  # noqa: E402
from _setup import ROOT  # noqa: E402
from perf_evaluation import loop_cost  # noqa: E402
from support.stop_pendulum import LIMIT, SAMPLE, pendulum, rate_over, swing  # noqa: E402

RESTITUTIONS = (0.1, 0.3, 0.5, 0.7, 0.9, 1.0)
RATES = (0.3, 1.0, 3.0)  # rad/s at impact
COST_GOAL = 1.05


def rebound_ratio(e, rate, method):
    """(rebound / impact rate, the largest |energy balance| / energy) of one impact."""
    m = pendulum({"limit_restitution": e}, method)
    duration = LIMIT / rate + 0.5
    _, rows = swing(m, duration, rate=rate)
    contact = rows[:, 3] != 0.0
    start, end = rows[contact, 0][[0, -1]]
    impact = rate_over(rows, 0.0, start - 2 * SAMPLE)
    rebound = -rate_over(rows, end + 2 * SAMPLE, rows[-1, 0])
    return rebound / impact, np.abs(rows[:, 5]).max() / rows[0, 4]


def restitution(table):
    for method in ("rk4", "dopri5"):
        for e in RESTITUTIONS:
            for rate in RATES:
                ratio, balance = rebound_ratio(e, rate, method)
                table.add("restitution", f"{method}, e = {e:g}, impact {rate:g} rad/s",
                          ratio, "", f"{(ratio / e - 1) * 100:+.3f} % of e; balance "
                                     f"{balance:.1e} of the energy")


def two_link(elements, stops):
    raw = tomllib.loads((ROOT / "scenes" / "two_link.toml").read_text())
    for beam in raw["beams"].values():
        beam["elements"] = elements
    if stops:
        raw = copy.deepcopy(raw)
        for joint in raw["joints"].values():
            joint.update(limit_min=-3.0, limit_max=3.0, limit_stiffness=1e4,
                         limit_restitution=0.5)
    return model.assemble(model.scene_from_dict(raw))


def cost(table, repeats=7, rounds=5):
    for elements in (4, 8):
        models = {"without": two_link(elements, False), "with": two_link(elements, True)}
        dt = 1e-4  # stable for both at 8 elements per beam
        sim = model.Simulation(models["with"], "rk4", dt)
        sim.advance(2.0)
        torque = [sim.outputs[sim.output_index[f"{j}.limit.torque"]]
                  for j in sim.model.joint_names]
        assert torque == [0.0, 0.0] and sim.model.arrays.s_joint.shape[0] == 2
        us = {name: float("inf") for name in models}
        for _ in range(rounds):
            for name, m in models.items():
                us[name] = min(us[name], loop_cost(m, "rk4", dt, repeats=repeats)[0] / 4 * 1e6)
        ratio = us["with"] / us["without"]
        table.add("cost", f"RK4 loop, two_link {elements} el/beam, no stops", us["without"],
                  "us/eval")
        table.add("cost", f"RK4 loop, two_link {elements} el/beam, 2 stops out of reach",
                  us["with"], "us/eval", f"{ratio:.3f} x (goal <= {COST_GOAL}: "
                                         f"{'met' if ratio <= COST_GOAL else 'MISSED'})")


def main():
    run_parts("stops", __doc__, {"restitution": restitution, "cost": cost})


if __name__ == "__main__":
    main()
