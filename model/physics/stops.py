"""The force part ``stops``: end stops on the angles of revolute joints (free, torque,
spring, and any joint whose angle :func:`model.physics.kernels.joint_angle` gives).

A stop acts on the joint angle theta beyond a limit: with the penetration delta =
limit_min - theta below the lower limit (theta - limit_max above the upper) and its rate
delta', the stop pushes the angle back with the torque P(delta, delta') >= 0 (it never
pulls), from one of two laws (docs/method.md, End stops):

- linear: P = max(0, k delta + c delta') (``limit_stiffness``, ``limit_damping``);
- restitution (Hunt-Crossley): P = k delta max(0, 1 + alpha delta' / v0), with v0 the
  penetration rate recorded at contact onset and alpha = :func:`hunt_crossley_alpha` of
  the coefficient of restitution e (``limit_restitution``): a rigid link striking the
  stop then rebounds at exactly e v0 (the relation is derived in closed form for this
  law, and verified numerically there and in tests/world/test_stops.py).

The spring's potential 1/2 k delta^2 is elastic energy, the rest of the stop's power,
(P - k delta) delta' >= 0, is dissipated: a stop never creates energy.

The impact-rate record. Each stop keeps three numbers in the simulation's state, after
the frame angles phi_ref (model.physics.layout): v0 (0: none recorded), and the gap and
its rate after the last step. :func:`record_impacts` (the part's ``update``) runs after
each accepted integrator step: on a step that went from a positive gap into the stop it
locates the crossing inside the step (the quadratic through the gap and its rate at the
step's start and the gap at its end) and records the rate there; on a step out of the
stop it clears v0. Model Exchange calls it at its events (``at_event``: the state is at
the crossing, its rate is the impact rate; the master's state there lies on either side
of the root, so a gap within EVENT_GAP of zero is the crossing: moving in, the rate is
recorded, else the record is cleared). Until a v0 is recorded (within the step of
the onset, or where no record is kept: the analysis tools' frames) the restitution law
is its spring alone. Being part of the state vector the record is saved, restored and
undone with it.

Cost out of reach: the joint angle is the sum of angles pass 1 of the evaluation has
computed already, so a stop out of reach is two comparisons per evaluation; the record
after a step takes the end tangents' angles to their chords by ``turn`` (no atan2 on
the usual small angles).
"""
import math

import numpy as np

from .compiled import jit_inner
from .kernels import add_end_moment, joint_angle, turn, wrap
from .tangent import angle_stiffness

#: entries per stop in the state's records: v0, the gap and its rate after the last step
RECORD = 3
#: the gap at a Model Exchange event that counts as the crossing, relative to the angle's
#: magnitude (+ pi): the master's event state lies on either side of the root, its gap
#: within a few ulps of zero (FMPy's CVODE: +-2e-16 rad), recomputed here from the state
#: along another path (joint_angle_at) than the indicator's; 64 ulps
EVENT_GAP = 64.0 * np.finfo(np.float64).eps
#: the limit of a side without a stop [rad]: finite (the assembled arrays are), and never
#: reached
NO_LIMIT = 1e300


def hunt_crossley_alpha(e):
    """alpha(e) of the restitution law P = k delta (1 + alpha delta' / v0): for a rigid
    body, m delta'' = -P, the energy integral in the phase plane, (v - ln(1 + alpha v) /
    alpha) / alpha + delta^2 / 2 = const with v = delta' / v0 (in units where k = m = 1),
    from v = 1 at delta = 0 to v = -e at delta = 0, gives ln((1 + alpha) / (1 - alpha e))
    = alpha (1 + e) (cf. Gonthier et al. 2004), whose root in (0, 1/e) is alpha.
    (1 + alpha v stays positive on the way back: the law never pulls on a rigid body.)"""
    from scipy.optimize import brentq
    if e >= 1.0:
        return 0.0

    def residual(a):
        return math.log1p(a) - math.log1p(-a * e) - a * (1.0 + e)
    return brentq(residual, 1e-12, (1.0 - 1e-12) / e, xtol=1e-15, rtol=1e-15)


def stop_arrays(joints):
    """Per stop (a joint with a limit): its joint, limits (NO_LIMIT where none), stiffness,
    damping and restitution coefficient alpha (0: the linear law)."""
    stops = [(k, j) for k, j in enumerate(joints) if j.stop]

    def f64(values):
        return np.array(values, dtype=np.float64)
    return dict(
        s_joint=np.array([k for k, _ in stops], dtype=np.int64),
        s_min=f64([-NO_LIMIT if j.limit_min is None else j.limit_min for _, j in stops]),
        s_max=f64([NO_LIMIT if j.limit_max is None else j.limit_max for _, j in stops]),
        s_k=f64([j.limit_stiffness for _, j in stops]),
        s_c=f64([j.limit_damping or 0.0 for _, j in stops]),
        s_alpha=f64([0.0 if j.limit_restitution is None else
                     hunt_crossley_alpha(j.limit_restitution) for _, j in stops]))


