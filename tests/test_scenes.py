"""Scenes: the shipped ones load; malformed ones fail at load time with a message
that names the file, the entry and the fix."""
import copy

import numpy as np
import pytest

import model
from conftest import SCENES, load

GOOD = {
    "name": "pair", "gravity": 9.81,
    "beams": {"beam1": {"length": 1.0, "mass": 1.0, "EI": 10.0, "EA": 1e4, "elements": 4},
              "beam2": {"length": 1.0, "mass": 1.0, "EI": 10.0, "EA": 1e4, "elements": 4}},
    "joints": {"joint1": {"type": "free", "parent": "ground", "at": [0.0, 0.0],
                          "child": "beam1.start"},
               "joint2": {"type": "free", "parent": "beam1.end", "child": "beam2.start"}},
}


@pytest.mark.parametrize("name", ["two_link", "two_link_torque", "cantilever", "four_bar",
                                  "spin_up"])
def test_shipped_scenes_load(name):
    m = load(name)
    assert m.scene.name == name
    sim = model.Simulation(m)
    assert np.all(np.isfinite(sim.outputs))


def test_two_link_geometry():
    """The paper's start: beam1 hanging from the origin, beam2 at 15 deg from the
    downward vertical, counter-clockwise positive (its tip to the right)."""
    sim = model.Simulation(load("two_link"))
    o = sim.output
    assert (o("beam1.tip.x"), o("beam1.tip.y")) == pytest.approx((0.0, -1.0), abs=1e-15)
    assert o("beam2.tip.x") == pytest.approx(np.sin(np.radians(15)), abs=1e-15)
    assert o("beam2.tip.y") == pytest.approx(-1 - np.cos(np.radians(15)), abs=1e-15)
    assert o("joint1.angle") == 0.0 and o("joint2.angle") == pytest.approx(np.radians(15))
    assert o("energy.gravity") == pytest.approx(5 * 9.81 * 0.5 * (1 - np.cos(np.radians(15))))


def with_change(change):
    raw = copy.deepcopy(GOOD)
    change(raw)
    return raw


BAD = {
    "unknown key": (lambda r: r["beams"]["beam1"].update(stifness=1.0),
                    ["[beams.beam1]", "unknown key 'stifness'", "Allowed keys"]),
    "unknown top key": (lambda r: r.update(gravty=1.0), ["unknown key 'gravty'", "gravity"]),
    "beam without joint": (lambda r: r["beams"].update(beam3=dict(r["beams"]["beam1"])),
                           ["[beams.beam3]", "no joint", "Fix:"]),
    "negative stiffness": (lambda r: r["beams"]["beam2"].update(EI=-5.0),
                           ["[beams.beam2]", "EI = -5", "beam2.EI must be > 0"]),
    "zero length": (lambda r: r["beams"]["beam1"].update(length=0.0),
                    ["[beams.beam1]", "beam1.length must be > 0"]),
    "one element": (lambda r: r["beams"]["beam1"].update(elements=1),
                    ["[beams.beam1]", "beam1.elements must be >= 2", "elements >= 2"]),
    "missing beam": (lambda r: r["joints"]["joint2"].update(child="beam9.start"),
                     ["[joints.joint2]", "no beam named 'beam9'", "beam1, beam2"]),
    "bad end": (lambda r: r["joints"]["joint2"].update(child="beam2.middle"),
                ["[joints.joint2]", "'.start' or '.end'"]),
    "beam-to-beam clamp": (lambda r: r["joints"]["joint2"].update(type="clamp"),
                           ["[joints.joint2]", "must have parent = 'ground'", "spring"]),
    "unknown joint type": (lambda r: r["joints"]["joint1"].update(type="weld"),
                           ["[joints.joint1]", "type = 'weld'", "free, torque, spring"]),
    "ground without point": (lambda r: r["joints"]["joint1"].pop("at"),
                             ["[joints.joint1]", "needs 'at'"]),
    "spring without stiffness": (lambda r: r["joints"]["joint2"].update(type="spring"),
                                 ["[joints.joint2]", "missing 'stiffness'"]),
    "open loop": (lambda r: r["joints"].update(joint3={
        "type": "free", "parent": "ground", "at": [5.0, 0.0], "child": "beam2.end"}),
        ["[joints.joint2]", "closes a loop", "5 m apart", "angle0"]),
    "two pins on a node": (lambda r: r["joints"].update(joint3={
        "type": "free", "parent": "ground", "at": [0.5, 0.0], "child": "beam1.start"}),
        ["[joints.joint3]", "pins a node to the ground"]),
    "unknown method": (lambda r: r.update(solver={"method": "euler"}),
                       ["[solver]", "method = 'euler'", "rk4"]),
    "angle in both units": (lambda r: r["joints"]["joint2"].update(angle0=0.1, angle0_deg=5.0),
                            ["[joints.joint2]", "both 'angle0'"]),
}


@pytest.mark.parametrize("case", list(BAD))
def test_bad_scene_is_refused_clearly(case, tmp_path):
    change, fragments = BAD[case]
    with pytest.raises(model.SceneError) as err:
        # the network checks (loops, pins) run when the scene's nodes are numbered
        model.assemble(model.scene_from_dict(with_change(change), source="bad.toml"))
    message = str(err.value)
    assert message.startswith("bad.toml:")
    for fragment in fragments:
        assert fragment in message, message


def test_bad_file_names_the_file(tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text((SCENES / "two_link.toml").read_text().replace("EI = 1.0e3", "EI = -1.0", 1))
    with pytest.raises(model.SceneError, match=r"broken\.toml: \[beams\.beam1\] EI = -1"):
        model.load_scene(path)
    path.write_text("[beams.beam1\nlength = 1")
    with pytest.raises(model.SceneError, match="broken.toml: not valid TOML"):
        model.load_scene(path)


def test_parameters_override_and_are_checked():
    m = load("two_link", **{"beam1.EI": 2e3, "joint2.angle0": 0.5, "gravity": 3.0,
                            "beam2.elements": 6, "solver.method": "verlet"})
    s = m.scene
    assert (s.beams["beam1"].EI, s.joints["joint2"].angle0, s.gravity) == (2e3, 0.5, 3.0)
    assert s.beams["beam2"].elements == 6 and s.solver.method == "verlet"
    with pytest.raises(model.SceneError, match="beam1.EI must be > 0"):
        load("two_link", **{"beam1.EI": 0.0})
    with pytest.raises(model.SceneError, match="unknown parameter 'beam1.EJ'.*beam1.EI"):
        load("two_link", **{"beam1.EJ": 1.0})


def test_loop_closing_joint_takes_its_angle_from_the_loop():
    m = load("four_bar")
    sim = model.Simulation(m)
    A = m.arrays
    tips = {b: (sim.output(f"{b}.tip.x"), sim.output(f"{b}.tip.y"))
            for b in ("crank", "coupler", "rocker")}
    assert tips["coupler"] == pytest.approx(tips["rocker"], abs=1e-9)  # the loop closes
    assert m.topology.closes_loop.tolist() == [False, False, True, False]
    # two ground pins, two shared nodes: 3 beams x 5 nodes - 2 pins - 2 shared nodes
    assert A.n_nodes == 13 and A.n_free == 11
    raw = model.scene.tomllib.loads((SCENES / "four_bar.toml").read_text())
    raw["joints"]["joint3"]["angle0"] = 0.3
    with pytest.raises(model.SceneError, match="joint3.*set by the other joints"):
        model.assemble(model.scene_from_dict(raw, source="four_bar.toml"))
