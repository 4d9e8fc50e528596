"""Assembly: a validated scene becomes the constant arrays the compiled kernels use.

Data flows one way: scene -> topology (nodes) -> :class:`Model` (arrays, names,
initial state) -> integrator -> outputs. A :class:`Model` never changes after
assembly; a :class:`~model.run.simulation.Simulation` owns the moving state.

The state vector's layout is defined in :mod:`model.physics.layout`; a Model's
``slice_q``, ``slice_v``, ``index_input_work``, ``index_dissipated`` and
``slice_phi`` come from there.
"""
from __future__ import annotations

import copy
import dataclasses
from typing import NamedTuple

import numpy as np
import scipy.linalg
import scipy.sparse
import scipy.sparse.linalg

from ..physics.compiled import Configuration, by_reference
from ..physics.elastic_joints import E_N, ELASTIC_PARAMETERS
from ..physics.kernels import CLAMP, ELASTIC, FREE, MOTION, SPRING, TORQUE
from ..physics.layout import python_slices
from ..scene.limits import checked_model
from ..physics.massmatrix import banded_cholesky, node_mass_matrix
from ..physics.outputs import Quantity
from ..physics.parts import configuration
from ..physics.stops import RECORD, initial_records, stop_arrays
from ..scene.reader import Scene
from ..scene.schema import CHORD_FRAME_FLOOR
from .stencils import mass_slopes, measure_stencil, slope_stencil
from .topology import build_topology

JOINT_KIND = {"free": FREE, "torque": TORQUE, "spring": SPRING, "motion": MOTION, "clamp": CLAMP,
              "elastic": ELASTIC}


