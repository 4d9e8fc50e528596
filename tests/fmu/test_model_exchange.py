"""Model Exchange, in both FMI versions: the same FMU run by a master's own integrator
(FMPy's CVODE) agrees with its co-simulation; its states, derivatives and directional
derivatives are those of the model (model.analysis.states, model.linearize), against
central differences, and the FMI 3.0 FMU's are the FMI 2.0 one's bit for bit; misuse is
refused with a message, and the instance goes on."""
import ctypes

import fmpy
import numpy as np
import pytest
from fmpy.fmi3 import fmi3Boolean, fmi3Float64, fmi3ValueReference

import build_fmu
import model
from support.fmu import (ERROR, MODELS, SCENES, Model, Model3, Slave, Slave3, fmu_path,
                         output_names, run_loop, status_of)
from model.analysis.states import state_names

H = 1e-3

@pytest.mark.slow
def test_the_model_description_has_both_interfaces_and_the_states():
    md = fmpy.read_model_description(str(fmu_path("two_link")))
    m = model.assemble(model.load_scene(SCENES / "two_link.toml"))
    assert md.modelExchange.modelIdentifier == md.coSimulation.modelIdentifier == "two_link"
    assert md.modelExchange.providesDirectionalDerivative
    names = state_names(m)
    assert [u.variable.name for u in md.derivatives] == [f"der({n})" for n in names]
    assert [u.variable.derivative.name for u in md.derivatives] == names  # energies: outputs
    assert md.numberOfContinuousStates == 4 * m.arrays.n_free + 2
    assert md.numberOfEventIndicators == 0
    assert build_fmu.validate_fmu(fmu_path("two_link")) == []


@pytest.mark.slow
def test_a_co_simulation_instance_gives_the_state_derivatives_on_first_asking():
    """A co-simulation instance binds Model Exchange only when a master reads what needs
    it: the state derivatives after a step are there, a position's the velocity state
    itself (der(x) = vx, bit for bit) and every one finite."""
    s = Slave(fmu_path("two_link"), "cs_derivatives").init()
    s.step(0.0, 1e-2)
    vx, dx, dvx = s.get(["beam2.node4.vx", "der(beam2.node4.x)", "der(beam2.node4.vx)"])
    assert vx != 0.0 and dx == vx and np.isfinite(dvx) and dvx != 0.0
    s.free()


def test_interfaces_cs_builds_co_simulation_only(tmp_path):
    path = build_fmu.build_fmu(SCENES / "two_link.toml", tmp_path / "cs.fmu", interfaces=("cs",))
    md = fmpy.read_model_description(str(path))
    assert md.modelExchange is None and md.coSimulation is not None
    assert not [v for v in md.modelVariables if v.causality == "local"]
    assert build_fmu.validate_fmu(path) == []


@pytest.mark.parametrize("scene, t_end", [("two_link", 2.0), ("single_link", 0.5),
                                          ("two_link_payload", 0.5), ("four_bar", 0.5)])
@pytest.mark.slow
def test_cvode_on_model_exchange_matches_co_simulation(scene, t_end, fmu):
    """FMPy's CVODE (rtol 1e-8) on the states against the co-simulation FMU with dopri5 at
    rtol 1e-10: the tips agree within 1e-6 m (both are far more accurate than that; the
    bound is the error of CVODE's BDF at rtol 1e-8 on the axial modes)."""
    path = fmu(scene)
    md = fmpy.read_model_description(str(path))
    tips = [n for n in (v.name for v in md.modelVariables) if n.endswith((".tip.x", ".tip.y"))]
    me = fmpy.simulate_fmu(str(path), fmi_type="ModelExchange", stop_time=t_end,
                           output_interval=1e-2, relative_tolerance=1e-8, output=tips)
    cs = fmpy.simulate_fmu(str(path), stop_time=t_end, output_interval=1e-2, output=tips,
                           start_values={"solver.method": "dopri5", "solver.rtol": 1e-10,
                                         "solver.atol": 1e-12})
    assert np.allclose(me["time"], cs["time"])
    worst = max(np.max(np.abs(me[n] - cs[n])) for n in tips)
    print(f"{scene}: CVODE (ME) against dopri5 (CS) over {t_end} s: {worst:.2e} m")
    assert worst < 1e-6


