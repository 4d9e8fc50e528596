"""The schema of scene keys: the loader, the dataclasses, the parameters and the
key reference in docs/scenes.md all describe the keys it holds, and loading a scene needs none of the
compiled kernels."""
import copy
import dataclasses
import subprocess
import sys
import textwrap
import tomllib

import pytest

import model
from support.models import ROOT, SCENES, load
from flexbeam_tools import schema_doc
from model.scene import schema
from model.scene.parameters import model_parameters
from model.scene.reader import Beam, Experiment, Joint, Scene, Solver

RAW = tomllib.loads((SCENES / "two_link.toml").read_text())


def test_the_docs_key_reference_is_the_rendered_schema():
    page = (ROOT / "docs" / "scenes.md").read_text()
    assert schema_doc.TARGET == ROOT / "docs" / "scenes.md"
    begin, end = page.index(schema_doc.BEGIN), page.index(schema_doc.END)
    assert page[begin:end + len(schema_doc.END)] + "\n" == schema_doc.markdown(), \
        "docs/scenes.md's scene keys differ from model/scene/schema.py: run " \
        "python -m flexbeam_tools.schema_doc --write"



def test_writing_the_reference_replaces_only_the_text_between_the_markers(tmp_path):
    page = tmp_path / "scenes.md"
    page.write_text(f"intro\n\n{schema_doc.BEGIN}\nstale keys\n{schema_doc.END}\nafter\n")
    schema_doc.write(page)
    assert page.read_text() == "intro\n\n" + schema_doc.markdown() + "after\n"

def test_every_key_is_rendered_in_the_reference():
    text = schema_doc.markdown()
    sections = [schema.SCENE, schema.SOLVER, schema.EXPERIMENT, schema.BEAM, schema.JOINT,
                schema.LOAD, schema.BODY]
    keys = [k for s in sections for k in s.keys]
    keys += [k for t in schema.JOINT_TYPES.values() for k in t.keys]
    for k in keys:
        assert f"| `{k.name}` |" in text, k.name
    for name in schema.METHODS:
        assert f'`"{name}"`' in text


def test_integrator_names_are_the_schemas():
    from model.run.integrators import METHODS
    assert list(METHODS) == list(schema.METHODS)
    assert list(schema.SOLVER["method"].choices) == list(METHODS)


def _fields(cls):
    return {f.name: f for f in dataclasses.fields(cls)}


def _read_keys(section):
    """The keys a section reads into its dataclass (not the alternative spellings)."""
    return [k for k in section.keys if not k.instead_of and k.type != schema.TABLE]


@pytest.mark.parametrize("cls, section", [(Solver, schema.SOLVER),
                                          (Experiment, schema.EXPERIMENT)])
def test_section_dataclasses_have_one_field_per_key_with_its_default(cls, section):
    fields = _fields(cls)
    assert list(fields) == [k.name for k in _read_keys(section)]
    for k in _read_keys(section):
        assert fields[k.name].default == section.default(k.name), k.name
    assert Experiment().stop_time == Experiment().start_time + 1.0


def test_scene_beam_and_joint_defaults_are_the_schemas():
    scene = _fields(Scene)
    for k in _read_keys(schema.SCENE):
        if k.name != "name":  # from the file name
            assert scene[k.name].default == schema.SCENE.default(k.name), k.name
    beam = _fields(Beam)
    for k in _read_keys(schema.BEAM):
        assert k.name in beam, k.name
        if k.default is not schema.REQUIRED:
            assert beam[k.name].default == k.default, k.name
    joint = _fields(Joint)
    for t in schema.JOINT_TYPES.values():
        for k in _read_keys(schema.joint_section(t.name)):
            assert k.name in joint, k.name
            if k.default not in (schema.REQUIRED, None) and k.name not in ("type", "parent"):
                assert joint[k.name].default == k.default, k.name


def test_defaults_apply_when_keys_are_left_out():
    s = model.scene_from_dict(RAW)
    assert s.solver == Solver(method="rk4", dt=2.5e-4)  # the file sets only these two
    assert (s.solver.max_steps, s.solver.energy_tolerance) == (20_000_000, 2e-2)
    assert (s.axial, s.mass_matrix, s.bending) == ("stretch", "hermite", "corotational")
    assert s.beams["beam1"].damping == 0.0 and s.joints["joint1"].reference != 0.0
    raw = copy.deepcopy(RAW)
    del raw["experiment"]["stop_time"]
    raw["experiment"]["start_time"] = 3.0
    assert model.scene_from_dict(raw).experiment.stop_time == 4.0


# The FMU's parameters of two_link before the schema: their names, types and
# order (the value references) must not move.
TWO_LINK_PARAMETERS = (
    ["gravity", "axial", "mass_matrix", "bending", "solver.method", "solver.dt",
     "solver.rtol", "solver.atol", "solver.rho_inf"]
    + [f"{b}.{k}" for b in ("beam1", "beam2")
       for k in ("length", "mass", "EI", "EA", "damping", "elements")]
    + ["joint1.angle0", "joint2.angle0"])


