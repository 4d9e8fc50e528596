"""Command line: ``flexbeam simulate SCENE ...``, ``flexbeam linearize SCENE ...``,
``flexbeam scenes``, ``flexbeam info SCENE`` and ``flexbeam spin-profile ...`` (or
``python -m model simulate ...``). SCENE is a scene file or a bundled scene's name."""
import argparse
import csv
import os
import sys
import time

import numpy as np

from model import (DivergenceError, InputSignals, SceneError, WorkLimitError, assemble,
                   load_scene, simulate)
from model.scene.profiles import spin_up
from model.scene.schema import BEAM, BODY, METHODS, SCENE, SOLVER, joint_section

from . import bundled
from .console import (add_picture_options, animation_problem, closed_pipe_quiet, finite,
                      plural, positive, wants_pictures, write_pictures)
from .progress import Progress

#: where the parameters of --set come from, as an error names it
FROM_SET = "from --set"


def load(args, settings=None):
    """The scene of ``args.scene`` (a file or a bundled scene's name) with the
    parameters of ``settings`` (default: --set), an error naming them if they are bad."""
    settings = parse_settings(args.set) if settings is None else settings
    return load_scene(bundled.scene_file(args.scene), overrides=settings, origin=FROM_SET)


def read_signals(path, model):
    """The input signals of a CSV file, checked against the model's inputs before
    anything runs: a bad file or a column that is no input is one line (SystemExit)."""
    try:
        signals = InputSignals.from_csv(path)
        signals.check_names(model.input_names)
    except (ValueError, OSError) as exc:
        raise SystemExit(f"error: {exc}") from None
    return signals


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
    scene = load(args, settings)
    model = assemble(scene)
    t_end = scene.experiment.stop_time if args.t_end is None else args.t_end
    if not t_end > scene.experiment.start_time:
        raise SystemExit(f"error: --t-end {t_end:g} is not after the scene's start_time "
                         f"{scene.experiment.start_time:g}. Fix: give a later end time.")
    signals = read_signals(args.input, model) if args.input else None
    if args.animate and animation_problem(args.animate):
        raise SystemExit(f"error: {animation_problem(args.animate)}")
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
    if wants_pictures(args):
        inputs = {name: np.array([signals.value(name, t) for t in times])
                  for name in model.input_names if name in signals.columns} if signals else {}
        write_pictures(args, scene.name, times, dict(zip(sim.output_names, rows.T)),
                       {name: beam.length for name, beam in scene.beams.items()}, inputs)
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

    from .plotting import animate_mode, plot_bode, plot_modes, shown_damping
    scene = load(args)
    model = assemble(scene)
    signals = read_signals(args.input, model) if args.input else None
    if args.animate_mode and not args.animate_mode[0].isdigit():
        raise SystemExit(f"error: --animate-mode {args.animate_mode[0]}: give the mode's "
                         f"number, then the file: --animate-mode 1 mode1.gif")
    if args.bode and not args.pair:
        if not model.input_names:
            raise SystemExit(f"error: --bode: {scene.name} has no inputs, so no frequency "
                             f"response. Fix: a scene with a torque, motion or load input")
        raise SystemExit(f"error: --bode needs at least one --pair INPUT:OUTPUT. Fix: e.g. "
                         f"--pair {model.input_names[0]}:{output_names(model)[0]} (flexbeam "
                         f"info {args.scene} lists the inputs and outputs)")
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
    print(f"{scene.name}: linear model at {where}: {plural(len(lm.state_names), 'state')}, "
          f"{plural(len(lm.input_names), 'input')}, {plural(len(lm.output_names), 'output')} "
          f"({wall:.3f} s wall)")
    if args.modes:
        print(f"  {'mode':>4s} {'frequency [Hz]':>15s} {'damping ratio':>14s}  "
              f"largest-moving node")
        for k, m in enumerate(lm.modes(args.modes), start=1):
            kind = "  (rigid-body mode)" if m.frequency_hz == 0 else \
                ("  (real eigenvalue)" if m.eigenvalue.imag == 0 else "")
            print(f"  {k:4d} {m.frequency_hz:15.6g} {shown_damping(m, lm):14.4g}  "
                  f"{m.node}{kind}")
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
        if args.animate_mode:
            number, path = args.animate_mode
            animate_mode(path, model, lm, int(number), where)
            print(f"wrote {path}")
    except LinearizeError as exc:
        raise SystemExit(f"error: {exc}") from None
    return 0


def output_names(model):
    """The names of a model's outputs, as a Simulation and the FMU have them."""
    from model.physics.outputs import output_table
    return [q.name for q in output_table(model)[0]]


def cmd_scenes(args):
    found = bundled.scenes()
    width = max(map(len, found), default=0)
    print(f"{plural(len(found), 'bundled scene')} (in {bundled.folder('scenes')}; give a "
          f"name where a command takes a scene file):")
    for name, (_, description) in found.items():
        print(f"  {name:{width}s}  {description}")
    return 0


def parameter_key(scene, name):
    """The schema key a parameter stands for (its type, unit and range)."""
    head, _, key = name.rpartition(".")
    if head in ("", "solver"):
        return (SOLVER if head else SCENE)[key]
    if head in scene.beams:
        return BEAM[key]
    if head in scene.bodies:
        return BODY[key]
    return joint_section(scene.joints[head].type)[key]


