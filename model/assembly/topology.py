"""Nodes of a beam network: numbering, shared joint nodes, ground pins, initial placement.

Joints are shared nodes (docs/method.md §3): all beam ends that a chain of revolute
joints connects become one node. A node attached to the ground is prescribed
(it is not an unknown): fixed at its ground point, or moving with a hub of
non-zero radius. Free nodes come first in the numbering, ordered to keep the
mass matrix banded; prescribed nodes follow.

Angles. Every beam end has a *direction*: for the child of a joint the
direction points from the joint into the child; for the parent it continues
the parent through the joint. A joint's angle is the child's direction minus
the parent's (the ground's direction is the joint's ``reference``), so a
straight chain has joint angles 0 whichever ends are used. At t = 0 every beam
is straight and the joint angles are the joints' ``angle0``; the network is
placed outward from the ground joints (a network without ground joints starts
from its first beam's ``position0`` and ``angle0``). A joint that closes a
loop gets its angle from the placement, and its two ends must meet: the angles
of the loop's free joints are solved so that they do (:mod:`model.assembly.loops`:
the assembly whose beams point nearest to where the given angles point them, with
angles within half a turn of the given ones).
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import reverse_cuthill_mckee

from .loops import solve_angles
from ..scene.reader import Scene, SceneError

START, END = 0, 1
CLOSURE_TOL = 1e-6  # m: a loop whose ends miss by more than this is a scene error


@dataclass
class Topology:
    n_free: int                 # nodes 0..n_free-1 are unknowns
    n_nodes: int
    beam_nodes: list            # per beam: global node numbers, start to end
    beam_phi0: np.ndarray       # initial chord angle of each beam [rad]
    x0: np.ndarray              # initial node positions (n_nodes, 2)
    hanging_y: np.ndarray       # node heights with every beam hanging straight down
    node_hub: np.ndarray        # per node: index of the joint whose hub moves it, or -1
    joint_node: np.ndarray      # per joint: its node
    joint_offset: np.ndarray    # per joint: angle0 minus the raw angle at t = 0 (2 pi k)
    joint_angle0: np.ndarray    # per joint: angle at t = 0 [rad]
    closes_loop: np.ndarray     # per joint: True if the placement did not use it
    downstream: list            # per joint: beams placed from it (rigid subtree)


def _end_id(beam_index, end):
    return 2 * beam_index + (END if end == "end" else START)


class _UnionFind:
    def __init__(self, n):
        self.parent = list(range(n))

    def find(self, i):
        while self.parent[i] != i:
            self.parent[i] = self.parent[self.parent[i]]
            i = self.parent[i]
        return i

    def union(self, a, b):
        self.parent[self.find(a)] = self.find(b)


def build_topology(scene: Scene) -> Topology:
    beams = list(scene.beams.values())
    joints = list(scene.joints.values())
    bidx = {b.name: i for i, b in enumerate(beams)}
    src = scene.source

    # 1. Shared nodes: union the beam ends that beam-to-beam joints connect.
    uf = _UnionFind(2 * len(beams))
    for j in joints:
        if j.parent is not None:
            uf.union(_end_id(bidx[j.parent.beam], j.parent.end),
                     _end_id(bidx[j.child.beam], j.child.end))

    # 2. Ground attachments per shared node.
    ground = {}  # root end id -> list of ground joints
    for j in joints:
        if j.parent is None:
            ground.setdefault(uf.find(_end_id(bidx[j.child.beam], j.child.end)), []).append(j)
    for group in ground.values():
        first = group[0]
        for j in group[1:]:
            if math.dist(j.at, first.at) > 1e-12:
                raise SceneError(
                    f"{src}: [joints.{j.name}] pins a node to the ground at {list(j.at)}, but "
                    f"joint '{first.name}' pins the same node at {list(first.at)}. Fix: give "
                    f"both the same 'at', or connect different beam ends.")
        moving = [j for j in group if j.type == "motion" and j.hub_radius > 0]
        if moving and len(group) > 1:
            raise SceneError(
                f"{src}: [joints.{moving[0].name}] a hub with hub_radius > 0 moves its node, "
                f"which joint '{[j for j in group if j is not moving[0]][0].name}' also "
                f"attaches to the ground. Fix: attach the other beam to a beam end instead.")

    # 3. Numbering: one node per group of ends, one per interior node.
    group_of_end = [uf.find(e) for e in range(2 * len(beams))]
    groups = sorted(set(group_of_end))
    is_prescribed_group = {g: g in ground for g in groups}
    raw_nodes = []  # (kind, key) in a provisional order
    key_index = {}

    def node_for(key, prescribed):
        if key not in key_index:
            key_index[key] = len(raw_nodes)
            raw_nodes.append(prescribed)
        return key_index[key]

    beam_raw = []
    for i, b in enumerate(beams):
        ids = [node_for(("end", group_of_end[2 * i]), is_prescribed_group[group_of_end[2 * i]])]
        ids += [node_for(("interior", i, k), False) for k in range(1, b.elements)]
        ids.append(node_for(("end", group_of_end[2 * i + 1]),
                            is_prescribed_group[group_of_end[2 * i + 1]]))
        if ids[0] == ids[-1]:
            raise SceneError(f"{src}: [beams.{b.name}] both ends of the beam are joined into one "
                             f"node. Fix: a beam cannot close on itself; split it in two.")
        beam_raw.append(ids)
    raw_prescribed = np.array(raw_nodes, dtype=bool)
    free_raw = np.flatnonzero(~raw_prescribed)
    order = _bandwidth_order(free_raw, beam_raw, len(raw_nodes))
    new_index = np.empty(len(raw_nodes), dtype=np.int64)
    new_index[order] = np.arange(len(order))
    presc_raw = np.flatnonzero(raw_prescribed)
    new_index[presc_raw] = len(order) + np.arange(len(presc_raw))
    beam_nodes = [new_index[np.array(ids)] for ids in beam_raw]
    n_free, n_nodes = len(order), len(raw_nodes)
    if n_free == 0:
        raise SceneError(f"{src}: every node of the network is prescribed: nothing can move.")

    joint_node = np.array([beam_nodes[bidx[j.child.beam]][0 if j.child.end == "start" else -1]
                           for j in joints], dtype=np.int64)
    node_hub = -np.ones(n_nodes, dtype=np.int64)
    for k, j in enumerate(joints):
        if j.type == "motion" and j.hub_radius > 0:
            node_hub[joint_node[k]] = k

    # 4. Placement, once with the joint angles and once hanging straight down.
    angles = np.array([j.angle0 or 0.0 for j in joints])
    placed_by, placer = _place(scene, beams, joints, bidx, angles, hanging=False)[2:]
    angles = _close_loops(scene, beams, joints, bidx, angles, placed_by, placer)
    beam_x, phi0 = _place(scene, beams, joints, bidx, angles, hanging=False)[:2]
    joint_angle0, joint_offset = _joint_angles(scene, beams, joints, bidx, beam_x, phi0,
                                               placed_by, angles)
    x0 = _node_positions(beam_x, beam_nodes, n_nodes)
    hanging_x = _node_positions(_place(scene, beams, joints, bidx, angles, hanging=True)[0],
                                beam_nodes, n_nodes)
    return Topology(n_free=n_free, n_nodes=n_nodes, beam_nodes=beam_nodes, beam_phi0=phi0,
                    x0=x0, hanging_y=hanging_x[:, 1].copy(), node_hub=node_hub,
                    joint_node=joint_node, joint_offset=joint_offset,
                    joint_angle0=joint_angle0,
                    closes_loop=np.array([k not in placed_by for k in range(len(joints))]),
                    downstream=_downstream(len(joints), placed_by, placer))


def _bandwidth_order(free_raw, beam_raw, n_raw):
    """Free nodes in reverse Cuthill-McKee order of the element graph."""
    pos = -np.ones(n_raw, dtype=np.int64)
    pos[free_raw] = np.arange(len(free_raw))
    rows, cols = [], []
    for ids in beam_raw:
        for a, b in zip(ids[:-1], ids[1:]):
            if pos[a] >= 0 and pos[b] >= 0:
                rows += [pos[a], pos[b]]
                cols += [pos[b], pos[a]]
    n = len(free_raw)
    graph = coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(n, n)).tocsr()
    perm = reverse_cuthill_mckee(graph, symmetric_mode=True)
    return free_raw[perm]


def direction_offset(role, end):
    """Angle added to a beam's chord angle to get its direction at a joint end."""
    if role == "parent":
        return math.pi if end == "start" else 0.0
    return math.pi if end == "end" else 0.0


