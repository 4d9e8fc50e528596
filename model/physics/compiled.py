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

Specialising. The kernels' first argument, the model's arrays (``A``), carries the
model's :class:`Configuration` in its numba type: the bending and axial measures and
the features the scene has (its force parts, hubs, rotors, bodies, sensors; see
:mod:`model.physics.parts`). Every kernel is therefore compiled once per configuration
(and cached under it), and a function declared with :func:`by_configuration` is one
whose body is chosen when its caller is compiled: ``choose(configuration)`` returns
the compiled function that runs for that configuration, so the alternatives, and all
they call, are never typed or compiled for it. Choosing adds no run-time cost: the
call is direct, and inlined like any other. The helpers :func:`in_order`,
:func:`summed`, :func:`threaded` and :func:`constant` make the compositions choosers
return.

Passing. The kernels take the model's arrays and the work arrays (named tuples of 86 and
44 fields) by reference: a pointer, one argument (:class:`Reference`, declared on the
classes with :func:`by_reference`). numba passes a tuple by value, each array flattened
into its ~8 scalars at every call and the tuple built again in the callee, and that width,
not the work, was most of what a first run compiled: two_link's first run compiled for
30.6 s with the tuples by value, 11.5 s by reference
(benchmarks/performance/compile_split.py), with the same bits, and an evaluation costs
less, not more, at every mesh (benchmarks/studies/mesh_cost.py).

Calls. A numba dispatcher works out the types of its arguments on every call;
for the kernels' named tuples of some sixty arrays that costs ~6 us, more than a
whole co-simulation step of the paper's example. The compiled entry point of the
matching signature, looked up once, unboxes the same arguments in ~0.7 us.

Cache. Compilation, and with it the writing of numba's cache files, is serialised
across processes by a file lock: processes that compile into one cache at once can
load each other's half-written files and crash (numba issues #4807, #10128), as two
sweep workers starting on a fresh cache did here. Loading takes no lock: numba writes
each cache file whole (a temporary file renamed into place), so a reader sees a whole
index and whole data files, and an index entry whose data file is not written yet reads
as not cached (it then waits for the writer). A process waits for another's compile at
most COMPILE_WAIT seconds, saying for whom it waits (the lock file names the process
holding it and what it compiles); after that it compiles without the cache (a process
stopped in a debugger, or one under valgrind, holds the lock for as long as it likes).
Before it compiles, a process says so once, with what and about how long
(:func:`compiling_for`).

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
import sys
import time
from pathlib import Path
from typing import NamedTuple

import numpy as np
from numba import njit, typeof, types
from numba.core.caching import NullCache
from numba.core.compiler_lock import global_compiler_lock
from numba.core.pythonapi import NativeValue
from numba.core import callconv, cgutils
from numba.core.imputils import impl_ret_borrowed, lower_getattr_generic
from numba.core.typing.templates import AttributeTemplate, infer_getattr
from numba.extending import intrinsic, models, register_model, typeof_impl, unbox

PACKAGE = Path(__file__).resolve().parents[1]  # the model package (this file: model/physics/)
STAMP = PACKAGE / "__pycache__" / "sources.sha256"
#: the lock of the cache numba writes: NUMBA_CACHE_DIR's, else the package's
LOCK = Path(os.environ["NUMBA_CACHE_DIR"]) / "flexbeam.lock" \
    if os.environ.get("NUMBA_CACHE_DIR") else STAMP.parent / "compile.lock"
#: how long a process waits for another's compile into the same cache [s]
#: (FLEXBEAM_COMPILE_WAIT); then it compiles without the cache. A compile takes tens of
#: seconds of CPU on a loaded machine, never minutes
COMPILE_WAIT = float(os.environ.get("FLEXBEAM_COMPILE_WAIT", "300"))


def say(text):
    """A note on stderr (none with FLEXBEAM_QUIET=1): what the process is doing."""
    if not os.environ.get("FLEXBEAM_QUIET"):
        print(f"flexbeam: {text}", file=sys.stderr, flush=True)


def source_digest(package=PACKAGE):
    """sha256 of a package's Python sources (relative paths and contents)."""
    h = hashlib.sha256()
    for path in sorted(p for p in Path(package).rglob("*.py") if "__pycache__" not in p.parts):
        h.update(path.relative_to(package).as_posix().encode() + b"\0")
        h.update(path.read_bytes() + b"\0")
    return h.hexdigest()


