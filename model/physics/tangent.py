"""The tangent of the compiled force: K = -df/dq and C = -df/dqdot, in closed form
(docs/method.md §17 The tangent stiffness).

The force of :func:`model.physics.kernels.evaluate` is a pull-back of stresses through
measures of the configuration (chord-frame coordinates, element lengths, element
chord angles, tangent angles, joint angles). Its derivative has two parts per measure m with
stress sigma = dV/dm: the *material* part, the measures' gradients through the
Hessian of the energy in the measures, and the *geometric* part sigma times the
measure's own Hessian. Both are written here once per measure, reading the
stresses the evaluation left in the work arrays, so no physics is implemented
twice:

- ``frame_part``: a beam's chord-frame measures (Hermite bending on the stencil
  slopes, the paper's chord axial), with the frame's rotation: a banded material
  part in the beam's frame plus rank-two terms on its end nodes (docs §17.2);
- ``stretch_part``: the true element lengths (bars);
- ``exact_part``: the turning angles between element chords, and a clamp's;
- ``corotational_part``: Hermite elements in their own chord frames, in each
  element's tangent angles, chord angle and length (docs §17.3);
- ``joint_part``: springs and their dampers, joint friction (viscous and the
  smoothed Coulomb law), and the joint torques onto the end tangents' moments;
- ``body_part``: a body's weight on its offset, a moment on its beam end's tangent;
- ``end_part``: those moments times the Hessians of the end tangents' angles.

Velocity-dependent forces (Rayleigh damping, spring dampers, friction) contribute to
C and, where the velocities are not zero, to K (their stresses turn with the
measures). Gravity on the nodes, point loads and input torques' magnitudes are
constant; the rotors' and bodies' inertial terms (kernels.rotor_loads, body_loads)
are not part of this tangent: they vanish at rest, and model.linearize differences
them where they do not (see docs).

Storage: ``K`` and ``C`` are either dense (nq x nq, entry (r, c) = -df_r/dq_c) or,
with ``band`` true, the lower band of their symmetric part (entry (i, j) at [i, i - j],
as model.physics.banded stores it), where entries outside the band are left out.

Adding a measure means one more function of this kind, chosen by :func:`beam_tangent`;
a force part's tangent is named beside its force (model/physics/parts.py) and called by
:func:`part_tangents`. Like the evaluation, the tangent is compiled for the model's
configuration only (model/physics/compiled.py, Specialising).
"""
import math
from typing import NamedTuple

import numpy as np

from .compiled import by_configuration, constant, in_order, jit, jit_inner
from .kernels import (SPRING, TORQUE, accelerations, add_tangent_gradient, bars,
                      chord_angle_rate, chord_projection_axial, inertia_loads, joint_angle,
                      tangent_turn)

# The Hermite bending element's stiffness on (Y_k, e theta_k, Y_k+1, e theta_k+1), over
# EI / e^3 (docs/method.md (6.1))
KE = ((12.0, 6.0, -12.0, 6.0), (6.0, 4.0, -6.0, 2.0), (-12.0, -6.0, 12.0, -6.0),
      (6.0, 2.0, -6.0, 4.0))
#: the corotational element's measures (a0, a1, l) in its basic measures (alpha_k,
#: alpha_k+1, beta_k, l_k): a0 = alpha_k - beta_k, a1 = alpha_k+1 - beta_k
COROTATED = ((1.0, 0.0, -1.0, 0.0), (0.0, 1.0, -1.0, 0.0), (0.0, 0.0, 0.0, 1.0))
#: rows of Tangent.vec: the frame's vectors h = H w and hdot = H wdot (X, Y parts), the
#: stresses on X and Y, and a global vector (x, y) over a beam's nodes
TV_HX, TV_HY, TV_HDX, TV_HDY, TV_GX, TV_GY, TV_UX, TV_UY = range(8)


class Tangent(NamedTuple):
    """Constant, scratch and support data of the tangent (made once per model by
    tangent_data)."""
    hY: np.ndarray       # (all beam nodes, bw + 1): the beams' energy Hessians in their
    hX: np.ndarray       # chord-frame Y (upper band), X (tridiagonal), mixed in Y and
    hYphi: np.ndarray    # the frame angle (clamped ends) and in the frame angle
    hpp: np.ndarray      # alone (per beam): constant
    vec: np.ndarray      # (8, beam nodes): rows V_*
    g: np.ndarray        # (nodes, 2): gradient of a joint angle
    gr: np.ndarray       # (nodes, 2): gradient of its rate at fixed velocities
    moment: np.ndarray   # (beams, 2): moments on the end tangents (joints, bodies)
    gX: np.ndarray       # (all beam nodes): the chord axial stresses alone (corotational)
    el_node: np.ndarray  # (4, entries): a corotational element's basic measures: nodes,
    el_vec: np.ndarray   # (4, entries, 4): gradients (x, y) and Hess(measure) qdot (x, y),
    el_cnt: np.ndarray   # (4): entries per measure,
    el_a: np.ndarray     # (2, 3, 3): d sigma / d(a0, a1, l) and d sigma / d(rates),
    el_m: np.ndarray     # (2, 4, 4): the same in the basic measures
    j_ptr: np.ndarray    # per joint: the nodes its angle depends on,
    j_node: np.ndarray   # j_node[j_ptr[j]:j_ptr[j + 1]]
    motor_nodes: np.ndarray  # (j_node entries, 3, 2), band storage only: an elastic
    motor_diag: np.ndarray   # joint's K_nm, K_mn, C_nm (x, y) at its support nodes, and
    #                          (elastic joints, 2) its K_mm, C_mm (elastic_tangent)


