"""Velocity Verlet: symplectic, second order, one force evaluation per step.

Velocity-dependent forces (damping, spring dampers) are evaluated with the
predicted velocity qd + h qdd, which keeps second order; without damping the
method is the exact symplectic Stoermer-Verlet scheme, which conserves the
angular momentum of a free network exactly. The acceleration at the start of
each segment is evaluated afresh (the inputs may have changed there), so a
segment of n steps costs n + 1 evaluations and carries no hidden state.
"""
from ..compiled import jit
from ..kernels import all_finite, evaluate, update_phi_ref
from ..layout import dissipated, frame_angles, input_work, positions, velocities
from .base import NOT_FINITE, OK, Integrator


@jit
def verlet_loop(A, W, y, n, h, u):
    nf = A.n_free
    nq = 2 * nf
    phi_ref = frame_angles(y, nf)
    q = positions(y, nf)
    v = velocities(y, nf)
    iw, idiss = input_work(nf), dissipated(nf)
    a = positions(W.stages[0], nf)
    vp = positions(W.stages[1], nf)
    p_in, p_diss, _ = evaluate(A, W, 0.0, q, v, u, phi_ref, False)
    for i in range(nq):
        a[i] = W.acc[i]
    for step in range(n):
        for i in range(nq):
            v[i] += 0.5 * h * a[i]
            q[i] += h * v[i]
            vp[i] = v[i] + 0.5 * h * a[i]
        update_phi_ref(A, W, q, phi_ref)
        p_in1, p_diss1, _ = evaluate(A, W, (step + 1) * h, q, vp, u, phi_ref, False)
        for i in range(nq):
            a[i] = W.acc[i]
            v[i] += 0.5 * h * a[i]
        y[iw] += 0.5 * h * (p_in + p_in1)
        y[idiss] += 0.5 * h * (p_diss + p_diss1)
        p_in, p_diss = p_in1, p_diss1
    return OK if all_finite(y) else NOT_FINITE


class Verlet(Integrator):
    name = "verlet"
    loop = verlet_loop
    stages = 2  # the acceleration and the predicted velocity (q-sized parts)
    evaluations_per_step = 1
    evaluations_per_segment = 1
    stability_bound = 2.0
    real_stability_bound = 2.0  # the damping force is taken explicitly
