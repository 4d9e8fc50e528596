"""Linear models (model.linearize, python -m model linearize), each against something
independent: Euler-Bernoulli frequencies, the hub-beam and tip-mass frequency
equations, the rigid pendulum, a one-degree-of-freedom damper, the generalised
eigenproblem of a differenced stiffness, and the nonlinear simulation.

Measured (python tests/test_linearize.py prints them), default discretisation, first
three bending frequencies' relative errors against Euler-Bernoulli:
clamped-free 1.6e-7, 1.3e-5, 1.8e-4 at 16 elements (4.0e-6, 5.8e-4, 5.3e-3 at 8);
pinned-free 5.8e-6, 1.1e-4, 7.0e-4 at 16 elements.
"""
import math
import tomllib

import numpy as np
import pytest
import scipy.linalg
import scipy.signal

import model
from support.models import SCENES, Probe, from_dict, load
from flexbeam_tools.cli import main
from model.analysis.linear import jacobians, static_equilibrium
from model.analysis.states import state_names
from support.frequencies import (beam_on_ground, cantilever_frequencies, hub_beam_frequencies,
                                  theory)


def flexible(lm, count=3):
    """The lowest non-rigid natural frequencies [rad/s]."""
    return np.array([2 * math.pi * m.frequency_hz for m in lm.modes()
                     if m.frequency_hz > 0][:count])


@pytest.mark.parametrize("kind, tol", [("clamp", 2e-4), ("free", 1e-3)])
@pytest.mark.slow
def test_beam_frequencies_match_euler_bernoulli(kind, tol):
    """16 elements: the convergence tests/test_frequencies.py shows (measured above)."""
    lm = model.linearize(beam_on_ground(kind, 16), equilibrium=True)
    err = flexible(lm) / theory(kind) - 1
    assert np.all(np.abs(err) < tol), err
    # the motion is undamped: the damping ratios vanish to round-off
    assert max(abs(m.damping_ratio) for m in lm.modes(4)) < 1e-9


def test_hub_beam_and_tip_mass_frequency_equations():
    """A beam clamped to a free hub (a rotor of 0.025 kg m^2 geared 2:1), and a cantilever
    with a tip body of 0.5 kg and 0.01 kg m^2 (its mass and rotary inertia on the
    low-rank mass terms): measured 2.8e-7, 1.4e-5, 1.9e-4 and 1.6e-8, 1.8e-6, 1.2e-5."""
    hub = {"name": "hub_beam", "gravity": 0.0,
           "beams": {"link": {"length": 1.0, "mass": 1.0, "EI": 50.0, "EA": 1e5,
                              "elements": 16}},
           "joints": {"hub": {"type": "torque", "at": [0.0, 0.0], "child": "link.start",
                              "angle0": 0.0, "rotor_inertia": 0.025, "gear_ratio": 2.0}}}
    lm = model.linearize(from_dict(hub), equilibrium=True)
    np.testing.assert_allclose(flexible(lm), hub_beam_frequencies(50.0, 1.0, 1.0, 0.1),
                               rtol=1e-3)
    scene = tomllib.loads((SCENES / "cantilever.toml").read_text())
    scene["bodies"] = {"tip": {"attach": "beam1.end", "mass": 0.5, "inertia": 0.01}}
    m = from_dict(scene, gravity=0.0, **{"beam1.elements": 16})
    lm = model.linearize(m, equilibrium=True)
    np.testing.assert_allclose(flexible(lm), cantilever_frequencies(50.0, 1.0, 1.0, 0.5, 0.01),
                               rtol=1e-3)


def test_hanging_pendulum_is_the_rigid_pendulum():
    """A stiff link pinned at its top, started 20 deg off the vertical: the equilibrium
    is straight down, and its slowest mode sqrt(g / l_eq), l_eq = 2 L / 3 (the bending
    and axial modes are 400 times faster: measured 8.5e-7 below)."""
    raw = {"name": "pendulum", "gravity": 9.81,
           "beams": {"link": {"length": 1.0, "mass": 1.0, "EI": 1e4, "EA": 1e7,
                              "elements": 4}},
           "joints": {"pin": {"type": "free", "at": [0.0, 0.0], "child": "link.start",
                              "reference_deg": -90.0, "angle0_deg": 20.0}}}
    m = from_dict(raw)
    lm = model.linearize(m, equilibrium=True, outputs=["link.tip.x", "link.tip.y"])
    assert lm.y0 == pytest.approx([0.0, -1.0], abs=1e-6)  # hanging, stretched by its weight
    omega = flexible(lm, 1)[0]
    assert omega == pytest.approx(math.sqrt(9.81 / (2.0 / 3.0)), rel=1e-4)


