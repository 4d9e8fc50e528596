"""Linear models at an operating point: state space A, B, C, D, natural frequencies,
damping ratios and mode shapes, frequency responses (docs/method.md §18). The
function is ``model.linearize`` (this module is not named after it: a submodule of
that name would replace the function on the package when imported).

The states are the generalized coordinates and their rates: the free nodes' positions and
velocities, the elastic joints' motor angles and rates (model.analysis.states names them),
the inputs and outputs those of the FMU (a selection of them). About a state x0 with
held inputs u0::

    d(dx)/dt = A dx + B du,   dy = C dx + D du

A is built from the analytic tangent (model.physics.tangent) and the mass matrix:
A = [[0, I], [-M_eff^-1 K, -M_eff^-1 C]], M_eff = M + V C_I V^T the mass matrix with
the rotors' and bodies' low-rank inertia at x0 (and the elastic joints' rotor inertias
on their motor angles). Where x0 moves (velocities, or
accelerations with rotors or bodies), the derivatives of those inertial terms, which
the tangent leaves out, are taken by central differences of their compiled force and
added to K and C. B (the inputs), C and D (the outputs) are central differences of the
compiled accelerations and outputs: torques and forces enter linearly, so their
columns are exact to round-off.

    lm = model.linearize(m, inputs=["hub.torque"], outputs=["link.tip.y"],
                         equilibrium=True)
    lm.modes()                       # natural frequencies, damping ratios, shapes
    lm.frequency_response(omega)     # C (j omega - A)^-1 B + D
    lm.to_statespace()               # scipy.signal.StateSpace
    lm.to_control()                  # control.StateSpace, named (python-control, optional)
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import scipy.linalg

from ..physics.elastic_joints import E_J, ROTOR_TORQUE
from ..physics.kernels import evaluate
from ..physics.outputs import compute_outputs, output_table
from .states import state_names
from ..physics.tangent import inertial_force, tangent_at, tangent_data

#: central-difference steps: positions [m] and velocities [m/s] for the inertial terms
#: and the outputs; inputs, relative to max(1, |u|)
STEP_Q, STEP_V, STEP_U = 1e-6, 1e-6, 1e-5
#: a mode slower than this [rad/s] is a rigid-body mode: the round-off of a zero
#: eigenvalue of the tangent (entries up to 1e8 N/m, ~1e-8 N/m of round-off) is
#: about 1e-4 rad/s
RIGID = 1e-3
#: static equilibrium: Newton's iterations at most, and its tolerance on the residual
#: force relative to the model's force scale (its weight, EI / L^2, the held loads)
NEWTON_ITERATIONS = 50
NEWTON_TOL = 1e-9
#: ... but never below this many times the residual's round-off floor, eps x the largest
#: element stiffness (EA / e, EI / e^3) x the coordinates' magnitude: the element
#: forces are differences of coordinates times that stiffness. Measured on two_link
#: (EA = 2.5e6 to 2.5e8, 4 to 128 elements): Newton stalls at 0.13 to 0.86 times the
#: floor, so 1e-9 of the weight (1e-6 N) was out of reach at EA = 2.5e8, 32 elements
#: (3.1e-6 N) and EA = 2.5e7, 128 elements
ROUNDOFF_FACTOR = 16.0


class LinearizeError(ValueError):
    """No linear model can be made as asked; the message says why and what to do."""


class Mode(NamedTuple):
    frequency_hz: float      # undamped natural frequency |lambda| / (2 pi)
    damping_ratio: float     # -Re(lambda) / |lambda| (1 or -1: a real eigenvalue)
    eigenvalue: complex
    shape: np.ndarray        # the coordinates: positions of the free nodes, then the
                             # motor angles (complex, largest entry 1)
    node: str                # the largest-moving node


class LinearModel:
    """A, B, C, D about x0 (states), u0 (inputs), y0 (outputs), with their names."""

    def __init__(self, A, B, C, D, state_names, input_names, output_names, x0, u0, y0,
                 time=0.0, nodes=None):
        self.A, self.B, self.C, self.D = A, B, C, D
        self.state_names = list(state_names)
        self.input_names = list(input_names)
        self.output_names = list(output_names)
        self.x0, self.u0, self.y0 = x0, u0, y0
        self.time = time
        #: positions of all nodes at the operating point (prescribed ones included)
        self.nodes = nodes

    def matrices(self):
        """(A, B, C, D), e.g. for ``control.ss(*lm.matrices())``."""
        return self.A, self.B, self.C, self.D

    def to_statespace(self):
        import scipy.signal
        return scipy.signal.StateSpace(*self.matrices())

    def to_control(self, name=None):
        """A ``control.StateSpace`` (python-control >= 0.10, the optional extra
        ``control``) with the model's state, input and output names. python-control
        keeps "." in signal names for its ``system.signal`` notation, so the inputs' and
        outputs' dots become underscores there (``hub.torque`` -> ``hub_torque``); the
        states keep their names."""
        try:
            import control
        except ImportError as exc:
            raise ImportError(
                'LinearModel.to_control() needs python-control (>= 0.10), which is not '
                'installed. Fix: pip install "flexbeam-fmu[control]" (or: pip install '
                'control)') from exc
        inputs, outputs = (_signal_names(n) for n in (self.input_names, self.output_names))
        return control.ss(*self.matrices(), states=self.state_names, inputs=inputs,
                          outputs=outputs, name=name)

    def frequency_response(self, omega):
        """C (j omega I - A)^-1 B + D at the angular frequencies omega [rad/s]: complex,
        (len(omega), outputs, inputs)."""
        omega = np.atleast_1d(np.asarray(omega, dtype=float))
        n = self.A.shape[0]
        H = np.empty((omega.shape[0], self.C.shape[0], self.B.shape[1]), dtype=complex)
        for k, w in enumerate(omega):
            H[k] = self.C @ np.linalg.solve(1j * w * np.eye(n) - self.A, self.B) + self.D
        return H

    def modes(self, count=None):
        """The modes, slowest first (rigid-body modes, frequency 0, first): one per
        complex pair of eigenvalues of A, one per real eigenvalue, one per rigid-body
        mode."""
        lam, vec = np.linalg.eig(self.A)
        nq = self.A.shape[0] // 2
        nn = sum(1 for n in self.state_names[:nq] if not n.endswith(".motor.angle"))
        nodes = [n.rsplit(".", 1)[0] for n in self.state_names[:nn:2]]
        out = []
        for k in np.argsort(np.abs(lam)):
            l = lam[k]
            w = abs(l)
            # one mode per complex pair; a rigid-body mode's double zero eigenvalue may
            # also split into a real pair +-eps (+-2.5e-5 for single_link's free hub under
            # corotational): one mode too
            if l.imag < 0 or (w < RIGID and l.imag == 0 and l.real < 0):
                continue
            shape = vec[:nq, k]
            big = np.argmax(np.abs(shape))
            shape = shape / shape[big]
            moving = np.abs(shape[0:nn:2]) ** 2 + np.abs(shape[1:nn:2]) ** 2
            if w < RIGID:
                f, zeta = 0.0, 0.0
            else:
                f = w / (2 * math.pi)
                zeta = -l.real / w if l.imag != 0 else -math.copysign(1.0, l.real)
            out.append(Mode(f, zeta, complex(l), shape, nodes[int(np.argmax(moving))]))
        return out if count is None else out[:count]

    def save(self, path):
        """Write A, B, C, D, the names, x0, u0, y0 and the modes (frequency_hz,
        damping_ratio, eigenvalue, mode_shape (one column per mode), mode_node) to a
        .npz or a .mat (MATLAB, scipy.io) file."""
        path = str(path)
        modes = self.modes()
        data = dict(A=self.A, B=self.B, C=self.C, D=self.D, x0=self.x0, u0=self.u0,
                    y0=self.y0, time=self.time,
                    frequency_hz=np.array([m.frequency_hz for m in modes]),
                    damping_ratio=np.array([m.damping_ratio for m in modes]),
                    eigenvalue=np.array([m.eigenvalue for m in modes]),
                    mode_shape=np.array([m.shape for m in modes]).T)
        names = dict(state_names=self.state_names, input_names=self.input_names,
                     output_names=self.output_names,
                     mode_node=[m.node for m in modes])
        if path.endswith(".npz"):
            np.savez(path, **data, **{k: np.array(v, dtype=str) for k, v in names.items()})
        elif path.endswith(".mat"):
            import scipy.io
            scipy.io.savemat(path, {**data, **{k: np.array(v, dtype=object)
                                               for k, v in names.items()}})
        else:
            raise LinearizeError(f"--out {path}: the file must end in .npz or .mat")


# -- the Jacobians at a state ----------------------------------------------------------
class _Point:
    """Compiled evaluations of a model at states near one (work arrays, tangent)."""

    def __init__(self, model, state, inputs):
        self.model = model
        self.A = model.arrays
        self.W = model.new_work()
        self.T = tangent_data(model)
        self.values = np.array(inputs, dtype=float)
        self.u = model.hold_coefficients(self.values)
        self.state = np.array(state, dtype=float)
        self.phi = self.state[model.slice_phi]
        self.nq = self.A.n_q
        _, self.table = output_table(model)
        self.n_out = self.table.shape[0]

    def acceleration(self, q, v, u=None):
        evaluate(self.A, self.W, 0.0, q, v, self.u if u is None else u, self.phi, False)
        return self.W.acc.copy()

    def force(self, q):
        """The generalised force at rest (the residual of the static equilibrium)."""
        evaluate(self.A, self.W, 0.0, q, np.zeros_like(q), self.u, self.phi, False)
        return np.concatenate([self.W.force[:self.A.n_free].ravel(),
                               self.W.motor[:, ROTOR_TORQUE]])

    def tangent(self, q, v):
        K, C = np.zeros((self.nq, self.nq)), np.zeros((self.nq, self.nq))
        tangent_at(self.A, self.W, self.T, 0.0, q, v, self.u, self.phi, K, C, False)
        return K, C

    def effective_mass(self, q, v):
        """M + V C_I V^T on the free nodes' coordinates at (q, v), then the rotor inertias
        of the elastic joints on their motor angles."""
        nf = self.A.n_free
        Mn = self.model.mass_matrix[:nf][:, :nf].toarray()
        M = np.kron(Mn, np.eye(2))
        if self.A.iv_c.shape[0]:
            evaluate(self.A, self.W, 0.0, q, v, self.u, self.phi, False)
            V = self.W.iv[:, :nf, :].reshape(self.A.iv_c.shape[0], -1).T
            M = M + V @ self.A.iv_c @ V.T
        return scipy.linalg.block_diag(M, np.diag(self.A.e_par[:, E_J]))

    def inertial(self, q, v, a):
        out = np.zeros(self.nq)
        inertial_force(self.A, self.W, 0.0, q, v, self.u, self.phi, a, out)
        return out

    def outputs(self, q, v, u=None):
        y = self.state.copy()
        y[self.model.slice_q] = q
        y[self.model.slice_v] = v
        out = np.zeros(self.n_out)
        compute_outputs(self.A, self.W, y, 0.0, self.u if u is None else u, self.table, out)
        return out

    def power_rates(self, q, v):
        p_in, p_diss, _ = evaluate(self.A, self.W, 0.0, q, v, self.u, self.phi, False)
        return np.array([p_in, p_diss])


def _central(f, x, step):
    """Central differences of f (vector valued) over the entries of x: (len f, len x)."""
    if x.shape[0] == 0:
        return np.zeros((f(x).shape[0], 0))
    cols = []
    for i in range(x.shape[0]):
        e = np.zeros_like(x)
        e[i] = step[i] if np.ndim(step) else step
        cols.append((f(x + e) - f(x - e)) / (2 * e[i]))
    return np.array(cols).T


def jacobians(model, state, inputs, energies=False):
    """The Jacobians of the state derivatives and of the outputs at a state (laid out as
    Simulation.state: q, v, input work, dissipated energy, frame angles) with the inputs
    ``inputs`` (values in model.input_names order) held: (A, B, C, D) with the states
    q, v (model.analysis.states.state_names(model, energies)), all inputs and all outputs (the
    order of Simulation.output_names). With ``energies`` the input work and the
    dissipated energy are states too: A's last two rows are the gradients of the input
    and dissipated powers, and their columns (and C's) are those of their outputs."""
    p = _Point(model, state, inputs)
    nq = p.nq
    q0 = p.state[model.slice_q].copy()
    v0 = p.state[model.slice_v].copy()
    a0 = p.acceleration(q0, v0)
    K, C = p.tangent(q0, v0)
    moving = np.any(v0 != 0.0) or np.any(a0 != 0.0)
    if p.A.iv_c.shape[0] and moving:
        # the rotors' and bodies' inertial terms: zero at rest, differenced where not
        K -= _central(lambda q: p.inertial(q, v0, a0), q0, STEP_Q)
        C -= _central(lambda v: p.inertial(q0, v, a0), v0, STEP_V)
    M = p.effective_mass(q0, v0)
    A = np.zeros((2 * nq, 2 * nq))
    A[:nq, nq:] = np.eye(nq)
    A[nq:, :nq] = -np.linalg.solve(M, K)
    A[nq:, nq:] = -np.linalg.solve(M, C)
    steps = STEP_U * np.maximum(1.0, np.abs(p.values))
    B = np.zeros((2 * nq, p.values.shape[0]))
    B[nq:] = _central(lambda w: p.acceleration(q0, v0, model.hold_coefficients(w)),
                      p.values, steps)
    x0 = np.concatenate([q0, v0])
    Cy = _central(lambda x: p.outputs(x[:nq], x[nq:]), x0, STEP_Q)
    Dy = _central(lambda w: p.outputs(q0, v0, model.hold_coefficients(w)), p.values, steps)
    if energies:
        n = 2 * nq
        rates = _central(lambda x: p.power_rates(x[:nq], x[nq:]), x0, STEP_Q)
        A = np.block([[A, np.zeros((n, 2))], [rates, np.zeros((2, 2))]])
        B = np.vstack([B, _central(lambda w: _powers(p, q0, v0, model, w), p.values,
                                   steps)])
        names = [q.name for q in output_table(model)[0]]
        E = np.zeros((Cy.shape[0], 2))
        E[names.index("energy.input_work"), 0] = E[names.index("energy.dissipated"), 1] = 1
        Cy = np.hstack([Cy, E])
    return A, B, Cy, Dy


def _powers(p, q, v, model, values):
    u = model.hold_coefficients(values)
    p_in, p_diss, _ = evaluate(p.A, p.W, 0.0, q, v, u, p.phi, False)
    return np.array([p_in, p_diss])


# -- operating points ------------------------------------------------------------------
def static_equilibrium(model, inputs=None):
    """The state at rest where the held inputs and gravity balance the elastic forces:
    Newton's method on the static equations f(q) = 0 (the tangent K as its matrix,
    least-squares steps where a rigid-body mode makes it singular) from the initial
    configuration. Raises LinearizeError where there is none: a free network, hubs
    that turn, or a Newton iteration that does not converge (measured: 4 to 6
    iterations on the shipped scenes that have an equilibrium)."""
    A = model.arrays
    values = model.default_inputs() if inputs is None else np.array(inputs, dtype=float)
    name = model.scene.name
    if A.n_free == A.n_nodes:
        raise LinearizeError(
            f"scene {name!r} is a free network: no joint holds it to the ground, so it "
            f"has no static equilibrium to find (every rigid motion of it is one). Fix: "
            f"linearize it at a state of a run instead (--at T; T = 0: the initial state)")
    turning = [n for n, v in zip(model.input_names, values)
               if n.rsplit(".", 1)[-1] in ("rate", "acceleration") and v != 0.0]
    if turning:
        raise LinearizeError(
            f"no static equilibrium: the held inputs {', '.join(turning)} keep hubs "
            f"turning. Fix: hold them at 0, or linearize at a state of a run (--at T)")
    state = model.initial_state(values)
    p = _Point(model, state, values)
    q = state[model.slice_q].copy()
    tol = max(NEWTON_TOL * _force_scale(model, values), ROUNDOFF_FACTOR * _roundoff(model, q))
    f = p.force(q)
    for iteration in range(NEWTON_ITERATIONS):
        if np.abs(f).max() <= tol:
            state[model.slice_q] = q
            _follow_frames(p, q, state)
            return state
        K, _ = p.tangent(q, np.zeros_like(q))
        # full steps: one along a turning rigid-body mode is tangent to the circle the
        # nodes move on, so the bars stretch by its square and the residual jumps (1e7 N
        # on two_link_payload), and the next step pulls them back; halving the steps
        # until the residual falls instead creeps (hundreds of iterations)
        q = q + np.linalg.lstsq(K, f, rcond=1e-12)[0]
        _follow_frames(p, q, p.state)
        f = p.force(q)
        if not np.all(np.isfinite(f)):
            break
    held = [f"{n} = {v:g}" for n, v in zip(model.input_names, values) if v != 0.0]
    loads = ([f"the held inputs ({', '.join(held)})"] if held else []) + \
        (["gravity"] if A.gravity != 0.0 else [])
    residual = np.abs(f).max()
    raise LinearizeError(
        f"no static equilibrium of scene {name!r} was found from its initial "
        f"configuration: Newton's method ends at a residual force of {residual:.3g} N "
        f"(tolerance {tol:.3g} N, {ROUNDOFF_FACTOR:g} times the round-off of the element "
        f"forces or {NEWTON_TOL:g} of the force scale) after {iteration + 1} iterations. "
        f"Either under {' and '.join(loads) or 'its loads'} the network can move freely "
        f"(a rigid-body mode with no stiffness against them: then it has none), or the "
        f"initial configuration is too far from it for Newton's method. Fix: hold inputs "
        f"that the structure can balance, start nearer to the equilibrium (the joints' "
        f"angle0), or linearize at a state of a run (--at T)")


def _force_scale(model, values):
    """The model's force scale: its weight, its beams' EI / L^2, the held torques over the
    shortest beam and the held forces."""
    A = model.arrays
    weight = abs(A.gravity) * (float(np.sum(A.node_mass)) + float(np.sum(A.b_m)))
    bending = float(np.max(A.beam_EI / A.beam_L ** 2))
    held = float(np.max(np.abs(values) / np.min(A.beam_L), initial=0.0))
    return max(weight, bending, held)


def _roundoff(model, q):
    """The round-off of the residual force at positions q [N]: eps x the stiffest
    element's EA / e or EI / e^3 x the largest coordinate (or beam length)."""
    A = model.arrays
    stiffness = max(float(np.max(A.beam_EA / A.beam_e)),
                    float(np.max(A.beam_EI / A.beam_e ** 3)))
    extent = max(float(np.max(np.abs(q), initial=0.0)),
                 float(np.max(np.abs(A.x_fixed), initial=0.0)), float(np.max(A.beam_L)))
    return np.finfo(float).eps * stiffness * extent


def _follow_frames(p, q, state):
    """The frame angles of the state follow the chords of q continuously."""
    A = p.model.arrays
    evaluate(A, p.W, 0.0, q, np.zeros_like(q), p.u, p.phi, False)
    phi = state[p.model.slice_phi]
    for b in range(A.beam_e.shape[0]):
        i0, i1 = A.beam_nodes[A.beam_off[b]], A.beam_nodes[A.beam_off[b + 1] - 1]
        d = p.W.x[i1] - p.W.x[i0]
        a = math.atan2(d[1], d[0]) - phi[b]
        phi[b] += a - 2 * math.pi * math.floor(a / (2 * math.pi) + 0.5)


def run_to(model, t, signals=None):
    """(state, input values, time) of a run of the scene from its start to t (the
    initial state if t is the start time), with the input signals (None: at rest)."""
    from ..run.simulation import Simulation, simulate
    t0 = model.scene.experiment.start_time
    if t < t0:
        raise LinearizeError(f"--at {t:g} is before the scene's start_time {t0:g}. Fix: "
                             f"give a time at or after it")
    if t == t0:
        sim = Simulation(model)
        if signals is not None:
            sim.reset(signals.values_at(t0, sim.input_names), start_time=t0)
    else:
        _, _, sim = simulate(model, t, signals=signals)
    return sim.state.copy(), sim.inputs.copy(), sim.time


# -- the linear model ----------------------------------------------------------------------
def linearize(model, inputs=None, outputs=None, equilibrium=False, at=None, signals=None):
    """The linear model of an assembled model at an operating point: the static
    equilibrium under the held inputs (``equilibrium``, the inputs at rest or as
    ``signals`` give them at the start), or the state of a run to ``at`` (default: the
    start time, i.e. the initial state) with the input ``signals``
    (model.InputSignals). ``inputs`` and ``outputs`` select by name (default: all)."""
    all_outputs = [q.name for q in output_table(model)[0]]
    inputs = _select(inputs, model.input_names, "input")
    outputs = _select(outputs, all_outputs, "output")
    if equilibrium:
        if at is not None:
            raise LinearizeError("give either equilibrium or at, not both")
        t0 = model.scene.experiment.start_time
        values = model.default_inputs() if signals is None else \
            signals.values_at(t0, model.input_names)
        state, time = static_equilibrium(model, values), t0
    else:
        at = model.scene.experiment.start_time if at is None else at
        state, values, time = run_to(model, at, signals)
    A, B, C, D = jacobians(model, state, values)
    iu = [model.input_names.index(n) for n in inputs]
    iy = [all_outputs.index(n) for n in outputs]
    nq = model.arrays.n_q
    x0 = np.concatenate([state[model.slice_q], state[model.slice_v]])
    p = _Point(model, state, values)
    y0 = p.outputs(x0[:nq], x0[nq:])
    return LinearModel(A, B[:, iu], C[iy], D[iy][:, iu], state_names(model, energies=False),
                       inputs, outputs, x0, values[iu], y0[iy], time, p.W.x.copy())


def _signal_names(names):
    """The names with their dots as underscores (python-control's signal names); two
    names that become one are refused."""
    signals = [n.replace(".", "_") for n in names]
    if len(set(signals)) < len(signals):
        clash = sorted({n for n, s in zip(names, signals) if signals.count(s) > 1})
        raise LinearizeError(f"{', '.join(clash)}: these names become one python-control "
                             f"signal name when their dots become underscores. Fix: select "
                             f"one of them (inputs=, outputs=)")
    return signals


def _select(names, available, what):
    if names is None:
        return list(available)
    names = list(names)
    unknown = [n for n in names if n not in available]
    if unknown:
        raise LinearizeError(f"{', '.join(unknown)}: not {'an ' if len(unknown) == 1 else ''}"
                             f"{what}{'' if len(unknown) == 1 else 's'} of this model; its "
                             f"{what}s: {', '.join(available) or 'none'}")
    return names