def tangent_data(model):
    """The scratch of the tangent for a model, and each joint's angle support: its ends'
    stencil nodes (an end's tangent is sum_m c_m p_m under every measure)."""
    A = model.arrays
    n_beam = int(np.max(np.diff(A.beam_off)))
    bw = 0
    for b in range(A.beam_e.shape[0]):
        o, n = int(A.beam_off[b]), int(A.beam_off[b + 1] - A.beam_off[b])
        for k in range(n - 1):
            nodes = set(A.st_idx[o + k]) | set(A.st_idx[o + k + 1]) | {k, k + 1}
            bw = max(bw, max(nodes) - min(nodes))

    def end_nodes(b, end):
        if b < 0 or A.beam_clamp[b, end] >= 0:
            return set()
        o, last = int(A.beam_off[b]), int(A.beam_off[b + 1]) - 1
        k = o if end == 0 else last
        return {int(A.beam_nodes[o + i]) for i, c in zip(A.st_idx[k], A.st_coef[k])
                if c != 0.0}

    supports = [sorted(end_nodes(A.j_cb[j], A.j_ce[j]) | end_nodes(A.j_pb[j], A.j_pe[j]))
                for j in range(A.j_kind.shape[0])]
    z = np.zeros
    nt = A.beam_nodes.shape[0]
    entries = max(A.st_idx.shape[1], 2)
    T = Tangent(hY=z((nt, bw + 1)), hX=z((nt, 2)), hYphi=z(nt), hpp=z(A.beam_e.shape[0]),
                   vec=z((8, n_beam)), g=z((A.n_nodes, 2)), gr=z((A.n_nodes, 2)),
                   moment=z((A.beam_e.shape[0], 2)), gX=z(nt),
                   el_node=z((4, entries), dtype=np.int64), el_vec=z((4, entries, 4)),
                   el_cnt=z(4, dtype=np.int64), el_a=z((2, 3, 3)), el_m=z((2, 4, 4)),
                   j_ptr=np.cumsum([0] + [len(s) for s in supports]).astype(np.int64),
                   j_node=np.array([i for s in supports for i in s], dtype=np.int64),
                   motor_nodes=z((sum(len(s) for s in supports), 3, 2)),
                   motor_diag=z((A.e_joint.shape[0], 2)))
    frame_hessians(A, T)
    return T


# -- storage ---------------------------------------------------------------------------
@jit_inner
def add(K, band, r, c, val):
    """K[r, c] += val (dense), or its symmetric part into the lower band."""
    if not band:
        K[r, c] += val
    elif r == c:
        K[r, 0] += val
    elif r > c:
        if r - c < K.shape[1]:
            K[r, r - c] += 0.5 * val
    elif c - r < K.shape[1]:
        K[c, c - r] += 0.5 * val


@jit_inner
def add_block(K, band, nf, i, j, m00, m01, m10, m11):
    """The 2 x 2 block of nodes i, j (prescribed nodes are no unknowns: skipped)."""
    if i >= nf or j >= nf:
        return
    add(K, band, 2 * i, 2 * j, m00)
    add(K, band, 2 * i, 2 * j + 1, m01)
    add(K, band, 2 * i + 1, 2 * j, m10)
    add(K, band, 2 * i + 1, 2 * j + 1, m11)


@jit_inner
def add_outer(K, band, nf, i, ax, ay, j, bx, by, w):
    """w a b^T on the block of nodes i, j."""
    add_block(K, band, nf, i, j, w * ax * bx, w * ax * by, w * ay * bx, w * ay * by)


@jit_inner
def add_pair(K, band, nf, i, j, ax, ay, bx, by, w):
    """w a b^T for vectors on the difference p_j - p_i: a on node j and -a on node i,
    times b on node j and -b on node i (the derivatives of a function of p_j - p_i)."""
    add_outer(K, band, nf, j, ax, ay, j, bx, by, w)
    add_outer(K, band, nf, i, ax, ay, i, bx, by, w)
    add_outer(K, band, nf, j, ax, ay, i, bx, by, -w)
    add_outer(K, band, nf, i, ax, ay, j, bx, by, -w)


@jit_inner
def add_chord_hessian(K, band, nf, i, j, tx, ty, w):
    """w times the Hessian of the angle of the chord t = p_j - p_i:
    -(t t_perp^T + t_perp t^T) / |t|^4."""
    inv = 1.0 / (tx * tx + ty * ty)
    f = -w * inv * inv
    px, py = -ty, tx
    m00, m01, m11 = 2.0 * f * tx * px, f * (tx * py + px * ty), 2.0 * f * ty * py
    add_block(K, band, nf, j, j, m00, m01, m01, m11)
    add_block(K, band, nf, i, i, m00, m01, m01, m11)
    add_block(K, band, nf, j, i, -m00, -m01, -m01, -m11)
    add_block(K, band, nf, i, j, -m00, -m01, -m01, -m11)


# -- the chord frame of a beam -----------------------------------------------------------
@jit_inner
def element_measure(A, o, n, clamp0, clamp1, k, a, m, e):
    """Entry m of measure a of Hermite element k (Y_k, e theta_k, Y_k+1, e theta_k+1) as
    a combination of the beam's Y: (local node, coefficient); node -1 stands for the
    frame angle (a clamped slope is psi - phi), -2 for no entry."""
    node = k if a < 2 else k + 1
    if a == 0 or a == 2:
        return (node, 1.0) if m == 0 else (-2, 0.0)
    if (node == 0 and clamp0) or (node == n - 1 and clamp1):
        return (-1, -e) if m == 0 else (-2, 0.0)
    cf = A.st_coef[o + node, m]
    if cf == 0.0:
        return -2, 0.0
    return A.st_idx[o + node, m], e * cf


@jit
def frame_hessians(A, T):
    """The Hessians of the beams' chord-frame energies in their measures (X_i, Y_i, phi):
    T.hY, T.hX, T.hYphi (rows of the beams' nodes), T.hpp. The energy is quadratic in
    the measures, so they are constant."""
    for b in range(A.beam_e.shape[0]):
        T.hpp[b] = frame_hessian(A, T, b)


@jit_inner
def frame_hessian(A, T, b):
    """frame_hessians for beam b; returns its (phi, phi) entry."""
    hpp = stencil_hessian(A, T, b)
    if not bars(A):
        o = A.beam_off[b]
        e = A.beam_e[b]
        ka = A.beam_EA[b] / e
        for k in range(o, A.beam_off[b + 1] - 1):
            T.hX[k, 0] += ka
            T.hX[k + 1, 0] += ka
            T.hX[k, 1] -= ka
    return hpp


@by_configuration
def stencil_hessian(config):
    """The Hessian of beam b's Hermite bending energy on the chord-frame slopes, if that is
    its measure; (A, T, b) -> its (phi, phi) entry."""
    return bending_frame_hessian if config.measure == "stencil" else constant(0.0)


@jit_inner
def bending_frame_hessian(A, T, b):
    """The Hermite elements' part of frame_hessian (in T.hY, T.hYphi); returns the
    (phi, phi) entry."""
    o = A.beam_off[b]
    n = A.beam_off[b + 1] - o
    e = A.beam_e[b]
    hpp = 0.0
    kb = A.beam_EI[b] / (e * e * e)
    clamp0, clamp1 = A.beam_clamp[b, 0] >= 0, A.beam_clamp[b, 1] >= 0
    S = A.st_idx.shape[1]
    for k in range(n - 1):
        for a in range(4):
            for ma in range(S):
                p, cp = element_measure(A, o, n, clamp0, clamp1, k, a, ma, e)
                if p == -2:
                    continue
                for c in range(4):
                    w = kb * KE[a][c] * cp
                    for mc in range(S):
                        r, cr = element_measure(A, o, n, clamp0, clamp1, k, c, mc, e)
                        if r == -2:
                            continue
                        if p == -1 and r == -1:
                            hpp += w * cr
                        elif p == -1:
                            T.hYphi[o + r] += w * cr
                        elif r >= p:
                            T.hY[o + p, r - p] += w * cr
    return hpp


