"""Elastic joints (model/physics/elastic_joints.py): the flexible-joint model of Spong, the
motor angle theta a generalized coordinate with the rotor inertia J on the diagonal,
geared N:1 to the link through a spring k on the link-side deflection theta / N - alpha.

The references, each independent of the code under test:

- the two-inertia system (a rigid link of inertia J_l about the joint): the deflection
  d = theta / N - alpha obeys d'' = theta'' / N - alpha'' = -k d / (N^2 J) - k d / J_l,
  so omega^2 = k (1 / (N^2 J) + 1 / J_l) (the rotor reflected to the link side, N^2 J);
  a held link (J_l -> infinity) leaves omega^2 = k / (N^2 J);
- a flexible link: the frequency equation of the beam pinned to the joint with the
  motor as a fifth unknown (support.frequencies.elastic_joint_frequencies);
- the energy balance;
- the rigid limit: as k grows theta -> N alpha, and the joint becomes a torque joint with
  the torque N tau and the reflected rotor inertia, which the motor joints model exactly
  (rotor_inertia J, gear_ratio N on a torque joint to the ground);
- central differences of the compiled force, for the analytic tangent;
- Model Exchange's derivatives against the motor equation written out by hand;
- for genalpha, whose Newton matrix condenses the motor coordinates out of the nodes'
  band: convergence to RK4 at a fine step, and the energy balance, both second order.

One scene (scenes/elastic_joint.toml and a stiff two-element variant of its link),
one measure (corotational): one compiled configuration (its rk4 and genalpha loops).
"""
import numpy as np
import pytest

import model
from support.frequencies import elastic_joint_frequencies
from support.models import from_dict, load
from model.analysis.exchange import ExchangeView
from model.physics.elastic_joints import ROTOR_TORQUE
from model.physics.kernels import evaluate
from model.physics.tangent import tangent_data, tangent_at
from model.run import state_format as sf

K, N, J = 500.0, 50.0, 2.0e-5        # the scene's spring [N m/rad], gear, rotor [kg m^2]
L, MASS, EI = 0.6, 0.6, 20.0          # its link [m, kg, N m^2]


def stiff_link(mass, **joint):
    """The scene's joint on a two-element link stiff enough to be rigid at the joint's
    frequency (its first bending frequency 800 times it: by the frequency equation, the
    link's bending lowers the joint's frequency by 6e-6 here, by 6e-4 at EI / 100)."""
    return from_dict({
        "name": "stiff_link", "gravity": 0.0, "solver": {"method": "rk4", "dt": 0.0},
        "beams": {"link": {"length": L, "mass": mass, "EI": 1e7 * mass, "EA": 1e7 * mass,
                           "elements": 2}},
        "joints": {"joint": {"type": "elastic", "parent": "ground", "at": [0.0, 0.0],
                             "child": "link.start", "angle0": 0.0, "stiffness": K,
                             "gear_ratio": N, "rotor_inertia": J, **joint}}})


def period(times, d):
    """Mean period of d(t) from its upward zero crossings (linear interpolation)."""
    up = np.flatnonzero((d[:-1] < 0.0) & (d[1:] >= 0.0))
    crossing = times[up] - d[up] * (times[up + 1] - times[up]) / (d[up + 1] - d[up])
    return (crossing[-1] - crossing[0]) / (len(crossing) - 1)


@pytest.mark.parametrize("mass", [1e3, MASS], ids=["held", "two_inertia"])
def test_motor_spring_frequency_is_the_two_inertia_formula(mass):
    """The spring deflected by 0.01 rad and let go: the deflection's period against
    omega^2 = k (1 / (N^2 J) + 1 / J_l), J_l = m L^2 / 3. A 1000 kg link is all but held
    (1 / J_l is 4e-4 of 1 / (N^2 J)); the 0.6 kg link adds 70 % to omega^2.
    Measured: 2e-7 and 3.5e-6 relative."""
    m = stiff_link(mass)
    sim = model.Simulation(m)
    q = sim.state[m.slice_q].copy()
    q[-1] += 0.01 * N
    sim.set_initial_state(q=q)
    omega = np.sqrt(K * (1.0 / (N * N * J) + 3.0 / (mass * L * L)))
    times = sim.time + np.arange(1, int(4.2 * 2 * np.pi / omega / 1e-4)) * 1e-4
    rows = np.empty((len(times), len(sim.output_names)))
    outcome, _ = sim.sample(times, rows)
    assert outcome.error is None
    o = sim.output_index
    d = rows[:, o["joint.motor.angle"]] / N - rows[:, o["joint.angle"]]
    assert np.max(np.abs(d)) == pytest.approx(0.01, rel=1e-3)
    assert period(times, d) == pytest.approx(2 * np.pi / omega, rel=2e-5)


