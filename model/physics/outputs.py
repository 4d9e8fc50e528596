"""Output quantities: their names, units, descriptions, and the compiled kernel that
computes all of them from a state.

Names are the project's public contract (CLI columns, FMU variables, sweeps):
``<beam>.tip.x``, ``<beam>.tip.y``, ``<beam>.flex.displacement``,
``<beam>.flex.slope``, ``<beam>.chord_angle``; ``<joint>.angle``, ``<joint>.rate``
(free, torque, spring, elastic joints), ``<joint>.torque`` (spring, motion, clamp joints:
the torque the spring, the hub or the clamp applies to the child beam);
``<joint>.motor.angle``, ``.motor.rate``, ``.spring.torque`` (elastic joints: the motor
angle from its stator, its rate, the spring and damper's torque on the link);
``<body>.x``, ``<body>.y`` (its centre of mass), ``<body>.angle``,
``<body>.acceleration.x``, ``.acceleration.y`` (bodies only); ``<beam>.gauge<k>.curvature``,
``.moment`` (beams with gauges only); ``<beam>.tip.acceleration.x``, ``.y``
(beams with ``tip_acceleration = true`` only); ``<joint>.limit.torque`` (joints with
end stops only); ``<obstacle>.force.x``, ``.force.y`` (the force the arm exerts on
it), ``<obstacle>.contacts`` (the number of nodes that penetrate it);
``energy.kinetic``,
``energy.elastic``, ``energy.gravity``, ``energy.total``,
``energy.input_work``, ``energy.dissipated``.

Definitions (docs/method.md §13): the flexural tip displacement of a beam is the
signed distance of its end from the tangent line at its start, n_start . (r_end -
r_start), and its flexural tip slope the tangent angle at its end minus that at its
start, the tangents those of the bending measure's end stencils (docs/method.md §9).
Gravitational energy is zero with every beam hanging straight down from the ground
(the paper's datum).
"""
import math
from dataclasses import dataclass

import numpy as np

from .compiled import at_run_time, by_configuration, constant, jit, jit_inner
from .elastic_joints import SPRING_TORQUE, THETA, THETA_RATE
from .kernels import (all_finite, end_direction, evaluation, gravity_energy, joint_angle,
                      kinetic_energy, tangent_turn)
from .layout import dissipated, frame_angles, input_work, positions, velocities

(TIP_X, TIP_Y, FLEX_DISP, FLEX_SLOPE, CHORD_ANGLE, J_ANGLE, J_RATE, J_TORQUE,
 E_KIN, E_EL, E_GRAV, E_TOT, E_IN, E_DISS, B_X, B_Y, B_ANGLE, B_AX, B_AY, G_CURV,
 G_MOMENT, TIP_AX, TIP_AY) = range(23)
M_ANGLE, M_RATE, S_TORQUE = 23, 24, 25  # elastic joints (model/physics/elastic_joints.py)
L_TORQUE = 26  # an end stop's torque
O_FORCE_X, O_FORCE_Y, O_CONTACTS = range(27, 30)  # obstacles (model/physics/contact.py)

#: the energy outputs every model has (name, description, kind), in the order the
#: energy checks read them
ENERGY_OUTPUTS = (
    ("energy.kinetic", "kinetic energy 1/2 qd^T M qd", E_KIN),
    ("energy.elastic", "elastic energy of beams, joint springs, end stops and contact "
     "springs", E_EL),
    ("energy.gravity", "gravitational energy, zero with all beams hanging straight down",
     E_GRAV),
    ("energy.total", "kinetic + elastic + gravitational energy", E_TOT),
    ("energy.input_work", "work done by joint torques and driven hubs since the start", E_IN),
    ("energy.dissipated", "energy dissipated by beam, joint and end-stop damping and by "
     "contact damping and friction since the start",
     E_DISS),
)
ENERGIES = tuple(name for name, _, _ in ENERGY_OUTPUTS)


@dataclass(frozen=True)
class Quantity:
    name: str
    unit: str
    description: str


