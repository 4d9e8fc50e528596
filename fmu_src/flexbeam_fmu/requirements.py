"""The Python packages an FMU needs where it runs, recorded at build time in
``resources/requirements.txt`` (pythonfmu's convention: ``pythonfmu deploy FMU`` and
``pip install -r`` read it), and the check of the running Python against them.

What is recorded: the packages the FMU's ``model`` imports (numpy, scipy, numba;
pythonfmu travels inside the FMU), each with the versions it is compatible with:

- numba: the build's major.minor release (``numba==0.68.*``). The kernels use numba
  options and internals outside its public API (``_nrt``, ``no_cfunc_wrapper``, a
  dispatcher's ``overloads[...].entry_point``, model/physics/compiled.py), which numba does
  not promise to keep from one minor release to the next; within one, its patch
  releases fix bugs. The compiled cache the FMU carries loads only with the build's
  exact numba (numba's cache index records ``numba.__version__`` and drops entries of
  another): with another patch release numba compiles once;
- numpy, scipy: the build's major release, from the lowest version the project
  supports (its pyproject.toml) on (``numpy>=2.0,<3``, ``scipy>=1.11,<2``): the model
  uses their public API only, which a major release may change.

One requirement per line, ``name`` followed by comma-separated ``<op>version``
clauses (``>=``, ``<=``, ``>``, ``<``, ``==``, ``!=``; ``==X.Y.*`` matches a
release prefix), as pip reads them. Versions compare by their numeric release
(``2.1.0rc1`` counts as 2.1.0). A recorded package is imported under its own name.

The check imports nothing but the standard library (it runs before numpy can be
imported, and must work where it cannot): it finds a package with
``importlib.util.find_spec`` and reads its version from its installed metadata. This
file is also loaded on its own, by path (build_fmu.py, the FMU's bootstrap): it
imports nothing of its package.
"""
import importlib.metadata
import importlib.util
import re
import shlex
import sys
from pathlib import Path

FILE = "requirements.txt"  # in the FMU's resources folder
#: what the FMU imports where it runs (tests/test_requirements.py checks it against the
#: modules an FMU run loads)
RUN_TIME = ("numpy", "scipy", "numba")
#: the packages recorded at their build's major.minor release (see the module's docstring)
SAME_MINOR = ("numba",)

_CLAUSE = re.compile(r"\s*(>=|<=|==|!=|>|<)\s*([0-9]+(?:\.[0-9]+)*)(\.\*)?\s*")


def release(version):
    """The numeric release of a version string: ``'2.1.0rc1'`` -> (2, 1, 0)."""
    found = re.match(r"[0-9]+(?:\.[0-9]+)*", version.strip())
    if found is None:
        raise ValueError(f"{version!r} is not a version number")
    return tuple(int(p) for p in found.group().split("."))


def requirement_lines(minimums, versions=None):
    """The lines of requirements.txt: a comment with the build's Python and versions, then
    one requirement per package of RUN_TIME. ``minimums`` maps each to the lowest version
    the project supports; ``versions`` to the installed one (default: this Python's)."""
    versions = versions or {name: importlib.metadata.version(name) for name in RUN_TIME}
    built = ", ".join(f"{name} {versions[name]}" for name in RUN_TIME)
    python = ".".join(map(str, sys.version_info[:3]))
    lines = ["# The Python packages this FMU imports where it runs (pythonfmu travels in",
             "# the FMU): python -m pip install -r requirements.txt installs them.",
             f"# Built with Python {python}: {built}.",
             "# The compiled kernels the FMU carries load with exactly that numba on the",
             "# build's CPU; elsewhere numba compiles them once."]
    for name in RUN_TIME:
        major, minor = (release(versions[name]) + (0,))[:2]
        if name in SAME_MINOR:
            lines.append(f"{name}=={major}.{minor}.*")
        else:
            lowest = max(release(minimums[name]), (major, 0))
            lines.append(f"{name}>={'.'.join(map(str, lowest))},<{major + 1}")
    return lines


def parse(line):
    """(name, [(op, release, prefix)], text) of a requirement line, None for a comment or
    a blank line."""
    text = line.split("#", 1)[0].strip()
    if not text:
        return None
    found = re.match(r"([A-Za-z0-9][A-Za-z0-9._-]*)\s*(.*)", text)
    if found is None:
        raise ValueError(f"{text!r} is not a requirement (expected e.g. numpy>=1.26,<3)")
    name, rest = found.groups()
    clauses = []
    for clause in filter(None, (c.strip() for c in rest.split(","))):
        matched = _CLAUSE.fullmatch(clause)
        if matched is None:
            raise ValueError(f"{text!r}: cannot read {clause!r} (expected e.g. >=1.26 or ==0.68.*)")
        op, version, prefix = matched.groups()
        if prefix and op not in ("==", "!="):
            raise ValueError(f"{text!r}: .* goes with == or != only")
        clauses.append((op, release(version), bool(prefix)))
    return name, clauses, text


def satisfies(version, clauses):
    """Whether the release ``version`` (a tuple) meets every clause."""
    return all(_meets(version, op, wanted, prefix) for op, wanted, prefix in clauses)


def _meets(version, op, wanted, prefix):
    if prefix:  # ==X.Y.* or !=X.Y.*
        return (version[:len(wanted)] == wanted) == (op == "==")
    width = max(len(version), len(wanted))  # 2.1 == 2.1.0
    have, want = (v + (0,) * (width - len(v)) for v in (version, wanted))
    return {">=": have >= want, "<=": have <= want, ">": have > want, "<": have < want,
            "==": have == want, "!=": have != want}[op]


def check_requirements(resources):
    """None if this Python has every package of ``resources/requirements.txt`` at a
    compatible version (or there is no such file), else one message: what is missing or
    of which wrong version, and the pip command that installs what is needed."""
    path = Path(resources) / FILE
    if not path.is_file():
        return None
    problems, needed = [], []
    for line in path.read_text(encoding="utf-8").splitlines():
        parsed = parse(line)
        if parsed is None:
            continue
        name, clauses, text = parsed
        module = name.lower().replace("-", "_")
        if importlib.util.find_spec(module) is None:
            problems.append(f"{name} is missing")
        else:
            try:
                version = importlib.metadata.version(name)
            except importlib.metadata.PackageNotFoundError:
                continue  # importable, but not installed as a distribution: no version to judge
            if satisfies(release(version), clauses):
                continue
            problems.append(f"{name} is {version}, this FMU needs {text}")
        needed.append(text)
    if not problems:
        return None
    python = sys.executable or "python3"
    return (f"this FMU needs Python packages that {python} does not have: "
            f"{'; '.join(problems)}. Fix: {shlex.quote(python)} -m pip install "
            f"{' '.join(shlex.quote(n) for n in needed)}")
