"""Generalized-alpha (Chung & Hulbert 1993, in the form of Arnold & Bruls 2007): implicit,
second order, unconditionally stable for linear problems, with controllable
high-frequency damping. For the stiff axial (and zig-zag) modes that make explicit
steps tiny: it takes steps 10x to 1000x the RK4 limit and damps what it cannot resolve.

For M qdd = f(q, qd, t) one step from t_n to t_n+1 = t_n + h solves for the
acceleration x = qdd_n+1 at the end of the step::

    (1 - alpha_m) a_n+1 + alpha_m a_n = (1 - alpha_f) x + alpha_f qdd_n
    q_n+1 = q_n + h qd_n + h^2 (1/2 - beta) a_n + h^2 beta a_n+1
    qd_n+1 = qd_n + h (1 - gamma) a_n + h gamma a_n+1
    M x = f(q_n+1, qd_n+1, t_n+1)

with a the pseudo-acceleration (Arnold & Bruls), and, from the spectral radius
rho_inf = ``solver.rho_inf`` at infinite frequency (rho_inf = 1: no numerical
damping, the trapezoidal rule; 0: asymptotic annihilation of the unresolved modes)::

    alpha_m = (2 rho_inf - 1) / (rho_inf + 1)   alpha_f = rho_inf / (rho_inf + 1)
    gamma = 1/2 + alpha_f - alpha_m             beta = (gamma + 1/2)^2 / 4

The force is taken at the ends of the step, so the input and dissipated powers
evaluate returns there integrate by the trapezoid, as in Verlet.

Newton's method on x: q_n+1 = q* + beta' x, qd_n+1 = qd* + gamma' x with
beta' = h^2 beta c, gamma' = h gamma c, c = (1 - alpha_f) / (1 - alpha_m), so the
iteration matrix is J = M + beta' K + gamma' C, K = -df/dq, C = -df/dqd, and the
residual M x - (f - M_fp a_p) = M (x - qdd(x)) is in newtons.

- K and C come from the analytic tangent of the compiled force (model.physics.tangent:
  the elastic, gravity, joint and damping forces in closed form; C only if the model
  has beam damping, damped spring joints or joint friction). The rotors' and bodies'
  inertial terms are left out of J (they vanish at rest). A Jacobian costs 1.6, 1.9,
  2.8, 3.5 force evaluations on two_link at 2, 4, 8, 16 elements per beam (22 for the
  coloured differences it replaces).
- The couplings between a beam's end nodes and its far nodes through the chord
  frame are left out of J: the elastic energy is invariant under rigid motions of
  the frame, so these entries are geometric (proportional to the stresses), below
  1e-6 of the entries kept (measured on two_link, tests/test_genalpha.py). They slow
  Newton's contraction by about that much, and never change the converged step.
- An elastic joint's motor angle (a coordinate after the nodes', with the constant
  inertia J_e) couples only to the nodes its link angle depends on, and no motor to
  another: it is condensed out of J (motor_schur: the nodes' block becomes its Schur
  complement, a rank-one update per joint inside the band), and its increment
  back-substituted after the nodes' solve (condensed_solve). Compiled only for a
  configuration with the feature ``elastic`` (model/physics/parts.py); the motors'
  accelerations count in the convergence test, not in the trust region (radians are no
  element lengths). On the elastic_joint scene's link: 2.0 to 2.6 iterations per step
  (tests/world/test_elastic_joints.py).
- J is symmetrised, stored in band form (free nodes are in reverse Cuthill-McKee
  order; the half bandwidth is 2 (node reach) + 1 degrees of freedom, the node reach
  that of the bending elements' slope stencils, the joints' end stencils and the
  mass matrix) and factorised by the banded LDL^T of model.physics.banded (no pivoting). J
  is reused across steps and segments and refactorised when the step changes by
  more than 1e-3. The Jacobian is rebuilt, at the current iterate, when convergence
  slows: a contraction rate above THETA_REBUILD, or SLOW_ITERATIONS increments with
  one matrix. That is necessary, not optional: the axial stiffness turns with the
  beams, so a frozen J diverges once they have rotated a few degrees. Since a
  Jacobian is cheap, the rate allowed is low: on two_link at 1 ms (2, 4, 8 elements,
  benchmarks/performance/genalpha_cost.py) a bound of 0.5 costs 3.6-3.8 iterations per step with
  10-21 Jacobians per 1000 steps, 0.1 costs 3.0-3.1 with 30-83, 0.03 costs 2.7 with
  50-118, 0.01 no fewer iterations than 0.03.
- Convergence is measured on the increment of the accelerations, the unknowns:
  the error left after an increment dx is estimated as theta / (1 - theta)
  |dx|_inf (theta the contraction rate; 1 for the first increment of a matrix) and
  must be below NEWTON_TOL times max(|qdd|_inf, |g|, 1 m/s2), with |dx|_inf itself
  below 100 times that. An error in the accelerations is what an error in the
  forces does, and it puts an energy error of ~ M v dx per unit time whatever the
  step (a tolerance on the positions, beta' dx, would let it grow as 1/h^2).
- A converged step whose correction beta' |x - predictor|_inf exceeds
  TRUST_REGION element lengths is rejected: at huge steps the implicit equations
  of stiff bars have spurious roots (bars folded over, energy out of nowhere)
  that Newton may find; the steps that follow the motion correct by less than
  0.05 element lengths even at 1000x the RK4 limit.
- Newton failure (MAX_ITERATIONS, a diverging iteration after MAX_JACOBIANS
  rebuilds, a singular J, a non-finite residual, the trust region) ends the
  segment with status NEWTON_FAILED, the state and the carried accelerations
  restored to the segment start; failure() says where and why, and the fix.

The pseudo-acceleration a is carried from segment to segment (restarting it with
a = qdd every segment would make the method first order and spoil the
high-frequency damping when a segment is one step). It is hidden integrator state:
get_state/set_state save it with the Jacobian, so that a restored simulation
continues bit-identically. It is used only if the state is still the one this
integrator left (anything else, e.g. set_initial_state, restarts from a = qdd).
A segment whose inputs continue the last one's (held inputs that did not change)
starts from the end of the last; otherwise qdd and the powers are evaluated afresh
at its start: a segment costs (0 or 1) + (Newton iterations) force evaluations,
and its Jacobian rebuilds.
"""
import math
from typing import NamedTuple