def output_table(model):
    """The outputs of a model: a list of Quantity and the (kind, index) table
    the output kernel fills, in the same order."""
    quantities, table = [], []

    def add(name, unit, description, kind, index=0):
        quantities.append(Quantity(name, unit, description))
        table.append((kind, index))

    for b, name in enumerate(model.beam_names):
        add(f"{name}.tip.x", "m", f"X position of the end of {name}", TIP_X, b)
        add(f"{name}.tip.y", "m", f"Y position of the end of {name}", TIP_Y, b)
        add(f"{name}.flex.displacement", "m",
            f"flexural displacement of the end of {name}: its signed distance from the "
            f"tangent line at the start (counter-clockwise positive)", FLEX_DISP, b)
        add(f"{name}.flex.slope", "rad",
            f"flexural slope of the end of {name}: the tangent angle at the end minus "
            f"that at the start", FLEX_SLOPE, b)
        add(f"{name}.chord_angle", "rad",
            f"angle of the chord of {name} (start to end) from the X axis, continuous",
            CHORD_ANGLE, b)
    for j, (name, jtype) in enumerate(zip(model.joint_names, model.joint_types)):
        if jtype in ("free", "torque", "spring", "elastic"):
            add(f"{name}.angle", "rad", f"relative angle of joint {name} "
                f"(child tangent minus parent tangent, counter-clockwise)", J_ANGLE, j)
            add(f"{name}.rate", "rad/s", f"relative angular rate of joint {name}", J_RATE, j)
        if jtype in ("spring", "motion", "clamp"):
            what = {"spring": "the spring and damper", "motion": "the driven hub",
                    "clamp": "the clamp"}[jtype]
            add(f"{name}.torque", "N.m", f"torque {what} of joint {name} applies to the "
                f"child beam (counter-clockwise)", J_TORQUE, j)
        if jtype == "elastic":
            e = list(model.arrays.e_joint).index(j)
            add(f"{name}.motor.angle", "rad", f"angle of the motor rotor of elastic joint {name} "
                f"from its stator on the parent (gear_ratio x the joint angle at a relaxed "
                f"spring)", M_ANGLE, e)
            add(f"{name}.motor.rate", "rad/s", f"angular rate of the motor rotor of elastic "
                f"joint {name} relative to its stator", M_RATE, e)
            add(f"{name}.spring.torque", "N.m", f"torque the spring and damper of elastic joint "
                f"{name} apply to the child beam (counter-clockwise), link side", S_TORQUE, e)
    for s, j in enumerate(model.arrays.s_joint):
        name = model.joint_names[j]
        add(f"{name}.limit.torque", "N.m", f"torque the end stops of joint {name} apply to "
            f"the child beam (counter-clockwise; 0 within the limits)", L_TORQUE, s)
    for k, name in enumerate(model.scene.bodies):
        add(f"{name}.x", "m", f"X position of the centre of mass of body {name}", B_X, k)
        add(f"{name}.y", "m", f"Y position of the centre of mass of body {name}", B_Y, k)
        add(f"{name}.angle", "rad", f"angle of body {name} from the X axis: the tangent of the "
            f"beam end it is fixed to (start to end), continuous", B_ANGLE, k)
        add(f"{name}.acceleration.x", "m/s2", f"X acceleration of the centre of mass of body "
            f"{name}", B_AX, k)
        add(f"{name}.acceleration.y", "m/s2", f"Y acceleration of the centre of mass of body "
            f"{name}", B_AY, k)
    gauge = 0
    for name, beam in model.scene.beams.items():
        for k, position in enumerate(beam.gauges, start=1):
            add(f"{name}.gauge{k}.curvature", "1/m", f"bending curvature of {name} at "
                f"{position:g} m from its start (counter-clockwise positive)", G_CURV, gauge)
            add(f"{name}.gauge{k}.moment", "N.m", f"bending moment of {name} at {position:g} m "
                f"from its start (EI x curvature)", G_MOMENT, gauge)
            gauge += 1
    for b, (name, beam) in enumerate(model.scene.beams.items()):
        if beam.tip_acceleration:
            for axis, kind in (("x", TIP_AX), ("y", TIP_AY)):
                add(f"{name}.tip.acceleration.{axis}", "m/s2", f"{axis.upper()} acceleration "
                    f"of the end of {name}", kind, b)
    for k, name in enumerate(model.scene.obstacles):
        for axis, kind in (("x", O_FORCE_X), ("y", O_FORCE_Y)):
            add(f"{name}.force.{axis}", "N", f"{axis.upper()} component of the force the beams "
                f"exert on obstacle {name}", kind, k)
        add(f"{name}.contacts", "", f"number of nodes that penetrate obstacle {name}",
            O_CONTACTS, k)
    # the energies come last (the CSV columns' order; Simulation finds them by name)
    for name, description, kind in ENERGY_OUTPUTS:
        add(name, "J", description, kind)
    return quantities, np.array(table, dtype=np.int64).reshape(-1, 2)