def value_range(key):
    """A key's allowed values: ``> 0``, ``>= 2, <= 4096``, ``rk4|verlet``, or ``any``."""
    if key.choices:
        return "|".join(key.choices)
    sides = [f"{op}{'=' if bound.inclusive else ''} {bound.value:g}"
             for op, bound in ((">", key.minimum), ("<", key.maximum))
             if bound is not None and abs(bound.value) < 1e100]  # not the overflow guard
    return ", ".join(sides) or "any"


def cmd_info(args):
    """The scene's variables, as ``fmpy info`` shows an FMU's: inputs, outputs,
    parameters (type, default, unit, range) and the continuous states."""
    from model import model_parameters, state_names
    from model.physics.outputs import output_table
    scene = load(args)
    model = assemble(scene)
    print(f"{scene.name}: {scene.description or 'no description'}")
    print(f"  from {bundled.scene_file(args.scene)}; experiment {scene.experiment.start_time:g} "
          f"to {scene.experiment.stop_time:g} s, step {scene.experiment.step:g} s; "
          f"solver {scene.solver.method}")

    def table(title, rows, header):
        print(f"\n{title}")
        if not rows:
            return
        widths = [max(len(str(r[k])) for r in [header, *rows]) for k in range(len(header))]
        for row in [header, *rows]:
            print("  " + "  ".join(f"{str(v):{w}s}" for v, w in zip(row, widths)).rstrip())

    inputs = model.input_quantities
    defaults = model.default_inputs()
    table(plural(len(inputs), "input") + (" (held over each step; a CSV column each)"
                                          if inputs else ""),
          [(q.name, f"{d:g}", q.unit or "-", q.description) for q, d in zip(inputs, defaults)],
          ("name", "default", "unit", "description"))
    outputs = output_table(model)[0]
    table(plural(len(outputs), "output"),
          [(q.name, q.unit or "-", q.description) for q in outputs],
          ("name", "unit", "description"))
    parameters = model_parameters(model)
    table(plural(len(parameters), "parameter") + " (--set NAME=VALUE, FMU start values, sweeps)",
          [(p.name, p.type, f"{p.value:g}" if isinstance(p.value, float) else str(p.value),
            p.unit or "-", value_range(parameter_key(scene, p.name)), p.description)
           for p in parameters],
          ("name", "type", "default", "unit", "range", "description"))
    states = state_names(model)
    print(f"\n{plural(len(states), 'continuous state')} (Model Exchange, linear models): "
          f"{', '.join(states)}")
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


def build_parser(prog=None):
    import model as package
    p = argparse.ArgumentParser(prog=prog, allow_abbrev=False,
                                description="Planar flexible-beam networks (Lee's method).")
    p.add_argument("--version", action="version", version=f"%(prog)s {package.__version__}")
    sub = p.add_subparsers(dest="command", required=True)
    scene_help = "scene file (TOML), or a bundled scene's name (flexbeam scenes lists them)"
    s = sub.add_parser("simulate", help="simulate a scene and write its outputs",
                       allow_abbrev=False)
    s.add_argument("scene", help=scene_help)
    s.add_argument("--t-end", type=finite, default=None,
                   help="end time [s] (default: the scene's stop_time)")
    s.add_argument("--method", choices=list(METHODS), default=None,
                   help="integrator (default: the scene's solver.method)")
    s.add_argument("--dt", type=positive, default=None,
                   help="internal step [s] (default: the scene's solver.dt)")
    s.add_argument("--set", action="append", metavar="NAME=VALUE",
                   help="set a parameter, e.g. --set beam1.EI=2e3 (repeatable)")
    s.add_argument("--input", help="CSV of input signals: a time column and one column per input")
    s.add_argument("--output-interval", type=positive, default=1e-3,
                   help="output sampling interval [s] (default 1e-3)")
    s.add_argument("--out", help="write the outputs to this CSV")
    add_picture_options(s)
    s.add_argument("--quiet", action="store_true",
                   help="no progress display and no note on compiling (stderr)")
    s.set_defaults(run=cmd_simulate)
    li = sub.add_parser("linearize", help="linear model (A, B, C, D), modes and Bode plots "
                                          "of a scene at an operating point",
                        allow_abbrev=False)
    li.add_argument("scene", help=scene_help)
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
    li.add_argument("--animate-mode", nargs=2, metavar=("K", "FILE.gif"),
                    help="animate mode K (numbered as --modes lists them) on the arm")
    li.set_defaults(run=cmd_linearize)
    sc = sub.add_parser("scenes", help="list the bundled scenes", allow_abbrev=False)
    sc.set_defaults(run=cmd_scenes)
    inf = sub.add_parser("info", help="a scene's inputs, outputs, parameters and states",
                         allow_abbrev=False)
    inf.add_argument("scene", help=scene_help)
    inf.add_argument("--set", action="append", metavar="NAME=VALUE",
                     help="set a parameter first, e.g. --set beam1.elements=16 (repeatable)")
    inf.set_defaults(run=cmd_info)
    sp = sub.add_parser("spin-profile", help="write the spin-up hub motion as an input CSV",
                        allow_abbrev=False)
    sp.add_argument("--omega", type=float, default=4.0, help="final hub rate [rad/s]")
    sp.add_argument("--period", type=float, default=15.0, help="spin-up time T [s]")
    sp.add_argument("--t-end", type=float, default=20.0, help="end time [s]")
    sp.add_argument("--dt", type=float, default=1e-3, help="sample interval [s]")
    sp.add_argument("--joint", default="joint1", help="motion joint name")
    sp.add_argument("--out", required=True, help="CSV file to write")
    sp.set_defaults(run=cmd_spin_profile)
    return p


@closed_pipe_quiet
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
