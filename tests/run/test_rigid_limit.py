"""Rigid limit: with EI and EA scaled up 100 times, two_link follows the rigid
double pendulum of two uniform rods (exact equations, integrated by scipy)."""
import numpy as np

import model
from support.models import load
from support.diagnostics import rigid_double_pendulum

def tip_error(scale, dt):
    m = load("two_link", **{"beam1.EI": 1e3 * scale, "beam2.EI": 1e3 * scale,
                            "beam1.EA": 2.5e6 * scale, "beam2.EA": 2.5e6 * scale})
    times, rows, sim = model.simulate(m, 1.0, dt=dt, interval=1e-3)
    x, y = rigid_double_pendulum(times, 0.0, np.radians(15.0))
    tx, ty = rows[:, sim.output_index["beam2.tip.x"]], rows[:, sim.output_index["beam2.tip.y"]]
    return np.max(np.hypot(tx - x, ty - y))


def test_stiff_two_link_is_the_rigid_double_pendulum():
    # x100 stiffer: omega_max x10, so the RK4 limit drops from 2.9e-4 s to 2.9e-5 s
    assert tip_error(100.0, 2.5e-5) < 1e-4


def test_flexible_two_link_differs_from_rigid():
    """The bound above means something: over the same second the paper's flexible
    beams are 2.4e-4 m away from the rigid pendulum, the stiff ones 2.6e-6 m."""
    assert tip_error(1.0, 2.5e-4) > 1e-4
