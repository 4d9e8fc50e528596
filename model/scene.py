"""Scene files: a planar network of named beams and joints, read from TOML.

A scene is plain data. Loading checks everything a user can get wrong and
reports it with the file, the entry and the fix, so that nothing downstream
(assembly, integration, the FMU) ever sees an invalid network.

Parameters (``beam1.EI``, ``joint2.angle0``, ``gravity``, ``solver.dt``, ...)
are set on the raw TOML tables before validation (:mod:`model.parameters`), so
an invalid parameter value gets the same message as an invalid file.
"""
from __future__ import annotations

import difflib
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

JOINT_TYPES = ("free", "torque", "spring", "motion", "clamp")
GROUND_ONLY_TYPES = ("motion", "clamp")
AXIAL_MEASURES = ("stretch", "chord")
MASS_MATRICES = ("consistent", "lumped", "hermite")
BENDING_MEASURES = ("paper", "five_point")


class SceneError(ValueError):
    """A scene (or a parameter set on it) is invalid; the message says how to fix it."""


@dataclass(frozen=True)
class BeamEnd:
    beam: str
    end: str  # "start" or "end"

    def __str__(self):
        return f"{self.beam}.{self.end}"


@dataclass
class Beam:
    name: str
    length: float
    mass: float
    EI: float
    EA: float
    elements: int
    damping: float = 0.0
    # Only for the first beam of a network that has no ground joint.
    position0: tuple | None = None
    angle0: float | None = None


@dataclass
class Joint:
    name: str
    type: str
    parent: BeamEnd | None  # None: the ground
    child: BeamEnd
    at: tuple | None = None  # ground point, for joints to the ground
    reference: float = 0.0  # ground direction the joint angle is measured from [rad]
    angle0: float | None = None  # initial joint angle [rad]; None: set by a closed loop
    stiffness: float = 0.0  # spring [N.m/rad]
    damping: float = 0.0  # spring [N.m.s/rad]
    rest_angle: float | None = None  # spring; None: angle0
    hub_radius: float = 0.0  # motion


@dataclass
class Solver:
    method: str = "rk4"
    dt: float = 2.5e-4  # 0: chosen from the highest natural frequency
    rtol: float = 1e-6  # adaptive methods
    atol: float = 1e-9
    rho_inf: float = 0.8  # implicit generalized-alpha: high-frequency spectral radius
    max_steps: int = 20_000_000  # internal steps one segment may take (refused above)
    energy_tolerance: float = 2e-2  # energy balance residual / energy scale that warns


@dataclass
class Experiment:
    start_time: float = 0.0
    stop_time: float = 1.0
    step: float = 1e-3


@dataclass
class Scene:
    name: str
    beams: dict[str, Beam]
    joints: dict[str, Joint]
    gravity: float = 9.81
    axial: str = "stretch"
    mass_matrix: str = "hermite"
    bending: str = "five_point"
    solver: Solver = field(default_factory=Solver)
    experiment: Experiment = field(default_factory=Experiment)
    description: str = ""
    source: str = "<scene>"


# ---------------------------------------------------------------------------
# Reading

_TOP_KEYS = {"name", "description", "gravity", "axial", "mass_matrix", "bending",
             "solver", "experiment", "beams", "joints"}
_BEAM_KEYS = {"length", "mass", "mass_per_length", "EI", "EA", "elements", "damping",
              "position0", "angle0", "angle0_deg"}
_JOINT_KEYS = {"type", "parent", "child", "at", "reference", "reference_deg", "angle0",
               "angle0_deg", "stiffness", "damping", "rest_angle", "rest_angle_deg",
               "hub_radius"}
JOINT_KEYS_BY_TYPE = {
    "free": {"type", "parent", "child", "at", "reference", "reference_deg", "angle0", "angle0_deg"},
    "torque": {"type", "parent", "child", "at", "reference", "reference_deg", "angle0", "angle0_deg"},
    "spring": _JOINT_KEYS - {"hub_radius"},
    "motion": {"type", "parent", "child", "at", "reference", "reference_deg", "angle0",
               "angle0_deg", "hub_radius"},
    "clamp": {"type", "parent", "child", "at", "reference", "reference_deg", "angle0", "angle0_deg"},
}
SOLVER_KEYS = {"method", "dt", "rtol", "atol", "rho_inf", "max_steps", "energy_tolerance"}
_EXPERIMENT_KEYS = {"start_time", "stop_time", "step"}


