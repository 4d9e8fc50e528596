"""Scenes: the shipped ones load; malformed ones fail at load time with a message
that names the file, the entry and the fix."""
import copy
import os
import tomllib

import numpy as np
import pytest

import model
from support.models import SCENES, PythonCalls, hang_guard, load, python_calls
from model.scene import schema
from model.scene.errors import printable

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
    shown = printable(str(path))  # as messages show names: a long path cut short
    with pytest.raises(model.SceneError) as err:
        model.load_scene(path)
    assert str(err.value).startswith(f"{shown}: [beams.beam1] EI = -1"), err.value
    path.write_text("[beams.beam1\nlength = 1")
    with pytest.raises(model.SceneError) as err:
        model.load_scene(path)
    assert str(err.value).startswith(f"{shown}: not valid TOML"), err.value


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
    raw = tomllib.loads((SCENES / "four_bar.toml").read_text())
    raw["joints"]["joint3"]["angle0"] = 0.3
    with pytest.raises(model.SceneError, match="joint3.*set by the other joints"):
        model.assemble(model.scene_from_dict(raw, source="four_bar.toml"))


# Malformed files: one line with the file, the entry and the fix, within a second.
TWO_LINK = (SCENES / "two_link.toml").read_text()


def edited(old, new):
    """two_link.toml with the first ``old`` replaced by ``new``."""
    assert old in TWO_LINK
    return TWO_LINK.replace(old, new, 1)


FILE_CASES = {
    "garbage bytes": (b"\x89PNG\r\n\x1a\n\x00\xff\xfe binary",
                      ["not a text file", "byte 0x89 on line 1", "Fix: give a TOML scene file"]),
    "a bad byte further down": (edited("[solver]", "[solver]\n# caf\xe9").encode("latin-1"),
                                ["byte 0xe9 on line", "UTF-8"]),
    "overflowing number": (edited("EI = 1.0e3", "EI = 1e400"),
                           ["[beams.beam1]", "EI = inf is not finite", "parameter beam1.EI",
                            "Fix:", "1e400"]),
    "not a number": (edited("gravity = 9.81", "gravity = nan"),
                     ["gravity = nan is not finite", "Fix: give a finite number"]),
    "huge integer": (edited("EI = 1.0e3", "EI = 1" + "0" * 400),
                     ["[beams.beam1]", "is too large for a float64", "Fix:"]),
    "elements = 1e20": (edited("elements = 4", "elements = 1e20"),
                        ["[beams.beam1]", "elements = 1e+20 is out of range",
                         f"beam1.elements must be <= {schema.MAX_ELEMENTS}",
                         f"Fix: give elements <= {schema.MAX_ELEMENTS}"]),
    "elements = 1e9": (edited("elements = 4", "elements = 1000000000"),
                       ["[beams.beam1]", f"beam1.elements must be <= {schema.MAX_ELEMENTS}"]),
    "elements as a fraction": (edited("elements = 4", "elements = 4.5"),
                               ["[beams.beam1]", "elements = 4.5 is not an integer",
                                "Fix: give a whole number, e.g. elements = 4"]),
    "elements as a boolean": (edited("elements = 4", "elements = true"),
                              ["elements = true is not an integer"]),
    "mass as a boolean": (edited("mass = 5.0", "mass = true"),
                          ["[beams.beam1]", "mass = true is not a number",
                           "Fix: give a number in kg"]),
    "mass as text": (edited("mass = 5.0", 'mass = "5 kg"'),
                     ["mass = '5 kg' is not a number"]),
    "overflowing length": (edited("length = 1.0", "length = 1e300"),
                           ["[beams.beam1]", "beam1.length must be <= 1e+100", "overflow",
                            "Fix: give length <= 1e+100 (in m)"]),
    "overflowing stiffness": (edited("EI = 1.0e3", "EI = 1e300"),
                              ["beam1.EI must be <= 1e+100"]),
    "non-finite point": (edited("at = [0.0, 0.0]", "at = [inf, 0.0]"),
                         ["[joints.joint1]", "at[0] = inf is not finite", "Fix:"]),
    "point of the wrong shape": (edited("at = [0.0, 0.0]", "at = [0.0]"),
                                 ["[joints.joint1]", "must be a point [x, y]",
                                  "Fix: e.g. at = [0.0, 0.0]"]),
    "solver not a table": (edited('[solver]\nmethod = "rk4"\ndt = 2.5e-4', "solver = 5"),
                           ["[solver] must be a table", "Fix:"]),
    "key with a line break": (edited("[solver]", '[solver]\n"d\\nt" = 1'),
                              ["[solver] unknown key 'd\\nt'", "Allowed keys"]),
    "syntax error": ("[beams.beam1\nlength = 1", ["not valid TOML", "line 1", "Fix:"]),
    "nested too deeply": ("a = " + "[" * 5000, ["nested too deeply", "Fix:"]),
    "too large": (TWO_LINK + "#" * schema.MAX_SCENE_BYTES,
                  [f"larger than {schema.MAX_SCENE_BYTES} bytes", "Fix:"]),
    "stop before start": (edited("stop_time = 2.0", "stop_time = -1.0"),
                          ["[experiment] stop_time = -1 must be after start_time = 0", "Fix:"]),
    "mass per length overflowing the mass": (
        edited("mass = 5.0\nEI = 1.0e3", "mass_per_length = 1e99\nEI = 1.0e3").replace(
            "length = 1.0", "length = 100.0", 1),
        ["mass_per_length = 1e+99 with length = 100 gives mass = 1e+101",
         "beam1.mass must be <= 1e+100"]),
}


