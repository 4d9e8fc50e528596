"""The scene keys: one table of every key a scene file may hold.

Each key has a type, a unit, a default, a description and its allowed values
(choices or bounds). The loader validates with it (:mod:`model.scene`), the
parameters users set by name come from it (:mod:`model.scene.parameters`: ``--set``,
FMU variables, sweeps), the dataclasses of :mod:`model.scene` take their
defaults from it, and the key reference in docs/scenes.md is rendered from it
(``python -m flexbeam_tools.schema_doc --write``).

Adding a key is a row here plus the code that uses its value:

- a top-level, ``[solver]`` or ``[experiment]`` key: a :class:`Key` in
  ``SCENE``, ``SOLVER`` or ``EXPERIMENT`` and a field of the same name in the
  dataclass the section is read into;
- a key of every beam or joint: a :class:`Key` in ``BEAM`` or ``JOINT``; a key
  of one joint type: in that type's ``keys`` in ``JOINT_TYPES``; a new joint type
  or a new choice: an entry in ``JOINT_TYPES`` or in the key's ``choices``;
- a new kind of table (``[<kind>.<name>]``): a :class:`Section`, a ``Table``
  key in ``SCENE`` and its entry in ``TABLES``, and a reader in model/scene.py;
- a new type of value (a list of gauge positions): a type constant here and its
  check in ``_Reader.value`` (model/scene.py).

A key with ``parameter`` set is also a parameter. Parameters are listed by
generation first, so that a parameter added later takes the next value
references of the FMU and the existing ones keep theirs.

This module imports nothing from the package: everything else reads it.
"""
from dataclasses import dataclass, field

# Types of a key's value.
REAL, INTEGER, STRING = "Real", "Integer", "String"  # also the FMU variable types
BOOLEAN = "Boolean"      # true or false
POINT = "Point"          # [x, y] in metres
POSITIONS = "Positions"  # [s1, s2, ...]: places along a beam, in metres from its start
BEAM_END = "BeamEnd"     # "<beam>.start" or "<beam>.end"
TABLE = "Table"          # a sub-table ([solver]) or tables of named entries ([beams.<name>])
NAMES = "Names"          # ["beam1", "beam2"]: names of beams

# Beams have at most this many elements: a finer mesh makes assembly and every
# step cost more than a co-simulation master should wait for.
MAX_ELEMENTS = 4096
# Lengths, masses, stiffnesses and coordinates stay below this in magnitude: the
# element formulas multiply up to three of them (EI / l^3, m l^2), which then
# stays inside float64 (1.8e308).
LARGEST = 1e100
# Strain gauges per beam: each adds two outputs.
MAX_GAUGES = 64
# The largest value an FMI 2.0 Integer carries (a 32-bit int).
FMI_INTEGER_MAX = 2**31 - 1
# A scene file is a few kilobytes; parsing this much takes well under a second.
MAX_SCENE_BYTES = 256 * 1024


class _Required:
    def __repr__(self):
        return "REQUIRED"


REQUIRED = _Required()  # a key without a default: the scene must give it


@dataclass(frozen=True)
class Derived:
    """A default computed from other keys (or from the file); ``text`` says how."""
    text: str
    compute: object = None  # values read so far -> default; None: the loader computes it


@dataclass(frozen=True)
class Bound:
    """One side of a key's range: ``value``, inclusive or not, and why it is there."""
    value: float
    inclusive: bool = True
    why: str = ""


POSITIVE = Bound(0.0, inclusive=False)
NON_NEGATIVE = Bound(0.0)
OVERFLOW_HIGH = Bound(LARGEST, why="beyond it the element formulas overflow float64")
OVERFLOW_LOW = Bound(-LARGEST, why=OVERFLOW_HIGH.why)


@dataclass(frozen=True)
class Key:
    """One scene key. ``description`` may name its owner as ``{0}`` (``length of {0}``
    becomes ``length of beam1`` for the parameter ``beam1.length``)."""
    name: str
    type: str
    description: str
    unit: str = ""
    default: object = None        # REQUIRED, a value, a Derived, or None: no value
    choices: dict = field(default_factory=dict)  # allowed value -> what it means
    minimum: Bound | None = None
    maximum: Bound | None = None
    instead_of: str = ""          # another way to give that key: in degrees, or per length
    per: str = ""                 # with instead_of: the value is multiplied by this key's
    parameter: int = 0            # 0: not a parameter; else its generation (1, 2, ...)
    example: str = "<value>"      # shown in the fix for a missing key
    fix: str = ""                 # the fix for a value out of range, when the bound alone is not

    def describe(self, owner=""):
        """The description with its owner and its choices spelled out."""
        text = self.description.format(owner)
        if self.choices:
            text += ": " + ", ".join(f"'{c}' ({meaning})" for c, meaning in self.choices.items())
        return text


