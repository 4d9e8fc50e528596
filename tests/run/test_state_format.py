"""Saved states can only be read as numbers: a crafted pickle never runs, damaged or
forged bytes are refused with a message saying why and leave the instance as it was,
and a valid state continues bit-identically.

Most tests drive the FMU's slave class in this process (the same four state methods
fmi2GetFMUstate, fmi2SetFMUstate and the (de)serialization call), so they can check
the exception and the instance after it; the FMPy tests check the built FMU in a
child process and assert only what holds whatever the FMU's binary does with a
refusal: not fmi2OK, and no code run."""
import hashlib
import importlib.util
import json
import os
import pickle
import shutil
import struct
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import model
from support.models import ROOT, SCENES, load
from model import state_format as sf

SCENE_DIGEST = b"\x11" * 32


def _slave_module():
    """The slave package of fmu_src, imported in this process as the FMU's runtime does
    (it imports the model package of its resources under a name unique to its sources)."""
    folder = ROOT / "fmu_src" / "flexbeam_fmu"
    spec = importlib.util.spec_from_file_location("state_tests_slave_package",
                                                  folder / "__init__.py",
                                                  submodule_search_locations=[str(folder)])
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return importlib.import_module(f"{spec.name}.slave")


SLAVE = _slave_module()


@pytest.fixture(scope="module")
def resources(tmp_path_factory):
    folder = tmp_path_factory.mktemp("resources")
    shutil.copy(SCENES / "two_link_torque.toml", folder / SLAVE.SCENE_FILE)
    shutil.copytree(ROOT / "model", folder / "model", ignore=shutil.ignore_patterns("__pycache__"))
    return folder


def new_slave(resources, name="s"):
    slave = SLAVE.Slave(str(resources), name)
    assert slave.setup("fmi2SetupExperiment", 0.0, None) == SLAVE.OK and slave.exit_initialization("fmi2ExitInitializationMode") == SLAVE.OK
    assert slave.initialized
    return slave


def stepped(slave, t0, n, h=1e-3):
    rows = []
    for k in range(n):
        assert slave.step("fmi2DoStep", t0 + k * h, h) == SLAVE.OK
        rows.append(slave.sim.outputs.copy())
    return np.array(rows)


def saved(slave):
    """fmi2GetFMUstate's bytes."""
    out = []
    assert slave.save_state("fmi2GetFMUstate", out) == SLAVE.OK
    return out[0]


def refused(call, *args, why):
    """The slave call is refused with fmi2Error, its last message saying ``why``."""
    slave = call.__self__
    status = call(*args)
    message = slave.messages[-1][2] if slave.messages else ""
    slave.messages.clear()
    return status == SLAVE.ERROR and why in message


