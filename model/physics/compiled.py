"""Compiled kernels: how they are declared, calling them cheaply, and keeping their
disk cache honest.

Declaring. ``@jit`` compiles a function that Python calls (through
:func:`entry_point`); ``@jit_inner`` one that only compiled code calls. Both run
without numba's runtime (the kernels never allocate) and are cached on disk. A
numba function normally also gets a CPython wrapper, which unboxes each of the
kernels' named tuples of some sixty arrays, and a C-callable wrapper, each
compiled and optimised like the function itself. ``jit_inner`` (for the helpers
only compiled callers use) builds neither, and ``jit`` not the C one, which
nothing uses: the first two_link run with an empty cache then takes 11 s of CPU
instead of 19 s. The compiled functions themselves are unchanged, and so are
the results, bit for bit. ``jit_inline`` is for the views of
:mod:`model.physics.layout`: numba inlines them into their callers.

The kernels never raise: they use numpy's error model, in which a float division by
zero gives an infinity or NaN as in numpy, where numba's default raises
ZeroDivisionError from compiled code. (With a torque of 1e200 N m on two_link, or
states of 1e300 m set by a Model Exchange master, a beam's squared chord overflows, its
direction becomes finite / inf = 0, and so do its nodes' local coordinates and end
tangents, which are then divided by their squared length: the call ended in a Python
ZeroDivisionError instead of the non-finite state that a segment, or the derivatives
of Model Exchange, refuse with a message naming the values.)

Nothing is compiled at import: a kernel is compiled (or loaded from the cache)
for the one signature it is first used with, and only the kernels a scene's
method reaches are (the integrators are imported by name, see
:mod:`model.run.integrators`).

Calls. A numba dispatcher works out the types of its arguments on every call;
for the kernels' named tuples of some sixty arrays that costs ~6 us, more than a
whole co-simulation step of the paper's example. The compiled entry point of the
matching signature, looked up once, unboxes the same arguments in ~0.7 us.

Cache. Compilation, and with it the writing of numba's cache files, is serialised
across processes by a file lock: processes that compile into one cache at once can
load each other's half-written files and crash (numba issues #4807, #10128), as two
sweep workers starting on a fresh cache did here.

numba keys each cached function to its own file's modification time, not to the
functions it calls: after an edit of massmatrix.py, a cached kernel in kernels.py
that inlined the old solve would be loaded as is and compute with the old code.
So when the first compiled module imports this one, the digest of all the
package's sources is compared with the one stored beside the cache, and every
cache file of the package is dropped when they differ. (Installed copies and the
FMU's content-addressed copy never change, so this costs one hash of ~100 kB of
sources per process.)

Carrying a cache. numba also keys a cached function to its file's size and
modification time, so a cache compiled in one copy of the package loads in another
copy only if the sources' times agree. The FMU carries the cache its build compiled,
and its loader (fmu_src/flexbeam_fmu/loader.py) gives every copy's sources one fixed
time, so that a first run on a machine with an empty cache loads instead of
compiling (numba compiles afresh where the CPU differs).
"""
import contextlib
import hashlib
import os
from pathlib import Path

from numba import njit, typeof

#: numba refuses to compile a function with cache=True where it cannot write the cache;
#: FLEXBEAM_NO_CACHE=1 (set by the FMU's loader where no folder is writable) compiles
#: without caching instead
CACHE = not os.environ.get("FLEXBEAM_NO_CACHE")
#: Python calls it (through entry_point): the CPython wrapper is needed. It releases
#: the GIL while it runs (the kernels touch no Python object), so that simulations in
#: different threads compute in parallel
jit = njit(cache=CACHE, _nrt=False, nogil=True, no_cfunc_wrapper=True, error_model="numpy")
#: only compiled code calls it: no wrappers at all
jit_inner = njit(cache=CACHE, _nrt=False, no_cpython_wrapper=True, no_cfunc_wrapper=True,
                 error_model="numpy")
#: a view of an argument (compiled without numba's runtime, a function may return an
#: array only if it is an argument itself): inlined into its callers, never compiled alone
jit_inline = njit(cache=CACHE, _nrt=False, no_cpython_wrapper=True, no_cfunc_wrapper=True,
                  inline="always", error_model="numpy")


def entry_point(dispatcher, *args):
    """The compiled function of ``dispatcher`` for arguments of these types
    (compiling it, or loading it from the cache, on first use)."""
    signature = tuple(typeof(a) for a in args)
    overload = dispatcher.overloads.get(signature)
    if overload is None:
        with cache_lock():
            dispatcher.compile(signature)
        overload = dispatcher.overloads[signature]
    return overload.entry_point


PACKAGE = Path(__file__).resolve().parents[1]  # the model package (this file: model/physics/)
STAMP = PACKAGE / "__pycache__" / "sources.sha256"


def source_digest(package=PACKAGE):
    """sha256 of a package's Python sources (relative paths and contents)."""
    h = hashlib.sha256()
    for path in sorted(p for p in Path(package).rglob("*.py") if "__pycache__" not in p.parts):
        h.update(path.relative_to(package).as_posix().encode() + b"\0")
        h.update(path.read_bytes() + b"\0")
    return h.hexdigest()


@contextlib.contextmanager
def cache_lock():
    """An exclusive lock on the package's numba cache, across processes (a no-op where
    it cannot be taken: no fcntl, a read-only install)."""
    try:
        import fcntl
        STAMP.parent.mkdir(exist_ok=True)
        handle = open(STAMP.parent / "compile.lock", "a")
    except (ImportError, OSError):
        yield
        return
    with handle:
        fcntl.flock(handle, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


def drop_stale_cache():
    """Drop the package's numba cache files if any source changed since they were
    written (see the module docstring)."""
    digest = source_digest()
    try:
        if STAMP.read_text() == digest:
            return
    except OSError:
        pass
    with cache_lock():
        try:
            for path in PACKAGE.rglob("__pycache__/*.nb[ic]"):
                path.unlink(missing_ok=True)
            STAMP.write_text(digest)
        except OSError:
            pass  # a read-only install: numba then caches in its user cache


# Every compiled module imports this one, so this runs before any kernel loads its cache.
# Not when a tool executes this file on its own (no package): the FMU loader does, to
# hash the sources before the package is in place.
if __package__:
    drop_stale_cache()