def test_states_and_derivatives_are_the_models(fmi_version):
    s = MODELS[fmi_version](name="me_states").start()
    m = model.assemble(model.load_scene(SCENES / "two_link.toml"))
    sim = model.Simulation(m)
    x = s.states()
    n = 4 * m.arrays.n_free + 2
    assert np.array_equal(x, sim.state[:n])
    nq = 2 * m.arrays.n_free
    dx = s.derivatives()
    assert np.array_equal(dx[:nq], x[nq:2 * nq])
    # a moved state: the accelerations are those of the compiled kernel there
    x2 = x.copy()
    x2[:nq] += 1e-3 * np.sin(np.arange(nq))
    s.set_states(x2)
    from model.physics.compiled import entry_point
    from model.physics.kernels import evaluate
    phi = sim.state[m.slice_phi].copy()
    ev = entry_point(evaluate, m.arrays, sim.work, 0.0, x2[:nq].copy(), x2[nq:2 * nq].copy(),
                     sim.u, phi, False)
    ev(m.arrays, sim.work, 0.0, x2[:nq].copy(), x2[nq:2 * nq].copy(), sim.u, phi, False)
    assert np.array_equal(s.derivatives()[nq:2 * nq], sim.work.acc)
    s.free()


def test_directional_derivatives_match_central_differences_of_the_derivatives(fmi_version):
    """fmi2GetDirectionalDerivative (fmi3) of der(velocities) with respect to positions (the
    tangent stiffness through the mass) and to an input, against central differences of
    fmi2GetDerivatives (fmi3GetContinuousStateDerivatives): within 1e-6 of the largest
    entry (the differences' error)."""
    s = MODELS[fmi_version]("two_link_torque", "me_jacobian").start()
    x = s.states()
    x[:4] += 0.01  # off the hanging rest state
    s.set_states(x)
    ders = [u.variable.valueReference for u in s.md.derivatives]
    states = [u.variable.derivative.valueReference for u in s.md.derivatives]
    torque = s.vr["joint1.torque"]
    for k in (0, 3, 7):
        got = np.array(s.fmu.getDirectionalDerivative(ders, [states[k]], [1.0]))
        h = 1e-6
        xp, xm = x.copy(), x.copy()
        xp[k] += h
        xm[k] -= h
        s.set_states(xp)
        up = s.derivatives()
        s.set_states(xm)
        down = s.derivatives()
        s.set_states(x)
        fd = (up - down) / (2 * h)
        assert np.max(np.abs(got - fd)) <= 1e-6 * np.max(np.abs(fd)), (k, got - fd)
    got = np.array(s.fmu.getDirectionalDerivative(ders, [torque], [1.0]))
    s.set({"joint1.torque": 1.0})
    up = s.derivatives()
    s.set({"joint1.torque": -1.0})
    down = s.derivatives()
    fd = (up - down) / 2.0  # linear in the torque
    assert np.max(np.abs(got - fd)) <= 1e-6 * np.max(np.abs(fd))
    s.free()


@pytest.mark.slow
def test_directional_derivatives_are_model_linearize(fmi_version):
    s = MODELS[fmi_version]("two_link_torque", "me_linearize").start()
    lm = model.linearize(model.assemble(model.load_scene(SCENES / "two_link_torque.toml")))
    ders = [u.variable.valueReference for u in s.md.derivatives]
    states = [u.variable.derivative.valueReference for u in s.md.derivatives]
    n = len(lm.state_names)  # q and v (model.linearize leaves the energies out)
    for k in range(0, n, 5):
        column = np.array(s.fmu.getDirectionalDerivative(ders[:n], [states[k]], [1.0]))
        assert np.allclose(column, lm.A[:, k], rtol=0, atol=1e-9 * np.max(np.abs(lm.A)))
    s.free()


def _do_step(s):
    """fmi2DoStep (fmi3DoStep) on a Model Exchange instance: FMPy's model classes have no
    wrapper for it."""
    if s.fmi_version == 2:
        do_step = s.fmu.dll.fmi2DoStep
        do_step.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int]
        return do_step(s.fmu.component, 0.0, H, 1)
    return status_of(s.raw, "DoStep", 0.0, H, fmi3Boolean(True), None, None, None, None)


