"""Command line: ``flexbeam simulate SCENE ...``, ``flexbeam linearize SCENE ...`` and
``flexbeam spin-profile ...`` (or ``python -m model simulate ...``)."""
import argparse
import csv
import math
import os
import sys
import time

import numpy as np

from model import (DivergenceError, InputSignals, SceneError, WorkLimitError, assemble,
                   load_scene, simulate)
from model.scene.profiles import spin_up
from model.scene.schema import METHODS

from .plotting import plot_run
from .progress import Progress


def parse_value(text):
    """Numbers as numbers, anything else (solver.method, axial) as text."""
    try:
        return int(text)
    except ValueError:
        pass
    try:
        return float(text)
    except ValueError:
        return text


def parse_settings(items):
    settings = {}
    for item in items or []:
        name, sep, value = item.partition("=")
        if not sep or not name:
            raise SceneError(f"--set {item!r}: expected NAME=VALUE. Fix: e.g. --set beam1.EI=2e3.")
        settings[name.strip()] = parse_value(value.strip())
    return settings


def write_csv(path, names, times, rows):
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["time"] + names)
        for t, row in zip(times, rows):
            w.writerow([repr(float(t))] + [repr(float(v)) for v in row])


def cmd_simulate(args):
    settings = parse_settings(args.set)
    # --method and --dt are the scene's solver settings: checked like any other
    if args.method is not None:
        settings["solver.method"] = args.method
    if args.dt is not None:
        settings["solver.dt"] = args.dt
    scene = load_scene(args.scene, overrides=settings)
    model = assemble(scene)
    t_end = scene.experiment.stop_time if args.t_end is None else args.t_end
    if not t_end > scene.experiment.start_time:
        raise SystemExit(f"error: --t-end {t_end:g} is not after the scene's start_time "
                         f"{scene.experiment.start_time:g}. Fix: give a later end time.")
    signals = None
    if args.input:
        signals = InputSignals.from_csv(args.input)
        signals.check_names(model.input_names)
    progress = Progress(t_end, "s simulated", scene.name, start=scene.experiment.start_time,
                        quiet=args.quiet)
    start = time.perf_counter()
    try:
        times, rows, sim = simulate(model, t_end, interval=args.output_interval, signals=signals,
                                    progress=progress)
    except (DivergenceError, WorkLimitError) as exc:
        raise SystemExit(f"error: {exc}") from None
    finally:
        progress.close()
    for warning in sim.warnings:
        print(f"warning: {warning}", file=sys.stderr)
    wall = time.perf_counter() - start
    final = dict(zip(sim.output_names, rows[-1]))
    print(f"{scene.name}: {sim.integrator.name}, dt = {sim.integrator.dt:g} s, "
          f"{sim.steps} steps, {sim.evaluations} force evaluations, "
          f"{wall:.3f} s wall for {t_end - times[0]:g} s simulated")
    e0 = rows[0, sim.output_index["energy.total"]]
    print(f"energy balance at the end: {sim.energy_balance():.3e} J "
          f"(initial total energy {e0:.6g} J)")
    for name in sim.output_names:
        print(f"  {name:28s} {final[name]: .9g}")
    if args.out:
        write_csv(args.out, sim.output_names, times, rows)
        print(f"wrote {args.out}")
    if args.plot:
        plot_run(args.plot, scene.name, times, dict(zip(sim.output_names, rows.T)))
        print(f"wrote {args.plot}")
    return 0


def names(text):
    """An argparse type: comma-separated names."""
    return [n.strip() for n in text.split(",") if n.strip()]


def pair(text):
    """An argparse type: INPUT:OUTPUT."""
    u, sep, y = text.partition(":")
    if not sep or not u.strip() or not y.strip():
        raise argparse.ArgumentTypeError(f"{text!r} is not INPUT:OUTPUT, e.g. "
                                         f"hub.torque:link.tip.y")
    return u.strip(), y.strip()


def cmd_linearize(args):
    from model import LinearizeError, linearize

    from .plotting import plot_bode, plot_modes
    scene = load_scene(args.scene, overrides=parse_settings(args.set))
    model = assemble(scene)
    signals = None
    if args.input:
        signals = InputSignals.from_csv(args.input)
        signals.check_names(model.input_names)
    if args.bode and not args.pair:
        raise SystemExit("error: --bode needs at least one --pair INPUT:OUTPUT. Fix: e.g. "
                         "--pair hub.torque:link.tip.y")
    start = time.perf_counter()
    try:
        lm = linearize(model, inputs=args.inputs, outputs=args.outputs,
                       equilibrium=args.equilibrium, at=args.at, signals=signals)
        for u, y in args.pair or []:
            for name, have, what in ((u, lm.input_names, "inputs"),
                                     (y, lm.output_names, "outputs")):
                if name not in have:
                    raise LinearizeError(f"--pair {u}:{y}: {name} is not among the linear "
                                         f"model's {what} ({', '.join(have) or 'none'})")
    except (DivergenceError, WorkLimitError, LinearizeError) as exc:
        raise SystemExit(f"error: {exc}") from None
    wall = time.perf_counter() - start
    where = "the static equilibrium" if args.equilibrium else f"t = {lm.time:g} s"
    print(f"{scene.name}: linear model at {where}: {len(lm.state_names)} states, "
          f"{len(lm.input_names)} inputs, {len(lm.output_names)} outputs "
          f"({wall:.3f} s wall)")
    if args.modes:
        print(f"  {'mode':>4s} {'frequency [Hz]':>15s} {'damping ratio':>14s}  "
              f"largest-moving node")
        for k, m in enumerate(lm.modes(args.modes), start=1):
            kind = "  (rigid-body mode)" if m.frequency_hz == 0 else \
                ("  (real eigenvalue)" if m.eigenvalue.imag == 0 else "")
            print(f"  {k:4d} {m.frequency_hz:15.6g} {m.damping_ratio:14.4g}  {m.node}{kind}")
    try:
        if args.out:
            lm.save(args.out)
            print(f"wrote {args.out}")
        if args.plot_modes:
            plot_modes(args.plot_modes, model, lm, args.modes or 4, where)
            print(f"wrote {args.plot_modes}")
        if args.bode:
            plot_bode(args.bode, lm, args.pair,
                      title=f"{scene.name}: frequency response at {where}")
            print(f"wrote {args.bode}")
    except LinearizeError as exc:
        raise SystemExit(f"error: {exc}") from None
    return 0


