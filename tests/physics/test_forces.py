"""The elastic force is the exact gradient of the elastic energy (docs/method.md §7: the
frame rotation included), carries no net force or moment on a free network, and
the energy itself matches a plain numpy evaluation written from docs/method.md §4-§6."""
import numpy as np
import pytest

from support.bending import FLOOR_FREE, FREE_PAIR, deformed
from support.models import Probe, from_dict
from support.reference_numpy import beam_energy

HUB = {
    "name": "hub", "gravity": 0.0,
    "beams": {"a": {"length": 1.0, "mass": 2.0, "EI": 50.0, "EA": 1e4, "elements": 6}},
    "joints": {"j": {"type": "motion", "parent": "ground", "at": [0.1, -0.2], "child": "a.start",
                     "angle0": 0.3}},
}


def fd_gradient(f, q, h=1e-6):
    g = np.empty_like(q)
    for i in range(len(q)):
        e = np.zeros_like(q)
        e[i] = h
        g[i] = (f(q + e) - f(q - e)) / (2 * h)
    return g


@pytest.mark.parametrize("bending", ["paper", "five_point"])
@pytest.mark.parametrize("axial", ["stretch", "chord"])
@pytest.mark.parametrize("seed", [0, 1])
def test_force_is_exact_gradient_of_energy(axial, bending, seed):
    p = Probe(from_dict(FREE_PAIR, axial=axial, bending=bending))
    q = deformed(p, 0.03, seed)
    force = p.force(q)
    grad = fd_gradient(p.energy, q)
    # central differences with h = 1e-6 on O(1e2) energies: ~1e-8 relative noise
    assert np.max(np.abs(force + grad)) <= 1e-6 * np.max(np.abs(force))


@pytest.mark.parametrize("bending", FLOOR_FREE)
@pytest.mark.parametrize("axial", ["stretch", "chord"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_floor_free_force_is_exact_gradient_on_large_deformations(axial, bending, seed):
    """Random deformations of 0.1 m on elements of 0.2 m: the elements (turning angles)
    and the tangents turn by tens of degrees against the chords; a spring joint's moment
    acts on the end tangents."""
    p = Probe(from_dict(FREE_PAIR, axial=axial, bending=bending))
    q = deformed(p, 0.1, seed)
    force = p.force(q)
    # central differences with h = 1e-6 on O(1e3) energies: ~1e-8 relative noise
    assert np.max(np.abs(force + fd_gradient(p.energy, q))) <= 1e-7 * np.max(np.abs(force))


@pytest.mark.parametrize("bending", FLOOR_FREE)
@pytest.mark.parametrize("axial", ["stretch", "chord"])
def test_floor_free_clamped_root_force_and_hub_torque_are_exact_gradients(axial, bending):
    """At a clamped root the root tangent is the hub's direction (its turning from the
    hub direction enters the energy): the force is the energy's gradient, and the hub
    torque is dV/dpsi (the energy's change with the hub angle at fixed free nodes)."""
    p = Probe(from_dict(HUB, axial=axial, bending=bending))
    q = p.q0 + 0.1 * np.random.default_rng(3).standard_normal(p.nq)
    force = p.force(q)
    assert np.max(np.abs(force + fd_gradient(p.energy, q))) <= 1e-7 * np.max(np.abs(force))
    p.evaluate(q)
    torque = p.work.jtorque[0]
    psi = p.u[0, 0]
    h = 1e-6
    energy = []
    for angle in (psi + h, psi - h):
        p.u[0, 0] = angle
        energy.append(p.energy(q))
    p.u[0, 0] = psi
    assert abs(torque) > 1.0
    assert torque == pytest.approx((energy[0] - energy[1]) / (2 * h), rel=1e-7)


@pytest.mark.parametrize("axial", ["stretch", "chord"])
def test_free_network_has_no_resultant_force_or_moment(axial):
    p = Probe(from_dict(FREE_PAIR, axial=axial))
    q = deformed(p, 0.03, 5)
    f = p.force(q).reshape(-1, 2)
    x = q.reshape(-1, 2)
    scale = np.max(np.abs(f))
    assert scale > 1.0  # a real deformation, not a trivial zero
    assert np.all(np.abs(f.sum(axis=0)) <= 1e-12 * scale * len(f))
    moment = np.sum(x[:, 0] * f[:, 1] - x[:, 1] * f[:, 0])
    assert abs(moment) <= 1e-12 * scale * len(f) * np.max(np.abs(x))


@pytest.mark.parametrize("bending", ["paper", "five_point"])
@pytest.mark.parametrize("axial", ["stretch", "chord"])
def test_clamped_root_force_is_exact_gradient(axial, bending):
    """With the exact root tangent the slope at the hub depends on the chord angle
    nonlinearly; the force must still be the gradient of the energy."""
    p = Probe(from_dict(HUB, axial=axial, bending=bending))
    q = p.q0 + 0.02 * np.random.default_rng(3).standard_normal(p.nq)
    force = p.force(q)
    assert np.max(np.abs(force + fd_gradient(p.energy, q))) <= 1e-6 * np.max(np.abs(force))


@pytest.mark.parametrize("bending", ["paper", "five_point"])
@pytest.mark.parametrize("axial", ["stretch", "chord"])
def test_energy_matches_numpy_reference(axial, bending):
    m = from_dict(HUB, axial=axial, bending=bending)
    p = Probe(m)
    q = p.q0 + 0.02 * np.random.default_rng(4).standard_normal(p.nq)
    free = q.reshape(-1, 2)
    hub = np.array([0.1, -0.2])  # the prescribed root node
    positions = np.array([hub if n >= m.arrays.n_free else free[n]
                          for n in m.topology.beam_nodes[0]])
    b = m.scene.beams["a"]
    expected = beam_energy(positions, b.length, b.EA, b.EI, axial, bending, hub_angle=0.3)
    assert expected > 1.0
    assert p.energy(q) == pytest.approx(expected, rel=1e-12)
