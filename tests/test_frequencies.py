"""Small vibrations: natural frequencies of the linearised model (tangent stiffness
by central differences of the compiled force, the constant mass matrix) converge
to Euler-Bernoulli theory, at second order (the three-point slope stencils)."""
import numpy as np
import pytest
import scipy.linalg

from conftest import Probe, from_dict

# roots beta L of the clamped-free and pinned-free (hinged-free) beam
BETA_L = {"clamp": [1.875104069, 4.694091133, 7.854757438],
          "free": [3.926602312, 7.068582745, 10.21017612]}
EI, MASS, LENGTH = 1.0, 1.0, 1.0


def beam_on_ground(kind, elements):
    return from_dict({
        "name": f"{kind}_beam", "gravity": 0.0,
        "beams": {"b": {"length": LENGTH, "mass": MASS, "EI": EI, "EA": 1e6,
                        "elements": elements}},
        "joints": {"j": {"type": kind, "parent": "ground", "at": [0.0, 0.0], "child": "b.start"}},
    })


def bending_frequencies(m, count=3):
    """Lowest bending frequencies [rad/s] (modes mostly transverse to the beam on X)."""
    p = Probe(m)
    K = p.stiffness(p.q0)
    w2, modes = scipy.linalg.eigh(K, p.mass())
    transverse = np.sum(modes[1::2] ** 2, axis=0) > np.sum(modes[0::2] ** 2, axis=0)
    w = np.sqrt(np.clip(w2[transverse], 0, None))
    # drop the pinned beam's rigid rotation (zero up to the differencing noise)
    return w[w > 0.1 * np.sqrt(EI / (MASS * LENGTH ** 3))][:count]


def theory(kind):
    return np.array(BETA_L[kind]) ** 2 * np.sqrt(EI / (MASS * LENGTH ** 3))


@pytest.mark.parametrize("kind", ["clamp", "free"])
def test_frequencies_converge_at_second_order(kind):
    errors = {n: bending_frequencies(beam_on_ground(kind, n)) / theory(kind) - 1
              for n in (8, 16, 32, 64)}
    assert abs(errors[16][0]) < 0.015
    assert np.all(np.abs(errors[64]) < 0.015)
    order = np.log2(np.abs(errors[32][0] / errors[64][0]))
    assert 1.7 < order < 2.3
