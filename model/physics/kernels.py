"""Compiled physics: one evaluation of the equations of motion, M qdd = f(q, qd, t).

This is the only implementation of the physics; everything else (integrators,
outputs, the FMU, stability estimates) calls :func:`evaluate`. All arrays come
preallocated in a :class:`~model.assembly.network.Arrays` (constant model data) and a
:class:`~model.assembly.network.Work` (scratch); nothing is allocated per call.

An evaluation runs in three passes:

1. geometry of every beam: its chord frame (docs/method.md §4), the local
   coordinates X, Y of its nodes, the tangent vectors d = sum_m c_m p_m of its end
   nodes from the slope stencils (the hub direction at a clamped end), and for the
   chord-frame measures the slopes theta from the same stencils; their rates;
2. joint torques (inputs, springs) on the tangent angles at the joints;
3. per beam, the "stresses" g = dV/du (+ the Rayleigh damping term), pulled
   back exactly through u(q) (the frame rotation included) into nodal forces.

The bending measure (``bending``) decides pass 3's energy: Hermite elements on the
chord-frame slopes (``paper``, ``five_point``), turning angles between element
chords (``exact``, ``exact_bending``), or Hermite elements each in its own chord
frame on the nodal tangents (``corotational``, ``corotational_bending``, which
takes the tangents of every node in pass 1). Under every measure a beam end's
tangent angle is the angle of its tangent vector d (docs/method.md §9).

The kernels are compiled per configuration (model/physics/compiled.py, Specialising):
the measure's functions, and the scene's force parts (model/physics/parts.py: pass 2's
joints and loads), hubs, rotors and bodies are chosen when :func:`evaluation` compiles,
by the functions declared with ``by_configuration``; nothing else is compiled.

Sign convention: ``W.force`` holds generalised forces -dV/dq + loads.
"""
import math

from .compiled import (at_run_time, by_configuration, constant, in_order, jit, jit_inline,
                       jit_inner, summed, threaded)
from .massmatrix import solve_mass

# joint kinds
FREE, TORQUE, SPRING, MOTION, CLAMP = 0, 1, 2, 3, 4
ELASTIC = 5  # model/physics/elastic_joints.py
TWO_PI = 2.0 * math.pi


@jit_inner
def wrap(angle):
    """Angle in [-pi, pi)."""
    return angle - TWO_PI * math.floor(angle / TWO_PI + 0.5)


@jit_inner
def turn(y, x):
    """atan2(y, x) for the angle between two nearly parallel vectors (cross product y,
    dot product x), as the bending measures take them between neighbouring chords and
    tangents. Where x > 0 and |y| <= 0.66 x, atan(y / x) = r + r z P(z) / Q(z), z = r^2,
    the rational approximation of Cephes (S. L. Moshier, atan.c), within 1.1e-16 (1 ulp)
    of numpy's arctan on 2e5 points of the range; else libm's atan2. In compiled loops
    7 ns against atan2's 34 ns (measured): two per element are most of the corotational
    measure's cost. (The coefficients are literals: read from a global tuple they made
    the kernels slower than atan2.)"""
    if x > 0.0 and abs(y) <= 0.66 * x:
        r = y / x
        z = r * r
        p = ((((-8.750608600031904122785e-1 * z - 1.615753718733365076637e1) * z
               - 7.500855792314704667340e1) * z - 1.228866684490136173410e2) * z
             - 6.485021904942025371773e1)
        q = (((((z + 2.485846490142306297962e1) * z + 1.650270098316988542046e2) * z
               + 4.328810604912902668951e2) * z + 4.853903996359136964868e2) * z
             + 1.945506571482613964425e2)
        return r + r * z * p / q
    return math.atan2(y, x)


@jit_inner
def channel(u, ch, tau):
    """Value and first two time derivatives of input channel ``ch`` at ``tau`` into the segment."""
    return (u[ch, 0] + u[ch, 1] * tau + 0.5 * u[ch, 2] * tau * tau,
            u[ch, 1] + u[ch, 2] * tau, u[ch, 2])


@jit_inner
def prescribe(A, W, tau, u):
    """Hub angles and the positions, velocities, accelerations of the prescribed nodes."""
    for j in range(A.j_kind.shape[0]):
        kind = A.j_kind[j]
        if kind == MOTION:
            ang, rate, acc = channel(u, A.j_channel[j], tau)
            W.psi[j] = A.j_ref[j] + ang
            W.psid[j] = rate
            W.psidd[j] = acc
        elif kind == CLAMP:
            W.psi[j] = A.j_ref[j] + A.j_angle0[j]
            W.psid[j] = 0.0
            W.psidd[j] = 0.0
    for i in range(A.n_free, A.n_nodes):
        j = A.node_hub[i]
        if j < 0:
            W.x[i, 0] = A.x_fixed[i, 0]
            W.x[i, 1] = A.x_fixed[i, 1]
            W.v[i, 0] = 0.0
            W.v[i, 1] = 0.0
            W.a[i, 0] = 0.0
            W.a[i, 1] = 0.0
        else:
            r = A.j_radius[j]
            cp, sp = math.cos(W.psi[j]), math.sin(W.psi[j])
            w, al = W.psid[j], W.psidd[j]
            W.x[i, 0] = A.j_at[j, 0] + r * cp
            W.x[i, 1] = A.j_at[j, 1] + r * sp
            W.v[i, 0] = -r * w * sp
            W.v[i, 1] = r * w * cp
            W.a[i, 0] = -r * (al * sp + w * w * cp)
            W.a[i, 1] = r * (al * cp - w * w * sp)


