"""The corotational bending measure (bending = "corotational": Hermite bending of each
element in its own chord frame, on the five-point tangents of the nodes, with the
stretch of the cubic's arc) against independent references: the elastica solved as a
boundary-value problem, circular arcs and rigid motions (its gradient: tests/test_forces.py),
the default measure at small deflection, and its own mesh convergence at
large deflection (python benchmarks/studies/bending.py measures it against Exudyn).

Measured (python benchmarks/studies/bending.py --parts elastica): against the elastica with
the cantilever's own axial compliance, at 32 elements the tip deflection within
3.1e-7 and the rotation within 1.6e-7 (relative) under its weight at qL^3/EI = 1, 3,
10, within 3.1e-7 and 5.3e-8 under a tip force at PL^2/EI = 1, 3, 10; the order is 4
to 5 from 16 elements on.
"""
import numpy as np
import pytest

import model
from support.models import Probe, from_dict
from support.elastica import EA, EI, L, cantilever, elastica, static_tip
from support.bending import LARGE, distance, tip_path

COMPLIANCE = EI / (EA * L * L)


def beam_state(m, positions, beam=0):
    """The free-node positions q (flat) that put beam ``beam``'s nodes at ``positions``
    (start to end; the free nodes are numbered for the mass matrix's band, not along the
    beam), the others where they start."""
    q = m.initial_state()[m.slice_q].reshape(-1, 2)
    for node, point in zip(m.topology.beam_nodes[beam], positions):
        if node < m.arrays.n_free:
            q[node] = point
    return q.ravel()


def static(elements, alpha, load_kind, bending="corotational"):
    """Relative errors of the tip deflection and rotation of the bent cantilever, and
    its flexural tip displacement, against the elastica of the same compliance."""
    deflection, rotation = elastica(alpha, load_kind, COMPLIANCE)
    d, r, _ = static_tip(cantilever(elements, alpha, load_kind, bending),
                         tip_force=alpha if load_kind == "tip" else 0.0)
    return d / deflection - 1, r / rotation - 1, -static_tip.flex / deflection - 1


@pytest.mark.parametrize("load_kind", ["heavy", "tip"])
@pytest.mark.parametrize("alpha", [1.0, 3.0, 10.0])
def test_elastica_at_32_elements(load_kind, alpha):
    """The clamped cantilever bent far by its weight (alpha = q L^3 / EI) or by a tip
    force (alpha = P L^2 / EI); at alpha = 10 the tip turns by 60 and 82 degrees."""
    deflection, rotation, flex = static(32, alpha, load_kind)
    assert abs(deflection) < 1e-6  # measured at most 3.1e-7
    assert abs(rotation) < 5e-7    # measured at most 1.6e-7
    # the tangent at the clamp is horizontal: the tip's distance from it is its height
    assert flex == pytest.approx(deflection, abs=1e-12)


@pytest.mark.parametrize("load_kind", ["heavy", "tip"])
def test_elastica_converges_at_fourth_order(load_kind):
    """The heaviest load (alpha = 10) at 8, 16, 32 and 64 elements."""
    err = [abs(static(n, 10.0, load_kind)[0]) for n in (8, 16, 32, 64)]
    orders = np.log2(np.array(err[:-1]) / np.array(err[1:]))
    # measured 3.2 4.6 4.8 (heavy), 3.1 4.6 4.9 (tip): 6.7e-5 at 8 elements, 1.2e-8 at 64
    assert np.all(orders > 2.9) and orders[-1] > 4.0, orders


@pytest.mark.parametrize("bending", ["paper", "five_point", "exact", "corotational"])
def test_flexural_outputs_are_the_tip_geometry_under_every_measure(bending):
    """flex.displacement is the tip's distance from the tangent line at the start and
    flex.slope the turn of the tangent from start to end: at a horizontal clamp, the
    tip's height and its rotation, whatever the measure."""
    m = cantilever(16, 3.0, "heavy", bending)
    d, r, _ = static_tip(m)
    sim = model.Simulation(m)
    assert static_tip.flex == pytest.approx(-d, rel=1e-12)
    assert d == pytest.approx(elastica(3.0)[0], rel=0.05)  # 0.34 m of 1 m: far from small
    assert sim.output("beam.flex.slope") == 0.0  # straight


def tangent_error(bending, elements):
    """Largest error of the end tangents (flex.slope, and the free joint's angle) of a
    pinned beam whose nodes lie on the curve y = 0.3 sin 2x over 0 <= x <= 1 (spaced
    evenly in x: the tangent's direction does not depend on the spacing)."""
    raw = {"name": "curve", "gravity": 0.0, "bending": bending,
           "beams": {"b": {"length": 1.0, "mass": 1.0, "EI": 1.0, "EA": 1e3,
                           "elements": elements}},
           "joints": {"j": {"type": "free", "parent": "ground", "at": [0.0, 0.0],
                            "child": "b.start"}}}
    p = Probe(from_dict(raw))
    x = np.linspace(0.0, 1.0, elements + 1)
    p.sim.set_initial_state(q=beam_state(p.model, np.column_stack([x, 0.3 * np.sin(2 * x)])))
    start, end = np.arctan(0.6), np.arctan(0.6 * np.cos(2.0))
    return max(abs(p.sim.output("b.flex.slope") - (end - start)),
               abs(p.sim.output("j.angle") - start))