@by_reference
class Arrays(NamedTuple):
    """Constant model data for the kernels."""
    config: Configuration   # what the kernels are compiled for (measures, features): in
                            # the numba type, not a value (model/physics/compiled.py)
    n_free: int
    n_nodes: int
    gravity: float
    chord_floor: bool       # the bending measure is linear in the beams' chord frames: its
                            # error grows with the deflection from the chord (schema.py)
    node_mass: np.ndarray   # row sums of the mass matrix (gravity loads, potential energy)
    m_row: np.ndarray       # the node mass matrix (all nodes), as triplets
    m_col: np.ndarray
    m_val: np.ndarray
    hanging_y: np.ndarray   # gravity datum: heights hanging straight down
    x_fixed: np.ndarray     # positions of fixed prescribed nodes
    node_hub: np.ndarray    # joint moving a node with its hub rim, or -1
    chol: np.ndarray        # banded Cholesky factor of M_ff
    cp_free: np.ndarray     # M_fp entries to moving prescribed nodes
    cp_presc: np.ndarray
    cp_coef: np.ndarray
    mr_node: np.ndarray     # mass-matrix rows of moving prescribed nodes
    mr_col: np.ndarray
    mr_coef: np.ndarray
    beam_off: np.ndarray
    beam_nodes: np.ndarray
    beam_e: np.ndarray
    beam_EI: np.ndarray
    beam_EA: np.ndarray
    beam_damp: np.ndarray
    beam_L: np.ndarray
    beam_clamp: np.ndarray  # (n_beams, 2): joint clamping the start / end, or -1
    st_idx: np.ndarray      # slope stencils: local node indices ...
    st_coef: np.ndarray     # ... and coefficients, per beam node
    j_kind: np.ndarray
    j_pb: np.ndarray        # parent beam (-1: ground), parent end (0 start, 1 end)
    j_pe: np.ndarray
    j_cb: np.ndarray
    j_ce: np.ndarray
    j_node: np.ndarray
    j_at: np.ndarray
    j_ref: np.ndarray
    j_offset: np.ndarray
    j_angle0: np.ndarray
    j_k: np.ndarray
    j_c: np.ndarray
    j_rest: np.ndarray
    j_radius: np.ndarray
    j_channel: np.ndarray
    j_fv: np.ndarray        # per joint: viscous and Coulomb friction, Coulomb smoothing rate
    j_fc: np.ndarray
    j_fr: np.ndarray
    r_joint: np.ndarray     # per rotor (a motor joint with rotor inertia): its joint ...
    r_J: np.ndarray         # ... its inertia and gear ratio
    r_n: np.ndarray
    b_node: np.ndarray      # per body: its node, the beam end it turns with ...
    b_beam: np.ndarray
    b_end: np.ndarray
    b_m: np.ndarray         # ... its mass, inertia and offset (along, normal)
    b_I: np.ndarray
    b_off: np.ndarray
    iv_c: np.ndarray        # the inertia of the low-rank mass terms (rotors, bodies): the
    iv_cinv: np.ndarray     # block-diagonal C of M + V C V^T, and its inverse
    iv_sup: np.ndarray      # the nodes the vectors V can be non-zero on ...
    iv_minv: np.ndarray     # ... and the rows of M_ff^-1 (node matrix) there (0: prescribed)
    iv_ptr: np.ndarray      # per vector: its nodes iv_node[iv_ptr[r]:iv_ptr[r + 1]] and
    iv_node: np.ndarray     # their rows in iv_sup
    iv_row: np.ndarray
    g_beam: np.ndarray      # per strain gauge: its beam, the beam-array index of the first
    g_k: np.ndarray         # node of its element, and its place in the element (0 to 1)
    g_xi: np.ndarray
    l_node: np.ndarray      # per point load: the node it acts on
    l_channel: np.ndarray   # per point load: the input channel of its X force (Y: the next)
    o_n: np.ndarray         # per obstacle: unit normal (out of it), n.p of its surface point,
    o_c: np.ndarray
    o_k: np.ndarray         # stiffness, damping, friction coefficient and friction rate,
    o_d: np.ndarray
    o_mu: np.ndarray
    o_vr: np.ndarray
    o_ptr: np.ndarray       # its nodes o_node[o_ptr[o]:o_ptr[o + 1]] (free nodes, each once)
    o_node: np.ndarray
    o_minv: np.ndarray      # ... and the largest eigenvalue of M_ff^-1 on those nodes: a unit
                            # stiffness on all of them vibrates at most at its square root
    n_q: int                # generalized coordinates: 2 n_free node positions, then the
                            # elastic joints' motor angles (model/physics/layout.py)
    e_joint: np.ndarray     # per elastic joint: its joint, and its parameters (columns
    e_par: np.ndarray       # elastic_joints.E_*) in one array: every field costs every
                            # compiled call that passes A (as twelve arrays here and in
                            # Work, two_link without elastic joints cost 4.8 % more per
                            # step; packed, 0.3 %: benchmarks/studies/elastic.py)
    s_joint: np.ndarray     # per end stop: its joint, limits (+-inf: none), stiffness,
    s_min: np.ndarray       # damping, and the restitution law's alpha (0: the linear law;
    s_max: np.ndarray       # model/physics/stops.py)
    s_k: np.ndarray
    s_c: np.ndarray
    s_alpha: np.ndarray