@jit_inner
def beam_geometry(A, W, b, phi_ref):
    """Pass 1 for beam b: frame, local coordinates, the tangents of the nodes that need
    them (the ends; under the corotational measure every node), the chord-frame slopes
    of the chord-frame measures, and their rates."""
    o = A.beam_off[b]
    n = A.beam_off[b + 1] - o
    bn = A.beam_nodes
    i0, i1 = bn[o], bn[o + n - 1]
    dx = W.x[i1, 0] - W.x[i0, 0]
    dy = W.x[i1, 1] - W.x[i0, 1]
    l = math.sqrt(dx * dx + dy * dy)
    c0, c1 = dx / l, dy / l
    s0, s1 = -c1, c0
    phi = phi_ref[b] + wrap(math.atan2(c1, c0) - phi_ref[b])
    ddx = W.v[i1, 0] - W.v[i0, 0]
    ddy = W.v[i1, 1] - W.v[i0, 1]
    phid = (s0 * ddx + s1 * ddy) / l
    W.beam_l[b] = l
    W.beam_c[b, 0] = c0
    W.beam_c[b, 1] = c1
    W.beam_phi[b] = phi
    W.beam_phid[b] = phid
    for k in range(n):
        i = bn[o + k]
        rx = W.x[i, 0] - W.x[i0, 0]
        ry = W.x[i, 1] - W.x[i0, 1]
        W.X[o + k] = c0 * rx + c1 * ry
        W.Y[o + k] = s0 * rx + s1 * ry
    # rates: everywhere for a damped beam, else where the end tangents' rates (the
    # joints' rates) need them
    S = A.st_idx.shape[1]
    damped = A.beam_damp[b] > 0.0
    for k in range(n):
        if damped or k < S or k >= n - S:
            i = bn[o + k]
            rvx = W.v[i, 0] - W.v[i0, 0]
            rvy = W.v[i, 1] - W.v[i0, 1]
            W.Xd[o + k] = c0 * rvx + c1 * rvy + W.Y[o + k] * phid
            W.Yd[o + k] = s0 * rvx + s1 * rvy - W.X[o + k] * phid
    # the chord-frame measures' slopes theta = D Y
    every = tangents_everywhere(A)
    if not every:
        for k in range(n):
            th = 0.0
            for m in range(S):
                th += A.st_coef[o + k, m] * W.Y[o + A.st_idx[o + k, m]]
            W.th[o + k] = th
            if damped:
                thd = 0.0
                for m in range(S):
                    thd += A.st_coef[o + k, m] * W.Yd[o + A.st_idx[o + k, m]]
                W.thd[o + k] = thd
    # the tangents d = sum_m c_m p_m in the chord frame (docs/method.md §9): at the ends,
    # under the corotational measure at every node
    for k in range(n):
        at_end = k == 0 or k == n - 1
        if not (every or at_end):
            continue
        tx, ty = 0.0, 0.0
        for m in range(S):
            c = A.st_coef[o + k, m]
            kk = o + A.st_idx[o + k, m]
            tx += c * W.X[kk]
            ty += c * W.Y[kk]
        W.tan[o + k, 0] = tx
        W.tan[o + k, 1] = ty
        if damped or at_end:
            vx, vy = 0.0, 0.0
            for m in range(S):
                c = A.st_coef[o + k, m]
                kk = o + A.st_idx[o + k, m]
                vx += c * W.Xd[kk]
                vy += c * W.Yd[kk]
            W.tan_rate[o + k] = (tx * vy - ty * vx) / (tx * tx + ty * ty)
    for end in range(2):
        k = o if end == 0 else o + n - 1
        j = A.beam_clamp[b, end]
        if j >= 0:
            # a clamped end: its tangent is the hub direction (at a last node pointing
            # back into the beam, docs/method.md §8)
            th = wrap(W.psi[j] - (math.pi if end == 1 else 0.0) - math.atan2(c1, c0))
            W.tan[k, 0] = math.cos(th)
            W.tan[k, 1] = math.sin(th)
            W.tan_rate[k] = W.psid[j] - phid
            W.th[k] = th
            W.thd[k] = W.psid[j] - phid
        W.end_th[b, end] = math.atan2(W.tan[k, 1], W.tan[k, 0])
        W.end_thd[b, end] = W.tan_rate[k]


@by_configuration
def tangents_everywhere(config):
    """Whether pass 1 takes the tangent of every node (the corotational measure), and no
    chord-frame slopes."""
    return constant(config.measure == "corotational")


@by_configuration
def bars(config):
    """Whether the axial measure is the true element lengths (``stretch``), not the chord
    projection."""
    return constant(config.axial == "stretch")


@jit_inner
def end_tangent(A, W, b, end):
    """Beam node index of an end of beam b and its tangent vector d in the global frame
    (turned from the chord frame by phi): d = sum_m c_m p_m, whose angle is the end's
    tangent angle phi + theta_end."""
    k = A.beam_off[b] if end == 0 else A.beam_off[b + 1] - 1
    c0, c1 = W.beam_c[b, 0], W.beam_c[b, 1]
    tx, ty = W.tan[k, 0], W.tan[k, 1]
    return k, c0 * tx - c1 * ty, c1 * tx + c0 * ty


@jit_inner
def end_direction(A, W, b, end, offset):
    """Tangent direction of beam b at an end (the angle of its tangent vector, followed
    with the chord angle), and its rate."""
    return W.beam_phi[b] + W.end_th[b, end] + offset, W.beam_phid[b] + W.end_thd[b, end]


@jit_inner
def joint_angle(A, W, j):
    """Relative angle and rate of joint j (child direction minus parent direction)."""
    ang, rate = end_direction(A, W, A.j_cb[j], A.j_ce[j], math.pi * A.j_ce[j])
    pb = A.j_pb[j]
    if pb >= 0:
        pang, prate = end_direction(A, W, pb, A.j_pe[j], math.pi * (1 - A.j_pe[j]))
        ang -= pang
        rate -= prate
    else:
        ang -= A.j_ref[j]
    return ang + A.j_offset[j], rate


@jit_inner
def add_end_moment(A, W, b, end, sigma):
    """Add dV/d(alpha) = sigma on the tangent angle alpha of beam b at an end (pass 3
    pulls it back, end_moments)."""
    W.end_moment[b, end] += sigma


@jit_inner
def joint_torques(A, W, tau, u):
    """Pass 2: torques of torque and spring joints; returns (input power, dissipation)."""
    p_in = 0.0
    p_diss = 0.0
    for j in range(A.j_kind.shape[0]):
        kind = A.j_kind[j]
        if kind != TORQUE and kind != SPRING:
            continue
        ang, rate = joint_angle(A, W, j)
        if kind == TORQUE:
            torque = channel(u, A.j_channel[j], tau)[0]
            p_in += torque * rate
        else:
            torque = -A.j_k[j] * (ang - A.j_rest[j]) - A.j_c[j] * rate
            p_diss += A.j_c[j] * rate * rate
        W.jtorque[j] = torque
        # the torque does virtual work torque * d(angle): a potential -torque * angle
        add_end_moment(A, W, A.j_cb[j], A.j_ce[j], -torque)
        if A.j_pb[j] >= 0:
            add_end_moment(A, W, A.j_pb[j], A.j_pe[j], torque)
    return p_in, p_diss


@jit_inner
def joint_forces(A, W, tau, u):
    """The force part ``joints`` (model/physics/parts.py): the torques of torque and spring
    joints, then the friction of motor joints; returns (input power, dissipation)."""
    p_in, p_diss = joint_torques(A, W, tau, u)
    p_diss += joint_friction(A, W)
    return p_in, p_diss