@pytest.mark.parametrize("bending,expected", [("paper", 2), ("exact", 2), ("five_point", 4),
                                              ("corotational", 4)])
def test_end_tangents_converge_at_their_stencils_order(bending, expected):
    """Three-point one-sided differences (paper, exact) at second order, five-point ones
    (five_point, corotational) at fourth: the joint angles and flexural outputs of
    every measure are at least second order."""
    err = {n: tangent_error(bending, n) for n in (16, 32)}
    # measured 1.94 (three-point), 3.84 (five-point)
    assert np.log2(err[16] / err[32]) == pytest.approx(expected, abs=0.3)


def arc(elements, angle):
    """A free network (no ground, no gravity): beam a (1 m, EI = 2 N m^2) bent into a
    circular arc of ``angle``, its nodes one element length of arc apart, and beam b
    continuing it straight along the arc's end tangent; the free-node positions."""
    m = from_dict({"name": "arc", "gravity": 0.0, "bending": "corotational",
                   "beams": {"a": {"length": 1.0, "mass": 1.0, "EI": 2.0, "EA": 1e5,
                                   "elements": elements},
                             "b": {"length": 0.2, "mass": 0.2, "EI": 2.0, "EA": 1e5,
                                   "elements": 2}},
                   "joints": {"j": {"type": "free", "parent": "a.end", "child": "b.start"}}})
    s = np.linspace(0.0, 1.0, elements + 1)
    radius = 1.0 / angle
    a = np.column_stack([radius * np.sin(s / radius), radius * (1 - np.cos(s / radius))])
    b = a[-1] + np.outer(np.linspace(0.0, 0.2, 3), [np.cos(angle), np.sin(angle)])
    q = beam_state(m, a, 0).reshape(-1, 2)
    for node, point in zip(m.topology.beam_nodes[1], b):
        q[node] = point
    return m, q


@pytest.mark.parametrize("angle_deg", [90, 180, 270])
def test_circular_arcs_converge_to_their_energy_at_any_angle(angle_deg):
    """A beam bent into an arc of 90 to 270 degrees: bending energy EI L / (2 R^2) up to
    the discretisation's error, which falls at fifth order at every angle (no
    chord-frame floor). Measured at 16 and 32 elements: 7.7e-6 and 2.4e-7 (90 deg),
    1.2e-4 and 3.8e-6 (180), 6.0e-4 and 1.9e-5 (270)."""
    angle = np.radians(angle_deg)
    expected = 2.0 * 1.0 / 2 * angle ** 2  # EI L / (2 R^2), R = L / angle
    err = {}
    for n in (16, 32):
        m, q = arc(n, angle)
        err[n] = abs(Probe(m).energy(q.ravel()) / expected - 1)
    assert err[32] < 3e-5
    assert err[32] < err[16] / 16


def test_energy_is_invariant_under_rigid_motion_at_90_degrees_of_bending():
    m, q = arc(16, np.pi / 2)
    p = Probe(m)
    energy = p.energy(q.ravel())
    assert energy > 2.0  # EI L / (2 R^2) = 2.47 J
    rng = np.random.default_rng(7)
    for angle in rng.uniform(-np.pi, np.pi, 4):
        rot = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
        moved = q @ rot.T + rng.normal(size=2)
        assert p.energy(moved.ravel()) == pytest.approx(energy, rel=1e-12)


def test_small_deflection_is_the_default_measure():
    """two_link over 0.1 s: linearised about a straight beam the two measures are the
    same. Measured 3.5e-8, 4.1e-8 and 6.1e-8 m apart at 8, 16 and 32 elements: the axial
    strain (4e-5 at the pin) enters the chord-frame slopes D Y of five_point but not
    the tangents' angles; both are 1.4e-7 m from Exudyn at 32 elements."""
    assert distance(tip_path(16, "corotational", 0.1), tip_path(16, "five_point", 0.1)) < 1e-7


def test_large_deflection_converges_without_floor():
    """two_link soft (EI = 5) released from horizontal, 1 s: the tip paths at 16, 32 and
    64 elements differ by 4.7e-5 and 7.4e-6 m (measured): no floor (five_point stays
    3.8e-3 m off there, exact's differences are 1.1e-3 and 2.9e-4 m)."""
    paths = {n: tip_path(n, "corotational", 1.0, **LARGE) for n in (16, 32, 64)}
    assert distance(paths[32], paths[64]) < 1.5e-5
    assert distance(paths[16], paths[32]) / distance(paths[32], paths[64]) > 4.0