import numpy as np

from ...physics.banded import band_times_2, ldl_factor, ldl_solve
from ...physics.compiled import by_configuration, in_order, jit, jit_inline, jit_inner
from ...physics.elastic_joints import E_C, E_FC, E_FV, E_J
from ...physics.kernels import ELASTIC, SPRING, TORQUE, accelerations, part_updates, update_phi_ref
from ...physics.layout import dissipated, frame_angles, input_work, positions, velocities
from ..stability import SAFETY, damping_rate, joint_damping, limits, stable_step
from ..segment import C_N, C_NEXT, R_CARRY0, R_CARRY1, begin_chunk, chunk, end_chunk
from ...physics.tangent import Tangent, tangent, tangent_data
from .base import OK, Integrator

#: the Newton iteration of an implicit step did not converge (state left unchanged)
NEWTON_FAILED = 3

NEWTON_TOL = 1e-5        # acceleration error, relative to max(|qdd|_inf, |g|, 1 m/s2)
THETA_REBUILD = 0.03     # contraction rate above which the Jacobian is rebuilt (measured: above)
SLOW_ITERATIONS = 5      # increments with one matrix after which it is rebuilt
MAX_ITERATIONS = 15      # per step, all Jacobians included
MAX_JACOBIANS = 4        # Jacobians built per step at most
TRUST_REGION = 0.5       # largest correction beta' |x - predictor|, in element lengths
AUTO_FACTOR = 10.0       # dt = 0: this many times the explicit RK4 step (see automatic_step)
#: the damping's decay rate x the step up to which Newton converges. Measured on the
#: torque-driven arm of tests/torque_arm.py at 8 elements (its elbow friction near rest
#: decays at 8.5e5 1/s): converged at 17 and 25 (the automatic step: AUTO_FACTOR x
#: SAFETY x RK4's real bound 2.785), failed at 42 and 85
DAMPING_STEPS = 25.0

# failure kinds (G.counts[GC_FAILKIND]), for the message
FAIL_ITERATIONS, FAIL_DIVERGED, FAIL_SINGULAR, FAIL_NOT_FINITE, FAIL_FAR = 1, 2, 3, 4, 5
_KINDS = {FAIL_ITERATIONS: "had not converged after {it} iterations",
          FAIL_DIVERGED: "diverged after {it} iterations",
          FAIL_SINGULAR: "met a singular iteration matrix after {it} iterations",
          FAIL_NOT_FINITE: "produced a non-finite residual after {it} iterations",
          FAIL_FAR: "ended after {it} iterations on a spurious root that moves nodes "
                    "{far:.3g} element lengths away from the explicit prediction (more than "
                    "TRUST_REGION = {trust:g})"}

# Indices into the arrays of the Newton data (the compiled code takes arrays, not
# attributes), in small groups by array:
#: G.counts, cumulative since bind/reset: steps, Newton iterations, Jacobians built,
#: factorisations, force evaluations
GC_STEPS, GC_ITER, GC_JAC, GC_FACT, GC_EVAL = range(5)
#: G.counts, of the last segment: failure kind (FAIL_*), its iteration
GC_FAILKIND, GC_FAILIT = range(5, 7)
#: G.flags, what the carried state holds: a valid history, a Jacobian, its factors
GF_HIST, GF_JAC, GF_FACT = range(3)
#: G.hist rows, left at the end of the last segment: pseudo-acceleration a, qdd, q, qd
GH_A, GH_QDD, GH_Q, GH_V = range(4)
#: G.par, constants of the method and model: alpha_m, alpha_f, beta, gamma, Newton
#: tolerance, acceleration floor of the tolerance (|g|, 1 m/s2), shortest element
GP_AM, GP_AF, GP_BETA, GP_GAMMA, GP_TOL, GP_AFLOOR, GP_EMIN = range(7)
#: G.par, steps: the one J was formed for, the current segment's
GP_HS, GP_H = range(7, 9)
#: G.info, the last failure: time into the segment, residual, increment, tolerance,
#: largest correction (element lengths, also the largest since bind/reset), step
GI_TAU, GI_RES, GI_INC, GI_TOL, GI_FAR, GI_H = range(6)
#: G.seg, the last segment: its duration, the input and dissipated powers at its end
GS_DURATION, GS_PIN, GS_PDISS = range(3)
#: scratch vectors of the loop, rows of Work.stages (q-sized parts): predicted q, qd,
#: pseudo-acceleration; iterate x, increment, residual; a and qdd at the segment start
#: (restored on failure)
GV_QS, GV_VS, GV_ASTAR, GV_X, GV_DX, GV_RES, GV_ASAVE, GV_QDDSAVE = range(8)
STAGES = 8


