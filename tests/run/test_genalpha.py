"""The implicit generalized-alpha integrator (``solver.method = "genalpha"``).

Measured on two_link (python tests/test_genalpha.py prints the figures), 16 elements
per beam unless stated, where RK4's stability limit is 6.43e-5 s:

- order: with light Rayleigh damping (1e-4 s, which makes the reference smooth) the
  tip error against RK4 at 5e-6 s is 9.7e-5, 3.0e-5, 7.9e-6 m at 40x, 20x, 10x the
  RK4 limit (order 1.7, then 1.95: second order, the coarsest step pre-asymptotic).
  Undamped, the tip carries vibrations of the
  highest modes that the initial release excites and a step 10x above the explicit
  limit cannot follow (omega h >> 1); there the error falls only ~2x per halving
  down to 1e-4 s (1.6e-4, 8.1e-5, 3.7e-5 m at 1e-3, 5e-4, 2.5e-4 s).
- energy over 2 s at 10x the RK4 limit: rho_inf = 1 keeps |E - E0| within 6.6e-6 of
  the swing energy (0.8357 J, docs/method.md §15); rho_inf = 0.5 dissipates 9.2e-4 of it, much
  of it in the first 0.1 s (the unresolved high modes the release excites).
- Newton: 2.0-3.0 iterations per step and as many force evaluations (the Jacobians
  are analytic: no evaluations of their own), 40-100 rebuilds per simulated second.
- EA = 1e9 (EA/EI = 1e6, 4 elements): stable and physical at 1e-3 s, 65x the RK4 limit.
"""
import pickle

import numpy as np
import pytest

import model
from support.models import Probe, load
from model.physics.banded import band_times, band_times_2, ldl_factor, ldl_solve
from model.run.integrators import RK4
from model.run.integrators.genalpha import GF_JAC, NEWTON_FAILED, coefficients
from model.run.segment import C_OPEN, C_SEG_EVALS, R_END, R_START, R_TIME
from model.run.stability import omega_max
from model.physics.tangent import tangent_at

SWING = 0.8357  # J: two_link's swing energy, the scale of its energy errors (docs/method.md §15)
MESH16 = {"beam1.elements": 16, "beam2.elements": 16}
TIP = ("beam2.tip.x", "beam2.tip.y")


def rk4_limit(m):
    """RK4's undamped stability limit of model m at its initial state."""
    sim = model.Simulation(m, method="rk4", dt=1e-5)
    return RK4.stability_bound / omega_max(m, sim.work, sim.state)


def run(m, method, dt, times, **options):
    """Outputs at ``times`` (one segment between consecutive times) and the simulation."""
    sim = model.Simulation(m, method=method, dt=dt, **options)
    rows = [sim.outputs.copy()]
    for t in times[1:]:
        sim.advance(t)
        rows.append(sim.outputs.copy())
    return np.array(rows), sim


def tip(rows, sim):
    return rows[:, [sim.output_index[n] for n in TIP]]


def energy(rows, sim):
    return rows[:, sim.output_index["energy.total"]]


