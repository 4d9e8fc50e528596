"""Obstacles: half-planes that push on the beams' nodes that penetrate them, the force
part ``obstacles`` (model/physics/parts.py): its force, energy, tangent and gaps side by
side.

Obstacle o is the half-plane n.(x - p) < 0 of its surface point p and unit normal n
(out of it); it acts on the free nodes of its beams (model.assembly.network lists them
once each: a joint's shared node is one node). A node's *gap* is d = n.x - n.p, positive
apart, zero at contact, negative penetrating: one dot product, all a node out of contact
costs. A penetrating node (d < 0, penetration delta = -d) gets

- the normal force N n with N = max(k delta + c delta', 0): a spring and a damper that
  never pull (delta' = -n.v, the rate of penetration);
- the regularised Coulomb friction F t, F = -mu N tanh(v_t / v_r), along the surface's
  tangent t = (-n_y, n_x) (v_t = t.v): the law of the motor joints' Coulomb friction
  (kernels.joint_friction) with the sliding speed for the joint rate; near rest it is a
  viscous mu N / v_r.

The spring's energy 1/2 k d^2 is elastic energy (energy.elastic). Since
d/dt (1/2 k d^2) = k d (n.v), the power the contact takes out of the motion is
-(N + k d)(n.v) - F v_t: c (n.v)^2 for the damper while N > 0; k delta (n.v) > 0 where the
clip holds N at zero (the node leaves faster than the spring relaxes: the spring energy
left is lost, as a damper that cannot pull loses it); mu N v_t tanh(v_t / v_r) >= 0 for
the friction. All of it goes to energy.dissipated, so the energy balance stays closed
and no contact creates energy, at any damping.

Outputs: per obstacle the force the arm exerts on it (the sum of -(N n + F t) over its
nodes) and the number of nodes that penetrate it, in ``W.o_out``.
"""
import math

from .compiled import jit_inner
from .tangent import add_outer


@jit_inner
def gap(A, W, o, i):
    """The gap of node i to obstacle o: n.x - n.p (negative: penetrating)."""
    return A.o_n[o, 0] * W.x[i, 0] + A.o_n[o, 1] * W.x[i, 1] - A.o_c[o]


@jit_inner
def contact_law(A, W, o, i, d):
    """The contact of penetrating node i (gap d < 0) with obstacle o: (N, F, n.v, t.v,
    tanh(t.v / v_r)): the normal force N >= 0 along n, the friction F along t, the
    node's normal and sliding speeds."""
    nx, ny = A.o_n[o, 0], A.o_n[o, 1]
    vn = nx * W.v[i, 0] + ny * W.v[i, 1]
    vt = -ny * W.v[i, 0] + nx * W.v[i, 1]
    N = max(-A.o_k[o] * d - A.o_d[o] * vn, 0.0)
    th = math.tanh(vt / A.o_vr[o])
    return N, -A.o_mu[o] * N * th, vn, vt, th


@jit_inner
def obstacle_forces(A, W, tau, u):
    """The force part ``obstacles``: the contact forces on the penetrating nodes, the
    obstacles' outputs into W.o_out; returns (input power 0, dissipated power)."""
    p_diss = 0.0
    x = W.x
    for o in range(A.o_k.shape[0]):
        nx, ny, c = A.o_n[o, 0], A.o_n[o, 1], A.o_c[o]
        fx, fy, contacts = 0.0, 0.0, 0
        for m in range(A.o_ptr[o], A.o_ptr[o + 1]):
            i = A.o_node[m]
            d = nx * x[i, 0] + ny * x[i, 1] - c  # gap(A, W, o, i), its terms held
            if d >= 0.0:
                continue
            contacts += 1
            N, F, vn, vt, _ = contact_law(A, W, o, i, d)
            gx = N * nx - F * ny
            gy = N * ny + F * nx
            W.force[i, 0] += gx
            W.force[i, 1] += gy
            fx -= gx
            fy -= gy
            p_diss -= (N + A.o_k[o] * d) * vn + F * vt
        W.o_out[o, 0] = fx
        W.o_out[o, 1] = fy
        W.o_out[o, 2] = contacts
    return 0.0, p_diss


@jit_inner
def obstacle_energy(A, W, energy):
    """The contact springs' energies 1/2 k d^2 added to ``energy``, node by node."""
    for o in range(A.o_k.shape[0]):
        for m in range(A.o_ptr[o], A.o_ptr[o + 1]):
            d = gap(A, W, o, A.o_node[m])
            if d < 0.0:
                energy += 0.5 * A.o_k[o] * d * d
    return energy


@jit_inner
def obstacle_tangent(A, W, T, K, C, band, want_c):
    """-df/dq and -df/dqdot of the contact forces, node by node (f = N n + F t):
    K = k n n^T - mu k tanh t n^T, C = c n n^T - mu c tanh t n^T + mu N (1 - tanh^2) / v_r
    t t^T where N > 0 (where the clip holds N at zero there is no force)."""
    nf = A.n_free
    for o in range(A.o_k.shape[0]):
        nx, ny = A.o_n[o, 0], A.o_n[o, 1]
        tx, ty = -ny, nx
        k, c, mu = A.o_k[o], A.o_d[o], A.o_mu[o]
        for m in range(A.o_ptr[o], A.o_ptr[o + 1]):
            i = A.o_node[m]
            d = gap(A, W, o, i)
            if d >= 0.0:
                continue
            N, _, _, _, th = contact_law(A, W, o, i, d)
            if N == 0.0:
                continue
            add_outer(K, band, nf, i, nx, ny, i, nx, ny, k)
            add_outer(K, band, nf, i, tx, ty, i, nx, ny, -mu * k * th)
            if want_c:
                add_outer(C, band, nf, i, nx, ny, i, nx, ny, c)
                add_outer(C, band, nf, i, tx, ty, i, nx, ny, -mu * c * th)
                add_outer(C, band, nf, i, tx, ty, i, tx, ty,
                          mu * N * (1.0 - th * th) / A.o_vr[o])


@jit_inner
def obstacle_gaps(A, W, out, k):
    """The gaps of every obstacle-node pair into out[k:], in the order of gap_names;
    returns the index after them."""
    for o in range(A.o_k.shape[0]):
        for m in range(A.o_ptr[o], A.o_ptr[o + 1]):
            out[k] = gap(A, W, o, A.o_node[m])
            k += 1
    return k


def gap_names(model):
    """``<obstacle>.gap.<beam>.node<k>`` per obstacle-node pair (k counted from the
    beam's start, the beam the first of the obstacle's to hold the node)."""
    return [f"{obstacle}.gap.{beam}.node{k}" for obstacle, beam, k in model.contact_pairs]