def coefficients(rho_inf):
    """(alpha_m, alpha_f, beta, gamma) for spectral radius rho_inf at infinite frequency."""
    am = (2.0 * rho_inf - 1.0) / (rho_inf + 1.0)
    af = rho_inf / (rho_inf + 1.0)
    gamma = 0.5 + af - am
    return am, af, 0.25 * (gamma + 0.5) ** 2, gamma


class Newton(NamedTuple):
    """Data of the compiled loop besides the model (A) and the work arrays (W)."""
    tangent: Tangent        # scratch of the analytic tangent
    Mn: np.ndarray          # node mass matrix M_n (M = M_n (x) I2): lower band, as Mb
    Mb: np.ndarray          # M, K, C, J = L D L^T: lower bands, entry (i, j) at [i, i - j]
    Kb: np.ndarray
    Cb: np.ndarray
    Lb: np.ndarray
    d: np.ndarray
    w: np.ndarray           # (kb + 1) scratch of the factorisation
    hist: np.ndarray        # (4, nq): H_* rows
    useg: np.ndarray        # input coefficients of the last segment
    seg: np.ndarray         # S_*
    y0: np.ndarray          # state at the segment start (restored on failure)
    par: np.ndarray         # P_*
    info: np.ndarray        # I_*
    counts: np.ndarray      # C_*
    flags: np.ndarray       # F_*
    damped: bool
    motor_b: np.ndarray     # (tangent.j_node entries, 2): an elastic joint's motor column
    motor_j: np.ndarray     # of J at its angle's support nodes, and its diagonal entry


@jit_inline
def _scratch(W, row, nq):
    """Scratch vector ``row`` (V_*) of the loop, over all nq coordinates."""
    return positions(W.stages[row], nq)


@jit_inner
def _ensure_factor(A, G, h):
    """Make G.Lb, G.d the factors of J = M + beta' K + gamma' C for the step h; returns
    success. J is an iteration matrix: one formed for a step within 1e-3 of h (segments
    of one length differ in their last bits) is kept, and the factors are a function of
    (K, C, the step they were formed for) only, so a restored state refactorises them
    bit-identically. The band is the nodes' (the motor coordinates condensed out of it:
    condense_motors)."""
    nn = 2 * A.n_free
    hs = G.par[GP_HS]
    if G.flags[GF_FACT] == 1 and abs(h - hs) <= 1e-3 * h:
        return True
    if not abs(h - hs) <= 1e-3 * h:
        hs = h
    c = (1.0 - G.par[GP_AF]) / (1.0 - G.par[GP_AM])
    bp = hs * hs * G.par[GP_BETA] * c
    gp = hs * G.par[GP_GAMMA] * c
    kb1 = G.Lb.shape[1]
    for i in range(nn):
        for k in range(kb1):
            s = G.Mb[i, k] + bp * G.Kb[i, k]
            if G.damped:
                s += gp * G.Cb[i, k]
            G.Lb[i, k] = s
    G.counts[GC_FACT] += 1
    G.par[GP_HS] = hs
    condense_motors(A, G, bp, gp)
    ok = ldl_factor(G.Lb, G.d, G.w, nn)
    G.flags[GF_FACT] = 1 if ok else 0
    return ok


# -- the motor coordinates of elastic joints, condensed out of the nodes' band -----------
@by_configuration
def condense_motors(config):
    """The elastic joints' motor coordinates out of J (motor_schur), if the scene has any;
    (A, G, beta', gamma')."""
    return motor_schur if config.has("elastic") else in_order()


@by_configuration
def motor_residual(config):
    """The motors' residuals J_e (x_m - theta''(x)) (motor_defects), if any; (A, dx, res)."""
    return motor_defects if config.has("elastic") else in_order()


@by_configuration
def solve_increment(config):
    """dx <- J^-1 dx, from the factors of J (condensed_solve with elastic joints, else
    nodes_solve); (A, G, dx)."""
    return condensed_solve if config.has("elastic") else nodes_solve