def test_linearized_frequencies_match_the_frequency_equation():
    """The flexible link on the undamped joint: the motor's and the link's modes coupled
    (59.8, 251, 705 rad/s, where the held motor alone would be at 100 rad/s and the link
    pinned-free at 191); the rigid turn of the whole at 0. Measured at 6, 12, 24 elements:
    2.1e-5, 5.4e-7, 2.4e-8 (first), 2.2e-3, 5.1e-5, 1.3e-6 (second), 1.1e-2, 7.2e-4,
    1.7e-5 (third) relative: the fifth order of the corotational measure."""
    m = load("elastic_joint", **{"joint.damping": 0.0, "joint.friction_viscous": 0.0,
                                 "link.elements": 12})
    lm = model.linearize(m)
    assert lm.state_names[m.arrays.n_q - 1] == "joint.motor.angle"
    modes = lm.modes()
    assert modes[0].frequency_hz == 0.0
    omega = np.array([mode.frequency_hz for mode in modes[1:4]]) * 2 * np.pi
    reference = elastic_joint_frequencies(EI, MASS / L, L, K, N, J)
    assert np.all(np.abs(omega / reference - 1.0) < [2e-6, 2e-4, 2e-3])


def test_energy_balance_closes_with_damping_friction_and_the_motor_torque():
    """Torque on the rotor, the spring's damper and the motor's viscous and Coulomb
    friction: E - E0 - W + D stays at the integrator's error (measured 3e-12 of the work,
    RK4 at the automatic step), D only grows, and the rotor's energy is in E."""
    m = load("elastic_joint", **{"joint.damping": 0.5, "joint.friction_coulomb": 2e-3,
                                 "joint.friction_rate": 1.0})
    sim = model.Simulation(m)
    sim.set_input("joint.torque", 0.05)
    names = ("energy.total", "energy.input_work", "energy.dissipated", "energy.kinetic",
             "joint.motor.rate")
    rows = []
    for k in range(1, 201):
        sim.advance(k * 1e-3)
        rows.append([sim.output(n) for n in names])
    E, W, D, kinetic, rate = np.array(rows).T
    assert W[-1] > 0.5 and D[-1] > 1e-2 and np.all(np.diff(D) >= 0.0)
    assert np.max(np.abs(E - W + D)) < 1e-9 * W[-1]  # E0 = 0: at rest, relaxed
    rotor = 0.5 * J * rate ** 2  # in the kinetic energy, a good part of it
    assert np.all(rotor < kinetic) and np.max(rotor / kinetic) > 0.2


def test_stiff_spring_approaches_the_torque_joint_with_the_reflected_rotor():
    """theta -> N alpha as k grows: the link angle after 0.2 s of a motor torque tau
    against a torque joint driven by N tau with rotor_inertia J geared N:1 (its rotor's
    energy 1/2 J (N alpha')^2, the reflected N^2 J). The difference falls as 1 / k
    (measured: 1.40e-4, 1.47e-5, 1.47e-6 rad at k = 1e4, 1e5, 1e6 N m/rad, on 0.165 rad)."""
    tau = 0.02
    raw = {"name": "motor_link", "gravity": 0.0, "solver": {"method": "rk4", "dt": 0.0},
           "beams": {"link": {"length": L, "mass": MASS, "EI": EI, "EA": 2e6,
                              "elements": 6}},
           "joints": {"joint": {"type": "torque", "parent": "ground", "at": [0.0, 0.0],
                                "child": "link.start", "angle0": 0.0, "rotor_inertia": J,
                                "gear_ratio": N}}}

    def angle(m, torque):
        sim = model.Simulation(m)
        sim.set_input("joint.torque", torque)
        sim.advance(0.2)
        return sim.output("joint.angle")

    rigid = angle(from_dict(raw), N * tau)
    errors = [abs(angle(load("elastic_joint", **{"joint.stiffness": k, "joint.damping": 0.0,
                                                 "joint.friction_viscous": 0.0}), tau) - rigid)
              for k in (1e4, 1e5)]
    assert rigid > 0.1
    assert errors[1] < 2e-4 * rigid
    assert errors[1] == pytest.approx(errors[0] / 10, rel=0.2)