# -- building blocks ---------------------------------------------------------------
def test_banded_ldl_matches_dense():
    rng = np.random.default_rng(3)
    for n, kb in ((40, 11), (16, 15), (7, 3), (1, 0)):
        S = np.zeros((n, n))
        for i in range(n):
            for j in range(max(0, i - kb), i + 1):
                S[i, j] = S[j, i] = rng.standard_normal()
        S += 2 * kb * np.eye(n)
        S[n // 2, n // 2] *= -1  # indefinite: LDL^T takes negative pivots
        R = np.zeros((n, kb + 1))
        for i in range(n):
            for k in range(min(i, kb) + 1):
                R[i, k] = S[i, i - k]
        x = rng.standard_normal(n)
        b = np.zeros(n)
        band_times(R, x, b, n)
        assert np.allclose(b, S @ x, rtol=0, atol=1e-12 * np.abs(S).max())
        xy = rng.standard_normal(2 * n)
        b2 = np.zeros(2 * n)
        band_times_2(R, xy, b2, n)  # S applied to x and y of interleaved pairs
        assert np.allclose(b2, np.kron(S, np.eye(2)) @ xy, rtol=0,
                           atol=1e-12 * np.abs(S).max())
        d = np.zeros(n)
        assert ldl_factor(R, d, np.zeros(kb + 1), n)
        ldl_solve(R, d, b, n)
        assert np.allclose(b, x, rtol=0, atol=1e-10)
    singular = np.zeros((3, 2))
    singular[:, 0] = (1.0, 0.0, 1.0)  # diag(1, 0, 1)
    assert not ldl_factor(singular, np.zeros(3), np.zeros(2), 3)


@pytest.mark.parametrize("rho", [0.0, 0.5, 0.8, 1.0])
def test_spectral_radius_is_rho_inf(rho):
    """Amplification matrix of one step on qdd = -w^2 q: spectral radius rho_inf as
    w h -> infinity, 1 - O((w h)^3) for resolved frequencies."""
    am, af, beta, gamma = coefficients(rho)
    c = (1 - af) / (1 - am)

    def radius(wh):
        w2 = wh * wh  # h = 1
        cols = []
        for q, v, a in np.eye(3):
            qdd = -w2 * q
            ast = (af * qdd - am * a) / (1 - am)
            qp = q + v + (0.5 - beta) * a + beta * ast
            x = -w2 * qp / (1 + w2 * beta * c)
            a1 = ast + c * x
            cols.append((qp + beta * c * x, v + (1 - gamma) * a + gamma * a1, a1))
        return max(abs(np.linalg.eigvals(np.array(cols).T)))

    assert abs(radius(1e6) - rho) < 1e-3  # approached as 1 / (w h)
    assert 1 - 1e-3 < radius(0.1) <= 1 + 1e-12
    assert radius(1.0) <= 1 + 1e-12


def test_iteration_matrix_is_the_band_of_the_tangent():
    """The K of S is the band (half bandwidth 11 with five-point stencils, whatever the
    mesh) of the stiffness -df/dq at the state where it was built: it equals the dense
    central-difference stiffness there, and what it leaves out (the chord-frame
    couplings of a beam's far nodes) is below 1e-6 of the largest entry."""
    m = load("two_link", **MESH16)
    rows, sim = run(m, "genalpha", 1e-3, np.linspace(0, 0.3, 4), rho_inf=0.8)
    g = sim.integrator
    assert g.bandwidth == 11
    m32 = load("two_link", **{"beam1.elements": 32, "beam2.elements": 32})
    assert model.Simulation(m32, method="genalpha", dt=1e-3).integrator.bandwidth == 11
    G = g._G
    p = Probe(m)
    p.phi = sim.state[m.slice_phi].copy()
    q = sim.state[m.slice_q].copy()
    K = p.stiffness(q)
    nq = K.shape[0]
    Kband, Cband = np.zeros_like(G.Kb), np.zeros_like(G.Cb)
    tangent_at(m.arrays, p.work, G.tangent, 0.0, q, np.zeros(nq), p.u, p.phi, Kband,
               Cband, True)
    Kb = np.zeros_like(K)
    for i in range(nq):
        for k in range(min(i, g.bandwidth) + 1):
            Kb[i, i - k] = Kb[i - k, i] = Kband[i, k]
    pattern = np.abs(np.subtract.outer(np.arange(nq), np.arange(nq))) <= g.bandwidth
    scale = np.abs(K).max()
    assert np.abs(K - Kb)[pattern].max() < 1e-7 * scale
    assert np.abs(K[~pattern]).max() < 1e-6 * scale


# -- accuracy ------------------------------------------------------------------------
@pytest.mark.slow
def test_second_order_at_10x_and_more_the_rk4_limit():
    """Damped two_link (beam damping 1e-4 s: the reference's high modes decay, so what
    is left is the smooth motion an implicit step must follow): genalpha at 40x, 20x and
    10x RK4's (undamped) limit converges to RK4 at 5e-6 s at second order."""
    damped = dict(MESH16, **{"beam1.damping": 1e-4, "beam2.damping": 1e-4})
    m = load("two_link", **damped)
    base = 10 * rk4_limit(load("two_link", **MESH16))
    times = 4 * base * np.arange(101)  # 0.26 s, sampled every 40 limits
    ref, rsim = run(m, "rk4", 5e-6, times)
    errors = []
    for factor in (4, 2, 1):
        rows, sim = run(m, "genalpha", factor * base, times, rho_inf=0.8)
        errors.append(np.max(np.linalg.norm(tip(rows, sim) - tip(ref, rsim), axis=1)))
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert errors[-1] < 2e-5  # m, on a 2 m double pendulum; measured 7.9e-6
    assert np.all(orders > 1.5) and orders[-1] > 1.8 and np.all(orders < 2.5), (errors, orders)


def test_energy_rho_one_conserves_and_rho_half_dissipates():
    """Undamped two_link at 10x the RK4 limit over 2 s: rho_inf = 1 conserves the
    energy (measured 6.6e-6 of the swing energy), rho_inf = 0.5 removes the energy of
    the unresolved high modes (measured 9.2e-4 of it, 140x more)."""
    m = load("two_link", **MESH16)
    dt = 10 * rk4_limit(m)
    times = np.linspace(0.0, 2.0, 201)
    drift = {}
    for rho in (1.0, 0.5):
        rows, sim = run(m, "genalpha", dt, times, rho_inf=rho)
        E = energy(rows, sim)
        drift[rho] = (E - E[0]) / SWING
    assert np.max(np.abs(drift[1.0])) < 5e-5
    assert drift[0.5][-1] < -5e-4
    assert np.all(drift[0.5] < 1e-5)  # it only takes energy out
    assert -drift[0.5][-1] > 20 * np.max(np.abs(drift[1.0]))


def test_very_stiff_axial_ea_over_ei_1e6():
    """EA = 1e9 = 1e6 EI (RK4 would need 1.5e-5 s at 4 elements): genalpha at 1e-3 s,
    65x that, stays physical over 2 s: energy within 1e-4 of the swing energy (measured
    4e-5), the links keep their length (strain < 1e-6) and the tip stays within reach."""
    m = load("two_link", **{"beam1.EA": 1e9, "beam2.EA": 1e9})
    assert rk4_limit(m) < 2e-5
    times = np.linspace(0.0, 2.0, 201)
    rows, sim = run(m, "genalpha", 1e-3, times, rho_inf=0.8)
    o = sim.output_index
    E = energy(rows, sim)
    assert np.max(np.abs(E - E[0])) < 1e-4 * SWING
    x1, y1 = rows[:, o["beam1.tip.x"]], rows[:, o["beam1.tip.y"]]
    x2, y2 = rows[:, o["beam2.tip.x"]], rows[:, o["beam2.tip.y"]]
    assert np.max(np.abs(np.hypot(x1, y1) - 1.0)) < 1e-6
    assert np.max(np.abs(np.hypot(x2 - x1, y2 - y1) - 1.0)) < 1e-6
    assert np.max(np.hypot(x2, y2)) <= 2.0 + 1e-6
    assert np.ptp(x2) > 0.3  # and it did swing


def test_segments_of_one_step_give_the_same_solution():
    """The pseudo-acceleration is carried across segments, so cutting a run into
    co-simulation steps of one internal step changes nothing but round-off and the
    Newton tolerance (restarting it every segment would damp the resolved modes at
    first order, and rho_inf = 0.5 would act like 0.9 at high frequency)."""
    m = load("two_link", **MESH16)
    dt = 10 * rk4_limit(m)
    long, lsim = run(m, "genalpha", dt, dt * 20 * np.arange(51), rho_inf=0.5)
    short, ssim = run(m, "genalpha", dt, dt * np.arange(1001), rho_inf=0.5)
    assert lsim.integrator.steps_taken == ssim.integrator.steps_taken == 1000
    difference = tip(long, lsim) - tip(short[::20], ssim)
    assert np.max(np.abs(difference)) < 1e-9  # m; measured 1e-14
    E_long, E_short = energy(long, lsim), energy(short[::20], ssim)
    assert np.max(np.abs(E_long - E_short)) < 1e-8 * SWING


def test_torque_work_balances():
    """Torques held over 1 ms segments and changed at every one (so every segment
    start is re-evaluated): with rho_inf = 1 (no numerical dissipation) the energy
    balance E - E0 - W closes to the integrator's error, converging as the step
    shrinks (measured over 2 s, 59 J of work: 4.0e-3 J at 1 ms, 2.9e-4 J at 0.25 ms).
    rho_inf < 1 removes, besides, the energy of the high modes the torque jumps excite
    (2e-4 of the work at rho_inf = 0.8)."""
    m = load("two_link_torque")
    worst = {}
    for dt in (1e-3, 2.5e-4):
        sim = model.Simulation(m, method="genalpha", dt=dt, rho_inf=1.0)
        balance, work = [], []
        for k in range(1, 2001):
            t = (k - 1) * 1e-3
            sim.set_input("joint1.torque", 20.0 * np.sin(3.0 * t))
            sim.set_input("joint2.torque", -8.0 * np.cos(5.0 * t))
            sim.advance(k * 1e-3)
            balance.append(sim.energy_balance())
            work.append(sim.output("energy.input_work"))
        worst[dt] = np.max(np.abs(balance))
        assert np.max(np.abs(work)) > 50.0  # J: the torques do real work
    assert worst[1e-3] < 1e-4 * 59.0
    assert worst[2.5e-4] < worst[1e-3] / 6


# -- failure -------------------------------------------------------------------------
#: which way Newton fails at 0.02 s depends on its path: with the torques on the end
#: tangents' angles (stencil tangents) it diverges after 10 iterations (five_point)
@pytest.mark.parametrize("dt, torque, why", [(0.02, 1e4, "diverged"), (0.1, 0.0, "diverged"),
                                             (0.05, 1e4, "spurious root")])
def test_non_convergence_is_an_error_and_leaves_the_state(dt, torque, why):
    """A violent torque at a large step, or a step far too large for the swing: Newton
    diverges, or converges to a spurious root of the implicit equations far from the
    motion (without the trust region the integrator returns that step, 6e6 J out of
    nowhere, and only the simulation's energy check stops it). The
    integrator says so (status NEWTON_FAILED, the state untouched) and the simulation
    raises with the fix, its state and time unchanged."""
    m = load("two_link_torque")
    sim = model.Simulation(m, method="genalpha", dt=dt, rho_inf=0.8)
    sim.set_input("joint1.torque", torque)
    sim.set_input("joint2.torque", -torque)
    y = sim.state.copy()
    outcome = sim.step(0.0, dt)
    assert outcome.status == "diverged" and outcome.cause == "integration"
    assert np.array_equal(y, sim.state) and sim.record.cnt[C_SEG_EVALS] > 0
    assert sim.integrator.failure(NEWTON_FAILED, start_time=0.0) in outcome.message
    message = outcome.message
    assert "Newton iteration" in message and "did not converge" in message and why in message
    assert "t = " + f"{dt:.6g} s" in message and "residual" in message
    assert f"solver.dt (now {dt:.4g} s) below" in message
    before = sim.state.copy()
    with pytest.raises(model.DivergenceError, match="Newton iteration.*solver.dt"):
        sim.advance(dt)
    assert np.array_equal(sim.state, before) and sim.time == 0.0


# -- work ----------------------------------------------------------------------------
def test_work_counts_in_a_smooth_run():
    """16 elements, 10x the RK4 limit, 1 s: few iterations, rare Jacobians, and the
    evaluation count the simulation reports is the integrator's exact count."""
    m = load("two_link", **MESH16)
    dt = 10 * rk4_limit(m)
    times = np.linspace(0.0, 1.0, 1001)
    rows, sim = run(m, "genalpha", dt, times, rho_inf=0.8)
    g = sim.integrator
    steps = g.steps_taken
    assert steps == sim.steps == 2000  # 1 ms segments of two steps
    # measured 2.54 iterations and 74 Jacobians (3.7 and 16 with the rebuild bound 0.5)
    assert g.newton_iterations / steps < 3.0
    assert g.jacobian_builds < 120  # per simulated second
    assert g.factorizations <= g.jacobian_builds + 2
    assert g.evaluations == sim.evaluations
    # evaluations: one per iteration (the Jacobians are analytic), none at segment
    # starts (the inputs stay at rest), except the first
    assert g.evaluations == g.newton_iterations + 1
    assert g.largest_correction < 0.01  # element lengths


def test_compiled_loop_allocates_nothing():
    """Newton, Jacobians and factorisations run on the scratch bind() allocated."""
    import tracemalloc
    m = load("two_link", **{"beam1.elements": 8, "beam2.elements": 8})
    sim = model.Simulation(m, method="genalpha", dt=1e-3)
    g = sim.integrator
    G, S = g._G, sim.record

    def segment():  # 10 steps of 1 ms, the compiled loop alone
        S.rec[R_START] = S.rec[R_TIME]
        S.rec[R_END] = S.rec[R_TIME] + 1e-2
        status = g._loop(*g._args)
        S.cnt[C_OPEN] = 0
        return status

    assert segment() == 0  # warm
    tracemalloc.start()
    try:
        before, _ = tracemalloc.get_traced_memory()
        tracemalloc.reset_peak()
        for _ in range(20):
            G.flags[GF_JAC] = 0  # force a Jacobian rebuild and a factorisation every call
            segment()
        after, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert g.jacobian_builds >= 20
    assert after - before == 0 and peak - before < 256


def test_automatic_step_is_ten_times_rk4():
    m = load("two_link", **MESH16)
    auto = model.Simulation(m, method="genalpha", dt=0).integrator.dt
    rk4 = model.Simulation(m, method="rk4", dt=0).integrator.dt
    assert auto == pytest.approx(10 * rk4, rel=1e-12)


def test_state_restore_continues_bit_identically():
    m = load("two_link", **MESH16)
    sim = model.Simulation(m, method="genalpha", dt=5e-4, rho_inf=0.8)
    for k in range(1, 51):
        sim.advance(k * 1e-3)
    saved = sim.get_state()
    run_a = []
    for k in range(51, 101):
        sim.advance(k * 1e-3)
        run_a.append(sim.outputs.copy())
    fresh = model.Simulation(m, method="genalpha", dt=5e-4, rho_inf=0.8)
    for target, state in ((sim, saved), (fresh, pickle.loads(pickle.dumps(saved)))):
        target.set_state(state)  # also into a fresh instance, through a pickle (the FMU's)
        run_b = []
        for k in range(51, 101):
            target.advance(k * 1e-3)
            run_b.append(target.outputs.copy())
        assert np.array_equal(np.array(run_a), np.array(run_b))
    # reset: the same run as a new simulation's
    sim.reset()
    sim.advance(1e-3)
    again = model.Simulation(m, method="genalpha", dt=5e-4, rho_inf=0.8)
    again.advance(1e-3)
    assert np.array_equal(sim.outputs, again.outputs)


if __name__ == "__main__":
    m16 = load("two_link", **MESH16)
    lim = rk4_limit(m16)
    print(f"RK4 limit at 16 elements: {lim:.3g} s")
    for rho in (1.0, 0.8, 0.5, 0.0):
        rows, sim = run(m16, "genalpha", 10 * lim, np.linspace(0, 2, 201), rho_inf=rho)
        E = energy(rows, sim)
        g = sim.integrator
        print(f"rho_inf {rho}: max |E - E0| / swing {np.max(np.abs(E - E[0])) / SWING:.2e}, "
              f"end {(E[-1] - E[0]) / SWING:.2e}; {g.newton_iterations / g.steps_taken:.2f} "
              f"iterations and {g.evaluations / g.steps_taken:.2f} evaluations per step, "
              f"{g.jacobian_builds / 2:.0f} Jacobians per second")
