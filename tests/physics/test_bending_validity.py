"""The default bending measure is right where it claims to be, and the chord-frame
measures chosen explicitly warn where they are not.

On the torque-driven arm of tests/support/torque_arm.py (two soft links, a geared shoulder
rotor, friction at both joints, an offset payload, smooth joint torques) the chord
deflection stays near 0.05 L while the end tangents of link 1 turn 0.25 rad from its
chord: five_point, then the default, was 7 to 22 % off in link 1's flexural
displacement at 8 to 64 elements, the error growing with the mesh, and the validity
monitor, watching the chord deflection alone, said nothing at 8 elements (0.049 L)
(python benchmarks/studies/bending.py --parts arm)."""
import numpy as np
import pytest

from model.run.segment import END_ANGLE_BOUND
from model.scene import schema
from support.torque_arm import arm, run

T_END = 0.35  # s: past the peak of link 1's bending (0.28 s)
FLEX = "beam1.flex.displacement"


@pytest.fixture(scope="module")
def reference():
    """Link 1's flexural displacement under corotational at 64 elements (its own 32-to-64
    difference: 3e-6 of the peak)."""
    t, rows, sim = run(arm(64, "corotational"), T_END)
    return rows[:, sim.output_index[FLEX]]


@pytest.mark.slow
@pytest.mark.parametrize("elements", [8, 16, 32])
def test_the_default_measure_is_right_on_a_torque_driven_arm_or_warns(reference, elements):
    assert schema.SCENE.default("bending") == "corotational"
    t, rows, sim = run(arm(elements), T_END)
    error = np.max(np.abs(rows[:, sim.output_index[FLEX]] - reference))
    assert sim.warnings or error < 0.01 * np.max(np.abs(reference))
    assert error < 1e-4 * np.max(np.abs(reference))  # corotational: measured 4e-5 at 8


@pytest.mark.parametrize("bending", ["five_point", "paper"])
def test_a_chord_frame_measure_warns_where_the_end_tangents_turn_from_the_chord(bending):
    """Chosen explicitly, a chord-frame measure on the arm warns, and names its end
    tangents' angle to the chord."""
    t, rows, sim = run(arm(8, bending), T_END)
    assert sim.max_end_angle > END_ANGLE_BOUND
    assert len(sim.warnings) == 1 and sim.warnings[0].startswith("validity warning")
    assert "end tangent" in sim.warnings[0] and "'corotational'" in sim.warnings[0]


def test_every_measure_records_the_end_angles_and_the_default_does_not_warn():
    t, rows, sim = run(arm(8), 0.3)
    assert sim.max_end_angle > END_ANGLE_BOUND and sim.warnings == []
    straight = run(arm(8), 1e-3)[2]
    assert straight.max_end_angle < 1e-3