@jit_inner
def spring_energy(A, W, energy):
    """The springs' energies added to ``energy``, one by one."""
    for j in range(A.j_kind.shape[0]):
        if A.j_kind[j] == SPRING:
            ang, _ = joint_angle(A, W, j)
            energy += 0.5 * A.j_k[j] * (ang - A.j_rest[j]) ** 2
    return energy


@jit_inner
def load_forces(A, W, tau, u):
    """The force part ``loads``: (input power, dissipation) of the point loads."""
    return point_loads(A, W, tau, u), 0.0


@jit_inner
def point_loads(A, W, tau, u):
    """Point forces (global frame) on their nodes; returns their power. A force on a node
    that moves with a hub is carried by the hub (its reaction includes it)."""
    power = 0.0
    for m in range(A.l_node.shape[0]):
        i, ch = A.l_node[m], A.l_channel[m]
        fx = channel(u, ch, tau)[0]
        fy = channel(u, ch + 1, tau)[0]
        W.force[i, 0] += fx
        W.force[i, 1] += fy
        power += fx * W.v[i, 0] + fy * W.v[i, 1]
    return power


@jit_inner
def joint_friction(A, W):
    """Viscous and smoothed Coulomb friction of motor joints, a torque on the joint angle
    like the input torque's; returns the power it dissipates."""
    p_diss = 0.0
    for j in range(A.j_kind.shape[0]):
        if A.j_fv[j] == 0.0 and A.j_fc[j] == 0.0:
            continue
        rate = joint_angle(A, W, j)[1]
        torque = -A.j_fv[j] * rate - A.j_fc[j] * math.tanh(rate / A.j_fr[j])
        p_diss -= torque * rate
        add_end_moment(A, W, A.j_cb[j], A.j_ce[j], -torque)
        if A.j_pb[j] >= 0:
            add_end_moment(A, W, A.j_pb[j], A.j_pe[j], torque)
    return p_diss


@jit_inner
def add_tangent_gradient(A, W, b, end, w, g):
    """Add w times the gradient of the tangent angle alpha of beam b at an (unclamped)
    end over all nodes into g; returns w times the convective part of alpha's second
    rate (alpha'' with all nodal accelerations zero). alpha is the angle of the end's
    tangent d = sum_m c_m p_m (the angle end_direction gives): d alpha = (-d_y, d_x).dd
    / |d|^2 and, d being linear in the positions, alpha'' = -2 alpha' (d . d') / |d|^2
    without accelerations."""
    o = A.beam_off[b]
    k, dx, dy = end_tangent(A, W, b, end)
    bn = A.beam_nodes
    inv = 1.0 / (dx * dx + dy * dy)
    gx, gy = -dy * inv * w, dx * inv * w
    vx, vy = 0.0, 0.0
    for m in range(A.st_idx.shape[1]):
        c = A.st_coef[k, m]
        i = bn[o + A.st_idx[k, m]]
        g[i, 0] += c * gx
        g[i, 1] += c * gy
        vx += c * W.v[i, 0]
        vy += c * W.v[i, 1]
    rate = W.beam_phid[b] + W.end_thd[b, end]
    return -2.0 * w * rate * (dx * vx + dy * vy) * inv


@jit_inner
def rotor_loads(A, W):
    """Rotors of motor joints, before the solve. A rotor turns at beta' with
    beta = (1 - n) alpha_parent + n alpha_child, so its kinetic energy 1/2 J beta'^2 adds
    J g g^T to the mass matrix (g = d beta / dq) and the force -J g (beta'' at zero free
    accelerations). Stores each rotor's g, rate and that part of beta''. (The vectors
    are non-zero only on the support nodes A.iv_sup.)"""
    for r in range(A.r_joint.shape[0]):
        j = A.r_joint[r]
        n = A.r_n[r]
        g = W.iv[r]
        clear_support(A, r, g)
        conv = add_tangent_gradient(A, W, A.j_cb[j], A.j_ce[j], n, g)
        if A.j_pb[j] >= 0:
            conv += add_tangent_gradient(A, W, A.j_pb[j], A.j_pe[j], 1.0 - n, g)
        rate, conv = rate_and_convective(A, W, r, g, conv)
        W.r_rate[r] = rate
        W.r_conv[r] = conv
        J = A.r_J[r]
        for m in range(A.iv_ptr[r], A.iv_ptr[r + 1]):
            i = A.iv_node[m]
            W.force[i, 0] -= J * conv * g[i, 0]
            W.force[i, 1] -= J * conv * g[i, 1]


@jit_inner
def clear_support(A, r, g):
    for m in range(A.iv_ptr[r], A.iv_ptr[r + 1]):
        i = A.iv_node[m]
        g[i, 0] = 0.0
        g[i, 1] = 0.0


@jit_inner
def rate_and_convective(A, W, r, g, conv):
    """The rate g . v of vector r and its convective second rate with the hubs'
    accelerations."""
    rate = 0.0
    for m in range(A.iv_ptr[r], A.iv_ptr[r + 1]):
        i = A.iv_node[m]
        rate += g[i, 0] * W.v[i, 0] + g[i, 1] * W.v[i, 1]
        if i >= A.n_free:  # a node a hub moves
            conv += g[i, 0] * W.a[i, 0] + g[i, 1] * W.a[i, 1]
    return rate, conv


@jit_inner
def body_loads(A, W):
    """Bodies, before the solve. A body's centre of mass is x_c = x_P + r, r = R(alpha) o,
    so x_c' = x_P' + alpha' e (e = r turned by 90 deg) with alpha' = g . q'. Its kinetic
    energy 1/2 m |x_c'|^2 + 1/2 I alpha'^2 is the node mass m (in the constant matrix)
    plus V C V^T with V = [e on node P, g] and C = [[0, m], [m, m |o|^2 + I]]; its
    inertial force is -m (e c - alpha'^2 r) on node P and -(m |o|^2 + I) c g, with c the
    part of alpha'' not from the free accelerations; gravity on the offset adds
    -m grav e_y g. Stores the vectors, the rate and c."""
    nr = A.r_joint.shape[0]
    for k in range(A.b_node.shape[0]):
        P, b, end = A.b_node[k], A.b_beam[k], A.b_end[k]
        vg = nr + 2 * k + 1
        u, g = W.iv[vg - 1], W.iv[vg]
        clear_support(A, vg, g)
        rate, conv = rate_and_convective(A, W, vg, g, add_tangent_gradient(A, W, b, end, 1.0, g))
        alpha = end_direction(A, W, b, end, 0.0)[0]
        ca, sa = math.cos(alpha), math.sin(alpha)
        oa, on = A.b_off[k, 0], A.b_off[k, 1]
        rx, ry = oa * ca - on * sa, oa * sa + on * ca
        ex, ey = -ry, rx
        u[P, 0] = ex
        u[P, 1] = ey
        W.b_r[k, 0] = rx
        W.b_r[k, 1] = ry
        W.b_rate[k] = rate
        W.b_conv[k] = conv
        m = A.b_m[k]
        W.force[P, 0] -= m * (ex * conv - rate * rate * rx)
        W.force[P, 1] -= m * (ey * conv - rate * rate * ry)
        w = (m * (oa * oa + on * on) + A.b_I[k]) * conv + m * A.gravity * ey
        for mm in range(A.iv_ptr[vg], A.iv_ptr[vg + 1]):
            i = A.iv_node[mm]
            W.force[i, 0] -= w * g[i, 0]
            W.force[i, 1] -= w * g[i, 1]