def test_analytic_tangent_matches_central_differences():
    """K = -df/dq and C = -df/dqdot over the nodes and the motor angle, at a bent, moving
    state with the spring deflected, its damper and the motor's friction acting (f: the
    nodes' forces, then the torque on the rotor). Tolerance 1e-7 of the largest entry
    (the axial ones), and for the motor's rows and columns 1e-7 of theirs (their entries
    are 1e-6 of the axial ones). The differences step 1e-7 m and 1e-5 m/s on the nodes,
    1e-3 rad and rad/s on the motor: the force is linear in the motor angle, and a
    smaller step leaves the axial forces' round-off (1e-6 of the motor's column at 1e-7
    rad)."""
    m = load("elastic_joint", **{"joint.damping": 0.5, "joint.friction_viscous": 1e-3,
                                 "joint.friction_coulomb": 2e-3, "joint.friction_rate": 5.0,
                                 "link.damping": 1e-3})
    sim = model.Simulation(m)
    A, W = m.arrays, sim.work
    nq, mo = A.n_q, A.n_q - 1
    rng = np.random.default_rng(3)
    q = sim.state[m.slice_q] + 4e-3 * rng.standard_normal(nq)
    q[mo] = 0.4 * N
    v = 0.3 * rng.standard_normal(nq)
    v[mo] = 3.0
    u, phi = sim.u, sim.state[m.slice_phi].copy()

    def force(q, v):
        evaluate(A, W, 0.0, q, v, u, phi, False)
        return np.concatenate([W.force[:A.n_free].ravel(), W.motor[:, ROTOR_TORQUE]])

    Kc, Cc = np.zeros((nq, nq)), np.zeros((nq, nq))
    tangent_at(A, W, tangent_data(m), 0.0, q, v, u, phi, Kc, Cc, False)
    Kd, Cd = np.zeros((nq, nq)), np.zeros((nq, nq))
    for i in range(nq):
        for D, h, at in ((Kd, 1e-7, lambda e: (q + e, v)), (Cd, 1e-5, lambda e: (q, v + e))):
            e = np.zeros(nq)
            e[i] = 1e-3 if i == mo else h
            D[:, i] = -(force(*at(e)) - force(*at(-e))) / (2 * e[i])
    for analytic, differenced in ((Kc, Kd), (Cc, Cd)):
        scale = np.max(np.abs(differenced))
        assert np.max(np.abs(analytic - differenced)) < 1e-7 * scale
        motor = np.concatenate([analytic[mo], analytic[:, mo]])
        reference = np.concatenate([differenced[mo], differenced[:, mo]])
        assert np.max(np.abs(reference)) > 0.0
        assert np.max(np.abs(motor - reference)) < 1e-7 * np.max(np.abs(reference))


def test_saved_state_restores_the_motor_and_continues_bit_identically():
    m = load("elastic_joint")
    sim = model.Simulation(m)
    sim.set_input("joint.torque", 0.05)
    for k in range(1, 21):
        sim.advance(k * 1e-3)
    digest = b"\x11" * 32
    data = sf.encode(sim.get_state(), digest)
    motor = sim.output("joint.motor.angle"), sim.output("joint.motor.rate")
    reference = []
    for k in range(21, 41):
        sim.advance(k * 1e-3)
        reference.append(sim.outputs.copy())
    sim.set_state(sf.decode(data, digest))
    assert (sim.output("joint.motor.angle"), sim.output("joint.motor.rate")) == motor
    assert motor[1] > 1.0
    again = []
    for k in range(21, 41):
        sim.advance(k * 1e-3)
        again.append(sim.outputs.copy())
    assert np.array_equal(reference, again)


def test_model_exchange_derivatives_of_the_motor_states():
    """At states with the straight link at its angle0 (alpha = 0 at rest), the motor at
    theta, theta': der(theta) = theta' and J der(theta') = tau - (k (theta / N) + c
    theta' / N) / N - f_v theta' - f_c tanh(theta' / f_r), the spring torque an output."""
    c, fv, fc, fr = 0.2, 1e-5, 1e-3, 0.01
    m = load("elastic_joint", **{"joint.friction_coulomb": fc})
    sim = model.Simulation(m)
    sim.set_input("joint.torque", 0.03)
    states, derivatives, time = sim.continuous_states.copy(), np.zeros(sim.n_continuous), \
        np.zeros(1)
    view = ExchangeView(sim, states, derivatives, time)
    nq = m.arrays.n_q
    assert view.state_names[nq - 1] == "joint.motor.angle"
    assert view.state_names[2 * nq - 1] == "joint.motor.rate"
    theta, rate = 0.3, 2.0
    states[nq - 1], states[2 * nq - 1] = theta, rate
    assert view.derivatives() is None and view.outputs() is None
    spring = K * theta / N + c * rate / N
    expected = (0.03 - spring / N - fv * rate - fc * np.tanh(rate / fr)) / J
    assert derivatives[nq - 1] == rate
    assert derivatives[2 * nq - 1] == pytest.approx(expected, rel=1e-12)
    assert sim.output("joint.spring.torque") == pytest.approx(spring, rel=1e-12)
    # the link feels the spring: its nodes accelerate, the power of the input is tau theta'
    assert np.max(np.abs(derivatives[nq:2 * nq - 1])) > 0.0
    assert derivatives[2 * nq] == pytest.approx(0.03 * rate, rel=1e-12)