def _node_positions(beam_x, beam_nodes, n_nodes):
    x = np.zeros((n_nodes, 2))
    for positions, nodes in zip(beam_x, beam_nodes):
        x[nodes] = positions  # shared nodes agree: the joints checked it
    return x


def _place(scene, beams, joints, bidx, angles, hanging):
    """Node positions and chord angles of the straight beams at t = 0 with the joint
    angles ``angles`` (or hanging straight down: the gravity datum), and which joint
    placed each beam from where."""
    src = scene.source
    beam_x = [None] * len(beams)  # per beam: its nodes, placed straight
    phi = np.full(len(beams), np.nan)
    placed_by = [None] * len(beams)  # joint that placed each beam
    placer = [None] * len(beams)  # beam it was placed from (None: the ground)
    down = -math.pi / 2

    def put(bi, end, point, direction):
        """Place beam bi straight, its ``end`` at ``point``, pointing ``direction`` into it."""
        b = beams[bi]
        ph = direction - direction_offset("child", end)
        u = np.array([math.cos(ph), math.sin(ph)])
        start = np.asarray(point, float) - (b.length * u if end == "end" else 0.0)
        s = np.linspace(0.0, b.length, b.elements + 1)
        beam_x[bi] = start + s[:, None] * u
        phi[bi] = ph

    def end_point(bi, end):
        return beam_x[bi][0 if end == "start" else -1]

    def end_direction(bi, role, end):
        return phi[bi] + direction_offset(role, end)

    queue = deque()
    for k, j in enumerate(joints):
        if j.parent is None:
            bi = bidx[j.child.beam]
            if not np.isnan(phi[bi]):
                continue
            direction = down if hanging else j.reference + angles[k]
            point = np.array(j.at)
            if j.type == "motion" and j.hub_radius > 0:
                point = point + j.hub_radius * np.array([math.cos(direction), math.sin(direction)])
            put(bi, j.child.end, point, direction)
            placed_by[bi] = k
            queue.append(bi)

    def flood():
        while queue:
            bi = queue.popleft()
            for k, j in enumerate(joints):
                if j.parent is None:
                    continue
                p, c = bidx[j.parent.beam], bidx[j.child.beam]
                angle0 = angles[k]
                if p == bi and np.isnan(phi[c]):
                    d = down if hanging else end_direction(p, "parent", j.parent.end) + angle0
                    put(c, j.child.end, end_point(p, j.parent.end), d)
                    placed_by[c], placer[c] = k, p
                    queue.append(c)
                elif c == bi and np.isnan(phi[p]):
                    # into the parent is opposite to its direction through the joint
                    d = down if hanging else \
                        end_direction(c, "child", j.child.end) - angle0 + math.pi
                    put(p, j.parent.end, end_point(c, j.child.end), d)
                    placed_by[p], placer[p] = k, c
                    queue.append(p)

    flood()
    for bi, b in enumerate(beams):
        if np.isnan(phi[bi]):
            # a network with no ground joint: it starts from this beam
            put(bi, "start", b.position0 or (0.0, 0.0), b.angle0 or 0.0)
            queue.append(bi)
            flood()
        elif not hanging and (b.position0 is not None or b.angle0 is not None):
            raise SceneError(f"{src}: [beams.{b.name}] position0/angle0 apply only to the first "
                             f"beam of a network with no ground joint; this beam is placed by "
                             f"its joints. Fix: remove them and set the joints' angle0.")

    return beam_x, phi, placed_by, placer


