"""Scene files: a planar network of named beams and joints, read from TOML.

A scene is plain data. Loading checks everything a user can get wrong and
reports it in one line with the file, the entry and the fix, so that nothing
downstream (assembly, integration, the FMU) ever sees an invalid network, and
no malformed file (binary garbage, a directory, an overflowing number) ever
ends in a traceback. The keys, their types, defaults and ranges are those of
:mod:`model.scene.schema`.

Parameters (``beam1.EI``, ``joint2.angle0``, ``gravity``, ``solver.dt``, ...)
are set on the raw TOML tables before validation (:mod:`model.scene.parameters`), so
an invalid parameter value gets the same message as an invalid file.
"""
from __future__ import annotations

import difflib
import math
import stat
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from . import schema
from .errors import SceneError, printable, quoted, show
from .parameters import apply_overrides
from .schema import (BEAM, BODY, BOOLEAN, EXPERIMENT, INTEGER, JOINT, JOINT_TYPES, LOAD,
                     MAX_GAUGES, NAMES, OBSTACLE, POINT, POSITIONS, REAL,
                     REQUIRED, SCENE, SOLVER, STRING, TABLE, Derived, joint_section)

__all__ = ["SceneError", "Scene", "Beam", "BeamEnd", "Joint", "Load", "Body", "Obstacle", "Solver",
           "Experiment",
           "GROUND_ONLY_TYPES", "load_scene", "scene_from_dict"]

GROUND_ONLY_TYPES = tuple(name for name, t in JOINT_TYPES.items() if t.ground_only)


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
    damping: float = BEAM.default("damping")
    # Only for the first beam of a network that has no ground joint.
    position0: tuple | None = BEAM.default("position0")
    angle0: float | None = BEAM.default("angle0")
    gauges: tuple = BEAM.default("gauges")  # strain gauge positions from the start [m]
    tip_acceleration: bool = BEAM.default("tip_acceleration")  # an accelerometer at the end


@dataclass
class Joint:
    name: str
    type: str
    parent: BeamEnd | None  # None: the ground
    child: BeamEnd
    at: tuple | None = JOINT.default("at")  # ground point, for joints to the ground
    reference: float = JOINT.default("reference")  # ground direction angles are measured from
    angle0: float | None = JOINT.default("angle0")  # None: set by a closed loop
    stiffness: float = 0.0  # not a spring (a spring joint must give its stiffness)
    damping: float = joint_section("spring").default("damping")
    rest_angle: float | None = joint_section("spring").default("rest_angle")  # None: angle0
    hub_radius: float = joint_section("motion").default("hub_radius")
    rotor_inertia: float = joint_section("torque").default("rotor_inertia")
    gear_ratio: float = joint_section("torque").default("gear_ratio")
    friction_viscous: float = joint_section("torque").default("friction_viscous")
    friction_coulomb: float = joint_section("torque").default("friction_coulomb")
    friction_rate: float = joint_section("torque").default("friction_rate")
    motor: bool = False  # the scene gives it a motor key: its motor parameters exist
    limit_min: float | None = None  # end stops (None: no stop on that side)
    limit_max: float | None = None
    limit_stiffness: float | None = None
    limit_damping: float | None = None  # the linear law's damper, or
    limit_restitution: float | None = None  # the restitution law's coefficient

    @property
    def stop(self):
        """Whether the joint has an end stop (a limit on either side)."""
        return self.limit_min is not None or self.limit_max is not None


@dataclass
class Load:
    name: str
    at: BeamEnd  # the force <name>.force.x, .y acts on this beam end's node


@dataclass
class Body:
    name: str
    attach: BeamEnd
    mass: float
    inertia: float = BODY.default("inertia")
    offset: tuple = BODY.default("offset")  # (along the end's tangent, normal to it)


@dataclass
class Obstacle:
    name: str
    point: tuple   # a point on its surface
    normal: tuple  # unit normal, out of the obstacle
    stiffness: float
    beams: tuple   # the beams whose nodes it touches
    damping: float = OBSTACLE.default("damping")
    friction: float = OBSTACLE.default("friction")
    friction_rate: float = OBSTACLE.default("friction_rate")


