"""Parameter sweeps over an FMI 2.0 or 3.0 co-simulation FMU (FMPy), one row per case.

    flexbeam-sweep FMU --param NAME=SPEC [--param ...] --outputs A,B --t-end T
                   [--workers N] [--backend serial|processes|dask] [--scheduler ADDRESS]
                   --out results.csv [--plot summary.png]

(``python sweep.py ...`` in a checkout.) SPEC is a list (0,0.1,0.26; rk4,verlet) or a
range start:stop:count[:lin|log] (1e2:1e4:9:log); several --param make a grid. Example:

    flexbeam-sweep build/two_link.fmu --param beam1.EI=1e2:1e4:5:log \\
        --param solver.method=rk4,verlet --outputs beam2.flex.displacement,joint2.angle \\
        --t-end 1 --out results.csv --plot summary.png

The CSV has, per case: case, the parameters, status (ok/failed), message, and
<output>.min, .max, .final for each output, energy.error and wall_time.
The same sweep from Python: ``from flexbeam_tools.sweep import run_sweep``.
"""
import argparse
import os
import time
from pathlib import Path

from . import (BACKENDS, SpecError, plot_summary, read_cases_csv, read_input_csv, run_sweep,
               write_series_csv, write_table)
from ..console import closed_pipe_quiet
from .spec import parse_assignment


def build_parser():
    p = argparse.ArgumentParser(
        allow_abbrev=False,
        description="Parameter sweeps over an FMU with FMPy.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="SPEC: a list (0,0.1,0.26 or rk4,verlet) or a range start:stop:count[:lin|log] "
               "(1e2:1e4:9:log). Several --param make a grid (the first varies slowest).")
    p.add_argument("fmu", help="the FMU (FMI 2.0 or 3.0 co-simulation)")
    p.add_argument("--param", action="append", default=[], metavar="NAME=SPEC",
                   help="a swept parameter (repeatable)")
    p.add_argument("--cases", metavar="CSV",
                   help="a list of start-value sets: header of names, one row per case "
                        "(crossed with the --param grid)")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                   help="a start value for every case (repeatable)")
    p.add_argument("--outputs", help="outputs to record and summarise, comma-separated "
                                     "(default: all outputs)")
    p.add_argument("--t-end", type=float,
                   help="stop time [s] (default: the FMU's DefaultExperiment)")
    p.add_argument("--output-interval", type=float,
                   help="communication step and sampling interval [s] (default: the FMU's "
                        "DefaultExperiment step)")
    p.add_argument("--input", metavar="CSV",
                   help="input signals: a 'time' column and one column per FMU input")
    p.add_argument("--backend", choices=BACKENDS, default=None,
                   help="where cases run (default: processes; dask with --scheduler)")
    p.add_argument("--workers", type=int, help="worker processes (default: the number of cores)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="a dask.distributed scheduler (e.g. tcp://host:8786); without it "
                        "--backend dask starts a LocalCluster of --workers processes")
    p.add_argument("--out", required=True,
                   help="results table: .csv (one row per case) or .npz (table + time series)")
    p.add_argument("--series", metavar="FILE",
                   help="also save every case's time series: .npz (compact) or .csv (long)")
    p.add_argument("--plot", metavar="PNG", help="plot a summary figure over the swept parameters")
    p.add_argument("--plot-value", metavar="COLUMN",
                   help="the column to plot (default: <first output>.max)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    return p


@closed_pipe_quiet
def main(argv=None):
    args = build_parser().parse_args(argv)
    if not Path(args.fmu).exists():
        raise SystemExit(f"error: {args.fmu}: no such FMU (build one with "
                         f"'flexbeam-build SCENE.toml -o {args.fmu}')")
    backend = args.backend or ("dask" if args.scheduler else "processes")
    if args.scheduler and backend != "dask":
        raise SystemExit("error: --scheduler needs --backend dask")
    try:
        params = dict(parse_assignment(item) for item in args.param)
        fixed = dict(parse_assignment(item) for item in args.set)
        cases = read_cases_csv(args.cases) if args.cases else None
        signals = read_input_csv(args.input) if args.input else None
        want_series = bool(args.series) or args.out.endswith(".npz")
        start = time.perf_counter()
        result = run_sweep(args.fmu, params, cases=cases, outputs=args.outputs,
                           t_end=args.t_end, output_interval=args.output_interval,
                           start_values=fixed, input=signals, backend=backend,
                           workers=args.workers, scheduler=args.scheduler,
                           series=want_series, progress=not args.no_progress)
        wall = time.perf_counter() - start
    except (SpecError, ValueError, KeyError) as exc:
        raise SystemExit(f"error: {exc}") from None
    n, failed = len(result), len(result.failed)
    workers = args.workers or os.cpu_count()
    print(f"{n} cases in {wall:.2f} s ({n / wall:.2f} cases/s, backend {backend}, "
          f"{workers if backend != 'serial' else 1} worker(s)); {n - failed} ok, {failed} failed")
    write_table(result, args.out)
    print(f"wrote {args.out}")
    if args.series:
        if args.series.endswith(".csv"):
            write_series_csv(result, args.series)
        else:
            from . import write_npz
            write_npz(result, args.series)
        print(f"wrote {args.series}")
    if args.plot:
        try:
            plot_summary(result, args.plot, value=args.plot_value)
        except KeyError as exc:
            raise SystemExit(f"error: {exc.args[0]}") from None
        print(f"wrote {args.plot}")
    if failed:
        print(result.failure_report())
    return 0

