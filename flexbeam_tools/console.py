"""What every command line shares in how it prints: counts with their plurals, a quiet
end when the reader of its output goes away (``flexbeam info two_link | head``), the
numbers its options take, and the pictures of a run (the options, the check of an
animation's file before a run, writing them after it).
Imports nothing of the model (flexbeam-run imports it before an FMU loads its own)."""
import argparse
import functools
import math
import os
import shutil
import sys


def plural(count, word):
    """``1 input``, ``2 inputs``."""
    return f"{count} {word}{'' if count == 1 else 's'}"


def closed_pipe_quiet(main):
    """``main`` ending quietly when its reader goes away: no BrokenPipeError traceback,
    the rest of the output dropped, exit status 1 (as Python's documentation has it)."""
    @functools.wraps(main)
    def run(*args, **kwargs):
        try:
            status = main(*args, **kwargs)
            sys.stdout.flush()  # here, not at exit, where a closed pipe is a traceback
            return status
        except BrokenPipeError:
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
            return 1
    return run


def animation_problem(path):
    """Why an animation cannot be written to ``path`` (checked before a run), or None: a
    .gif always can (pillow), an .mp4 where ffmpeg is installed."""
    suffix = str(path).rsplit(".", 1)[-1].lower()
    if suffix == "mp4" and shutil.which("ffmpeg") is None:
        return f"{path}: an .mp4 needs ffmpeg, which is not installed. Fix: give a .gif"
    if suffix not in ("gif", "mp4"):
        return f"{path}: give a .gif (or an .mp4 where ffmpeg is installed)"
    return None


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


def add_picture_options(parser):
    """--plot, --animate and --magnify: the pictures of a run (write_pictures)."""
    parser.add_argument("--plot", help="save a picture of the run (PNG): the arm at six "
                                       "instants over its tip paths, the inputs, the flexural "
                                       "displacements, the energy balance")
    parser.add_argument("--animate", metavar="FILE.gif",
                        help="animate the arm (.gif; .mp4 where ffmpeg is installed)")
    parser.add_argument("--magnify", type=positive, default=None, metavar="K",
                        help="draw the flexural deflection K times larger in --plot and "
                             "--animate (default: what makes it visible; the picture says K)")


def wants_pictures(args):
    return bool(args.plot or args.animate)


def write_pictures(args, title, times, columns, lengths, inputs):
    """The pictures add_picture_options asked for, of a run's outputs (``columns``, by
    name), the beams' ``lengths`` and the ``inputs`` (by name). Imports the plotting
    module only here: it imports the model, which flexbeam-run must not before the FMU."""
    from .plotting import animate_run, plot_run
    if args.plot:
        plot_run(args.plot, title, times, columns, lengths, inputs, magnify=args.magnify)
        print(f"wrote {args.plot}")
    if args.animate:
        animate_run(args.animate, title, times, columns, lengths, magnify=args.magnify)
        print(f"wrote {args.animate}")