@jit_inner
def band_product(T, n, xr, yr, o, sign_y, outx, outy):
    """(outx, outy) = H (xr, sign_y yr) over the beam's nodes (xr, yr from offset o):
    the X part through T.hX, the Y part through T.hY."""
    bw = T.hY.shape[1]
    for p in range(n):
        outx[p] = 0.0
        outy[p] = 0.0
    for p in range(n):
        outx[p] += T.hX[o + p, 0] * xr[o + p]
        if p + 1 < n:
            outx[p] += T.hX[o + p, 1] * xr[o + p + 1]
            outx[p + 1] += T.hX[o + p, 1] * xr[o + p]
        for d in range(bw):
            r = p + d
            if r >= n:
                break
            h = T.hY[o + p, d] * sign_y
            outy[p] += h * yr[o + r]
            if d > 0:
                outy[r] += h * yr[o + p]


@jit_inner
def frame_part(A, W, T, b, K, C, band, want_c):
    """Beam b's chord-frame measures (docs §17.2). With dxi = B dq + w dphi,
    w_i = (Y_i, -X_i), dphi = z.dq, and H the energy's Hessian in (xi, phi):
    material R H R^T + (R h) z^T + z (R h)^T + kappa z z^T (h = H w, kappa = w^T H w);
    geometric z F^T + F z^T - P z z^T + G_phi Hess(phi) from the stresses; Rayleigh
    damping d times the material part into C, and its stresses' rates into K."""
    nf = A.n_free
    o = A.beam_off[b]
    n = A.beam_off[b + 1] - o
    bn = A.beam_nodes
    i0, i1 = bn[o], bn[o + n - 1]
    hpp = T.hpp[b]
    bd = A.beam_damp[b]
    damped = bd > 0.0
    l = W.beam_l[b]
    c0, c1 = W.beam_c[b, 0], W.beam_c[b, 1]
    s0, s1 = -c1, c0
    phid = W.beam_phid[b]
    X, Y = W.X, W.Y
    hx, hy = T.vec[TV_HX], T.vec[TV_HY]
    gx, gy = T.vec[TV_GX], T.vec[TV_GY]
    ux, uy = T.vec[TV_UX], T.vec[TV_UY]
    # the stresses the evaluation left: on X, Y and (a clamped slope is psi - phi) the
    # frame angle. Under the corotational measure the frame carries the chord axial
    # measure alone (its bending is corotational_part's): its stresses computed apart.
    gphi = frame_stresses(A, W, T, b)
    stencil = stencil_bending(A)
    stretch = bars(A)
    for p in range(n):
        gy[p] = W.gY[o + p] if stencil else 0.0
        gx[p] = 0.0 if stretch else T.gX[o + p]
    # material, in the frame: block (p, r) = hXX c c^T + hYY s s^T (and its damping)
    bw = T.hY.shape[1]
    for p in range(n):
        for d in range(bw):
            r = p + d
            if r >= n:
                break
            hxx = T.hX[o + p, d] if d < 2 else 0.0
            hyy = T.hY[o + p, d]
            if hxx == 0.0 and hyy == 0.0:
                continue
            m00 = hxx * c0 * c0 + hyy * s0 * s0
            m01 = hxx * c0 * c1 + hyy * s0 * s1
            m11 = hxx * c1 * c1 + hyy * s1 * s1
            ip, ir = bn[o + p], bn[o + r]
            add_block(K, band, nf, ip, ir, m00, m01, m01, m11)
            if d > 0:
                add_block(K, band, nf, ir, ip, m00, m01, m01, m11)
            if damped:
                if want_c:
                    add_block(C, band, nf, ip, ir, bd * m00, bd * m01, bd * m01, bd * m11)
                    if d > 0:
                        add_block(C, band, nf, ir, ip, bd * m00, bd * m01, bd * m01,
                                  bd * m11)
                # the damping stresses' rate: phid (hXX c s^T - hYY s c^T)
                f = bd * phid
                v00 = f * (hxx * c0 * s0 - hyy * s0 * c0)
                v01 = f * (hxx * c0 * s1 - hyy * s0 * c1)
                v10 = f * (hxx * c1 * s0 - hyy * s1 * c0)
                v11 = f * (hxx * c1 * s1 - hyy * s1 * c1)
                add_block(K, band, nf, ip, ir, v00, v01, v10, v11)
                if d > 0:
                    add_block(K, band, nf, ir, ip, v00, v01, v10, v11)
    # h = H w, w = (Y, -X, 1); kappa = w^T H w
    band_product(T, n, Y, X, o, -1.0, hx, hy)
    h_phi = hpp
    for p in range(n):
        hy[p] += T.hYphi[o + p]
        h_phi -= T.hYphi[o + p] * X[o + p]
    kappa = h_phi
    for p in range(n):
        kappa += Y[o + p] * hx[p] - X[o + p] * hy[p]
    # geometric: F_i = gX_i s - gY_i c (node 0: minus their sum), P, G_phi
    P = 0.0
    G = gphi
    fx0, fy0 = 0.0, 0.0
    for p in range(n):
        P += gx[p] * X[o + p] + gy[p] * Y[o + p]
        G += gx[p] * Y[o + p] - gy[p] * X[o + p]
    # u = R h + F on the beam's nodes: u z^T + z u^T
    zx, zy = s0 / l, s1 / l
    for p in range(n):
        fx = gx[p] * s0 - gy[p] * c0
        fy = gx[p] * s1 - gy[p] * c1
        fx0 -= fx
        fy0 -= fy
        ux[p] = c0 * hx[p] + s0 * hy[p] + fx
        uy[p] = c1 * hx[p] + s1 * hy[p] + fy
    ux[0] += fx0
    uy[0] += fy0
    add_frame_outer(K, band, nf, bn, o, n, ux, uy, i0, i1, zx, zy, 1.0, 2)
    add_pair(K, band, nf, i0, i1, zx, zy, zx, zy, kappa - P)
    add_chord_hessian(K, band, nf, i0, i1, l * c0, l * c1, G)  # Hess(phi)
    if not damped:
        return
    # Rayleigh damping: C = d x material; its stresses' rates: K += d T^T H N, with
    # N = phid B_perp + wdot z^T + w grad(phid)^T (the measures' rates' gradients)
    vr = W.v
    ldot = c0 * (vr[i1, 0] - vr[i0, 0]) + c1 * (vr[i1, 1] - vr[i0, 1])
    gpx = -(phid * c0 + ldot / l * s0) / l  # grad(phid) on node n (minus on node 0)
    gpy = -(phid * c1 + ldot / l * s1) / l
    for p in range(n):
        ux[p] = c0 * hx[p] + s0 * hy[p]
        uy[p] = c1 * hx[p] + s1 * hy[p]
    if want_c:
        add_frame_outer(C, band, nf, bn, o, n, ux, uy, i0, i1, zx, zy, bd, 2)
        add_pair(C, band, nf, i0, i1, zx, zy, zx, zy, bd * kappa)
    add_frame_outer(K, band, nf, bn, o, n, ux, uy, i0, i1, gpx, gpy, bd, 0)
    add_pair(K, band, nf, i0, i1, zx, zy, gpx, gpy, bd * kappa)
    for p in range(n):  # R_perp h: node p gets s h_X - c h_Y
        ux[p] = s0 * hx[p] - c0 * hy[p]
        uy[p] = s1 * hx[p] - c1 * hy[p]
    add_frame_outer(K, band, nf, bn, o, n, ux, uy, i0, i1, zx, zy, bd * phid, 1)
    # hdot = H wdot, wdot = (Yd, -Xd, 0)
    hdx, hdy = T.vec[TV_HDX], T.vec[TV_HDY]
    band_product(T, n, W.Yd, W.Xd, o, -1.0, hdx, hdy)
    kd = 0.0
    for p in range(n):
        kd -= T.hYphi[o + p] * W.Xd[o + p]
        kd += Y[o + p] * hdx[p] - X[o + p] * hdy[p]
        ux[p] = c0 * hdx[p] + s0 * hdy[p]
        uy[p] = c1 * hdx[p] + s1 * hdy[p]
    add_frame_outer(K, band, nf, bn, o, n, ux, uy, i0, i1, zx, zy, bd, 0)
    add_pair(K, band, nf, i0, i1, zx, zy, zx, zy, bd * kd)


