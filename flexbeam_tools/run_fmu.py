"""Simulate an FMU of a scene (FMI 2.0 or 3.0) with FMPy, print the result, save a plot.

    flexbeam-run [FMU] [--stop-time T] [--step H] [--set NAME=VALUE ...]
                 [--input signals.csv] [--out result.csv] [--plot result.png]

(``python run_fmu.py ...`` in a checkout.) Defaults: build/two_link.fmu (in the
working folder), the FMU's default experiment. The input CSV (a
time column and one column per FMU input, e.g. joint1.torque; a repeated time
is a jump) is passed to fmpy.simulate_fmu, which sets the inputs at every
communication point.
"""
import argparse
import sys
import time
from pathlib import Path

import numpy as np  # one BLAS thread: set by the package, before numpy loads

from .progress import Progress

DEFAULT_FMU = Path("build") / "two_link.fmu"  # where build_fmu.py puts the default scene's


def start_values(items, model_description):
    """``--set NAME=VALUE`` items typed by the FMU's own variables (Real, Integer,
    Boolean, String), as sweeps type theirs: a name the FMU does not have, or a value
    of the wrong type, is an error that says so before anything runs."""
    from .sweep.spec import parse_assignment, resolve_values
    pairs = dict(parse_assignment(item, form="NAME=VALUE, e.g. --set beam1.EI=2e3")
                 for item in items)
    return resolve_values(pairs, model_description)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("fmu", nargs="?", default=str(DEFAULT_FMU),
                        help=f"the FMU (default {DEFAULT_FMU})")
    parser.add_argument("--stop-time", type=float, help="end time [s] (default: the FMU's)")
    parser.add_argument("--step", type=float, help="communication step [s] (default: the FMU's)")
    parser.add_argument("--set", action="append", metavar="NAME=VALUE", default=[],
                        help="start value of a parameter, e.g. --set beam1.EI=2e3")
    parser.add_argument("--input", help="CSV of input signals (time + one column per input)")
    parser.add_argument("--out", help="write the result to this CSV")
    parser.add_argument("--plot", help="save a plot (PNG)")
    parser.add_argument("--quiet", action="store_true", help="no progress display (stderr)")
    args = parser.parse_args(argv)

    import fmpy
    from .sweep import read_input_csv

    if not Path(args.fmu).is_file():
        print(f"{parser.prog}: {args.fmu} does not exist; build it with flexbeam-build SCENE.toml "
              f"-o {args.fmu} (python build_fmu.py in a checkout)", file=sys.stderr)
        return 1
    md = fmpy.read_model_description(args.fmu)
    try:
        values = start_values(args.set, md)
        signals = read_input_csv(args.input) if args.input else None
    except (ValueError, OSError) as exc:  # SpecError is a ValueError
        print(f"{parser.prog}: {exc}", file=sys.stderr)
        return 1
    ex = md.defaultExperiment
    step = args.step or (float(ex.stepSize) if ex and ex.stepSize else None)
    t0 = float(ex.startTime) if ex and ex.startTime else 0.0
    t1 = args.stop_time if args.stop_time is not None else \
        (float(ex.stopTime) if ex and ex.stopTime else t0 + 1.0)
    progress = Progress(t1, "s simulated", md.modelName, start=t0, quiet=args.quiet)
    messages = []
    start = time.perf_counter()
    try:
        result = fmpy.simulate_fmu(args.fmu, stop_time=args.stop_time, output_interval=step,
                                   start_values=values, input=signals,
                                   debug_logging=True,  # the message is the last argument
                                   logger=lambda *a: messages.append(a[-1].decode()),
                                   step_finished=lambda t, recorder: progress(t) or True)
    except Exception as exc:  # FMPy raises on an error status; the FMU logged why
        progress.close()
        print(f"{parser.prog}: {exc}", file=sys.stderr)
        for message in messages:
            print(f"  {message}", file=sys.stderr)
        return 1
    progress.close()
    wall = time.perf_counter() - start
    columns = {name: result[name] for name in result.dtype.names if name != "time"}
    t = result["time"]
    print(f"{md.modelName}: simulated {t[0]:g} to {t[-1]:g} s in {len(t) - 1} steps with FMPy "
          f"({wall:.2f} s wall)")
    for message in messages:
        print(f"  FMU: {message}")
    if "energy.total" in columns:
        balance = (columns["energy.total"] - columns["energy.total"][0]
                   - columns["energy.input_work"] + columns["energy.dissipated"])
        print(f"energy balance E - E0 - W_in + W_diss: max |{np.max(np.abs(balance)):.3e}| J "
              f"(initial total energy {columns['energy.total'][0]:.6g} J)")
    for name, values in columns.items():
        print(f"  {name:28s} {values[-1]: .9g}")
    if args.out:
        with open(args.out, "w") as f:
            f.write(",".join(result.dtype.names) + "\n")
            for row in result:
                f.write(",".join(repr(float(v)) for v in row) + "\n")
        print(f"wrote {args.out}")
    if args.plot:
        from .plotting import plot_run  # after the run: the FMU loads its own model
        plot_run(args.plot, md.modelName, t, columns)
        print(f"wrote {args.plot}")
    return 0