@contextlib.contextmanager
def cache_lock(what, wait=None):
    """An exclusive lock on the package's numba cache, across processes, for ``what``
    (the lock file names it and this process to any process that waits). Yields True,
    or False if another process held it longer than ``wait`` seconds (default
    COMPILE_WAIT); True without a lock where none can be taken (no fcntl, a read-only
    install)."""
    try:
        import fcntl
        LOCK.parent.mkdir(parents=True, exist_ok=True)
        handle = open(LOCK, "a+")
    except (ImportError, OSError):
        yield True
        return
    with handle:
        acquired = _acquire(handle, what, COMPILE_WAIT if wait is None else wait)
        if acquired is False:
            yield False
            return
        try:
            if acquired:
                handle.seek(0)
                handle.truncate()
                handle.write(f"{os.getpid()} ({what})\n")
                handle.flush()
            yield True
        finally:
            if acquired:
                fcntl.flock(handle, fcntl.LOCK_UN)


def _acquire(handle, what, wait):
    """Take the lock of ``handle``, waiting at most ``wait`` seconds and saying for whom:
    True, False (not within the wait), or None (the file system has no locks)."""
    import fcntl

    def take():
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
            return True
        except BlockingIOError:
            return False
        except OSError:
            return None
    taken = take()
    if taken is not False:
        return taken
    handle.seek(0)
    holder = handle.read().strip() or "(unknown)"
    say(f"waiting up to {wait:.0f} s for process {holder} to finish with the kernel cache "
        f"{LOCK.parent}, for {what}")
    deadline = time.monotonic() + wait
    while time.monotonic() < deadline:
        time.sleep(0.05)
        taken = take()
        if taken is not False:
            return taken
    say(f"process {holder} still holds the kernel cache after {wait:.0f} s: {what} without "
        f"it (FLEXBEAM_COMPILE_WAIT sets the wait)")
    return False


def drop_stale_cache():
    """Drop the package's numba cache files if any source changed since they were
    written (see the module docstring); returns whether the cache can be used (False:
    they could not be dropped, another process holding the lock too long)."""
    digest = source_digest()
    try:
        if STAMP.read_text() == digest:
            return True
    except OSError:
        pass
    with cache_lock("dropping the compiled kernels of changed sources") as locked:
        if not locked:
            return False
        try:
            for path in PACKAGE.rglob("__pycache__/*.nb[ic]"):
                path.unlink(missing_ok=True)
            STAMP.write_text(digest)
        except OSError:
            pass  # a read-only install: numba then caches in its user cache
    return True


#: numba refuses to compile a function with cache=True where it cannot write the cache;
#: FLEXBEAM_NO_CACHE=1 (set by the FMU's loader where no folder is writable) compiles
#: without caching instead. Every compiled module imports this one, so the stale cache is
#: dropped before any kernel loads from it; not when a tool executes this file on its
#: own (no package): the FMU loader does, to hash the sources before the package is in
#: place.
CACHE = not os.environ.get("FLEXBEAM_NO_CACHE") and (drop_stale_cache() if __package__ else True)
#: every kernel declared here, so that a process can stop using the cache (entry_point)
DISPATCHERS = []


def _declare(**options):
    def declare(function):
        dispatcher = njit(function, cache=CACHE, **options)
        DISPATCHERS.append(dispatcher)
        return dispatcher
    return declare


#: Python calls it (through entry_point): the CPython wrapper is needed. It releases
#: the GIL while it runs (the kernels touch no Python object), so that simulations in
#: different threads compute in parallel
jit = _declare(_nrt=False, nogil=True, no_cfunc_wrapper=True, error_model="numpy")
#: only compiled code calls it: no wrappers at all
jit_inner = _declare(_nrt=False, no_cpython_wrapper=True, no_cfunc_wrapper=True,
                     error_model="numpy")
#: a view of an argument (compiled without numba's runtime, a function may return an
#: array only if it is an argument itself): inlined into its callers, never compiled alone
jit_inline = _declare(_nrt=False, no_cpython_wrapper=True, no_cfunc_wrapper=True,
                      inline="always", error_model="numpy")