@by_configuration
def gauge_curvature(config):
    """w'' of the Hermite cubic of the bending energy on gauge g's element, (A, W, g) ->
    curvature: in the element's own chord frame on its end slopes (corotational), else
    on (Y, theta) in the beam's chord frame (a rigid rotation of the frame adds a linear
    function: no curvature); the exact measure's Hermite cubic is the chord frame's. A
    scene without gauges asks for none."""
    if not config.has("gauges"):
        return constant(0.0)
    return corotational_curvature if config.measure == "corotational" else \
        chord_frame_curvature


@jit_inner
def corotational_curvature(A, W, g):
    k, xi, e = A.g_k[g], A.g_xi[g], A.beam_e[A.g_beam[g]]
    tx, ty = W.X[k + 1] - W.X[k], W.Y[k + 1] - W.Y[k]
    return ((-4.0 + 6.0 * xi) * tangent_turn(W.tan, k, tx, ty)
            + (-2.0 + 6.0 * xi) * tangent_turn(W.tan, k + 1, tx, ty)) / e


@jit_inner
def chord_frame_curvature(A, W, g):
    k, xi, e = A.g_k[g], A.g_xi[g], A.beam_e[A.g_beam[g]]
    return ((-6.0 + 12.0 * xi) * W.Y[k] + (-4.0 + 6.0 * xi) * W.th[k] * e
            + (6.0 - 12.0 * xi) * W.Y[k + 1] + (-2.0 + 6.0 * xi) * W.th[k + 1] * e) / (e * e)


@jit
def compute_outputs(A, W, y, tau, u, table, out):
    """Fill ``out`` with the outputs of state y at ``tau`` into the input segment u;
    returns whether they are all finite."""
    nq = A.n_q
    _, _, elastic = evaluation(A, W, tau, positions(y, nq), velocities(y, nq), u,
                               frame_angles(y, nq), at_run_time(True))
    kinetic = kinetic_energy(A, W)
    grav = gravity_energy(A, W)
    for r in range(table.shape[0]):
        kind, i = table[r, 0], table[r, 1]
        if kind <= CHORD_ANGLE:
            last = A.beam_off[i + 1] - 1
            if kind == TIP_X:
                out[r] = W.x[A.beam_nodes[last], 0]
            elif kind == TIP_Y:
                out[r] = W.x[A.beam_nodes[last], 1]
            elif kind == FLEX_DISP:
                # n_start . (r_end - r_start), with r_end - r_start = l c: -l sin(theta_start)
                out[r] = -W.beam_l[i] * math.sin(W.end_th[i, 0])
            elif kind == FLEX_SLOPE:
                out[r] = W.end_th[i, 1] - W.end_th[i, 0]
            else:
                out[r] = W.beam_phi[i]
        elif kind == J_ANGLE:
            out[r] = joint_angle(A, W, i)[0]
        elif kind == J_RATE:
            out[r] = joint_angle(A, W, i)[1]
        elif kind == J_TORQUE:
            out[r] = W.jtorque[i]
        elif kind == L_TORQUE:
            out[r] = W.s_torque[i]
        elif kind == E_KIN:
            out[r] = kinetic
        elif kind == E_EL:
            out[r] = elastic
        elif kind == E_GRAV:
            out[r] = grav
        elif kind == E_TOT:
            out[r] = kinetic + elastic + grav
        elif kind == E_IN:
            out[r] = y[input_work(nq)]
        elif kind == E_DISS:
            out[r] = y[dissipated(nq)]
        elif kind == G_CURV:
            out[r] = gauge_curvature(A, W, i)
        elif kind == G_MOMENT:
            out[r] = A.beam_EI[A.g_beam[i]] * gauge_curvature(A, W, i)
        elif kind == M_ANGLE:
            out[r] = W.motor[i, THETA]
        elif kind == M_RATE:
            out[r] = W.motor[i, THETA_RATE]
        elif kind == S_TORQUE:
            out[r] = W.motor[i, SPRING_TORQUE]
        elif kind == B_ANGLE:
            out[r] = end_direction(A, W, A.b_beam[i], A.b_end[i], 0.0)[0]
        elif kind == TIP_AX or kind == TIP_AY:
            # the end node's acceleration from the evaluation above (prescribed nodes: set)
            out[r] = W.a[A.beam_nodes[A.beam_off[i + 1] - 1], 0 if kind == TIP_AX else 1]
        elif kind >= O_FORCE_X:
            out[r] = W.o_out[i, kind - O_FORCE_X]
        elif kind == B_X or kind == B_Y:
            axis = 0 if kind == B_X else 1
            out[r] = W.x[A.b_node[i], axis] + W.b_r[i, axis]
        else:
            out[r] = W.b_acc[i, 0 if kind == B_AX else 1]
    return all_finite(out)
