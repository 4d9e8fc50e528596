"""Dormand-Prince 5(4): explicit, adaptive, error-controlled (Hairer, Norsett &
Wanner, Solving ODEs I, II.5), FSAL.

The local error estimate (5th minus embedded 4th order solution) is kept
below atol + rtol |y| in the RMS norm over positions and velocities; the step
is clipped (or stretched by up to 1 %) to land exactly on the end of each segment,
and the proposed step
is carried over to the next segment (it is part of the saved state). ``dt``
caps the step (0: no cap of its own).

The step never exceeds SAFETY x 3.3 / omega_max (omega_max at the initial state):
at loose tolerances the error estimate does not see the stiff axial modes until
they have grown from round-off to the tolerance, which on two_link at rtol 1e-3
is an energy error of the order of the motion's own; below that cap the error
controller works as intended. The first step is that cap too.
"""
import numpy as np

from ...physics.compiled import jit, jit_inner
from ...physics.kernels import all_finite, part_updates, update_phi_ref
from ...physics.layout import frame_angles, motion, offsets, positions, velocities
from ..stability import SAFETY, omega_max
from ..segment import C_CHUNK, R_H, R_TAU, begin_chunk, end_chunk
from .base import NOT_FINITE, OK, STEP_UNDERFLOW, WORK_LIMIT, Integrator, derivative

C2, C3, C4, C5 = 1 / 5, 3 / 10, 4 / 5, 8 / 9
A21 = 1 / 5
A31, A32 = 3 / 40, 9 / 40
A41, A42, A43 = 44 / 45, -56 / 15, 32 / 9
A51, A52, A53, A54 = 19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729
A61, A62, A63, A64, A65 = 9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656
B1, B3, B4, B5, B6 = 35 / 384, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84
E1, E3, E4, E5, E6, E7 = (71 / 57600, -71 / 16695, 71 / 1920, -17253 / 339200, 22 / 525,
                          -1 / 40)
STABILITY_BOUND = 3.3  # |h lambda| on the imaginary axis where DOPRI5 stays stable


@jit
def dopri5_loop(A, W, y, S, h_max, rtol, atol, max_steps, control, counts):
    """Advance y over the segment in steps of its own choice, at most max_steps of them
    (accepted and rejected) and at most S.cnt[C_CHUNK] per call. control: the proposed
    step, the last accepted error norm and whether the last attempt was rejected (in and
    out). counts: accepted and rejected steps and evaluations of the segment, rejected
    steps since the start of the run."""
    status = begin_chunk(A, W, y, S)
    if status != OK:
        return status
    duration = S.rec[R_H]
    tau = S.rec[R_TAU]
    u = S.u
    nq = A.n_q
    nq2 = offsets(nq)[2]  # error-controlled components: q and v
    phi_ref = frame_angles(y, nq)
    z = motion(y, nq)
    m = z.shape[0]
    st = W.stages
    k1, k2, k3, k4, k5, k6, k7, tmp, ynew = (
        motion(st[0], nq), motion(st[1], nq), motion(st[2], nq), motion(st[3], nq),
        motion(st[4], nq), motion(st[5], nq), motion(st[6], nq), motion(st[7], nq),
        motion(st[8], nq))
    h = control[0]
    err_old = control[1]
    rejected = control[2] != 0.0
    accepted0, rejected0, evals0 = counts[0], counts[1], counts[2]
    if tau == 0.0:  # the first chunk of the segment (a later one carries k1)
        counts[0] = counts[1] = counts[2] = 0
        accepted0 = rejected0 = evals0 = 0
        control[3] = h
        control[4] = err_old
        derivative(A, W, 0.0, z, u, phi_ref, k1)
        counts[2] += 1
        rejected = False
    budget = S.cnt[C_CHUNK]
    while tau < duration:
        if counts[0] + counts[1] >= max_steps:  # the up-front count is only a lower bound
            status = WORK_LIMIT
            break
        if counts[0] + counts[1] - accepted0 - rejected0 >= budget:
            break  # the chunk is done, the segment is not
        if h_max > 0.0 and h > h_max:
            h = h_max
        hs, last = step_to_end(h, duration - tau, h_max)
        if hs <= 1e-12 * duration:
            status = STEP_UNDERFLOW
            break
        for i in range(m):
            tmp[i] = z[i] + hs * A21 * k1[i]
        derivative(A, W, tau + C2 * hs, tmp, u, phi_ref, k2)
        for i in range(m):
            tmp[i] = z[i] + hs * (A31 * k1[i] + A32 * k2[i])
        derivative(A, W, tau + C3 * hs, tmp, u, phi_ref, k3)
        for i in range(m):
            tmp[i] = z[i] + hs * (A41 * k1[i] + A42 * k2[i] + A43 * k3[i])
        derivative(A, W, tau + C4 * hs, tmp, u, phi_ref, k4)
        for i in range(m):
            tmp[i] = z[i] + hs * (A51 * k1[i] + A52 * k2[i] + A53 * k3[i] + A54 * k4[i])
        derivative(A, W, tau + C5 * hs, tmp, u, phi_ref, k5)
        for i in range(m):
            tmp[i] = z[i] + hs * (A61 * k1[i] + A62 * k2[i] + A63 * k3[i] + A64 * k4[i] +
                                  A65 * k5[i])
        derivative(A, W, tau + hs, tmp, u, phi_ref, k6)
        for i in range(m):
            ynew[i] = z[i] + hs * (B1 * k1[i] + B3 * k3[i] + B4 * k4[i] + B5 * k5[i] +
                                   B6 * k6[i])
        derivative(A, W, tau + hs, ynew, u, phi_ref, k7)
        counts[2] += 6
        err = 0.0
        for i in range(nq2):
            e = hs * (E1 * k1[i] + E3 * k3[i] + E4 * k4[i] + E5 * k5[i] + E6 * k6[i] +
                      E7 * k7[i])
            sc = atol + rtol * max(abs(z[i]), abs(ynew[i]))
            err += (e / sc) ** 2
        err = np.sqrt(err / nq2)
        if not err <= 1.0:  # also catches NaN
            if not np.isfinite(err):
                if hs <= 1e-12 * duration:
                    status = NOT_FINITE
                    break
                h = 0.25 * hs
            else:
                h = hs * max(0.2, 0.9 * err ** -0.2)
            counts[1] += 1
            counts[3] += 1
            rejected = True
            continue
        # PI control (Hairer's DOPRI5, beta = 0.04): fewer rejections at the
        # stability boundary, where the stiff axial modes hold the step
        factor = min(5.0, max(0.2, 0.9 * max(err, 1e-10) ** -0.17 * err_old ** 0.04))
        err_old = max(err, 1e-4)
        if rejected:
            factor = min(factor, 1.0)
        rejected = False
        for i in range(m):
            z[i] = ynew[i]
            k1[i] = k7[i]  # first same as last
        update_phi_ref(A, W, z, phi_ref)
        part_updates(A, W, positions(z, nq), velocities(z, nq), phi_ref, hs, False)
        counts[0] += 1
        tau = duration if last else tau + hs
        h = hs * factor if not last else max(h, hs * factor)
    finished = status != OK or tau >= duration
    if status == OK:
        control[0] = h
        control[1] = err_old
        control[2] = 0.0 if finished or not rejected else 1.0
        if finished and not all_finite(y):
            status = NOT_FINITE
        if not finished:
            S.rec[R_TAU] = tau  # the segment goes on in the next chunk
    if status != OK:
        restore_control(control)
    return end_chunk(A, W, y, S, status, finished, counts[0] - accepted0,
                     counts[2] - evals0)


