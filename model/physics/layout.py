"""The layout of a simulation's state vector: the one place that defines it.

The state is one flat float array, so that saving and restoring a simulation is
one copy::

    [ q (n_q) | qdot (n_q) | input work | dissipated energy | phi_ref (n_beams) | records ]

q are the generalized coordinates: the free nodes' positions (x and y interleaved, in
free-node order, 2 n_free entries), then the motor angle of each elastic joint (in the
scene's order of the joints); qdot their rates. The input work and the dissipated
energy are integrated along with them (their rates are the powers
``kernels.evaluate`` returns): these first 2 n_q + 2 entries are the *motion*, what
an integrator advances as an ODE. phi_ref follows each beam's chord angle
continuously, so that angles stay unwrapped over many turns; it is updated after each
step, never integrated. The records are the force parts' discrete state (the end
stops' impact rates, model/physics/stops.py), updated after each step too; the kernels
find them after phi_ref in the array :func:`frame_angles` gives.

Compiled code takes its views through the functions below, with the number of
coordinates ``A.n_q`` (an integrator's stage vectors are laid out like the state, so the
same views apply to them); Python code through :func:`python_slices`, which reads the
same :func:`offsets`.
"""
from .compiled import jit_inline, jit_inner


@jit_inner
def offsets(nq):
    """Where q, qdot, the input work, the dissipated energy and phi_ref start (phi_ref
    starts where the motion ends), for nq coordinates."""
    return 0, nq, 2 * nq, 2 * nq + 1, 2 * nq + 2


@jit_inline
def positions(y, nq):
    """q: the generalized coordinates (the free nodes' positions, the motor angles)."""
    _, v, _, _, _ = offsets(nq)
    return y[:v]


@jit_inline
def velocities(y, nq):
    """qdot: their rates."""
    _, v, w, _, _ = offsets(nq)
    return y[v:w]


@jit_inline
def motion(y, nq):
    """q, qdot, input work and dissipated energy: the part that is integrated."""
    _, _, _, _, phi = offsets(nq)
    return y[:phi]


@jit_inline
def frame_angles(y, nq):
    """phi_ref: each beam's continuous chord angle (and the records after them)."""
    _, _, _, _, phi = offsets(nq)
    return y[phi:]


@jit_inner
def input_work(nq):
    """Index of the input work (J, since the start)."""
    return offsets(nq)[2]


@jit_inner
def dissipated(nq):
    """Index of the dissipated energy (J, since the start)."""
    return offsets(nq)[3]


def python_slices(nq, n_beams, n_records=0):
    """The same layout for Python code: (state size, q slice, qdot slice, input work
    index, dissipated index, phi_ref slice, records slice)."""
    q, v, w, d, phi = offsets.py_func(nq)
    end = phi + n_beams
    return (end + n_records, slice(q, v), slice(v, w), w, d, slice(phi, end),
            slice(end, end + n_records))