@jit_inner
def free_dot(A, W, r, g, a):
    """Vector r (g) times a over the free nodes."""
    d = 0.0
    for m in range(A.iv_ptr[r], A.iv_ptr[r + 1]):
        i = A.iv_node[m]
        if i < A.n_free:
            d += g[i, 0] * a[i, 0] + g[i, 1] * a[i, 1]
    return d


@jit_inner
def inertia_correction(A, W):
    """After the solve with the constant mass M: the accelerations with M + V C V^T
    (Woodbury: a = a0 - M^-1 V (C^-1 + V^T M^-1 V)^-1 V^T a0). V lives on the support
    nodes, where M_ff^-1 is stored, so no solve is needed. Then the low-rank terms'
    inertial force on the nodes a hub moves (their share of the hub's reaction) and the
    bodies' accelerations."""
    nv = A.iv_c.shape[0]
    if nv == 0:
        return
    nf = A.n_free
    ns = A.iv_sup.shape[0]
    sup, minv = A.iv_sup, A.iv_minv
    S, x, w = W.iv_S, W.iv_x, W.iv_w
    for r in range(nv):
        g = W.iv[r]
        x[r] = free_dot(A, W, r, g, W.a)
        for c in range(r, nv):
            h = W.iv[c]
            d = 0.0
            for m in range(A.iv_ptr[r], A.iv_ptr[r + 1]):
                i = A.iv_node[m]
                if i >= nf:
                    continue
                row = A.iv_row[m]
                for mc in range(A.iv_ptr[c], A.iv_ptr[c + 1]):
                    jn = A.iv_node[mc]
                    if jn < nf:
                        d += minv[row, jn] * (g[i, 0] * h[jn, 0] + g[i, 1] * h[jn, 1])
            S[r, c] = A.iv_cinv[r, c] + d
            S[c, r] = A.iv_cinv[c, r] + d
    # the small symmetric (indefinite with bodies) system: Gaussian elimination with
    # partial pivoting
    for c in range(nv):
        p = c
        for r in range(c + 1, nv):
            if abs(S[r, c]) > abs(S[p, c]):
                p = r
        if p != c:
            for s in range(nv):
                S[c, s], S[p, s] = S[p, s], S[c, s]
            x[c], x[p] = x[p], x[c]
        for r in range(c + 1, nv):
            f = S[r, c] / S[c, c]
            for s in range(c, nv):
                S[r, s] -= f * S[c, s]
            x[r] -= f * x[c]
    for c in range(nv - 1, -1, -1):
        for s in range(c + 1, nv):
            x[c] -= S[c, s] * x[s]
        x[c] /= S[c, c]
    # a -= M^-1 (V x): V x on the support, then one pass over the free nodes
    w[:, :] = 0.0
    for r in range(nv):
        for m in range(A.iv_ptr[r], A.iv_ptr[r + 1]):
            i, row = A.iv_node[m], A.iv_row[m]
            w[row, 0] += W.iv[r, i, 0] * x[r]
            w[row, 1] += W.iv[r, i, 1] * x[r]
    for s in range(ns):
        if sup[s] >= nf:
            continue
        wx, wy = w[s, 0], w[s, 1]
        for i in range(nf):
            W.a[i, 0] -= minv[s, i] * wx
            W.a[i, 1] -= minv[s, i] * wy
    # V^T a over the free nodes (x is free again), then the reactions C (V^T a_f)
    for r in range(nv):
        x[r] = free_dot(A, W, r, W.iv[r], W.a)
    if A.n_nodes > nf:
        for r in range(nv):
            c_x = 0.0
            for c in range(nv):
                c_x += A.iv_c[r, c] * x[c]
            g = W.iv[r]
            for m in range(A.iv_ptr[r], A.iv_ptr[r + 1]):
                i = A.iv_node[m]
                if i >= nf:
                    W.force[i, 0] -= c_x * g[i, 0]
                    W.force[i, 1] -= c_x * g[i, 1]
    nr = A.r_joint.shape[0]
    for k in range(A.b_node.shape[0]):
        # x_c'' = a_P + alpha'' e - alpha'^2 r
        P = A.b_node[k]
        alpha_acc = x[nr + 2 * k + 1] + W.b_conv[k]
        rate = W.b_rate[k]
        rx, ry = W.b_r[k, 0], W.b_r[k, 1]
        W.b_acc[k, 0] = W.a[P, 0] - alpha_acc * ry - rate * rate * rx
        W.b_acc[k, 1] = W.a[P, 1] + alpha_acc * rx - rate * rate * ry


@jit_inner
def beam_forces(A, W, b, want_energy):
    """Pass 3 for beam b: the stresses of its bending measure and axial strain pulled back
    onto the nodes, and the joint torques' moments on its end tangents; returns (elastic
    energy, dissipated power)."""
    energy, p_diss = beam_stresses(A, W, b, want_energy)
    frame_forces(A, W, b)
    end_moments(A, W, b)
    return energy, p_diss


@by_configuration
def beam_stresses(config):
    """The stresses of beam b's bending measure, then of its axial measure (none of its
    own under the corotational measure with bars: that stretches its elements' arcs);
    (A, W, b, want_energy) -> (energy, dissipated power)."""
    bending = {"stencil": chord_frame_bending, "exact": exact_bending,
               "corotational": corotational_bending}[config.measure]
    if config.axial == "chord":
        return summed(bending, chord_axial)
    return bending if config.measure == "corotational" else summed(bending, element_stretch)


@by_configuration
def frame_forces(config):
    """The stresses on beam b's chord-frame coordinates onto its nodes, unless none of
    its measures has any (turning angles with bars)."""
    return in_order() if (config.measure, config.axial) == ("exact", "stretch") else \
        frame_pullback


@jit_inner
def chord_axial(A, W, b, want_energy):
    return chord_projection_axial(A, W, b, want_energy, W.gX)


