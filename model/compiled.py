"""Calling compiled kernels from Python without numba's per-call type dispatch.

A numba dispatcher works out the types of its arguments on every call; for the
kernels' named tuples of some sixty arrays that costs ~6 us, more than a whole
co-simulation step of the paper's example. The compiled entry point of the
matching signature, looked up once, unboxes the same arguments in ~0.7 us.
"""
from numba import typeof


def entry_point(dispatcher, *args):
    """The compiled function of ``dispatcher`` for arguments of these types
    (compiling it, or loading it from the cache, on first use)."""
    signature = tuple(typeof(a) for a in args)
    overload = dispatcher.overloads.get(signature)
    if overload is None:
        dispatcher.compile(signature)
        overload = dispatcher.overloads[signature]
    return overload.entry_point
