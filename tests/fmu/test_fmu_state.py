"""FMU state: fmi2GetFMUstate/SetFMUstate and (de)serialization give bit-identical
continuations, also into a fresh instance and with non-default parameters."""
import numpy as np
import pytest

from support.fmu import OK, Slave, fmu_path, output_names, run_loop

H = 1e-3


def _stepped(slave, k0, n, torque=None):
    names = output_names(slave.md)
    inputs = (lambda t: {"joint1.torque": torque(t)}) if torque else None
    return run_loop(slave, names, H, n, inputs, k0=k0)[1:]


# run_loop steps on t0 + k h with t0 = k0 h; from a restored state the first step starts at
# the restored time k0 h exactly, as an uninterrupted run's step k0 does (both k0 * 1e-3).
def test_get_set_fmu_state_continues_bit_identically():
    s = Slave(fmu_path("two_link"), "state_a")
    s.init(reals={"gravity": 7.0})
    _stepped(s, 0, 150)
    saved = s.fmu.getFMUstate()
    at_save = s.get(output_names(s.md))
    first = _stepped(s, 150, 200)
    s.fmu.setFMUstate(saved)
    assert np.array_equal(s.get(output_names(s.md)), at_save)
    second = _stepped(s, 150, 200)
    s.fmu.setFMUstate(saved)  # a state can be restored more than once
    third = _stepped(s, 150, 200)
    s.fmu.freeFMUstate(saved)
    s.free()
    assert np.array_equal(first, second) and np.array_equal(first, third)
    assert not np.array_equal(first[0], first[-1])


def test_state_includes_inputs():
    torque = lambda t: 10.0 * np.cos(7 * t)
    s = Slave(fmu_path("two_link_torque"), "state_in")
    s.init()
    _stepped(s, 0, 100, torque)
    s.set({"joint1.torque": -3.0})
    saved = s.fmu.getFMUstate()
    s.set({"joint1.torque": 50.0})
    s.fmu.setFMUstate(saved)
    assert s.get(["joint1.torque"])[0] == -3.0
    a = [s.step(100 * H, H)] + list(_stepped(s, 101, 50, torque)[-1])
    s.fmu.setFMUstate(saved)
    b = [s.step(100 * H, H)] + list(_stepped(s, 101, 50, torque)[-1])
    s.free()
    assert a == b and a[0] == OK


@pytest.mark.parametrize("params", [{}, {"gravity": 3.0, "beam2.EI": 2.0e3}])
def test_serialized_state_restores_bit_identically_also_in_a_fresh_instance(params):
    s = Slave(fmu_path("two_link"), "ser_a")
    s.init(reals=params)
    _stepped(s, 0, 120)
    state = s.fmu.getFMUstate()
    data = s.fmu.serializeFMUstate(state)
    s.fmu.freeFMUstate(state)
    assert isinstance(data, bytes) and len(data) > 100
    reference = _stepped(s, 120, 150)
    # into the same instance, after it went on
    restored = s.fmu.deSerializeFMUstate(data)
    s.fmu.setFMUstate(restored)
    s.fmu.freeFMUstate(restored)
    again = _stepped(s, 120, 150)
    s.free()
    # into a fresh instance that was never initialized: it rebuilds the model with the
    # saved parameters (and keeps them as its parameter values)
    f = Slave(fmu_path("two_link"), "ser_fresh")
    restored = f.fmu.deSerializeFMUstate(data)
    f.fmu.setFMUstate(restored)
    f.fmu.freeFMUstate(restored)
    assert f.fmu.getReal([f.vr["gravity"]]) == [params.get("gravity", 9.81)]
    fresh = _stepped(f, 120, 150)
    f.free()
    assert np.array_equal(reference, again)
    assert np.array_equal(reference, fresh)


def test_state_of_another_scene_is_refused_clearly():
    a = Slave(fmu_path("two_link"), "other_a")
    a.init()
    data = a.fmu.serializeFMUstate(a.fmu.getFMUstate())
    a.free()
    b = Slave(fmu_path("two_link_torque"), "other_b")
    b.init()
    state = b.fmu.deSerializeFMUstate(data)
    with pytest.raises(Exception):
        b.fmu.setFMUstate(state)
    assert any("not a state of this FMU" in m and "two_link" in m for m in b.errors())
    b.free()
