"""Small vibrations: natural frequencies of the linearised model (tangent stiffness
by central differences of the compiled force, the constant mass matrix) converge
to Euler-Bernoulli theory: at second order with the paper's discretisation
(three-point slopes, linear-interpolation mass), at about fifth order with the
default one (five-point slopes, Hermite-consistent mass).

Measured, first three modes, error in % (python tests/test_frequencies.py):
paper, pinned-free: 4.17 14.1 27.0 (8 elements), 1.10 3.97 8.36 (16), 0.070 0.26 0.57 (64)
default, pinned-free: 0.025 0.36 1.66 (8), 0.0006 0.011 0.070 (16)"""
import numpy as np
import pytest
import scipy.linalg

from support.frequencies import EI, LENGTH, MASS, beam_on_ground, theory
from support.models import Probe



PAPER = {"bending": "paper", "mass_matrix": "consistent"}


def bending_frequencies(m, count=3):
    """Lowest bending frequencies [rad/s] (modes mostly transverse to the beam on X)."""
    p = Probe(m)
    K = p.stiffness(p.q0)
    w2, modes = scipy.linalg.eigh(K, p.mass())
    transverse = np.sum(modes[1::2] ** 2, axis=0) > np.sum(modes[0::2] ** 2, axis=0)
    w = np.sqrt(np.clip(w2[transverse], 0, None))
    # drop the pinned beam's rigid rotation (zero up to the differencing noise)
    return w[w > 0.1 * np.sqrt(EI / (MASS * LENGTH ** 3))][:count]


def errors(kind, elements, **discretisation):
    return {n: bending_frequencies(beam_on_ground(kind, n, **discretisation)) / theory(kind) - 1
            for n in elements}


@pytest.mark.parametrize("kind", ["clamp", "free"])
def test_paper_discretisation_converges_at_second_order(kind):
    err = errors(kind, (16, 32, 64), **PAPER)
    assert abs(err[16][0]) < 0.015
    assert np.all(np.abs(err[64]) < 0.015)
    order = np.log2(np.abs(err[32][0] / err[64][0]))
    assert 1.7 < order < 2.3  # measured 1.93 (clamped), 1.99 (pinned)


@pytest.mark.parametrize("kind", ["clamp", "free"])
def test_default_discretisation_converges_fast(kind):
    err = errors(kind, (8, 16))
    assert np.all(np.abs(err[16]) < 1e-3)
    # the second mode: the first one of the clamped beam is already at the
    # differenced stiffness's noise (~1e-6) at 16 elements
    assert np.log2(np.abs(err[8][1] / err[16][1])) > 3.5  # measured 5.5, 5.0


@pytest.mark.parametrize("kind", ["clamp", "free"])
def test_corotational_measure_has_the_default_frequencies(kind):
    """Linearised about the straight beam, each element's chord frame is the beam's: the
    corotational stiffness is the default's, and so are its frequencies and their order
    (measured within 4.6e-7 of the default's errors, the differenced stiffness's noise)."""
    default = errors(kind, (8, 16))
    corotational = errors(kind, (8, 16), bending="corotational")
    for n in (8, 16):
        assert np.allclose(corotational[n], default[n], atol=1e-6)
    assert np.log2(np.abs(corotational[8][1] / corotational[16][1])) > 3.5


if __name__ == "__main__":
    for name, disc in (("paper", PAPER), ("default", {})):
        for kind in ("clamp", "free"):
            for n, e in errors(kind, (4, 8, 16, 32, 64), **disc).items():
                print(f"{name:8s} {kind:6s} {n:3d} elements: error % {np.round(100 * e, 4)}")
