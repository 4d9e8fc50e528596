"""Checks of a run against physics that does not go through the compiled kernels:
the momenta of a state from the mass matrix, and the rigid double pendulum that a
very stiff two-beam chain must follow. Tests assert bounds on them, benchmarks
print them."""
import numpy as np


def momenta(model, state):
    """(linear momentum [2], angular momentum about the origin) of the free nodes at
    ``state``, with the model's own mass matrix: p_i = sum_j M_ij v_j."""
    nf = model.arrays.n_free
    x = state[model.slice_q].reshape(-1, 2)
    v = state[model.slice_v].reshape(-1, 2)
    p = model.mass_matrix[:nf][:, :nf] @ v
    return p.sum(axis=0), float(np.sum(x[:, 0] * p[:, 1] - x[:, 1] * p[:, 0]))


def rigid_double_pendulum(t_eval, th1, th2, mass=(5.0, 5.0), length=(1.0, 1.0), g=9.81):
    """Tip (x, y) of the second of two uniform rods, the first pinned at its top,
    released at rest at angles th1, th2 from the downward vertical. Lagrange's
    equations with rod inertias m L^2 / 3 (about the pin) and m L^2 / 12 (about the
    centre), integrated by scipy's DOP853 at rtol 1e-10."""
    from scipy.integrate import solve_ivp
    m1, m2 = mass
    l1, l2 = length

    def rhs(t, y):
        a, b, wa, wb = y
        c, s = np.cos(a - b), np.sin(a - b)
        M = np.array([[(m1 / 3 + m2) * l1 ** 2, m2 * l1 * l2 / 2 * c],
                      [m2 * l1 * l2 / 2 * c, m2 * l2 ** 2 / 3]])
        f = np.array([-m2 * l1 * l2 / 2 * s * wb ** 2 - (m1 / 2 + m2) * g * l1 * np.sin(a),
                      m2 * l1 * l2 / 2 * s * wa ** 2 - m2 * g * l2 / 2 * np.sin(b)])
        return [wa, wb, *np.linalg.solve(M, f)]

    sol = solve_ivp(rhs, (0, t_eval[-1]), [th1, th2, 0.0, 0.0], t_eval=t_eval,
                    rtol=1e-10, atol=1e-12, method="DOP853")
    a, b = sol.y[0], sol.y[1]
    return l1 * np.sin(a) + l2 * np.sin(b), -l1 * np.cos(a) - l2 * np.cos(b)


def spin_and_shake(model, sim, omega=3.0, seed=0):
    """Set the initial state of ``sim`` to a rigid spin at ``omega`` about (0.3, 0.1),
    a drift, and random vibration (a state that exercises every term of a free
    network's momentum balance)."""
    rng = np.random.default_rng(seed)
    x = sim.state[model.slice_q].reshape(-1, 2)
    v = omega * np.column_stack([-(x[:, 1] - 0.1), x[:, 0] - 0.3]) + [0.2, -0.1]
    v += 0.3 * rng.standard_normal(v.shape)
    sim.set_initial_state(q=x.ravel() + 0.01 * rng.standard_normal(x.size), v=v.ravel())