def test_spring_joint_damping_ratio_is_the_one_dof_closed_form():
    """A stiff link on a spring and damper to the ground, no gravity: J theta'' + c theta'
    + k theta = 0 with J = m L^2 / 3: omega_n = sqrt(k / J), zeta = c / (2 sqrt(k J))
    (measured 1.1e-5 and 3.4e-5 below: the link's flexibility)."""
    k, c = 10.0, 0.5
    raw = {"name": "sprung", "gravity": 0.0,
           "beams": {"link": {"length": 1.0, "mass": 1.0, "EI": 1e5, "EA": 1e8,
                              "elements": 4}},
           "joints": {"s": {"type": "spring", "at": [0.0, 0.0], "child": "link.start",
                            "angle0": 0.3, "stiffness": k, "damping": c}}}
    lm = model.linearize(from_dict(raw), equilibrium=True)
    mode = [m for m in lm.modes() if m.frequency_hz > 0][0]
    J = 1.0 / 3.0
    assert 2 * math.pi * mode.frequency_hz == pytest.approx(math.sqrt(k / J), rel=1e-4)
    assert mode.damping_ratio == pytest.approx(c / (2 * math.sqrt(k * J)), rel=1e-4)


def test_spectrum_is_the_generalised_eigenproblem_of_k_and_m():
    """two_link hanging at rest (undamped): A's eigenvalues are +-i omega with omega^2 the
    eigenvalues of (K, M), K here the central-difference stiffness of the compiled force
    (tests/support/models.py Probe): all 16 frequencies, from the pendulum's to the axial
    (measured within 3e-9)."""
    m = load("two_link")
    state = static_equilibrium(m)
    lm = model.linearize(m, equilibrium=True)
    p = Probe(m)
    p.phi = state[m.slice_phi].copy()
    w2 = scipy.linalg.eigh(p.stiffness(state[m.slice_q]), p.mass(), eigvals_only=True)
    reference = np.sqrt(w2)
    lam = np.linalg.eigvals(lm.A)
    assert np.abs(lam.real).max() < 1e-9 * np.abs(lam).max()
    omega = np.sort(np.abs(lam.imag))[::2]
    np.testing.assert_allclose(omega, reference, rtol=1e-6)


def test_linear_response_to_a_small_torque_step_is_the_nonlinear_one():
    """two_link_torque hanging at rest, joint1.torque stepped by 1e-3 of the scene's
    torque scale (its weight's largest moment about the pin, g sum m_i |x_i| with the arm
    held out horizontally, 98 N m): the tip's linear response against the nonlinear
    simulation (RK4 at 5e-5 s) over 0.5 s, relative to each output's largest change:
    measured 1.7e-6 to 8.7e-6 for the tips' X and the joint angles (the neglected terms
    are of second order in the 2e-3 rad swing), 5.2e-4 for beam2's flexural tip
    displacement (2e-5 m: RK4's error on the vibration the step excites)."""
    m = load("two_link_torque")
    state = static_equilibrium(m)
    scale = 9.81 * (5.0 * 0.5 + 5.0 * 1.5)
    torque = 1e-3 * scale
    # first-order responses (hanging, the tips' heights change by the square of the swing)
    outputs = ["beam2.tip.x", "beam1.tip.x", "joint1.angle", "joint2.angle",
               "beam2.flex.displacement"]
    lm = model.linearize(m, equilibrium=True, inputs=["joint1.torque"], outputs=outputs)
    t = np.arange(0.0, 0.5 + 1e-9, 1e-3)
    _, y_lin, _ = scipy.signal.lsim(lm.to_statespace(), np.full_like(t, torque), t)
    sim = model.Simulation(m, method="rk4", dt=5e-5)
    sim.set_initial_state(q=state[m.slice_q], v=np.zeros_like(state[m.slice_v]))
    sim.set_input("joint1.torque", torque)
    rows = []
    for tk in t[1:]:
        sim.advance(tk)
        rows.append([sim.output(n) for n in outputs])
    y_nl = np.vstack([lm.y0, rows]) - lm.y0
    swing = np.abs(y_nl).max(axis=0)
    error = np.abs(y_lin - y_nl).max(axis=0) / swing
    assert np.all(swing[:2] > 3e-4)  # m: it did swing
    assert np.all(error < 1e-3), dict(zip(outputs, error))