@dataclass
class Solver:
    method: str = SOLVER.default("method")
    dt: float = SOLVER.default("dt")  # 0: chosen from the highest natural frequency
    rtol: float = SOLVER.default("rtol")  # adaptive methods
    atol: float = SOLVER.default("atol")
    rho_inf: float = SOLVER.default("rho_inf")  # generalized-alpha
    max_steps: int = SOLVER.default("max_steps")
    energy_tolerance: float = SOLVER.default("energy_tolerance")
    max_work: float = SOLVER.default("max_work")


@dataclass
class Experiment:
    start_time: float = EXPERIMENT.default("start_time")
    stop_time: float = EXPERIMENT.default("stop_time")
    step: float = EXPERIMENT.default("step")


@dataclass
class Scene:
    name: str
    beams: dict[str, Beam]
    joints: dict[str, Joint]
    gravity: float = SCENE.default("gravity")
    axial: str = SCENE.default("axial")
    mass_matrix: str = SCENE.default("mass_matrix")
    bending: str = SCENE.default("bending")
    solver: Solver = field(default_factory=Solver)
    experiment: Experiment = field(default_factory=Experiment)
    description: str = SCENE.default("description")
    source: str = "<scene>"
    loads: dict[str, Load] = field(default_factory=dict)
    bodies: dict[str, Body] = field(default_factory=dict)
    obstacles: dict[str, Obstacle] = field(default_factory=dict)


# ---------------------------------------------------------------------------
# Reading

def load_scene(path, overrides=None, origin=None) -> Scene:
    """Read and validate a scene file; ``overrides`` maps parameter names to values, and
    ``origin`` says where they came from (``"from --set"``, ``"from a start value"``):
    then an error that they cause names them and it, not the file (:func:`_blamed`)."""
    path = Path(path)
    source = printable(str(path))
    try:
        raw = tomllib.loads(_read_text(path, source))
    except tomllib.TOMLDecodeError as exc:
        raise SceneError(f"{source}: not valid TOML: {exc}. Fix: correct the TOML syntax "
                         f"there (strings in quotes, tables as [name], one key = value a "
                         f"line).") from None
    except RecursionError:
        raise SceneError(f"{source}: not valid TOML for a scene: arrays or tables nested too "
                         f"deeply. Fix: a scene nests tables two deep ([beams.<name>]).") from None
    return scene_from_dict(raw, source=source, overrides=overrides, origin=origin)


def _read_text(path: Path, source) -> str:
    def fail(problem, fix):
        raise SceneError(f"{source}: {problem} Fix: {fix}") from None

    try:
        info = path.stat()
    except (FileNotFoundError, NotADirectoryError):
        fail("no such scene file.", "check the path (the shipped scenes are in scenes/).")
    except PermissionError:
        fail("cannot read the scene file: permission denied.",
             "make it and its folders readable.")
    except (OSError, ValueError) as exc:  # ValueError: a NUL in the path
        fail(f"cannot read the scene file: {_reason(exc)}.", "check the path.")
    if stat.S_ISDIR(info.st_mode):
        fail("is a directory, not a scene file.", "give the path of a .toml scene file.")
    if not stat.S_ISREG(info.st_mode):
        fail("is not a regular file (a device, pipe or socket).",
             "give the path of a .toml scene file.")
    try:
        with open(path, "rb") as f:
            data = f.read(schema.MAX_SCENE_BYTES + 1)
    except PermissionError:
        fail("cannot read the scene file: permission denied.", "make it readable (chmod u+r).")
    except OSError as exc:
        fail(f"cannot read the scene file: {_reason(exc)}.", "check the file.")
    if len(data) > schema.MAX_SCENE_BYTES:
        fail(f"is larger than {schema.MAX_SCENE_BYTES} bytes: not a scene file.",
             "give the path of a .toml scene file (a scene is a few kilobytes).")
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        fail(f"not a text file: byte 0x{data[exc.start]:02x} on line {line} is not UTF-8.",
             "give a TOML scene file saved as UTF-8 text.")


def _reason(exc):
    return printable(exc.strerror or str(exc))


