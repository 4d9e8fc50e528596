"""Stability of explicit steps: the highest natural frequency at the current state.

omega_max^2 is the largest eigenvalue of M^-1 K(q), K the tangent stiffness.
Power iteration needs only products M^-1 K z, which a central difference of the
compiled evaluation gives directly (it already includes the mass solve), so
this uses the one implementation of the physics and no stiffness matrix.
"""
import math

import numpy as np

from ..physics.compiled import entry_point
from ..physics.kernels import evaluate

SAFETY = 0.9  # fraction of the stability limit used by the automatic step


def omega_max(model, work, state, iterations=200, rtol=1e-4, seed=0):
    """Highest natural frequency [rad/s] of the model linearised at ``state`` (NaN if
    the forces there are not finite)."""
    A = model.arrays
    nq = 2 * A.n_free
    q0 = state[model.slice_q].copy()
    zero_v = np.zeros(nq)
    phi_ref = state[model.slice_phi].copy()
    u = np.zeros((max(model.n_channels, 1), 3))
    length = float(np.min(A.beam_e))
    z = np.random.default_rng(seed).standard_normal(nq)
    plus = np.empty(nq)
    force = entry_point(evaluate, A, work, 0.0, q0, zero_v, u, phi_ref, False)
    lam_old = 0.0
    lam = 0.0
    for _ in range(iterations):
        norm = np.linalg.norm(z)
        if not 0 < norm < np.inf:
            return math.nan
        z /= norm
        eps = 1e-7 * length
        force(A, work, 0.0, q0 + eps * z, zero_v, u, phi_ref, False)
        plus[:] = work.acc
        force(A, work, 0.0, q0 - eps * z, zero_v, u, phi_ref, False)
        w = -(plus - work.acc) / (2 * eps)  # M^-1 K z
        lam = float(np.dot(z, w))  # eigenvalues are real, positive: z.w -> lambda_max
        z = w
        if abs(lam - lam_old) <= rtol * abs(lam):
            break
        lam_old = lam
    return math.sqrt(max(lam, 0.0))


def stable_step(integrator, omega, damping=0.0):
    """Largest fixed step of ``integrator`` that is stable at frequency omega, with
    stiffness-proportional damping coefficient ``damping`` [s]: that makes the
    highest modes decay at rate ~ damping * omega^2, a real eigenvalue that
    explicit methods must resolve too."""
    if omega <= 0:
        return math.inf
    limit = integrator.stability_bound / omega
    if damping > 0:
        limit = min(limit, integrator.real_stability_bound / (damping * omega ** 2))
    return limit


def step_limit(model, integrator, work, state):
    """Largest stable fixed step of ``integrator`` (an Integrator class or instance) for
    ``model`` linearised at ``state``, with the model's largest beam damping: the
    limit that the automatic step takes SAFETY of, for tests and benchmarks that
    place their steps relative to it."""
    omega = omega_max(model, work, state)
    return stable_step(integrator, omega, float(np.max(model.arrays.beam_damp)))
