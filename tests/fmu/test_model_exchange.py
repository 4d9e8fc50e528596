"""Model Exchange: the same FMU run by a master's own integrator (FMPy's CVODE) agrees with
its co-simulation; its states, derivatives and directional derivatives are those of the
model (model.analysis.states, model.linearize), against central differences; misuse is refused
with a message, and the instance goes on."""
import ctypes

import fmpy
import numpy as np
import pytest
from fmpy.fmi2 import FMU2Model

import build_fmu
import model
from support.fmu import ERROR, SCENES, _LOGS, _callbacks, fmu_path, status_of, unpacked
from model.analysis.states import state_names

class Model:
    """An FMPy FMU2Model with the messages it logs, and the states as numpy arrays."""

    def __init__(self, scene="two_link", name="me"):
        self.md, folder = unpacked(fmu_path(scene))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.messages = []
        _LOGS[name] = self.messages
        self.fmu = FMU2Model(guid=self.md.guid, unzipDirectory=folder,
                             modelIdentifier=self.md.modelExchange.modelIdentifier,
                             instanceName=name)
        self.fmu.instantiate(callbacks=_callbacks(), loggingOn=True)
        self.n = self.md.numberOfContinuousStates

    def start(self, reals=None):
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        if reals:
            self.fmu.setReal([self.vr[k] for k in reals], list(reals.values()))
        self.fmu.exitInitializationMode()
        self.fmu.newDiscreteStates()
        self.fmu.enterContinuousTimeMode()
        return self

    def _array(self, values=None):
        a = (ctypes.c_double * self.n)()
        if values is not None:
            a[:] = list(values)
        return a

    def states(self):
        a = self._array()
        self.fmu.getContinuousStates(a, self.n)
        return np.array(a[:])

    def set_states(self, x):
        self.fmu.setContinuousStates(self._array(x), self.n)

    def derivatives(self):
        a = self._array()
        self.fmu.getDerivatives(a, self.n)
        return np.array(a[:])

    def errors(self):
        return [m for s, _, m in self.messages if s >= ERROR]

    def free(self):
        self.fmu.terminate()
        self.fmu.freeInstance()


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


def test_interfaces_cs_builds_co_simulation_only(tmp_path):
    path = build_fmu.build_fmu(SCENES / "two_link.toml", tmp_path / "cs.fmu", interfaces=("cs",))
    md = fmpy.read_model_description(str(path))
    assert md.modelExchange is None and md.coSimulation is not None
    assert not [v for v in md.modelVariables if v.causality == "local"]
    assert build_fmu.validate_fmu(path) == []


@pytest.mark.parametrize("scene, t_end", [("two_link", 2.0), ("single_link", 0.5),
                                          ("two_link_payload", 0.5), ("four_bar", 0.5)])
def test_cvode_on_model_exchange_matches_co_simulation(scene, t_end):
    """FMPy's CVODE (rtol 1e-8) on the states against the co-simulation FMU with dopri5 at
    rtol 1e-10: the tips agree within 1e-6 m (both are far more accurate than that; the
    bound is the error of CVODE's BDF at rtol 1e-8 on the axial modes)."""
    path = fmu_path(scene)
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


def test_states_and_derivatives_are_the_models():
    s = Model(name="me_states").start()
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


def test_directional_derivatives_match_central_differences_of_the_derivatives():
    """fmi2GetDirectionalDerivative of der(velocities) with respect to positions (the
    tangent stiffness through the mass) and to an input, against central differences of
    fmi2GetDerivatives: within 1e-6 of the largest entry (the differences' error)."""
    s = Model("two_link_torque", "me_jacobian").start()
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
    s.fmu.setReal([torque], [1.0])
    up = s.derivatives()
    s.fmu.setReal([torque], [-1.0])
    down = s.derivatives()
    fd = (up - down) / 2.0  # linear in the torque
    assert np.max(np.abs(got - fd)) <= 1e-6 * np.max(np.abs(fd))
    s.free()


