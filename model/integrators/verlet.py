"""Velocity Verlet: symplectic, second order, one force evaluation per step.

Velocity-dependent forces (damping, spring dampers) are evaluated with the
predicted velocity qd + h qdd, which keeps second order; without damping the
method is the exact symplectic Stoermer-Verlet scheme, which conserves the
angular momentum of a free network exactly. The acceleration at the start of
each segment is evaluated afresh (the inputs may have changed there), so a
segment of n steps costs n + 1 evaluations and carries no hidden state.
"""
from numba import njit

from ..kernels import all_finite, evaluate, update_phi_ref
from .base import NOT_FINITE, OK, Integrator


@njit(cache=True, _nrt=False)
def verlet_loop(A, W, y, n, h, u):
    nq = 2 * A.n_free
    m = 2 * nq + 2
    phi_ref = y[m:]
    q = y[:nq]
    v = y[nq:2 * nq]
    a = W.stages[0, :nq]
    vp = W.stages[1, :nq]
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
        y[nq * 2] += 0.5 * h * (p_in + p_in1)
        y[nq * 2 + 1] += 0.5 * h * (p_diss + p_diss1)
        p_in, p_diss = p_in1, p_diss1
    return OK if all_finite(y) else NOT_FINITE


class Verlet(Integrator):
    name = "verlet"
    order = 2
    stability_bound = 2.0
    real_stability_bound = 2.0  # the damping force is taken explicitly
    evaluations_per_step = 1
    evaluations_per_segment = 1
    loop = verlet_loop