@jit_inner
def chord_frame_bending(A, W, b, want_energy):
    """Hermite cubic elements on the chord-frame (Y, theta) of beam b (docs/method.md §6),
    the stresses on the slopes put back onto the transverse coordinates (or onto the
    frame at a clamped end, whose slope stress is the hub's moment); returns (energy,
    dissipated power)."""
    o = A.beam_off[b]
    n = A.beam_off[b + 1] - o
    e = A.beam_e[b]
    bd = A.beam_damp[b]
    kb = A.beam_EI[b] / (e * e * e)
    energy = 0.0
    p_diss = 0.0
    for k in range(o, o + n - 1):
        y0, y1, y2, y3 = W.Y[k], W.th[k] * e, W.Y[k + 1], W.th[k + 1] * e
        f0 = kb * (12.0 * y0 + 6.0 * y1 - 12.0 * y2 + 6.0 * y3)
        f1 = kb * (6.0 * y0 + 4.0 * y1 - 6.0 * y2 + 2.0 * y3)
        f2 = -f0
        f3 = kb * (6.0 * y0 + 2.0 * y1 - 6.0 * y2 + 4.0 * y3)
        if want_energy:
            energy += 0.5 * (f0 * y0 + f1 * y1 + f2 * y2 + f3 * y3)
        if bd > 0.0:
            z0, z1, z2, z3 = W.Yd[k], W.thd[k] * e, W.Yd[k + 1], W.thd[k + 1] * e
            d0 = bd * kb * (12.0 * z0 + 6.0 * z1 - 12.0 * z2 + 6.0 * z3)
            d1 = bd * kb * (6.0 * z0 + 4.0 * z1 - 6.0 * z2 + 2.0 * z3)
            d3 = bd * kb * (6.0 * z0 + 2.0 * z1 - 6.0 * z2 + 4.0 * z3)
            p_diss += d0 * z0 + d1 * z1 - d0 * z2 + d3 * z3
            f0 += d0
            f1 += d1
            f2 -= d0
            f3 += d3
        W.gY[k] += f0
        W.gth[k] += f1 * e
        W.gY[k + 1] += f2
        W.gth[k + 1] += f3 * e
    S = A.st_idx.shape[1]
    for k in range(n):
        g = W.gth[o + k]
        j = A.beam_clamp[b, 0] if k == 0 else (A.beam_clamp[b, 1] if k == n - 1 else -1)
        if j >= 0:
            W.gphi[b] -= g  # theta_end = psi - phi
            W.hub_moment[j] = g
            continue
        for m in range(S):
            W.gY[o + A.st_idx[o + k, m]] += A.st_coef[o + k, m] * g
    return energy, p_diss


@jit_inner
def element_stretch(A, W, b, want_energy):
    """Bar forces N = EA (l_k - e) / e along the elements of beam b (the true element
    lengths, docs/method.md (6.3)); returns (energy, dissipated power)."""
    o = A.beam_off[b]
    n = A.beam_off[b + 1] - o
    bn = A.beam_nodes
    e = A.beam_e[b]
    ka = A.beam_EA[b] / e
    bd = A.beam_damp[b]
    energy = 0.0
    p_diss = 0.0
    for k in range(n - 1):
        ia, ib = bn[o + k], bn[o + k + 1]
        tx = W.x[ib, 0] - W.x[ia, 0]
        ty = W.x[ib, 1] - W.x[ia, 1]
        lk = math.sqrt(tx * tx + ty * ty)
        inv = 1.0 / lk
        ux, uy = tx * inv, ty * inv
        strain = lk - e
        N = ka * strain
        if want_energy:
            energy += 0.5 * ka * strain * strain
        if bd > 0.0:
            rate = ux * (W.v[ib, 0] - W.v[ia, 0]) + uy * (W.v[ib, 1] - W.v[ia, 1])
            p_diss += bd * ka * rate * rate
            N += bd * ka * rate
        W.force[ib, 0] -= N * ux
        W.force[ib, 1] -= N * uy
        W.force[ia, 0] += N * ux
        W.force[ia, 1] += N * uy
    return energy, p_diss


@jit_inner
def chord_projection_axial(A, W, b, want_energy, gX):
    """The paper's axial measure w_x,i = X_i - x_i0 (docs/method.md (6.2)): its stresses
    on the axial coordinates X added into gX (W.gX; the tangent reads them alone);
    returns (energy, dissipated power)."""
    o = A.beam_off[b]
    n = A.beam_off[b + 1] - o
    e = A.beam_e[b]
    ka = A.beam_EA[b] / e
    bd = A.beam_damp[b]
    energy = 0.0
    p_diss = 0.0
    for k in range(o, o + n - 1):
        strain = (W.X[k + 1] - W.X[k]) - e
        N = ka * strain
        if want_energy:
            energy += 0.5 * ka * strain * strain
        if bd > 0.0:
            rate = W.Xd[k + 1] - W.Xd[k]
            p_diss += bd * ka * rate * rate
            N += bd * ka * rate
        gX[k + 1] += N
        gX[k] -= N
    return energy, p_diss


@jit_inner
def frame_pullback(A, W, b):
    """The stresses on the chord-frame coordinates of beam b onto its nodes (docs/method.md
    §7): Y_i = s.(p_i - p_0), X_i = c.(p_i - p_0), so node i receives -g_Y s - g_X c (the
    first node the opposite), and the frame angle collects g_X Y - g_Y X, which goes
    onto the end nodes by dphi = s.(dp_n - dp_0) / l."""
    o = A.beam_off[b]
    n = A.beam_off[b + 1] - o
    bn = A.beam_nodes
    l = W.beam_l[b]
    c0, c1 = W.beam_c[b, 0], W.beam_c[b, 1]
    s0, s1 = -c1, c0
    i0, i1 = bn[o], bn[o + n - 1]
    gphi = W.gphi[b]
    f0x, f0y = 0.0, 0.0
    for k in range(1, n):
        gy = W.gY[o + k] if k < n - 1 else 0.0  # Y_n is identically zero
        gx = W.gX[o + k]
        i = bn[o + k]
        fx = gy * s0 + gx * c0
        fy = gy * s1 + gx * c1
        W.force[i, 0] -= fx
        W.force[i, 1] -= fy
        f0x += fx
        f0y += fy
        gphi += gx * W.Y[o + k] - gy * W.X[o + k]
    W.force[i1, 0] -= gphi * s0 / l
    W.force[i1, 1] -= gphi * s1 / l
    W.force[i0, 0] += f0x + gphi * s0 / l
    W.force[i0, 1] += f0y + gphi * s1 / l