@dataclass(frozen=True)
class Section:
    """The keys of one table; ``entry`` is how the table is written in a scene file
    (``solver``, ``beams.<beam>``; the top level has none)."""
    entry: str
    description: str
    keys: tuple

    def __post_init__(self):
        object.__setattr__(self, "_by_name", {k.name: k for k in self.keys})

    def __getitem__(self, name) -> Key:
        return self._by_name[name]

    def __contains__(self, name):
        return name in self._by_name

    @property
    def names(self):
        return list(self._by_name)

    def default(self, name):
        """The default value of a key, with derived defaults worked out from the
        defaults they derive from."""
        value = self[name].default
        if isinstance(value, Derived) and value.compute is not None:
            return value.compute({k.name: self.default(k.name) for k in self.keys
                                  if k.name != name and not isinstance(k.default, Derived)})
        return value


@dataclass(frozen=True)
class JointType:
    name: str
    description: str
    keys: tuple = ()           # beyond the keys every joint has
    ground_only: str = ""      # why (and what to do instead), if it joins a beam to the ground only


def _angle(name, description, default=None, parameter=0):
    """An angle: in radians under ``name``, in degrees under ``name_deg``."""
    return (Key(name, REAL, description, "rad", default, parameter=parameter),
            Key(name + "_deg", REAL, f"{name} in degrees", "deg", instead_of=name))


METHODS = {
    "rk4": "classical Runge-Kutta, fixed step, the paper's integrator",
    "verlet": "velocity Verlet, fixed step, symplectic",
    "dopri5": "Dormand-Prince 5(4), adaptive, error-controlled",
    "genalpha": "implicit generalized-alpha, for steps far above the explicit limit",
}

#: solver.max_work came after the motors' keys (MOTOR_GENERATION = 3)
WORK_GENERATION = 4

SOLVER = Section("solver", "how the equations of motion are integrated", (
    Key("method", STRING, "integrator", default="rk4", choices=METHODS, parameter=1),
    Key("dt", REAL, "largest internal integration step (0: automatic, from the highest "
        "natural frequency)", "s", 2.5e-4, minimum=NON_NEGATIVE, parameter=1),
    Key("rtol", REAL, "relative error tolerance of the adaptive method", default=1e-6,
        minimum=POSITIVE, parameter=1),
    Key("atol", REAL, "absolute error tolerance of the adaptive method", default=1e-9,
        minimum=POSITIVE, parameter=1),
    Key("rho_inf", REAL, "high-frequency spectral radius of the implicit method "
        "(1: no numerical damping, 0: the most)", default=0.8, minimum=NON_NEGATIVE,
        maximum=Bound(1.0), fix="use 0 (most damping) to 1 (none).", parameter=1),
    Key("max_steps", INTEGER, "largest number of internal steps one segment may take; a "
        "longer request is refused before it starts", default=20_000_000,
        minimum=Bound(1), maximum=Bound(FMI_INTEGER_MAX, why="the largest FMI Integer"),
        parameter=2),
    Key("energy_tolerance", REAL, "energy-balance residual, relative to the run's energy "
        "scale, above which a run warns once", default=2e-2, minimum=POSITIVE, parameter=2),
    Key("max_work", REAL, "largest number of force evaluations x degrees of freedom one "
        "segment may take (about a minute of computing); a longer request is refused "
        "before it starts", default=2e9, minimum=POSITIVE, maximum=OVERFLOW_HIGH,
        parameter=WORK_GENERATION),
))

EXPERIMENT = Section("experiment", "the FMU's DefaultExperiment and the command line's run", (
    Key("start_time", REAL, "start time", "s", 0.0),
    Key("stop_time", REAL, "stop time", "s",
        Derived("start_time + 1", lambda values: values["start_time"] + 1.0)),
    Key("step", REAL, "communication step", "s", 1e-3, minimum=POSITIVE),
))