def cmd_spin_profile(args):
    n = int(round(args.t_end / args.dt))
    t = np.linspace(0.0, args.t_end, n + 1)
    angle, rate, acc = spin_up(t, args.omega, args.period)
    j = args.joint
    write_csv(args.out, [f"{j}.angle", f"{j}.rate", f"{j}.acceleration"], t,
              np.column_stack([angle, rate, acc]))
    print(f"wrote {args.out}: spin-up to {args.omega:g} rad/s over {args.period:g} s, "
          f"{n + 1} samples")
    return 0


def finite(text):
    """An argparse type: a finite number."""
    value = float(text)
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
    return value


def positive(text):
    """An argparse type: a finite number > 0."""
    value = finite(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f"{text!r} is not > 0")
    return value


def build_parser(prog=None):
    p = argparse.ArgumentParser(prog=prog,
                                description="Planar flexible-beam networks (Lee's method).")
    sub = p.add_subparsers(dest="command", required=True)
    s = sub.add_parser("simulate", help="simulate a scene and write its outputs")
    s.add_argument("scene", help="scene file (TOML)")
    s.add_argument("--t-end", type=finite, default=None,
                   help="end time [s] (default: the scene's stop_time)")
    s.add_argument("--method", choices=list(METHODS), default=None,
                   help="integrator (default: the scene's solver.method)")
    s.add_argument("--dt", type=float, default=None,
                   help="internal step [s] (default: the scene's solver.dt)")
    s.add_argument("--set", action="append", metavar="NAME=VALUE",
                   help="set a parameter, e.g. --set beam1.EI=2e3 (repeatable)")
    s.add_argument("--input", help="CSV of input signals: a time column and one column per input")
    s.add_argument("--output-interval", type=positive, default=1e-3,
                   help="output sampling interval [s] (default 1e-3)")
    s.add_argument("--out", help="write the outputs to this CSV")
    s.add_argument("--plot", help="save a plot of tip paths, flexural displacements and "
                                  "energies (PNG)")
    s.add_argument("--quiet", action="store_true",
                   help="no progress display and no note on compiling (stderr)")
    s.set_defaults(run=cmd_simulate)
    li = sub.add_parser("linearize", help="linear model (A, B, C, D), modes and Bode plots "
                                          "of a scene at an operating point")
    li.add_argument("scene", help="scene file (TOML)")
    li.add_argument("--set", action="append", metavar="NAME=VALUE",
                    help="set a parameter, e.g. --set beam1.EI=2e3 (repeatable)")
    li.add_argument("--inputs", type=names, metavar="NAMES",
                    help="comma-separated input names (default: all)")
    li.add_argument("--outputs", type=names, metavar="NAMES",
                    help="comma-separated output names (default: all)")
    point = li.add_mutually_exclusive_group()
    point.add_argument("--equilibrium", action="store_true",
                       help="about the static equilibrium under the held inputs and gravity")
    point.add_argument("--at", type=finite, default=None, metavar="T",
                       help="about the state of a run to T [s] (default: the start time)")
    li.add_argument("--input", help="CSV of input signals: a time column and one column per "
                                    "input (the run to T; with --equilibrium, the values at "
                                    "the start are held)")
    li.add_argument("--out", help="write A, B, C, D, the names, x0, u0, y0 and the modes "
                                  "(.npz or .mat)")
    li.add_argument("--modes", type=int, default=0, metavar="N",
                    help="print the N lowest modes: frequency, damping ratio, largest-moving "
                         "node")
    li.add_argument("--plot-modes", metavar="FILE.png",
                    help="draw the mode shapes on the arm (the --modes N lowest, default 4)")
    li.add_argument("--bode", metavar="FILE.png",
                    help="plot magnitude and phase of the --pair responses")
    li.add_argument("--pair", type=pair, action="append", metavar="INPUT:OUTPUT",
                    help="an input-output pair of the Bode plot (repeatable)")
    li.set_defaults(run=cmd_linearize)
    sp = sub.add_parser("spin-profile", help="write the spin-up hub motion as an input CSV")
    sp.add_argument("--omega", type=float, default=4.0, help="final hub rate [rad/s]")
    sp.add_argument("--period", type=float, default=15.0, help="spin-up time T [s]")
    sp.add_argument("--t-end", type=float, default=20.0, help="end time [s]")
    sp.add_argument("--dt", type=float, default=1e-3, help="sample interval [s]")
    sp.add_argument("--joint", default="joint1", help="motion joint name")
    sp.add_argument("--out", required=True, help="CSV file to write")
    sp.set_defaults(run=cmd_spin_profile)
    return p


def main(argv=None, prog=None):
    """The command line; ``prog`` names it in usage and errors (default: the program's
    own name, ``flexbeam`` for the installed command)."""
    args = build_parser(prog).parse_args(argv)
    if getattr(args, "quiet", False):
        os.environ["FLEXBEAM_QUIET"] = "1"  # model.physics.compiled's notes
    try:
        return args.run(args)
    except SceneError as exc:  # a bad scene or --set: one line, never a traceback
        raise SystemExit(f"error: {exc}") from None
