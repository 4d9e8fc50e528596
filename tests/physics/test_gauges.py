"""Strain gauges: curvature and bending moment at given places along a beam."""
import tomllib

import numpy as np
import pytest

import model
from support.models import SCENES, Probe, from_dict


@pytest.mark.parametrize("bending", ["five_point", "corotational"])
def test_gauges_read_the_cantilever_moment_under_a_tip_force(bending):
    """Tip force P: the moment P (L - x) is linear, so the Hermite cubics carry it exactly
    (up to the small-deflection approximation), in the beam's chord frame (five_point) or
    in each element's (corotational)."""
    raw = tomllib.loads((SCENES / "cantilever.toml").read_text())
    positions = [0.0, 0.1, 0.37, 0.5, 1.0]
    raw["beams"]["beam1"]["gauges"] = positions
    raw["loads"] = {"push": {"at": "beam1.end"}}
    m = from_dict(raw, gravity=0.0, bending=bending)
    p = Probe(m)
    force = -0.05
    p.sim.set_input("push.force.y", force)
    m.hold_coefficients(p.sim.inputs, p.u)
    q = p.q0
    for _ in range(6):
        q = q + np.linalg.solve(p.stiffness(q), p.force(q))
    p.sim.set_initial_state(q=q)
    b = m.scene.beams["beam1"]
    for k, x in enumerate(positions, start=1):
        moment = force * (b.length - x)
        got = p.sim.output(f"beam1.gauge{k}.moment")
        assert got == pytest.approx(moment, rel=1e-5, abs=1e-9), x
        assert p.sim.output(f"beam1.gauge{k}.curvature") == pytest.approx(got / b.EI)


def test_gauges_exist_only_where_asked_and_are_checked():
    raw = tomllib.loads((SCENES / "cantilever.toml").read_text())
    names = model.Simulation(from_dict(raw)).output_names
    assert not any(".gauge" in n for n in names)
    raw["beams"]["beam1"]["gauges"] = [1.5]
    with pytest.raises(model.SceneError, match=r"\[beams.beam1\] gauge at 1.5 m is beyond"):
        model.scene_from_dict(raw)
    raw["beams"]["beam1"]["gauges"] = "0.5"
    with pytest.raises(model.SceneError, match="must be a list"):
        model.scene_from_dict(raw)
    raw["beams"]["beam1"]["gauges"] = [-0.1]
    with pytest.raises(model.SceneError, match="out of range"):
        model.scene_from_dict(raw)