_LENGTH_RANGE = dict(minimum=POSITIVE, maximum=OVERFLOW_HIGH)
BEAM = Section("beams.<beam>", "a flexible beam", (
    Key("length", REAL, "length of {0}", "m", REQUIRED, parameter=1, **_LENGTH_RANGE),
    Key("mass", REAL, "mass of {0}", "kg", REQUIRED, parameter=1, **_LENGTH_RANGE),
    Key("mass_per_length", REAL, "mass per unit length of {0}", "kg/m", instead_of="mass",
        per="length", **_LENGTH_RANGE),
    Key("EI", REAL, "bending stiffness of {0}", "N.m2", REQUIRED, parameter=1,
        **_LENGTH_RANGE),
    Key("EA", REAL, "axial stiffness of {0}", "N", REQUIRED, parameter=1, **_LENGTH_RANGE),
    Key("damping", REAL, "stiffness-proportional (Rayleigh) damping of {0}: a mode of "
        "frequency omega gets the damping ratio damping*omega/2", "s", 0.0,
        minimum=NON_NEGATIVE, maximum=OVERFLOW_HIGH, parameter=1),
    Key("elements", INTEGER, "number of finite elements of {0} (>= 2)", default=REQUIRED,
        minimum=Bound(2, why="a beam needs an interior node to bend"),
        maximum=Bound(MAX_ELEMENTS, why="finer meshes take too long to assemble and step"), parameter=1,
        example="4"),
    Key("position0", POINT, "position of the start of {0} at t = 0, for the first beam of "
        "a network without joints to the ground", "m",
        minimum=OVERFLOW_LOW, maximum=OVERFLOW_HIGH),
    *_angle("angle0", "direction of {0} at t = 0, for the first beam of a network without "
            "joints to the ground"),
    Key("gauges", POSITIONS, "strain gauges on {0}, at these distances from its start (at "
        f"most {MAX_GAUGES}): outputs <beam>.gauge1.curvature, .moment, ...", "m", (),
        minimum=NON_NEGATIVE, maximum=OVERFLOW_HIGH, example="[0.1, 0.5]"),
    Key("tip_acceleration", BOOLEAN, "true: an accelerometer at the end of {0}, outputs "
        "<beam>.tip.acceleration.x, .y [m/s2] at each communication point", "", False),
))

# A motor at a torque or spring joint: a rotor on the parent geared to the joint, and
# friction at the joint. A joint that gives any of these keys is a motor joint; its
# parameters are a later generation, so they follow a scene's older parameters.
MOTOR_GENERATION = 3
FRICTION_RATE = 0.01  # rad/s: below this joint rate Coulomb friction fades out (tanh)
MOTOR_KEYS = (
    Key("rotor_inertia", REAL, "moment of inertia of the rotor of motor joint {0} (motor side, "
        "mounted on the parent, turning at the parent's rate + gear_ratio x the joint rate)",
        "kg.m2", 0.0, minimum=NON_NEGATIVE, maximum=OVERFLOW_HIGH, parameter=MOTOR_GENERATION),
    Key("gear_ratio", REAL, "gear ratio of motor joint {0}: the motor rate over the joint rate",
        "", 1.0, minimum=POSITIVE, maximum=OVERFLOW_HIGH, parameter=MOTOR_GENERATION),
    Key("friction_viscous", REAL, "viscous friction of motor joint {0} (joint side)",
        "N.m.s/rad", 0.0, minimum=NON_NEGATIVE, maximum=OVERFLOW_HIGH,
        parameter=MOTOR_GENERATION),
    Key("friction_coulomb", REAL, "Coulomb friction torque of motor joint {0} (joint side), "
        "smoothed as friction_coulomb x tanh(rate / friction_rate)", "N.m", 0.0,
        minimum=NON_NEGATIVE, maximum=OVERFLOW_HIGH, parameter=MOTOR_GENERATION),
    Key("friction_rate", REAL, "joint rate of motor joint {0} over which the Coulomb friction "
        "builds up (its smoothing; it acts as a viscous friction_coulomb / friction_rate "
        "near rest)", "rad/s", FRICTION_RATE, minimum=POSITIVE, maximum=OVERFLOW_HIGH,
        parameter=MOTOR_GENERATION),
)