@jit_inner
def motor_schur(A, G, bp, gp):
    """Condense each elastic joint's motor coordinate m out of J (in G.Lb, the nodes' M +
    beta' K + gamma' C). Its row and column, symmetrised as the nodes' block is, are
    b = beta' (K_nm + K_mn^T) / 2 + gamma' C_nm on the support of the joint's angle and
    J_mm = J_e + beta' K_mm + gamma' C_mm on the diagonal (model.physics.elastic_joints'
    tangent, T.motor_*); the motors do not couple to each other. The nodes' block becomes
    the Schur complement J_nn - b b^T / J_mm: a rank-one update on nodes that couple
    already (coupling: the joint's end stencils), inside the band."""
    T = G.tangent
    nf = A.n_free
    kb1 = G.Lb.shape[1]
    for e in range(A.e_joint.shape[0]):
        j = A.e_joint[e]
        jmm = A.e_par[e, E_J] + bp * T.motor_diag[e, 0]
        if G.damped:
            jmm += gp * T.motor_diag[e, 1]
        G.motor_j[e] = jmm
        for p in range(T.j_ptr[j], T.j_ptr[j + 1]):
            for axis in range(2):  # a fixed node's entries stay 0 (elastic_tangent)
                b = 0.5 * bp * (T.motor_nodes[p, 0, axis] + T.motor_nodes[p, 1, axis])
                if G.damped:
                    b += gp * T.motor_nodes[p, 2, axis]
                G.motor_b[p, axis] = b
        for p in range(T.j_ptr[j], T.j_ptr[j + 1]):
            i = T.j_node[p]
            for pp in range(T.j_ptr[j], T.j_ptr[j + 1]):
                jn = T.j_node[pp]
                if i >= nf or jn >= nf:
                    continue
                for ai in range(2):
                    r = 2 * i + ai
                    for aj in range(2):
                        c = 2 * jn + aj
                        if r >= c and r - c < kb1:
                            G.Lb[r, r - c] -= G.motor_b[p, ai] * G.motor_b[pp, aj] / jmm


@jit_inner
def motor_defects(A, dx, res):
    """The motors' rows of the residual: rotor inertia times the acceleration defect."""
    m0 = 2 * A.n_free  # the first motor coordinate
    for e in range(A.e_joint.shape[0]):
        res[m0 + e] = A.e_par[e, E_J] * dx[m0 + e]


@jit_inner
def condensed_solve(A, G, dx):
    """J dx' = dx with the motors condensed (motor_schur): the nodes' right side
    r_n - b r_m / J_mm, solved with the band's factors, then each motor's increment
    (r_m - b^T dx_n) / J_mm."""
    T = G.tangent
    nf = A.n_free
    m0 = 2 * nf
    for e in range(A.e_joint.shape[0]):
        j = A.e_joint[e]
        rm = dx[m0 + e] / G.motor_j[e]
        for p in range(T.j_ptr[j], T.j_ptr[j + 1]):
            i = T.j_node[p]
            if i < nf:
                dx[2 * i] -= G.motor_b[p, 0] * rm
                dx[2 * i + 1] -= G.motor_b[p, 1] * rm
    ldl_solve(G.Lb, G.d, dx, m0)
    for e in range(A.e_joint.shape[0]):
        j = A.e_joint[e]
        s = dx[m0 + e]
        for p in range(T.j_ptr[j], T.j_ptr[j + 1]):
            i = T.j_node[p]
            if i < nf:
                s -= G.motor_b[p, 0] * dx[2 * i] + G.motor_b[p, 1] * dx[2 * i + 1]
        dx[m0 + e] = s / G.motor_j[e]


@jit_inner
def nodes_solve(A, G, dx):
    ldl_solve(G.Lb, G.d, dx, 2 * A.n_free)


@jit_inner
def _fail(G, kind, it, tau, res, inc, tol):
    G.counts[GC_FAILKIND] = kind
    G.info[GI_H] = G.par[GP_H]
    G.counts[GC_FAILIT] = it
    G.info[GI_TAU] = tau
    G.info[GI_RES] = res
    G.info[GI_INC] = inc
    G.info[GI_TOL] = tol


# -- the loop: segment start, predictor, Newton iteration, segment end ------------------
@jit
def genalpha_loop(A, W, y, S, G):
    status = begin_chunk(A, W, y, S)
    if status != OK:
        return status
    first, last, h = chunk(S)
    u = S.u
    nq = A.n_q
    phi_ref = frame_angles(y, nq)
    q = positions(y, nq)
    v = velocities(y, nq)
    a = G.hist[GH_A]
    qdd = G.hist[GH_QDD]
    c = (1.0 - G.par[GP_AF]) / (1.0 - G.par[GP_AM])
    bp = h * h * G.par[GP_BETA] * c
    gp = h * G.par[GP_GAMMA] * c
    evals0 = G.counts[GC_EVAL]
    G.par[GP_H] = h
    if first == 0:
        p_in, p_diss = _start_segment(A, W, G, y, u, phi_ref)
    else:  # a later chunk: where the last one left off
        p_in, p_diss = S.rec[R_CARRY0], S.rec[R_CARRY1]
    done = first
    for step in range(first, last):
        tau1 = (step + 1) * h
        tol = _predict(W, G, h, q, v, a, qdd, nq)
        status, p_in1, p_diss1 = _newton(A, W, G, tau1, bp, gp, u, phi_ref, q, v, qdd, tol)
        if status != OK:
            break
        qs, vs, astar, x = (_scratch(W, GV_QS, nq), _scratch(W, GV_VS, nq),
                            _scratch(W, GV_ASTAR, nq), _scratch(W, GV_X, nq))
        for i in range(nq):
            q[i] = qs[i] + bp * x[i]
            v[i] = vs[i] + gp * x[i]
            a[i] = astar[i] + c * x[i]
            qdd[i] = x[i]
        y[input_work(nq)] += 0.5 * h * (p_in + p_in1)
        y[dissipated(nq)] += 0.5 * h * (p_diss + p_diss1)
        p_in, p_diss = p_in1, p_diss1
        update_phi_ref(A, W, q, phi_ref)
        part_updates(A, W, q, v, phi_ref, h, False)
        G.counts[GC_STEPS] += 1
        done = step + 1
    S.rec[R_CARRY0] = p_in
    S.rec[R_CARRY1] = p_diss
    S.cnt[C_NEXT] = last
    finished = status != OK or last == S.cnt[C_N]
    if status != OK:
        _restore_segment_start(W, G, y, nq)
    elif finished:
        _end_segment(G, y, u, S.cnt[C_N] * h, p_in, p_diss, nq)
    return end_chunk(A, W, y, S, status, finished, done - first, G.counts[GC_EVAL] - evals0)


