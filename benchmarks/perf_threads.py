"""Part ``threads``: instances of the two_link FMU stepping in parallel threads (FMPy,
one ``FMU2Slave`` per thread) and in one libcosim execution, throughput relative to
one; and whether threaded results are bit-identical to sequential ones: the
measurement of ``fmu_threads.py``, whose rows this part adds to the table. With
``--baseline REV`` the FMU of that revision is measured beside this one.
"""
import _setup  # noqa: F401,I001  (the environment: before numpy loads BLAS)
import fmu_threads
from _models import baseline_fmu, two_link_fmu


def run(table, args, workdir):
    fmus = {"current": two_link_fmu(workdir, args.fmu)}
    if args.baseline:
        fmus[f"baseline {args.baseline}"] = baseline_fmu(args.baseline, workdir)
    steps, repeats = (500, 2) if args.quick else (2000, 5)
    rows = fmu_threads.measure(fmus, steps, repeats, elements=16,
                               libcosim=fmu_threads.libcosim_available())
    for quantity, value, unit, note in rows:
        table.add("threads", quantity, value, unit, note)
    return rows
