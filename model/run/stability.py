"""Stability of explicit steps: the highest natural frequency and the fastest damping
at the current state.

omega_max^2 is the largest eigenvalue of M^-1 K(q), K the tangent stiffness, and the
fastest decay rate of the damping the largest eigenvalue of M^-1 C, C = -df/dqdot at
rest (beam damping, spring dampers, joint friction). Power iteration needs only
products M^-1 K z and M^-1 C z, which central differences of the compiled evaluation
in the positions and in the velocities give directly (it already includes the mass
solve, the rotors' and bodies' inertia too), so this uses the one implementation of
the physics and no matrix.

Joint friction is why the damping needs its own estimate: near rest the smoothed
Coulomb friction F_c tanh(rate / friction_rate) is a viscous F_c / friction_rate
(50 N m s/rad for 0.5 N m over 0.01 rad/s) on the joint angle, the angle between end
tangents, whose inertia is that of the few nodes its stencils reach, ~ m e^3: without
a rotor on the joint that decays at 8.5e5 1/s on an arm of 5 kg links at 8 elements
per link (tests/torque_arm.py), growing as the elements^3, so an explicit step must be
300 times shorter than the vibrations ask for.

End stops (model/physics/stops.py) count whether engaged or not: the step is chosen once
for a run, and any stop is within reach of it. Both estimates engage every stop at the
joint's angle of the state (its stiffness acts on either side), the damping's a little
inside the lower limit (STOP_DEPTH), where the linear law's damper acts on either sign
of the rate; the restitution law's damping, at most a damping ratio of alpha / 2 of the
stop's own vibration, is left to the stiffness's bound.

Obstacles: a contact is a spring k (and a damper c) on the nodes in contact, whose
frequency the state where the step is chosen (a run's start, most often out of contact)
does not show. So both estimates take the beams and joints alone (the arrays with the
obstacles' stiffness and damping set to zero) and add the stiffest obstacle in reach:
k times the largest eigenvalue of M_ff^-1 on its nodes (Arrays.o_minv) bounds the
eigenvalues of M^-1 K_contact whichever of them touch, and the largest eigenvalue of a
sum is at most the sum of the largest (Weyl). An obstacle is in reach when one of its
nodes is in contact or within twice the network's length (its beams' lengths and hub
radii summed) of its surface: no node of a network held to the ground moves farther
from where it is; a network held by nothing reaches everything. The friction's viscosity
mu N / v_r near rest grows with the normal force, which is only known in contact: the
damping estimate takes it from the nodes in contact at the state.
"""
import math
from typing import NamedTuple

import numpy as np

from ..physics.compiled import entry_point
from ..physics.elastic_joints import E_C, E_FC, E_FR, E_FV
from ..physics.kernels import SPRING, evaluate
from ..physics.outputs import J_ANGLE, compute_outputs
from ..physics.stops import NO_LIMIT

SAFETY = 0.9  # fraction of the stability limit used by the automatic step
#: how far inside its lower limit the damping estimate engages a stop [rad]: its spring's
#: torque there, k x STOP_DEPTH, keeps the linear law's torque above the clip for the
#: estimate's joint rates (~1e-7 rad/s) unless limit_damping / limit_stiffness > 1e4 s
STOP_DEPTH = 1e-3


class Limits(NamedTuple):
    """What limits an explicit step at a state."""
    omega: float  # highest natural frequency [rad/s] (NaN: the forces are not finite)
    rate: float   # fastest decay rate of the damping at rest [1/s] (0: no damping)


def limits(model, work, state):
    """The highest natural frequency and the fastest damping of ``model`` at ``state``."""
    return Limits(omega_max(model, work, state), damping_rate(model, work, state))


