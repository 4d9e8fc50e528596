"""One thread for the BLAS and OpenMP libraries, in this process and the ones it starts.

The model's dense algebra is small (banded mass solves, eigenproblems of a few
hundred unknowns): multithreaded OpenBLAS only makes the threads contend for the
cores, which on a loaded machine with few cores makes such a solve many times
slower than one thread. The libraries read these variables once, when they are
loaded: call :func:`single_thread_blas` before numpy is imported, and give
:data:`SINGLE_THREAD` to processes started with an environment of their own.
A value the user has set already is kept.
"""
import os

#: the variables that OpenBLAS, OpenMP and MKL read for their thread counts
SINGLE_THREAD = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


def single_thread_blas(environ=None):
    """Set every variable of :data:`SINGLE_THREAD` that is not set yet in ``environ``
    (default: this process's environment); returns ``environ``."""
    environ = os.environ if environ is None else environ
    for name, value in SINGLE_THREAD.items():
        environ.setdefault(name, value)
    return environ
