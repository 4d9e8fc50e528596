"""What a scene may ask of the assembly: bounded sizes, and numbers that float64
carries through the formulas.

Sizes. Assembly is O(elements) per beam in time and memory (banded mass matrices), so the
element limit is set by what a useful run can afford: a beam of MAX_ELEMENTS
assembles in well under 2 s (two_link with two beams of 4096: 0.04-0.14 s to
assemble, up to 1.0 s more to bind genalpha's Newton data; 65536 per beam still
assembles in 1.4 s), and its explicit stability limit is already ~1e-9 s.

Magnitudes. The kernels multiply the scene's numbers together: stiffnesses by
squared lengths (energies), stiffnesses over masses (squared frequencies), masses
by squared element lengths (the Hermite mass), masses by gravity and lengths. A
number can be finite and still overflow there (``length = 1e300``: its square is
infinite) or leave no headroom for the motion (``EI = 1e300``: the first force is
infinite). Each such product is checked on a log scale, so the check itself cannot
overflow, against MAX_MAGNITUDE: below it, the state may grow by a further 1e100
before anything overflows. The message names the key that is farthest from 1 (in
SI units) among the ones in the product: the one to fix.
"""
from __future__ import annotations

import math

import numpy as np

from .reader import Scene, SceneError
from .schema import MAX_ELEMENTS  # per beam: the scene loader refuses more

#: elements of all beams together: bounds assembly for scenes of many beams
MAX_TOTAL_ELEMENTS = 16 * MAX_ELEMENTS
#: beams and joints: the placement of the network visits every joint per beam
#: (beams x joints steps), and a joint's rigid subtree lists the beams below it
MAX_BEAMS = 256
MAX_JOINTS = 2 * MAX_BEAMS
#: largest magnitude of a product of scene numbers the kernels form (see above)
MAX_MAGNITUDE = 1e100
_LOG_MAX = math.log10(MAX_MAGNITUDE)


def checked_model(scene: Scene, build):
    """``build(scene)`` (the Model), after checking the scene's sizes and magnitudes,
    and then that everything it assembled is finite; SceneError otherwise."""
    check_sizes(scene)
    check_magnitudes(scene)
    model = build(scene)
    check_finite(scene, model)
    return model


def check_sizes(scene: Scene):
    for what, count, limit in (("beams", len(scene.beams), MAX_BEAMS),
                               ("joints", len(scene.joints), MAX_JOINTS)):
        if count > limit:
            raise SceneError(f"{scene.source}: {count} {what}, more than {limit}. Fix: "
                             f"model the network with at most {limit} {what}.")
    total = sum(b.elements for b in scene.beams.values())
    if total > MAX_TOTAL_ELEMENTS:
        raise SceneError(f"{scene.source}: the beams have {total} elements together, more "
                         f"than {MAX_TOTAL_ELEMENTS}. Fix: use fewer elements per beam.")


def _log(x):
    return math.log10(abs(x)) if x != 0 else -math.inf


def check_magnitudes(scene: Scene):
    """SceneError naming the key when a product of scene numbers the kernels form would
    exceed MAX_MAGNITUDE."""
    g = scene.gravity
    for b in scene.beams.values():
        keys = {"length": (b.length, "m"), "mass": (b.mass, "kg"), "EI": (b.EI, "N.m2"),
                "EA": (b.EA, "N"), "damping": (b.damping, "s"), "gravity": (g, "m/s2")}
        lg = {k: _log(v) for k, (v, _) in keys.items()}
        log_n = math.log10(b.elements)
        log_e = lg["length"] - log_n  # element length
        log_me = lg["mass"] - log_n  # element mass
        products = [
            ("the node positions", ("length",), lg["length"]),
            ("the Hermite mass (element mass x element length^2)", ("mass", "length"),
             log_me + 2 * max(log_e, 0.0)),
            ("the axial stiffness energy (EA / element length x length^2)", ("EA", "length"),
             lg["EA"] - log_e + 2 * lg["length"]),
            ("the bending stiffness energy (EI / element length^3 x length^2)",
             ("EI", "length"), lg["EI"] - 3 * log_e + 2 * lg["length"]),
            ("the squared axial frequency (EA / (element mass x element length))",
             ("EA", "mass", "length"), lg["EA"] - log_me - log_e),
            ("the squared bending frequency (EI / (element mass x element length^3))",
             ("EI", "mass", "length"), lg["EI"] - log_me - 3 * log_e),
            ("the damping forces (damping x axial and bending stiffness)",
             ("damping", "EA", "EI", "length"),
             lg["damping"] + max(lg["EA"] - log_e, lg["EI"] - 3 * log_e)),
            ("the gravity potential (mass x gravity x length)", ("mass", "gravity", "length"),
             lg["mass"] + lg["gravity"] + lg["length"]),
        ]
        for what, involved, magnitude in products:
            if magnitude > _LOG_MAX:
                key = max(involved, key=lambda k: abs(lg[k]))
                value, unit = keys[key]
                where, param = ("", key) if key == "gravity" else \
                    (f" [beams.{b.name}]", f"{b.name}.{key}")
                raise SceneError(
                    f"{scene.source}:{where} {key} = {value:g} {unit} is too large for "
                    f"float64: it takes {what} of beam {b.name} to ~1e{magnitude:.0f}, above "
                    f"{MAX_MAGNITUDE:g} (the kernels would overflow). Fix: give {param} a "
                    f"physical value (SI units).")
    for j in scene.joints.values():
        numbers = {"stiffness": j.stiffness, "damping": j.damping, "hub_radius": j.hub_radius,
                   "at": max(map(abs, j.at)) if j.at else 0.0}
        for key, value in numbers.items():
            if _log(value) > _LOG_MAX:
                raise SceneError(
                    f"{scene.source}: [joints.{j.name}] {key} = {value:g} is too large for "
                    f"float64 (above {MAX_MAGNITUDE:g}). Fix: give {key} a physical value "
                    f"(SI units).")


def check_finite(scene: Scene, model):
    """The assembled arrays are finite (a last guard behind check_magnitudes)."""
    for name, array in model.arrays._asdict().items():
        if isinstance(array, np.ndarray) and array.dtype.kind == "f" and \
                not np.isfinite(array).all():
            raise SceneError(f"{scene.source}: assembling the scene gave non-finite "
                             f"values ({name}). Fix: check the beams' length, mass, EI "
                             f"and EA for extreme values.")
