"""The analytic tangent (model.physics.tangent): K = -df/dq and C = -df/dqdot of the closed-form
force, against central differences of the compiled force itself (minus the rotors' and
bodies' inertial terms, which the tangent leaves out: model.physics.tangent.inertial_force).

Configurations are bent (random nodal offsets of 4 mm), rotated (the free nodes turned
by 0.3 rad about the origin) and moving (random velocities of 0.3 m/s, so the damping
stresses and the friction and their rates are not zero), with Rayleigh damping on every
beam and every joint's damper and friction set where it has them.

Tolerance 1e-7 of the largest entry: the central differences (steps 1e-7 m and
1e-5 m/s) are themselves accurate to the round-off of the force over the step, measured
below 1.1e-8 of the largest entry (python tests/test_tangent.py prints the table; a
step of 1e-7 m/s instead leaves 2.3e-7 of round-off in C on four_bar, whose rotated
configuration stretches the rocker's first element, with forces of 1.5e5 N). The
largest entries are the axial ones, which could hide an error in the soft terms (the
bodies' weights, joint springs, geometric stiffness), so every scene is also checked
with EA lowered to the order of EI / e^2, where those terms are within 1e-4 of the
largest entry.
"""
import numpy as np
import pytest

from support.models import Probe, from_dict, load
from model.physics.tangent import inertial_force, tangent_at, tangent_data

SCENES = ("two_link", "two_link_torque", "two_link_payload", "single_link", "four_bar",
          "cantilever", "free_network", "spin_up")
OPTIONS = [dict(bending=b, axial=a) for b in ("five_point", "paper", "exact", "corotational")
           for a in ("stretch", "chord")]
STEP, STEP_V = 1e-7, 1e-5  # m, m/s: the force is linear in v but for friction's tanh
TOL = 1e-7

#: a beam clamped at its far end to a driven hub of radius 0.3 m that turns at 2 rad/s,
#: a free joint to a second beam with a spring joint to a third
HUB = {"name": "hub_end", "gravity": 9.81,
       "beams": {"a": {"length": 1.0, "mass": 1.0, "EI": 50.0, "EA": 1e5, "elements": 5},
                 "b": {"length": 0.8, "mass": 0.8, "EI": 30.0, "EA": 8e4, "elements": 6},
                 "c": {"length": 0.5, "mass": 0.5, "EI": 20.0, "EA": 5e4, "elements": 4}},
       "joints": {"hub": {"type": "motion", "parent": "ground", "at": [0.0, 0.0],
                          "child": "a.end", "angle0": 0.5, "hub_radius": 0.3},
                  "ab": {"type": "free", "parent": "a.start", "child": "b.start",
                         "angle0": 0.4},
                  "bc": {"type": "spring", "parent": "b.end", "child": "c.start",
                         "angle0": -0.3, "stiffness": 40.0, "damping": 0.5}}}


def damped(m):
    """Settings that switch on every velocity-dependent force a scene has."""
    s = {f"{b}.damping": 1e-3 for b in m.beam_names}
    for j in m.scene.joints.values():
        if j.type == "spring":
            s[f"{j.name}.damping"] = 0.5
        if j.type in ("torque", "spring") and (j.rotor_inertia > 0 or j.friction_viscous > 0
                                              or j.friction_coulomb > 0):
            s.update({f"{j.name}.friction_viscous": 0.3, f"{j.name}.friction_coulomb": 0.5,
                      f"{j.name}.friction_rate": 0.5})
    return s


def soft(m):
    """EA of the order of EI / e^2 (the bending stiffness of an element)."""
    return {f"{b.name}.EA": 10.0 * b.EI * (b.elements / b.length) ** 2
            for b in m.scene.beams.values()}


def configuration(p, seed=1):
    """Bent, rotated, moving: (q, v)."""
    rng = np.random.default_rng(seed)
    q = p.q0.reshape(-1, 2)
    c, s = np.cos(0.3), np.sin(0.3)
    q = (q @ np.array([[c, s], [-s, c]])).ravel()
    return q + 4e-3 * rng.standard_normal(q.shape), 0.3 * rng.standard_normal(q.shape)