def initial_records(model):
    """The records at t = 0: no impact, the gaps and rates at the joints' angle0, at rest."""
    A = model.arrays
    records = np.zeros(RECORD * A.s_joint.shape[0])
    for s, j in enumerate(A.s_joint):
        angle = float(A.j_angle0[j])
        records[RECORD * s + 1] = min(angle - A.s_min[s], A.s_max[s] - angle)
    return records


def gap_names(model):
    """The name of each stop's gap (event indicator), in the order of :func:`stop_gaps`."""
    return [f"{model.joint_names[j]}.limit.gap" for j in model.arrays.s_joint]


# -- the law ------------------------------------------------------------------------------
@jit_inner
def penetration(A, s, angle, rate):
    """(delta, delta', the sign of the stop's torque on the joint angle) beyond the stop's
    nearer limit; delta <= 0 inside the limits."""
    if angle < A.s_min[s]:
        return A.s_min[s] - angle, -rate, 1.0
    if angle > A.s_max[s]:
        return angle - A.s_max[s], rate, -1.0
    return 0.0, 0.0, 0.0


@jit_inner
def stop_law(A, W, s, delta, delta_rate):
    """(P, dP/d delta, dP/d delta', dissipated power) of stop s at penetration delta > 0
    with rate delta'."""
    k = A.s_k[s]
    alpha, v0 = A.s_alpha[s], W.s_v0[s]
    if alpha > 0.0 and v0 > 0.0:
        f = 1.0 + alpha * delta_rate / v0
        if f <= 0.0:
            return 0.0, 0.0, 0.0, -k * delta * delta_rate
        return k * delta * f, k * f, k * delta * alpha / v0, k * delta * (f - 1.0) * delta_rate
    c = A.s_c[s]
    P = k * delta + c * delta_rate
    if P <= 0.0:
        return 0.0, 0.0, 0.0, -k * delta * delta_rate
    return P, k, c, c * delta_rate * delta_rate


# -- the part: force, energy, tangent ----------------------------------------------------------
@jit_inner
def stop_forces(A, W, tau, u):
    """The force part ``stops``: each stop's torque on its joint angle (W.s_torque, the
    output <joint>.limit.torque); returns (input power 0, dissipated power)."""
    p_diss = 0.0
    for s in range(A.s_joint.shape[0]):
        j = A.s_joint[s]
        angle, rate = joint_angle(A, W, j)
        delta, delta_rate, sign = penetration(A, s, angle, rate)
        if delta <= 0.0:
            W.s_torque[s] = 0.0
            continue
        P, _, _, diss = stop_law(A, W, s, delta, delta_rate)
        torque = sign * P
        p_diss += diss
        W.s_torque[s] = torque
        add_end_moment(A, W, A.j_cb[j], A.j_ce[j], -torque)
        if A.j_pb[j] >= 0:
            add_end_moment(A, W, A.j_pb[j], A.j_pe[j], torque)
    return 0.0, p_diss


@jit_inner
def stop_energy(A, W, energy):
    """The stops' springs, 1/2 k delta^2 each, added to ``energy``."""
    for s in range(A.s_joint.shape[0]):
        angle, rate = joint_angle(A, W, A.s_joint[s])
        delta = penetration(A, s, angle, rate)[0]
        if delta > 0.0:
            energy += 0.5 * A.s_k[s] * delta * delta
    return energy


@jit_inner
def stop_tangent(A, W, T, K, C, band, want_c):
    """An engaged stop's torque tau(theta, theta') on the joint angle: -d tau / d theta =
    dP/d delta and -d tau / d theta' = dP/d delta' on both sides (angle_stiffness), the
    torque onto the end tangents' moments (T.moment)."""
    for s in range(A.s_joint.shape[0]):
        j = A.s_joint[s]
        angle, rate = joint_angle(A, W, j)
        delta, delta_rate, sign = penetration(A, s, angle, rate)
        if delta <= 0.0:
            continue
        P, stiff, slope, _ = stop_law(A, W, s, delta, delta_rate)
        torque = sign * P
        T.moment[A.j_cb[j], A.j_ce[j]] -= torque
        if A.j_pb[j] >= 0:
            T.moment[A.j_pb[j], A.j_pe[j]] += torque
        if stiff != 0.0 or slope != 0.0:
            angle_stiffness(A, W, T, K, C, band, want_c, j, stiff, slope)


@jit_inner
def stop_gaps(A, W, out, k):
    """Each stop's signed gap to its nearer limit (positive inside the limits, zero at
    contact) into out[k:], at the evaluation W holds; returns the next index."""
    for s in range(A.s_joint.shape[0]):
        angle = joint_angle(A, W, A.s_joint[s])[0]
        out[k + s] = min(angle - A.s_min[s], A.s_max[s] - angle)
    return k + A.s_joint.shape[0]


@jit_inner
def copy_records(A, W, phi_ref):
    """The recorded impact rates v0 of the state (after the frame angles in phi_ref) into
    W.s_v0 for the evaluation; none (0) where the frames come without records."""
    nb = A.beam_e.shape[0]
    for s in range(A.s_joint.shape[0]):
        r = nb + RECORD * s
        W.s_v0[s] = phi_ref[r] if r < phi_ref.shape[0] else 0.0


