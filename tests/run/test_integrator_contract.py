"""The integrator contract (model/run/integrators/base.py): every registered method declares
the scratch its loop uses and stays inside it, Simulation sizes that scratch, saved
integrator state is plain data, energies are found by name, and loading a scene needs
neither numba nor any integrator."""
import subprocess
import sys

import numpy as np
import pytest

import model
from model.run.integrators import METHODS, make_integrator
from model.physics.outputs import ENERGIES, Quantity

from support.models import ROOT, load

STEPS = {"rk4": 2.5e-4, "verlet": 1e-4, "dopri5": 0.0, "genalpha": 1e-3}
SETTINGS = {"rtol": 1e-6, "atol": 1e-9, "rho_inf": 0.8, "max_steps": 20_000_000}


@pytest.mark.parametrize("method", list(METHODS))
def test_simulation_sizes_the_declared_scratch(method):
    m = load("two_link")
    sim = model.Simulation(m, method, STEPS[method])
    declared = METHODS[method].stages
    assert isinstance(declared, int) and declared >= 0
    assert sim.work.stages.shape == (declared, m.n_state)


@pytest.mark.parametrize("method", list(METHODS))
def test_loop_stays_inside_its_declared_scratch(method):
    """A row of canaries right after the declared rows survives a run: a loop that used
    more stage vectors than it declares would overwrite it."""
    m = load("two_link_torque")
    sim = model.Simulation(m, method, STEPS[method], **SETTINGS)
    work = m.new_work(stages=sim.integrator.stages + 1)
    work.stages[-1] = 12345.0
    sim.work = work._replace(stages=work.stages[:sim.integrator.stages])
    sim.integrator.bind(m, sim.work, sim.state, sim.record)
    sim.reset(np.full(len(m.input_names), 2.0))
    for k in range(5):
        sim.advance((k + 1) * 1e-3)
    assert sim.steps >= 5 and sim.evaluations >= sim.steps
    assert np.all(work.stages[-1] == 12345.0)


@pytest.mark.parametrize("method", [name for name in METHODS if METHODS[name].stages > 0])
def test_bind_refuses_too_little_scratch(method):
    m = load("two_link")
    integ = make_integrator(method, STEPS[method], **SETTINGS)
    work = m.new_work(stages=integ.stages - 1)
    with pytest.raises(ValueError, match="stage vectors"):
        integ.bind(m, work, m.initial_state(), model.Simulation(m).record)


def _plain(value):
    if value is None or isinstance(value, (float, int)):
        return True
    if isinstance(value, np.ndarray):
        return value.dtype == np.float64
    return isinstance(value, tuple) and all(_plain(v) for v in value)


@pytest.mark.parametrize("method", list(METHODS))
def test_carried_state_is_plain_data_and_restores(method):
    sim = model.Simulation(load("two_link"), method, STEPS[method], **SETTINGS)
    sim.advance(2e-3)
    saved = sim.get_state()
    assert _plain(sim.integrator.get_state())
    sim.advance(4e-3)
    after = sim.outputs.copy()
    sim.set_state(saved)
    sim.advance(4e-3)
    assert np.array_equal(sim.outputs, after)


def test_energies_are_found_by_name(monkeypatch):
    """An output registered after the energies does not shift the energy balance."""
    import model.run.simulation as simulation
    table_of = simulation.output_table

    def with_a_last_output(m):
        quantities, table = table_of(m)
        extra = Quantity("beam1.tip.x_again", "m", "an output after the energies")
        return quantities + [extra], np.vstack([table, table[:1]])

    monkeypatch.setattr(simulation, "output_table", with_a_last_output)
    sim = model.Simulation(load("two_link_torque"))
    assert sim.output_names[-1] == "beam1.tip.x_again"
    sim.set_input("joint1.torque", 3.0)
    for k in range(1, 21):
        sim.advance(k * 1e-3)
    kinetic, elastic, gravity, total, work, dissipated = (sim.output(n) for n in ENERGIES)
    assert work != 0.0
    assert sim.energy_balance() == total - sim.energy0 - work + dissipated
    # measured 6e-6 J (RK4's error); reading the last six outputs would take a tip
    # position of ~0.26 m for the dissipated energy
    assert abs(sim.energy_balance()) < 1e-4


def _fresh_python(code):
    return subprocess.run([sys.executable, "-c", code], cwd=str(ROOT), capture_output=True,
                          text=True, check=True).stdout.split()


def test_loading_a_scene_imports_neither_numba_nor_an_integrator():
    out = _fresh_python(
        "import sys, tomllib, model\n"
        "raw = tomllib.load(open('scenes/two_link.toml', 'rb'))\n"
        "scene = model.scene_from_dict(raw, overrides={'beam1.EI': 2e3})\n"
        "model.load_scene('scenes/four_bar.toml')\n"
        "from model.run.integrators import METHODS\n"
        "assert 'genalpha' in METHODS and list(METHODS)[0] == 'rk4'\n"
        "print(scene.beams['beam1'].EI, 'numba' in sys.modules,\n"
        "      any(m.startswith('model.run.integrators.') for m in sys.modules))\n")
    assert out == ["2000.0", "False", "False"]


def test_a_simulation_imports_only_its_own_method():
    out = _fresh_python(
        "import sys, model\n"
        "sim = model.Simulation(model.assemble(model.load_scene('scenes/two_link.toml')))\n"
        "print(sim.integrator.name, sorted(m.rsplit('.', 1)[1] for m in sys.modules\n"
        "                                  if m.startswith('model.run.integrators.')))\n")
    assert out == ["rk4", "['base',", "'rk4']"]
