"""The accuracy watchdog: a run whose energy balance E - E0 - W_in + W_diss leaves
solver.energy_tolerance of the energy scale warns once, naming the residual and the
fix; it stays silent on the shipped scenes and the recommended settings of
docs/integrators.md."""
import subprocess
import sys

import pytest

import model
from support.models import ROOT, SCENES, load
from model.scene.profiles import spin_up_signals, swing_torques


def energy_warnings(sim):
    """The energy watchdog's warnings of a run (the chord-frame validity monitor's are
    tested in test_bending_exact.py)."""
    return [w for w in sim.warnings if w.startswith("accuracy")]


def torque_step(torque=2e4, t_end=0.05):
    return model.InputSignals([0.0, t_end], {"joint1.torque": [torque, torque]})


def test_torque_step_at_the_default_step_warns_once():
    """2e4 N.m on joint1 at RK4's default 2.5e-4 s (below its stability limit): the
    balance is off by 13 % of the energy scale at 0.05 s. (Under five_point, the default
    before corotational, 1e4 N.m was enough: 8.5 %; under corotational it leaves 1.8 %.)"""
    m = load("two_link_torque")
    sim = model.Simulation(m)
    signals = torque_step()
    returned = []
    for k in range(1, 51):
        t = k * 1e-3
        returned.append(sim.advance(t, signals.coefficients(t - 1e-3, t, sim)))
    warnings = [w for w in returned if w is not None]
    assert len(warnings) == 1 and energy_warnings(sim) == warnings  # once per run
    assert sim.warnings == warnings  # corotational: no validity warning however it bends
    message = warnings[0]
    assert "solver.energy_tolerance" in message and "solver.dt" in message
    assert "dopri5" in message and " J" in message
    work = sim.output("energy.input_work")
    assert abs(sim.energy_balance()) > 0.05 * work  # the error the warning is about
    sim.reset()  # re-arms
    assert energy_warnings(sim) == []
    assert any(sim.advance(k * 1e-3) is None for k in range(1, 3))


def test_torque_step_at_a_fine_step_is_silent():
    t, rows, sim = model.simulate(load("two_link_torque", **{"solver.dt": 2.5e-6}), 0.05,
                                  signals=torque_step())
    assert energy_warnings(sim) == []
    assert abs(sim.energy_balance()) < 1e-6 * sim.output("energy.input_work")


@pytest.mark.slow
def test_cli_prints_the_warning_on_stderr(tmp_path):
    signals = tmp_path / "step.csv"
    signals.write_text("time,joint1.torque\n0,2e4\n0.05,2e4\n")
    out = subprocess.run([sys.executable, "-m", "model", "simulate",
                          str(SCENES / "two_link_torque.toml"), "--input", str(signals),
                          "--t-end", "0.05"], capture_output=True, text=True, cwd=ROOT,
                         timeout=600)
    assert out.returncode == 0, out.stderr
    assert "warning: accuracy warning" in out.stderr and "solver.dt" in out.stderr
    assert "accuracy warning" not in out.stdout


@pytest.mark.parametrize("scene", sorted(p.stem for p in SCENES.glob("*.toml")))
@pytest.mark.slow
def test_shipped_scenes_at_their_defaults_are_silent(scene):
    stop = model.load_scene(SCENES / f"{scene}.toml").experiment.stop_time
    t, rows, sim = model.simulate(load(scene), stop)
    assert energy_warnings(sim) == []


@pytest.mark.slow
def test_spin_up_manoeuvre_is_silent():
    t, rows, sim = model.simulate(load("spin_up"), 20.0, signals=spin_up_signals(20.0, 4.0))
    assert energy_warnings(sim) == []


# the rows of the which-settings table in docs/integrators.md
# (benchmarks/studies/work_precision.py's inputs)
SETTINGS = [("two_link", 2, "verlet", 0.0), ("two_link", 8, "verlet", 0.0),
            ("two_link_torque", 2, "verlet", 0.0), ("two_link_torque", 4, "genalpha", 1e-3),
            ("two_link_torque", 16, "verlet", 0.0), ("spin_up", 4, "verlet", 0.0),
            ("spin_up", 16, "genalpha", 1e-3), ("spin_up", 32, "genalpha", 1e-3)]


@pytest.mark.parametrize("scene, elements, method, dt", SETTINGS)
@pytest.mark.slow
def test_recommended_settings_are_silent(scene, elements, method, dt):
    beams = model.load_scene(SCENES / f"{scene}.toml").beams
    m = load(scene, **{f"{b}.elements": elements for b in beams},
             **{"solver.method": method, "solver.dt": dt})
    signals = {"two_link": None, "two_link_torque": swing_torques(),
               "spin_up": spin_up_signals(10.0, 4.0)}[scene]
    t_end = 10.0 if scene == "spin_up" else 2.0
    t, rows, sim = model.simulate(m, t_end, signals=signals)
    assert energy_warnings(sim) == []


def test_genalpha_damping_is_allowed_for_but_not_unbounded(monkeypatch):
    """rho_inf = 0 (the most numerical damping) loses ~4 % of the energy scale on the
    benchmark torques: silent at the default tolerance thanks to the allowance for
    damping, which still has a bound."""
    settings = {"solver.method": "genalpha", "solver.dt": 1e-3, "solver.rho_inf": 0.0}
    t, rows, sim = model.simulate(load("two_link_torque", **settings), 2.0,
                                  signals=swing_torques())
    assert energy_warnings(sim) == []
    strict = load("two_link_torque", **settings, **{"solver.energy_tolerance": 4e-3})
    t, rows, sim = model.simulate(strict, 2.0, signals=swing_torques())
    assert len(energy_warnings(sim)) == 1 and "numerical damping" in energy_warnings(sim)[0]
    monkeypatch.setattr(model.run.segment, "DISSIPATIVE_ALLOWANCE", 1.0)
    t, rows, sim = model.simulate(load("two_link_torque", **settings), 2.0,
                                  signals=swing_torques())
    assert len(energy_warnings(sim)) == 1  # judged like a gain, the same loss warns


def test_a_much_larger_balance_error_is_a_divergence():
    """1e4 N.m on both joints for 0.2 s at the default step: the balance goes past
    DIVERGENCE_FRACTION of the energy scale; the state stays at the step's start."""
    signals = model.InputSignals([0.0, 0.2], {"joint1.torque": [1e4, 1e4],
                                              "joint2.torque": [1e4, 1e4]})
    with pytest.raises(model.DivergenceError, match="energy balance is off"):
        model.simulate(load("two_link_torque"), 0.2, signals=signals)