class Closed:
    """The closed-form force of a model at arbitrary states, and its analytic tangent."""

    def __init__(self, m, inputs=None):
        self.m, self.p = m, Probe(m)
        if inputs is not None:
            m.hold_coefficients(inputs, self.p.u)
        self.T = tangent_data(m)
        self.scratch = np.zeros(self.p.nq)

    def force(self, q, v):
        f = self.p.force(q, v)
        inertial_force(self.m.arrays, self.p.work, 0.0, q, v, self.p.u, self.p.phi,
                       np.zeros_like(q), self.scratch)
        return f - self.scratch

    def differenced(self, q, v):
        """(-df/dq, -df/dv) by central differences."""
        nq = self.p.nq
        K, C = np.empty((nq, nq)), np.empty((nq, nq))
        for i in range(nq):
            e = np.zeros(nq)
            e[i] = STEP
            K[:, i] = -(self.force(q + e, v) - self.force(q - e, v)) / (2 * STEP)
            e[i] = STEP_V
            C[:, i] = -(self.force(q, v + e) - self.force(q, v - e)) / (2 * STEP_V)
        return K, C

    def analytic(self, q, v, band=0):
        nq = self.p.nq
        shape = (nq, band + 1) if band else (nq, nq)
        K, C = np.zeros(shape), np.zeros(shape)
        tangent_at(self.m.arrays, self.p.work, self.T, 0.0, q, v, self.p.u, self.p.phi,
                   K, C, bool(band))
        return K, C


def errors(m, inputs=None):
    c = Closed(m, inputs)
    q, v = configuration(c.p)
    K, C = c.analytic(q, v)
    Kd, Cd = c.differenced(q, v)
    return (np.abs(K - Kd).max() / np.abs(Kd).max(),
            np.abs(C - Cd).max() / np.abs(Cd).max())


@pytest.mark.parametrize("options", OPTIONS, ids=lambda o: f"{o['bending']}-{o['axial']}")
@pytest.mark.parametrize("name", SCENES)
def test_tangent_matches_central_differences(name, options):
    base = load(name)
    m = load(name, **options, **damped(base))
    ek, ec = errors(m)
    assert ek < TOL and ec < TOL, (ek, ec)
    ek, ec = errors(load(name, **options, **damped(base), **soft(base)))
    assert ek < TOL and ec < TOL, (ek, ec)


@pytest.mark.parametrize("bending", ["five_point", "exact", "corotational"])
def test_driven_hub_clamping_a_beam_end_with_a_radius(bending):
    """The clamped slope (and turning angle) from a hub that turns, on the rim node a
    hub of radius 0.3 m moves, at the far end of a beam; a spring joint with its damper."""
    m = from_dict(HUB, bending=bending, **{"a.damping": 1e-3, "b.damping": 2e-3})
    inputs = m.default_inputs()
    inputs[m.input_names.index("hub.rate")] = 2.0
    ek, ec = errors(m, inputs)
    assert ek < TOL and ec < TOL, (ek, ec)


def test_band_is_the_symmetric_part_within_the_band():
    """genalpha's storage: the lower band of (K + K^T) / 2, entries outside dropped."""
    m = load("two_link_payload", **damped(load("two_link_payload")),
             **{"beam1.elements": 8, "beam2.elements": 8})
    c = Closed(m)
    q, v = configuration(c.p)
    K, C = c.analytic(q, v)
    kb = 7
    Kb, Cb = c.analytic(q, v, band=kb)
    for dense, lower in ((K, Kb), (C, Cb)):
        sym = 0.5 * (dense + dense.T)
        for i in range(sym.shape[0]):
            for k in range(min(i, kb) + 1):
                assert lower[i, k] == pytest.approx(sym[i, i - k], rel=1e-12, abs=1e-9)
    # the damping's rate terms make K unsymmetric at a moving state; C stays symmetric
    assert np.abs(K - K.T).max() > 1e-6 * np.abs(K).max()
    assert np.abs(C - C.T).max() < 1e-12 * np.abs(C).max()


def test_at_rest_the_tangent_is_symmetric_and_the_inertial_terms_vanish():
    """At rest (no damping stresses, no friction rate, no convective inertia) K is the
    Hessian of the potential energy: symmetric; the inertial force is zero."""
    m = load("two_link_payload", **damped(load("two_link_payload")))
    c = Closed(m)
    q, _ = configuration(c.p)
    v = np.zeros_like(q)
    K, _ = c.analytic(q, v)
    assert np.abs(K - K.T).max() < 1e-12 * np.abs(K).max()
    out = np.ones_like(q)
    inertial_force(m.arrays, c.p.work, 0.0, q, v, c.p.u, c.p.phi, np.zeros_like(q), out)
    assert np.all(out == 0.0)


if __name__ == "__main__":
    print(f"{'scene':18s} {'bending':11s} {'axial':8s}  K error   C error   (soft EA: K, C)")
    for name in SCENES:
        base = load(name)
        for o in OPTIONS:
            ek, ec = errors(load(name, **o, **damped(base)))
            sk, sc = errors(load(name, **o, **damped(base), **soft(base)))
            print(f"{name:18s} {o['bending']:11s} {o['axial']:8s}  {ek:.1e}  {ec:.1e}   "
                  f"{sk:.1e}  {sc:.1e}")
