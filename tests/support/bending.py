"""What the bending-measure tests share: a free two-beam network, random large
deformations of it, and two_link's tip path at large deflection."""
import numpy as np

import model

from .models import load

#: the measures exact for any rotation inside a beam: tested far beyond small deflection
FLOOR_FREE = ["exact", "corotational"]

FREE_PAIR = {
    "name": "free_pair", "gravity": 0.0,
    "beams": {
        "a": {"length": 1.0, "mass": 2.0, "EI": 50.0, "EA": 1e4, "elements": 5,
              "position0": [0.3, 0.2], "angle0": 0.7},
        "b": {"length": 0.8, "mass": 1.0, "EI": 30.0, "EA": 5e3, "elements": 4},
    },
    "joints": {"j": {"type": "spring", "parent": "a.end", "child": "b.start", "angle0": 0.4,
                     "stiffness": 20.0, "damping": 0.0}},
}

#: two_link made soft and released from horizontal: flexural tip displacement 0.33 m
LARGE = {"beam1.EI": 5.0, "beam2.EI": 5.0, "beam1.EA": 12500.0, "beam2.EA": 12500.0,
         "joint1.angle0": np.pi / 2, "joint2.angle0": 0.0}
TIP = ("beam2.tip.x", "beam2.tip.y")


def deformed(p, scale, seed):
    """A large rigid rotation plus a random deformation of a network's free nodes."""
    rng = np.random.default_rng(seed)
    q = p.q0.reshape(-1, 2)
    angle = rng.uniform(-np.pi, np.pi)
    rot = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    q = q @ rot.T + rng.normal(size=2)
    return (q + scale * rng.standard_normal(q.shape)).ravel()


def tip_path(elements, bending, t_end, **overrides):
    """beam2's tip (x, y) every millisecond of a two_link run (dopri5 at rtol 1e-9)."""
    m = load("two_link", bending=bending, **{"beam1.elements": elements,
                                             "beam2.elements": elements}, **overrides)
    t, rows, sim = model.simulate(m, t_end, method="dopri5", interval=1e-3, rtol=1e-9,
                                  atol=1e-12)
    return rows[:, [sim.output_index[k] for k in TIP]]


def distance(a, b):
    """The largest distance between two paths, sample by sample."""
    return np.max(np.linalg.norm(a - b, axis=1))
