"""Part ``grid``: two_link on the co-simulation grid, ours against Exudyn at equal tip
accuracy.

- Setup: two_link over 2 s, outputs every 1 ms, no internal step longer than 1 ms
  for either code. Ours runs 1 ms segments (``model.simulate``'s samples, FMPy's
  communication step), each in equal internal steps of at most the segment; Exudyn
  takes at least 2000 steps (dt <= 1 ms), its tip sensor written every 1 ms.
- For beam2 tip errors of 1e-3, 3e-4, 1e-4 and 3e-5 m (max over 2 s against the
  converged reference of the ``exudyn`` part), the cheapest settings found by search:
  ours directly (``model.simulate``) and through FMPy (``simulate_fmu`` of the two_link
  FMU with the settings as start values), and Exudyn's (trapezoidal index 2 or
  generalized-alpha, its element count); CPU seconds per simulated second and the
  ratios ours / Exudyn.
- Beside them the FMPy floor: a native C FMU with as many outputs as two_link's that
  does no work (benchmarks/fmu/native/floor_fmu.c), in ``simulate_fmu`` on the same grid.

The searches and the comparison are the ``exudyn`` part's (perf_exudyn.py), which
lets Exudyn take free steps.
"""
import math

import _setup  # noqa: F401,I001  (the environment: before numpy loads BLAS)
import fmpy

from _models import two_link_fmu
from _setup import CLOCK
from native_fmus import build_floor
from perf_exudyn import (SOLVERS, compare, describe, describe_exudyn, exudyn_available,
                         reference, reference_rows, search_exudyn, search_ours)

TOLERANCES = (1e-3, 3e-4, 1e-4, 3e-5)
#: Exudyn's step counts over 2 s: dt from 1 ms down
GRID_STEPS = (2000, 4000, 8000, 16000, 32000)
#: ours direct / Exudyn, ours through FMPy / Exudyn
GOALS = (0.5, 1.0)


def floor_cost(workdir, fmu, repeats, t_end=2.0):
    """CPU seconds of simulate_fmu of the floor FMU (as many outputs as ``fmu``) over
    t_end on the 1 ms grid, best of ``repeats``."""
    n_outputs = sum(v.causality == "output"
                    for v in fmpy.read_model_description(str(fmu)).modelVariables)
    floor = build_floor(workdir, n_outputs)
    best = math.inf
    for _ in range(repeats + 1):  # the first run loads FMPy's code paths
        t = CLOCK()
        fmpy.simulate_fmu(str(floor), stop_time=t_end, output_interval=1e-3, validate=False)
        best = min(best, CLOCK() - t)
    return best, n_outputs


def markdown(summary, floor):
    """The README table of ``compare``'s summary (CPU s per simulated s, ratios)."""
    lines = ["| tip error | ours, cheapest | ours direct | ours via FMPy | Exudyn, cheapest "
             "| Exudyn | direct / Exudyn | FMPy / Exudyn | FMPy floor / Exudyn |",
             "|---|---|---|---|---|---|---|---|---|"]
    for tol, o, of, e, t_o, t_f, t_e in summary:
        ours = describe(o) + ("" if of is o else f" (FMPy: {describe(of)})")
        if e is None:
            lines.append(f"| {tol:g} m | {ours} | {t_o / 2:.3g} s | {t_f / 2:.3g} s | not reached "
                         f"| - | - | - | - |")
            continue
        lines.append(f"| {tol:g} m | {ours} | {t_o / 2:.3g} s | {t_f / 2:.3g} s | "
                     f"{describe_exudyn(e)} | {t_e / 2:.3g} s | {t_o / t_e:.2f} | {t_f / t_e:.2f} "
                     f"| {floor / t_e:.2f} |")
    return "\n".join(lines)


def run(table, args, workdir):
    refs = reference(args.cache, args.quick)
    ref = refs["ref"]
    reference_rows(table, "grid", refs)
    ours = search_ours(ref, args.quick, min(TOLERANCES))
    exu_runs = []
    if exudyn_available():
        exu_runs = search_exudyn(ref, args.quick, min(TOLERANCES), GRID_STEPS, SOLVERS)
    else:
        table.add("grid", "Exudyn", "not installed", "", "pip install exudyn")
    fmu = two_link_fmu(workdir, args.fmu)
    repeats = 2 if args.quick else 5
    floor, n_outputs = floor_cost(workdir, fmu, repeats)
    table.add("grid", "FMPy floor per simulated s", floor / 2, "s",
              f"native C FMU with {n_outputs} outputs, no work, in simulate_fmu at 1 ms")
    summary = compare(table, "grid", TOLERANCES, ours, exu_runs, fmu, repeats, ref, GOALS)
    print("\n" + markdown(summary, floor) + "\n", flush=True)
    return {"ours": ours, "exudyn": exu_runs, "summary": summary, "floor": floor}