#: a refused file may cost this many times the Python calls of loading two_link: it is
#: read and parsed at most once. Measured: 45 calls (too large: refused by its size)
#: to 3028 (5000 nested brackets), 2.05 times the 1476 of a load; assembling two_link
#: costs 5.2 times its load
FILE_FACTOR = 3.0


@pytest.fixture(scope="module")
def file_budget():
    model.load_scene(SCENES / "two_link.toml")  # what a load imports, imported
    return FILE_FACTOR * python_calls(lambda: model.load_scene(SCENES / "two_link.toml"))


def refused_quickly(path, fragments, budget):
    """One SceneError line naming the file (as messages show names: a long path cut short,
    as a temporary folder of pytest-xdist's worker gives), with the fragments and a fix, in
    at most ``budget`` Python calls."""
    with hang_guard(), pytest.raises(model.SceneError) as err, PythonCalls() as work:
        model.load_scene(path)
    message = str(err.value)
    assert message.startswith(f"{printable(str(path))}:") and "\n" not in message \
        and "Fix:" in message, message
    for fragment in fragments:
        assert fragment in message, message
    assert work.calls <= budget, f"{work.calls} Python calls, more than {budget}"


@pytest.mark.parametrize("case", list(FILE_CASES))
def test_malformed_file_is_one_line_with_the_fix(case, tmp_path, file_budget):
    content, fragments = FILE_CASES[case]
    path = tmp_path / "bad.toml"
    if isinstance(content, str):
        path.write_text(content, encoding="utf-8")
    else:
        path.write_bytes(content)
    refused_quickly(path, fragments, file_budget)


def test_what_is_not_a_scene_file_is_one_line(tmp_path, monkeypatch, file_budget):
    refused_quickly(tmp_path, ["is a directory", "Fix: give the path of a .toml scene file"],
                    file_budget)
    refused_quickly(tmp_path / "none.toml", ["no such scene file", "Fix: check the path"],
                    file_budget)
    refused_quickly(tmp_path / "none.toml" / "x.toml", ["no such scene file"], file_budget)
    fifo = tmp_path / "pipe.toml"
    os.mkfifo(fifo)  # opening it would block until a writer comes: the hang guard's case
    refused_quickly(fifo, ["not a regular file"], file_budget)
    locked = tmp_path / "locked.toml"
    locked.write_text(TWO_LINK)
    real_open = open

    def no_permission(file, *args, **kwargs):  # chmod does not stop root
        if str(file) == str(locked):
            raise PermissionError(13, "Permission denied", str(file))
        return real_open(file, *args, **kwargs)

    monkeypatch.setattr("builtins.open", no_permission)
    refused_quickly(locked, ["cannot read the scene file: permission denied", "Fix: make it"],
                    file_budget)


def test_a_utf8_file_with_a_byte_order_mark_loads(tmp_path):
    path = tmp_path / "bom.toml"
    path.write_bytes(b"\xef\xbb\xbf" + TWO_LINK.encode())
    assert model.load_scene(path).name == "two_link"


def test_whole_floats_still_count_as_integers():
    raw = tomllib.loads(edited("elements = 4", "elements = 4.0"))
    assert model.scene_from_dict(raw).beams["beam1"].elements == 4


@pytest.mark.parametrize("name, value, fragments", [
    ("beam1.elements", 1e9, ["[beams.beam1] elements = 1e+09 is out of range",
                             f"<= {schema.MAX_ELEMENTS}"]),
    ("beam1.elements", 1e20, [f"beam1.elements must be <= {schema.MAX_ELEMENTS}"]),
    ("gravity", float("nan"), ["gravity = nan is not finite"]),
    ("beam1.EI", "abc", ["EI = 'abc' is not a number (parameter beam1.EI)", "Fix: give a number"]),
    ("beam1.length", 1e308, ["beam1.length must be <= 1e+100"]),
    ("solver.method", 3, ["method = 3 is not one of rk4, verlet, dopri5, genalpha"]),
    ("beam9.EI", 1.0, ["unknown parameter 'beam9.EI'", "Fix: did you mean", "beam1.EI"]),
])
def test_bad_parameter_is_one_line_with_the_fix(name, value, fragments):
    with pytest.raises(model.SceneError) as err:
        model.load_scene(SCENES / "two_link.toml", overrides={name: value})
    message = str(err.value)
    assert message.startswith(f"{SCENES / 'two_link.toml'}:") and "\n" not in message
    assert "Fix:" in message
    for fragment in fragments:
        assert fragment in message, message