@by_configuration
def stencil_bending(config):
    """Whether the bending measure is the Hermite elements on the chord-frame slopes."""
    return constant(config.measure == "stencil")


@by_configuration
def frame_stresses(config):
    """The stresses on beam b's chord-frame coordinates into T.gX and its frame angle's:
    the evaluation's (W.gX, W.gphi), but under the corotational measure the frame carries
    the chord axial measure alone (its bending is corotational_part's), so they are
    computed apart; (A, W, T, b) -> the frame angle's."""
    return corotational_frame_stresses if config.measure == "corotational" else \
        evaluated_frame_stresses


@jit_inner
def evaluated_frame_stresses(A, W, T, b):
    o = A.beam_off[b]
    for p in range(A.beam_off[b + 1] - o):
        T.gX[o + p] = W.gX[o + p]
    return W.gphi[b]


@jit_inner
def corotational_frame_stresses(A, W, T, b):
    o = A.beam_off[b]
    for p in range(A.beam_off[b + 1] - o):
        T.gX[o + p] = 0.0
    chord_projection_axial(A, W, b, False, T.gX)
    return 0.0


@jit_inner
def add_frame_outer(K, band, nf, bn, o, n, ux, uy, i0, i1, wx, wy, f, side):
    """f u w^T (side 0), f w u^T (side 1) or both (2), u over the beam's nodes, w the
    vector that is (wx, wy) on its last node i1 and minus that on its first i0."""
    for p in range(n):
        i = bn[o + p]
        if side != 1:
            add_outer(K, band, nf, i, ux[p], uy[p], i1, wx, wy, f)
            add_outer(K, band, nf, i, ux[p], uy[p], i0, wx, wy, -f)
        if side != 0:
            add_outer(K, band, nf, i1, wx, wy, i, ux[p], uy[p], f)
            add_outer(K, band, nf, i0, wx, wy, i, ux[p], uy[p], -f)


# -- bars ---------------------------------------------------------------------------------
@jit_inner
def stretch_part(A, W, b, K, C, band, want_c):
    """The true element lengths l_k: material EA/e u u^T, geometric N (I - u u^T) / l_k,
    damping d EA/e u u^T, and the damping force's rate d EA/e u ((I - u u^T) dv / l_k)^T."""
    nf = A.n_free
    o = A.beam_off[b]
    n = A.beam_off[b + 1] - o
    bn = A.beam_nodes
    e = A.beam_e[b]
    ka = A.beam_EA[b] / e
    bd = A.beam_damp[b]
    for k in range(n - 1):
        ia, ib = bn[o + k], bn[o + k + 1]
        tx = W.x[ib, 0] - W.x[ia, 0]
        ty = W.x[ib, 1] - W.x[ia, 1]
        lk = math.sqrt(tx * tx + ty * ty)
        ux, uy = tx / lk, ty / lk
        dvx = W.v[ib, 0] - W.v[ia, 0]
        dvy = W.v[ib, 1] - W.v[ia, 1]
        rate = ux * dvx + uy * dvy
        N = ka * (lk - e) + bd * ka * rate
        g = N / lk
        add_pair(K, band, nf, ia, ib, 1.0, 0.0, 1.0, 0.0, g)
        add_pair(K, band, nf, ia, ib, 0.0, 1.0, 0.0, 1.0, g)
        add_pair(K, band, nf, ia, ib, ux, uy, ux, uy, ka - g)
        if bd > 0.0:
            if want_c:
                add_pair(C, band, nf, ia, ib, ux, uy, ux, uy, bd * ka)
            px, py = (dvx - rate * ux) / lk, (dvy - rate * uy) / lk
            add_pair(K, band, nf, ia, ib, ux, uy, px, py, bd * ka)


# -- turning angles -----------------------------------------------------------------------
@jit_inner
def chord_gradient(W, ia, ib):
    """(t_x, t_y, gradient of the chord angle on node ib (minus on ia), the gradient of
    its rate at fixed velocities on ib (minus on ia), rate)."""
    tx, ty, inv, rate = chord_angle_rate(W, ia, ib)
    dvx = W.v[ib, 0] - W.v[ia, 0]
    dvy = W.v[ib, 1] - W.v[ia, 1]
    tdot = tx * dvx + ty * dvy
    pdot = -ty * dvx + tx * dvy
    f = -inv * inv
    return (tx, ty, -ty * inv, tx * inv, f * (tx * pdot - ty * tdot),
            f * (ty * pdot + tx * tdot), rate)