def test_equilibrium_is_refused_where_there_is_none():
    with pytest.raises(model.LinearizeError, match="free network.*--at T"):
        model.linearize(load("free_network"), equilibrium=True)
    m = load("single_link")
    values = m.default_inputs()
    values[m.input_names.index("hub.torque")] = 0.1
    with pytest.raises(model.LinearizeError,
                       match=r"no static equilibrium.*hub.torque = 0.1.*move freely"):
        static_equilibrium(m, values)
    spin = load("spin_up")
    values = spin.default_inputs()
    values[spin.input_names.index("joint1.rate")] = 1.0
    with pytest.raises(model.LinearizeError, match="joint1.rate keep hubs turning"):
        static_equilibrium(spin, values)


def test_moving_operating_point_with_rotors_and_a_body():
    """two_link_payload at t = 0.3 s of its swing (rotors, friction, payload, moving):
    A's lower blocks are the derivatives of the compiled accelerations (central
    differences of the whole evaluation, inertia included), to 1e-6 of their scale
    (measured 4.6e-11 for d/dq, 2.9e-8 for d/dv: the differences' own noise)."""
    m = load("two_link_payload")
    lm = model.linearize(m, at=0.3)
    nq = lm.A.shape[0] // 2
    assert np.abs(lm.x0[nq:]).max() > 0.1  # moving
    p = Probe(m)
    _, _, run = model.simulate(m, 0.3)  # the run linearize made
    p.phi = run.state[m.slice_phi].copy()
    q, v = run.state[m.slice_q], run.state[m.slice_v]
    for block, x, h in ((slice(0, nq), q, 1e-6), (slice(nq, 2 * nq), v, 1e-6)):
        D = np.empty((nq, nq))
        for i in range(nq):
            e = np.zeros(nq)
            e[i] = h
            if block.start == 0:
                D[:, i] = (p.acceleration(q + e, v) - p.acceleration(q - e, v)) / (2 * h)
            else:
                D[:, i] = (p.acceleration(q, v + e) - p.acceleration(q, v - e)) / (2 * h)
        err = np.abs(lm.A[nq:, block] - D).max() / np.abs(D).max()
        assert err < 1e-6, err


def test_energy_states_for_model_exchange():
    """jacobians(energies=True): the input work and dissipated energy as two more states,
    whose rates are the powers (their gradients: central differences) and which the
    energy outputs read; the rest as linearize has it."""
    m = load("two_link_payload")
    state = static_equilibrium(m)
    values = m.default_inputs()
    A, B, C, D = jacobians(m, state, values)
    Ae, Be, Ce, De = jacobians(m, state, values, energies=True)
    n = A.shape[0]
    assert Ae.shape == (n + 2, n + 2) and len(state_names(m)) == n + 2
    assert np.array_equal(Ae[:n, :n], A) and np.all(Ae[:, n:] == 0)
    # input power tau . rate: at rest its derivative with respect to a torque is zero,
    # with respect to the joint rates the torque (zero here too); dissipation is quadratic
    assert np.allclose(Ae[n:], 0.0, atol=1e-9) and np.allclose(Be[n:], 0.0, atol=1e-9)
    names = model.Simulation(m).output_names
    assert Ce[names.index("energy.input_work"), n] == 1.0
    assert np.array_equal(Ce[:, :n], C) and np.array_equal(De, D)


