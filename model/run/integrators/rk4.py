"""Classical fourth-order Runge-Kutta at a fixed step (the paper's integrator)."""
from ...physics.compiled import jit
from ...physics.kernels import all_finite, part_updates, update_phi_ref
from ...physics.layout import frame_angles, motion, positions, velocities
from ..segment import C_N, C_NEXT, begin_chunk, chunk, end_chunk
from .base import NOT_FINITE, OK, Integrator, derivative


@jit
def rk4_loop(A, W, y, S):
    status = begin_chunk(A, W, y, S)
    if status != OK:
        return status
    first, last, h = chunk(S)
    u = S.u
    nq = A.n_q
    phi_ref = frame_angles(y, nq)
    z = motion(y, nq)
    m = z.shape[0]
    st = W.stages
    k1, k2, k3, k4, tmp = (motion(st[0], nq), motion(st[1], nq), motion(st[2], nq),
                           motion(st[3], nq), motion(st[4], nq))
    for step in range(first, last):
        tau = step * h
        derivative(A, W, tau, z, u, phi_ref, k1)
        for i in range(m):
            tmp[i] = z[i] + 0.5 * h * k1[i]
        derivative(A, W, tau + 0.5 * h, tmp, u, phi_ref, k2)
        for i in range(m):
            tmp[i] = z[i] + 0.5 * h * k2[i]
        derivative(A, W, tau + 0.5 * h, tmp, u, phi_ref, k3)
        for i in range(m):
            tmp[i] = z[i] + h * k3[i]
        derivative(A, W, tau + h, tmp, u, phi_ref, k4)
        for i in range(m):
            z[i] += h / 6.0 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i])
        update_phi_ref(A, W, z, phi_ref)
        part_updates(A, W, positions(z, nq), velocities(z, nq), phi_ref, h, False)
    S.cnt[C_NEXT] = last
    return end_chunk(A, W, y, S, OK if all_finite(y) else NOT_FINITE, last == S.cnt[C_N],
                     last - first, 4 * (last - first))


class RK4(Integrator):
    name = "rk4"
    loop = rk4_loop
    stages = 5  # k1 .. k4 and the stage argument
    evaluations_per_step = 4
    stability_bound = 2.828  # 2 sqrt(2): RK4 on the imaginary axis
    real_stability_bound = 2.785