# An end stop on a revolute joint's angle: a one-sided torsional spring beyond each limit,
# with a damper (limit_damping) or a restitution law (limit_restitution), never both.
STOP_KEYS = (
    *_angle("limit_min", "lower end stop of joint {0}: below it the stop pushes the angle back"),
    *_angle("limit_max", "upper end stop of joint {0}: above it the stop pushes the angle back"),
    Key("limit_stiffness", REAL, "stiffness of the end stops of joint {0} (required with a "
        "limit)", "N.m/rad", minimum=POSITIVE, maximum=OVERFLOW_HIGH),
    Key("limit_damping", REAL, "damping of the end stops of joint {0}: a linear spring-damper "
        "whose torque is clipped so that it only pushes (not with limit_restitution)",
        "N.m.s/rad", minimum=NON_NEGATIVE, maximum=OVERFLOW_HIGH),
    Key("limit_restitution", REAL, "coefficient of restitution of the end stops of joint {0}: "
        "a Hunt-Crossley law whose damping is set by it and the impact rate, so that a rigid "
        "link rebounds at this fraction of its impact rate (not with limit_damping)", "",
        minimum=POSITIVE, maximum=Bound(1.0), fix="give 0 < limit_restitution <= 1 (1: no "
        "damping)."),
)

# An elastic joint (the flexible-joint robot model of Spong): the motor rotor is a degree
# of freedom of its own, joined to the link through the gear and a torsional spring and
# damper; the friction keys act on the motor side. Its parameters are a later generation.
ELASTIC_GENERATION = 5
ELASTIC_KEYS = (
    Key("stiffness", REAL, "torsional stiffness of elastic joint {0} between the gear's output "
        "(motor angle / gear_ratio) and the link (link side)", "N.m/rad", REQUIRED,
        minimum=POSITIVE, maximum=OVERFLOW_HIGH, parameter=ELASTIC_GENERATION),
    Key("damping", REAL, "torsional damping of elastic joint {0} on the spring's rate of "
        "deflection (link side)", "N.m.s/rad", 0.0, minimum=NON_NEGATIVE,
        maximum=OVERFLOW_HIGH, parameter=ELASTIC_GENERATION),
    Key("rotor_inertia", REAL, "moment of inertia of the motor rotor of elastic joint {0} "
        "(motor side, a constant diagonal mass entry on the motor angle)", "kg.m2", REQUIRED,
        minimum=POSITIVE, maximum=OVERFLOW_HIGH, parameter=ELASTIC_GENERATION),
    Key("gear_ratio", REAL, "gear ratio of elastic joint {0}: the motor angle over the link "
        "angle at a relaxed spring", "", 1.0, minimum=POSITIVE, maximum=OVERFLOW_HIGH,
        parameter=ELASTIC_GENERATION),
    Key("friction_viscous", REAL, "viscous friction of the motor of elastic joint {0} (motor "
        "side)", "N.m.s/rad", 0.0, minimum=NON_NEGATIVE, maximum=OVERFLOW_HIGH,
        parameter=ELASTIC_GENERATION),
    Key("friction_coulomb", REAL, "Coulomb friction torque of the motor of elastic joint {0} "
        "(motor side), smoothed as friction_coulomb x tanh(motor rate / friction_rate)", "N.m",
        0.0, minimum=NON_NEGATIVE, maximum=OVERFLOW_HIGH, parameter=ELASTIC_GENERATION),
    Key("friction_rate", REAL, "motor rate of elastic joint {0} over which the Coulomb friction "
        "builds up (its smoothing)", "rad/s", FRICTION_RATE, minimum=POSITIVE,
        maximum=OVERFLOW_HIGH, parameter=ELASTIC_GENERATION),
)