def scene_from_dict(raw: dict, source="<scene>", overrides=None, origin=None) -> Scene:
    """Validate a scene given as the dict a TOML file parses to (``raw`` is not changed);
    ``overrides`` and ``origin`` as :func:`load_scene` has them."""
    if not isinstance(raw, dict):
        raise SceneError(f"{source}: a scene is a table of keys, got {show(raw)}.")
    if overrides and origin is not None:
        try:
            return scene_from_dict(raw, source, overrides)
        except SceneError as exc:
            raise _blamed(raw, source, overrides, origin, exc) from None
    raw = _copy_tables(raw)
    if overrides:
        apply_overrides(raw, overrides, source)
    return _Reader(source).scene(raw)


def _blamed(raw, source, overrides, origin, exc):
    """The error ``exc`` of a scene with parameter ``overrides``, said of the overrides
    that cause it and their ``origin`` when the scene is valid without them (else it is
    the file's own error): ``beam2.EI (from --set): EI = -5 is out of range: ...``. The
    culprits are the overrides that fail alone (all of them if only their combination
    does); the message drops the file and its entry, which the user did not write (an
    FMU's scene is in a temporary folder)."""
    try:
        scene_from_dict(raw, source)
    except SceneError:
        return exc
    alone = []
    for name, value in overrides.items():
        try:
            scene_from_dict(raw, source, {name: value})
        except SceneError as one:
            alone.append((name, one))
    names = [name for name, _ in alone] or list(overrides)
    text = str(alone[0][1] if alone else exc)
    reason = text[len(source) + 2:] if text.startswith(f"{source}: ") else text
    if reason.startswith("["):  # the entry, [beams.beam2]
        reason = reason.split("] ", 1)[-1]
    return SceneError(f"{', '.join(printable(n) for n in names)} ({origin}): {reason}")


def _copy_tables(raw):
    """A copy down to the tables parameters are set in ([solver], [beams.<name>], ...);
    the values themselves are never changed."""
    raw = dict(raw)
    for key in schema.TABLES:
        if isinstance(raw.get(key), dict):
            raw[key] = {name: dict(t) if isinstance(t, dict) else t
                        for name, t in raw[key].items()}
    return raw


_FINITE_FIX = "give a finite number (TOML reads a number beyond 1.8e308, such as 1e400, as inf)."


def _number(value):
    return f"{value:g}" if isinstance(value, float) else show(value)


