"""Static large deflections of a clamped cantilever: the elastica as a boundary-value
problem (the reference), and the model's static equilibrium reached by a direct
solve of the same energy the dynamics use.

The elastica: a beam clamped horizontally at s = 0, loaded by its own weight q per
length (``heavy``) or by a tip force P, both downwards. With theta the tangent angle
and s the length along the unstretched beam, the moment EI theta' balances the load
W(s) beyond s, and the tension N = -W sin theta stretches the beam by N / EA:

    EI theta'' = (1 + N / EA) W cos theta,   W = q (L - s) (heavy) or P (tip force)

with theta(0) = 0 and theta'(L) = 0; x' = (1 + N / EA) cos theta, y' = (1 + N / EA)
sin theta from the root. In units of L the problem depends only on alpha = q L^3 / EI
(or P L^2 / EI) and on the compliance EI / (EA L^2): 0 (inextensible) by default. The
cantilever below has 1e-7; its stretch moves the tip by up to 1e-6 of the deflection
(tip force, alpha = 10), which an order of convergence measured beyond 32 elements
must include.
"""
import numpy as np
from scipy.integrate import solve_bvp

import model
from model.physics.kernels import evaluate

EI, L = 1.0, 1.0
#: the cantilever's axial stiffness: a compliance EI / (EA L^2) of 1e-7
EA = 1e7


def elastica(alpha, load="heavy", compliance=0.0):
    """Tip deflection (downwards, in units of L) and tip rotation [rad] of the elastica;
    ``compliance`` is EI / (EA L^2)."""
    def rhs(s, z, a):
        th, dth = z[0], z[1]
        weight = a * ((1.0 - s) if load == "heavy" else np.ones_like(s))
        stretch = 1.0 - compliance * weight * np.sin(th)
        return np.vstack([dth, stretch * weight * np.cos(th), stretch * np.cos(th),
                          stretch * np.sin(th)])

    def bc(za, zb):
        return np.array([za[0], zb[1], za[2], za[3]])

    s = np.linspace(0.0, 1.0, 201)
    # the small-deflection solution as the first guess, continued in the load
    z = np.zeros((4, s.size))
    z[2] = s
    for a in np.linspace(alpha / 8, alpha, 8):
        sol = solve_bvp(lambda t, y, a=a: rhs(t, y, a), bc, s, z, tol=1e-10, max_nodes=100000)
        assert sol.success, sol.message
        s, z = sol.x, sol.y
    return -z[3, -1], -z[0, -1]


def cantilever(elements, alpha, load="heavy", bending="exact"):
    """The cantilever scene (EI = 1, L = 1, practically inextensible), loaded with
    alpha = q L^3 / EI by its weight (heavy) or with alpha = P L^2 / EI at its tip."""
    gravity = alpha if load == "heavy" else 0.0  # mass 1 kg on 1 m: q = g
    return model.assemble(model.scene_from_dict({
        "name": "elastica", "gravity": gravity, "bending": bending,
        "beams": {"beam": {"length": L, "mass": 1.0, "EI": EI, "EA": EA, "elements": elements}},
        "joints": {"root": {"type": "clamp", "parent": "ground", "at": [0.0, 0.0],
                            "child": "beam.start", "angle0": 0.0}}}))


def static_tip(m, tip_force=0.0, ramp=8):
    """Static equilibrium of model m at rest: Newton on the compiled force (zero
    velocity), the load ramped from zero in ``ramp`` steps; the tip force is an extra
    load term (potential -P y_tip). Returns (tip deflection downwards, tip rotation
    downwards) from the model's outputs, and the number of Newton iterations; the
    largest chord-frame deflection |Y| / L, the largest angle of an end tangent to the
    chord and the flexural tip displacement are left in ``static_tip.chord``,
    ``static_tip.end_angle`` and ``static_tip.flex``."""
    sim = model.Simulation(m)
    A, W, u = m.arrays, sim.work, sim.u
    nf = A.n_free
    nq = 2 * nf
    tip = int(A.beam_nodes[-1])
    phi = sim.state[m.slice_phi].copy()
    v = np.zeros(nq)

    def force(q, arrays, p):
        evaluate(arrays, W, 0.0, q, v, u, phi, False)
        f = W.force[:nf].ravel().copy()
        f[2 * tip + 1] -= p
        return f

    q = sim.state[m.slice_q].copy()
    iterations = 0
    for k in range(1, ramp + 1):
        arrays = A._replace(gravity=A.gravity * k / ramp)
        p = tip_force * k / ramp
        for _ in range(50):
            f = force(q, arrays, p)
            K = np.empty((nq, nq))
            h = 1e-7
            for i in range(nq):
                dq = np.zeros(nq)
                dq[i] = h
                K[:, i] = (force(q + dq, arrays, p) - force(q - dq, arrays, p)) / (2 * h)
            step = np.linalg.solve(K, -f)
            q += step
            iterations += 1
            if np.max(np.abs(step)) < 1e-13:
                break
        else:
            raise RuntimeError("the static solve did not converge")
    sim.set_initial_state(q=q)
    static_tip.chord = np.max(np.abs(W.Y)) / L
    static_tip.end_angle = sim.max_end_angle
    static_tip.flex = sim.output("beam.flex.displacement")
    return -sim.output("beam.tip.y"), -sim.output("beam.flex.slope"), iterations