class Payload:
    """Unpickling this creates the marker file: code execution, if it ever happens."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return (open, (self.marker, "w"))


def snapshot(slave):
    return (slave.sim, slave.sim.time, slave.sim.state.copy(), slave.sim.outputs.copy(),
            list(slave.params), slave.initialized)


def assert_unchanged(slave, before):
    sim, time, state, outputs, params, initialized = before
    assert slave.sim is sim and slave.sim.time == time
    assert np.array_equal(slave.sim.state, state)
    assert np.array_equal(slave.sim.outputs, outputs)
    assert slave.params == params and slave.initialized == initialized


# -- the format itself -----------------------------------------------------------------
@pytest.mark.parametrize("method", ["rk4", "verlet", "genalpha", "dopri5"])
def test_round_trip_continues_bit_identically(method):
    m = load("two_link", **{"solver.method": method, "solver.dt": 2e-4})
    sim = model.Simulation(m)
    for k in range(1, 41):
        sim.advance(k * 1e-3)
    data = sf.encode(sim.get_state(), SCENE_DIGEST)
    reference = []
    for k in range(41, 81):
        sim.advance(k * 1e-3)
        reference.append(sim.outputs.copy())
    sim.set_state(sf.decode(data, SCENE_DIGEST))
    again = []
    for k in range(41, 81):
        sim.advance(k * 1e-3)
        again.append(sim.outputs.copy())
    assert np.array_equal(reference, again)
    assert not np.array_equal(reference[0], reference[-1])


def test_writer_refuses_anything_but_plain_data(tmp_path):
    for bad in ({"x": Payload(tmp_path / "m")}, [np.zeros(3, dtype=np.float32)], {1: 2.0},
                (2 ** 70,)):
        with pytest.raises(TypeError):
            sf.encode(bad, SCENE_DIGEST)


@pytest.mark.parametrize("damage, why", [
    (lambda d: d[:20], "truncated"),
    (lambda d: d[:-1], "truncated"),
    (lambda d: d + b"\0", "unexpected bytes"),
    (lambda d: b"X" + d[1:], "wrong magic"),
    (lambda d: d[:8] + struct.pack("<I", 99) + d[12:], "version 99"),
    (lambda d: d[:60] + bytes([d[60] ^ 1]) + d[61:], "checksum mismatch"),
])
def test_damaged_bytes_are_refused_saying_why(damage, why):
    data = sf.encode({"a": np.arange(4.0), "n": 3}, SCENE_DIGEST)
    with pytest.raises(sf.StateFormatError, match=why):
        sf.decode(damage(data), SCENE_DIGEST)


def test_other_scene_or_model_code_is_refused():
    data = sf.encode((1.0,), SCENE_DIGEST)
    with pytest.raises(sf.StateFormatError, match="wrong scene digest"):
        sf.decode(data, b"\x22" * 32)
    with pytest.raises(sf.StateFormatError, match="wrong model digest"):
        sf.decode(sf.encode((1.0,), SCENE_DIGEST, b"\x33" * 32), SCENE_DIGEST)


def test_non_finite_values_are_refused_even_with_a_valid_checksum():
    for value in ({"x": float("nan")}, {"a": np.array([1.0, np.inf])}):
        with pytest.raises(sf.StateFormatError, match="non-finite"):
            sf.decode(sf.encode(value, SCENE_DIGEST), SCENE_DIGEST)


def test_simulation_refuses_a_state_of_other_sizes_and_keeps_its_own():
    sim = model.Simulation(load("two_link"))
    sim.advance(1e-3)
    other = model.Simulation(load("two_link", **{"beam1.elements": 6})).get_state()
    state = sim.state.copy()
    with pytest.raises(sf.StateFormatError, match="wrong sizes"):
        sim.set_state(other)
    assert np.array_equal(sim.state, state) and sim.time == 1e-3


# -- the FMU's state methods (slave class in this process) ---------------------------
def test_pickle_payload_is_refused_and_never_runs(resources, tmp_path):
    marker = tmp_path / "marker"
    data = pickle.dumps(Payload(marker))
    slave = new_slave(resources)
    assert refused(slave.check_state_bytes, "fmi2DeSerializeFMUstate", data, why="wrong magic")
    stepped(slave, 0.0, 5)
    before = snapshot(slave)
    assert refused(slave.restore_state, "fmi2SetFMUstate", data, why="fmi2SetFMUstate refused")
    assert_unchanged(slave, before)
    assert not marker.exists()
    stepped(slave, 5e-3, 3)  # still usable


def test_nan_filled_state_is_refused_and_the_instance_kept(resources):
    slave = new_slave(resources)
    stepped(slave, 0.0, 5)
    state_dict = sf.decode(saved(slave), slave.scene_digest)
    time, state, *rest = state_dict["sim"]
    forged = {**state_dict, "sim": (time, np.full_like(state, np.nan), *rest)}
    before = snapshot(slave)
    # written by this FMU's own writer, so the checksum and digests are right
    data = sf.encode(forged, slave.scene_digest)
    assert refused(slave.restore_state, "fmi2SetFMUstate", data, why="non-finite")
    assert_unchanged(slave, before)
    # finite but absurd: positions of 1e300 m give infinite energies
    forged = {**state_dict, "sim": (time, np.full_like(state, 1e300), *rest)}
    assert refused(slave.restore_state, "fmi2SetFMUstate", sf.encode(forged, slave.scene_digest),
                   why="infinite or NaN outputs")
    assert_unchanged(slave, before)


def test_fmu_state_round_trip_including_parameters(resources):
    a = new_slave(resources, "a")
    stepped(a, 0.0, 20)
    data = saved(a)
    reference = stepped(a, 20e-3, 30)
    fresh = SLAVE.Slave(str(resources), "b")
    assert fresh.check_state_bytes("fmi2DeSerializeFMUstate", data) == SLAVE.OK and fresh.restore_state("fmi2SetFMUstate", data) == SLAVE.OK
    assert fresh.initialized and fresh.sim.time == pytest.approx(20e-3)
    assert np.array_equal(stepped(fresh, 20e-3, 30), reference)


def _valid_state(resources, name):
    slave = new_slave(resources, name)
    stepped(slave, 0.0, 10)
    return slave, saved(slave)


@pytest.fixture(scope="module")
def fuzzed(resources):
    return _valid_state(resources, "fuzz")


def _mutate(data, edits):
    data = bytearray(data)
    for kind, where, value in edits:
        i = where % (len(data) + 1)
        if kind == "flip" and i < len(data):
            data[i] ^= value or 1
        elif kind == "insert":
            data[i:i] = bytes([value])
        elif kind == "delete":
            del data[i:i + 1 + value % 8]
        elif kind == "truncate":
            del data[i:]
    return bytes(data)


def _reseal(data):
    """The same bytes with the payload length and the checksum made consistent again:
    what a forger can always do, so that the payload parser itself meets the damage."""
    body = data[:-32] if len(data) > 32 else data
    header = sf._HEADER.size
    if len(body) >= header:
        body = body[:header - 8] + struct.pack("<Q", len(body) - header) + body[header:]
    return body + hashlib.sha256(body).digest()


EDITS = st.lists(st.tuples(st.sampled_from(["flip", "insert", "delete", "truncate"]),
                           st.integers(0, 1 << 20), st.integers(0, 255)), min_size=1, max_size=4)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(edits=EDITS, reseal=st.booleans())
def test_fuzzed_states_are_refused_or_give_finite_outputs(fuzzed, edits, reseal):
    """Random byte mutations and truncations, with the checksum left stale or forged:
    either a clear refusal with the instance untouched, or (a forged mutation of a
    value) an accepted state whose outputs are all finite. Never another exception."""
    slave, data = fuzzed
    mutated = _mutate(data, edits)
    if reseal:
        mutated = _reseal(mutated)
    before = snapshot(slave)
    if slave.check_state_bytes("fmi2DeSerializeFMUstate", mutated) != SLAVE.OK:
        assert "fmi2DeSerializeFMUstate refused" in slave.messages.pop()[2]
        assert_unchanged(slave, before)  # refused by the layout check
        return
    if slave.restore_state("fmi2SetFMUstate", mutated) != SLAVE.OK:
        assert "fmi2SetFMUstate refused" in slave.messages.pop()[2]
        assert_unchanged(slave, before)
        return
    assert np.all(np.isfinite(slave.sim.outputs))
    assert slave.step("fmi2DoStep", slave.sim.time, 1e-3) in (SLAVE.OK, SLAVE.WARNING, SLAVE.DISCARD,
                                                  SLAVE.ERROR)
    slave.messages.clear()
    assert np.all(np.isfinite(slave.sim.outputs))
    assert slave.restore_state("fmi2SetFMUstate", data) == SLAVE.OK  # back to the valid state for the next example


# -- the built FMU through FMPy (child process) ------------------------------------------
FMPY_CHILD = textwrap.dedent("""
    import json, os, sys
    sys.path[:0] = [sys.argv[1], sys.argv[2]]
    from support.fmu import OK, Slave, fmu_path
    from fmpy.fmi1 import FMICallException
    cases = json.loads(sys.argv[3])
    path = fmu_path("two_link")
    results = []
    for i, hexdata in enumerate(cases):
        s = Slave(path, f"child{i}")
        s.init()
        try:
            state = s.fmu.deSerializeFMUstate(bytes.fromhex(hexdata))
            s.fmu.setFMUstate(state)
            results.append(OK)
        except FMICallException as exc:
            results.append(exc.status)  # the instance may be gone: never touched again
    print(json.dumps(results), flush=True)
    os._exit(0)
""")


def _fmpy_statuses(cases, tmp_path):
    script = tmp_path / "child.py"
    script.write_text(FMPY_CHILD)
    out = subprocess.run([sys.executable, str(script), str(ROOT / "tests"), str(ROOT),
                          json.dumps([c.hex() for c in cases])], capture_output=True,
                         text=True, timeout=600, cwd=tmp_path,
                         env=dict(os.environ, OPENBLAS_NUM_THREADS="1"))
    assert out.returncode == 0, out.stderr[-2000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_fmu_refuses_pickle_and_damaged_states(tmp_path, resources):
    marker = tmp_path / "marker"
    _, valid = _valid_state(resources, "other")  # a two_link_torque state: another scene
    forged = _reseal(_mutate(valid, [("flip", 200, 7)]))
    cases = [pickle.dumps(Payload(marker)), b"", valid[:100], _mutate(valid, [("flip", 90, 1)]),
             forged, valid]
    statuses = _fmpy_statuses(cases, tmp_path)
    assert all(status != 0 for status in statuses), statuses  # 0: fmi2OK
    assert not marker.exists()