@by_reference
class Work(NamedTuple):
    """Scratch arrays of one simulation (never shared between simulations)."""
    x: np.ndarray
    v: np.ndarray
    a: np.ndarray
    force: np.ndarray
    acc: np.ndarray
    X: np.ndarray
    Y: np.ndarray
    Xd: np.ndarray
    Yd: np.ndarray
    th: np.ndarray
    thd: np.ndarray
    tan: np.ndarray         # tangent vectors sum_m c_m p_m of beam nodes (ends; corotational: all)
    tan_rate: np.ndarray    # ... their angular rates
    end_th: np.ndarray      # (n_beams, 2): tangent angle at each end relative to the chord ...
    end_thd: np.ndarray     # ... and its rate
    end_moment: np.ndarray  # (n_beams, 2): joint torques' dV/d(tangent angle) at each end
    gX: np.ndarray
    gY: np.ndarray
    gth: np.ndarray
    gphi: np.ndarray
    beam_l: np.ndarray
    beam_c: np.ndarray
    beam_phi: np.ndarray
    beam_phid: np.ndarray
    psi: np.ndarray
    psid: np.ndarray
    psidd: np.ndarray
    hub_moment: np.ndarray
    jtorque: np.ndarray
    stages: np.ndarray      # integrator scratch: rows laid out like the state
    iv: np.ndarray          # the vectors V of the low-rank mass terms over all nodes
    iv_S: np.ndarray        # the small Woodbury system and its right-hand side
    iv_x: np.ndarray
    iv_w: np.ndarray        # V times its solution, on the support nodes
    r_rate: np.ndarray      # per rotor: absolute rate, and the part of its angular
    r_conv: np.ndarray      # acceleration that does not come from the free accelerations
    b_rate: np.ndarray      # per body: the same for its angle ...
    b_conv: np.ndarray
    b_r: np.ndarray         # ... its centre of mass from its node, and its acceleration
    b_acc: np.ndarray
    motor: np.ndarray       # per elastic joint: motor angle, rate, torque on the rotor, spring
                            # torque on the link (columns elastic_joints.M_*)
    o_out: np.ndarray       # per obstacle: the force the arm exerts on it (x, y), contacts
    s_v0: np.ndarray        # per end stop: the impact rate recorded (from the state), and
    s_torque: np.ndarray    # its torque on the joint angle


