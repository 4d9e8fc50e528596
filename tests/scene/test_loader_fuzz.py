"""Property-based tests of the scene loader: whatever a file or a dict holds, it
gives a scene or one SceneError line naming the file, never another exception, and
costs about what loading a shipped scene costs (a work count: Python calls)."""
import copy
import tomllib

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import model
from support.models import SCENES, PythonCalls, hang_guard, python_calls
from model.scene import schema
from model.scene.parameters import scene_parameter_names

NAMES = ["two_link", "two_link_torque", "cantilever", "four_bar", "spin_up"]
FILES = {n: (SCENES / f"{n}.toml").read_bytes() for n in NAMES}
RAWS = {n: tomllib.loads(FILES[n].decode()) for n in NAMES}

# no deadline: the work of each example is counted instead (scene_or_error)
FUZZ = settings(max_examples=300, deadline=None, database=None,
                suppress_health_check=[HealthCheck.too_slow])
#: an example may cost this many times the Python calls of loading the costliest shipped
#: scene (2121 calls). Measured over the 1200 examples of this file, three runs: at most
#: 1.01 times (2143 calls); assembling a scene costs about 5 times its load
FUZZ_FACTOR = 4.0

# Every key the schema knows, so that mutations hit real keys as well as unknown ones.
KEYS = sorted({k.name for s in (schema.SCENE, schema.SOLVER, schema.EXPERIMENT, schema.BEAM,
                                schema.JOINT) for k in s.keys}
              | {k.name for t in schema.JOINT_TYPES.values() for k in t.keys})

EXTREMES = st.sampled_from([
    float("nan"), float("inf"), -float("inf"), 1e400, 1e308, -1e308, 1e300, 1e101, 1e20, 1e9,
    5e-324, 0.0, -0.0, -1.0, 4.0, 4.5, 0, 1, 2, -1, 4096, 4097, 2**31, 2**63, 10**400, -10**400,
    True, False, "", "rk4", "genalpha", "free", "spring", "motion", "clamp", "torque", "ground",
    "beam1.end", "beam1.start", "beam2.end", "beam1.middle", "crank.end", "stretch", "paper",
    "a\nb", "\x1b[31m", "x" * 500])
SCALARS = st.one_of(EXTREMES, st.floats(), st.integers(), st.booleans(), st.text(max_size=12),
                    st.datetimes())
VALUES = st.recursive(SCALARS, lambda inner: st.lists(inner, max_size=4)
                      | st.dictionaries(st.text(max_size=6), inner, max_size=3), max_leaves=6)


def _shipped_load_calls():
    for name in NAMES:  # what a load imports, imported
        model.load_scene(SCENES / f"{name}.toml")
    return max(python_calls(lambda: model.load_scene(SCENES / f"{name}.toml")) for name in NAMES)


BUDGET = FUZZ_FACTOR * _shipped_load_calls()


def scene_or_error(load, source):
    """``load()`` gives a scene, or a SceneError in one line that starts with the source,
    within BUDGET Python calls."""
    try:
        with hang_guard(), PythonCalls() as work:
            scene = load()
    except model.SceneError as exc:
        message = str(exc)
        assert message.startswith(f"{source}:"), message
        assert "\n" not in message and "\r" not in message, message
        scene = None
    else:
        assert isinstance(scene, model.Scene)
    assert work.calls <= BUDGET, f"{work.calls} Python calls, more than {BUDGET}"
    return scene


def tables(raw):
    """(description, table) for every table of a raw scene a key could be set in."""
    yield "top", raw
    for name in ("solver", "experiment"):
        if isinstance(raw.get(name), dict):
            yield name, raw[name]
    for name in ("beams", "joints"):
        group = raw.get(name)
        if isinstance(group, dict):
            yield name, group
            for entry, t in group.items():
                if isinstance(t, dict):
                    yield f"{name}.{entry}", t


@FUZZ
@given(data=st.data())
def test_mutated_scene_dicts_load_or_fail_clearly(data):
    raw = copy.deepcopy(RAWS[data.draw(st.sampled_from(NAMES))])
    for _ in range(data.draw(st.integers(1, 4))):
        _, table = data.draw(st.sampled_from(list(tables(raw))))
        key = data.draw(st.sampled_from(sorted(set(table) | set(KEYS))) | st.text(max_size=8))
        if key in table and data.draw(st.booleans()):
            del table[key]
        else:
            table[key] = data.draw(VALUES)
    scene_or_error(lambda: model.scene_from_dict(raw, source="fuzz.toml"), "fuzz.toml")


@FUZZ
@given(data=st.data())
def test_random_parameters_load_or_fail_clearly(data):
    raw = RAWS[data.draw(st.sampled_from(NAMES))]
    names = st.sampled_from(scene_parameter_names(raw)) | st.text(max_size=12)
    overrides = data.draw(st.dictionaries(names, VALUES, min_size=1, max_size=4))
    scene_or_error(lambda: model.scene_from_dict(raw, source="fuzz.toml", overrides=overrides),
                   "fuzz.toml")


@pytest.fixture(scope="module")
def scene_file(tmp_path_factory):
    return tmp_path_factory.mktemp("fuzz") / "fuzz.toml"


@FUZZ
@given(blob=st.binary(max_size=4000))
def test_random_bytes_load_or_fail_clearly(scene_file, blob):
    scene_file.write_bytes(blob)
    scene_or_error(lambda: model.load_scene(scene_file), str(scene_file))


TOKENS = st.sampled_from([b"1e400", b"-1e400", b"nan", b"inf", b"1e20", b"1e9", b"1e300",
                          b"0", b"-1", b"true", b"4.5", b"[", b"]", b"[[", b"{", b"}", b'"',
                          b"'", b"=", b".", b",", b"\n", b"#", b"\x00", b"\xff", b"\xc3",
                          b"\xef\xbb\xbf", b"[beams.x]\n", b"elements = ", b"type = ",
                          b"1" + b"0" * 400, b"[" * 600])


@FUZZ
@given(data=st.data())
def test_mutated_scene_files_load_or_fail_clearly(scene_file, data):
    blob = bytearray(FILES[data.draw(st.sampled_from(NAMES))])
    for _ in range(data.draw(st.integers(1, 4))):
        at = data.draw(st.integers(0, len(blob)))
        kind = data.draw(st.sampled_from(["insert", "replace", "delete", "truncate"]))
        piece = data.draw(TOKENS | st.binary(min_size=1, max_size=6))
        if kind == "insert":
            blob[at:at] = piece
        elif kind == "replace":
            blob[at:at + len(piece)] = piece
        elif kind == "delete":
            del blob[at:at + data.draw(st.integers(1, 40))]
        else:
            del blob[at:]
    scene_file.write_bytes(bytes(blob))
    scene_or_error(lambda: model.load_scene(scene_file), str(scene_file))
