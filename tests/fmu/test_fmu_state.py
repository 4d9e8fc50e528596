"""FMU state: get/set FMU state and (de)serialization give bit-identical continuations,
also into a fresh instance and with non-default parameters, in both FMI versions; the
serialized state of the FMI 2.0 FMU goes on in the FMI 3.0 one."""
import numpy as np
import pytest

from support.fmu import OK, Slave, Slave3, fmu_path, output_names, run_loop

H = 1e-3


def _stepped(slave, k0, n, torque=None):
    names = output_names(slave.md)
    inputs = (lambda t: {"joint1.torque": torque(t)}) if torque else None
    return run_loop(slave, names, H, n, inputs, k0=k0)[1:]


# run_loop steps on t0 + k h with t0 = k0 h; from a restored state the first step starts at
# the restored time k0 h exactly, as an uninterrupted run's step k0 does (both k0 * 1e-3).
def test_get_set_fmu_state_continues_bit_identically(client, fmu):
    s = client(fmu("two_link"), "state_a")
    s.init(reals={"gravity": 7.0})
    _stepped(s, 0, 150)
    saved = s.get_state()
    at_save = s.get(output_names(s.md))
    first = _stepped(s, 150, 200)
    s.set_state(saved)
    assert np.array_equal(s.get(output_names(s.md)), at_save)
    second = _stepped(s, 150, 200)
    s.set_state(saved)  # a state can be restored more than once
    third = _stepped(s, 150, 200)
    s.free_state(saved)
    s.free()
    assert np.array_equal(first, second) and np.array_equal(first, third)
    assert not np.array_equal(first[0], first[-1])


def test_state_includes_inputs(client, fmu):
    torque = lambda t: 10.0 * np.cos(7 * t)
    s = client(fmu("two_link_torque"), "state_in")
    s.init()
    _stepped(s, 0, 100, torque)
    s.set({"joint1.torque": -3.0})
    saved = s.get_state()
    s.set({"joint1.torque": 50.0})
    s.set_state(saved)
    assert s.get(["joint1.torque"])[0] == -3.0
    a = [s.step(100 * H, H)] + list(_stepped(s, 101, 50, torque)[-1])
    s.set_state(saved)
    b = [s.step(100 * H, H)] + list(_stepped(s, 101, 50, torque)[-1])
    s.free()
    assert a == b and a[0] == OK


@pytest.mark.parametrize("params", [{}, {"gravity": 3.0, "beam2.EI": 2.0e3}])
def test_serialized_state_restores_bit_identically_also_in_a_fresh_instance(params, client, fmu):
    s = client(fmu("two_link"), "ser_a")
    s.init(reals=params)
    _stepped(s, 0, 120)
    state = s.get_state()
    data = s.serialize(state)
    s.free_state(state)
    assert isinstance(data, bytes) and len(data) > 100
    reference = _stepped(s, 120, 150)
    # into the same instance, after it went on
    restored = s.deserialize(data)
    s.set_state(restored)
    s.free_state(restored)
    again = _stepped(s, 120, 150)
    s.free()
    # into a fresh instance that was never initialized: it rebuilds the model with the
    # saved parameters (and keeps them as its parameter values)
    f = client(fmu("two_link"), "ser_fresh")
    restored = f.deserialize(data)
    f.set_state(restored)
    f.free_state(restored)
    assert f.get(["gravity"]) == [params.get("gravity", 9.81)]
    # the bytes of the restored state are the bytes saved
    assert f.serialize(f.get_state()) == data
    fresh = _stepped(f, 120, 150)
    assert f.serialize(f.get_state()) != data  # it stepped on
    f.free()
    assert np.array_equal(reference, again)
    assert np.array_equal(reference, fresh)


def test_state_of_another_scene_is_refused_clearly(client, fmu):
    a = client(fmu("two_link"), "other_a")
    a.init()
    data = a.serialize(a.get_state())
    a.free()
    b = client(fmu("two_link_torque"), "other_b")
    b.init()
    state = b.deserialize(data)
    with pytest.raises(Exception):
        b.set_state(state)
    assert any("not a state of this FMU" in m and "two_link" in m for m in b.errors())
    b.free()


def test_a_state_of_the_fmi2_fmu_goes_on_in_the_fmi3_fmu():
    """One slave, two APIs: the serialized state of the 2.0 FMU of the same sources and
    scene is a state of the 3.0 FMU, and it steps on bit for bit."""
    s2 = Slave(fmu_path("two_link"), "from_fmi2").init()
    names = output_names(s2.md)
    run_loop(s2, names, H, 20)
    data = s2.serialize(s2.get_state())
    expected = run_loop(s2, names, H, 30, k0=20)
    s3 = Slave3(fmu_path("two_link", 3), "to_fmi3")
    s3.set_state(s3.deserialize(data))
    assert np.array_equal(run_loop(s3, names, H, 30, k0=20), expected)
    s2.free()
    s3.free()
