"""Mesh and step convergence of the two_link tip trajectory (beam2's tip).

Measured (python tests/test_convergence.py prints them), over the first 0.1 s
against 64 elements of the default discretisation:
paper (3-point slopes, linear mass): 1.4e-4 (8), 6.6e-5 (16), 2.3e-5 m (32), order
  1.0 then 1.6, pre-asymptotic towards 2;
default (5-point slopes, Hermite mass): 6.8e-6 (8), 4.2e-7 m (16), order 4.
Over longer runs the error is dominated by the phase of the beams' vibration
(the paper's first bending frequency is 1 % high at 16 elements), so the window
is short; benchmarks/studies/work_precision.py measures the full 2 s. In time, the error
at the paper's step (2.5e-4 s) is 1e-6 m, far below the paper's spatial error;
RK4 and Verlet reach their orders 4 and 2 once the phase error of the highest
modes is small (RK4 ~ omega^5 dt^4 t, Verlet ~ omega^3 dt^2 t)."""
import numpy as np

import model
from support.models import load

# RK4 stability limits of two_link by elements per beam (from omega_max)
RK4_LIMIT = {8: 1.45e-4, 16: 6.6e-5, 32: 1.6e-5, 64: 4.0e-6}


PAPER = {"bending": "paper", "mass_matrix": "consistent"}


def tip_path(elements, t_end, dt, method="rk4", **discretisation):
    m = load("two_link", **{"beam1.elements": elements, "beam2.elements": elements},
             **discretisation)
    t, rows, sim = model.simulate(m, t_end, method=method, dt=dt, interval=1e-3)
    return rows[:, [sim.output_index["beam2.tip.x"], sim.output_index["beam2.tip.y"]]]


def max_distance(a, b):
    return np.max(np.linalg.norm(a - b, axis=1))


def mesh_errors(**discretisation):
    ref = tip_path(64, 0.1, 0.5 * RK4_LIMIT[64])  # the default discretisation
    return {n: max_distance(tip_path(n, 0.1, 0.5 * RK4_LIMIT[n], **discretisation), ref)
            for n in (8, 16, 32)}


def step_errors(method, steps, t_end):
    ref = tip_path(4, t_end, min(steps) / 16, method)
    return {dt: max_distance(tip_path(4, t_end, dt, method), ref) for dt in steps}


def test_mesh_convergence_paper():
    err = mesh_errors(**PAPER)
    assert err[8] > err[16] > err[32]
    assert np.log2(err[16] / err[32]) > 1.5  # measured 1.86
    assert err[32] < 3e-5


def test_mesh_convergence_default():
    err = mesh_errors()
    assert err[8] > err[16]
    assert err[16] < 1e-5


def test_step_convergence_rk4():
    err = step_errors("rk4", (2.5e-4, 3.125e-5, 1.5625e-5), 0.5)
    assert err[2.5e-4] < 1e-5  # the paper's step: time error << space error
    assert np.log2(err[3.125e-5] / err[1.5625e-5]) > 3.5  # measured 3.9


def test_step_convergence_verlet():
    """The axial modes (omega_max = 9645 rad/s) excited at the release keep a Verlet
    phase error omega^3 dt^2 t / 24 of order 1 rad down to dt ~ 1e-5 s over 0.5 s;
    over 0.1 s the second order shows below that."""
    err = step_errors("verlet", (1.25e-5, 6.25e-6), 0.1)
    assert np.log2(err[1.25e-5] / err[6.25e-6]) > 1.8


if __name__ == "__main__":
    studies = (("mesh, paper", mesh_errors(**PAPER)), ("mesh, default", mesh_errors()),
               ("rk4 (dt)", step_errors("rk4", (2.5e-4, 6.25e-5, 3.125e-5, 1.5625e-5), 0.5)),
               ("verlet (dt)", step_errors("verlet", (1e-4, 5e-5, 2.5e-5, 1.25e-5, 6.25e-6),
                                           0.1)))
    for name, errors in studies:
        keys = list(errors)
        for a, b in zip([None] + keys, keys):
            order = ""
            if a is not None:
                refinement = b / a if name.startswith("mesh") else a / b
                order = f"  order {np.log2(errors[a] / errors[b]) / np.log2(refinement):.2f}"
            print(f"{name:16s} {b:<10g} tip error {errors[b]:.3e} m{order}")
