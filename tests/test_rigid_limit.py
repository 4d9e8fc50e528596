"""Rigid limit: with EI and EA scaled up 100 times, two_link follows the rigid
double pendulum of two uniform rods (exact equations, integrated by scipy)."""
import numpy as np
from scipy.integrate import solve_ivp

import model
from conftest import load

M1 = M2 = 5.0
L1 = L2 = 1.0
G = 9.81


def rigid_double_pendulum(t_eval, th1, th2):
    """Two uniform rods, the first pinned at its top; angles from the downward
    vertical. Lagrange's equations with rod inertias m L^2 / 3 (about the pin)
    and m L^2 / 12 (about the centre)."""
    def rhs(t, y):
        a, b, wa, wb = y
        c, s = np.cos(a - b), np.sin(a - b)
        M = np.array([[(M1 / 3 + M2) * L1 ** 2, M2 * L1 * L2 / 2 * c],
                      [M2 * L1 * L2 / 2 * c, M2 * L2 ** 2 / 3]])
        f = np.array([-M2 * L1 * L2 / 2 * s * wb ** 2 - (M1 / 2 + M2) * G * L1 * np.sin(a),
                      M2 * L1 * L2 / 2 * s * wa ** 2 - M2 * G * L2 / 2 * np.sin(b)])
        return [wa, wb, *np.linalg.solve(M, f)]

    sol = solve_ivp(rhs, (0, t_eval[-1]), [th1, th2, 0.0, 0.0], t_eval=t_eval,
                    rtol=1e-10, atol=1e-12, method="DOP853")
    a, b = sol.y[0], sol.y[1]
    x = L1 * np.sin(a) + L2 * np.sin(b)
    y = -L1 * np.cos(a) - L2 * np.cos(b)
    return x, y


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