# -- specialising: the configuration in the arrays' type ----------------------------------
class Configuration:
    """What a model's kernels are compiled for: the bending measure of the kernels
    (``stencil``: Hermite elements on the chord-frame slopes, which ``paper`` and
    ``five_point`` share; ``exact``; ``corotational``), the axial measure (``stretch``,
    ``chord``) and the names of the features the scene has, in the order of
    :data:`model.physics.parts.FEATURES`. Only the scene's structure decides it, never a
    value: a parameter that changes a mass, a stiffness, gravity, a friction or a rotor
    inertia keeps the configuration, and so the compiled kernels."""

    def __init__(self, measure, axial, features=()):
        self.measure, self.axial, self.features = measure, axial, tuple(features)

    @property
    def key(self):
        return self.measure, self.axial, self.features

    def has(self, feature):
        return feature in self.features

    def __eq__(self, other):
        return isinstance(other, Configuration) and other.key == self.key

    def __hash__(self):
        return hash(self.key)

    def __repr__(self):
        return f"Configuration{self.key!r}"

    def describe(self):
        """For people: ``five_point, stretch, joints + loads``."""
        return f"{self.measure}, {self.axial}, {' + '.join(self.features) or 'no features'}"


class ConfigurationType(types.Type):
    """The numba type of a Configuration: its key, so that each configuration is a type
    of its own (and a signature, and a cache entry, of its own)."""

    def __init__(self, key):
        self.configuration = Configuration(*key)
        super().__init__(name=f"Configuration({self.configuration.describe()})")

    @property
    def key(self):
        return self.configuration.key


@typeof_impl.register(Configuration)
def _typeof_configuration(value, context):
    return ConfigurationType(value.key)


register_model(ConfigurationType)(models.OpaqueModel)


@unbox(ConfigurationType)
def _unbox_configuration(typ, obj, c):
    return NativeValue(c.context.get_dummy_value())  # all of it is in the type


def configuration_of(arrays_type):
    """The Configuration of a model's arrays, from their numba type (``A``'s field
    ``config``)."""
    fields = arrays_type.tuple_type
    return fields.types[fields.fields.index("config")].configuration


@intrinsic
def at_run_time(typingctx, value):
    """``value`` as a value at run time: a constant of the caller (``True``, ``0``), of
    which numba compiles a callee once per value, becomes one of its plain type."""
    plain = types.unliteral(value)

    def codegen(context, builder, signature, args):
        if isinstance(value, types.Literal):
            return context.get_constant(plain, value.literal_value)
        return args[0]
    return plain(value), codegen


# -- passing: the wide named tuples by reference ------------------------------------------
class Reference(types.Type):
    """The numba type of a named tuple that compiled code passes by reference (the
    model's arrays, the work arrays): a pointer to the tuple, which the CPython wrapper
    unboxes once onto its stack. numba passes a tuple by value, flattened into its
    scalars at every call: the model's 86 fields are some 600 arguments of every kernel
    that takes them, and its code (building and taking apart the tuple at every call)
    was most of what a first run compiled."""

    def __init__(self, tuple_type):
        self.tuple_type = tuple_type
        super().__init__(name=f"Reference({tuple_type})")

    @property
    def key(self):
        return self.tuple_type


@register_model(Reference)
class _ReferenceModel(models.PrimitiveModel):
    def __init__(self, dmm, fe_type):
        pointee = dmm.lookup(fe_type.tuple_type).get_value_type()
        super().__init__(dmm, fe_type, pointee.as_pointer())


def _declare_references(declare):
    """numba's declaration of a compiled function's arguments (callconv's
    ``decorate_function``), and of each argument passed by reference: ``noalias``,
    never captured, non-null, dereferenceable over the whole tuple. The tuple is never
    written while compiled code runs, so no store through an array can change a field:
    without ``noalias`` LLVM had to load an array's pointer, shape and strides again
    after every store into an array, and an evaluation of two_link at 128 elements a
    beam cost 22.2 us against 16.9 us with the tuples by value (five_point, the compiled
    RK4 loop, best of 5), 15.5 us with it (benchmarks/studies/mesh_cost.py; it costs
    1.2 s more of compiling, 11.5 s against 10.3 s for two_link's first run)."""
    def decorate_function(self, fn, args, fe_argtypes, noalias=False):
        declare(self, fn, args, fe_argtypes, noalias=noalias)
        values = self._get_arg_packer(fe_argtypes)._unflattener.unflatten(
            self.get_arguments(fn))
        for typ, value in zip(fe_argtypes, values):
            if isinstance(typ, Reference):
                for attribute in ("noalias", "captures(none)", "nonnull"):
                    value.add_attribute(attribute)
                value.attributes.dereferenceable = self.context.get_abi_sizeof(
                    value.type.pointee)
    return decorate_function