@pytest.mark.slow
def test_command_line(tmp_path, capsys):
    out, modes, bode = tmp_path / "lm.npz", tmp_path / "modes.png", tmp_path / "bode.png"
    assert main(["linearize", str(SCENES / "single_link.toml"), "--equilibrium",
                 "--inputs", "hub.torque", "--outputs", "link.tip.y,link.flex.displacement",
                 "--modes", "3", "--out", str(out), "--plot-modes", str(modes),
                 "--bode", str(bode), "--pair", "hub.torque:link.tip.y",
                 "--set", "link.elements=6"]) == 0
    text = capsys.readouterr().out
    assert "linear model at the static equilibrium: 24 states, 1 input, 2 outputs" in text
    assert "rigid-body mode" in text and "link.node" in text
    data = np.load(out)
    assert data["A"].shape == (24, 24) and data["B"].shape == (24, 1)
    assert list(data["input_names"]) == ["hub.torque"]
    assert all(n.startswith("link.node") for n in data["state_names"])
    assert np.count_nonzero(data["frequency_hz"] > 0) >= 10  # and the rigid rotation
    assert modes.stat().st_size > 0 and bode.stat().st_size > 0
    mat = tmp_path / "lm.mat"
    assert main(["linearize", str(SCENES / "single_link.toml"), "--out", str(mat)]) == 0
    import scipy.io
    assert scipy.io.loadmat(mat)["A"].shape == (32, 32)
    for argv, message in (
            (["--equilibrium"], "free network"),
            (["--inputs", "nothing"], "nothing: not an input of this model"),
            (["--bode", str(bode)], "free_network has no inputs, so no frequency response"),
            (["--out", str(tmp_path / "a.txt")], "must end in .npz or .mat")):
        with pytest.raises(SystemExit, match=message):
            main(["linearize", str(SCENES / "free_network.toml"), *argv])


@pytest.mark.parametrize("EA, elements", [(2.5e8, 32), (2.5e7, 128)])
def test_equilibrium_of_stiff_and_fine_models_is_found_to_its_round_off(EA, elements):
    """The residual force cannot fall below its round-off, eps x EA / e x the coordinates
    (3e-6 N at EA = 2.5e8 N, 32 elements): an absolute 1e-6 N refused these, saying the
    network moves freely under gravity. The equilibrium found is the hanging one."""
    m = load("two_link", **{"beam1.EA": EA, "beam2.EA": EA, "beam1.elements": elements,
                            "beam2.elements": elements})
    state = static_equilibrium(m)
    q = state[m.slice_q].reshape(-1, 2)
    # hanging straight down under gravity: every free node below the pin on the vertical,
    # as far as the residual's round-off (2e-5 N at 128 elements) over the pendulum's
    # stiffness (m g / L, 49 N/m) allows: measured 5.1e-8 m
    assert np.max(np.abs(q[:, 0])) < 1e-6
    lm = model.linearize(m, equilibrium=True)
    # the double pendulum's two swinging modes (0.4265, 1.1437 Hz on two_link as shipped)
    assert [mode.frequency_hz for mode in lm.modes(2)] == pytest.approx([0.4265, 1.1437],
                                                                       rel=1e-3)


@pytest.mark.parametrize("bending", ["five_point", "corotational"])
def test_a_free_hub_is_one_rigid_mode_whatever_its_round_off(bending):
    """single_link's hub turns freely: one mode of 0 Hz, then the link's bending modes
    (10.207, 29.457 Hz). Its double zero eigenvalue is a complex pair +-4.8e-6 j under
    five_point and a real pair +-2.5e-5 under corotational: one mode either way."""
    m = load("single_link", bending=bending)
    lm = model.linearize(m, inputs=["hub.torque"], outputs=["link.tip.y"], equilibrium=True)
    frequencies = [mode.frequency_hz for mode in lm.modes(3)]
    assert frequencies == pytest.approx([0.0, 10.207, 29.457], abs=1e-3)


if __name__ == "__main__":
    for kind in ("clamp", "free"):
        for n in (8, 16, 32):
            lm = model.linearize(beam_on_ground(kind, n), equilibrium=True)
            print(kind, n, "elements: relative errors", flexible(lm) / theory(kind) - 1)
