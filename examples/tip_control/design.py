"""The tip-vibration controller of single_link, designed with python-control on the
linear model of ``model.linearize`` (about the link at rest, straight), for a loop
sampled at the 1 ms communication step whose torque reaches the hub one step late.

1. The plant: single_link from ``hub.torque`` to the measured ``hub.angle`` (the hub's
   encoder) and ``link.flex.displacement`` (the tip relative to the tangent at the hub,
   e.g. a camera on the hub), with a little structural damping (``link.damping``).
2. The design model: the modal truncation of the linear model to the rigid rotation
   and the first two bending modes (10.2 and 29.5 Hz with the hub clamped; 6 of its 32
   states), sampled with a zero-order hold at the step, and one state more for the
   torque's sample delay (the Jacobi masters pass the torque computed from the
   measurements at t_k to the plant's step from t_k+1): 7 states.
3. State feedback and a current estimator, both by pole placement on the design model
   (python-control's ``place``): the discrete poles exp(s h) of the move at 8 rad/s
   with damping ratio 0.8 and of the two bending modes at their frequencies with
   damping ratios 0.5 and 0.05; the estimator's at 30 rad/s (0.8), 1.2 times the
   first bending frequency (0.6) and the second's (0.3); the delay state's at 0.
4. The reference: the hub at the target angle at rest, straight (the rigid mode's
   coordinate at the target, the rest zero), fed forward through the state feedback:
   u = -K (x_hat - x_ref target). The estimator sees the measurements only, so a move
   of the target does not disturb it.

The controller, x+ = Ad x + Bd [y; target], u = Cd x + Dd [y; target] with y the
measurements, is written as JSON (``write``) for the controller FMU
(tip_controller.py). ``predict`` is the closed loop the design expects: the full
linear model (32 states, sampled) with the delay and the controller, simulated by
python-control.
"""
import json
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
sys.path.insert(0, str(ROOT))

STEP = 1e-3  # s, the communication step the controller is sampled at
PLANT = {"link.damping": 1e-4}  # s, as in examples/single_link_pd and examples/linearize
INPUT = "hub.torque"
MEASURED = ["hub.angle", "link.flex.displacement"]
BENDING_MODES = 2  # kept in the design model
#: the closed-loop poles placed: (angular frequency [rad/s] or, for a bending mode, a
#: factor of its frequency; damping ratio), the rigid rotation's first
FEEDBACK = ((8.0, 0.8), (1.0, 0.5), (1.0, 0.05))
#: ... and the estimator's. A Kalman estimator (python-control's dlqe) kept a real pole
#: at -1.2 rad/s whatever its covariances (torque 1 to 1e4 N^2 m^2, states 1e-6 to
#: 1e-2): the hub then crept to the target over 2 s. These, 4 times faster than the
#: move, bring the tip within 1 mm at 0.50 s in the linear prediction of a 0.2 rad move
#: (20 rad/s: 0.89 s; 40 rad/s with the bending ones 1.5 and 1.2 times faster: 0.61 s)
ESTIMATOR = ((30.0, 0.8), (1.2, 0.6), (1.0, 0.3))


def linear_model():
    """single_link's linear model from INPUT to MEASURED about its static equilibrium."""
    import model
    m = model.assemble(model.load_scene(ROOT / "scenes" / "single_link.toml",
                                        overrides=PLANT))
    return model.linearize(m, inputs=[INPUT], outputs=MEASURED, equilibrium=True)


def modal_truncation(lm, bending_modes=BENDING_MODES):
    """The rigid rotation and the first ``bending_modes`` bending modes of the linear
    model (continuous; states mode<k>.q and mode<k>.rate, mode0 the rigid one with
    its coordinate the hub angle in rad). The link's damping is stiffness-proportional,
    so the modes of M^-1 K decouple the damping too."""
    import control
    nq = lm.A.shape[0] // 2
    stiffness, damping = -lm.A[nq:, :nq], -lm.A[nq:, nq:]  # M^-1 K, M^-1 C
    eigenvalues, shapes = np.linalg.eig(stiffness)
    order = np.argsort(eigenvalues.real)
    shapes = shapes.real[:, order]  # each of length 1
    shapes[:, 0] /= lm.C[0, :nq] @ shapes[:, 0]  # the rigid one: 1 rad at the hub
    n = 1 + bending_modes
    left = np.linalg.inv(shapes)[:n]  # the modal coordinates of the kept modes
    shapes = shapes[:, :n]
    A = np.block([[np.zeros((n, n)), np.eye(n)],
                  [-left @ stiffness @ shapes, -left @ damping @ shapes]])
    B = np.vstack([np.zeros((n, 1)), left @ lm.B[nq:]])
    C = np.hstack([lm.C[:, :nq] @ shapes, lm.C[:, nq:] @ shapes])
    full = lm.to_control()
    return control.ss(A, B, C, lm.D, inputs=full.input_labels, outputs=full.output_labels,
                      states=[f"mode{k}.{s}" for s in ("q", "rate") for k in range(n)],
                      name="design")