# -- the record ----------------------------------------------------------------------------------
@jit_inner
def node_position(A, W, q, v, i):
    """Position and velocity of node i: the state's for a free node, else the
    prescription of the last evaluation."""
    if i < A.n_free:
        return q[2 * i], q[2 * i + 1], v[2 * i], v[2 * i + 1]
    return W.x[i, 0], W.x[i, 1], W.v[i, 0], W.v[i, 1]


@jit_inner
def direction_at(A, W, q, v, phi_ref, b, end, offset):
    """The tangent direction of beam b at an end and its rate at the state (q, v), as
    kernels.end_direction gives them after an evaluation there: the chord angle phi_ref[b]
    (just updated) plus the tangent d = sum_m c_m p_m's angle to the chord."""
    j = A.beam_clamp[b, end]
    if j >= 0:
        return phi_ref[b] + wrap(W.psi[j] - math.pi * end - phi_ref[b]) + offset, W.psid[j]
    o = A.beam_off[b]
    last = A.beam_off[b + 1] - 1
    x0, y0, _, _ = node_position(A, W, q, v, A.beam_nodes[o])
    x1, y1, _, _ = node_position(A, W, q, v, A.beam_nodes[last])
    cx, cy = x1 - x0, y1 - y0
    kk = o if end == 0 else last
    dx, dy, ddx, ddy = 0.0, 0.0, 0.0, 0.0
    for m in range(A.st_idx.shape[1]):
        c = A.st_coef[kk, m]
        px, py, vx, vy = node_position(A, W, q, v, A.beam_nodes[o + A.st_idx[kk, m]])
        dx += c * px
        dy += c * py
        ddx += c * vx
        ddy += c * vy
    angle = phi_ref[b] + turn(cx * dy - cy * dx, cx * dx + cy * dy) + offset
    return angle, (dx * ddy - dy * ddx) / (dx * dx + dy * dy)


@jit_inner
def joint_angle_at(A, W, q, v, phi_ref, j):
    """kernels.joint_angle at the state (q, v) without an evaluation there."""
    angle, rate = direction_at(A, W, q, v, phi_ref, A.j_cb[j], A.j_ce[j], math.pi * A.j_ce[j])
    pb = A.j_pb[j]
    if pb >= 0:
        pangle, prate = direction_at(A, W, q, v, phi_ref, pb, A.j_pe[j],
                                     math.pi * (1 - A.j_pe[j]))
        angle -= pangle
        rate -= prate
    else:
        angle -= A.j_ref[j]
    return angle + A.j_offset[j], rate


@jit_inner
def crossing_rate(g0, r0, g1, h):
    """The gap's rate where it crosses zero in a step of h from gap g0 > 0 with rate r0 to
    g1 < 0: on the quadratic g0 + r0 t + c t^2 through them (the stop acts only after the
    crossing, so the rate at the step's end, which it has changed, is not used)."""
    c = (g1 - g0 - r0 * h) / (h * h)
    if c == 0.0:
        return r0
    disc = r0 * r0 - 4.0 * c * g0
    if disc < 0.0:
        return r0
    root = math.sqrt(disc)
    # the first root in (0, h], in the form without cancellation
    t = 2.0 * g0 / (-r0 + root) if r0 < 0.0 else (-r0 - root) / (2.0 * c)
    if not 0.0 < t <= h:
        t = (g0 * h) / (g0 - g1)
    return r0 + 2.0 * c * t


@jit_inner
def record_impacts(A, W, q, v, phi_ref, h, at_event):
    """The part's ``update``: after an accepted step of h to the state (q, v) (phi_ref just
    updated, the prescribed nodes where the step's last evaluation put them), or at a
    Model Exchange event (``at_event``), each stop's record: the impact rate v0 when
    the stop is first penetrated, none again once it is left; then the gap and its rate."""
    nb = A.beam_e.shape[0]
    for s in range(A.s_joint.shape[0]):
        r = nb + RECORD * s
        if r + RECORD > phi_ref.shape[0]:
            return  # frames without records
        angle, rate = joint_angle_at(A, W, q, v, phi_ref, A.s_joint[s])
        lower = angle - A.s_min[s]
        upper = A.s_max[s] - angle
        gap, gap_rate = (lower, rate) if lower < upper else (upper, -rate)
        g0, r0 = phi_ref[r + 1], phi_ref[r + 2]
        if at_event and abs(gap) <= EVENT_GAP * (abs(angle) + math.pi):
            # at the crossing, on either side of it: the rate moving in is the impact rate
            phi_ref[r] = -gap_rate if gap_rate < 0.0 else 0.0
        elif gap >= 0.0:
            phi_ref[r] = 0.0
        elif phi_ref[r] == 0.0 or g0 >= 0.0:
            impact = -gap_rate
            if g0 > 0.0 and not at_event:
                impact = -crossing_rate(g0, r0, gap, h)
            phi_ref[r] = impact if impact > 0.0 else max(-gap_rate, 0.0)
        phi_ref[r + 1] = gap
        phi_ref[r + 2] = gap_rate