callconv.CPUCallConv.decorate_function = _declare_references(
    callconv.CPUCallConv.decorate_function)


@infer_getattr
class _ReferenceFields(AttributeTemplate):
    key = Reference

    def generic_resolve(self, typ, attr):
        fields = typ.tuple_type
        if attr in fields.fields:
            return fields.types[fields.fields.index(attr)]


@lower_getattr_generic(Reference)
def _reference_field(context, builder, typ, pointer, attr):
    index = typ.tuple_type.fields.index(attr)
    field = builder.load(cgutils.gep_inbounds(builder, pointer, 0, index))
    return impl_ret_borrowed(context, builder, typ.tuple_type[index], field)


@unbox(Reference)
def _unbox_reference(typ, obj, c):
    """Onto the CPython wrapper's stack, each array in its place by numba's own adaptor:
    four instructions a field. (numba's tuple unboxing, checks and error messages for
    each field and the tuple built value by value, was two thirds of compiling an entry
    point of the model's arrays: 0.59 of 0.88 s, profiled.) The dispatcher chose the
    signature from this object's own type, so the fields are what the type says."""
    fields, builder = typ.tuple_type, c.builder
    if c.context.enable_nrt:  # (a caller with numba's runtime: references counted)
        native = c.unbox(fields, obj)
        pointer = cgutils.alloca_once(builder, native.value.type)
        builder.store(native.value, pointer)
        return NativeValue(pointer, is_error=native.is_error, cleanup=native.cleanup)
    pointer = cgutils.alloca_once(builder, c.context.get_value_type(fields))
    failed = cgutils.alloca_once_value(builder, cgutils.false_bit)
    name = fields.instance_class.__name__
    wrong_size = builder.icmp_signed("!=", c.pyapi.tuple_size(obj),
                                     c.context.get_constant(types.intp, len(fields)))
    with builder.if_else(wrong_size, likely=False) as (wrong, right):
        with wrong:
            c.pyapi.err_set_string("PyExc_TypeError", f"not a {name}: a tuple of another size")
            builder.store(cgutils.true_bit, failed)
        with right:
            bad = cgutils.false_bit
            for i, t in enumerate(fields.types):
                item = c.pyapi.tuple_getitem(obj, i)
                slot = cgutils.gep_inbounds(builder, pointer, 0, i)
                if isinstance(t, types.Array):
                    code = c.pyapi.numba_array_adaptor(item, builder.bitcast(slot, c.pyapi.voidptr))
                    bad = builder.or_(bad, cgutils.is_not_null(builder, code))
                else:
                    native = c.unbox(t, item)
                    builder.store(native.value, slot)
                    bad = builder.or_(bad, native.is_error)
            with builder.if_then(bad, likely=False):
                c.pyapi.err_set_string("PyExc_TypeError", f"a field of this {name} is not an "
                                                          "array where its type has one")
                builder.store(cgutils.true_bit, failed)
    return NativeValue(pointer, is_error=builder.load(failed))


def by_reference(cls):
    """Declare a named tuple class whose values compiled code takes by reference."""
    @typeof_impl.register(cls)
    def _typeof(value, context):
        return Reference(typeof_impl.dispatch(tuple)(value, context))
    return cls


def by_configuration(choose):
    """Declare a kernel whose body the configuration chooses: ``choose(configuration)``
    returns the compiled function that runs, called with the kernel's arguments (the
    model's arrays first), or a :class:`Composition` of such functions. Only compiled
    code calls it.

    The kernel is a numba intrinsic: its caller calls the chosen functions directly, with
    no function of its own in between. An overload (the way before) made numba compile a
    function for each composition, taking the model's arrays like every kernel, and that
    width is what a compile costs: 15 compositions, most of them empty, were 7.9 s of the
    35.0 s two_link's first run compiled, 30.6 s without them
    (benchmarks/performance/compile_split.py); the bits and the cost of an evaluation are
    the same."""
    def typed(typingctx, A, *args):
        chosen = choose(configuration_of(A))
        if not isinstance(chosen, Composition):
            chosen = Composition("call", (chosen,))
        return _COMPOSE[chosen.kind](typingctx, chosen.parts, (A, *args))

    typed.__name__ = typed.__qualname__ = choose.__name__
    kernel = intrinsic(typed)
    kernel.__doc__ = choose.__doc__
    return kernel


