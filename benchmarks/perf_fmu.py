"""Part ``fmu``: two_link (2 s, communication step 1e-3 s) through ``fmpy.simulate_fmu``
against ``model.simulate`` in-process, and the cost of a doStep host by host (FMPy's
simulate_fmu, its FMU2Slave, a C host) against the compiled work alone, beside the
FMPy floor (a native FMU that does no work) and, with ``--baseline REV``, the FMU of
that revision: the measurement of ``fmu_overhead.py``, whose rows this part adds to
the table.
"""
import _setup  # noqa: F401,I001  (the environment: before numpy loads BLAS)
import fmu_overhead
from _models import two_link_fmu


def run(table, args, workdir):
    fmu = two_link_fmu(workdir, args.fmu)
    table.add("fmu", "FMU", fmu.name if args.fmu is None else str(fmu))
    if args.baseline:
        table.add("fmu", "baseline", args.baseline, "", "its FMU measured beside this one")
    t = fmu_overhead.measure(fmu, 3 if args.quick else 7, workdir, args.baseline)
    for quantity, value, unit, note in fmu_overhead.rows(t):
        table.add("fmu", quantity, value, unit, note)
    return t
