"""What every command line shares in how it prints: counts with their plurals, a quiet
end when the reader of its output goes away (``flexbeam info two_link | head``), and
the check of an animation's file before a run.
Imports nothing of the model (flexbeam-run imports it before an FMU loads its own)."""
import functools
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