def load_scene(path, overrides=None) -> Scene:
    """Read and validate a scene file; ``overrides`` maps parameter names to values."""
    path = Path(path)
    try:
        raw = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise SceneError(f"{path}: no such scene file") from None
    except tomllib.TOMLDecodeError as exc:
        raise SceneError(f"{path}: not valid TOML: {exc}") from None
    return scene_from_dict(raw, source=str(path), overrides=overrides)


def scene_from_dict(raw: dict, source="<scene>", overrides=None) -> Scene:
    """Validate a scene given as the dict a TOML file parses to."""
    raw = _deep_copy(raw)
    if overrides:
        from .parameters import apply_overrides
        apply_overrides(raw, overrides)
    return _Reader(source).scene(raw)


def _deep_copy(obj):
    if isinstance(obj, dict):
        return {k: _deep_copy(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_deep_copy(v) for v in obj]
    return obj


class _Reader:
    def __init__(self, source):
        self.source = source

    def fail(self, entry, problem, fix=""):
        where = f"{self.source}: [{entry}]" if entry else f"{self.source}:"
        raise SceneError(f"{where} {problem}" + (f" Fix: {fix}" if fix else ""))

    def check_keys(self, entry, table, allowed, what):
        if not isinstance(table, dict):
            self.fail(entry, f"must be a table of {what} settings, got {table!r}.")
        for key in table:
            if key not in allowed:
                close = difflib.get_close_matches(key, sorted(allowed), n=1)
                hint = f"did you mean '{close[0]}'?" if close else ""
                self.fail(entry, f"unknown key '{key}'.",
                          f"{hint} Allowed keys: {', '.join(sorted(allowed))}.".strip())

    def number(self, entry, table, key, param, default=None, minimum=None,
               positive=False, required=True):
        if key not in table:
            if default is not None or not required:
                return default
            self.fail(entry, f"missing '{key}'.", f"add {key} = <value> (parameter {param}).")
        value = table[key]
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self.fail(entry, f"{key} = {value!r} is not a number (parameter {param}).")
        value = float(value)
        if not math.isfinite(value):
            self.fail(entry, f"{key} = {value} is not finite (parameter {param}).",
                      "give a finite value.")
        if positive and not value > 0:
            self.fail(entry, f"{key} = {value:g} is out of range: {param} must be > 0.",
                      f"give a positive {key}.")
        if minimum is not None and value < minimum:
            self.fail(entry, f"{key} = {value:g} is out of range: {param} must be >= {minimum:g}.",
                      f"give {key} >= {minimum:g}.")
        return value

    def angle(self, entry, table, key, param, default=None):
        """Angles are radians under ``key`` or degrees under ``key_deg``, not both."""
        deg_key = key + "_deg"
        if key in table and deg_key in table:
            self.fail(entry, f"both '{key}' (rad) and '{deg_key}' (degrees) are given.",
                      f"keep one of them.")
        if deg_key in table:
            return math.radians(self.number(entry, table, deg_key, param))
        return self.number(entry, table, key, param, default=default, required=False)

    def choice(self, entry, value, key, allowed):
        if value not in allowed:
            self.fail(entry, f"{key} = {value!r} is not one of {', '.join(allowed)}.",
                      f"set {key} to one of {', '.join(repr(a) for a in allowed)}.")
        return value

    # -- tables -----------------------------------------------------------
    def scene(self, raw) -> Scene:
        self.check_keys("", raw, _TOP_KEYS, "scene")
        name = raw.get("name", Path(self.source).stem)
        if not isinstance(name, str) or not name.isidentifier():
            self.fail("", f"name = {name!r} must be an identifier (letters, digits, '_').",
                      "it becomes the FMU's model identifier.")
        gravity = self.number("", raw, "gravity", "gravity", default=9.81)
        axial = self.choice("", raw.get("axial", "stretch"), "axial", AXIAL_MEASURES)
        mass_matrix = self.choice("", raw.get("mass_matrix", "hermite"), "mass_matrix",
                                  MASS_MATRICES)
        bending = self.choice("", raw.get("bending", "five_point"), "bending", BENDING_MEASURES)
        beams_raw = raw.get("beams")
        if not beams_raw:
            self.fail("beams", "the scene has no beams.", "add a [beams.<name>] table.")
        if not isinstance(beams_raw, dict):
            self.fail("beams", "must be tables [beams.<name>].")
        beams = {n: self.beam(n, t) for n, t in beams_raw.items()}
        joints_raw = raw.get("joints", {})
        if not isinstance(joints_raw, dict):
            self.fail("joints", "must be tables [joints.<name>].")
        joints = {n: self.joint(n, t, beams) for n, t in joints_raw.items()}
        for name_ in list(beams) + list(joints):
            if not name_.isidentifier():
                self.fail("", f"name '{name_}' is not an identifier.",
                          "beam and joint names become FMU variable prefixes: use letters, "
                          "digits and '_'.")
        clash = set(beams) & set(joints)
        if clash:
            self.fail("", f"{sorted(clash)} name both a beam and a joint.", "rename one of them.")
        self.network(beams, joints)
        return Scene(name=name, beams=beams, joints=joints, gravity=gravity, axial=axial,
                     mass_matrix=mass_matrix, bending=bending,
                     solver=self.solver(raw.get("solver", {})),
                     experiment=self.experiment(raw.get("experiment", {})),
                     description=str(raw.get("description", "")), source=self.source)

    def beam(self, name, t) -> Beam:
        entry = f"beams.{name}"
        self.check_keys(entry, t, _BEAM_KEYS, "beam")
        length = self.number(entry, t, "length", f"{name}.length", positive=True)
        if "mass" in t and "mass_per_length" in t:
            self.fail(entry, "both 'mass' and 'mass_per_length' are given.", "keep one.")
        if "mass_per_length" in t:
            mass = length * self.number(entry, t, "mass_per_length", f"{name}.mass",
                                        positive=True)
        else:
            mass = self.number(entry, t, "mass", f"{name}.mass", positive=True)
        EI = self.number(entry, t, "EI", f"{name}.EI", positive=True)
        EA = self.number(entry, t, "EA", f"{name}.EA", positive=True)
        elements = t.get("elements")
        if elements is None:
            self.fail(entry, "missing 'elements'.", f"add elements = 4 (parameter {name}.elements).")
        if isinstance(elements, float) and elements.is_integer():
            elements = int(elements)
        if isinstance(elements, bool) or not isinstance(elements, int):
            self.fail(entry, f"elements = {elements!r} is not an integer.")
        if elements < 2:
            self.fail(entry, f"elements = {elements} is out of range: {name}.elements must be >= 2 "
                             "(a beam needs an interior node to bend).", "use elements >= 2.")
        damping = self.number(entry, t, "damping", f"{name}.damping", default=0.0, minimum=0.0)
        position0 = t.get("position0")
        if position0 is not None:
            position0 = self.point(entry, position0, "position0")
        return Beam(name, length, mass, EI, EA, elements, damping, position0,
                    self.angle(entry, t, "angle0", f"{name}.angle0"))

    def point(self, entry, value, key):
        if (not isinstance(value, list) or len(value) != 2
                or not all(isinstance(v, (int, float)) and not isinstance(v, bool)
                           and math.isfinite(v) for v in value)):
            self.fail(entry, f"{key} = {value!r} must be a point [x, y] in metres.")
        return (float(value[0]), float(value[1]))

    def beam_end(self, entry, key, value, beams, default_end):
        if not isinstance(value, str):
            self.fail(entry, f"{key} = {value!r} must be a string like 'beam1.end'.")
        beam, _, end = value.partition(".")
        end = end or default_end
        if beam not in beams:
            self.fail(entry, f"{key} = '{value}': there is no beam named '{beam}'.",
                      f"use one of: {', '.join(beams)}.")
        if end not in ("start", "end"):
            self.fail(entry, f"{key} = '{value}': a beam end is '.start' or '.end'.")
        return BeamEnd(beam, end)

    def joint(self, name, t, beams) -> Joint:
        entry = f"joints.{name}"
        if not isinstance(t, dict):
            self.fail(entry, "must be a table.")
        jtype = self.choice(entry, t.get("type", "free"), "type", JOINT_TYPES)
        self.check_keys(entry, t, JOINT_KEYS_BY_TYPE[jtype], f"'{jtype}' joint")
        if "child" not in t:
            self.fail(entry, "missing 'child'.", "add child = '<beam>.start'.")
        child = self.beam_end(entry, "child", t["child"], beams, "start")
        parent_raw = t.get("parent", "ground")
        parent = None if parent_raw == "ground" else self.beam_end(
            entry, "parent", parent_raw, beams, "end")
        if parent is not None and jtype in GROUND_ONLY_TYPES:
            fix = ("a rigid beam-to-beam clamp is not a shared-node joint in this method; "
                   "use type = 'spring' with a stiffness far above the beams' EI/length "
                   "(a geared or welded connection)") if jtype == "clamp" else \
                  "a motion joint is a hub on the ground: set parent = 'ground'"
            self.fail(entry, f"a '{jtype}' joint must have parent = 'ground'.", fix + ".")
        if parent is not None and parent.beam == child.beam:
            self.fail(entry, f"joins beam '{child.beam}' to itself.", "join two different beams.")
        at = None
        if parent is None:
            if "at" not in t:
                self.fail(entry, "a joint to the ground needs 'at' = [x, y].",
                          "add at = [0.0, 0.0].")
            at = self.point(entry, t["at"], "at")
        else:
            for key in ("at", "reference", "reference_deg"):
                if key in t:
                    self.fail(entry, f"'{key}' applies only to joints to the ground.",
                              f"remove {key}.")
        joint = Joint(name, jtype, parent, child, at,
                      reference=self.angle(entry, t, "reference", f"{name}.reference", 0.0),
                      angle0=self.angle(entry, t, "angle0", f"{name}.angle0"))
        if jtype == "spring":
            joint.stiffness = self.number(entry, t, "stiffness", f"{name}.stiffness",
                                          positive=True)
            joint.damping = self.number(entry, t, "damping", f"{name}.damping", default=0.0,
                                        minimum=0.0)
            joint.rest_angle = self.angle(entry, t, "rest_angle", f"{name}.rest_angle")
        if jtype == "motion":
            joint.hub_radius = self.number(entry, t, "hub_radius", f"{name}.hub_radius",
                                           default=0.0, minimum=0.0)
        return joint

    def network(self, beams, joints):
        used = {j.child.beam for j in joints.values()} | \
               {j.parent.beam for j in joints.values() if j.parent}
        for name in beams:
            if name not in used:
                self.fail(f"beams.{name}", "this beam has no joint.",
                          f"connect it with a [joints.<name>] table whose parent or child is "
                          f"'{name}.start' or '{name}.end'.")
        seen = {}
        for j in joints.values():
            key = frozenset([str(j.child), str(j.parent) if j.parent else f"ground{j.at}"])
            if key in seen:
                self.fail(f"joints.{j.name}", f"joins the same ends as joint '{seen[key]}'.",
                          "remove one of them.")
            seen[key] = j.name
        clamped = {}
        for j in joints.values():
            if j.type in GROUND_ONLY_TYPES:
                if str(j.child) in clamped:
                    self.fail(f"joints.{j.name}",
                              f"beam end '{j.child}' is already clamped by '{clamped[str(j.child)]}'.",
                              "keep one clamp or motion joint per beam end.")
                clamped[str(j.child)] = j.name

    def solver(self, t) -> Solver:
        self.check_keys("solver", t, SOLVER_KEYS, "solver")
        # Imported here: the integrator registry imports the compiled kernels.
        from .integrators import METHODS
        method = self.choice("solver", t.get("method", "rk4"), "method", tuple(METHODS))
        dt = self.number("solver", t, "dt", "solver.dt", default=2.5e-4, minimum=0.0)
        rtol = self.number("solver", t, "rtol", "solver.rtol", default=1e-6, positive=True)
        atol = self.number("solver", t, "atol", "solver.atol", default=1e-9, positive=True)
        rho_inf = self.number("solver", t, "rho_inf", "solver.rho_inf", default=0.8, minimum=0.0)
        if rho_inf > 1:
            self.fail("solver", f"rho_inf = {rho_inf:g} is out of range: solver.rho_inf must be "
                                f"in [0, 1].", "use 0 (most damping) to 1 (none).")
        max_steps = t.get("max_steps", Solver.max_steps)
        if isinstance(max_steps, float) and max_steps.is_integer() and abs(max_steps) < 2 ** 63:
            max_steps = int(max_steps)
        if isinstance(max_steps, bool) or not isinstance(max_steps, int) or max_steps < 1:
            self.fail("solver", f"max_steps = {max_steps!r} is not a positive integer "
                                f"(parameter solver.max_steps).", "give max_steps >= 1.")
        tolerance = self.number("solver", t, "energy_tolerance", "solver.energy_tolerance",
                                default=Solver.energy_tolerance, positive=True)
        return Solver(method, dt, rtol, atol, rho_inf, max_steps, tolerance)

    def experiment(self, t) -> Experiment:
        self.check_keys("experiment", t, _EXPERIMENT_KEYS, "experiment")
        start = self.number("experiment", t, "start_time", "start_time", default=0.0)
        stop = self.number("experiment", t, "stop_time", "stop_time", default=start + 1.0)
        if stop <= start:
            self.fail("experiment", f"stop_time = {stop:g} must be after start_time = {start:g}.")
        step = self.number("experiment", t, "step", "step", default=1e-3, positive=True)
        return Experiment(start, stop, step)