def omega_max(model, work, state, iterations=200, rtol=1e-4, seed=0):
    """Highest natural frequency [rad/s] of the model linearised at ``state`` (NaN if
    the forces there are not finite)."""
    A = model.arrays
    length = float(np.min(A.beam_e))
    lam = _largest_eigenvalue(model, _apart(engaged_stops(model, work, state, 0.0)), work,
                              state, 1e-7 * length, False, iterations, rtol, seed)
    lam += _contact_bound(model, state, A.o_k)
    return math.sqrt(max(lam, 0.0)) if math.isfinite(lam) else math.nan


def damping_rate(model, work, state, arrays=None, iterations=200, rtol=1e-4, seed=0):
    """Fastest decay rate [1/s] of the velocity-proportional forces of the model at rest
    at the positions of ``state`` (``arrays``: the model's arrays, or a copy with some
    of the damping taken out): the largest eigenvalue of M^-1 C; 0 without damping."""
    A = engaged_stops(model, work, state, STOP_DEPTH) if arrays is None else arrays
    friction = (A.j_fv != 0.0) | (A.j_fc != 0.0)
    dampers = (A.j_kind == SPRING) & (A.j_c != 0.0)
    motors = np.any(A.e_par[:, [E_C, E_FV, E_FC]] != 0.0, axis=1)  # elastic joints
    contact = _contact_bound(model, state, A.o_d)
    if not (np.any(A.beam_damp > 0.0) or np.any(friction) or np.any(dampers) or
            np.any(motors) or np.any(A.s_c > 0.0) or np.any(A.o_mu > 0.0)):
        return contact
    # a velocity step that keeps every joint rate far inside the friction's smoothing
    # (a joint rate is about a velocity difference over an element), and every sliding
    # speed inside the obstacles'
    smoothing = float(np.min(np.concatenate([A.j_fr[friction],
                                             A.e_par[A.e_par[:, E_FC] != 0.0, E_FR],
                                             A.o_vr[A.o_mu > 0.0]]), initial=1.0))
    step = 1e-7 * float(np.min(A.beam_e)) * min(1.0, smoothing)
    lam = _largest_eigenvalue(model, A._replace(o_d=np.zeros_like(A.o_d)), work, state, step,
                              True, iterations, rtol, seed)
    return max(lam, 0.0) + contact if math.isfinite(lam) else math.nan


def _apart(A):
    """The arrays without the obstacles' springs and dampers (as A if it has none)."""
    if not A.o_k.shape[0]:
        return A
    return A._replace(o_k=np.zeros_like(A.o_k), o_d=np.zeros_like(A.o_d))


def _contact_bound(model, state, per_node):
    """The largest of ``per_node`` (each obstacle's stiffness or damping) times the largest
    eigenvalue of M_ff^-1 on its nodes, over the obstacles in reach at ``state``: a bound
    on the eigenvalues the contacts add to M^-1 K (or M^-1 C)."""
    A = model.arrays
    if not A.o_k.shape[0]:
        return 0.0
    q = state[model.slice_q][:2 * A.n_free].reshape(-1, 2)  # the nodes' (motor angles follow)
    held = A.n_free < A.n_nodes
    reach = 2.0 * (float(np.sum(A.beam_L)) + float(np.max(A.j_radius, initial=0.0)))
    bound = 0.0
    for o in range(A.o_k.shape[0]):
        nodes = A.o_node[A.o_ptr[o]:A.o_ptr[o + 1]]
        gaps = q[nodes] @ A.o_n[o] - A.o_c[o]
        if nodes.shape[0] and (not held or float(np.min(gaps)) <= reach):
            bound = max(bound, float(per_node[o] * A.o_minv[o]))
    return bound


def engaged_stops(model, work, state, depth):
    """The model's arrays with every end stop engaged at its joint's angle at ``state``:
    both limits there (depth 0), or the lower ``depth`` above it and no upper."""
    A = model.arrays
    if A.s_joint.shape[0] == 0:
        return A
    table = np.array([(J_ANGLE, j) for j in A.s_joint], dtype=np.int64)
    angles = np.zeros(table.shape[0])
    u = np.zeros((max(model.n_channels, 1), 3))
    entry_point(compute_outputs, A, work, state, 0.0, u, table, angles)(
        A, work, state, 0.0, u, table, angles)
    return A._replace(s_min=angles + depth,
                      s_max=angles if depth == 0.0 else np.full_like(angles, NO_LIMIT))