def test_misuse_is_refused_and_the_instance_goes_on(fmi_version):
    s = MODELS[fmi_version]("two_link_torque", "me_misuse")
    derivatives = s.call("GetContinuousStateDerivatives")
    if fmi_version == 3:  # FMI 2.0 has the counts in the model description only
        assert s.fmu.getNumberOfContinuousStates() == s.n > 0
        assert s.fmu.getNumberOfEventIndicators() == 0
    # before initialization, and the co-simulation's calls
    assert status_of(s.fmu.setTime, 0.1) == ERROR
    assert any(f"{s.call('SetTime')} is not allowed in state instantiated" in m
               for m in s.errors()), s.errors()
    s.init()
    assert s.api("UpdateDiscreteStates")() == (False, False, False, False, False, 0.0)
    s.fmu.enterContinuousTimeMode()
    x = s.states()
    assert _do_step(s) == ERROR
    assert any(f"{s.call('DoStep')} is a function of co-simulation, and this is a Model "
               "Exchange instance" in m for m in s.errors()), s.errors()
    # the wrong number of states, derivatives, event indicators; NaN states, time
    for call, args, text in (
            (s.fmu.setContinuousStates, (s.array(x[:-1], s.n - 1), s.n - 1),
             f"{s.n - 1} states, but the FMU has {s.n}"),
            (s.api("GetContinuousStateDerivatives"), (s.array(n=s.n + 1), s.n + 1),
             "derivatives, but"),
            (s.fmu.getEventIndicators, (s.array(n=1), 1), "asked for; the FMU has 0"),
            (s.fmu.setTime, (float("inf"),), "is not finite; nothing set")):
        assert status_of(call, *args) == ERROR
        assert any(text in m for m in s.errors()), (text, s.errors())
    bad = x.copy()
    bad[5] = np.nan
    assert status_of(s.set_states, bad) == ERROR
    assert any("state 5" in m and "is nan; give finite states" in m for m in s.errors())
    assert np.array_equal(s.states(), x)  # nothing set
    # calls in the wrong mode
    s.fmu.enterEventMode()
    assert status_of(s.set_states, x) == ERROR
    assert any("not allowed in state eventMode" in m for m in s.errors())
    s.fmu.enterContinuousTimeMode()
    # a non-finite input
    s.set({"joint1.torque": np.inf})
    assert status_of(s.derivatives) == ERROR
    assert any("input joint1.torque is not finite" in m for m in s.errors())
    s.set({"joint1.torque": 0.5})
    # finite states far from any motion: the slave's message names the call
    s.set_states(x)
    dx = s.derivatives()
    assert np.all(np.isfinite(dx))
    s.set_states([1e300] * s.n)
    assert status_of(s.derivatives) == ERROR
    assert s.errors()[-1].startswith(f"two_link_torque 'me_misuse': {derivatives}"), s.errors()
    # still usable: the derivatives at the good states (the states and time stayed)
    s.set_states(x)
    assert np.array_equal(s.derivatives(), dx)
    s.free()  # and no message named the other version's functions


def test_elements_are_fixed_in_model_exchange_with_the_fix(fmi_version):
    s = MODELS[fmi_version](name="me_elements")
    s.enter_initialization()
    assert status_of(s.api("SetInt32"), [s.vr["beam1.elements"]], [16]) == ERROR
    assert any("--set beam1.elements=16" in m for m in s.errors()), s.errors()
    s.set({"gravity": 3.0})  # a parameter that keeps the states is fine
    s.fmu.exitInitializationMode()
    s.free()


def test_fmu_state_in_model_exchange_continues_bit_identically(fmi_version):
    s = MODELS[fmi_version](name="me_state").start()
    x = s.states()
    x[:2] += 0.02
    s.fmu.setTime(0.25)
    s.set_states(x)
    state = s.get_state()
    data = s.serialize(state)
    before = s.derivatives()
    s.fmu.setTime(0.5)
    s.set_states(x * 1.01)
    s.set_state(s.deserialize(data))
    s.fmu.enterContinuousTimeMode()
    assert np.array_equal(s.states(), x)
    assert np.array_equal(s.derivatives(), before)
    s.free()