class _Reader:
    def __init__(self, source):
        self.source = source

    def fail(self, entry, problem, fix=""):
        where = f"{self.source}: [{entry}]" if entry else f"{self.source}:"
        raise SceneError(f"{where} {problem}" + (f" Fix: {fix}" if fix else ""))

    def check_keys(self, entry, table, allowed, what):
        if not isinstance(table, dict):
            self.fail(entry, f"must be a table of {what} settings, got {show(table)}.",
                      f"write it as a [{entry}] table of key = value lines.")
        for key in table:
            if key not in allowed:
                close = difflib.get_close_matches(str(key), sorted(allowed), n=1)
                hint = f"did you mean '{close[0]}'?" if close else ""
                self.fail(entry, f"unknown key {quoted(key)}.",
                          f"{hint} Allowed keys: {', '.join(sorted(allowed))}.".strip())

    # -- values -----------------------------------------------------------
    def section(self, entry, table, section, owner, what):
        """The values of a table's keys, checked against the schema; a key given in
        another unit (``angle0_deg``, ``mass_per_length``) lands under its own name."""
        self.check_keys(entry, table, section.names, what)
        values = {}
        for key in section.keys:
            if key.type == TABLE or key.instead_of:
                continue
            alternatives = [k for k in section.keys if k.instead_of == key.name]
            given = [k for k in alternatives if k.name in table]
            if given and key.name in table:
                self.fail(entry, f"both '{key.name}' ({key.unit}) and '{given[0].name}' "
                                 f"({given[0].unit}) are given.", "keep one of them.")
            qualified = f"{owner}{key.name}"
            if given:
                values[key.name] = self.converted(entry, table, given[0], key, owner, values)
            elif key.name in table:
                values[key.name] = self.value(entry, key, table[key.name], qualified)
            elif key.default is REQUIRED:
                also = "".join(f", or {k.name} = <value>" for k in alternatives)
                what_ = f" (parameter {qualified})" if key.parameter else ""
                self.fail(entry, f"missing '{key.name}'.",
                          f"add {key.name} = {key.example}{what_}{also}.")
            elif isinstance(key.default, Derived) and key.default.compute:
                values[key.name] = key.default.compute(values)
            else:
                values[key.name] = key.default
        return values

    def converted(self, entry, table, alt, key, owner, values):
        """A value given under another key: degrees, or per length."""
        value = self.value(entry, alt, table[alt.name], f"{owner}{alt.name}")
        if alt.unit == "deg":
            return math.radians(value)
        total = value * values[alt.per]
        self.check_range(entry, key, f"{owner}{key.name}", total,
                         f"{alt.name} = {value:g} with {alt.per} = {values[alt.per]:g} gives "
                         f"{key.name} = {total:g}, out of range:")
        return total

    def value(self, entry, key, value, qualified):
        if key.type == REAL:
            return self.real(entry, key, key.name, value, qualified)
        if key.type == INTEGER:
            return self.integer(entry, key, value, qualified)
        if key.type == POINT:
            return self.point(entry, key, value, qualified)
        if key.type == POSITIONS:
            return self.positions(entry, key, value, qualified)
        if key.type == NAMES:
            if not (isinstance(value, list) and all(isinstance(v, str) for v in value)):
                self.fail(entry, f"{key.name} = {show(value)} must be a list of names.",
                          f"e.g. {key.name} = {key.example}.")
            return tuple(value)
        if key.type == BOOLEAN:
            if not isinstance(value, bool):
                self.fail(entry, f"{key.name} = {show(value)} is not true or false.",
                          f"write {key.name} = true or {key.name} = false (no quotes).")
            return value
        if key.choices:
            return self.choice(entry, key, value)
        if key.type == STRING and not isinstance(value, str):
            self.fail(entry, f"{key.name} = {show(value)} is not a string.",
                      f'write it in quotes: {key.name} = "...".')
        return value  # a free string, or a BeamEnd the joint reader resolves

    def real(self, entry, key, name, value, qualified):
        label = f"parameter {qualified}" if key.parameter else qualified
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            unit = f" in {key.unit}" if key.unit else ""
            self.fail(entry, f"{name} = {show(value)} is not a number ({label}).",
                      f"give a number{unit}.")
        try:
            number = float(value)
        except OverflowError:  # an integer beyond float64
            self.fail(entry, f"{name} = {show(value)} is too large for a float64 ({label}).",
                      "give a number below 1.8e308 in magnitude.")
        if not math.isfinite(number):
            self.fail(entry, f"{name} = {_number(value)} is not finite ({label}).",
                      _FINITE_FIX if math.isinf(number) else "give a finite number.")
        self.check_range(entry, key, qualified, number, f"{name} = {_number(value)} is out of "
                                                        f"range:")
        return number

    def integer(self, entry, key, value, qualified):
        label = f"parameter {qualified}" if key.parameter else qualified
        shown = _number(value)
        if isinstance(value, float):
            if not math.isfinite(value):
                self.fail(entry, f"{key.name} = {shown} is not finite ({label}).",
                          _FINITE_FIX if math.isinf(value) else "give a whole number.")
            if value.is_integer():
                value = int(value)
        if isinstance(value, bool) or not isinstance(value, int):
            self.fail(entry, f"{key.name} = {shown} is not an integer ({label}).",
                      f"give a whole number{self.example(key)}.")
        self.check_range(entry, key, qualified, value, f"{key.name} = {shown} is out of range:")
        return value

    @staticmethod
    def example(key):
        return f", e.g. {key.name} = {key.example}" if key.example != "<value>" else ""

    def check_range(self, entry, key, qualified, value, problem):
        lo, hi = key.minimum, key.maximum
        if lo is not None and (value < lo.value or (value == lo.value and not lo.inclusive)):
            bound, op = lo, ">=" if lo.inclusive else ">"
            fix = f"give a positive {key.name}." if op == ">" and lo.value == 0 else \
                f"give {key.name} >= {_number(lo.value)}."
        elif hi is not None and (value > hi.value or (value == hi.value and not hi.inclusive)):
            bound, op = hi, "<=" if hi.inclusive else "<"
            fix = f"give {key.name} {op} {_number(hi.value)}" + \
                (f" (in {key.unit})." if key.unit else ".")
        else:
            return
        why = f" ({bound.why})" if bound.why else ""
        self.fail(entry, f"{problem} {qualified} must be {op} {_number(bound.value)}{why}.",
                  key.fix or fix)

    def positions(self, entry, key, value, qualified):
        if not isinstance(value, list) or len(value) > MAX_GAUGES:
            self.fail(entry, f"{key.name} = {show(value)} must be a list of at most "
                             f"{MAX_GAUGES} distances in metres.",
                      f"e.g. {key.name} = {key.example}.")
        return tuple(self.real(entry, key, f"{key.name}[{i}]", v, f"{qualified}[{i}]")
                     for i, v in enumerate(value))

    def point(self, entry, key, value, qualified):
        if not isinstance(value, list) or len(value) != 2:
            self.fail(entry, f"{key.name} = {show(value)} must be a point [x, y] in metres.",
                      f"e.g. {key.name} = [0.0, 0.0].")
        return tuple(self.real(entry, key, f"{key.name}[{i}]", v, f"{qualified}[{i}]")
                     for i, v in enumerate(value))

    def choice(self, entry, key, value):
        if not isinstance(value, str) or value not in key.choices:
            allowed = list(key.choices)
            self.fail(entry, f"{key.name} = {show(value)} is not one of {', '.join(allowed)}.",
                      f"set {key.name} to one of {', '.join(repr(a) for a in allowed)}.")
        return value

    # -- tables -----------------------------------------------------------
    def scene(self, raw) -> Scene:
        values = self.section("", raw, SCENE, "", "scene")
        name = values["name"]
        if isinstance(name, Derived):  # not given: the file's name
            name = Path(self.source).stem
        if not name.isidentifier():
            self.fail("", f"name = {show(name)} must be an identifier (letters, digits, '_').",
                      "rename it with letters, digits and '_' (not starting with a digit): "
                      "it names the FMU.")
        beams_raw = raw.get("beams")
        if not beams_raw:
            self.fail("beams", "the scene has no beams.", "add a [beams.<name>] table.")
        if not isinstance(beams_raw, dict):
            self.fail("beams", f"must be tables [beams.<name>], got {show(beams_raw)}.",
                      "write each beam as a [beams.<name>] table.")
        beams = {n: self.beam(n, t) for n, t in beams_raw.items()}
        joints_raw = raw.get("joints", {})
        if not isinstance(joints_raw, dict):
            self.fail("joints", f"must be tables [joints.<name>], got {show(joints_raw)}.",
                      "write each joint as a [joints.<name>] table.")
        joints = {n: self.joint(n, t, beams) for n, t in joints_raw.items()}
        loads_raw = raw.get("loads", {})
        if not isinstance(loads_raw, dict):
            self.fail("loads", f"must be tables [loads.<name>], got {show(loads_raw)}.",
                      "write each load as a [loads.<name>] table.")
        loads = {n: self.load(n, t, beams) for n, t in loads_raw.items()}
        bodies_raw = raw.get("bodies", {})
        if not isinstance(bodies_raw, dict):
            self.fail("bodies", f"must be tables [bodies.<name>], got {show(bodies_raw)}.",
                      "write each body as a [bodies.<name>] table.")
        bodies = {n: self.body(n, t, beams) for n, t in bodies_raw.items()}
        obstacles_raw = raw.get("obstacles", {})
        if not isinstance(obstacles_raw, dict):
            self.fail("obstacles", f"must be tables [obstacles.<name>], got "
                                   f"{show(obstacles_raw)}.",
                      "write each obstacle as an [obstacles.<name>] table.")
        obstacles = {n: self.obstacle(n, t, beams) for n, t in obstacles_raw.items()}
        for name_ in list(beams) + list(joints) + list(loads) + list(bodies) + list(obstacles):
            if not (isinstance(name_, str) and name_.isidentifier()):
                self.fail("", f"name {quoted(name_)} is not an identifier.",
                          "beam, joint, load, body and obstacle names become FMU variable "
                          "prefixes: use letters, digits and '_'.")
        clash = set(beams) & set(joints)
        if clash:
            self.fail("", f"{sorted(clash)} name both a beam and a joint.", "rename one of them.")
        clash = set(loads) & (set(beams) | set(joints))
        if clash:
            self.fail("", f"{sorted(clash)} name both a load and a beam or joint.",
                      "rename one of them.")
        clash = set(bodies) & (set(beams) | set(joints) | set(loads))
        if clash:
            self.fail("", f"{sorted(clash)} name both a body and a beam, joint or load.",
                      "rename one of them.")
        clash = set(obstacles) & (set(beams) | set(joints) | set(loads) | set(bodies))
        if clash:
            self.fail("", f"{sorted(clash)} name both an obstacle and a beam, joint, load or "
                          f"body.", "rename one of them.")
        self.network(beams, joints, bodies)
        solver = Solver(**self.section("solver", raw.get("solver", {}), SOLVER, "solver.",
                                       "solver"))
        experiment = self.experiment(raw.get("experiment", {}))
        return Scene(name=name, beams=beams, joints=joints, gravity=values["gravity"],
                     axial=values["axial"], mass_matrix=values["mass_matrix"],
                     bending=values["bending"], solver=solver, experiment=experiment,
                     description=values["description"], source=self.source, loads=loads,
                     bodies=bodies, obstacles=obstacles)

    def beam(self, name, t) -> Beam:
        shown = printable(name)
        beam = Beam(name, **self.section(f"beams.{shown}", t, BEAM, f"{shown}.", "beam"))
        beyond = [s for s in beam.gauges if s > beam.length]
        if beyond:
            self.fail(f"beams.{shown}", f"gauge at {beyond[0]:g} m is beyond the beam's length "
                                        f"{beam.length:g} m.",
                      "give gauge positions from 0 to the length, measured from the start.")
        return beam

    def beam_end(self, entry, key, value, beams, default_end):
        if not isinstance(value, str):
            self.fail(entry, f"{key} = {show(value)} must be a string like 'beam1.end'.")
        beam, _, end = value.partition(".")
        end = end or default_end
        if beam not in beams:
            self.fail(entry, f"{key} = {show(value)}: there is no beam named "
                             f"{quoted(beam)}.",
                      f"use one of: {', '.join(printable(b) for b in beams)}.")
        if end not in ("start", "end"):
            self.fail(entry, f"{key} = {show(value)}: a beam end is '.start' or '.end'.")
        return BeamEnd(beam, end)

    def joint(self, name, t, beams) -> Joint:
        shown = printable(name)
        entry = f"joints.{shown}"
        if not isinstance(t, dict):
            self.fail(entry, f"must be a table, got {show(t)}.",
                      f"write the joint as a [joints.{shown}] table.")
        jtype = self.choice(entry, JOINT["type"], t.get("type", JOINT.default("type")))
        values = self.section(entry, t, joint_section(jtype), f"{shown}.", f"'{jtype}' joint")
        child = self.beam_end(entry, "child", values.pop("child"), beams, "start")
        parent_raw = values.pop("parent")
        parent = None if parent_raw == "ground" else self.beam_end(
            entry, "parent", parent_raw, beams, "end")
        ground_only = JOINT_TYPES[jtype].ground_only
        if parent is not None and ground_only:
            self.fail(entry, f"a '{jtype}' joint must have parent = 'ground'.", ground_only)
        if parent is not None and parent.beam == child.beam:
            self.fail(entry, f"joins beam '{child.beam}' to itself.", "join two different beams.")
        if parent is None and values["at"] is None:
            self.fail(entry, "a joint to the ground needs 'at' = [x, y].", "add at = [0.0, 0.0].")
        if parent is not None:
            for key in ("at", "reference", "reference_deg"):
                if key in t:
                    self.fail(entry, f"'{key}' applies only to joints to the ground.",
                              f"remove {key}.")
        del values["type"]
        # an elastic joint's rotor is a degree of freedom of its own, not a motor joint's
        motor = jtype != "elastic" and any(k.name in t for k in schema.MOTOR_KEYS)
        joint = Joint(name, jtype, parent, child, **values, motor=motor)
        self.stops(entry, joint)
        return joint

    def stops(self, entry, j):
        """The end stops' keys fit together: a limit needs the stiffness, the stiffness and
        the laws need a limit, one law at most, the lower limit below the upper."""
        given = [k for k in ("limit_stiffness", "limit_damping", "limit_restitution")
                 if getattr(j, k) is not None]
        if not j.stop:
            if given:
                self.fail(entry, f"'{given[0]}' without an end stop.",
                          "add limit_min and/or limit_max (rad, or limit_min_deg, "
                          f"limit_max_deg), or remove {given[0]}.")
            return
        if j.limit_stiffness is None:
            self.fail(entry, "an end stop (limit_min or limit_max) needs 'limit_stiffness'.",
                      "add limit_stiffness = <N.m/rad>, the stop's torque per radian beyond "
                      "the limit.")
        if j.limit_damping is not None and j.limit_restitution is not None:
            self.fail(entry, f"joint '{j.name}' gives both 'limit_damping' and "
                             f"'limit_restitution': they are two laws of the end stop.",
                      "keep limit_damping (a linear spring-damper) or limit_restitution (a "
                      "restitution law), not both.")
        if j.limit_min is not None and j.limit_max is not None and \
                not j.limit_min < j.limit_max:
            self.fail(entry, f"limit_min = {j.limit_min:g} rad must be below limit_max = "
                             f"{j.limit_max:g} rad.",
                      "give the lower stop in limit_min and the upper in limit_max.")

    def load(self, name, t, beams) -> Load:
        shown = printable(name)
        entry = f"loads.{shown}"
        values = self.section(entry, t, LOAD, f"{shown}.", "load")
        return Load(name, self.beam_end(entry, "at", values["at"], beams, "end"))

    def body(self, name, t, beams) -> Body:
        shown = printable(name)
        entry = f"bodies.{shown}"
        values = self.section(entry, t, BODY, f"{shown}.", "body")
        attach = self.beam_end(entry, "attach", values.pop("attach"), beams, "end")
        return Body(name, attach, **values)

    def obstacle(self, name, t, beams) -> Obstacle:
        shown = printable(name)
        entry = f"obstacles.{shown}"
        values = self.section(entry, t, OBSTACLE, f"{shown}.", "obstacle")
        nx, ny = values["normal"]
        length = math.hypot(nx, ny)
        if not length > 0.0:
            self.fail(entry, f"normal = {show(t['normal'])} is zero: it has no direction.",
                      "give the direction out of the obstacle, e.g. normal = [0.0, 1.0] for a "
                      "floor.")
        values["normal"] = (nx / length, ny / length)
        if isinstance(values["beams"], Derived):
            values["beams"] = tuple(beams)
        for beam in values["beams"]:
            if beam not in beams:
                self.fail(entry, f"beams: there is no beam named {quoted(beam)}.",
                          f"use some of: {', '.join(printable(b) for b in beams)}.")
        return Obstacle(name, **values)

    def network(self, beams, joints, bodies):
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
        for j in joints.values():
            ends = [str(j.child)] + ([str(j.parent)] if j.parent else [])
            held = [e for e in ends if e in clamped]
            if j.motor and held:
                self.fail(f"joints.{j.name}", f"a motor joint at beam end '{held[0]}', which "
                          f"'{clamped[held[0]]}' clamps: the rotor would turn with that hub.",
                          "put the motor on the hub (a motion joint) or on a joint between "
                          "unclamped beam ends.")
        for body in bodies.values():
            if str(body.attach) in clamped:
                self.fail(f"bodies.{body.name}", f"attached to beam end '{body.attach}', which "
                          f"'{clamped[str(body.attach)]}' holds (the ground or a hub carries it).",
                          "attach it to a free beam end.")

    def experiment(self, t) -> Experiment:
        values = self.section("experiment", t, EXPERIMENT, "experiment.", "experiment")
        start, stop = values["start_time"], values["stop_time"]
        if stop <= start:
            self.fail("experiment", f"stop_time = {stop:g} must be after start_time = {start:g}.",
                      "give a stop_time greater than the start_time.")
        return Experiment(**values)
