"""Parameters: the names users set (``--set``, FMU start values, sweeps), their
units, and how they map onto the scene's TOML tables.

They are the scene keys :mod:`model.scene.schema` marks as parameters: ``gravity``,
``axial``, ``mass_matrix``, ``bending`` and the ``[solver]`` keys as
``solver.<key>``; per beam ``<beam>.length``, ``.mass``, ``.EI``, ``.EA``,
``.damping``, ``.elements``; per joint ``<joint>.angle0`` (not for a joint that
closes a loop: the loop sets its angle; on a loop's free joints it is the guess
that picks the assembly branch, see :mod:`model.assembly.loops`), and the keys of its type (spring:
``.stiffness``, ``.damping``, ``.rest_angle``; motion: ``.hub_radius``; a torque or
spring joint that gives a motor key: ``.rotor_inertia``, ``.gear_ratio``,
``.friction_viscous``, ``.friction_coulomb``, ``.friction_rate``); per body
``<body>.mass``, ``.inertia``.

A parameter replaces the scene key it stands for (``<beam>.mass`` replaces a
``mass_per_length``, ``<joint>.angle0`` an ``angle0_deg``); the scene is then
validated as a whole, so a bad value is reported exactly like a bad file entry.
"""
import difflib
from dataclasses import dataclass

from .errors import SceneError, printable, quoted, show
from .schema import BEAM, BODY, MOTOR_GENERATION, SCENE, SOLVER, joint_section

# The sections of scene-wide parameters and the prefix of their names.
_GLOBAL = (("", SCENE), ("solver.", SOLVER))


@dataclass(frozen=True)
class Parameter:
    name: str
    type: str  # "Real", "Integer" or "String"
    value: object
    unit: str
    description: str


def model_parameters(model):
    """The parameters of an assembled model, with their current values: by
    generation (see :mod:`model.scene.schema`), then scene-wide, per beam, per joint."""
    scene = model.scene
    listed = []  # (generation, Parameter)
    for prefix, section in _GLOBAL:
        owner = scene.solver if prefix else scene
        for key in _parameter_keys(section):
            listed.append((key.parameter, Parameter(
                prefix + key.name, key.type, getattr(owner, key.name), key.unit, key.describe())))
    for b in scene.beams.values():
        for key in _parameter_keys(BEAM):
            listed.append((key.parameter, Parameter(
                f"{b.name}.{key.name}", key.type, getattr(b, key.name), key.unit,
                key.describe(b.name))))
    A = model.arrays
    for k, j in enumerate(scene.joints.values()):
        # the angles as the model resolved them (a loop's angle, a rest angle from angle0)
        resolved = {"angle0": float(A.j_angle0[k]), "rest_angle": float(A.j_rest[k])}
        for key in _parameter_keys(joint_section(j.type)):
            if key.name == "angle0" and model.topology.closes_loop[k]:
                continue
            if key.parameter == MOTOR_GENERATION and not j.motor:
                continue  # a plain torque or spring joint keeps the variables it had
            value = resolved[key.name] if key.name in resolved else getattr(j, key.name)
            listed.append((key.parameter, Parameter(
                f"{j.name}.{key.name}", key.type, value, key.unit, key.describe(j.name))))
    for body in scene.bodies.values():
        for key in _parameter_keys(BODY):
            listed.append((key.parameter, Parameter(
                f"{body.name}.{key.name}", key.type, getattr(body, key.name), key.unit,
                key.describe(body.name))))
    listed.sort(key=lambda entry: entry[0])  # stable: the order within a generation stays
    return [p for _, p in listed]


def _parameter_keys(section):
    return [k for k in section.keys if k.parameter]


def apply_overrides(raw: dict, overrides: dict, source="<scene>"):
    """Set parameters on the raw scene tables (a dict parsed from TOML), in place."""
    if not isinstance(overrides, dict):
        raise SceneError(f"{source}: parameters must map names to values, got "
                         f"{show(overrides)}.")
    for name, value in overrides.items():
        target = _target(raw, name)
        if target is None:
            raise SceneError(f"{source}: " + _unknown_parameter(name, raw))
        table, section, key = target
        if not isinstance(table, dict):
            continue  # the scene's own table is malformed: validation says so
        for alternative in section.keys:  # mass_per_length, angle0_deg, ...
            if alternative.instead_of == key:
                table.pop(alternative.name, None)
        table[key] = value


def _target(raw, name):
    """(the table a parameter is set in, its section, its key), or None."""
    if not isinstance(name, str):
        return None
    head, _, key = name.rpartition(".")
    for prefix, section in _GLOBAL:
        if head == prefix[:-1] and key in section and section[key].parameter:
            return (raw.setdefault(head, {}) if head else raw), section, key
    beams, joints = raw.get("beams"), raw.get("joints")
    if isinstance(beams, dict) and head in beams and key in BEAM and BEAM[key].parameter:
        return beams[head], BEAM, key
    bodies = raw.get("bodies")
    if isinstance(bodies, dict) and isinstance(bodies.get(head), dict) and key in BODY \
            and BODY[key].parameter:
        return bodies[head], BODY, key
    if isinstance(joints, dict) and isinstance(joints.get(head), dict):
        section = _joint_section(joints[head])
        if section is not None and key in section and section[key].parameter:
            return joints[head], section, key
    return None


def _joint_section(table):
    try:
        return joint_section(table.get("type", "free"))
    except (KeyError, TypeError):  # an unknown type: validation reports it
        return None


def scene_parameter_names(raw):
    """The names of the parameters a raw scene has."""
    known = [prefix + k.name for prefix, section in _GLOBAL for k in _parameter_keys(section)]
    beams, joints = raw.get("beams"), raw.get("joints")
    if isinstance(beams, dict):
        for b in beams:
            known += [f"{printable(b)}.{k.name}" for k in _parameter_keys(BEAM)]
    if isinstance(joints, dict):
        for j, t in joints.items():
            section = _joint_section(t) if isinstance(t, dict) else None
            if section is not None:
                known += [f"{printable(j)}.{k.name}" for k in _parameter_keys(section)]
    bodies = raw.get("bodies")
    if isinstance(bodies, dict):
        for b in bodies:
            known += [f"{printable(b)}.{k.name}" for k in _parameter_keys(BODY)]
    return known


def _unknown_parameter(name, raw):
    known = scene_parameter_names(raw)
    close = difflib.get_close_matches(str(name), known, n=3)
    return (f"unknown parameter {quoted(name)}. Fix: " +
            (f"did you mean {', '.join(close)}? " if close else "") +
            f"Parameters of this scene: {', '.join(known)}.")
