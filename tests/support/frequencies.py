"""Natural frequencies: of the model (linearised by central differences of the compiled
accelerations and forces) and of Euler-Bernoulli beams (their frequency equations), for
the tests that compare the two."""
import numpy as np
import scipy.linalg
from scipy.optimize import brentq

from .models import Probe, from_dict, load

# roots beta L of the clamped-free and pinned-free (hinged-free) beam
BETA_L = {"clamp": [1.875104069, 4.694091133, 7.854757438],
          "free": [3.926602312, 7.068582745, 10.21017612]}
#: the unit beam of beam_on_ground and theory
EI, MASS, LENGTH = 1.0, 1.0, 1.0


def beam_on_ground(kind, elements, **discretisation):
    """The unit beam on a ``kind`` joint ("clamp" or "free": pinned) at the origin."""
    return from_dict({
        "name": f"{kind}_beam", "gravity": 0.0, **discretisation,
        "beams": {"b": {"length": LENGTH, "mass": MASS, "EI": EI, "EA": 1e6,
                        "elements": elements}},
        "joints": {"j": {"type": kind, "parent": "ground", "at": [0.0, 0.0], "child": "b.start"}},
    })


def theory(kind):
    """The unit beam's first three bending frequencies [rad/s]."""
    return np.array(BETA_L[kind]) ** 2 * np.sqrt(EI / (MASS * LENGTH ** 3))


def linear_frequencies(m):
    """Natural frequencies about the initial (equilibrium) state: omega^2 are the
    eigenvalues of -d(qdd)/dq (central differences of the compiled accelerations)."""
    p = Probe(m)
    q = p.q0
    D = np.empty((p.nq, p.nq))
    for i in range(p.nq):
        e = np.zeros(p.nq)
        e[i] = 1e-7
        D[:, i] = -(p.acceleration(q + e) - p.acceleration(q - e)) / 2e-7
    w2 = np.sort(np.linalg.eigvals(D).real)
    # the rigid-body modes: zero up to the differences' error, which grows with the
    # stiffest mode (a hub's free turn at 9.5e-3 rad/s under corotational, 16 elements)
    return np.sqrt(w2[w2 > 1e-11 * w2[-1]])


def model_frequencies(omega, elements=16, count=2, **overrides):
    """spin_up's beam at constant hub rate omega: its lowest frequencies about the relative
    equilibrium in the rotating frame (tests/physics/test_spinning.py says how)."""
    p = Probe(load("spin_up", **{"beam1.elements": elements}, **overrides))
    M = p.mass()
    n = p.nq
    J = np.kron(np.eye(n // 2), [[0.0, -1.0], [1.0, 0.0]])
    q = p.q0
    for _ in range(20):  # Newton on the relative equilibrium
        step = np.linalg.solve(p.stiffness(q) - omega ** 2 * M, p.force(q) + omega ** 2 * M @ q)
        q = q + step
        if np.max(np.abs(step)) < 1e-12:
            break
    K = p.stiffness(q) - omega ** 2 * M
    A = np.block([[np.zeros((n, n)), np.eye(n)],
                  [-np.linalg.solve(M, K), -np.linalg.solve(M, 2 * omega * M @ J)]])
    eigenvalues = scipy.linalg.eigvals(A)
    return np.sort(np.abs(eigenvalues.imag[eigenvalues.imag > 1e-6]))[:count]


def _roots(det, low, high, count):
    """The first ``count`` roots of det(beta) on [low, high], bracketed on a fine grid."""
    grid = np.linspace(low, high, 3000)
    d = [det(b) for b in grid]
    roots = [brentq(det, a, b) for a, b, da, db in zip(grid[:-1], grid[1:], d[:-1], d[1:])
             if np.sign(da) != np.sign(db)]
    return np.array(roots[:count])


def cantilever_frequencies(EI, rho_a, L, mass, inertia, count=3):
    """Clamped-free Euler-Bernoulli beam with a tip mass and rotary inertia: the roots of
    the determinant of w = A (cosh - cos) + B (sinh - sin) under the tip conditions
    EI w'' = J omega^2 w', EI w''' = -M omega^2 w."""
    def det(beta):
        w2 = beta ** 4 * EI / rho_a
        ch, sh, c, s = (f(beta * L) for f in (np.cosh, np.sinh, np.cos, np.sin))
        w = np.array([ch - c, sh - s])
        w1 = beta * np.array([sh + s, ch - c])
        w2d = beta ** 2 * np.array([ch + c, sh + s])
        w3 = beta ** 3 * np.array([sh - s, ch + c])
        return np.linalg.det(np.array([EI * w2d - inertia * w2 * w1, EI * w3 + mass * w2 * w]))

    return _roots(det, 0.1 / L, 15.0 / L, count) ** 2 * np.sqrt(EI / rho_a)


def hub_beam_frequencies(EI, rho_a, L, hub, count=3):
    """A beam clamped to a free hub of inertia J, free at its tip: the roots of the
    determinant of w = A cosh + B sinh + C cos + D sin under w(0) = 0,
    EI w''(0) = -J omega^2 w'(0), w''(L) = w'''(L) = 0 (the rigid mode omega = 0 aside)."""
    def det(beta):
        w2 = beta ** 4 * EI / rho_a
        ch, sh, c, s = (f(beta * L) for f in (np.cosh, np.sinh, np.cos, np.sin))
        rows = [[1.0, 0.0, 1.0, 0.0],
                [EI * beta ** 2 + 0.0, hub * w2 * beta, -EI * beta ** 2, hub * w2 * beta],
                [ch, sh, -c, -s],
                [sh, ch, s, -c]]
        return np.linalg.det(np.array(rows))

    return _roots(det, 0.2 / L, 15.0 / L, count) ** 2 * np.sqrt(EI / rho_a)


def elastic_joint_frequencies(EI, rho_a, L, stiffness, gear_ratio, rotor_inertia, count=3):
    """A beam pinned at its start to an elastic joint on the ground, free at its tip: a
    rotor of inertia J turning at theta, geared N:1 to the link through a spring k on the
    deflection theta / N - w'(0). With w = A cosh + B sinh + C cos + D sin and the motor
    amplitude T, the roots of the determinant of w(0) = 0, w''(L) = w'''(L) = 0, the motor
    (k / N^2 - J omega^2) T - k / N w'(0) = 0 and the root's moment EI w''(0) = -k (T / N -
    w'(0)) (the rigid mode omega = 0 aside). Eliminating T gives the hub condition of
    hub_beam_frequencies with the frequency-dependent inertia k N^2 J / (k - N^2 J omega^2);
    kept as a fifth unknown, the determinant has no pole."""
    def det(beta):
        w2 = beta ** 4 * EI / rho_a
        ch, sh, c, s = (f(beta * L) for f in (np.cosh, np.sinh, np.cos, np.sin))
        k, n = stiffness, gear_ratio
        rows = [[1.0, 0.0, 1.0, 0.0, 0.0],
                [0.0, -k / n * beta, 0.0, -k / n * beta, k / n ** 2 - rotor_inertia * w2],
                [EI * beta ** 2, -k * beta, -EI * beta ** 2, -k * beta, k / n],
                [ch, sh, -c, -s, 0.0],
                [sh, ch, s, -c, 0.0]]
        return np.linalg.det(np.array(rows))

    return _roots(det, 0.2 / L, 15.0 / L, count) ** 2 * np.sqrt(EI / rho_a)
