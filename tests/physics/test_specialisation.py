"""The kernels compiled per configuration (model/physics/compiled.py, Specialising;
model/physics/parts.py): a scene's kernels against the composition with every feature
(which the rest of the suite runs: tests/conftest.py), and what a configuration is made
of.

A feature a scene lacks is left out of its kernels; compiled in, it would find nothing
to do (no joint of its kind, no load, no body), so the kernels of the scene's own
configuration and those of the configuration with every feature must give the same
bits: the evaluation (accelerations, powers, energy), the outputs and the tangent, at a
bent, moving state with inputs applied. A feature left out that the scene has changes
them (the rule that says when a scene has it is then wrong), and so does a stand-in of
an absent feature that is not neutral."""
import copy
import subprocess
import sys
import tomllib

import numpy as np
import pytest

from support.models import ROOT, SCENES as SCENE_FILES, from_dict, load
from model.physics.compiled import entry_point
from model.physics.kernels import evaluate
from model.physics.outputs import compute_outputs, output_table
from model.physics.parts import FEATURES, configuration, scene_features
from model.physics.tangent import tangent_at, tangent_data

#: each feature present in one and absent in the other (each scene's own configuration
#: is a compile of its own): spin_up with a damped beam and a tip force (hubs, loads),
#: single_link (joints, rotors, bodies, gauges)
SCENES = ("spin_up_pushed", "single_link")


def scene(name):
    if name == "spin_up_pushed":
        raw = tomllib.loads((SCENE_FILES / "spin_up.toml").read_text())
        raw["loads"] = {"push": {"at": "beam1.end"}}
        return from_dict(raw, **{"beam1.damping": 1e-3})
    return load(name)


def with_features(m, features):
    other = copy.copy(m)
    other.arrays = m.arrays._replace(config=configuration(m.scene, features=features))
    return other


def evaluation(m, seed=1):
    """What the kernels give at a bent, moving state with inputs: (W.acc, powers and
    energy, outputs, K, C)."""
    rng = np.random.default_rng(seed)
    A = m.arrays
    W = m.new_work()
    state = m.initial_state()
    q = state[m.slice_q] + 3e-3 * rng.standard_normal(2 * A.n_free)
    v = 0.3 * rng.standard_normal(2 * A.n_free)
    phi = state[m.slice_phi].copy()
    u = m.hold_coefficients(rng.uniform(-1.0, 1.0, len(m.input_names)))
    powers = entry_point(evaluate, A, W, 0.1, q, v, u, phi, True)(A, W, 0.1, q, v, u, phi, True)
    acc = W.acc.copy()
    y = state.copy()
    y[m.slice_q], y[m.slice_v] = q, v
    _, table = output_table(m)
    out = np.zeros(len(table))
    entry_point(compute_outputs, A, W, y, 0.1, u, table, out)(A, W, y, 0.1, u, table, out)
    nq = 2 * A.n_free
    K, C = np.zeros((nq, nq)), np.zeros((nq, nq))
    T = tangent_data(m)
    entry_point(tangent_at, A, W, T, 0.1, q, v, u, phi, K, C, False)(
        A, W, T, 0.1, q, v, u, phi, K, C, False)
    return acc, np.array(powers), out, K, C


@pytest.mark.slow
@pytest.mark.parametrize("name", SCENES)
def test_a_scene_s_kernels_give_the_bits_of_those_with_every_feature(name):
    m = scene(name)
    own = with_features(m, scene_features(m.scene))
    assert own.arrays.config.features != tuple(FEATURES)  # else the test compares nothing
    for mine, full in zip(evaluation(own), evaluation(with_features(m, FEATURES))):
        assert np.array_equal(mine, full)


def own(name, **overrides):
    m = load(name, **overrides)
    return configuration(m.scene, features=scene_features(m.scene))


def test_a_configuration_follows_the_scene_s_structure():
    assert own("two_link").features == ()
    assert own("spin_up").features == ("hubs",)
    assert own("single_link").features == ("joints", "rotors", "bodies", "gauges")
    assert own("free_network").features == ("joints",)
    assert own("two_link", bending="paper").measure == "stencil"
    assert own("two_link", bending="corotational", axial="chord").key[:2] == \
        ("corotational", "chord")


def test_values_never_change_a_configuration():
    """Masses, stiffnesses, gravity, friction and a rotor's inertia are values: the
    compiled kernels stay."""
    base = own("two_link_payload")
    for name, value in (("gravity", 0.0), ("beam1.mass", 9.0), ("beam2.EI", 3e3),
                        ("shoulder.friction_viscous", 0.0), ("elbow.friction_coulomb", 0.0),
                        ("elbow.rotor_inertia", 0.0), ("payload.mass", 2.0)):
        assert own("two_link_payload", **{name: value}) == base, name


COMPILED = r"""
import sys
from numba.core import event
import model
from model.physics.compiled import entry_point
from model.physics.kernels import evaluate
names = set()
class Recorder(event.Listener):
    def on_start(self, ev):
        names.add(ev.data["dispatcher"].py_func.__name__)
    def on_end(self, ev):
        pass
event.register("numba:compile", Recorder())
m = model.assemble(model.load_scene(sys.argv[1]))
s = model.Simulation
import numpy as np
W, y = m.new_work(), m.initial_state()
q, v, phi = y[m.slice_q], y[m.slice_v], y[m.slice_phi]
u = m.hold_coefficients(m.default_inputs())
entry_point(evaluate, m.arrays, W, 0.0, q, v, u, phi, False)
print(" ".join(sorted(names)))
"""


OTHER_PARTS = {"joint_torques", "joint_friction", "point_loads", "hub_torques", "rotor_loads",
               "body_loads", "inertia_correction"}
MEASURES = {"chord_frame_bending", "element_stretch", "exact_bending", "corotational_bending"}


@pytest.mark.slow
@pytest.mark.parametrize("bending, own_functions", [
    (None, {"corotational_bending"}),  # the default
    ("five_point", {"chord_frame_bending", "element_stretch"}),
])
def test_a_scene_compiles_only_its_own_measure_and_parts(tmp_path, bending, own_functions):
    """two_link (free joints only) from an empty cache, under the default measure and
    under five_point: its measure's functions (the Hermite elements on the chord-frame
    slopes and the bars for five_point), none of the other measures, no joint torques,
    loads, hubs, rotors or bodies."""
    scene = ROOT / "scenes/two_link.toml"
    if bending:
        scene = tmp_path / "two_link.toml"
        scene.write_text(f'bending = "{bending}"\n' + (ROOT / "scenes/two_link.toml").read_text())
    out = subprocess.run([sys.executable, "-c", COMPILED, str(scene)],
                         capture_output=True, text=True, check=True, cwd=ROOT,
                         env={"NUMBA_CACHE_DIR": str(tmp_path / "cache"), "PATH": "/usr/bin:/bin"})
    compiled = set(out.stdout.split())
    assert {"evaluate", "frame_pullback"} | own_functions <= compiled
    assert not compiled & ((MEASURES - own_functions) | OTHER_PARTS)