@jit_inner
def _start_segment(A, W, G, y, u, phi_ref):
    """Save the segment start; qdd (and a, unless the carried one is valid) and the
    powers there: carried over if the segment continues the last one, else evaluated."""
    nq = A.n_q
    q = positions(y, nq)
    v = velocities(y, nq)
    a = G.hist[GH_A]
    qdd = G.hist[GH_QDD]
    for i in range(y.shape[0]):
        G.y0[i] = y[i]
    # the carried pseudo-acceleration is valid only at the state this loop left
    valid = G.flags[GF_HIST] == 1
    if valid:
        for i in range(nq):
            if q[i] != G.hist[GH_Q, i] or v[i] != G.hist[GH_V, i]:
                valid = False
                break
    if valid and _inputs_continue(u, G.useg, G.seg[GS_DURATION]):
        # continuing the last segment with the same inputs: its end is this start
        p_in, p_diss = G.seg[GS_PIN], G.seg[GS_PDISS]
    else:
        p_in, p_diss = accelerations(A, W, 0.0, q, v, u, phi_ref)
        G.counts[GC_EVAL] += 1
        for i in range(nq):
            qdd[i] = W.acc[i]
            if not valid:
                a[i] = W.acc[i]
    asave, qddsave = _scratch(W, GV_ASAVE, nq), _scratch(W, GV_QDDSAVE, nq)
    for i in range(nq):
        asave[i] = a[i]
        qddsave[i] = qdd[i]
    return p_in, p_diss


@jit_inner
def _predict(W, G, h, q, v, a, qdd, nq):
    """The explicit part of a step into GV_ASTAR, GV_QS, GV_VS, and the predictor (constant
    acceleration) into GV_X; returns the Newton tolerance of the step."""
    am, af, beta, gamma = G.par[GP_AM], G.par[GP_AF], G.par[GP_BETA], G.par[GP_GAMMA]
    qs, vs, astar, x = (_scratch(W, GV_QS, nq), _scratch(W, GV_VS, nq),
                        _scratch(W, GV_ASTAR, nq), _scratch(W, GV_X, nq))
    for i in range(nq):
        ast = (af * qdd[i] - am * a[i]) / (1.0 - am)
        astar[i] = ast
        qs[i] = q[i] + h * v[i] + h * h * ((0.5 - beta) * a[i] + beta * ast)
        vs[i] = v[i] + h * ((1.0 - gamma) * a[i] + gamma * ast)
        x[i] = qdd[i]
    xnorm = 0.0
    for i in range(nq):
        xnorm = max(xnorm, abs(qdd[i]))
    return G.par[GP_TOL] * max(xnorm, G.par[GP_AFLOOR])


