"""The features a scene's kernels are compiled with, and the force parts among them.

A model's :class:`~model.physics.compiled.Configuration` (in the type of its arrays) is
its bending and axial measures and the features of :data:`FEATURES` its scene has; the
kernels are compiled for exactly that (model/physics/compiled.py, Specialising). A
feature is present when the scene's *structure* asks for it, never because of a value,
so that changing a parameter never changes what is compiled:

- ``joints``: torque and spring joints (their torques, springs and dampers) and the
  friction of motor joints (a motor joint's friction is a parameter even where it is 0);
- ``loads``: point loads;
- ``hubs``: motion and clamp joints (the torques their hubs apply);
- ``rotors``: motor joints (their rotor inertia is a parameter, 0 or not);
- ``bodies``: rigid bodies;
- ``gauges``: strain gauges (their outputs);
- ``stops``: joints with end stops (``limit_min`` or ``limit_max``: model/physics/stops.py);
- ``obstacles``: half-planes the beams' nodes touch (model/physics/contact.py);
- ``elastic``: elastic joints (model/physics/elastic_joints.py: their springs, motor
  coordinates and rotors).

A *force part* is a feature that adds forces to the evaluation: one :class:`Part` entry
of :data:`PARTS` names its functions, kept side by side:

- ``force(A, W, tau, u) -> (input power, dissipated power)``: in pass 2 of the
  evaluation (model.physics.kernels), after the beams' geometry and before their
  forces: it adds forces to ``W.force`` and moments on the beam ends' tangent angles
  to ``W.end_moment`` (pass 3 pulls them back onto the nodes);
- ``energy(A, W, total) -> total``: its potential energy added to the elastic energy
  ``total``, term by term (an evaluation that asks for the energy calls it after the
  beams'), or None;
- ``tangent(A, W, T, K, C, band, want_c)``: its part of K = -df/dq and C = -df/dqdot
  (model.physics.tangent: the storage helpers ``add_outer``, ``add_block``; moments on
  the end tangents go to ``T.moment``, whose geometric part the beams add), or None
  for a force that does not depend on the state.

Adding a force part (a joint end stop, an obstacle contact) is its three functions and
one entry here, with the rule that says when a scene has it: the evaluation and the
tangent call the parts of a configuration in the order of this list.

A part that touches may have three more:

- ``gaps(A, W, out, k) -> k'``: its signed gaps (positive apart, zero at contact,
  negative penetrating) into ``out[k:]`` at the evaluation W holds, and ``gap_names``
  (Python, ``(model) -> list[str]``) naming them in the same order: the event
  indicators of Model Exchange;
- ``update(A, W, q, v, phi_ref, h, at_event)``: its discrete records (kept in the state
  after the frame angles phi_ref), after each accepted integrator step of h to (q, v)
  (kernels.after_step) and at Model Exchange's events (``at_event``).
"""
import os
from typing import Callable, NamedTuple

from .compiled import Configuration
from .contact import gap_names as obstacle_gap_names
from .contact import obstacle_energy, obstacle_forces, obstacle_gaps, obstacle_tangent
from .kernels import joint_forces, load_forces, spring_energy
from .stops import gap_names as stop_gap_names
from .stops import record_impacts, stop_energy, stop_forces, stop_gaps, stop_tangent
from .tangent import joint_part
from .elastic_joints import elastic_energy, elastic_forces, elastic_tangent


class Part(NamedTuple):
    name: str
    present: Callable  # (scene) -> bool, from the scene's structure only
    force: Callable
    energy: Callable = None
    tangent: Callable = None
    gaps: Callable = None
    gap_names: Callable = None
    update: Callable = None


def _has_joints(scene, *types):
    return any(j.type in types for j in scene.joints.values())


#: the force parts, in the order the evaluation and the tangent apply them
PARTS = (
    Part("joints", lambda scene: _has_joints(scene, "torque", "spring"), joint_forces,
         spring_energy, joint_part),
    Part("loads", lambda scene: bool(scene.loads), load_forces),
    Part("stops", lambda scene: any(j.stop for j in scene.joints.values()), stop_forces,
         stop_energy, stop_tangent, gaps=stop_gaps, gap_names=stop_gap_names,
         update=record_impacts),
    Part("obstacles", lambda scene: bool(scene.obstacles), obstacle_forces, obstacle_energy,
         obstacle_tangent, gaps=obstacle_gaps, gap_names=obstacle_gap_names),
    Part("elastic", lambda scene: _has_joints(scene, "elastic"), elastic_forces,
         elastic_energy, elastic_tangent),
)

#: every feature (the force parts among them) -> when a scene has it
FEATURES = {
    **{part.name: part.present for part in PARTS},
    "hubs": lambda scene: _has_joints(scene, "motion", "clamp"),
    "rotors": lambda scene: any(j.motor for j in scene.joints.values()),
    "bodies": lambda scene: bool(scene.bodies),
    "gauges": lambda scene: any(b.gauges for b in scene.beams.values()),
}

#: the measures of the kernels: paper and five_point differ only in their stencils (data)
MEASURES = {"paper": "stencil", "five_point": "stencil", "exact": "exact",
            "corotational": "corotational"}


#: True: every model gets the configuration with every feature, whatever its scene has.
#: The test suite sets it (tests/conftest.py): those kernels give the bits of each
#: scene's own (tests/physics/test_specialisation.py), and the suite's hundreds of
#: scenes then compile once per measure instead of once per scene and measure.
#: FLEXBEAM_EVERY_FEATURE=1 sets it where the package is imported: the suite's FMU
#: builds and the FMUs its child processes run import their own copies of the package
#: (fmu_src/flexbeam_fmu/loader.py), which then share those kernels too.
EVERY_FEATURE = os.environ.get("FLEXBEAM_EVERY_FEATURE") == "1"
#: the features of the arm's world: under EVERY_FEATURE a scene with none of them gets
#: every feature but these, a scene with any of them every feature, so that the hundreds
#: of tests without them keep one configuration per measure that compiles none of their code
WORLD_FEATURES = ("stops", "obstacles", "elastic")


def scene_features(scene):
    """The features a scene has, in the order of FEATURES."""
    return [name for name, present in FEATURES.items() if present(scene)]


def configuration(scene, features=None):
    """The configuration of a scene's kernels (``features``: these instead of the
    scene's, for tests that compare configurations)."""
    if features is None:
        features = scene_features(scene)
        if EVERY_FEATURE:
            world = any(name in WORLD_FEATURES for name in features)
            features = [name for name in FEATURES if world or name not in WORLD_FEATURES]
    return Configuration(MEASURES[scene.bending], scene.axial,
                         [name for name in FEATURES if name in features])


def parts_of(config, hook):
    """The ``hook`` functions (force, energy, tangent) of the configuration's parts that
    have one, in order."""
    return [getattr(p, hook) for p in PARTS if config.has(p.name) and getattr(p, hook)]
