"""Part ``fmu``: two_link (2 s, communication step 1e-3 s) through ``fmpy.simulate_fmu``
against ``model.simulate`` in-process, and the split of a doStep's cost besides the
compiled loop: the measurement of ``fmu_overhead.py``, whose rows this part adds to
the table.
"""
import _setup  # noqa: F401,I001  (the environment: before numpy loads BLAS)
import fmu_overhead
from _models import two_link_fmu


def run(table, args, workdir):
    fmu = two_link_fmu(workdir, args.fmu)
    table.add("fmu", "FMU", fmu.name if args.fmu is None else str(fmu))
    t, n_out = fmu_overhead.measure(fmu, 3 if args.quick else 7)
    for quantity, value, unit, note in fmu_overhead.rows(t, n_out):
        table.add("fmu", quantity, value, unit, note)
    return t