def test_directional_derivatives_are_model_linearize():
    s = Model("two_link_torque", "me_linearize").start()
    lm = model.linearize(model.assemble(model.load_scene(SCENES / "two_link_torque.toml")))
    ders = [u.variable.valueReference for u in s.md.derivatives]
    states = [u.variable.derivative.valueReference for u in s.md.derivatives]
    n = len(lm.state_names)  # q and v (model.linearize leaves the energies out)
    for k in range(0, n, 5):
        column = np.array(s.fmu.getDirectionalDerivative(ders[:n], [states[k]], [1.0]))
        assert np.allclose(column, lm.A[:, k], rtol=0, atol=1e-9 * np.max(np.abs(lm.A)))
    s.free()


def test_misuse_is_refused_and_the_instance_goes_on():
    s = Model("two_link_torque", "me_misuse")
    # before initialization, and the co-simulation's calls
    assert status_of(s.fmu.setTime, 0.1) == ERROR
    assert any("fmi2SetTime is not allowed in state instantiated" in m for m in s.errors())
    s.start()
    x = s.states()
    do_step = s.fmu.dll.fmi2DoStep  # FMPy's FMU2Model has no wrapper for it
    do_step.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int]
    assert do_step(s.fmu.component, 0.0, 1e-3, 1) == ERROR
    assert any("a function of co-simulation, and this is a Model Exchange instance" in m
               for m in s.errors())
    # the wrong number of states, NaN states
    short = (ctypes.c_double * 3)()
    assert status_of(s.fmu.setContinuousStates, short, 3) == ERROR
    assert any(f"3 states, but the FMU has {s.n} continuous states" in m for m in s.errors())
    bad = x.copy()
    bad[5] = np.nan
    assert status_of(s.set_states, bad) == ERROR
    assert any("state 5" in m and "give finite states" in m for m in s.errors())
    assert np.array_equal(s.states(), x)  # nothing set
    # calls in the wrong mode
    s.fmu.enterEventMode()
    assert status_of(s.set_states, x) == ERROR
    assert any("not allowed in state eventMode" in m for m in s.errors())
    s.fmu.enterContinuousTimeMode()
    # a non-finite input
    s.fmu.setReal([s.vr["joint1.torque"]], [np.inf])
    assert status_of(s.derivatives) == ERROR
    assert any("input joint1.torque is not finite" in m for m in s.errors())
    s.fmu.setReal([s.vr["joint1.torque"]], [0.5])
    # still usable: derivatives at the good states
    s.set_states(x)
    assert np.all(np.isfinite(s.derivatives()))
    s.free()


def test_elements_are_fixed_in_model_exchange_with_the_fix():
    s = Model(name="me_elements")
    s.fmu.setupExperiment(startTime=0.0)
    s.fmu.enterInitializationMode()
    assert status_of(s.fmu.setInteger, [s.vr["beam1.elements"]], [16]) == ERROR
    assert any("--set beam1.elements=16" in m for m in s.errors()), s.errors()
    s.fmu.setReal([s.vr["gravity"]], [3.0])  # a parameter that keeps the states is fine
    s.fmu.exitInitializationMode()
    s.free()


def test_fmu_state_in_model_exchange_continues_bit_identically():
    s = Model(name="me_state").start()
    x = s.states()
    x[:2] += 0.02
    s.fmu.setTime(0.25)
    s.set_states(x)
    state = s.fmu.getFMUstate()
    data = s.fmu.serializeFMUstate(state)
    before = s.derivatives()
    s.fmu.setTime(0.5)
    s.set_states(x * 1.01)
    s.fmu.setFMUstate(s.fmu.deSerializeFMUstate(data))
    s.fmu.enterContinuousTimeMode()
    assert np.array_equal(s.states(), x)
    assert np.array_equal(s.derivatives(), before)
    s.free()


def test_states_of_extreme_magnitude_are_refused_naming_the_state():
    """A state of 1e300 m gives no finite derivatives (the chord of a beam overflows):
    fmi2Error naming the state and its value (it was a Python ZeroDivisionError), and the
    instance goes on at physical states."""
    s = Model("two_link", "me_huge").start()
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