@jit_inner
def _newton(A, W, G, tau1, bp, gp, u, phi_ref, q, v, qdd, tol):
    """Newton's method on the end-of-step acceleration x (GV_X, from the predictor), with
    q, v set from it at every iterate; returns (status, input and dissipated power at
    the converged iterate). A converged root beyond the trust region is a failure."""
    nf = A.n_free
    nq = A.n_q
    h = G.par[GP_H]
    qs, vs, x = _scratch(W, GV_QS, nq), _scratch(W, GV_VS, nq), _scratch(W, GV_X, nq)
    dx, res = _scratch(W, GV_DX, nq), _scratch(W, GV_RES, nq)
    status = OK
    rebuilds = 0  # Jacobians built in this step
    since = 0  # increments since the Jacobian was built (or the step began)
    it = 0
    prev = math.inf
    converged = False
    p_in1 = 0.0
    p_diss1 = 0.0
    rnorm = 0.0
    inc = 0.0
    while True:
        for i in range(nq):
            q[i] = qs[i] + bp * x[i]
            v[i] = vs[i] + gp * x[i]
        p_in1, p_diss1 = accelerations(A, W, tau1, q, v, u, phi_ref)
        G.counts[GC_EVAL] += 1
        for i in range(nq):
            dx[i] = x[i] - W.acc[i]
        band_times_2(G.Mn, dx, res, nf)  # residual M x - (f - M_fp a_p), in N
        motor_residual(A, dx, res)
        rnorm = 0.0
        for i in range(nq):
            rnorm = max(rnorm, abs(res[i]))
        if not math.isfinite(rnorm):
            _fail(G, FAIL_NOT_FINITE, it, tau1, rnorm, inc, tol)
            status = NEWTON_FAILED
            break
        built = False
        if G.flags[GF_JAC] == 0:
            _rebuild_jacobian(A, W, G)
            rebuilds += 1
            built = True
            since = 0
            prev = math.inf
        if not _ensure_factor(A, G, h):
            G.flags[GF_JAC] = 0
            if built or rebuilds >= MAX_JACOBIANS:
                _fail(G, FAIL_SINGULAR, it, tau1, rnorm, inc, tol)
                status = NEWTON_FAILED
                break
            continue  # a K from an earlier state, at a new step size: rebuild
        for i in range(nq):
            dx[i] = -res[i]
        solve_increment(A, G, dx)
        it += 1
        since += 1
        inc = 0.0
        for i in range(nq):
            x[i] += dx[i]
            inc = max(inc, abs(dx[i]))
        if not math.isfinite(inc):
            theta = math.inf
        elif since >= 2:
            theta = inc / prev  # contraction rate of this Jacobian
        else:
            theta = 0.5  # first increment with this matrix: the error taken as inc
        # the error left after this increment is about theta / (1 - theta) inc; the
        # increment itself must be small too (a big step after a huge one is no sign
        # of convergence, though its ratio theta is small)
        if theta < 1.0 and inc * theta <= tol * (1.0 - theta) and inc <= 100.0 * tol:
            converged = True
            break
        if it >= MAX_ITERATIONS:
            _fail(G, FAIL_ITERATIONS, it, tau1, rnorm, inc, tol)
            status = NEWTON_FAILED
            break
        if not math.isfinite(inc) or (since >= 2 and theta > THETA_REBUILD) or \
                since >= SLOW_ITERATIONS:
            if rebuilds < MAX_JACOBIANS:
                G.flags[GF_JAC] = 0  # rebuild at the next iterate
                if not math.isfinite(inc):
                    for i in range(nq):
                        x[i] = qdd[i]  # start over from the predictor
            elif theta >= 1.0:
                _fail(G, FAIL_DIVERGED, it, tau1, rnorm, inc, tol)
                status = NEWTON_FAILED
                break
        prev = inc
    G.counts[GC_ITER] += it
    if converged:
        far = _correction(G, x, qdd, bp, 2 * nf)
        if far > TRUST_REGION:
            _fail(G, FAIL_FAR, it, tau1, rnorm, inc, tol)
            G.info[GI_FAR] = far
            status = NEWTON_FAILED
    return status, p_in1, p_diss1


@jit_inner
def _rebuild_jacobian(A, W, G):
    """K (and C, if damped) at the current iterate, the tangent of the evaluation W
    holds there, in band form; the factors of J are then stale."""
    tangent(A, W, G.tangent, G.Kb, G.Cb, True, G.damped)
    G.counts[GC_JAC] += 1
    G.flags[GF_JAC] = 1
    G.flags[GF_FACT] = 0
    G.par[GP_HS] = G.par[GP_H]


@jit_inner
def _correction(G, x, qdd, bp, nn):
    """The implicit correction of a converged step, beta' |x - predictor|_inf over the
    nn node coordinates, in element lengths (also kept as the largest since bind/reset). A step that follows
    the motion corrects by a small fraction of an element: far more means a spurious
    root (bars folded over)."""
    far = 0.0
    for i in range(nn):
        far = max(far, abs(x[i] - qdd[i]))
    far *= bp / G.par[GP_EMIN]
    G.info[GI_FAR] = max(G.info[GI_FAR], far)
    return far


@jit_inner
def _restore_segment_start(W, G, y, nq):
    """After a failure: the state and the carried accelerations of the segment start."""
    for i in range(y.shape[0]):
        y[i] = G.y0[i]
    a, qdd = G.hist[GH_A], G.hist[GH_QDD]
    asave, qddsave = _scratch(W, GV_ASAVE, nq), _scratch(W, GV_QDDSAVE, nq)
    for i in range(nq):
        a[i] = asave[i]
        qdd[i] = qddsave[i]


@jit_inner
def _end_segment(G, y, u, duration, p_in, p_diss, nq):
    """Carry the end of a completed segment to the next: where it ended, its inputs, its
    duration and the powers at its end."""
    q, v = positions(y, nq), velocities(y, nq)
    for i in range(nq):
        G.hist[GH_Q, i] = q[i]
        G.hist[GH_V, i] = v[i]
    G.flags[GF_HIST] = 1
    for ch in range(u.shape[0]):
        for k in range(3):
            G.useg[ch, k] = u[ch, k]
    G.seg[GS_DURATION] = duration
    G.seg[GS_PIN] = p_in
    G.seg[GS_PDISS] = p_diss


@jit_inner
def _inputs_continue(u, uprev, duration):
    """True if every input channel starts this segment with the value, rate and
    acceleration the previous segment (coefficients uprev) ended with."""
    for ch in range(u.shape[0]):
        end = (uprev[ch, 0] + uprev[ch, 1] * duration +
               0.5 * uprev[ch, 2] * duration * duration)
        if u[ch, 0] != end or u[ch, 1] != uprev[ch, 1] + uprev[ch, 2] * duration or \
                u[ch, 2] != uprev[ch, 2]:
            return False
    return True