@jit_inner
def end_moments(A, W, b):
    """The joint torques' moments dV/d(alpha) on the end tangents of beam b: onto the
    nodes of the end's tangent stencil, at a clamped end onto the hub (whose direction
    is the tangent there)."""
    o = A.beam_off[b]
    for end in range(2):
        sigma = W.end_moment[b, end]
        if sigma == 0.0:
            continue
        j = A.beam_clamp[b, end]
        if j >= 0:
            W.hub_moment[j] += sigma
            continue
        # d alpha = (-d_y, d_x).dd / |d|^2 with dd = sum_m c_m dp_m
        k, dx, dy = end_tangent(A, W, b, end)
        inv = sigma / (dx * dx + dy * dy)
        for m in range(A.st_idx.shape[1]):
            c = A.st_coef[k, m]
            i = A.beam_nodes[o + A.st_idx[k, m]]
            W.force[i, 0] += c * dy * inv
            W.force[i, 1] -= c * dx * inv


# -- Hermite bending of each element in its own chord frame (docs/method.md §6) ----------
@jit_inner
def tangent_turn(tan, k, tx, ty):
    """Angle from the chord t of an element to the tangent at beam-array node k."""
    dx, dy = tan[k, 0], tan[k, 1]
    return turn(tx * dy - ty * dx, tx * dx + ty * dy)


@jit_inner
def corotational_bending(A, W, b, want_energy):
    """Bending of beam b element by element, each in its own chord frame t_k: the Hermite
    cubic (6.1) with zero end deflections and the end slopes a0, a1, the angles from t_k
    to the tangents at its two nodes, V_e = 2 EI / e (a0^2 + a0 a1 + a1^2); with axial =
    "stretch" the bar strain of the cubic's arc, l_k (1 + (2 a0^2 - a0 a1 + 2 a1^2) / 30)
    - e. Evaluated in the beam's chord frame (a function of the shape only: the frame's
    rotation drops out), its stresses on the local coordinates go to g_X, g_Y (at a
    clamped end the stress on the tangent is the hub's moment and falls on the frame
    angle), which frame_pullback puts on the nodes. Returns (energy, dissipated power)."""
    o = A.beam_off[b]
    n = A.beam_off[b + 1] - o
    e = A.beam_e[b]
    kb = 2.0 * A.beam_EI[b] / e
    ka = A.beam_EA[b] / e
    bd = A.beam_damp[b]
    stretch = bars(A)
    X, Y, Xd, Yd, gX, gY, gth = W.X, W.Y, W.Xd, W.Yd, W.gX, W.gY, W.gth
    energy = 0.0
    p_diss = 0.0
    for k in range(o, o + n - 1):
        tx = X[k + 1] - X[k]
        ty = Y[k + 1] - Y[k]
        inv = 1.0 / (tx * tx + ty * ty)
        a0 = tangent_turn(W.tan, k, tx, ty)
        a1 = tangent_turn(W.tan, k + 1, tx, ty)
        g0 = kb * (2.0 * a0 + a1)
        g1 = kb * (a0 + 2.0 * a1)
        if want_energy:
            energy += 0.5 * (g0 * a0 + g1 * a1)
        r0, r1 = 0.0, 0.0
        if bd > 0.0:
            vx = Xd[k + 1] - Xd[k]
            vy = Yd[k + 1] - Yd[k]
            rate = (tx * vy - ty * vx) * inv
            r0 = W.tan_rate[k] - rate
            r1 = W.tan_rate[k + 1] - rate
            d0 = bd * kb * (2.0 * r0 + r1)
            d1 = bd * kb * (r0 + 2.0 * r1)
            p_diss += d0 * r0 + d1 * r1
            g0 += d0
            g1 += d1
        # a0 and a1 both fall as the chord turns: dV/dt = -(g0 + g1) (-t_y, t_x) / |t|^2
        gl = 0.0  # ... and dV/d|t| along t / |t|
        if stretch:
            lk = math.sqrt(tx * tx + ty * ty)
            arc = 1.0 + (2.0 * a0 * a0 - a0 * a1 + 2.0 * a1 * a1) / 30.0
            strain = lk * arc - e
            N = ka * strain
            if want_energy:
                energy += 0.5 * N * strain
            if bd > 0.0:
                strain_rate = (tx * vx + ty * vy) / lk * arc + lk * (
                    (4.0 * a0 - a1) * r0 + (4.0 * a1 - a0) * r1) / 30.0
                Nd = bd * ka * strain_rate
                p_diss += Nd * strain_rate
                N += Nd
            g0 += N * lk * (4.0 * a0 - a1) / 30.0
            g1 += N * lk * (4.0 * a1 - a0) / 30.0
            gl = N * arc * lk * inv  # (1 / l_k = l_k / |t|^2)
        ga = -(g0 + g1) * inv
        fx = gl * tx - ga * ty
        fy = gl * ty + ga * tx
        gX[k + 1] += fx
        gY[k + 1] += fy
        gX[k] -= fx
        gY[k] -= fy
        gth[k] += g0
        gth[k + 1] += g1
    # the stresses on the tangent angles onto the stencils' local coordinates
    st_idx, st_coef = A.st_idx, A.st_coef
    for k in range(n):
        g = gth[o + k]
        j = A.beam_clamp[b, 0] if k == 0 else (A.beam_clamp[b, 1] if k == n - 1 else -1)
        if j >= 0:
            W.gphi[b] -= g  # the hub's direction relative to the chord: psi - phi
            W.hub_moment[j] = g
            continue
        dx, dy = W.tan[o + k, 0], W.tan[o + k, 1]
        inv = g / (dx * dx + dy * dy)
        hx, hy = -dy * inv, dx * inv
        for m in range(st_idx.shape[1]):
            c = st_coef[o + k, m]
            kk = o + st_idx[o + k, m]
            gX[kk] += c * hx
            gY[kk] += c * hy
    return energy, p_diss


# -- the geometrically exact bending energy (docs/method.md §6, Turning angles) --------
@jit_inner
def chord_angle_rate(W, ia, ib):
    """Chord t = p_b - p_a of an element: (t_x, t_y, 1 / |t|^2, angular rate of t)."""
    tx = W.x[ib, 0] - W.x[ia, 0]
    ty = W.x[ib, 1] - W.x[ia, 1]
    inv = 1.0 / (tx * tx + ty * ty)
    return tx, ty, inv, (tx * (W.v[ib, 1] - W.v[ia, 1]) - ty * (W.v[ib, 0] - W.v[ia, 0])) * inv