@jit_inner
def exact_part(A, W, T, b, K, C, band, want_c):
    """The turning angles beta_k = alpha_k - alpha_k-1 (V = EI / (2e) beta_k^2) and a
    clamped end's turning from the hub (EI / e beta^2): material k grad(beta)
    grad(beta)^T, geometric sigma Hess(beta), damping d k grad(beta) grad(beta)^T and
    its rate."""
    nf = A.n_free
    o = A.beam_off[b]
    n = A.beam_off[b + 1] - o
    bn = A.beam_nodes
    kb = A.beam_EI[b] / A.beam_e[b]
    bd = A.beam_damp[b]
    for k in range(1, n - 1):
        ia, ib, ic = bn[o + k - 1], bn[o + k], bn[o + k + 1]
        ax, ay, gax, gay, rax, ray, arate = chord_gradient(W, ia, ib)
        bx, by, gbx, gby, rbx, rby, brate = chord_gradient(W, ib, ic)
        beta = math.atan2(ax * by - ay * bx, ax * bx + ay * by)
        sigma = kb * beta + bd * kb * (brate - arate)
        add_chord_hessian(K, band, nf, ib, ic, bx, by, sigma)
        add_chord_hessian(K, band, nf, ia, ib, ax, ay, -sigma)
        # grad(beta): +ga on ia, -ga - gb on ib, +gb on ic (and its rate's gradient)
        turn_outer(K, band, nf, ia, ib, ic, gax, gay, gbx, gby, gax, gay, gbx, gby, kb)
        if bd > 0.0:
            if want_c:
                turn_outer(C, band, nf, ia, ib, ic, gax, gay, gbx, gby, gax, gay, gbx, gby,
                           bd * kb)
            turn_outer(K, band, nf, ia, ib, ic, gax, gay, gbx, gby, rax, ray, rbx, rby,
                       bd * kb)
    for end in range(2):
        j = A.beam_clamp[b, end]
        last = o + n - 1
        ia, ib = (bn[o], bn[o + 1]) if end == 0 else (bn[last - 1], bn[last])
        tx, ty, gx, gy, rx, ry, rate = chord_gradient(W, ia, ib)
        if j >= 0:
            direction = W.psi[j] - (math.pi if end == 1 else 0.0)
            beta = math.atan2(ty, tx) - direction
            beta -= 2.0 * math.pi * math.floor(beta / (2.0 * math.pi) + 0.5)
            sigma = 2.0 * kb * (beta + bd * (rate - W.psid[j]))
            add_chord_hessian(K, band, nf, ia, ib, tx, ty, sigma)
            add_pair(K, band, nf, ia, ib, gx, gy, gx, gy, 2.0 * kb)
            if bd > 0.0:
                if want_c:
                    add_pair(C, band, nf, ia, ib, gx, gy, gx, gy, 2.0 * kb * bd)
                add_pair(K, band, nf, ia, ib, gx, gy, rx, ry, 2.0 * kb * bd)


@jit_inner
def turn_outer(K, band, nf, ia, ib, ic, gax, gay, gbx, gby, hax, hay, hbx, hby, f):
    """f a b^T for a = grad of a turning angle from chord gradients (ga, gb), b the same
    from (ha, hb): +g_a on ia, -g_a - g_b on ib, +g_b on ic."""
    nodes = (ia, ib, ic)
    for r in range(3):
        i = nodes[r]
        px = gax if r == 0 else (-gax - gbx if r == 1 else gbx)
        py = gay if r == 0 else (-gay - gby if r == 1 else gby)
        for c in range(3):
            jn = nodes[c]
            qx = hax if c == 0 else (-hax - hbx if c == 1 else hbx)
            qy = hay if c == 0 else (-hay - hby if c == 1 else hby)
            add_outer(K, band, nf, i, px, py, jn, qx, qy, f)


# -- joints and bodies ----------------------------------------------------------------------
@jit_inner
def node_tangent(A, W, b, kk):
    """The tangent d = sum_m c_m p_m at beam-array node kk of beam b in the global frame
    (W.tan holds it in the chord frame) and its rate d' = sum_m c_m v_m."""
    c0, c1 = W.beam_c[b, 0], W.beam_c[b, 1]
    tx, ty = W.tan[kk, 0], W.tan[kk, 1]
    vx, vy = 0.0, 0.0
    o = A.beam_off[b]
    for m in range(A.st_idx.shape[1]):
        c = A.st_coef[kk, m]
        i = A.beam_nodes[o + A.st_idx[kk, m]]
        vx += c * W.v[i, 0]
        vy += c * W.v[i, 1]
    return c0 * tx - c1 * ty, c1 * tx + c0 * ty, vx, vy


@jit_inner
def angle_hessian_times(dx, dy, vx, vy):
    """Hess(angle of d) v = -(d (d_perp . v) + d_perp (d . v)) / |d|^4, d_perp = (-d_y,
    d_x): the gradient of the angle's rate d_perp . v / |d|^2 at fixed v."""
    inv = 1.0 / (dx * dx + dy * dy)
    f = -inv * inv
    pdot = -dy * vx + dx * vy
    ddot = dx * vx + dy * vy
    return f * (dx * pdot - dy * ddot), f * (dy * pdot + dx * ddot)


@jit_inner
def add_rate_gradient(A, W, b, end, w, gr):
    """Add w times the gradient, at fixed velocities, of the rate of the tangent angle of
    beam b at an (unclamped) end into gr: Hess(alpha) qdot, with alpha the angle of
    d = sum_m c_m p_m, so c_m Hess_d(angle) d' on node m."""
    kk = A.beam_off[b] if end == 0 else A.beam_off[b + 1] - 1
    dx, dy, vx, vy = node_tangent(A, W, b, kk)
    hx, hy = angle_hessian_times(dx, dy, vx, vy)
    o = A.beam_off[b]
    for m in range(A.st_idx.shape[1]):
        c = A.st_coef[kk, m]
        i = A.beam_nodes[o + A.st_idx[kk, m]]
        gr[i, 0] += w * c * hx
        gr[i, 1] += w * c * hy