def test_parameters_keep_their_order_and_new_ones_come_last():
    params = model_parameters(load("two_link"))
    names = [p.name for p in params]
    assert names[:len(TWO_LINK_PARAMETERS)] == TWO_LINK_PARAMETERS
    assert names[len(TWO_LINK_PARAMETERS):] == ["solver.max_steps", "solver.energy_tolerance",
                                               "solver.max_work"]
    types = {p.name: p.type for p in params}
    assert types["beam1.elements"] == types["solver.max_steps"] == "Integer"
    assert types["solver.method"] == "String" and types["solver.energy_tolerance"] == "Real"
    units = {p.name: p.unit for p in params}
    assert (units["gravity"], units["beam1.EI"], units["joint2.angle0"]) == ("m/s2", "N.m2", "rad")


@pytest.mark.parametrize("name", ["two_link", "spin_up", "four_bar", "cantilever"])
def test_every_parameter_can_be_set_by_name(name):
    """Each parameter set to a new value lands in the scene (and only there)."""
    m = load(name)
    raw = tomllib.loads((SCENES / f"{name}.toml").read_text())
    for p in model_parameters(m):
        if p.type == "String":
            choices = schema.SCENE[p.name].choices if p.name in schema.SCENE else \
                schema.SOLVER[p.name.split(".")[1]].choices
            value = [c for c in choices if c != p.value][0]
        elif p.type == "Integer":
            value = p.value + 1
        else:
            value = 0.5 if p.name.endswith("rho_inf") else p.value * 1.25 + 0.125
        s = model.scene_from_dict(raw, overrides={p.name: value})
        head, _, key = p.name.rpartition(".")
        owner = s if not head else s.solver if head == "solver" else \
            s.beams.get(head) or s.joints[head]
        assert getattr(owner, key) == pytest.approx(value), p.name


def test_new_solver_keys_are_checked():
    for value, text in [(0, "solver.max_steps must be >= 1"),
                        (2**31, "must be <= 2147483647 (the largest FMI Integer)"),
                        (1.5, "max_steps = 1.5 is not an integer")]:
        with pytest.raises(model.SceneError, match=text.replace("(", r"\(").replace(")", r"\)")):
            model.scene_from_dict(RAW, overrides={"solver.max_steps": value})
    with pytest.raises(model.SceneError, match="solver.energy_tolerance must be > 0"):
        model.scene_from_dict(RAW, overrides={"solver.energy_tolerance": 0.0})
    s = model.scene_from_dict(RAW, overrides={"solver.max_steps": 1000,
                                              "solver.energy_tolerance": 0.5})
    assert (s.solver.max_steps, s.solver.energy_tolerance) == (1000, 0.5)


SCENE_ONLY = """
    import sys, tomllib, types
    sys.path.insert(0, {root!r})
    {setup}
    import model.scene.reader, model.scene.parameters
    raw = tomllib.loads(open({scene!r}).read())
    scene = model.scene.reader.scene_from_dict(raw, overrides={{"beam1.EI": 2e3}})
    assert scene.beams["beam1"].EI == 2e3
    heavy = sorted(m for m in sys.modules
                   if m.split(".")[0] in {forbidden!r} or
                   m.startswith("model.run.integrators") or m == "model.physics.kernels")
    print(heavy)
    assert not heavy, heavy
"""


def _run(setup, forbidden):
    code = textwrap.dedent(SCENE_ONLY).format(root=str(ROOT), scene=str(SCENES / "two_link.toml"),
                                              setup=setup, forbidden=forbidden)
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=300)


def test_the_scene_modules_import_no_kernels():
    """The scene wing's reader, schema and parameters on their own (the package's
    __init__ bypassed): no numba, numpy, scipy or integrators."""
    bypass = "pkg = types.ModuleType('model'); pkg.__path__ = [sys.path[0] + '/model']; " \
             "sys.modules['model'] = pkg"
    proc = _run(bypass, ("numba", "numpy", "scipy"))
    assert proc.returncode == 0, proc.stdout + proc.stderr



def test_every_bending_measure_says_whether_it_has_a_chord_frame_floor():
    """The validity monitor reads it (model.arrays.chord_floor): only the measures linear
    in the beam's chord frame are watched."""
    assert set(schema.CHORD_FRAME_FLOOR) == set(schema.SCENE["bending"].choices)
    floors = {b for b, floor in schema.CHORD_FRAME_FLOOR.items() if floor}
    assert floors == {"paper", "five_point"}
    for bending in schema.CHORD_FRAME_FLOOR:
        assert load("two_link", bending=bending).arrays.chord_floor == (bending in floors)
