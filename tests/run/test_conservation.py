"""Conservation laws: energy of the paper's example, momenta of a free network."""
import numpy as np
import pytest

import model
from support.models import load
from support.diagnostics import momenta, spin_and_shake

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


@pytest.mark.parametrize("bending", ["five_point", "corotational"])
@pytest.mark.parametrize("method,dt,rel_angular", [
    ("verlet", 2e-4, 1e-12),  # symplectic and rotation invariant: round-off only
    ("rk4", 5e-5, 1e-8),
])
def test_free_network_momenta(method, dt, rel_angular, bending):
    m = load("free_network", bending=bending)
    sim = model.Simulation(m, method=method, dt=dt)
    spin_and_shake(m, sim)
    P0, L0 = momenta(m, sim.state)
    elastic0 = None
    for k in range(1, 201):
        sim.advance(k * 5e-3)
        if elastic0 is None:
            elastic0 = sim.output("energy.elastic")
    P, L = momenta(m, sim.state)
    scale = np.linalg.norm(P0) + 1.0
    assert np.all(np.abs(P - P0) <= 1e-12 * scale)
    assert abs(L - L0) <= rel_angular * abs(L0)
    assert elastic0 > 1e-3  # it does vibrate
    assert abs(sim.output("ab.angle") - 1.0) > 1e-3  # and the joints move