@jit_inner
def tangent_angle_part(A, W, b, kk, sigma, K, band):
    """sigma Hess(alpha) for the angle alpha of the tangent d = sum_m c_m p_m at
    beam-array node kk of beam b: c_m c_m' Hess_d(angle) on the block of nodes m, m',
    Hess_d(angle) = -(d d_perp^T + d_perp d^T) / |d|^4."""
    nf = A.n_free
    o = A.beam_off[b]
    dx, dy, _, _ = node_tangent(A, W, b, kk)
    inv = 1.0 / (dx * dx + dy * dy)
    f = -sigma * inv * inv
    px, py = -dy, dx
    m00, m01, m11 = 2.0 * f * dx * px, f * (dx * py + px * dy), 2.0 * f * dy * py
    S = A.st_idx.shape[1]
    for m in range(S):
        cm = A.st_coef[kk, m]
        if cm == 0.0:
            continue
        i = A.beam_nodes[o + A.st_idx[kk, m]]
        for mm in range(S):
            cc = cm * A.st_coef[kk, mm]
            if cc == 0.0:
                continue
            jn = A.beam_nodes[o + A.st_idx[kk, mm]]
            add_block(K, band, nf, i, jn, cc * m00, cc * m01, cc * m01, cc * m11)


@jit_inner
def end_part(A, W, T, b, K, band):
    """The moments of joints and bodies on the end tangents of beam b (T.moment): their
    geometric part sigma Hess(alpha) (a clamped end's tangent is its hub's: no q)."""
    for end in range(2):
        sigma = T.moment[b, end]
        if sigma != 0.0 and A.beam_clamp[b, end] < 0:
            kk = A.beam_off[b] if end == 0 else A.beam_off[b + 1] - 1
            tangent_angle_part(A, W, b, kk, sigma, K, band)


# -- Hermite elements in their own chord frames ---------------------------------------------
@jit_inner
def tangent_angle_vectors(A, W, T, b, kk, clamped, damped, r):
    """Row r of T.el_*: the gradient of the tangent angle at beam-array node kk,
    c_m d_perp / |d|^2 on node m, and (damped) Hess(alpha) qdot; none at a clamped end,
    whose tangent is its hub's."""
    if clamped:
        T.el_cnt[r] = 0
        return
    o = A.beam_off[b]
    dx, dy, vx, vy = node_tangent(A, W, b, kk)
    inv = 1.0 / (dx * dx + dy * dy)
    hx, hy = angle_hessian_times(dx, dy, vx, vy) if damped else (0.0, 0.0)
    cnt = 0
    for m in range(A.st_idx.shape[1]):
        c = A.st_coef[kk, m]
        if c == 0.0:
            continue
        T.el_node[r, cnt] = A.beam_nodes[o + A.st_idx[kk, m]]
        T.el_vec[r, cnt, 0] = -c * dy * inv
        T.el_vec[r, cnt, 1] = c * dx * inv
        T.el_vec[r, cnt, 2] = c * hx
        T.el_vec[r, cnt, 3] = c * hy
        cnt += 1
    T.el_cnt[r] = cnt


@jit_inner
def chord_vectors(T, r, ia, ib, gx, gy, rx, ry):
    """Row r of T.el_*: (g, rate gradient) on node ib, minus that on ia."""
    T.el_node[r, 0], T.el_node[r, 1] = ib, ia
    for s in range(2):
        f = 1.0 if s == 0 else -1.0
        T.el_vec[r, s, 0] = f * gx
        T.el_vec[r, s, 1] = f * gy
        T.el_vec[r, s, 2] = f * rx
        T.el_vec[r, s, 3] = f * ry
    T.el_cnt[r] = 2


