"""Velocity Verlet: symplectic, second order, one force evaluation per step.

Velocity-dependent forces (damping, spring dampers) are evaluated with the
predicted velocity qd + h qdd, which keeps second order; without damping the
method is the exact symplectic Stoermer-Verlet scheme, which conserves the
angular momentum of a free network exactly. The acceleration at the start of
each segment is evaluated afresh (the inputs may have changed there), so a
segment of n steps costs n + 1 evaluations and carries no hidden state (between
the chunks of a long segment it carries the acceleration in its first stage
vector and the last powers in the segment's carry slots).
"""
from ...physics.compiled import jit
from ...physics.kernels import accelerations, all_finite, part_updates, update_phi_ref
from ...physics.layout import dissipated, frame_angles, input_work, positions, velocities
from ..segment import C_N, C_NEXT, R_CARRY0, R_CARRY1, begin_chunk, chunk, end_chunk
from .base import NOT_FINITE, OK, Integrator


@jit
def verlet_loop(A, W, y, S):
    status = begin_chunk(A, W, y, S)
    if status != OK:
        return status
    first, last, h = chunk(S)
    u = S.u
    nq = A.n_q
    phi_ref = frame_angles(y, nq)
    q = positions(y, nq)
    v = velocities(y, nq)
    iw, idiss = input_work(nq), dissipated(nq)
    a = positions(W.stages[0], nq)
    vp = positions(W.stages[1], nq)
    evaluations = last - first
    if first == 0:
        p_in, p_diss = accelerations(A, W, 0.0, q, v, u, phi_ref)
        for i in range(nq):
            a[i] = W.acc[i]
        evaluations += 1
    else:  # a later chunk: where the last one left off
        p_in, p_diss = S.rec[R_CARRY0], S.rec[R_CARRY1]
    for step in range(first, last):
        for i in range(nq):
            v[i] += 0.5 * h * a[i]
            q[i] += h * v[i]
            vp[i] = v[i] + 0.5 * h * a[i]
        update_phi_ref(A, W, q, phi_ref)
        p_in1, p_diss1 = accelerations(A, W, (step + 1) * h, q, vp, u, phi_ref)
        for i in range(nq):
            a[i] = W.acc[i]
            v[i] += 0.5 * h * a[i]
        y[iw] += 0.5 * h * (p_in + p_in1)
        y[idiss] += 0.5 * h * (p_diss + p_diss1)
        p_in, p_diss = p_in1, p_diss1
        part_updates(A, W, q, v, phi_ref, h, False)
    S.rec[R_CARRY0] = p_in
    S.rec[R_CARRY1] = p_diss
    S.cnt[C_NEXT] = last
    return end_chunk(A, W, y, S, OK if all_finite(y) else NOT_FINITE, last == S.cnt[C_N],
                     last - first, evaluations)


class Verlet(Integrator):
    name = "verlet"
    loop = verlet_loop
    stages = 2  # the acceleration and the predicted velocity (q-sized parts)
    evaluations_per_step = 1
    evaluations_per_segment = 1
    stability_bound = 2.0
    real_stability_bound = 2.0  # the damping force is taken explicitly