def with_delay(sys_d):
    """The sampled plant behind a one-step delay of its input: state ``delayed`` more,
    the input the torque of the next step."""
    import control
    n = sys_d.nstates
    A = np.block([[sys_d.A, sys_d.B], [np.zeros((1, n + 1))]])
    B = np.vstack([np.zeros((n, 1)), [[1.0]]])
    C = np.hstack([sys_d.C, sys_d.D])
    return control.ss(A, B, C, np.zeros_like(sys_d.D), sys_d.dt, inputs=sys_d.input_labels,
                      outputs=sys_d.output_labels,
                      states=sys_d.state_labels + ["delayed"], name=sys_d.name)


def poles(placed, frequencies):
    """The discrete poles exp(s h) of the ``placed`` continuous ones (FEEDBACK, ESTIMATOR)
    for the bending modes' ``frequencies`` [rad/s], and 0 for the delay state."""
    scales = [1.0, *frequencies]
    s = [complex(-z * w * f, w * f * np.sqrt(1 - z * z))
         for (f, z), w in zip(placed, scales)]
    return [p for x in s for p in (np.exp(x * STEP), np.exp(x.conjugate() * STEP))] + [0.0]


def design(lm):
    """The controller (a discrete control.StateSpace at STEP, inputs the measurements'
    signals and ``target``, output ``hub_torque``) and the design model."""
    import control
    reduced = modal_truncation(lm)
    plant = with_delay(reduced.sample(STEP, method="zoh"))
    n = plant.nstates
    frequencies = np.sqrt(-np.diag(reduced.A[BENDING_MODES + 1:, :BENDING_MODES + 1])[1:])
    K = control.place(plant.A, plant.B, poles(FEEDBACK, frequencies))
    # the current estimator x_hat(k|k) = x_hat(k|k-1) + M (y_k - C x_hat(k|k-1)): its
    # error goes with (I - M C) A, whose transpose is A^T - (C A)^T M^T
    M = control.place(plant.A.T, (plant.C @ plant.A).T, poles(ESTIMATOR, frequencies)).T
    reference = np.zeros((n, 1))
    reference[0] = 1.0  # the rigid coordinate: the hub angle (modal_truncation)
    closed = plant.A - plant.B @ K
    update = np.eye(n) - M @ plant.C
    controller = control.ss(closed @ update, np.hstack([closed @ M, plant.B @ K @ reference]),
                            -K @ update, np.hstack([-K @ M, K @ reference]), STEP,
                            inputs=plant.output_labels + ["target"], outputs=plant.input_labels,
                            states=[f"estimate.{s}" for s in plant.state_labels],
                            name="controller")
    return controller, plant


def closed_loop(plant_d, controller):
    """The sampled plant behind the delay in the loop with the controller: input the
    target, outputs the measurements and the torque (the controller's)."""
    import control
    return control.interconnect([with_delay(plant_d), controller], inplist=["target"],
                                outlist=plant_d.output_labels + controller.output_labels)


def predict(lm, controller, target, t_end):
    """The closed loop the design expects: the full linear model, sampled, with the delay
    and the controller, from rest to a step of the target at t = 0. The times k STEP
    (k = 0 .. t_end / STEP) and the rows of MEASURED and the torque there."""
    import control
    loop = closed_loop(lm.to_control(name="plant").sample(STEP, method="zoh"), controller)
    t = STEP * np.arange(int(round(t_end / STEP)) + 1)
    return t, control.forced_response(loop, t, np.full_like(t, target)).outputs.T


def write(controller, path):
    """The controller as JSON for tip_controller.py: its matrices, step, and the FMU
    names of its inputs (the plant's outputs, then ``target``) and output."""
    names = MEASURED + ["target"]
    data = {"step": STEP, "inputs": names, "output": INPUT,
            **{k: np.asarray(getattr(controller, k)).tolist() for k in "ABCD"}}
    Path(path).write_text(json.dumps(data, indent=1))
    return Path(path)