def _closure_gap(j, beam_x, bidx):
    """Where a joint's child end is minus where its parent end (or ground point) is."""
    def end_point(bi, end):
        return beam_x[bi][0 if end == "start" else -1]

    child = end_point(bidx[j.child.beam], j.child.end)
    if j.parent is None:
        if j.type == "motion" and j.hub_radius > 0:
            return np.zeros(2)  # on the rim: placed by this joint
        return child - np.array(j.at)
    return child - end_point(bidx[j.parent.beam], j.parent.end)


def _chain(bi, placed_by, placer):
    """The joints that placed beam bi, from it back to the ground (or the first beam)."""
    chain = []
    while bi is not None and placed_by[bi] is not None:
        chain.append(placed_by[bi])
        bi = placer[bi]
    return chain


def _close_loops(scene, beams, joints, bidx, angles, placed_by, placer):
    """The joint angles with those of the loops' free joints solved to close the loops."""
    loops = {}  # closing joint -> the joints of its loop, in order round it
    for k, j in enumerate(joints):
        if k in placed_by:
            continue
        child = _chain(bidx[j.child.beam], placed_by, placer)
        parent = _chain(bidx[j.parent.beam], placed_by, placer) if j.parent is not None else []
        shared = set(child) & set(parent)  # the chains meet there: not part of the loop
        loops[k] = [i for i in parent if i not in shared][::-1] + [k] + \
                   [i for i in child if i not in shared]
    unknown = sorted({i for loop in loops.values() for i in loop
                      if i in placed_by and joints[i].type == "free"})
    if not unknown:
        return angles  # nothing to solve: _joint_angles checks that the loops close

    def gaps(values):
        trial = angles.copy()
        trial[unknown] = values
        beam_x = _place(scene, beams, joints, bidx, trial, hanging=False)[0]
        return np.concatenate([_closure_gap(joints[k], beam_x, bidx) for k in loops])

    def directions(values):
        trial = angles.copy()
        trial[unknown] = values
        return _place(scene, beams, joints, bidx, trial, hanging=False)[1]

    result = angles.copy()
    result[unknown] = solve_angles(gaps, angles[unknown], directions)
    beam_x = _place(scene, beams, joints, bidx, result, hanging=False)[0]
    for k, loop in loops.items():
        gap = float(np.linalg.norm(_closure_gap(joints[k], beam_x, bidx)))
        if gap > CLOSURE_TOL:
            names = [joints[i].name for i in loop]
            fixed = [joints[i].name for i in loop if i in placed_by and i not in unknown]
            free = [joints[i].name for i in loop if i in unknown] or ["none"]
            raise SceneError(
                f"{scene.source}: [joints.{joints[k].name}] closes a loop, "
                f"{' - '.join(names)}, whose ends cannot meet: turning its free joints "
                f"({', '.join(free)}) brings them no closer than {gap:.6g} m apart"
                + (f" with the angles of {', '.join(fixed)} as given" if fixed else "") +
                f". Fix: make the loop's beams fit together (a crank too long for the "
                f"coupler, rocker and ground cannot turn to this angle), or change the angle0 "
                f"of {', '.join(fixed) or 'a joint of the loop'}.")
    return result