# -- sparsity (Python, once per model) ---------------------------------------------------
def coupling(A, mass_matrix):
    """Free-node adjacency (list of sets, each node included) of the iteration matrix:
    two free nodes couple when they share a bending element's slope stencils (up to 5
    nodes apart with the five-point stencils), an axial element, a torque/spring/elastic
    joint's (or an end stop's) end stencils or a mass-matrix entry."""
    nf = A.n_free
    adj = [{i} for i in range(nf)]

    def couple(nodes):
        nodes = [int(i) for i in set(nodes) if i < nf]
        for i in nodes:
            adj[i].update(nodes)

    def stencil(o, k):
        return [A.beam_nodes[o + int(i)] for i, cf in zip(A.st_idx[o + k], A.st_coef[o + k])
                if cf != 0.0] + [A.beam_nodes[o + k]]

    nb = A.beam_e.shape[0]
    for b in range(nb):
        o, e = int(A.beam_off[b]), int(A.beam_off[b + 1])
        for k in range(e - o - 1):
            couple(stencil(o, k) + stencil(o, k + 1))
    stops = set(A.s_joint.tolist())
    for j in range(A.j_kind.shape[0]):
        if A.j_kind[j] not in (TORQUE, SPRING, ELASTIC) and j not in stops:
            continue
        nodes = []
        for b, end in ((A.j_cb[j], A.j_ce[j]), (A.j_pb[j], A.j_pe[j])):
            if b < 0:
                continue
            o = int(A.beam_off[b])
            k = 0 if end == 0 else int(A.beam_off[b + 1]) - o - 1
            nodes += stencil(o, k)
        couple(nodes)
    Mc = mass_matrix[:nf][:, :nf].tocoo()
    for i, j in zip(Mc.row, Mc.col):
        adj[i].add(int(j))
        adj[j].add(int(i))
    return adj


def newton_data(model, rho_inf, u):
    """The Newton data of a model: band width, mass bands, tangent scratch, carried state
    (for the input coefficient array u of the simulation, whose shape the saved inputs
    take)."""
    A = model.arrays
    nf = A.n_free
    nq = 2 * nf  # the band's: the motor coordinates are condensed out of it
    adj = coupling(A, model.mass_matrix)
    node_band = max(abs(i - j) for i in range(nf) for j in adj[i])
    kb = 2 * node_band + 1
    Mc = model.mass_matrix[:nf][:, :nf].tocoo()
    Mb = np.zeros((nq, kb + 1))
    Mn = np.zeros((nf, node_band + 1))
    for i, j, val in zip(Mc.row, Mc.col, Mc.data):
        if i >= j:
            Mn[i, i - j] += val
            for a in range(2):
                Mb[2 * i + a, 2 * (i - j)] += val
    par = np.zeros(9)
    par[[GP_AM, GP_AF, GP_BETA, GP_GAMMA]] = coefficients(rho_inf)
    par[GP_TOL] = NEWTON_TOL
    par[GP_AFLOOR] = max(abs(A.gravity), 1.0)
    par[GP_EMIN] = float(np.min(A.beam_e))
    damped = bool(np.any(A.beam_damp > 0) or np.any((A.j_kind == SPRING) & (A.j_c > 0))
                  or np.any(A.j_fv > 0) or np.any(A.j_fc > 0) or np.any(A.s_c > 0)
                  or np.any(A.s_alpha > 0) or np.any(A.e_par[:, [E_C, E_FV, E_FC]] != 0.0))
    z = np.zeros
    T = tangent_data(model)
    return Newton(tangent=T, Mn=Mn, Mb=Mb, Kb=z((nq, kb + 1)), Cb=z((nq, kb + 1)), Lb=z((nq, kb + 1)),
                  d=z(nq), w=z(kb + 1), hist=z((4, A.n_q)), useg=np.zeros_like(u), seg=z(3),
                  y0=z(model.n_state), par=par, info=z(6),
                  counts=z(7, dtype=np.int64), flags=z(3, dtype=np.int64), damped=damped,
                  motor_b=z((T.j_node.shape[0], 2)), motor_j=z(A.e_joint.shape[0]))


