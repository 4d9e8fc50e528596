"""Small vibrations of the spinning beam (spin_up scene at constant hub rate Omega):
the in-plane bending frequency rises with Omega (geometric stiffening beats the
centrifugal softening).

The model's frequencies come from linearising it about its relative equilibrium
in the rotating frame: the node positions q_bar with f(q_bar) + Omega^2 M q_bar = 0
(the elastic force is rotation-covariant and M is isotropic), then
M xi'' + 2 Omega M J xi' + (K - Omega^2 M) xi = 0, J the 90 degree rotation, K the
tangent stiffness at q_bar (central differences of the compiled force).

Two references. Southwell's formula omega^2 = omega_0^2 + 0.193 Omega^2 (in-plane,
zero hub radius) comes from the non-rotating mode shape and is good at low speed
only. An independent Galerkin solution of the rotating-beam equation
EI w'''' - (T w')' - rho A Omega^2 w = -rho A w_tt, T = rho A Omega^2 (L^2 - x^2)/2,
on six cantilever modes, is good at all speeds (it leaves out the Coriolis
coupling with the axial motion, which is small for EA/EI = 2000).

Measured, 16 elements, first frequency: against Galerkin -0.03 % (2 rad/s),
-0.10 % (4), -0.20 % (6), -0.52 % (10); Southwell itself is +0.05, +0.65, +2.4,
+9.6 % off the Galerkin values there.
"""
import numpy as np
import pytest
import scipy.linalg
from numpy.polynomial.legendre import leggauss

from support.frequencies import model_frequencies

L, RHO_A, EI = 10.0, 1.2, 1.4e4  # the spin_up beam
CANTILEVER_ROOTS = [1.875104069, 4.694091133, 7.854757438, 10.99554073, 14.13716839,
                    17.27875953]


def galerkin_frequencies(omega, count=2):
    x, w = leggauss(200)
    x, w = (x + 1) * L / 2, w * L / 2
    phi, d1, d2 = [], [], []
    for r in CANTILEVER_ROOTS:
        b = r / L
        s = (np.cosh(r) + np.cos(r)) / (np.sinh(r) + np.sin(r))
        phi.append(np.cosh(b * x) - np.cos(b * x) - s * (np.sinh(b * x) - np.sin(b * x)))
        d1.append(b * (np.sinh(b * x) + np.sin(b * x) - s * (np.cosh(b * x) - np.cos(b * x))))
        d2.append(b * b * (np.cosh(b * x) + np.cos(b * x) - s * (np.sinh(b * x) + np.sin(b * x))))
    P, D1, D2 = map(np.array, (phi, d1, d2))
    tension = RHO_A * omega ** 2 * (L ** 2 - x ** 2) / 2
    K = (EI * D2 * w) @ D2.T + (tension * D1 * w) @ D1.T - RHO_A * omega ** 2 * (P * w) @ P.T
    M = RHO_A * (P * w) @ P.T
    return np.sqrt(scipy.linalg.eigh(K, M, eigvals_only=True)[:count])


def southwell(omega):
    omega0 = CANTILEVER_ROOTS[0] ** 2 * np.sqrt(EI / (RHO_A * L ** 4))
    return np.sqrt(omega0 ** 2 + 0.193 * omega ** 2)


@pytest.mark.parametrize("omega", [0.0, 2.0, 4.0, 6.0, 10.0])
def test_spinning_frequencies_match_the_rotating_beam_equation(omega):
    model_w, reference = model_frequencies(omega), galerkin_frequencies(omega)
    assert model_w == pytest.approx(reference, rel=0.01)
    assert model_w[0] > galerkin_frequencies(0.0)[0] or omega == 0.0  # stiffening


@pytest.mark.parametrize("omega", [2.0, 4.0])
def test_spinning_frequency_follows_southwell_at_low_speed(omega):
    assert model_frequencies(omega)[0] == pytest.approx(southwell(omega), rel=0.02)