JOINT_TYPES = {t.name: t for t in (
    JointType("free", "revolute joint", keys=STOP_KEYS),
    JointType("torque", "revolute joint with an input torque <joint>.torque, positive "
              "counter-clockwise on the child", keys=MOTOR_KEYS + STOP_KEYS),
    JointType("spring", "revolute joint with a rotational spring and damper", keys=(
        Key("stiffness", REAL, "rotational stiffness of spring joint {0}", "N.m/rad", REQUIRED,
            minimum=POSITIVE, maximum=OVERFLOW_HIGH, parameter=1),
        Key("damping", REAL, "rotational damping of spring joint {0}", "N.m.s/rad", 0.0,
            minimum=NON_NEGATIVE, maximum=OVERFLOW_HIGH, parameter=1),
        *_angle("rest_angle", "unloaded angle of spring joint {0} (default: its angle0)",
                parameter=1),
        *MOTOR_KEYS,
        *STOP_KEYS,
    )),
    JointType("motion", "a hub on the ground driven by the inputs <joint>.angle, .rate and "
              ".acceleration; the child is clamped to it", keys=(
        Key("hub_radius", REAL, "radius of the hub of motion joint {0}", "m", 0.0,
            minimum=NON_NEGATIVE, maximum=OVERFLOW_HIGH, parameter=1),
    ), ground_only="a motion joint is a hub on the ground: set parent = 'ground'."),
    JointType("clamp", "a beam root clamped to the ground",
              ground_only="a rigid beam-to-beam clamp is not a shared-node joint in this method; "
                          "use type = 'spring' with a stiffness far above the beams' EI/length "
                          "(a geared or welded connection)."),
    JointType("elastic", "revolute joint driven through an elastic gear: a motor rotor of its "
              "own (outputs <joint>.motor.angle, .motor.rate), the input torque "
              "<joint>.torque on the rotor, a torsional spring and damper to the link "
              "(output <joint>.spring.torque)", keys=ELASTIC_KEYS + STOP_KEYS),
)}

JOINT = Section("joints.<joint>", "a joint: a node shared by beam ends, or a beam end and the "
                "ground", (
    Key("type", STRING, "joint type", default="free",
        choices={t.name: t.description for t in JOINT_TYPES.values()}),
    Key("parent", BEAM_END, "'ground', or the beam end the child hangs from", default="ground",
        example="'<beam>.end'"),
    Key("child", BEAM_END, "the beam end the joint moves", default=REQUIRED,
        example="'<beam>.start'"),
    Key("at", POINT, "ground point, for joints to the ground (required there)", "m",
        minimum=OVERFLOW_LOW, maximum=OVERFLOW_HIGH, example="[0.0, 0.0]"),
    *_angle("reference", "ground direction the joint angle is measured from, for joints to "
            "the ground", default=0.0),
    *_angle("angle0", "angle of joint {0} at t = 0 (beams straight)", parameter=1),
))


LOAD = Section("loads.<load>", "a point force at a beam end, given in the global frame by the "
               "inputs <load>.force.x and <load>.force.y", (
    Key("at", BEAM_END, "the beam end the force acts on", default=REQUIRED,
        example="'<beam>.end'"),
))


BODY = Section("bodies.<body>", "a rigid body fixed to a beam end: it moves with that end's "
               "node and turns with the beam's tangent there", (
    Key("attach", BEAM_END, "the beam end the body is fixed to", default=REQUIRED,
        example="'<beam>.end'"),
    Key("mass", REAL, "mass of body {0}", "kg", REQUIRED, minimum=POSITIVE, maximum=OVERFLOW_HIGH,
        parameter=3),
    Key("inertia", REAL, "moment of inertia of body {0} about its centre of mass", "kg.m2", 0.0,
        minimum=NON_NEGATIVE, maximum=OVERFLOW_HIGH, parameter=3),
    Key("offset", POINT, "centre of mass of body {0} from the attachment point: along the "
        "beam's direction (start to end) at that end, and 90 deg counter-clockwise from it",
        "m", (0.0, 0.0), minimum=OVERFLOW_LOW, maximum=OVERFLOW_HIGH),
))