class Composition(NamedTuple):
    """Functions a chooser combines (made by :func:`in_order`, :func:`summed`,
    :func:`threaded`, :func:`constant`), written out for its caller's arguments when the
    caller compiles."""
    kind: str
    parts: tuple


def in_order(*functions):
    """Call each of ``functions`` with the kernel's arguments, in this order (none: do
    nothing)."""
    return Composition("in_order", functions)


def summed(*functions):
    """Call each of ``functions`` (each returning a pair of floats) in this order and
    return their sums, left to right from (0, 0): the order of the sums is the order of
    the list, so that a composition gives the bits of the same sums written out."""
    return Composition("summed", functions)


def threaded(*functions):
    """Pass the running total, the kernel's last argument, through each of ``functions``
    (``f(A, ..., total) -> total``) in turn, and return it."""
    return Composition("threaded", functions)


def constant(value):
    """Return ``value``: a compile-time constant of the caller."""
    return Composition("constant", (value,))


def _calls(typingctx, functions, args, threads=False):
    """The signatures of ``functions`` called with the argument types ``args`` (each
    compiled, or loaded, for them); threaded: each on the previous one's result in place
    of the last argument. Returns [(function type, signature)] and the last result type."""
    calls, last = [], args[-1]
    for f in functions:
        fnty = typingctx.resolve_value_type(f)
        signature = fnty.get_call_type(typingctx, (*args[:-1], last) if threads else args, {})
        calls.append((fnty, signature))
        last = signature.return_type
    return calls, last


def _composition(kind):
    """The typer of a kind of composition: (typingctx, functions, argument types) ->
    (signature, codegen), the codegen calling the functions in order on the unpacked
    arguments (the star arguments arrive as one tuple)."""
    def typer(typingctx, functions, args):
        packed = types.StarArgTuple.from_types(args[1:])
        if kind == "constant":
            (value,) = functions
            result = types.unliteral(typeof(value))
            return result(args[0], packed), \
                lambda context, builder, sig, ll: context.get_constant_generic(
                    builder, result, value)
        calls, last = _calls(typingctx, functions, args, threads=kind == "threaded")
        result = {"in_order": types.none, "summed": types.UniTuple(types.float64, 2),
                  "threaded": types.unliteral(last), "call": last}[kind]  # a 0 passed on
        if kind == "summed" and any(s.return_type != result for _, s in calls):
            raise TypeError(f"summed: every function must return two floats, not "
                            f"{[str(s.return_type) for _, s in calls]}")

        def codegen(context, builder, sig, ll):
            values = [ll[0], *cgutils.unpack_tuple(builder, ll[1])]
            sums = [context.get_constant(types.float64, 0.0)] * 2
            for fnty, signature in calls:
                out = context.get_function(fnty, signature)(builder, values)
                if kind == "summed":  # left to right from (0, 0), as written out
                    sums = [builder.fadd(s, builder.extract_value(out, i))
                            for i, s in enumerate(sums)]
                elif kind == "threaded":
                    values[-1] = out
            if kind == "summed":
                return context.make_tuple(builder, result, sums)
            if kind == "in_order":
                return context.get_dummy_value()
            return values[-1] if kind == "threaded" else out
        return result(args[0], packed), codegen
    return typer


#: the typer of each kind of composition (Composition.kind, and "call": one function)
_COMPOSE = {kind: _composition(kind)
            for kind in ("in_order", "summed", "threaded", "constant", "call")}


# -- calls: loading, compiling, saying so --------------------------------------------------
#: entry points by dispatcher and the kinds of their arguments (_field_kind). numba's
#: own lookup (``dispatcher.overloads[signature]``) hashes every type of the signature
#: afresh, recursively: ~1 500 types for the model's and the work arrays, and an FMU
#: instance binds five entry points, 2.8 ms of its 4.5 ms instantiation (profiled
#: through fmpy.simulate_fmu of two_link); the kinds hash as plain tuples. Only for
#: arguments whose type their kind decides (arrays, named tuples, floats, bools, ints of
#: 64 bits): for anything else numba's type may depend on the value
_ENTRIES = {}


def _kind_decides(value):
    return isinstance(value, (np.ndarray, float, bool)) or \
        (isinstance(value, tuple) and hasattr(value, "_fields")) or \
        (type(value) is int and -2**63 <= value < 2**63)


