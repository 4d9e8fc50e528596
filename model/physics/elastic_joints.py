"""Elastic joints: the flexible-joint robot model (Spong 1987), a force part
(model/physics/parts.py, feature ``elastic``) with its force, energy and tangent side by
side, and the motor coordinates it adds.

An elastic joint is a revolute joint whose motor drives the link through a gear of ratio
N and a torsional spring and damper (a harmonic drive's flexspline). The motor rotor is a
degree of freedom of its own: its angle theta relative to its stator on the parent (the
ground, or the parent beam's end) is a generalized coordinate, appended after the free
nodes' positions (model/physics/layout.py). Spong's assumption: the rotor's kinetic
energy is that of its spin alone, 1/2 J theta'^2, so its inertia is a constant diagonal
entry of the mass matrix (the carrier's rotation, of order 1 / N of the rotor's rate, is
left out of it). The link angle alpha is the joint's angle, the same as for every other
revolute joint (kernels.joint_angle: child tangent minus parent tangent), so whatever
acts on joint angles (an end stop) acts on it unchanged. With the spring's deflection on
the link side, delta = theta / N - alpha,

    V = 1/2 k delta^2                       (energy.elastic)
    tau_s = k delta + c delta'              the spring torque on the link, on alpha
    J theta'' = tau - tau_s / N + tau_f     tau the input <joint>.torque on the rotor,
    tau_f = -f_v theta' - f_c tanh(theta' / f_r)   the motor's friction

the damper and the friction dissipating c delta'^2 - tau_f theta' (energy.dissipated),
the input putting in tau theta' (energy.input_work). With the link held, the motor
oscillates at omega^2 = k / (N^2 J); a free link of inertia J_l about the joint adds
k / J_l to that (the two-inertia system); as k grows the motor locks to the link, theta
= N alpha, and the joint becomes a torque joint N tau with the reflected rotor inertia
N^2 J. The spring starts relaxed: theta(0) = N angle0.
"""
import math

from .compiled import jit_inner
from .kernels import add_end_moment, channel, joint_angle
from .tangent import add, add_outer, joint_gradients


@jit_inner
def take_motor_states(A, W, q, v):
    """The motor angles and rates of the elastic joints from the coordinates after the
    free nodes' positions."""
    m0 = 2 * A.n_free  # the first motor coordinate
    for e in range(A.e_joint.shape[0]):
        W.m_angle[e] = q[m0 + e]
        W.m_rate[e] = v[m0 + e]


@jit_inner
def motor_friction(A, W, e):
    """The friction torque on the rotor of elastic joint e and its slope -d tau / d rate."""
    rate = W.m_rate[e]
    th = math.tanh(rate / A.e_fr[e])
    return (-A.e_fv[e] * rate - A.e_fc[e] * th,
            A.e_fv[e] + A.e_fc[e] / A.e_fr[e] * (1.0 - th * th))


@jit_inner
def elastic_forces(A, W, tau, u):
    """The force part ``elastic``: each spring's torque on its link angle (onto the end
    tangents' moments), and the torque on each rotor (W.m_force: the input, the spring's
    reaction through the gear, the friction); returns (input power, dissipated power)."""
    p_in = 0.0
    p_diss = 0.0
    for e in range(A.e_joint.shape[0]):
        j = A.e_joint[e]
        ang, rate = joint_angle(A, W, j)
        n = A.e_n[e]
        deflection_rate = W.m_rate[e] / n - rate
        torque = A.e_k[e] * (W.m_angle[e] / n - ang) + A.e_c[e] * deflection_rate
        W.e_torque[e] = torque
        # the spring torque does virtual work torque * d(alpha) on the link
        add_end_moment(A, W, A.j_cb[j], A.j_ce[j], -torque)
        if A.j_pb[j] >= 0:
            add_end_moment(A, W, A.j_pb[j], A.j_pe[j], torque)
        drive = channel(u, A.j_channel[j], tau)[0]
        friction = motor_friction(A, W, e)[0]
        W.m_force[e] = drive - torque / n + friction
        p_in += drive * W.m_rate[e]
        p_diss += A.e_c[e] * deflection_rate * deflection_rate - friction * W.m_rate[e]
    return p_in, p_diss


