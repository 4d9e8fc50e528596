"""Conservation laws: energy of the paper's example, momenta of a free network."""
import numpy as np
import pytest

import model
from conftest import from_dict, load

SWING = 0.8357  # J: two_link's total energy with the paper's datum (hanging straight down)


def run(m, t_end, method, dt, interval=1e-3):
    times, rows, sim = model.simulate(m, t_end, method=method, dt=dt, interval=interval)
    return times, rows, sim


@pytest.mark.parametrize("method,dt,bound", [
    ("rk4", 2.5e-4, 3e-4),    # the paper's figure: within 0.03 %; measured 1.3e-5
    ("verlet", 1e-4, 3e-5),   # symplectic: bounded oscillation, measured 1.3e-6
])
def test_two_link_energy(method, dt, bound):
    times, rows, sim = run(load("two_link"), 2.0, method, dt)
    E = rows[:, sim.output_index["energy.total"]]
    assert E[0] == pytest.approx(SWING, abs=1e-4)
    assert np.max(np.abs(E - E[0])) / E[0] < bound
    # the pendulum really swings: the energy is exchanged, not idle
    assert np.max(rows[:, sim.output_index["energy.kinetic"]]) > 0.5 * SWING


FLOATING = {
    "name": "floating", "gravity": 0.0,
    "beams": {
        "a": {"length": 1.0, "mass": 2.0, "EI": 20.0, "EA": 1e4, "elements": 4,
              "position0": [0.0, 0.0], "angle0": 0.0},
        "b": {"length": 0.7, "mass": 1.0, "EI": 10.0, "EA": 5e3, "elements": 4},
        "c": {"length": 0.5, "mass": 0.5, "EI": 5.0, "EA": 4e3, "elements": 3},
    },
    "joints": {
        "ab": {"type": "free", "parent": "a.end", "child": "b.start", "angle0": 1.0},
        "ac": {"type": "spring", "parent": "a.start", "child": "c.start", "angle0": -0.5,
               "stiffness": 5.0},
    },
}


def momenta(m, sim):
    """Linear and angular momentum with the consistent mass matrix."""
    nf = m.arrays.n_free
    x = sim.state[m.slice_q].reshape(-1, 2)
    v = sim.state[m.slice_v].reshape(-1, 2)
    p = m.mass_matrix[:nf][:, :nf] @ v  # p_i = sum_j M_ij v_j
    return p.sum(axis=0), float(np.sum(x[:, 0] * p[:, 1] - x[:, 1] * p[:, 0]))


def spin_and_shake(m, sim, omega=3.0, seed=0):
    """Initial state: rigid spin about (0.3, 0.1), a drift, and random vibration."""
    rng = np.random.default_rng(seed)
    x = sim.state[m.slice_q].reshape(-1, 2)
    v = omega * np.column_stack([-(x[:, 1] - 0.1), x[:, 0] - 0.3]) + [0.2, -0.1]
    v += 0.3 * rng.standard_normal(v.shape)
    sim.set_initial_state(q=x.ravel() + 0.01 * rng.standard_normal(x.size), v=v.ravel())


@pytest.mark.parametrize("method,dt,rel_angular", [
    ("verlet", 2e-4, 1e-12),  # symplectic and rotation invariant: round-off only
    ("rk4", 5e-5, 1e-8),
])
def test_free_network_momenta(method, dt, rel_angular):
    m = from_dict(FLOATING)
    sim = model.Simulation(m, method=method, dt=dt)
    spin_and_shake(m, sim)
    P0, L0 = momenta(m, sim)
    elastic0 = None
    for k in range(1, 201):
        sim.advance(k * 5e-3)
        if elastic0 is None:
            elastic0 = sim.output("energy.elastic")
    P, L = momenta(m, sim)
    scale = np.linalg.norm(P0) + 1.0
    assert np.all(np.abs(P - P0) <= 1e-12 * scale)
    assert abs(L - L0) <= rel_angular * abs(L0)
    assert elastic0 > 1e-3  # it does vibrate
    assert abs(sim.output("ab.angle") - 1.0) > 1e-3  # and the joints move
