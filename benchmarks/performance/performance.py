"""Performance benchmark: cost per evaluation, scaling with the mesh, the FMU through
FMPy and a C host, compilation, a peer code (Exudyn) at equal accuracy with free steps
and on the co-simulation grid, instances in parallel threads, memory.

    python benchmarks/performance/performance.py [--quick]
        [--parts eval,scaling,fmu,compile,exudyn,grid,threads,memory,startup]
        [--fmu FMU] [--baseline REV] [--json OUT.json] [--plot docs/scaling.png]

Runs the parts (one module each) and prints one table of everything they measured
(and writes the scaling plot); ``--results`` also writes it to
benchmarks/results/performance.txt (a run of some parts: performance_<parts>.txt). Times are the CPU time of the one thread that does
all the work (numba loops, the FMU's runtime and Python slave, Exudyn's C++ with one
thread): on a loaded machine that leaves out the time spent waiting for a core (the
eval part notes the wall time too). Only ``compile`` (in fresh processes) is wall
time. Every time is the best of several repeats, every ratio between times measured
in the same run, interleaved.

Parts (``benchmarks/performance/perf_<module>.py``, and two scripts of
``benchmarks/fmu/``; the environment is set up once, in ``benchmarks/lib/_setup.py``,
and the models they share are in ``benchmarks/lib/_models.py``):

- ``eval`` (perf_evaluation): one evaluation inside the compiled RK4 and Verlet
  loops and from Python, 8 and 32 elements per beam, both discretisations;
- ``scaling`` (perf_scaling): 4 to 256 elements per beam, and the plot;
- ``fmu`` (fmu_overhead): two_link through ``fmpy.simulate_fmu`` against
  ``model.simulate``, and a doStep's cost in simulate_fmu, FMPy's FMU2Slave and a C
  host against the compiled work alone, beside the FMPy floor (a native FMU that
  does no work (benchmarks/fmu/fmu_overhead.py, which also runs alone);
- ``compile`` (perf_compile): cold and warm numba cache, in process and in the FMU;
- ``exudyn`` (perf_exudyn): the cheapest settings of each code per tip accuracy,
  Exudyn with free steps;
- ``grid`` (perf_grid): the same on the co-simulation grid (outputs every 1 ms, no
  step longer than 1 ms for either code), with the FMPy floor;
- ``threads`` (fmu_threads): throughput of 1, 2, 4 FMU instances in threads (FMPy)
  and of 2 slaves in one libcosim execution, and threaded results against
  sequential ones (benchmarks/fmu/fmu_threads.py, which also runs alone);
- ``memory`` (perf_memory): bytes per instance, RSS over 200 FMU instances;
- ``startup`` (perf_startup): from a fresh copy with empty caches, the first CLI run,
  the first build, the first FMU instance, simulate_fmu's fixed cost, a 200-case sweep
  beside Exudyn's (CPU seconds of fresh processes; ``--baseline REV`` adds REV's first
  runs).

``--baseline REV`` exports git revision REV of this checkout (git archive) into the
run's temporary folder, builds its two_link FMU with its own build_fmu.py, and the
``fmu`` and ``threads`` parts measure it beside this checkout's FMU, interleaved in
the same run: a speed-up is then the ratio of two builds measured together.
"""
import argparse
import importlib
import json
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "lib"))  # _setup does the rest
import _setup  # noqa: E402,F401,I001  (the environment: before numpy loads BLAS)
from _results import named, recorded, results_option  # noqa: E402
from _setup import ROOT
from _timing import Table

#: part name -> its module; each module's run(table, args, workdir) adds its rows
PARTS = {"eval": "perf_evaluation", "scaling": "perf_scaling", "fmu": "fmu_overhead",
         "compile": "perf_compile", "exudyn": "perf_exudyn", "grid": "perf_grid",
         "threads": "fmu_threads", "memory": "perf_memory", "startup": "perf_startup"}


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true", help="fewer repeats, smaller meshes and searches")
    p.add_argument("--parts", default=",".join(PARTS), help=f"comma-separated: {','.join(PARTS)}")
    p.add_argument("--fmu", help="use this two_link FMU instead of building one")
    p.add_argument("--baseline", metavar="REV",
                   help="also build the two_link FMU of this git revision and measure it "
                        "beside this checkout's (parts fmu, threads; startup: its first runs)")
    p.add_argument("--plot", default=str(ROOT / "docs" / "scaling.png"),
                   help="scaling plot ('' for none)")
    p.add_argument("--cache", default=str(ROOT / "build" / "benchmarks"),
                   help="where the reference trajectories are cached")
    p.add_argument("--json", help="also write the table as JSON")
    results_option(p, "performance")
    a = p.parse_args(argv)
    parts = [x.strip() for x in a.parts.split(",") if x.strip()]
    unknown = set(parts) - set(PARTS)
    if unknown:
        p.error(f"unknown part(s) {', '.join(sorted(unknown))}; parts: {', '.join(PARTS)}")
    with recorded(a.results, named("performance", parts, PARTS)):
        table = Table()
        started = time.perf_counter()
        with tempfile.TemporaryDirectory(prefix="flexbeam_bench_") as work:
            for part in PARTS:  # in this order, whatever the order given
                if part in parts:
                    importlib.import_module(PARTS[part]).run(table, a, work)
        print()
        print(f"flexbeam performance ({'quick' if a.quick else 'full'} run, "
              f"{time.perf_counter() - started:.0f} s; {os.cpu_count()} cores, load "
              f"{os.getloadavg()[0]:.2f}; numba {__import__('numba').__version__})")
        print(table.render())
        if a.json:
            Path(a.json).write_text(json.dumps([list(map(str, r)) for r in table.rows], indent=1))
        return 0


if __name__ == "__main__":
    sys.exit(main())