def stiff_link_under_torque(method, dt, **options):
    """The stiff link at rest, a motor torque of 0.05 N m for 0.1 s: (motor angle, motor
    rate, link rate), the simulation."""
    sim = model.Simulation(stiff_link(MASS, damping=0.2, friction_viscous=1e-5),
                           method=method, dt=dt, **options)
    sim.set_input("joint.torque", 0.05)
    sim.advance(0.1)
    return np.array([sim.output(n) for n in ("joint.motor.angle", "joint.motor.rate",
                                             "joint.rate")]), sim


def test_genalpha_converges_at_second_order_in_few_newton_iterations():
    """genalpha (the motor coordinates condensed out of its banded Newton matrix) against
    RK4 at its automatic step (2.1e-5 s; dopri5 at rtol 1e-11 agrees with it to 1e-11
    relative on these three, measured): the errors of the motor angle, the motor rate and
    the link's rate fall by 3.3 to 6.8 per halving of the step (measured; second order
    gives 4) to 7e-6, 8e-5 and 6e-5 of their values at 0.25 ms (omega h = 0.03 for the
    joint's 130 rad/s). Newton: 2.0 to 2.1 iterations per step and at most 3 Jacobians
    (measured) while the spring's deflection swings through its whole range."""
    reference = stiff_link_under_torque("rk4", 0.0)[0]
    errors = []
    for dt in (1e-3, 5e-4, 2.5e-4):
        values, sim = stiff_link_under_torque("genalpha", dt, rho_inf=0.8)
        errors.append(np.abs(values / reference - 1.0))
        g = sim.integrator
        assert g.steps_taken == round(0.1 / dt)
        assert g.newton_iterations < 2.3 * g.steps_taken and g.jacobian_builds <= 5
    errors = np.array(errors)
    assert np.all(errors[:-1] / errors[1:] > 2.8)  # first order would give 2
    assert np.all(errors[-1] < [2e-5, 2e-4, 2e-4])


def test_genalpha_energy_balance_closes_at_second_order():
    """The scene's flexible link with damping, Coulomb friction and the motor torque of
    the balance test above, 0.2 s at rho_inf = 1 (no numerical damping, so E - E0 - W + D
    is the integrator's error alone): at most 1.6e-5, 3.3e-6, 7.4e-7 of the work at 1,
    0.5, 0.25 ms (measured): second order, as the trapezoid of the powers."""
    worst = []
    for dt in (1e-3, 5e-4, 2.5e-4):
        m = load("elastic_joint", **{"joint.damping": 0.5, "joint.friction_coulomb": 2e-3,
                                     "joint.friction_rate": 1.0})
        sim = model.Simulation(m, method="genalpha", dt=dt, rho_inf=1.0)
        sim.set_input("joint.torque", 0.05)
        balance = []
        for k in range(1, 201):
            sim.advance(k * 1e-3)
            balance.append(sim.energy_balance())
        work = sim.output("energy.input_work")
        assert work > 0.5 and sim.output("energy.dissipated") > 1e-2
        worst.append(np.max(np.abs(balance)) / work)
    assert worst[0] < 3e-5
    assert worst[1] < worst[0] / 3.5 and worst[2] < worst[1] / 3.5


@pytest.mark.parametrize("dt, iterations", [(1e-3, 2.5), (4e-3, 4.5)])
def test_genalpha_takes_a_stiff_gear_in_few_newton_iterations(dt, iterations):
    """k = 1e6 N m/rad: the motor's mode at 4.5e3 rad/s, 4.5 and 18 radians per step at 1
    and 4 ms, which genalpha damps. Newton: 2.1 and 3.7 iterations per step (measured);
    with the motor's column of the Newton matrix left out (its diagonal alone), it takes
    more than 15 at either step and fails (measured: the condensation is what converges).
    The motor locks to the link, theta / N - alpha = tau_s / k."""
    sim = model.Simulation(stiff_link(MASS, stiffness=1e6, damping=0.2, friction_viscous=1e-5),
                           method="genalpha", dt=dt, rho_inf=0.8)
    sim.set_input("joint.torque", 0.05)
    sim.advance(0.1)
    g = sim.integrator
    assert g.newton_iterations < iterations * g.steps_taken
    alpha = sim.output("joint.angle")
    assert alpha > 0.1
    assert abs(sim.output("joint.motor.angle") / N - alpha) < 1e-4 * alpha
