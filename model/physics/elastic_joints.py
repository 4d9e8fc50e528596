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
from .tangent import add, angle_stiffness

#: the scene keys of an elastic joint in the columns of A.e_par, and those columns
ELASTIC_PARAMETERS = ("rotor_inertia", "gear_ratio", "stiffness", "damping", "friction_viscous",
                      "friction_coulomb", "friction_rate")
E_J, E_N, E_K, E_C, E_FV, E_FC, E_FR = range(7)
#: the columns of W.motor: the motor angle and rate, the torque on the rotor, the spring's
#: torque on the link
THETA, THETA_RATE, ROTOR_TORQUE, SPRING_TORQUE = range(4)


@jit_inner
def take_motor_states(A, W, q, v):
    """The motor angles and rates of the elastic joints from the coordinates after the
    free nodes' positions."""
    m0 = 2 * A.n_free  # the first motor coordinate
    for e in range(A.e_joint.shape[0]):
        W.motor[e, THETA] = q[m0 + e]
        W.motor[e, THETA_RATE] = v[m0 + e]


@jit_inner
def motor_friction(A, W, e):
    """The friction torque on the rotor of elastic joint e and its slope -d tau / d rate."""
    rate = W.motor[e, THETA_RATE]
    fv, fc, fr = A.e_par[e, E_FV], A.e_par[e, E_FC], A.e_par[e, E_FR]
    th = math.tanh(rate / fr)
    return -fv * rate - fc * th, fv + fc / fr * (1.0 - th * th)


@jit_inner
def elastic_forces(A, W, tau, u):
    """The force part ``elastic``: each spring's torque on its link angle (onto the end
    tangents' moments), and the torque on each rotor (the input, the spring's reaction
    through the gear, the friction); returns (input power, dissipated power)."""
    p_in = 0.0
    p_diss = 0.0
    for e in range(A.e_joint.shape[0]):
        j = A.e_joint[e]
        ang, rate = joint_angle(A, W, j)
        n, c = A.e_par[e, E_N], A.e_par[e, E_C]
        theta, theta_rate = W.motor[e, THETA], W.motor[e, THETA_RATE]
        deflection_rate = theta_rate / n - rate
        torque = A.e_par[e, E_K] * (theta / n - ang) + c * deflection_rate
        W.motor[e, SPRING_TORQUE] = torque
        # the spring torque does virtual work torque * d(alpha) on the link
        add_end_moment(A, W, A.j_cb[j], A.j_ce[j], -torque)
        if A.j_pb[j] >= 0:
            add_end_moment(A, W, A.j_pb[j], A.j_pe[j], torque)
        drive = channel(u, A.j_channel[j], tau)[0]
        friction = motor_friction(A, W, e)[0]
        W.motor[e, ROTOR_TORQUE] = drive - torque / n + friction
        p_in += drive * theta_rate
        p_diss += c * deflection_rate * deflection_rate - friction * theta_rate
    return p_in, p_diss


@jit_inner
def rotor_accelerations(A, W):
    """theta'' = (torque on the rotor) / J, after the nodes' accelerations in W.acc."""
    m0 = 2 * A.n_free  # the first motor coordinate
    for e in range(A.e_joint.shape[0]):
        W.acc[m0 + e] = W.motor[e, ROTOR_TORQUE] / A.e_par[e, E_J]


@jit_inner
def rotor_kinetic_energy(A, W):
    """1/2 J theta'^2 of the rotors (W.motor: an evaluation at this state)."""
    T = 0.0
    for e in range(A.e_joint.shape[0]):
        T += A.e_par[e, E_J] * W.motor[e, THETA_RATE] ** 2
    return 0.5 * T


@jit_inner
def elastic_energy(A, W, energy):
    """The springs' energies 1/2 k (theta / N - alpha)^2 added to ``energy``, one by one."""
    for e in range(A.e_joint.shape[0]):
        ang, _ = joint_angle(A, W, A.e_joint[e])
        deflection = W.motor[e, THETA] / A.e_par[e, E_N] - ang
        energy += 0.5 * A.e_par[e, E_K] * deflection * deflection
    return energy


@jit_inner
def elastic_tangent(A, W, T, K, C, band, want_c):
    """The springs, dampers and motor friction of the elastic joints in K = -df/dq and
    C = -df/dqdot. With g = grad(alpha), g_r = grad(alpha') at fixed velocities and the
    motor coordinate m: K_nn = k g g^T + c g g_r^T (and the spring torque's geometric part
    through T.moment, as for a joint torque), K_nm = -k / N g, K_mn = -(k g + c g_r) / N,
    K_mm = k / N^2; C_nn = c g g^T, C_nm = C_mn^T = -c / N g, C_mm = c / N^2 + the
    friction's slope. The motor coordinates lie outside the nodes' band: with ``band``
    their entries go to T.motor_nodes (K_nm, K_mn, C_nm at each support node of the
    joint's angle) and T.motor_diag (K_mm, C_mm) instead, for the implicit integrator to
    condense them out (model/run/integrators/genalpha.py)."""
    nf = A.n_free
    g, gr = T.g, T.gr
    for e in range(A.e_joint.shape[0]):
        j = A.e_joint[e]
        m = 2 * nf + e
        n, k, c = A.e_par[e, E_N], A.e_par[e, E_K], A.e_par[e, E_C]
        torque = W.motor[e, SPRING_TORQUE]
        T.moment[A.j_cb[j], A.j_ce[j]] -= torque
        if A.j_pb[j] >= 0:
            T.moment[A.j_pb[j], A.j_pe[j]] += torque
        angle_stiffness(A, W, T, K, C, band, want_c, j, k, c)  # K_nn, C_nn (g, g_r)
        for p in range(T.j_ptr[j], T.j_ptr[j + 1]):
            i = T.j_node[p]
            if i >= nf:
                continue
            for axis in range(2):
                r = 2 * i + axis
                knm = -k / n * g[i, axis]
                kmn = -(k * g[i, axis] + c * gr[i, axis]) / n
                cnm = -c / n * g[i, axis]
                if band:  # outside the nodes' band: beside it, T.motor_*
                    T.motor_nodes[p, 0, axis] = knm
                    T.motor_nodes[p, 1, axis] = kmn
                    T.motor_nodes[p, 2, axis] = cnm
                    continue
                add(K, band, r, m, knm)
                add(K, band, m, r, kmn)
                if want_c and c != 0.0:
                    add(C, band, r, m, cnm)
                    add(C, band, m, r, cnm)
        cmm = c / (n * n) + motor_friction(A, W, e)[1]
        if band:
            T.motor_diag[e, 0] = k / (n * n)
            T.motor_diag[e, 1] = cmm
            continue
        add(K, band, m, m, k / (n * n))
        if want_c:
            add(C, band, m, m, cmm)
