"""The axial strain measure: the true element lengths ("stretch", the default)
against the paper's projection on the chord ("chord")."""
import numpy as np
import pytest
import scipy.linalg

from support.models import Probe, from_dict
from support.reference_numpy import beam_energy

EI, EA, MASS, LENGTH = 1e3, 2.5e6, 5.0, 1.0  # the two_link beams


def pinned(axial, elements, both_ends=False):
    joints = {"a": {"type": "free", "parent": "ground", "at": [0.0, 0.0], "child": "b.start"}}
    if both_ends:
        joints["c"] = {"type": "free", "parent": "ground", "at": [LENGTH, 0.0], "child": "b.end"}
    # the axial measures of the chord-frame bending, where "stretch" takes the nodes'
    # distances (corotational, the default, stretches the Hermite cubics' arcs instead)
    return from_dict({"name": "pinned", "gravity": 0.0, "axial": axial, "bending": "five_point",
                      "beams": {"b": {"length": LENGTH, "mass": MASS, "EI": EI, "EA": EA,
                                      "elements": elements}},
                      "joints": joints})


def inextensible_arc(elements, radius):
    """Nodes on a circle, consecutive nodes exactly one element length apart."""
    e = LENGTH / elements
    step = 2 * np.arcsin(e / (2 * radius))
    k = np.arange(elements + 1) * step
    return np.column_stack([radius * np.sin(k), radius * (1 - np.cos(k))])


def free_coordinates(m, positions):
    """q of a one-beam model whose nodes (start to end) are at ``positions``."""
    q = np.zeros((m.arrays.n_free, 2))
    for local, node in enumerate(m.topology.beam_nodes[0]):
        if node < m.arrays.n_free:
            q[node] = positions[local]
    return q.ravel()


def test_arc_axial_energy():
    """A bent but unstretched beam has no axial energy with "stretch"; the paper's
    chord projection sees the foreshortening as compression, with more energy than
    the bending itself."""
    elements, radius = 16, 2.0
    arc = inextensible_arc(elements, radius)
    energies = {}
    for axial in ("stretch", "chord"):
        m = pinned(axial, elements)
        energies[axial] = Probe(m).energy(free_coordinates(m, arc))
    bending = beam_energy(arc, LENGTH, 0.0, EI)  # EA = 0: bending only
    # EI/2 int kappa^2; the chord-frame bending of a 0.5 rad arc is 2 % low
    assert bending == pytest.approx(EI * LENGTH / (2 * radius ** 2), rel=0.03)
    assert energies["stretch"] == pytest.approx(bending, rel=1e-9)
    assert energies["chord"] - bending > bending


def transverse_frequencies(m, stretch_to=None, count=2):
    """Lowest transverse frequencies of a pinned-pinned beam; ``stretch_to`` moves the
    second pin to that X (a pre-tension), the beam stretched uniformly between."""
    A = m.arrays
    x_fixed = A.x_fixed.copy()
    p = Probe(m)
    q = p.q0.reshape(-1, 2).copy()
    if stretch_to is not None:
        end = m.topology.beam_nodes[0][-1]
        x_fixed[end, 0] = stretch_to
        q[:, 0] *= stretch_to / LENGTH
        p = Probe(m, arrays=A._replace(x_fixed=x_fixed))
    K = p.stiffness(q.ravel())
    w2, modes = scipy.linalg.eigh(K, p.mass())
    transverse = np.sum(modes[1::2] ** 2, axis=0) > np.sum(modes[0::2] ** 2, axis=0)
    return np.sqrt(w2[transverse][:count])


@pytest.mark.parametrize("axial", ["stretch", "chord"])
def test_pretension_stiffens_bending(axial):
    """1000 N pre-tension: string-beam theory raises mode n by
    sqrt(1 + T L^2 / (n^2 pi^2 EI)) (+4.9 % for the first mode); the chord measure
    keeps the untensioned frequency. The ratio tensioned / untensioned cancels most of
    the discretisation error (measured: 2e-4 off at 32 elements). Strain T/EA = 4e-4 is
    small, and the method's bending is measured on the undeformed element length."""
    tension, elements = 1000.0, 32
    strain = tension / EA
    stretched = LENGTH * (1 + strain)
    m = pinned(axial, elements, both_ends=True)
    ratio = transverse_frequencies(m, stretched) / transverse_frequencies(m)
    n = np.arange(1, 3)
    stiffening = np.sqrt(1 + tension * LENGTH ** 2 / (n ** 2 * np.pi ** 2 * EI))
    expected = stiffening if axial == "stretch" else np.ones(2)
    assert ratio == pytest.approx(expected, rel=1e-3)
    if axial == "stretch":
        assert ratio[0] > 1.045