@jit_inner
def rotor_accelerations(A, W):
    """theta'' = (torque on the rotor) / J, after the nodes' accelerations in W.acc."""
    m0 = 2 * A.n_free  # the first motor coordinate
    for e in range(A.e_joint.shape[0]):
        W.acc[m0 + e] = W.m_force[e] / A.e_J[e]


@jit_inner
def rotor_kinetic_energy(A, W):
    """1/2 J theta'^2 of the rotors (W.m_rate: an evaluation at this state)."""
    T = 0.0
    for e in range(A.e_joint.shape[0]):
        T += A.e_J[e] * W.m_rate[e] * W.m_rate[e]
    return 0.5 * T


@jit_inner
def elastic_energy(A, W, energy):
    """The springs' energies 1/2 k (theta / N - alpha)^2 added to ``energy``, one by one."""
    for e in range(A.e_joint.shape[0]):
        ang, _ = joint_angle(A, W, A.e_joint[e])
        deflection = W.m_angle[e] / A.e_n[e] - ang
        energy += 0.5 * A.e_k[e] * deflection * deflection
    return energy


@jit_inner
def elastic_tangent(A, W, T, K, C, band, want_c):
    """The springs, dampers and motor friction of the elastic joints in K = -df/dq and
    C = -df/dqdot. With g = grad(alpha), g_r = grad(alpha') at fixed velocities and the
    motor coordinate m: K_nn = k g g^T + c g g_r^T (and the spring torque's geometric part
    through T.moment, as for a joint torque), K_nm = -k / N g, K_mn = -(k g + c g_r) / N,
    K_mm = k / N^2; C_nn = c g g^T, C_nm = C_mn^T = -c / N g, C_mm = c / N^2 + the
    friction's slope. (The motor coordinates lie outside the nodes' band: the banded
    storage leaves these couplings out.)"""
    nf = A.n_free
    g, gr = T.g, T.gr
    for e in range(A.e_joint.shape[0]):
        j = A.e_joint[e]
        m = 2 * nf + e
        n, k, c = A.e_n[e], A.e_k[e], A.e_c[e]
        torque = W.e_torque[e]
        T.moment[A.j_cb[j], A.j_ce[j]] -= torque
        if A.j_pb[j] >= 0:
            T.moment[A.j_pb[j], A.j_pe[j]] += torque
        joint_gradients(A, W, T, j)
        for p in range(T.j_ptr[j], T.j_ptr[j + 1]):
            i = T.j_node[p]
            for pp in range(T.j_ptr[j], T.j_ptr[j + 1]):
                jn = T.j_node[pp]
                add_outer(K, band, nf, i, g[i, 0], g[i, 1], jn, g[jn, 0], g[jn, 1], k)
                if c != 0.0:
                    add_outer(K, band, nf, i, g[i, 0], g[i, 1], jn, gr[jn, 0], gr[jn, 1], c)
                    if want_c:
                        add_outer(C, band, nf, i, g[i, 0], g[i, 1], jn, g[jn, 0], g[jn, 1], c)
            if i >= nf:
                continue
            for axis in range(2):
                r = 2 * i + axis
                add(K, band, r, m, -k / n * g[i, axis])
                add(K, band, m, r, -(k * g[i, axis] + c * gr[i, axis]) / n)
                if want_c and c != 0.0:
                    add(C, band, r, m, -c / n * g[i, axis])
                    add(C, band, m, r, -c / n * g[i, axis])
        add(K, band, m, m, k / (n * n))
        if want_c:
            add(C, band, m, m, c / (n * n) + motor_friction(A, W, e)[1])