# An obstacle's Coulomb friction is smoothed like a motor joint's (FRICTION_RATE): its
# coefficient times the normal force times tanh(sliding speed / friction_rate).
CONTACT_FRICTION_RATE = 0.01  # m/s: below this sliding speed the Coulomb friction fades out
OBSTACLE = Section("obstacles.<obstacle>", "a half-plane that pushes on the beams' nodes "
                   "that penetrate it (the nodes the scene fixes or drives excepted)", (
    Key("point", POINT, "a point on the surface of obstacle {0}", "m", REQUIRED,
        minimum=OVERFLOW_LOW, maximum=OVERFLOW_HIGH, example="[0.0, -1.0]"),
    Key("normal", POINT, "direction normal to the surface of obstacle {0}, pointing out of "
        "it (normalised; not zero)", "", REQUIRED, minimum=OVERFLOW_LOW,
        maximum=OVERFLOW_HIGH, example="[0.0, 1.0]"),
    Key("stiffness", REAL, "contact stiffness of obstacle {0}: the normal force on a node "
        "is stiffness x penetration - damping x penetration rate, never pulling (clipped "
        "at zero)", "N/m", REQUIRED, minimum=POSITIVE, maximum=OVERFLOW_HIGH, example="1e6"),
    Key("damping", REAL, "contact damping of obstacle {0}", "N.s/m", 0.0,
        minimum=NON_NEGATIVE, maximum=OVERFLOW_HIGH),
    Key("friction", REAL, "Coulomb friction coefficient of obstacle {0}: the tangential "
        "force on a node in contact is friction x its normal force, smoothed as "
        "friction x normal force x tanh(sliding speed / friction_rate)", "", 0.0,
        minimum=NON_NEGATIVE, maximum=OVERFLOW_HIGH),
    Key("friction_rate", REAL, "sliding speed on obstacle {0} over which the Coulomb "
        "friction builds up (its smoothing; it acts as a viscous friction x normal force / "
        "friction_rate near rest)", "m/s", CONTACT_FRICTION_RATE, minimum=POSITIVE,
        maximum=OVERFLOW_HIGH),
    Key("beams", NAMES, "the beams whose nodes obstacle {0} touches", "",
        Derived("every beam"), example='["beam1", "beam2"]'),
))


def joint_section(joint_type) -> Section:
    """The keys a joint of this type may have."""
    return _JOINT_SECTIONS[joint_type]


_JOINT_SECTIONS = {name: Section(JOINT.entry, t.description, JOINT.keys + t.keys)
                   for name, t in JOINT_TYPES.items()}

SCENE = Section("", "the scene", (
    Key("name", STRING, "scene name, an identifier (letters, digits, '_'): the FMU's "
        "modelName and, if short and ASCII, its modelIdentifier (else an ASCII form of it)",
        default=Derived("the file name without .toml")),
    Key("description", STRING, "one line on the scene, the FMU's description", default=""),
    Key("gravity", REAL, "gravitational acceleration, along -Y", "m/s2", 9.81,
        minimum=OVERFLOW_LOW, maximum=OVERFLOW_HIGH, parameter=1),
    Key("axial", STRING, "axial strain measure", default="stretch", parameter=1, choices={
        "stretch": "true element lengths",
        "chord": "the paper's projection on the chord"}),
    Key("mass_matrix", STRING, "mass matrix", default="hermite", parameter=1, choices={
        "consistent": "linear interpolation, the paper's",
        "lumped": "half of each element's mass on each of its nodes",
        "hermite": "the Hermite cubic through the nodes and the stencil slopes"}),
    Key("bending", STRING, "bending energy of the beams and its slope stencils",
        default="corotational",
        parameter=1, choices={
            "paper": "three-point, second order, linear in the chord frame: the paper's",
            "five_point": "five-point, fourth order at small deflection, linear in the "
                          "chord frame",
            "exact": "turning angles between element chords, exact for large rotations, "
                     "second order",
            "corotational": "Hermite elements each in its own chord frame on five-point "
                            "tangents, exact for large rotations: fourth order on coarse "
                            "meshes, about second from 16 elements on (set by the axial "
                            "bars)"}),
    Key("solver", TABLE, SOLVER.description),
    Key("experiment", TABLE, EXPERIMENT.description),
    Key("beams", TABLE, BEAM.description, default=REQUIRED, example="[beams.<name>]"),
    Key("joints", TABLE, JOINT.description),
    Key("loads", TABLE, LOAD.description),
    Key("bodies", TABLE, BODY.description),
    Key("obstacles", TABLE, OBSTACLE.description),
))

#: per bending measure: is it linear in each beam's chord frame? Its error then grows
#: with the deflection from the chord and the end tangents' angles to it whatever the
#: mesh (a floor), and a run warns beyond the bounds of the validity monitor
#: (model/run/segment.py); the other measures are exact for any rotation inside a beam.
CHORD_FRAME_FLOOR = {"paper": True, "five_point": True, "exact": False, "corotational": False}

# The sections of the top-level tables, by their key.
TABLES = {"solver": SOLVER, "experiment": EXPERIMENT, "beams": BEAM, "joints": JOINT,
          "loads": LOAD, "bodies": BODY, "obstacles": OBSTACLE}