class GenAlpha(Integrator):
    name = "genalpha"
    loop = genalpha_loop
    options = ("rho_inf",)
    stages = STAGES  # V_*
    #: typical (3-4 Newton iterations, Jacobian rebuilds amortised), for the work check
    #: before a segment; the loop counts the actual ones
    evaluations_per_step = 4
    evaluations_per_segment = 1  # 0 when a segment continues the last one's inputs
    stability_bound = math.inf
    real_stability_bound = math.inf

    def automatic_step(self, model, work, y):
        """dt = 0: AUTO_FACTOR = 10 times the automatic RK4 step (SAFETY x 2.83 / omega_max,
        or SAFETY x 2.785 / the fastest damping rate if shorter: model.stability), i.e.
        omega_max dt = 25, or the damping decaying DAMPING_STEPS times per step, as fast
        as Newton follows a smoothed Coulomb friction. omega_max is the axial or zig-zag mesh
        mode, which genalpha damps (rho_inf < 1) instead of resolving; modes below
        omega_max / 50 get omega dt < 0.5 (12 steps per period or more). 10x keeps
        Newton at 3-4 iterations and Jacobian rebuilds rare, and makes a run 5-8x
        cheaper than RK4 at its limit. On coarse meshes (4 elements) it under-resolves
        the bending modes (omega dt = 0.45 for two_link's first): there RK4 is cheap
        anyway, or give dt."""
        from .rk4 import RK4
        return AUTO_FACTOR * SAFETY * stable_step(RK4, *limits(model, work, y))

    def loop_data(self, model, work, y, u):
        self._G = newton_data(model, self.rho_inf, u)
        self.bandwidth = self._G.Kb.shape[1] - 1
        return (self._G,)

    # -- hidden state --------------------------------------------------------
    def reset(self):
        """Back to the state right after bind: no carried acceleration, no Jacobian."""
        G = self._G
        G.flags[:] = 0
        G.counts[:] = 0
        G.info[:] = 0.0
        G.par[GP_HS] = 0.0

    def get_state(self):
        G = self._G
        return (G.hist.copy(), G.useg.copy(), G.seg.copy(), tuple(int(f) for f in G.flags),
                G.Kb.copy(), G.Cb.copy(), float(G.par[GP_HS]))

    def undo(self):
        """The carried accelerations of the segment start (saved by _start_segment)."""
        G, W = self._G, self._work
        nq = G.hist.shape[1]
        G.hist[GH_A] = W.stages[GV_ASAVE, :nq]
        G.hist[GH_QDD] = W.stages[GV_QDDSAVE, :nq]

    def set_state(self, state):
        if state is None:
            self.reset()
            return
        hist, useg, seg, flags, Kb, Cb, hs = state
        G = self._G
        G.hist[:] = hist
        G.useg[:] = useg
        G.seg[:] = seg
        G.flags[:] = flags
        G.Kb[:] = Kb
        G.Cb[:] = Cb
        G.par[GP_HS] = hs
        G.flags[GF_FACT] = 0  # refactorise J from the restored K, C and step

    # -- work counts ---------------------------------------------------------
    @property
    def newton_iterations(self):
        return int(self._G.counts[GC_ITER])

    @property
    def jacobian_builds(self):
        return int(self._G.counts[GC_JAC])

    @property
    def factorizations(self):
        return int(self._G.counts[GC_FACT])

    @property
    def evaluations(self):
        """Force evaluations since bind/reset (Newton, Jacobians, segment starts)."""
        return int(self._G.counts[GC_EVAL])

    @property
    def steps_taken(self):
        return int(self._G.counts[GC_STEPS])

    # -- failure -------------------------------------------------------------
    def failure(self, status, start_time=None):
        """The message for a status other than OK; with ``start_time`` (the time at the
        start of the failed segment) it names the absolute time of the failed step."""
        if status != NEWTON_FAILED:
            return super().failure(status)
        G = self._G
        kind = _KINDS[int(G.counts[GC_FAILKIND])].format(
            it=int(G.counts[GC_FAILIT]), far=G.info[GI_FAR], trust=TRUST_REGION)
        tau = G.info[GI_TAU]
        when = f"{tau:.6g} s into the segment" if start_time is None else \
            f"t = {start_time + tau:.6g} s"
        h = G.info[GI_H]
        return (f"the Newton iteration of the implicit 'genalpha' step of {h:.4g} s ending at "
                f"{when} did not converge: it {kind} (residual {G.info[GI_RES]:.3g} N, last "
                f"increment of the accelerations {G.info[GI_INC]:.3g} m/s2, tolerance "
                f"{G.info[GI_TOL]:.3g} m/s2). The state is left at the start of the segment."
                f"{self._stiff_damping(h)} Fix: a smaller step: solver.dt (now "
                f"{self.dt:.4g} s) below {h:.4g} s, e.g. {h / 2:.3g} s")

    def _stiff_damping(self, h):
        """' The damping ...': why Newton fails where the damping decays more than
        DAMPING_STEPS times within a step h, else ''."""
        model, y = self._model, self._args[2]
        rate = damping_rate(model, self._work, y)
        if not rate * h > DAMPING_STEPS:
            return ""
        top = joint_damping(model, self._work, y)[:1]
        what = f"at joint {top[0][0]}, near rest a viscous {top[0][1]:.3g} N m s/rad on " \
               f"an inertia of {top[0][1] / top[0][2]:.3g} kg m2," if top else "of the beams"
        return (f" The damping {what} decays at {rate:.3g} 1/s: {rate * h:.3g} times per "
                f"step, where Newton converges up to about {DAMPING_STEPS:g} (a smoothed "
                f"Coulomb friction turns from that viscosity to a constant torque within "
                f"friction_rate); the automatic step (solver.dt = 0) stays below that, "
                f"{DAMPING_STEPS / rate:.3g} s here, and a rotor_inertia or a larger "
                f"friction_rate on the joint slows the decay.")

    @property
    def largest_correction(self):
        """Largest implicit correction of a step since bind/reset, beta' |x - predictor|_inf,
        in element lengths (a step fails above TRUST_REGION)."""
        return float(self._G.info[GI_FAR])