class Model:
    """An assembled scene: constant arrays, names, and the initial state."""

    def __init__(self, scene: Scene):
        self.scene = scene
        self.topology = build_topology(scene)
        beams = list(scene.beams.values())
        joints = list(scene.joints.values())
        self.beam_names = [b.name for b in beams]
        self.joint_names = [j.name for j in joints]
        self.joint_types = [j.type for j in joints]
        spacing = [b.length / b.elements for b in beams]
        stencils = [slope_stencil(b.elements + 1, e, measure_stencil(scene.bending))
                    for b, e in zip(beams, spacing)]
        #: the beams' node mass matrix; mass_matrix adds the bodies' masses on their nodes
        self.beam_mass_matrix = node_mass_matrix(
            self.topology.beam_nodes, np.array([b.mass / b.elements for b in beams]),
            self.topology.n_nodes, scene.mass_matrix,
            [slope_stencil(b.elements + 1, e, mass_slopes(scene.bending))
             for b, e in zip(beams, spacing)], spacing)
        self.mass_matrix = self.beam_mass_matrix + self._body_masses(beams)
        self._stencils = stencils
        j_channel = self._declare_inputs(joints)
        l_channel = self._declare_load_inputs(list(scene.loads.values()))
        self.arrays = Arrays(**self._mass_arrays(), **self._beam_arrays(beams, spacing, stencils),
                             **self._joint_arrays(joints, j_channel),
                             **self._motor_arrays(joints, stencils),
                             **self._load_arrays(l_channel),
                             **self._gauge_arrays(beams, spacing),
                             **self._elastic_arrays(joints), **stop_arrays(joints),
                             **self._obstacle_arrays())
        (self.n_state, self.slice_q, self.slice_v, self.index_input_work,
         self.index_dissipated, self.slice_phi, self.slice_records) = python_slices(
            self.arrays.n_q, len(beams), RECORD * len(self.arrays.s_joint))

    def with_bodies(self, changes):
        """This model with other masses and inertias of its bodies (``changes``: {body
        name: (mass, inertia)}): a new Model that shares everything that does not depend
        on them (the arrays' types too, so every compiled entry point takes it) and has
        its own mass matrix, gravity loads, banded factor of M_ff, low-rank inertia
        terms and rows of M_ff^-1 (the arrays of :meth:`_mass_arrays` and
        :meth:`_motor_arrays`), computed as at assembly. The values are the caller's to
        check (model.run.simulation.Simulation.set_body does)."""
        new = copy.copy(self)
        bodies = {name: dataclasses.replace(b, mass=float(changes[name][0]),
                                            inertia=float(changes[name][1]))
                  if name in changes else b for name, b in self.scene.bodies.items()}
        new.scene = dataclasses.replace(self.scene, bodies=bodies)
        beams = list(new.scene.beams.values())
        new.mass_matrix = self.beam_mass_matrix + new._body_masses(beams)
        fresh = {**new._mass_arrays(),
                 **new._motor_arrays(list(new.scene.joints.values()), self._stencils)}
        new.arrays = self.arrays._replace(**{k: v for k, v in fresh.items() if k != "config"})
        return new

    # -- assembly steps -------------------------------------------------------
    def _declare_inputs(self, joints):
        """Input names, quantities and channels: one channel per torque joint (the
        torque), one per motion joint (angle, rate, acceleration); returns each joint's
        channel (-1: none)."""
        self.input_names, self.channel_of_input, self.input_quantities = [], [], []
        j_channel = -np.ones(len(joints), dtype=np.int64)
        n_channels = 0
        for k, j in enumerate(joints):
            if j.type in ("torque", "elastic"):
                j_channel[k] = n_channels
                self.input_names.append(f"{j.name}.torque")
                self.channel_of_input.append((n_channels, 0))
                on = "on the child beam relative to the parent" if j.type == "torque" else \
                    "of the motor on its rotor relative to its stator on the parent"
                self.input_quantities.append(Quantity(
                    f"{j.name}.torque", "N.m", f"torque of joint {j.name} {on} "
                    f"(counter-clockwise), held over each step"))
                n_channels += 1
            elif j.type == "motion":
                j_channel[k] = n_channels
                for order, (q, unit) in enumerate((("angle", "rad"), ("rate", "rad/s"),
                                                   ("acceleration", "rad/s2"))):
                    self.input_names.append(f"{j.name}.{q}")
                    self.channel_of_input.append((n_channels, order))
                    self.input_quantities.append(Quantity(
                        f"{j.name}.{q}", unit, f"hub {q} of motion joint {j.name}; over a "
                        f"step the hub angle follows angle + rate t + acceleration t^2/2"))
                n_channels += 1
        self.n_channels = n_channels
        return j_channel

    def _body_masses(self, beams):
        """The bodies' masses on their nodes: the constant part of their kinetic energy."""
        beam_index = {b.name: i for i, b in enumerate(beams)}
        diagonal = np.zeros(self.topology.n_nodes)
        for body in self.scene.bodies.values():
            nodes = self.topology.beam_nodes[beam_index[body.attach.beam]]
            diagonal[nodes[0 if body.attach.end == "start" else -1]] += body.mass
        return scipy.sparse.diags(diagonal).tocsr()

    def _declare_load_inputs(self, loads):
        """Inputs of the point loads, after the joints' so that a scene's joint inputs keep
        their order: one channel per force component; returns each load's X channel."""
        l_channel = []
        for load in loads:
            l_channel.append(self.n_channels)
            for axis in ("x", "y"):
                name = f"{load.name}.force.{axis}"
                self.input_names.append(name)
                self.channel_of_input.append((self.n_channels, 0))
                self.input_quantities.append(Quantity(
                    name, "N", f"{axis.upper()} component (global frame) of the point force "
                    f"{load.name} on {load.at}, held over each step"))
                self.n_channels += 1
        return l_channel

    def _gauge_arrays(self, beams, spacing):
        offsets = np.cumsum([0] + [b.elements + 1 for b in beams])
        g_beam, g_k, g_xi = [], [], []
        for b, (beam, e) in enumerate(zip(beams, spacing)):
            for position in beam.gauges:
                element = min(int(position / e), beam.elements - 1)
                g_beam.append(b)
                g_k.append(offsets[b] + element)
                g_xi.append(position / e - element)
        return dict(g_beam=_i64(g_beam), g_k=_i64(g_k), g_xi=_f64(g_xi))

    def _obstacle_arrays(self):
        """Per obstacle: its surface, its contact law, the free nodes of its beams (a node
        two of them share once, named after the first: ``contact_pairs``) and the
        largest eigenvalue of M_ff^-1 on them (the automatic step's bound on the contact's
        frequency, model/run/stability.py)."""
        topo, nf = self.topology, self.topology.n_free
        beam_index = {n: i for i, n in enumerate(self.beam_names)}
        obstacles = list(self.scene.obstacles.values())
        self.contact_pairs, nodes = [], []
        for ob in obstacles:
            seen = {}
            for beam in ob.beams:
                for k, i in enumerate(topo.beam_nodes[beam_index[beam]]):
                    if i < nf and int(i) not in seen:
                        seen[int(i)] = k
                        self.contact_pairs.append((ob.name, beam, k))
            nodes.append(list(seen))
        factor = scipy.sparse.linalg.splu(self.mass_matrix[:nf][:, :nf].tocsc()) \
            if obstacles else None
        minv = [_largest_inverse_mass(factor, nf, n) for n in nodes]
        normal = _f64([ob.normal for ob in obstacles]).reshape(-1, 2)
        point = _f64([ob.point for ob in obstacles]).reshape(-1, 2)
        return dict(o_n=normal, o_c=np.sum(normal * point, axis=1),
                    o_k=_f64([ob.stiffness for ob in obstacles]),
                    o_d=_f64([ob.damping for ob in obstacles]),
                    o_mu=_f64([ob.friction for ob in obstacles]),
                    o_vr=_f64([ob.friction_rate for ob in obstacles]),
                    o_ptr=_i64(np.cumsum([0] + [len(n) for n in nodes])),
                    o_node=_i64([i for n in nodes for i in n]), o_minv=_f64(minv))

    def _load_arrays(self, l_channel):
        beam_index = {n: i for i, n in enumerate(self.beam_names)}
        nodes = [self.topology.beam_nodes[beam_index[load.at.beam]][0 if load.at.end == "start"
                                                                     else -1]
                 for load in self.scene.loads.values()]
        return dict(l_node=_i64(nodes), l_channel=_i64(l_channel))

    def _mass_arrays(self):
        """The node counts, gravity loads and the mass matrix in the forms the kernels
        use: all entries (kinetic energy), the factor of the free block (the solve), the
        couplings to and the rows of the nodes that move with a hub."""
        topo, M, scene = self.topology, self.mass_matrix, self.scene
        nf = topo.n_free
        Mcoo = M.tocoo()
        moving = np.flatnonzero(topo.node_hub >= 0)
        Mc = M[:nf][:, moving].tocoo()
        Mr = M[moving].tocoo()
        return dict(
            config=configuration(scene),
            n_free=nf, n_nodes=topo.n_nodes, gravity=float(scene.gravity),
            chord_floor=CHORD_FRAME_FLOOR[scene.bending],
            # a uniform field (gravity) loads node i with row sum i of M: the load whose
            # work is consistent with the interpolation the mass matrix uses
            node_mass=np.asarray(M.sum(axis=1)).ravel(),
            m_row=_i64(Mcoo.row), m_col=_i64(Mcoo.col), m_val=_f64(Mcoo.data),
            hanging_y=topo.hanging_y, x_fixed=topo.x0.copy(), node_hub=topo.node_hub,
            chol=banded_cholesky(M[:nf][:, :nf]),
            cp_free=_i64(Mc.row), cp_presc=_i64(moving[Mc.col]), cp_coef=_f64(Mc.data),
            mr_node=_i64(moving[Mr.row]), mr_col=_i64(Mr.col), mr_coef=_f64(Mr.data))

    def _beam_arrays(self, beams, spacing, stencils):
        """Per beam: its nodes, element length, stiffnesses, damping, clamped ends, and
        the slope stencils of its nodes."""
        topo = self.topology
        bidx = {n: i for i, n in enumerate(self.beam_names)}
        beam_clamp = -np.ones((len(beams), 2), dtype=np.int64)
        for k, j in enumerate(self.scene.joints.values()):
            if j.type in ("motion", "clamp"):
                beam_clamp[bidx[j.child.beam], 0 if j.child.end == "start" else 1] = k
        # one stencil width for all beams: pad narrower stencils with zero weights
        width = max(idx.shape[1] for idx, _ in stencils)
        st_idx = np.concatenate([np.pad(idx, ((0, 0), (0, width - idx.shape[1])))
                                 for idx, _ in stencils])
        st_coef = np.concatenate([np.pad(c, ((0, 0), (0, width - c.shape[1])))
                                  for _, c in stencils])
        return dict(
            beam_off=_i64(np.cumsum([0] + [b.elements + 1 for b in beams])),
            beam_nodes=_i64(np.concatenate(topo.beam_nodes)),
            beam_e=_f64(spacing),
            beam_EI=_f64([b.EI for b in beams]), beam_EA=_f64([b.EA for b in beams]),
            beam_damp=_f64([b.damping for b in beams]), beam_L=_f64([b.length for b in beams]),
            beam_clamp=beam_clamp, st_idx=st_idx, st_coef=st_coef)

    def _joint_arrays(self, joints, j_channel):
        """Per joint: its kind, the beam ends it connects, where and at what angles, its
        spring, hub and input channel."""
        topo = self.topology
        bidx = {n: i for i, n in enumerate(self.beam_names)}
        return dict(
            j_kind=_i64([JOINT_KIND[j.type] for j in joints]),
            j_pb=_i64([bidx[j.parent.beam] if j.parent else -1 for j in joints]),
            j_pe=_i64([(1 if j.parent.end == "end" else 0) if j.parent else 0 for j in joints]),
            j_cb=_i64([bidx[j.child.beam] for j in joints]),
            j_ce=_i64([1 if j.child.end == "end" else 0 for j in joints]),
            j_node=topo.joint_node,
            j_at=_f64([j.at if j.at else (0.0, 0.0) for j in joints]).reshape(-1, 2),
            j_ref=_f64([j.reference for j in joints]), j_offset=topo.joint_offset,
            j_angle0=topo.joint_angle0,
            j_k=_f64([j.stiffness for j in joints]), j_c=_f64([j.damping for j in joints]),
            j_rest=_f64([topo.joint_angle0[k] if j.rest_angle is None else j.rest_angle
                         for k, j in enumerate(joints)]),
            j_radius=_f64([j.hub_radius for j in joints]), j_channel=j_channel)

    def _motor_arrays(self, joints, stencils):
        """Joint friction, and the rotors of motor joints that have rotor inertia."""
        rotors = [k for k, j in enumerate(joints) if j.type in ("torque", "spring")
                  and j.rotor_inertia > 0]
        joint_side = [j.type != "elastic" for j in joints]  # an elastic joint's: its motor's
        return dict(
            j_fv=_f64([j.friction_viscous * side for j, side in zip(joints, joint_side)]),
            j_fc=_f64([j.friction_coulomb * side for j, side in zip(joints, joint_side)]),
            j_fr=_f64([j.friction_rate for j in joints]),
            r_joint=_i64(rotors), r_J=_f64([joints[k].rotor_inertia for k in rotors]),
            r_n=_f64([joints[k].gear_ratio for k in rotors]),
            **self._body_arrays(rotors), **self._support(joints, rotors, stencils))

    def _elastic_arrays(self, joints):
        """The elastic joints: their motor coordinates after the free nodes' positions, the
        rotors' inertia, the gears, springs, dampers and the motors' friction."""
        elastic = [j for j in joints if j.type == "elastic"]
        return dict(
            n_q=2 * self.topology.n_free + len(elastic),
            e_joint=_i64([k for k, j in enumerate(joints) if j.type == "elastic"]),
            e_par=_f64([[getattr(j, key) for key in ELASTIC_PARAMETERS]
                        for j in elastic]).reshape(-1, len(ELASTIC_PARAMETERS)))

    def _support(self, joints, rotors, stencils):
        """The nodes each low-rank vector can be non-zero on (a tangent angle's gradient
        touches its end's stencil; a body's first vector only its node), their union, and
        M_ff^-1 on the union: with these the Woodbury correction needs no solve per
        evaluation and works on a few nodes."""
        beam_index = {n: i for i, n in enumerate(self.beam_names)}

        def tangent(end):
            nodes = self.topology.beam_nodes[beam_index[end.beam]]
            idx = stencils[beam_index[end.beam]][0][0 if end.end == "start" else -1]
            return {int(i) for i in nodes[idx]}

        vectors = []
        for j in (joints[k] for k in rotors):
            vectors.append(tangent(j.child) | (tangent(j.parent) if j.parent else set()))
        for body, node in zip(self.scene.bodies.values(), self._body_nodes()):
            vectors += [{node}, tangent(body.attach)]
        sup = np.array(sorted(set().union(*vectors)), dtype=np.int64)
        row = {int(i): r for r, i in enumerate(sup)}
        nf = self.topology.n_free
        minv = np.zeros((sup.shape[0], nf))
        free = sup < nf
        if np.any(free):
            rhs = np.zeros((nf, int(free.sum())))
            rhs[sup[free], np.arange(rhs.shape[1])] = 1.0
            solved = scipy.sparse.linalg.splu(self.mass_matrix[:nf][:, :nf].tocsc()).solve(rhs)
            minv[free] = solved.T
        nodes = [sorted(v) for v in vectors]
        return dict(iv_sup=sup, iv_minv=minv,
                    iv_ptr=_i64(np.cumsum([0] + [len(v) for v in nodes])),
                    iv_node=_i64([i for v in nodes for i in v]),
                    iv_row=_i64([row[i] for v in nodes for i in v]))

    def _body_nodes(self):
        beam_index = {n: i for i, n in enumerate(self.beam_names)}
        return [int(self.topology.beam_nodes[beam_index[b.attach.beam]]
                    [0 if b.attach.end == "start" else -1]) for b in self.scene.bodies.values()]

    def _body_arrays(self, rotors):
        """Bodies, and the low-rank mass terms: one vector per rotor (its angle's gradient,
        inertia J), then two per body (see the kernels' body_loads)."""
        bodies = list(self.scene.bodies.values())
        beam_index = {n: i for i, n in enumerate(self.beam_names)}
        blocks = [np.array([[J]]) for J in (self.scene.joints[self.joint_names[k]].rotor_inertia
                                            for k in rotors)]
        for b in bodies:
            m, I, (a, n) = b.mass, b.inertia, b.offset
            blocks.append(np.array([[0.0, m], [m, m * (a * a + n * n) + I]]))
        C = scipy.linalg.block_diag(*blocks) if blocks else np.zeros((0, 0))
        ends = [b.attach for b in bodies]
        return dict(
            b_node=_i64(self._body_nodes()),
            b_beam=_i64([beam_index[e.beam] for e in ends]),
            b_end=_i64([0 if e.end == "start" else 1 for e in ends]),
            b_m=_f64([b.mass for b in bodies]), b_I=_f64([b.inertia for b in bodies]),
            b_off=_f64([b.offset for b in bodies]).reshape(-1, 2),
            iv_c=_f64(C), iv_cinv=_f64(np.linalg.inv(C) if blocks else C))

    # -- inputs ---------------------------------------------------------------
    def default_inputs(self):
        """Input values at rest: zero torques, motion joints at their angle0."""
        values = np.zeros(len(self.input_names))
        for i, name in enumerate(self.input_names):
            joint, _, quantity = name.rpartition(".")
            if quantity == "angle":
                values[i] = self.topology.joint_angle0[self.joint_names.index(joint)]
        return values

    def hold_coefficients(self, values, out=None):
        """Input segment coefficients holding ``values`` (in input_names order) over a
        step: torques constant, motion angles extrapolated with their rate and
        acceleration (a second-order hold)."""
        u = np.zeros((max(self.n_channels, 1), 3)) if out is None else out
        for (ch, order), value in zip(self.channel_of_input, values):
            u[ch, order] = value
        return u

    # -- state ----------------------------------------------------------------
    def initial_state(self, inputs=None):
        """State at t = 0: straight beams at the joints' angle0, at rest, the elastic
        joints' springs relaxed (their motor angles gear_ratio x angle0); beams clamped
        to a hub that turns at t = 0 turn with it rigidly."""
        topo = self.topology
        nf = topo.n_free
        y = np.zeros(self.n_state)
        A = self.arrays
        motors = A.e_par[:, E_N] * topo.joint_angle0[A.e_joint]  # the springs relaxed
        y[self.slice_q] = np.concatenate([topo.x0[:nf].ravel(), motors])
        y[self.slice_phi] = topo.beam_phi0
        inputs = self.default_inputs() if inputs is None else np.asarray(inputs, float)
        v = np.zeros((topo.n_nodes, 2))
        for k, j in enumerate(self.scene.joints.values()):
            if j.type != "motion":
                continue
            rate = inputs[self.input_names.index(f"{j.name}.rate")]
            for b in topo.downstream[k]:
                nodes = topo.beam_nodes[b]
                r = topo.x0[nodes] - np.array(j.at)
                v[nodes] = rate * np.column_stack([-r[:, 1], r[:, 0]])
        y[self.slice_v][:2 * nf] = v[:nf].ravel()
        y[self.slice_records] = initial_records(self)
        return y

    def new_work(self, stages=0):
        """Scratch arrays for one simulation, with ``stages`` integrator stage vectors of
        the state's size (the integrator's ``stages``)."""
        A = self.arrays
        nn, nb, nj = A.n_nodes, len(self.beam_names), len(self.joint_names)
        nt = A.beam_nodes.shape[0]
        z = np.zeros
        return Work(x=z((nn, 2)), v=z((nn, 2)), a=z((nn, 2)), force=z((nn, 2)),
                    acc=z(A.n_q), X=z(nt), Y=z(nt), Xd=z(nt), Yd=z(nt), th=z(nt),
                    thd=z(nt), tan=z((nt, 2)), tan_rate=z(nt), end_th=z((nb, 2)),
                    end_thd=z((nb, 2)), end_moment=z((nb, 2)), gX=z(nt), gY=z(nt), gth=z(nt), gphi=z(nb), beam_l=z(nb),
                    beam_c=z((nb, 2)), beam_phi=z(nb), beam_phid=z(nb), psi=z(nj),
                    psid=z(nj), psidd=z(nj), hub_moment=z(nj), jtorque=z(nj),
                    stages=z((stages, self.n_state)), **self._motor_work())

    def _motor_work(self):
        A = self.arrays
        nv, nn = A.iv_c.shape[0], A.n_nodes
        nr, nb, ne = A.r_joint.shape[0], A.b_node.shape[0], A.e_joint.shape[0]
        z = np.zeros
        return dict(iv=z((nv, nn, 2)), iv_S=z((nv, nv)), iv_x=z(nv),
                    iv_w=z((A.iv_sup.shape[0], 2)),
                    r_rate=z(nr), r_conv=z(nr), b_rate=z(nb), b_conv=z(nb), b_r=z((nb, 2)),
                    b_acc=z((nb, 2)), motor=z((ne, 4)), s_v0=z(A.s_joint.shape[0]),
                    s_torque=z(A.s_joint.shape[0]), o_out=z((A.o_k.shape[0], 3)))


def assemble(scene: Scene) -> Model:
    return checked_model(scene, Model)


def _largest_inverse_mass(factor, nf, nodes, iterations=200, rtol=1e-6):
    """The largest eigenvalue of M_ff^-1 on ``nodes`` (its block there), by power
    iteration with the mass matrix's factor: a solve per iteration, any mesh size."""
    if not nodes:
        return 0.0
    x = np.random.default_rng(0).standard_normal(len(nodes))
    full = np.zeros(nf)
    lam_old = lam = 0.0
    for _ in range(iterations):
        x /= np.linalg.norm(x)
        full[nodes] = x
        y = factor.solve(full)[nodes]
        lam = float(np.dot(x, y))
        x = y
        if abs(lam - lam_old) <= rtol * lam:
            break
        lam_old = lam
    return lam


def _f64(seq):
    return np.array(seq, dtype=np.float64)


def _i64(seq):
    return np.array(seq, dtype=np.int64)
