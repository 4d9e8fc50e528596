"""Classical fourth-order Runge-Kutta at a fixed step (the paper's integrator)."""
from numba import njit

from ..kernels import all_finite, evaluate, update_phi_ref
from .base import NOT_FINITE, OK, Integrator


@njit(cache=True, _nrt=False)
def _derivative(A, W, tau, y, u, phi_ref, out):
    """out = d/dt [q, qd, input work, dissipated] at state y."""
    nq = 2 * A.n_free
    q = y[:nq]
    v = y[nq:2 * nq]
    p_in, p_diss, _ = evaluate(A, W, tau, q, v, u, phi_ref, False)
    for i in range(nq):
        out[i] = v[i]
        out[nq + i] = W.acc[i]
    out[2 * nq] = p_in
    out[2 * nq + 1] = p_diss


@njit(cache=True, _nrt=False)
def rk4_loop(A, W, y, n, h, u):
    m = 4 * A.n_free + 2
    phi_ref = y[m:]
    k1, k2, k3, k4, tmp = W.stages[0, :m], W.stages[1, :m], W.stages[2, :m], \
        W.stages[3, :m], W.stages[4, :m]
    z = y[:m]
    for step in range(n):
        tau = step * h
        _derivative(A, W, tau, z, u, phi_ref, k1)
        for i in range(m):
            tmp[i] = z[i] + 0.5 * h * k1[i]
        _derivative(A, W, tau + 0.5 * h, tmp, u, phi_ref, k2)
        for i in range(m):
            tmp[i] = z[i] + 0.5 * h * k2[i]
        _derivative(A, W, tau + 0.5 * h, tmp, u, phi_ref, k3)
        for i in range(m):
            tmp[i] = z[i] + h * k3[i]
        _derivative(A, W, tau + h, tmp, u, phi_ref, k4)
        for i in range(m):
            z[i] += h / 6.0 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i])
        update_phi_ref(A, W, z, phi_ref)
    return OK if all_finite(y) else NOT_FINITE


class RK4(Integrator):
    name = "rk4"
    order = 4
    stability_bound = 2.828  # 2 sqrt(2): RK4 on the imaginary axis
    real_stability_bound = 2.785
    evaluations_per_step = 4
    loop = rk4_loop
