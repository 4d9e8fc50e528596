"""Part ``scaling``: cost per evaluation and per simulated second from 4 to 256
elements per beam, at one fixed step (the automatic step of the finest mesh) and
at each mesh's own stable step; the log-log slope of cost against nodes; and the
plot (docs/scaling.png, with a line proportional to the number of nodes).
"""
from pathlib import Path

import _setup  # noqa: F401,I001  (the environment: before numpy loads BLAS)
import numpy as np  # noqa: E402

from _models import DISCRETISATIONS, limit, load
from _setup import ROOT
from perf_evaluation import loop_cost
from model.run.stability import SAFETY

SCALING_ELEMENTS = (4, 8, 16, 32, 64, 128, 256)


def run(table, args, workdir):
    quick, plot_path = args.quick, args.plot
    elements = (4, 8, 16, 32, 64) if quick else SCALING_ELEMENTS
    repeats = 3 if quick else 9
    finest = load(elements[-1])
    dt_fixed = SAFETY * limit(finest)
    results = {}
    for disc in DISCRETISATIONS:
        rows = []
        for el in elements:
            m = load(el, disc)
            per_step, _ = loop_cost(m, "rk4", dt_fixed, target_seconds=0.05, repeats=repeats)
            own_dt = SAFETY * limit(m)
            nodes = m.arrays.n_nodes
            rows.append((el, nodes, per_step / 4, per_step / dt_fixed, per_step / own_dt, own_dt))
            table.add("scaling", f"{disc}, {el} el/beam ({nodes} nodes)", per_step / 4 * 1e6,
                      "us/eval", f"{per_step / dt_fixed:.3g} s per simulated s at dt "
                      f"{dt_fixed:.3g}; {per_step / own_dt:.3g} s at its own dt {own_dt:.3g}")
        results[disc] = rows
    for disc, rows in results.items():
        nodes = np.array([r[1] for r in rows], float)
        cost = np.array([r[3] for r in rows])
        slope = np.polyfit(np.log(nodes[1:]), np.log(cost[1:]), 1)[0]
        per_node = cost[-1] / nodes[-1]
        table.add("scaling", f"{disc}: log-log slope of cost vs nodes ({int(nodes[1])}-"
                  f"{int(nodes[-1])})", slope, "", "1 = linear")
        table.add("scaling", f"{disc}: cost per node per simulated s (finest)", per_node * 1e3,
                  "ms", f"at dt {dt_fixed:.3g} s")
    if plot_path:
        write_scaling_plot(results, dt_fixed, plot_path)
        table.add("scaling", "plot", str(Path(plot_path).resolve().relative_to(ROOT))
                  if Path(plot_path).resolve().is_relative_to(ROOT) else str(plot_path))
    return results, dt_fixed


def write_scaling_plot(results, dt_fixed, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    for disc, marker, colour in zip(results, "os", ("C0", "C1")):
        rows = results[disc]
        nodes = np.array([r[1] for r in rows], float)
        ax.loglog(nodes, [r[3] for r in rows], marker + "-", color=colour,
                  label=f"{disc}: fixed step {dt_fixed:.2g} s")
        ax.loglog(nodes, [r[4] for r in rows], marker + ":", color=colour, alpha=0.6,
                  label=f"{disc}: each mesh at its own stable step (~nodes^3)")
    rows = results["default"]
    nodes = np.array([r[1] for r in rows], float)
    ref = rows[-1][3] * nodes / nodes[-1]
    ax.loglog(nodes, ref, "k--", lw=1, label="proportional to nodes")
    ax.set_xlabel("nodes (two beams, 4 to 256 elements per beam)")
    ax.set_ylabel("CPU time per simulated second [s]")
    ax.set_title("two_link, RK4 compiled loop")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
