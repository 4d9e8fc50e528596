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
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "lib"))  # _setup does the rest
import _setup  # noqa: E402,F401,I001  (the environment: before numpy loads BLAS)
import numpy as np  # noqa: E402

import model  # noqa: E402
from _results import run_parts  # noqa: E402
from _setup import ROOT  # noqa: E402
from perf_evaluation import out_of_reach_cost  # noqa: E402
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


def cost(table):
    def add_stops(raw):
        for joint in raw["joints"].values():
            joint.update(limit_min=-3.0, limit_max=3.0, limit_stiffness=1e4,
                         limit_restitution=0.5)

    def idle(sim):
        torque = [sim.outputs[sim.output_index[f"{j}.limit.torque"]]
                  for j in sim.model.joint_names]
        assert torque == [0.0, 0.0] and sim.model.arrays.s_joint.shape[0] == 2

    out_of_reach_cost(table, lambda m: "2 stops out of reach", add_stops, idle, COST_GOAL)


def main():
    run_parts("stops", __doc__, {"restitution": restitution, "cost": cost})


if __name__ == "__main__":
    main()
