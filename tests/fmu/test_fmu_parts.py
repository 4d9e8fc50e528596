"""The FMUs of the manipulator scenes: bodies, motor joints, gauges and point loads
become FMU variables only in the scenes that have them, the FMUs validate cleanly,
and single_link's FMU reproduces the direct model."""
import fmpy
import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

import build_fmu
import model
from support.fmu import SCENES, fmu_path
from model.scene.parameters import model_parameters

MOTOR = ("rotor_inertia", "gear_ratio", "friction_viscous", "friction_coulomb", "friction_rate")
BODY_OUTPUTS = ("x", "y", "angle", "acceleration.x", "acceleration.y")


def variables(path):
    """{causality: [names]} of an FMU."""
    found = {}
    for v in read_model_description(str(path)).modelVariables:
        found.setdefault(v.causality, []).append(v.name)
    return found


def direct_variables(scene_path):
    m = model.assemble(model.load_scene(scene_path))
    return {"input": m.input_names, "output": model.Simulation(m).output_names,
            "parameter": [p.name for p in model_parameters(m)]}


@pytest.fixture(scope="module")
def loaded_single_link(tmp_path_factory):
    """single_link with a point force at the link's tip."""
    folder = tmp_path_factory.mktemp("loads")
    scene = folder / "single_link_push.toml"
    scene.write_text((SCENES / "single_link.toml").read_text() +
                     '\n[loads.push]\nat = "link.end"\n')
    return scene, build_fmu.build_fmu(scene, folder / "single_link_push.fmu")


def test_single_link_fmu_has_the_part_variables():
    path = fmu_path("single_link")
    v = variables(path)
    assert v["input"] == ["hub.torque"]
    for name in BODY_OUTPUTS:
        assert f"payload.{name}" in v["output"]
    for name in ("link.gauge1.curvature", "link.gauge1.moment", "link.gauge2.moment"):
        assert name in v["output"]
    for name in [f"hub.{k}" for k in MOTOR] + ["payload.mass", "payload.inertia"]:
        assert name in v["parameter"]
    assert {k: v[k] for k in ("input", "output", "parameter")} == \
        direct_variables(SCENES / "single_link.toml")
    assert validate_fmu(str(path)) == []


def test_two_link_payload_fmu_has_two_motors_and_a_body():
    path = fmu_path("two_link_payload")
    v = variables(path)
    assert v["input"] == ["shoulder.torque", "elbow.torque"]
    for joint in ("shoulder", "elbow"):
        assert all(f"{joint}.{k}" in v["parameter"] for k in MOTOR)
    assert all(f"payload.{name}" in v["output"] for name in BODY_OUTPUTS)
    assert {k: v[k] for k in ("input", "output", "parameter")} == \
        direct_variables(SCENES / "two_link_payload.toml")
    assert validate_fmu(str(path)) == []


def test_point_load_fmu_has_force_inputs(loaded_single_link):
    scene, path = loaded_single_link
    v = variables(path)
    assert v["input"] == ["hub.torque", "push.force.x", "push.force.y"]
    assert v["input"] == direct_variables(scene)["input"]
    assert validate_fmu(str(path)) == []


def test_two_link_fmu_has_none_of_the_part_variables():
    v = variables(fmu_path("two_link"))
    names = [n for names in v.values() for n in names]
    assert not [n for n in names if any(part in n for part in
                                        ("payload", "gauge", "rotor", "gear", "friction",
                                         "force.", "acceleration"))]


def test_simulate_fmu_on_single_link_agrees_with_the_direct_model():
    h, n, torque = 1e-3, 200, 0.05
    signal = np.array([(0.0, torque), (1.0, torque)],
                      dtype=[("time", float), ("hub.torque", float)])
    names = ["hub.angle", "link.tip.y", "payload.x", "payload.acceleration.y",
             "link.gauge1.moment", "energy.input_work"]
    res = fmpy.simulate_fmu(str(fmu_path("single_link")), stop_time=n * h, output_interval=h,
                            input=signal, output=names)
    sim = model.Simulation(model.assemble(model.load_scene(SCENES / "single_link.toml")))
    sim.set_input("hub.torque", torque)
    rows = [[sim.output(name) for name in names]]
    for k in range(n):
        sim.advance((k + 1) * h)
        rows.append([sim.output(name) for name in names])
    fmu = np.column_stack([res[name] for name in names])
    assert fmu.shape == (n + 1, len(names))
    assert np.abs(fmu[-1]).min() > 0  # every compared output moved
    # at t = 0 the FMU's accelerations already answer the torque FMPy set before the
    # first step (a direct feedthrough); the direct model's are from before set_input
    rows = np.array(rows)
    k = names.index("payload.acceleration.y")
    np.testing.assert_allclose(np.delete(fmu[0], k), np.delete(rows[0], k), rtol=0, atol=1e-12)
    np.testing.assert_allclose(fmu[1:], rows[1:], rtol=0, atol=1e-12)