@jit_inner
def corotational_part(A, W, T, b, K, C, band, want_c):
    """Hermite bending of each element in its own chord frame (kernels.corotational_
    bending), in the element's basic measures mu = (alpha_k, alpha_k+1, beta_k, l_k):
    the tangent angles at its nodes, its chord's angle and length; its energy is a
    function of a0 = alpha_k - beta_k, a1 = alpha_k+1 - beta_k and l_k (the arc's stretch
    with axial = "stretch"). With sigma = dV/dmu + the damping stresses,
    K = sum sigma Hess(mu) + sum grad(mu) (S grad(mu') + D Hess(mu') qdot)^T, with
    S = d sigma / d mu' at fixed rates, D = d sigma / d mu'dot, and C = grad(mu) D
    grad(mu')^T; the geometric part of the tangent angles takes their summed stresses
    from W.gth."""
    nf = A.n_free
    o = A.beam_off[b]
    n = A.beam_off[b + 1] - o
    bn = A.beam_nodes
    e = A.beam_e[b]
    kb = 2.0 * A.beam_EI[b] / e
    ka = A.beam_EA[b] / e
    bd = A.beam_damp[b]
    damped = bd > 0.0
    stretch = bars(A)
    clamp0, clamp1 = A.beam_clamp[b, 0] >= 0, A.beam_clamp[b, 1] >= 0
    Sa, Da = T.el_a[0], T.el_a[1]
    Sm, Dm = T.el_m[0], T.el_m[1]
    for k in range(o, o + n - 1):
        ia, ib = bn[k], bn[k + 1]
        # the element's angles as the evaluation took them (in the beam's chord frame)
        lx, ly = W.X[k + 1] - W.X[k], W.Y[k + 1] - W.Y[k]
        a0 = tangent_turn(W.tan, k, lx, ly)
        a1 = tangent_turn(W.tan, k + 1, lx, ly)
        tx, ty, gx, gy, rx, ry, brate = chord_gradient(W, ia, ib)
        r0 = W.tan_rate[k] + W.beam_phid[b] - brate if damped else 0.0
        r1 = W.tan_rate[k + 1] + W.beam_phid[b] - brate if damped else 0.0
        for i in range(3):
            for j in range(3):
                Sa[i, j] = 0.0
                Da[i, j] = 0.0
        Sa[0, 0], Sa[0, 1], Sa[1, 0], Sa[1, 1] = 2.0 * kb, kb, kb, 2.0 * kb
        for i in range(2):
            for j in range(2):
                Da[i, j] = bd * Sa[i, j]
        g0 = kb * (2.0 * a0 + a1 + bd * (2.0 * r0 + r1))
        g1 = kb * (a0 + 2.0 * a1 + bd * (r0 + 2.0 * r1))
        sig_l = 0.0
        lk = math.sqrt(tx * tx + ty * ty)
        ux, uy = tx / lk, ty / lk
        dvx, dvy = W.v[ib, 0] - W.v[ia, 0], W.v[ib, 1] - W.v[ia, 1]
        ldot = ux * dvx + uy * dvy
        if stretch:
            arc = 1.0 + (2.0 * a0 * a0 - a0 * a1 + 2.0 * a1 * a1) / 30.0
            ds0, ds1, dsl = lk * (4.0 * a0 - a1) / 30.0, lk * (4.0 * a1 - a0) / 30.0, arc
            strain_rate = ds0 * r0 + ds1 * r1 + dsl * ldot
            N = ka * (lk * arc - e) + bd * ka * strain_rate
            ds = (ds0, ds1, dsl)
            # Hess(s) in (a0, a1, l), and Hess(s) (r0, r1, ldot)
            h00, h01, h11 = 4.0 * lk / 30.0, -lk / 30.0, 4.0 * lk / 30.0
            h0l, h1l = (4.0 * a0 - a1) / 30.0, (4.0 * a1 - a0) / 30.0
            hs = ((h00, h01, h0l), (h01, h11, h1l), (h0l, h1l, 0.0))
            hr0 = h00 * r0 + h01 * r1 + h0l * ldot
            hr1 = h01 * r0 + h11 * r1 + h1l * ldot
            hrl = h0l * r0 + h1l * r1
            hr = (hr0, hr1, hrl)
            for i in range(3):
                for j in range(3):
                    Sa[i, j] += ka * ds[i] * ds[j] + bd * ka * ds[i] * hr[j] + N * hs[i][j]
                    Da[i, j] += bd * ka * ds[i] * ds[j]
            g0 += N * ds0
            g1 += N * ds1
            sig_l = N * dsl
        for i in range(4):
            for j in range(4):
                s, d = 0.0, 0.0
                for a in range(3):
                    pa = COROTATED[a][i]
                    if pa == 0.0:
                        continue
                    for c in range(3):
                        pc = COROTATED[c][j]
                        if pc != 0.0:
                            s += pa * Sa[a, c] * pc
                            d += pa * Da[a, c] * pc
                Sm[i, j], Dm[i, j] = s, d
        # geometric: the chord's angle and length (the tangent angles' below)
        add_chord_hessian(K, band, nf, ia, ib, tx, ty, -(g0 + g1))
        if sig_l != 0.0:
            g = sig_l / lk
            add_pair(K, band, nf, ia, ib, 1.0, 0.0, 1.0, 0.0, g)
            add_pair(K, band, nf, ia, ib, 0.0, 1.0, 0.0, 1.0, g)
            add_pair(K, band, nf, ia, ib, ux, uy, ux, uy, -g)
        # material and damping
        tangent_angle_vectors(A, W, T, b, k, k == o and clamp0, damped, 0)
        tangent_angle_vectors(A, W, T, b, k + 1, k + 1 == o + n - 1 and clamp1, damped, 1)
        chord_vectors(T, 2, ia, ib, gx, gy, rx, ry)
        px, py = (dvx - ldot * ux) / lk, (dvy - ldot * uy) / lk  # Hess(l) qdot
        chord_vectors(T, 3, ia, ib, ux, uy, px, py)
        for i in range(4):
            for j in range(4):
                s, d = Sm[i, j], Dm[i, j]
                if s == 0.0 and d == 0.0:
                    continue
                for p in range(T.el_cnt[i]):
                    ni = T.el_node[i, p]
                    vx, vy = T.el_vec[i, p, 0], T.el_vec[i, p, 1]
                    for q in range(T.el_cnt[j]):
                        nj = T.el_node[j, q]
                        wx, wy = T.el_vec[j, q, 0], T.el_vec[j, q, 1]
                        if s != 0.0:
                            add_outer(K, band, nf, ni, vx, vy, nj, wx, wy, s)
                        if d != 0.0:
                            add_outer(K, band, nf, ni, vx, vy, nj, T.el_vec[j, q, 2],
                                      T.el_vec[j, q, 3], d)
                            if want_c:
                                add_outer(C, band, nf, ni, vx, vy, nj, wx, wy, d)
    for k in range(o, o + n):
        if (k == o and clamp0) or (k == o + n - 1 and clamp1):
            continue
        if W.gth[k] != 0.0:
            tangent_angle_part(A, W, b, k, W.gth[k], K, band)


@jit_inner
def joint_gradients(A, W, T, j):
    """The gradient of joint j's angle (T.g) and of its rate at fixed velocities (T.gr)
    on the joint's support nodes (a clamped end's tangent is its hub's: no q)."""
    g, gr = T.g, T.gr
    for m in range(T.j_ptr[j], T.j_ptr[j + 1]):
        i = T.j_node[m]
        g[i, 0] = g[i, 1] = gr[i, 0] = gr[i, 1] = 0.0
    for side in range(2):
        bb = A.j_cb[j] if side == 0 else A.j_pb[j]
        end = A.j_ce[j] if side == 0 else A.j_pe[j]
        if bb < 0 or A.beam_clamp[bb, end] >= 0:
            continue
        w = 1.0 if side == 0 else -1.0
        add_tangent_gradient(A, W, bb, end, w, g)
        add_rate_gradient(A, W, bb, end, w, gr)


@jit_inner
def joint_part(A, W, T, K, C, band, want_c):
    """Springs (k g g^T; the damper: c g g^T into C and c g grad(rate)^T into K) and
    friction (its slope d tau / d rate times the same) on the joint angle, g its gradient;
    the joints' torques onto T.moment (for end_part)."""
    for j in range(A.j_kind.shape[0]):
        kind = A.j_kind[j]
        spring = kind == SPRING
        friction = A.j_fv[j] != 0.0 or A.j_fc[j] != 0.0
        if not (spring or friction or kind == TORQUE):
            continue
        rate = joint_angle(A, W, j)[1]
        torque = W.jtorque[j] if (spring or kind == TORQUE) else 0.0
        slope = 0.0  # - d(tau) / d(rate) of the rate-dependent torques
        if spring:
            slope += A.j_c[j]
        if friction:
            th = math.tanh(rate / A.j_fr[j])
            torque += -A.j_fv[j] * rate - A.j_fc[j] * th
            slope += A.j_fv[j] + A.j_fc[j] / A.j_fr[j] * (1.0 - th * th)
        T.moment[A.j_cb[j], A.j_ce[j]] -= torque
        if A.j_pb[j] >= 0:
            T.moment[A.j_pb[j], A.j_pe[j]] += torque
        stiff = A.j_k[j] if spring else 0.0
        if stiff == 0.0 and slope == 0.0:
            continue
        angle_stiffness(A, W, T, K, C, band, want_c, j, stiff, slope)