@pytest.mark.slow
def test_the_fmi3_fmus_model_exchange_and_directional_derivatives_are_the_fmi2_fmus():
    """FMPy's CVODE on both FMUs' states, and the directional derivatives of the outputs
    (co-simulation) and of the state derivatives (Model Exchange, at the master's states)
    with respect to states and inputs: the same slave computes them for both versions,
    and the FMI 3.0 refusals of its own arguments (nSeed) leave the instance going on."""
    me = dict(fmi_type="ModelExchange", relative_tolerance=1e-8, stop_time=0.05,
              output_interval=H)
    me2 = fmpy.simulate_fmu(str(fmu_path("two_link")), **me)
    me3 = fmpy.simulate_fmu(str(fmu_path("two_link", 3)), **me)
    assert me3.dtype.names == me2.dtype.names
    assert all(np.array_equal(me3[n], me2[n]) for n in me2.dtype.names)
    assert np.ptp(me3["joint1.angle"]) > 1e-3  # it swings

    s2 = Slave(fmu_path("two_link_torque"), "jacobian2").init()
    s3 = Slave3(fmu_path("two_link_torque", 3), "jacobian3").init()
    names = output_names(s2.md)
    run_loop(s2, names, H, 10)
    run_loop(s3, names, H, 10)
    outputs = [s3.vr[n] for n in names]
    knowns = [u.variable.derivative.valueReference for u in s3.md.derivatives[:4]] + \
        [s3.vr["joint1.torque"], s3.vr["joint2.torque"]]
    columns = [s3.fmu.getDirectionalDerivative(outputs, [k], [1.0]) for k in knowns]
    assert columns == [s2.fmu.getDirectionalDerivative(outputs, [k], [1.0]) for k in knowns]
    assert any(any(c) for c in columns)
    # nSeed and nSensitivity count the values; a known must be a state or an input
    f, c = s3.fmu, s3.fmu.component
    refs = (fmi3ValueReference * 1)(outputs[0])
    seed, out = (fmi3Float64 * 1)(1.0), (fmi3Float64 * 1)()
    assert status_of(f.fmi3GetDirectionalDerivative, c, refs, 1, refs, 1, seed, 2, out, 1) == ERROR
    assert any("nSeed is 2 for 1 knowns" in m for m in s3.errors()), s3.errors()
    gravity = s3.vr["gravity"]
    assert status_of(f.getDirectionalDerivative, outputs[:1], [gravity], [1.0]) == ERROR
    assert any(f"fmi3GetDirectionalDerivative: gravity (value reference {gravity}) is not a "
               "continuous state or input" in m for m in s3.errors()), s3.errors()
    assert np.array_equal(run_loop(s3, names, H, 5, k0=10), run_loop(s2, names, H, 5, k0=10))
    s2.free()
    s3.free()

    m2, m3 = Model("two_link_torque", "jacobian_me2").start(), \
        Model3("two_link_torque", "jacobian_me3").start()
    x = m3.states()
    x[0] += 1e-3  # off the rest position, the same in both
    m3.set_states(x)
    m2.set_states(x)
    ders = [u.variable.valueReference for u in m3.md.derivatives]
    known = [u.variable.derivative.valueReference for u in m3.md.derivatives[:4]] + \
        [v.valueReference for v in m3.md.modelVariables if v.causality == "input"]
    for k in known:
        d3 = m3.fmu.getDirectionalDerivative(ders, [k], [1.0])
        assert d3 == m2.fmu.getDirectionalDerivative(ders, [k], [1.0]) and any(d3)
    m2.free()
    m3.free()


def test_states_of_extreme_magnitude_are_refused_naming_the_state(fmi_version):
    """A state of 1e300 m gives no finite derivatives (the chord of a beam overflows):
    fmi2Error naming the state and its value (it was a Python ZeroDivisionError), and the
    instance goes on at physical states."""
    s = MODELS[fmi_version]("two_link", "me_huge").start()
    x = s.states()
    huge = x.copy()
    huge[2] = 1e300
    s.set_states(huge)
    assert status_of(s.derivatives) == ERROR
    name = state_names(model.assemble(model.load_scene(str(SCENES / "two_link.toml"))))[2]
    assert any(f"{name} = 1e+300" in m and "not finite" in m for m in s.errors()), s.errors()
    assert not any("ZeroDivisionError" in m for m in s.errors())
    s.set_states(x)
    assert np.all(np.isfinite(s.derivatives()))
    s.free()
