"""Loop assembly at t = 0: four_bar set to other crank angles closes its loop on the
branch the given angles point to, through the scene, the CLI and a sweep of the FMU."""
import math

import numpy as np
import pytest

import model
from support.fmu import SCENES, fmu_path
from flexbeam_tools import cli
from model.scene.parameters import model_parameters
from flexbeam_tools.sweep import run_sweep

GROUND, CRANK, COUPLER, ROCKER = 1.0, 0.3, 1.0, 0.8  # scenes/four_bar.toml


def closed_form(crank_angle, upper=True):
    """Crank tip B and coupler-rocker pin C of the four-bar, C the intersection of the
    coupler's circle about B and the rocker's about D = (GROUND, 0) on the upper (or
    lower) side."""
    b = CRANK * np.array([math.cos(crank_angle), math.sin(crank_angle)])
    d = np.array([GROUND, 0.0])
    span = np.linalg.norm(d - b)
    along = (COUPLER ** 2 - ROCKER ** 2 + span ** 2) / (2 * span)
    across = math.sqrt(COUPLER ** 2 - along ** 2)
    u = (d - b) / span
    normal = np.array([-u[1], u[0]])
    c1, c2 = b + along * u + across * normal, b + along * u - across * normal
    return b, (c1 if (c1[1] > c2[1]) == upper else c2)


FOUR_BAR = SCENES / "four_bar.toml"


def four_bar(**overrides):
    return model.assemble(model.load_scene(str(FOUR_BAR), overrides))


@pytest.mark.parametrize("crank_angle", [0.5, 1.0, 2.0])
def test_four_bar_assembles_where_the_geometry_puts_it(crank_angle):
    m = four_bar(**{"joint1.angle0": crank_angle})
    sim = model.Simulation(m)
    tip = {b: np.array([sim.output(f"{b}.tip.x"), sim.output(f"{b}.tip.y")])
           for b in ("crank", "coupler", "rocker")}
    b, c = closed_form(crank_angle)
    np.testing.assert_allclose(tip["crank"], b, atol=1e-12)
    np.testing.assert_allclose(tip["coupler"], c, atol=1e-11)
    np.testing.assert_allclose(tip["rocker"], c, atol=1e-11)
    x0 = m.topology.x0
    for name, nodes in zip(m.scene.beams, m.topology.beam_nodes):
        chord = np.linalg.norm(x0[nodes[-1]] - x0[nodes[0]])
        assert chord == pytest.approx(m.scene.beams[name].length, abs=1e-12)
    assert m.topology.joint_angle0[0] == crank_angle
    # the crank's angle0 stays a parameter; the loop-closing joint3's is not one
    names = [p.name for p in model_parameters(m)]
    assert "joint1.angle0" in names and "joint3.angle0" not in names


def test_the_given_angles_pick_the_assembly_branch():
    # the coupler and rocker given pointing below the line B-D: the loop closes there
    m = four_bar(**{"joint1.angle0": 1.0, "joint2.angle0": -2.5, "joint4.angle0": -1.0})
    sim = model.Simulation(m)
    _, c = closed_form(1.0, upper=False)
    for beam in ("coupler", "rocker"):
        np.testing.assert_allclose([sim.output(f"{beam}.tip.x"), sim.output(f"{beam}.tip.y")],
                                   c, atol=1e-11)


def test_a_crank_too_long_is_a_scene_error_naming_the_loop():
    with pytest.raises(model.SceneError,
                       match=r"joint3.*loop, joint1 - joint2 - joint3 - joint4, whose ends cannot meet.*Fix"):
        four_bar(**{"crank.length": 2.0})


def test_cli_sets_the_crank_angle(tmp_path):
    out = tmp_path / "four_bar.csv"
    cli.main(["simulate", str(FOUR_BAR), "--t-end", "0.01", "--set", "joint1.angle0=1.0",
              "--out", str(out)])
    header = out.read_text().splitlines()[0].split(",")
    first = dict(zip(header, map(float, out.read_text().splitlines()[1].split(","))))
    b, _ = closed_form(1.0)
    assert (first["crank.tip.x"], first["crank.tip.y"]) == pytest.approx(tuple(b), abs=1e-9)


@pytest.mark.slow
def test_sweep_over_the_crank_angle():
    r = run_sweep(fmu_path("four_bar"), params={"joint1.angle0": "0.5,1,2"},
                  outputs=["crank.tip.x", "crank.tip.y", "rocker.tip.y"], t_end=0.01,
                  backend="serial", series=True, progress=False)
    assert len(r) == 3 and not r.failed, r.failure_report()
    for angle, series in zip((0.5, 1.0, 2.0), r.series):
        b, c = closed_form(angle)
        assert series["crank.tip.x"][0] == pytest.approx(b[0], abs=1e-9)
        assert series["crank.tip.y"][0] == pytest.approx(b[1], abs=1e-9)
        assert series["rocker.tip.y"][0] == pytest.approx(c[1], abs=1e-9)


def side(m, crank_angle):
    """+1 if the coupler-rocker pin is above the line from the crank's tip to the
    rocker's pivot (the branch four_bar.toml gives), -1 below."""
    b = CRANK * np.array([math.cos(crank_angle), math.sin(crank_angle)])
    d = np.array([GROUND, 0.0])
    coupler = list(m.scene.beams).index("coupler")
    c = m.topology.x0[m.topology.beam_nodes[coupler][-1]]
    return np.sign((d - b)[0] * (c - b)[1] - (d - b)[1] * (c - b)[0])


def test_a_coupler_given_off_the_loop_keeps_the_branch_and_its_angles_near_the_given():
    """The crank at 2 rad and the coupler given at 1 rad (pointing away from the rocker):
    the assembly was on the other branch with joint2 at -109.8 rad and joint4 at
    -134.3 rad. The rocker, given as in the scene, names the branch; each solved angle
    is within half a turn of its angle0."""
    m = four_bar(**{"joint1.angle0": 2.0, "joint2.angle0": 1.0})
    assert side(m, 2.0) == 1
    given = {"joint2": 1.0, "joint4": m.scene.joints["joint4"].angle0}
    sim = model.Simulation(m)
    for name, angle0 in given.items():
        assert abs(sim.output(f"{name}.angle") - angle0) < math.pi
    _, c = closed_form(2.0)
    np.testing.assert_allclose([sim.output("coupler.tip.x"), sim.output("coupler.tip.y")], c,
                               atol=1e-11)
    # the chord angles start continuous with the joint angles
    assert sim.output("coupler.chord_angle") == pytest.approx(
        2.0 + sim.output("joint2.angle"), abs=1e-12)


@pytest.mark.parametrize("crank_angle", np.linspace(-3.0, 6.25, 38))
def test_the_scene_branch_holds_at_every_crank_angle(crank_angle):
    """The crank turned anywhere round its circle: the coupler and rocker stay on the
    branch the scene's angles give, the solved angles within half a turn of theirs."""
    m = four_bar(**{"joint1.angle0": float(crank_angle)})
    assert side(m, crank_angle) == 1
    for name in ("joint2", "joint4"):
        k = list(m.scene.joints).index(name)
        assert abs(m.topology.joint_angle0[k] - m.scene.joints[name].angle0) <= math.pi