@jit_inner
def push_chord_angle(force, ia, ib, tx, ty, inv, g):
    """Pull dV/d(alpha) = g on the angle alpha of the chord t = p_b - p_a back onto the
    nodes: dalpha = (-t_y, t_x).(dp_b - dp_a) / |t|^2."""
    fx, fy = -ty * inv * g, tx * inv * g
    force[ib, 0] -= fx
    force[ib, 1] -= fy
    force[ia, 0] += fx
    force[ia, 1] += fy


@jit_inner
def clamp_turn(A, W, b, end, j):
    """Turning angle from the hub direction to the end element of beam b clamped by joint
    j at ``end``, its rate, and the element's chord data (tx, ty, 1/|t|^2, nodes)."""
    o = A.beam_off[b]
    last = A.beam_off[b + 1] - 1
    bn = A.beam_nodes
    ia, ib = (bn[o], bn[o + 1]) if end == 0 else (bn[last - 1], bn[last])
    tx, ty, inv, rate = chord_angle_rate(W, ia, ib)
    # at a last node the hub direction points back into the beam (docs/method.md §8)
    direction = W.psi[j] - (math.pi if end == 1 else 0.0)
    beta = wrap(math.atan2(ty, tx) - direction)
    return beta, rate - W.psid[j], tx, ty, inv, ia, ib


@jit_inner
def exact_bending(A, W, b, want_energy):
    """Bending of beam b from the turning angles beta_k between consecutive element
    chords, V = sum_k EI / (2 e) beta_k^2 (a clamped end: the turning from the hub
    direction over half an element, EI / e beta^2), with its exact gradient put on the
    nodes; the hub moment at a clamped end is dV/dpsi. Returns (energy, dissipated
    power)."""
    o = A.beam_off[b]
    n = A.beam_off[b + 1] - o
    bn = A.beam_nodes
    kb = A.beam_EI[b] / A.beam_e[b]
    bd = A.beam_damp[b]
    energy = 0.0
    p_diss = 0.0
    ax, ay, ainv, arate = chord_angle_rate(W, bn[o], bn[o + 1])
    for k in range(1, n - 1):
        ia, ib, ic = bn[o + k - 1], bn[o + k], bn[o + k + 1]
        bx, by, binv, brate = chord_angle_rate(W, ib, ic)
        beta = math.atan2(ax * by - ay * bx, ax * bx + ay * by)
        m = kb * beta
        if want_energy:
            energy += 0.5 * m * beta
        if bd > 0.0:
            d = bd * kb * (brate - arate)
            p_diss += d * (brate - arate)
            m += d
        # beta = alpha_b - alpha_a
        push_chord_angle(W.force, ib, ic, bx, by, binv, m)
        push_chord_angle(W.force, ia, ib, ax, ay, ainv, -m)
        ax, ay, ainv, arate = bx, by, binv, brate
    for end in range(2):
        j = A.beam_clamp[b, end]
        if j >= 0:
            beta, rate, tx, ty, inv, ia, ib = clamp_turn(A, W, b, end, j)
            m = 2.0 * kb * beta
            if want_energy:
                energy += 0.5 * m * beta
            if bd > 0.0:
                d = 2.0 * bd * kb * rate
                p_diss += d * rate
                m += d
            push_chord_angle(W.force, ia, ib, tx, ty, inv, m)
            # dV/dpsi = -(elastic + damping moment) on the clamped turning angle
            W.hub_moment[j] = -m
    return energy, p_diss


@jit
def evaluate(A, W, tau, q, v, u, phi_ref, want_energy):
    """Accelerations of the free nodes into W.acc; returns (input power, dissipated
    power, elastic energy). ``tau`` is the time since the start of the input segment.
    For Python callers; compiled code calls :func:`accelerations` (or
    :func:`evaluation`)."""
    return evaluation(A, W, tau, q, v, u, phi_ref, want_energy)


@jit_inline
def accelerations(A, W, tau, q, v, u, phi_ref):
    """What an integrator asks of a state: the accelerations into W.acc; returns (input
    power, dissipated power)."""
    p_in, p_diss, _ = evaluation(A, W, tau, q, v, u, phi_ref, at_run_time(False))
    return p_in, p_diss


@jit_inner
def evaluation(A, W, tau, q, v, u, phi_ref, want_energy):
    """:func:`evaluate`'s work. ``want_energy`` is a value at run time, never a constant
    of the caller's: a constant compiled the whole evaluation twice (True for the
    outputs, False for the integrators), 2.3 s of a first run's compile, for a branch per
    element that costs nothing measurable (benchmarks/performance/compile_split.py)."""
    nf = A.n_free
    for i in range(nf):
        W.x[i, 0] = q[2 * i]
        W.x[i, 1] = q[2 * i + 1]
        W.v[i, 0] = v[2 * i]
        W.v[i, 1] = v[2 * i + 1]
    motor_states(A, W, q, v)
    prescribe(A, W, tau, u)
    W.force[:, :] = 0.0
    W.gY[:] = 0.0
    W.gth[:] = 0.0
    W.gX[:] = 0.0
    W.gphi[:] = 0.0
    W.end_moment[:, :] = 0.0
    nb = A.beam_e.shape[0]
    for b in range(nb):
        beam_geometry(A, W, b, phi_ref)
    part_records(A, W, phi_ref)
    p_in, p_diss = part_forces(A, W, tau, u)
    energy = 0.0
    for b in range(nb):
        eb, db = beam_forces(A, W, b, want_energy)
        energy += eb
        p_diss += db
    if want_energy:
        energy = part_energies(A, W, energy)
    g = A.gravity
    for i in range(A.n_nodes):
        W.force[i, 1] -= A.node_mass[i] * g
    inertia_loads(A, W)
    # M_ff a_f = f_f - M_fp a_p
    for m in range(A.cp_free.shape[0]):
        i, p = A.cp_free[m], A.cp_presc[m]
        W.force[i, 0] -= A.cp_coef[m] * W.a[p, 0]
        W.force[i, 1] -= A.cp_coef[m] * W.a[p, 1]
    for i in range(nf):
        W.a[i, 0] = W.force[i, 0]
        W.a[i, 1] = W.force[i, 1]
    solve_mass(A.chol, W.a, nf)
    low_rank_correction(A, W)
    for m in range(A.cp_free.shape[0]):
        i, p = A.cp_free[m], A.cp_presc[m]
        W.force[i, 0] += A.cp_coef[m] * W.a[p, 0]
        W.force[i, 1] += A.cp_coef[m] * W.a[p, 1]
    for i in range(nf):
        W.acc[2 * i] = W.a[i, 0]
        W.acc[2 * i + 1] = W.a[i, 1]
    motor_accelerations(A, W)
    p_in += hub_power(A, W)
    return p_in, p_diss, energy