def _joint_angles(scene, beams, joints, bidx, beam_x, phi, placed_by, angles):
    """Each joint's angle at t = 0 and the offset (a multiple of 2 pi) that makes the
    angle computed from chord angles equal it; checks that loops close."""
    src = scene.source
    angle0 = np.zeros(len(joints))
    offset = np.zeros(len(joints))

    for k, j in enumerate(joints):
        c = bidx[j.child.beam]
        child_dir = phi[c] + direction_offset("child", j.child.end)
        if j.parent is None:
            parent_dir = j.reference
        else:
            p = bidx[j.parent.beam]
            parent_dir = phi[p] + direction_offset("parent", j.parent.end)
        raw = child_dir - parent_dir
        gap = float(np.linalg.norm(_closure_gap(j, beam_x, bidx)))
        if gap > CLOSURE_TOL:
            raise SceneError(
                f"{src}: [joints.{j.name}] closes a loop, but with the given joint angles its two "
                f"ends are {gap:.6g} m apart. Fix: adjust the angle0 of the other joints in the "
                f"loop so that the ends meet (within {CLOSURE_TOL:g} m).")
        closes_loop = k not in placed_by
        if closes_loop and j.angle0 is not None and \
                abs(math.remainder(raw - j.angle0, 2 * math.pi)) > 1e-6:
            raise SceneError(
                f"{src}: [joints.{j.name}] closes a loop, so its angle is set by the other joints "
                f"({math.degrees(math.remainder(raw, 2 * math.pi)):.6g} deg), not angle0 = "
                f"{math.degrees(j.angle0):.6g} deg. Fix: remove angle0 from this joint.")
        angle0[k] = math.remainder(raw, 2 * math.pi) if closes_loop else angles[k]
        offset[k] = angle0[k] - raw
    return angle0, offset


def _downstream(n_joints, placed_by, placer):
    """Per joint, the beams whose placement went through it."""
    downstream = [[] for _ in range(n_joints)]
    for bi in range(len(placed_by)):
        b = bi
        while placed_by[b] is not None:
            downstream[placed_by[b]].append(bi)
            if placer[b] is None:
                break
            b = placer[b]
    return downstream
