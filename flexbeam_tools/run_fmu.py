"""Simulate an FMU of a scene (FMI 2.0 or 3.0) with FMPy, print the result, save a plot.

    flexbeam-run [FMU] [--stop-time T] [--step H] [--set NAME=VALUE ...]
                 [--input signals.csv] [--out result.csv] [--plot result.png]
                 [--interface cs|me] [--tolerance RTOL] [--animate arm.gif] [--magnify K]

(``python run_fmu.py ...`` in a checkout.) Defaults: build/two_link.fmu (in the
working folder), the FMU's default experiment, co-simulation. The input CSV (a
time column and one column per FMU input, e.g. joint1.torque; a repeated time
is a jump) is passed to fmpy.simulate_fmu, which sets the inputs at every
communication point; a column that is not an input is refused before the run.
``--interface me`` runs Model Exchange with FMPy's CVODE, at ``--tolerance`` or the
FMU's declared tolerance. A run that stops before the stop time (the FMU refused a
step: FMPy's FMI 2.0 master then ends the run without raising) fails with the FMU's
message.
"""
import argparse
import sys
import time
from pathlib import Path

import numpy as np  # one BLAS thread: set by the package, before numpy loads

from .console import (add_picture_options, animation_problem, closed_pipe_quiet,
                      wants_pictures, write_pictures)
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


INTERFACES = {"cs": "CoSimulation", "me": "ModelExchange"}
NAMES = {"cs": "co-simulation", "me": "Model Exchange"}


def column_names(signals):
    return signals.dtype.names


@closed_pipe_quiet
def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], allow_abbrev=False)
    parser.add_argument("fmu", nargs="?", default=str(DEFAULT_FMU),
                        help=f"the FMU (default {DEFAULT_FMU})")
    parser.add_argument("--stop-time", type=float, help="end time [s] (default: the FMU's)")
    parser.add_argument("--step", type=float, help="communication step [s] (default: the FMU's)")
    parser.add_argument("--set", action="append", metavar="NAME=VALUE", default=[],
                        help="start value of a parameter, e.g. --set beam1.EI=2e3")
    parser.add_argument("--input", help="CSV of input signals (time + one column per input)")
    parser.add_argument("--out", help="write the result to this CSV")
    add_picture_options(parser)
    parser.add_argument("--interface", choices=list(INTERFACES), default="cs",
                        help="cs: co-simulation (default, the FMU's own integrator); me: Model "
                             "Exchange (FMPy's CVODE)")
    parser.add_argument("--tolerance", type=float, default=None, metavar="RTOL",
                        help="relative tolerance of Model Exchange's CVODE, and of an "
                             "adaptive solver.method in co-simulation (default: the FMU's "
                             "declared one)")
    parser.add_argument("--quiet", action="store_true", help="no progress display (stderr)")
    args = parser.parse_args(argv)

    import fmpy
    from .sweep import read_input_csv
    from .sweep.signals import check_input_columns

    if args.animate and animation_problem(args.animate):
        print(f"{parser.prog}: {animation_problem(args.animate)}", file=sys.stderr)
        return 1
    if not Path(args.fmu).is_file():
        print(f"{parser.prog}: {args.fmu} does not exist; build it with flexbeam-build SCENE.toml "
              f"-o {args.fmu} (python build_fmu.py in a checkout)", file=sys.stderr)
        return 1
    md = fmpy.read_model_description(args.fmu)
    interface = INTERFACES[args.interface]
    if getattr(md, "modelExchange" if args.interface == "me" else "coSimulation") is None:
        print(f"{parser.prog}: {args.fmu} has no {NAMES[args.interface]} interface; build it "
              f"with flexbeam-build --interfaces cs,me", file=sys.stderr)
        return 1
    try:
        settings = start_values(args.set, md)
        signals = read_input_csv(args.input) if args.input else None
        if signals is not None:
            check_input_columns(column_names(signals), md, args.input)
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
        recorded = [v.name for v in md.modelVariables if v.causality == "output"] + \
            ([c for c in column_names(signals) if c != "time"] if signals is not None else [])
        result = fmpy.simulate_fmu(args.fmu, fmi_type=interface, stop_time=args.stop_time,
                                   output=recorded,
                                   output_interval=step, relative_tolerance=args.tolerance,
                                   start_values=settings, input=signals,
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
    if t[-1] < t1 - 1e-9 * max(1.0, abs(t1)):
        # FMPy's FMI 2.0 master ends a run on fmi2Discard (or a terminate request) without
        # raising: the result stops short, and the FMU said why
        print(f"{parser.prog}: the run stopped at t = {t[-1]:g} s, before the stop time "
              f"{t1:g} s: the FMU refused a step", file=sys.stderr)
        for message in messages:
            print(f"  {message}", file=sys.stderr)
        return 1
    tolerance = args.tolerance if args.tolerance is not None else \
        (ex.tolerance if ex and ex.tolerance else None)
    how = f"FMPy's CVODE, rtol {float(tolerance):g}" if args.interface == "me" and tolerance \
        else "FMPy"
    print(f"{md.modelName}: FMI {md.fmiVersion} {NAMES[args.interface]}, simulated {t[0]:g} "
          f"to {t[-1]:g} s in {len(t) - 1} steps with {how} ({wall:.2f} s wall)")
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
    if wants_pictures(args):
        # after the run: the FMU loads its own model
        from .plotting import beams_of
        defaults = {v.name: v.start for v in md.modelVariables if v.causality == "parameter"}
        lengths = {b: float(settings.get(f"{b}.length", defaults.get(f"{b}.length")))
                   for b in beams_of(columns)}
        inputs = {n: columns.pop(n) for n in list(columns) if signals is not None
                  and n in column_names(signals)}
        write_pictures(args, md.modelName, t, columns, lengths, inputs)
    return 0