@jit_inner
def angle_stiffness(A, W, T, K, C, band, want_c, j, stiff, slope):
    """A torque tau(theta, theta') on the angle theta of joint j, with stiff = -d tau /
    d theta and slope = -d tau / d theta': stiff g g^T into K, slope g g^T into C and
    slope g grad(rate)^T into K (g the angle's gradient; its Hessian times tau is
    end_part's, from T.moment)."""
    nf = A.n_free
    g, gr = T.g, T.gr
    joint_gradients(A, W, T, j)
    for m in range(T.j_ptr[j], T.j_ptr[j + 1]):
        i = T.j_node[m]
        for mm in range(T.j_ptr[j], T.j_ptr[j + 1]):
            jn = T.j_node[mm]
            add_outer(K, band, nf, i, g[i, 0], g[i, 1], jn, g[jn, 0], g[jn, 1], stiff)
            if slope != 0.0:
                if want_c:
                    add_outer(C, band, nf, i, g[i, 0], g[i, 1], jn, g[jn, 0], g[jn, 1],
                              slope)
                add_outer(K, band, nf, i, g[i, 0], g[i, 1], jn, gr[jn, 0], gr[jn, 1],
                          slope)


@jit_inner
def body_part(A, W, T, K, band):
    """A body's weight on its offset: V = m g r_y(alpha) on the tangent angle alpha of its
    beam end, so -m g r_y grad(alpha) grad(alpha)^T here and the moment m g r_x, whose
    geometric part the beam's measures add (T.moment)."""
    nf = A.n_free
    nr = A.r_joint.shape[0]
    for k in range(A.b_node.shape[0]):
        mg = A.b_m[k] * A.gravity
        if mg == 0.0:
            continue
        vg = nr + 2 * k + 1
        g = W.iv[vg]  # grad(alpha), as body_loads left it
        f = -mg * W.b_r[k, 1]
        for m in range(A.iv_ptr[vg], A.iv_ptr[vg + 1]):
            i = A.iv_node[m]
            for mm in range(A.iv_ptr[vg], A.iv_ptr[vg + 1]):
                jn = A.iv_node[mm]
                add_outer(K, band, nf, i, g[i, 0], g[i, 1], jn, g[jn, 0], g[jn, 1], f)
        T.moment[A.b_beam[k], A.b_end[k]] += mg * W.b_r[k, 0]


# -- all of it ------------------------------------------------------------------------------
@jit_inner
def tangent(A, W, T, K, C, band, want_c):
    """K = -df/dq and (if want_c) C = -df/dqdot of the force of the evaluation W holds
    (kernels.evaluate at the state wanted; its inertial terms of rotors and bodies
    left out)."""
    K[:, :] = 0.0
    if want_c:
        C[:, :] = 0.0
    T.moment[:, :] = 0.0
    part_tangents(A, W, T, K, C, band, want_c)
    weight_part(A, W, T, K, C, band, want_c)
    for b in range(A.beam_e.shape[0]):
        beam_tangent(A, W, T, b, K, C, band, want_c)


@by_configuration
def part_tangents(config):
    """The tangents of the configuration's force parts (model/physics/parts.py), in
    order; (A, W, T, K, C, band, want_c)."""
    from .parts import parts_of
    return in_order(*parts_of(config, "tangent"))


@by_configuration
def weight_part(config):
    """The bodies' weights on their offsets (body_part), if the scene has bodies."""
    return body_tangent if config.has("bodies") else in_order()


@jit_inner
def body_tangent(A, W, T, K, C, band, want_c):
    body_part(A, W, T, K, band)


@by_configuration
def beam_tangent(config):
    """Beam b's measures, in the order of their forces: the chord frame's (Hermite
    bending on its slopes, the chord axial measure), the elements' own (corotational
    bending, or bars), the turning angles, then the moments on its end tangents;
    (A, W, T, b, K, C, band, want_c)."""
    parts = []
    if config.measure == "stencil" or config.axial == "chord":
        parts.append(frame_part)
    if config.measure == "corotational":
        parts.append(corotational_part)
    elif config.axial == "stretch":
        parts.append(bar_part)
    if config.measure == "exact":
        parts.append(exact_part)
    return in_order(*parts, beam_end_part)


@jit_inner
def bar_part(A, W, T, b, K, C, band, want_c):
    stretch_part(A, W, b, K, C, band, want_c)


@jit_inner
def beam_end_part(A, W, T, b, K, C, band, want_c):
    end_part(A, W, T, b, K, band)


@jit
def tangent_at(A, W, T, tau, q, v, u, phi_ref, K, C, band):
    """Evaluate at (q, v) and fill K and C (dense, or lower bands with ``band``)."""
    accelerations(A, W, tau, q, v, u, phi_ref)
    tangent(A, W, T, K, C, band, True)


# -- what the tangent leaves out ------------------------------------------------------------
@jit
def inertial_force(A, W, tau, q, v, u, phi_ref, a, out):
    """The force terms of the rotors' and bodies' inertia at (q, v) for the free
    accelerations a: -(V C V^T) a plus their part of the force (kernels.rotor_loads,
    body_loads) without the bodies' weights (which the tangent has); into out (free
    coordinates). Zero at rest with a = 0; its derivatives are what the tangent leaves
    out of the equations of motion (M + V C V^T) qdd = f."""
    accelerations(A, W, tau, q, v, u, phi_ref)
    nf = A.n_free
    W.force[:, :] = 0.0
    inertia_loads(A, W)
    nr = A.r_joint.shape[0]
    for k in range(A.b_node.shape[0]):
        vg = nr + 2 * k + 1
        w = A.b_m[k] * A.gravity * W.b_r[k, 0]
        for m in range(A.iv_ptr[vg], A.iv_ptr[vg + 1]):
            i = A.iv_node[m]
            W.force[i, 0] += w * W.iv[vg, i, 0]
            W.force[i, 1] += w * W.iv[vg, i, 1]
    for i in range(nf):
        out[2 * i] = W.force[i, 0]
        out[2 * i + 1] = W.force[i, 1]
    nv = A.iv_c.shape[0]
    for r in range(nv):
        x = 0.0
        for m in range(A.iv_ptr[r], A.iv_ptr[r + 1]):
            i = A.iv_node[m]
            if i < nf:
                x += W.iv[r, i, 0] * a[2 * i] + W.iv[r, i, 1] * a[2 * i + 1]
        for c in range(nv):
            f = A.iv_c[c, r] * x
            if f == 0.0:
                continue
            for m in range(A.iv_ptr[c], A.iv_ptr[c + 1]):
                i = A.iv_node[m]
                if i < nf:
                    out[2 * i] -= f * W.iv[c, i, 0]
                    out[2 * i + 1] -= f * W.iv[c, i, 1]