def _largest_eigenvalue(model, A, work, state, eps, velocities, iterations, rtol, seed):
    """Power iteration on M^-1 K (``velocities`` False) or M^-1 C (True), each product a
    central difference of the accelerations over ``eps`` in the positions or in the
    velocities about rest at the positions of ``state``; NaN if the forces are not
    finite."""
    nq = A.n_q
    q0 = state[model.slice_q].copy()
    zero_v = np.zeros(nq)
    phi_ref = state[model.slice_phi].copy()
    u = np.zeros((max(model.n_channels, 1), 3))
    z = np.random.default_rng(seed).standard_normal(nq)
    plus = np.empty(nq)
    force = entry_point(evaluate, A, work, 0.0, q0, zero_v, u, phi_ref, False)

    def acceleration(dz):
        if velocities:
            force(A, work, 0.0, q0, dz, u, phi_ref, False)
        else:
            force(A, work, 0.0, q0 + dz, zero_v, u, phi_ref, False)
        return work.acc

    lam_old = lam = 0.0
    for _ in range(iterations):
        norm = np.linalg.norm(z)
        if not 0 < norm < np.inf:
            return math.nan
        z /= norm
        plus[:] = acceleration(eps * z)
        w = -(plus - acceleration(-eps * z)) / (2 * eps)  # M^-1 K z or M^-1 C z
        lam = float(np.dot(z, w))  # eigenvalues are real, >= 0: z.w -> lambda_max
        z = w
        if abs(lam - lam_old) <= rtol * abs(lam):
            break
        lam_old = lam
    return lam


def joint_damping(model, work, state):
    """The joints with friction or a damper, fastest first: (name, viscosity near rest
    [N m s/rad], decay rate [1/s]; their ratio is the inertia the joint's damping acts
    on, its end tangents' and any rotor's [kg m^2]), each rate that of the joint's
    damping alone (damping_rate on the arrays without the others)."""
    A = model.arrays
    names = list(model.scene.joints)
    found = []
    for j in range(A.j_kind.shape[0]):
        viscosity = A.j_fv[j] + (A.j_fc[j] / A.j_fr[j] if A.j_fc[j] != 0.0 else 0.0) + \
            (A.j_c[j] if A.j_kind[j] == SPRING else 0.0)
        if viscosity == 0.0:
            continue
        alone = A._replace(beam_damp=np.zeros_like(A.beam_damp), o_d=np.zeros_like(A.o_d),
                           o_mu=np.zeros_like(A.o_mu),
                           **{k: _only(getattr(A, k), j) for k in ("j_c", "j_fv", "j_fc")})
        found.append((names[j], float(viscosity), damping_rate(model, work, state, alone)))
    return sorted(found, key=lambda item: -item[2])


def _only(values, j):
    kept = np.zeros_like(values)
    kept[j] = values[j]
    return kept


def stable_step(integrator, omega, rate=0.0):
    """Largest fixed step of ``integrator`` that is stable at frequency omega with damping
    that decays at ``rate`` [1/s] (a real eigenvalue that explicit methods must resolve
    too: stiffness-proportional beam damping makes the highest modes decay at ~ damping x
    omega^2, joint friction near rest at its viscosity over the inertia it acts on)."""
    limit = integrator.stability_bound / omega if omega > 0 else math.inf
    if rate > 0:
        limit = min(limit, integrator.real_stability_bound / rate)
    return limit


def step_limit(model, integrator, work, state):
    """Largest stable fixed step of ``integrator`` (an Integrator class or instance) for
    ``model`` linearised at ``state``: the limit that the automatic step takes SAFETY
    of, for tests and benchmarks that place their steps relative to it."""
    return stable_step(integrator, *limits(model, work, state))