@by_configuration
def part_forces(config):
    """Pass 2: the forces of the configuration's force parts (model/physics/parts.py), in
    order; (A, W, tau, u) -> the sums of their (input power, dissipated power)."""
    from .parts import parts_of
    return summed(*parts_of(config, "force"))


@by_configuration
def part_records(config):
    """The discrete records of the state that the force parts read, from after the frame
    angles in phi_ref (the stops' impact rates); (A, W, phi_ref)."""
    if config.has("stops"):
        from .stops import copy_records
        return copy_records
    return in_order()


@by_configuration
def part_updates(config):
    """The force parts' discrete records after an accepted step (parts.Part.update), in
    order; (A, W, q, v, phi_ref, h, at_event). Every integrator calls it once per step,
    after update_phi_ref, with the step's final positions and velocities."""
    from .parts import parts_of
    return in_order(*parts_of(config, "update"))


@by_configuration
def part_energies(config):
    """The potential energies of the force parts added to the elastic energy; (A, W,
    energy) -> energy."""
    from .parts import parts_of
    return threaded(*parts_of(config, "energy"))


@by_configuration
def part_gaps(config):
    """The signed gaps of the force parts (their event indicators), in order, after an
    evaluation; (A, W, out, k) -> the index after the last one written."""
    from .parts import parts_of
    return threaded(*parts_of(config, "gaps"))


@by_configuration
def motor_states(config):
    """The motor angles and rates of elastic joints from the coordinates after the nodes'
    (model/physics/elastic_joints.py), if the scene has any; (A, W, q, v)."""
    from .elastic_joints import take_motor_states
    return take_motor_states if config.has("elastic") else in_order()


@by_configuration
def motor_accelerations(config):
    """The motor angles' accelerations into W.acc after the nodes' (their inertia is a
    constant diagonal), if the scene has elastic joints; (A, W)."""
    from .elastic_joints import rotor_accelerations
    return rotor_accelerations if config.has("elastic") else in_order()


@by_configuration
def motor_kinetic(config):
    """The elastic joints' rotors' kinetic energy 1/2 J rate^2 (0 without); (A, W)."""
    from .elastic_joints import rotor_kinetic_energy
    return rotor_kinetic_energy if config.has("elastic") else constant(0.0)


@by_configuration
def inertia_loads(config):
    """The loads of the low-rank inertia before the solve: rotors', then bodies'."""
    return in_order(*[f for f, name in ((rotor_loads, "rotors"), (body_loads, "bodies"))
                      if config.has(name)])


@by_configuration
def low_rank_correction(config):
    """The accelerations with the rotors' and bodies' inertia (inertia_correction), if
    the scene has any."""
    return inertia_correction if config.has("rotors") or config.has("bodies") else in_order()


@by_configuration
def hub_power(config):
    """The hubs' torques and the power they put in (hub_torques), if the scene has hubs."""
    return hub_torques if config.has("hubs") else constant(0.0)


@jit_inner
def hub_torques(A, W):
    """Torque each motion or clamp joint applies (the moment on the clamped slope, plus
    the reaction at a hub rim times its lever); returns the power the hubs put in."""
    power = 0.0
    for j in range(A.j_kind.shape[0]):
        kind = A.j_kind[j]
        if kind != MOTION and kind != CLAMP:
            continue
        torque = W.hub_moment[j]
        i = A.j_node[j]
        if A.node_hub[i] == j:
            # reaction at the rim node: (M a)_i - f_i, lever r (-sin psi, cos psi)
            fx = -W.force[i, 0]
            fy = -W.force[i, 1]
            for m in range(A.mr_node.shape[0]):
                if A.mr_node[m] == i:
                    col = A.mr_col[m]
                    fx += A.mr_coef[m] * W.a[col, 0]
                    fy += A.mr_coef[m] * W.a[col, 1]
            r = A.j_radius[j]
            torque += r * (-math.sin(W.psi[j]) * fx + math.cos(W.psi[j]) * fy)
        W.jtorque[j] = torque
        power += torque * W.psid[j]
    return power


@jit_inner
def update_phi_ref(A, W, q, phi_ref):
    """Follow each beam's chord angle continuously (the frames may turn many times)."""
    nf = A.n_free
    for b in range(A.beam_e.shape[0]):
        o = A.beam_off[b]
        i0, i1 = A.beam_nodes[o], A.beam_nodes[A.beam_off[b + 1] - 1]
        x0 = q[2 * i0] if i0 < nf else W.x[i0, 0]
        y0 = q[2 * i0 + 1] if i0 < nf else W.x[i0, 1]
        x1 = q[2 * i1] if i1 < nf else W.x[i1, 0]
        y1 = q[2 * i1 + 1] if i1 < nf else W.x[i1, 1]
        phi_ref[b] += wrap(math.atan2(y1 - y0, x1 - x0) - phi_ref[b])


@jit_inner
def kinetic_energy(A, W):
    """1/2 qd^T M qd over all nodes, prescribed ones included, plus the rotors' 1/2 J rate^2
    (W.v and the rotor rates must be current: an evaluation at this state)."""
    T = 0.0
    for m in range(A.m_val.shape[0]):
        i, j = A.m_row[m], A.m_col[m]
        T += A.m_val[m] * (W.v[i, 0] * W.v[j, 0] + W.v[i, 1] * W.v[j, 1])
    for r in range(A.r_joint.shape[0]):  # rotor and body rates from the last evaluation
        T += A.r_J[r] * W.r_rate[r] * W.r_rate[r]
    for k in range(A.b_node.shape[0]):
        P, rate, m = A.b_node[k], W.b_rate[k], A.b_m[k]
        oa, on = A.b_off[k, 0], A.b_off[k, 1]
        # m |x_P' + rate e|^2 + I rate^2, less m |x_P'|^2 (in M)
        T += 2.0 * m * rate * (-W.b_r[k, 1] * W.v[P, 0] + W.b_r[k, 0] * W.v[P, 1])
        T += (m * (oa * oa + on * on) + A.b_I[k]) * rate * rate
    return 0.5 * T + motor_kinetic(A, W)


@jit_inner
def gravity_energy(A, W):
    V = 0.0
    for i in range(A.n_nodes):
        V += A.node_mass[i] * (W.x[i, 1] - A.hanging_y[i])
    for k in range(A.b_node.shape[0]):
        # a body's centre of mass hangs at -offset_along below its node (last evaluation)
        V += A.b_m[k] * (W.b_r[k, 1] + A.b_off[k, 0])
    return A.gravity * V


@jit_inner
def all_finite(y):
    for i in range(y.shape[0]):
        if not math.isfinite(y[i]):
            return False
    return True
