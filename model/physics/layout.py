"""The layout of a simulation's state vector: the one place that defines it.

The state is one flat float array, so that saving and restoring a simulation is
one copy::

    [ q (2 n_free) | qdot (2 n_free) | input work | dissipated energy | phi_ref (n_beams)
      | records ]

q and qdot are the free nodes' positions and velocities (x and y interleaved, in
free-node order). The input work and the dissipated energy are integrated along
with them (their rates are the powers ``kernels.evaluate`` returns): these first
4 n_free + 2 entries are the *motion*, what an integrator advances as an ODE.
phi_ref follows each beam's chord angle continuously, so that angles stay
unwrapped over many turns; it is updated after each step, never integrated. The
records are the force parts' discrete state (the end stops' impact rates,
model/physics/stops.py), updated after each step too; the kernels find them after
phi_ref in the array :func:`frame_angles` gives.

Compiled code takes its views through the functions below (an integrator's stage
vectors are laid out like the state, so the same views apply to them); Python
code through :func:`python_slices`, which reads the same :func:`offsets`.
"""
from .compiled import jit_inline, jit_inner


@jit_inner
def offsets(n_free):
    """Where q, qdot, the input work, the dissipated energy and phi_ref start (phi_ref
    starts where the motion ends)."""
    nq = 2 * n_free
    return 0, nq, 2 * nq, 2 * nq + 1, 2 * nq + 2


@jit_inline
def positions(y, n_free):
    """q: the free nodes' positions."""
    _, v, _, _, _ = offsets(n_free)
    return y[:v]


@jit_inline
def velocities(y, n_free):
    """qdot: the free nodes' velocities."""
    _, v, w, _, _ = offsets(n_free)
    return y[v:w]


@jit_inline
def motion(y, n_free):
    """q, qdot, input work and dissipated energy: the part that is integrated."""
    _, _, _, _, phi = offsets(n_free)
    return y[:phi]


@jit_inline
def frame_angles(y, n_free):
    """phi_ref: each beam's continuous chord angle (and the records after them)."""
    _, _, _, _, phi = offsets(n_free)
    return y[phi:]


@jit_inner
def input_work(n_free):
    """Index of the input work (J, since the start)."""
    return offsets(n_free)[2]


@jit_inner
def dissipated(n_free):
    """Index of the dissipated energy (J, since the start)."""
    return offsets(n_free)[3]


def python_slices(n_free, n_beams, n_records=0):
    """The same layout for Python code: (state size, q slice, qdot slice, input work
    index, dissipated index, phi_ref slice, records slice)."""
    q, v, w, d, phi = offsets.py_func(n_free)
    end = phi + n_beams
    return (end + n_records, slice(q, v), slice(v, w), w, d, slice(phi, end),
            slice(end, end + n_records))
