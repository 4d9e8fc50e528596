"""Where a benchmark's printed tables go: with ``--results`` a benchmark writes what it
prints to ``benchmarks/results/<benchmark>.txt`` (or the file given), headed by the
command, the machine (CPU model, cores, load), the date and the commit it measured, and
closed by how long it took. The docs quote their numbers from these files, so every
number there says where and on what it was measured; rerunning the benchmark with
``--results`` rewrites its file.

    parser = argparse.ArgumentParser(...)
    results_option(parser, "spin_up")
    args = parser.parse_args()
    with recorded(args.results, "spin_up"):
        ...  # print the tables

A benchmark run in parts names its file after the parts it ran (``named``), so that a
run of one part does not replace the file of another.
"""
import contextlib
import datetime
import os
import platform
import shlex
import subprocess
import sys
import time
from pathlib import Path

from _setup import ROOT

RESULTS = ROOT / "benchmarks" / "results"
_DEFAULT = "benchmarks/results/<name>.txt"


def results_option(parser, name):
    """Add ``--results [FILE]`` to a benchmark's parser: without FILE, its results go to
    benchmarks/results/<name>.txt (``name`` as ``recorded`` gets it)."""
    parser.add_argument("--results", nargs="?", const=_DEFAULT, metavar="FILE",
                        help=f"also write the printed tables, headed by the machine, the date "
                             f"and the commit, to FILE (default "
                             f"benchmarks/results/{name}.txt)")


def named(name, parts, every_part):
    """The results name of a run of ``parts`` out of ``every_part``: ``name`` for all of
    them (in any order), else ``name_<part>_<part>``."""
    if set(parts) == set(every_part):
        return name
    return "_".join([name, *[p for p in every_part if p in parts]])


def cpu_model():
    """The CPU's model name (Linux: /proc/cpuinfo), else what platform knows."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


#: what a measurement runs: a change there that is not committed is named in the header
MEASURED = ("model", "fmu_src", "flexbeam_tools", "build_fmu.py", "scenes", "benchmarks/lib",
            "benchmarks/performance", "benchmarks/studies", "benchmarks/fmu")


def commit():
    """This checkout's commit, and the files of what it measures that differ from it
    (a measurement of uncommitted code says so)."""
    def git(*args):
        return subprocess.run(["git", "-C", str(ROOT), *args], capture_output=True,
                              text=True).stdout.strip()
    rev = git("rev-parse", "--short=10", "HEAD") or "unknown (not a git checkout)"
    changed = git("status", "--porcelain", "--untracked-files=no", "--", *MEASURED)
    changed = [line[3:] for line in changed.splitlines()]
    return rev + (f" with uncommitted changes in {', '.join(changed)}" if changed else "")


def header():
    """The lines that head a results file."""
    import numba
    import numpy
    now = datetime.datetime.now(datetime.timezone.utc)
    script = Path(sys.argv[0]).resolve()
    try:
        script = script.relative_to(ROOT)
    except ValueError:
        pass
    command = shlex.join(["python", str(script), *sys.argv[1:]])
    return [f"# {command}",
            f"# machine: {cpu_model()}, {os.cpu_count()} cores, {platform.system()} "
            f"{platform.release()}; load average {os.getloadavg()[0]:.2f} at the start",
            f"# date: {now:%Y-%m-%d %H:%M} UTC; commit {commit()}",
            f"# Python {platform.python_version()}, numpy {numpy.__version__}, "
            f"numba {numba.__version__}",
            ""]


class _Tee:
    """stdout, also written to a file."""

    def __init__(self, stream, file):
        self.stream, self.file = stream, file

    def write(self, text):
        self.file.write(text)
        return self.stream.write(text)

    def flush(self):
        self.file.flush()
        self.stream.flush()

    def __getattr__(self, name):
        return getattr(self.stream, name)


@contextlib.contextmanager
def recorded(path, name):
    """Everything printed inside, also written to ``path`` (None: nowhere; the option's
    default: benchmarks/results/<name>.txt) under the header; the file is complete only
    when the block ends (till then it is <file>.partial)."""
    if path is None:
        yield
        return
    path = RESULTS / f"{name}.txt" if path == _DEFAULT else Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = path.with_name(path.name + ".partial")
    started = time.perf_counter()
    with open(partial, "w") as file:
        file.write("\n".join(header()) + "\n")
        stdout, sys.stdout = sys.stdout, _Tee(sys.stdout, file)
        try:
            yield
        finally:
            sys.stdout.flush()
            sys.stdout = stdout
        file.write(f"\n# took {time.perf_counter() - started:.0f} s (wall); load average "
                   f"{os.getloadavg()[0]:.2f} at the end\n")
    partial.replace(path)


def run_parts(name, doc, parts):
    """The command line of a benchmark made of ``parts`` (name -> function(table)): ``--parts``
    chooses some (default: all, in order), ``--results`` records them; the table printed
    at the end."""
    import argparse

    from _timing import Table
    parser = argparse.ArgumentParser(description=doc.splitlines()[0])
    parser.add_argument("--parts", nargs="+", choices=list(parts), default=list(parts))
    results_option(parser, name)
    args = parser.parse_args()
    with recorded(args.results, named(name, args.parts, list(parts))):
        table = Table()
        for part, run in parts.items():
            if part in args.parts:
                run(table)
        print()
        print(table.render())