def entry_point(dispatcher, *args):
    """The compiled function of ``dispatcher`` for arguments of these types (loaded from
    the cache, or compiled, on first use)."""
    decided = all(_kind_decides(a) for a in args)
    key = (dispatcher, tuple(_field_kind(a) for a in args)) if decided else None
    found = _ENTRIES.get(key)
    if found is None:
        signature = tuple(argument_type(a) for a in args)
        overload = dispatcher.overloads.get(signature)
        if overload is None:
            if not load_cached(dispatcher, signature):
                compile_shared(dispatcher, signature)
            overload = dispatcher.overloads[signature]
        found = overload.entry_point
        if decided:
            _ENTRIES[key] = found
    return found


#: numba types of named tuples, by what decides them (argument_type)
_TUPLE_TYPES = {}


def argument_type(value):
    """numba's type of an argument. A named tuple of arrays (the model's arrays, the work
    arrays, a segment's record) is typed once per kind of fields: numba's typeof takes
    ~5 us an array, 0.4 ms for the model's arrays, and a simulation binds a dozen entry
    points (an FMU instance: 20 ms of numba typing, measured by profiling fmpy's
    simulate_fmu of two_link)."""
    if not (isinstance(value, tuple) and hasattr(value, "_fields")):
        return typeof(value)
    key = (type(value), tuple(_field_kind(f) for f in value))
    found = _TUPLE_TYPES.get(key)
    if found is None:
        found = _TUPLE_TYPES[key] = typeof(value)
    return found


def _field_kind(value):
    """What numba's type of a field depends on: an array's dtype, dimensions, layout,
    writability and alignment; a named tuple's fields; a configuration's key; else the
    Python type (a float, an int, a bool)."""
    if isinstance(value, np.ndarray):
        f = value.flags
        return value.dtype.str, value.ndim, f.c_contiguous, f.f_contiguous, f.writeable, \
            f.aligned
    if isinstance(value, tuple) and hasattr(value, "_fields"):
        return type(value), tuple(_field_kind(v) for v in value)
    if isinstance(value, Configuration):
        return Configuration, value.key
    return type(value)


def load_cached(dispatcher, signature):
    """Load the compiled function from the cache, without the lock (see the module
    docstring); whether it was there."""
    with global_compiler_lock:
        try:
            cres = dispatcher._cache.load_overload(signature, dispatcher.targetctx)
        except Exception:  # noqa: BLE001  (a file being replaced: compiled under the lock)
            return False
        if cres is None:
            return False
        dispatcher._cache_hits[signature] += 1
        dispatcher.targetctx.insert_user_function(cres.entry_point, cres.fndesc,
                                                  [cres.library])
        dispatcher.add_overload(cres)
    return True


def compile_shared(dispatcher, signature):
    """Compile under the cache lock (or load what another process compiled meanwhile);
    without the cache if the lock is not had within COMPILE_WAIT."""
    what = _announce(dispatcher)
    with cache_lock(what) as locked:
        if locked:
            dispatcher.compile(signature)
            return
    for d in DISPATCHERS:  # never write into a cache another process is writing
        d._cache = NullCache()
    dispatcher.compile(signature)


#: what the kernels being compiled are for (compiling_for), innermost last
_FOR = []
#: the labels said already in this process
_SAID = set()
#: typical CPU seconds of a cold compile, by kernel, for the note (measured: two_link's
#: first CLI run from a fresh copy, python -m model simulate scenes/two_link.toml --t-end
#: 0.1 under /usr/bin/time: 14.4 s of CPU with the imports, on the idle 2-core machine);
#: the others: "up to a minute"
TYPICAL = {"rk4_loop": 15}


@contextlib.contextmanager
def compiling_for(label):
    """The kernels compiled inside the block are for ``label`` (``two_link (rk4,
    five_point)``): the note a first compile gives names it."""
    _FOR.append(label)
    try:
        yield
    finally:
        _FOR.pop()


def _announce(dispatcher):
    name = dispatcher.py_func.__name__
    label = _FOR[-1] if _FOR else name
    what = f"compiling the kernels for {label}"
    if label not in _SAID:
        _SAID.add(label)
        typical = TYPICAL.get(name)
        how_long = f"about {typical:.0f} s of CPU" if typical else "up to a minute"
        say(f"{what}: first run only ({how_long}; then cached in {_cache_place(dispatcher)})")
    return what


def _cache_place(dispatcher):
    locator = getattr(dispatcher._cache, "_cache_path", None)
    return locator or "memory only"
