"""Parameters: the names users set (``--set``, FMU start values, sweeps), their
units, and how they map onto the scene's TOML tables.

``gravity``, ``axial``, ``mass_matrix``, ``bending``, ``solver.method``, ``solver.dt``,
``solver.rtol``, ``solver.atol``, ``solver.rho_inf``, ``solver.max_steps``,
``solver.energy_tolerance``;
per beam ``<beam>.length``, ``.mass``, ``.EI``, ``.EA``, ``.damping``,
``.elements``; per joint ``<joint>.angle0`` (not for a joint that closes a loop:
the loop sets its angle), per spring joint ``.stiffness``, ``.damping``,
``.rest_angle``, per motion joint ``.hub_radius``.

A parameter replaces the scene key it stands for (``<beam>.mass`` replaces a
``mass_per_length``, ``<joint>.angle0`` an ``angle0_deg``); the scene is then
validated as a whole, so a bad value is reported exactly like a bad file entry.
"""
import difflib
from dataclasses import dataclass

from .integrators import METHODS
from .scene import AXIAL_MEASURES, BENDING_MEASURES, JOINT_KEYS_BY_TYPE, MASS_MATRICES, SceneError


@dataclass(frozen=True)
class Parameter:
    name: str
    type: str  # "Real", "Integer" or "String"
    value: object
    unit: str
    description: str


GLOBAL = {
    "gravity": ("Real", "m/s2", "gravitational acceleration, along -Y"),
    "axial": ("String", "", "axial strain measure: " + " or ".join(f"'{a}'" for a in AXIAL_MEASURES)
              + " ('stretch': true element lengths; 'chord': the paper's projection on the chord)"),
    "mass_matrix": ("String", "", "mass matrix: " + ", ".join(f"'{m}'" for m in MASS_MATRICES)),
    "bending": ("String", "", "slope stencils of the bending energy: "
                + " or ".join(f"'{b}'" for b in BENDING_MEASURES)),
    "solver.method": ("String", "", "integrator: " + ", ".join(f"'{m}'" for m in METHODS)),
    "solver.dt": ("Real", "s", "largest internal integration step (0: automatic, from the "
                               "highest natural frequency)"),
    "solver.rtol": ("Real", "", "relative error tolerance of the adaptive method"),
    "solver.atol": ("Real", "", "absolute error tolerance of the adaptive method"),
    "solver.rho_inf": ("Real", "", "high-frequency spectral radius of the implicit method "
                                   "(1: no numerical damping, 0: the most)"),
    "solver.max_steps": ("Integer", "", "most internal steps one communication step (output "
                                        "interval) may take; a longer one is refused up front"),
    "solver.energy_tolerance": ("Real", "", "energy balance residual, relative to the run's "
                                            "energy scale, above which a run warns once"),
}
BEAM = {
    "length": ("Real", "m", "length of {0}"),
    "mass": ("Real", "kg", "mass of {0}"),
    "EI": ("Real", "N.m2", "bending stiffness of {0}"),
    "EA": ("Real", "N", "axial stiffness of {0}"),
    "damping": ("Real", "s", "stiffness-proportional (Rayleigh) damping of {0}: a mode of "
                             "frequency omega gets the damping ratio damping*omega/2"),
    "elements": ("Integer", "", "number of finite elements of {0} (>= 2)"),
}
JOINT = {
    "angle0": ("Real", "rad", "angle of joint {0} at t = 0 (beams straight)"),
    "stiffness": ("Real", "N.m/rad", "rotational stiffness of spring joint {0}"),
    "damping": ("Real", "N.m.s/rad", "rotational damping of spring joint {0}"),
    "rest_angle": ("Real", "rad", "unloaded angle of spring joint {0}"),
    "hub_radius": ("Real", "m", "radius of the hub of motion joint {0}"),
}


def model_parameters(model):
    """The parameters of an assembled model, with their current values."""
    scene = model.scene
    params = [Parameter("gravity", *_typed(GLOBAL["gravity"], scene.gravity)),
              Parameter("axial", *_typed(GLOBAL["axial"], scene.axial)),
              Parameter("mass_matrix", *_typed(GLOBAL["mass_matrix"], scene.mass_matrix)),
              Parameter("bending", *_typed(GLOBAL["bending"], scene.bending)),
              Parameter("solver.method", *_typed(GLOBAL["solver.method"], scene.solver.method)),
              Parameter("solver.dt", *_typed(GLOBAL["solver.dt"], scene.solver.dt)),
              Parameter("solver.rtol", *_typed(GLOBAL["solver.rtol"], scene.solver.rtol)),
              Parameter("solver.atol", *_typed(GLOBAL["solver.atol"], scene.solver.atol)),
              Parameter("solver.rho_inf", *_typed(GLOBAL["solver.rho_inf"],
                                                  scene.solver.rho_inf)),
              Parameter("solver.max_steps", *_typed(GLOBAL["solver.max_steps"],
                                                    scene.solver.max_steps)),
              Parameter("solver.energy_tolerance", *_typed(GLOBAL["solver.energy_tolerance"],
                                                           scene.solver.energy_tolerance))]
    for b in scene.beams.values():
        for key, spec in BEAM.items():
            params.append(Parameter(f"{b.name}.{key}", *_typed(spec, getattr(b, key), b.name)))
    A = model.arrays
    for k, j in enumerate(scene.joints.values()):
        values = {"angle0": float(A.j_angle0[k]), "stiffness": j.stiffness,
                  "damping": j.damping, "rest_angle": float(A.j_rest[k]),
                  "hub_radius": j.hub_radius}
        for key in _joint_keys(j.type):
            if key == "angle0" and model.topology.closes_loop[k]:
                continue
            params.append(Parameter(f"{j.name}.{key}", *_typed(JOINT[key], values[key], j.name)))
    return params


def _typed(spec, value, owner=""):
    kind, unit, description = spec
    return kind, value, unit, description.format(owner)


def _joint_keys(jtype):
    return [k for k in JOINT if k in JOINT_KEYS_BY_TYPE[jtype]]


def apply_overrides(raw: dict, overrides: dict):
    """Set parameters on the raw scene tables (a dict parsed from TOML), in place."""
    beams = raw.setdefault("beams", {})
    joints = raw.setdefault("joints", {})
    for name, value in overrides.items():
        head, _, key = name.rpartition(".")
        if name in GLOBAL:
            if head == "solver":
                raw.setdefault("solver", {})[key] = value
            else:
                raw[name] = value
        elif head in beams and key in BEAM:
            table = beams[head]
            if key == "mass":
                table.pop("mass_per_length", None)
            table[key] = value
        elif head in joints and isinstance(joints[head], dict) and \
                key in _joint_keys(joints[head].get("type", "free")):
            table = joints[head]
            table.pop(key + "_deg", None)
            table[key] = value
        else:
            raise SceneError(_unknown_parameter(name, raw))


def _unknown_parameter(name, raw):
    known = list(GLOBAL)
    for b in raw.get("beams", {}):
        known += [f"{b}.{k}" for k in BEAM]
    for j, t in raw.get("joints", {}).items():
        if isinstance(t, dict):
            known += [f"{j}.{k}" for k in _joint_keys(t.get("type", "free"))]
    close = difflib.get_close_matches(name, known, n=3)
    return (f"unknown parameter '{name}'." +
            (f" Did you mean {', '.join(close)}?" if close else "") +
            f" Parameters of this scene: {', '.join(known)}.")