@jit_inner
def step_to_end(h, remaining, h_max):
    """(the step to take, whether it ends the segment) for a proposed step h with
    ``remaining`` of the segment left. A step that would leave less than 1 % of itself
    takes the rest instead (Hairer's DOPRI5 does the same): steps proposed from the
    error, or capped at a solver.dt that divides the segment, add up to a few ulps short
    of its end, and the sliver left (1.1e-16 s of 1 ms) is below any step the error
    control can take. Where the rest exceeds the cap, two steps of half of it."""
    if remaining > 1.01 * h:
        return h, False
    if h_max > 0.0 and remaining > h_max:
        return 0.5 * remaining, False
    return remaining, True


@jit_inner
def restore_control(control):
    """The step controller as it was at the start of the segment (a failed segment)."""
    control[0] = control[3]
    control[1] = control[4]
    control[2] = 0.0


class Dopri5(Integrator):
    name = "dopri5"
    loop = dopri5_loop
    options = ("rtol", "atol", "max_steps")
    stages = 9  # k1 .. k7, the stage argument and the new solution
    adaptive = True
    evaluations_per_step = 7  # 6 per attempted step with FSAL; the loop counts exactly
    stability_bound = STABILITY_BOUND
    real_stability_bound = 3.3

    def automatic_step(self, model, work, y):
        return 0.0  # no cap: the error controller chooses

    def loop_data(self, model, work, y, u):
        self.stable_step = SAFETY * STABILITY_BOUND / omega_max(model, work, y)
        self._control = np.zeros(5)
        self._counts = np.zeros(4, dtype=np.int64)
        return (self.largest_step, self.rtol, self.atol, self.max_steps, self._control,
                self._counts)

    @property
    def largest_step(self):
        return min(self.dt, self.stable_step) if self.dt > 0 else self.stable_step

    @property
    def rejected(self):
        """Rejected steps since the start of the run."""
        return int(self._counts[3])

    def reset(self):
        self._control[:] = (self.largest_step, 1e-4, 0.0, self.largest_step, 1e-4)
        self._counts[:] = 0

    def undo(self):
        restore_control.py_func(self._control)

    def get_state(self):
        return self._control.copy()

    def set_state(self, state):
        self._control[:] = state
