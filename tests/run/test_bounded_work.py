"""Runaway work is refused up front, with the count and the fix: segments of more
than solver.max_steps internal steps, element counts above the limit, numbers that
would overflow the kernels. The Hermite mass is assembled banded, in O(n).

"Up front" is asserted as work counts: a refused segment leaves Simulation.steps and
.evaluations as they were (nothing compiled ran); a refused scene costs about the
Python calls of loading it (support.models.PythonCalls), far fewer than assembling it. A
wall-time bound only guards against a hang (support.models.hang_guard)."""
import copy
import gc
import tracemalloc

import numpy as np
import pytest

import model
from support.models import SCENES, PythonCalls, hang_guard, load, python_calls
from support.fmu import OK, Slave, fmu_path, output_names, slave_module
from model.scene.limits import MAX_ELEMENTS
from model.physics.massmatrix import hermite_beam_mass
from model.assembly.stencils import slope_stencil

#: a refused scene may cost this many times the Python calls of loading the scene it
#: came from. Measured: 0.78-1.04 times for the refusals below (1146 calls for
#: elements = 4097, 1530 for beam1.mass = 1e-300, against 1476 to load two_link), and
#: 1.0001 for 257 beams; assembling two_link costs 5.2 times its load
LOAD_FACTOR = 1.5


def refused(call, error, *fixes, budget=None):
    """``call()`` raises ``error`` with every fix in its message, in at most ``budget``
    Python calls (if given); returns the message."""
    with hang_guard(), pytest.raises(error) as exc, PythonCalls() as work:
        call()
    if budget is not None:
        assert work.calls <= budget, f"{work.calls} Python calls, more than {budget}"
    message = str(exc.value)
    for fix in fixes:
        assert fix in message, message
    return message


def refused_segment(sim, t_end, *fixes):
    """``sim.advance(t_end)`` is a WorkLimitError with the fixes, and no step ran."""
    work = (sim.time, sim.steps, sim.evaluations)
    message = refused(lambda: sim.advance(t_end), model.WorkLimitError, *fixes)
    assert (sim.time, sim.steps, sim.evaluations) == work
    return message


@pytest.fixture(scope="module")
def load_budget():
    """LOAD_FACTOR times the Python calls of loading two_link, once everything a load and
    an assembly import is imported."""
    load("two_link")
    return LOAD_FACTOR * python_calls(lambda: model.load_scene(SCENES / "two_link.toml"))


# -- solver.max_steps -----------------------------------------------------------------
def test_a_million_second_step_is_refused_before_it_starts():
    sim = model.Simulation(load("two_link"))
    message = refused_segment(sim, 1e6, "solver.max_steps", "shorter communication step",
                              "larger solver.dt")
    assert "4e+09 internal steps" in message  # 1e6 s / 2.5e-4 s
    assert sim.time == 0.0 and sim.steps == 0  # nothing ran
    sim.advance(1e-3)  # and the simulation goes on
    assert sim.steps == 4


def test_a_tiny_dt_is_refused_the_same_way():
    sim = model.Simulation(load("two_link", **{"solver.dt": 1e-12}))
    refused_segment(sim, 1e-3, "1e+09 internal steps", "solver.max_steps")


def test_max_steps_is_a_setting():
    sim = model.Simulation(load("two_link", **{"solver.max_steps": 10}))
    sim.advance(2.5e-3)  # 10 steps of 2.5e-4 s: allowed
    assert sim.steps == 10
    refused_segment(sim, sim.time + 2.6e-3, "11 internal steps", "solver.max_steps = 10")


def test_the_adaptive_method_is_bounded_by_its_largest_step():
    sim = model.Simulation(load("two_link", **{"solver.method": "dopri5"}))
    refused_segment(sim, 1e6, "at least", "solver.max_steps")


def test_the_adaptive_loop_stops_after_max_steps_and_undoes_the_segment():
    """The up-front count is a lower bound for dopri5: tight tolerances take more steps
    than the step cap predicts, and the loop itself stops at solver.max_steps."""
    sim = model.Simulation(load("two_link", **{"solver.method": "dopri5", "solver.rtol": 1e-11,
                                               "solver.atol": 1e-14, "solver.max_steps": 30}))
    assert 1e-3 / sim.integrator.largest_step <= 30  # passes the up-front count
    state = sim.state.copy()
    with pytest.raises(model.WorkLimitError, match="solver.max_steps = 30 steps") as exc:
        sim.advance(1e-3)
    assert "higher solver.max_steps" in str(exc.value)
    assert sim.time == 0.0 and np.array_equal(sim.state, state)
    relaxed = model.Simulation(load("two_link", **{"solver.method": "dopri5",
                                                   "solver.max_steps": 30}))
    relaxed.advance(1e-3)  # the default tolerances need fewer


def test_fine_meshes_are_bounded_by_the_work_in_steps_times_degrees_of_freedom():
    """solver.max_work: a segment within max_steps but of more force evaluations x degrees
    of freedom is refused, with the count and the fixes; a shorter one runs."""
    sim = model.Simulation(load("two_link", **{"beam1.elements": 128, "beam2.elements": 128,
                                               "solver.dt": 1e-7, "solver.max_work": 1e8}))
    dof = 2 * sim.model.arrays.n_free
    assert dof == 512  # 257 nodes, the pinned one prescribed
    # 0.01 s: 1e5 RK4 steps of 4 evaluations x 512 = 2.05e8 > 1e8 (max_steps 2e7 allows it)
    message = refused_segment(sim, 0.01, "solver.max_work = 1e+08", "512 degrees of freedom",
                              "fewer elements", "shorter communication step (at most 0.00488 s)")
    assert "2.05e+08 force evaluations x degrees of freedom" in message
    sim.advance(1e-5)
    assert sim.steps == 100


def test_max_steps_must_be_a_positive_integer():
    for bad in (0, -3, 2.5, "many"):
        with pytest.raises(model.SceneError, match="solver.max_steps"):
            load("two_link", **{"solver.max_steps": bad})


def running_slave(instance_name):
    """The FMU's slave object of the instance of this name (FMPy runs it in this process)."""
    cls = slave_module().slave.Slave
    found = [o for o in gc.get_objects()
             if isinstance(o, cls) and o.instance_name == instance_name]
    assert len(found) == 1, found
    return found[0]


def test_fmu_refuses_a_million_second_step_and_stays_usable():
    s = Slave(fmu_path("two_link"), "work_limit")
    s.init()
    names = output_names(s.md)
    before, sim = s.get(names), running_slave("work_limit").sim
    with hang_guard():
        status = s.step(0.0, 1e6)
    assert status != OK
    assert sim.steps == sim.evaluations == 0 and np.array_equal(s.get(names), before)
    assert any("solver.max_steps" in m and "shorter communication step" in m
               for m in s.errors())
    assert s.step(0.0, 1e-3) == OK
    s.free()


# -- element limit and magnitudes -------------------------------------------------------
@pytest.mark.parametrize("count", [MAX_ELEMENTS + 1, 10 ** 9, 1e20])
def test_element_counts_above_the_limit_are_refused(count, load_budget):
    refused(lambda: model.assemble(model.load_scene(
        SCENES / "two_link.toml", overrides={"beam1.elements": count})), model.SceneError,
        "beam1.elements", str(MAX_ELEMENTS), budget=load_budget)


def test_networks_of_too_many_beams_are_refused():
    from support.models import from_dict
    from model.scene.limits import MAX_BEAMS
    beams = {f"b{i}": {"length": 1.0, "mass": 1.0, "EI": 10.0, "EA": 1e4, "elements": 2}
             for i in range(MAX_BEAMS + 1)}
    joints = {f"j{i}": {"type": "free", "parent": f"b{i - 1}.end", "child": f"b{i}.start"}
              for i in range(1, MAX_BEAMS + 1)}
    joints["pin"] = {"type": "free", "parent": "ground", "at": [0.0, 0.0], "child": "b0.start"}
    raw = {"name": "chain", "beams": beams, "joints": joints}
    # the loader takes the network; assembly refuses it before building anything
    loaded = python_calls(lambda: model.scene_from_dict(copy.deepcopy(raw)))
    refused(lambda: from_dict(raw), model.SceneError, f"more than {MAX_BEAMS}",
            budget=LOAD_FACTOR * loaded)


def test_a_beam_at_the_limit_assembles():
    m = load("two_link", **{"beam1.elements": MAX_ELEMENTS})
    # beam1's nodes but the pinned one, and beam2's but the shared one
    assert m.arrays.n_free == MAX_ELEMENTS + m.scene.beams["beam2"].elements
    assert m.arrays.chol.shape[0] <= 8  # banded: a few diagonals, whatever the length


@pytest.mark.parametrize("key, value", [("beam1.EI", 1e300), ("beam1.EA", 1e300),
                                        ("beam1.length", 1e300), ("beam1.length", 1e308),
                                        ("beam1.mass", 1e-300), ("beam2.mass", 1e300),
                                        ("gravity", 1e300)])
def test_numbers_that_overflow_the_kernels_name_their_key(key, value, load_budget):
    message = refused(lambda: load("two_link", **{key: value}), model.SceneError, key, "float64",
                      budget=load_budget)
    assert "Fix:" in message


def test_stiff_but_representable_beam_gets_the_real_stability_limit():
    """3000 elements per beam: the message gives the tiny stable step, estimated at the
    state before the step (not omega_max = 0 at the blown-up one)."""
    sim = model.Simulation(load("two_link", **{"beam1.elements": 3000,
                                               "beam2.elements": 3000}))
    with pytest.raises(model.DivergenceError, match="above the stability limit") as exc:
        sim.advance(1e-3)
    stated = float(str(exc.value).split("largest stable step is about ")[1].split(" s")[0])
    assert 1e-10 < stated < 1e-8


# -- banded Hermite mass ------------------------------------------------------------------
def dense_hermite_mass(mass, e, idx, coef):
    """The definition, densely: G^T M_h G with G = [I; D] interleaved."""
    n = idx.shape[0]
    rho_e = mass / (n - 1) / 420.0
    Me = rho_e * np.array([[156, 22 * e, 54, -13 * e], [22 * e, 4 * e * e, 13 * e, -3 * e * e],
                           [54, 13 * e, 156, -22 * e], [-13 * e, -3 * e * e, -22 * e, 4 * e * e]])
    Mh = np.zeros((2 * n, 2 * n))
    for k in range(n - 1):
        Mh[2 * k:2 * k + 4, 2 * k:2 * k + 4] += Me
    D = np.zeros((n, n))
    for k in range(n):
        np.add.at(D[k], idx[k], coef[k])
    G = np.zeros((2 * n, n))
    G[0::2] = np.eye(n)
    G[1::2] = D
    return G.T @ Mh @ G


@pytest.mark.parametrize("kind", ["paper", "five_point"])
@pytest.mark.parametrize("n", [3, 4, 5, 6, 9, 33])
def test_banded_hermite_mass_equals_the_dense_definition(kind, n):
    e = 1.3 / (n - 1)
    idx, coef = slope_stencil(n, e, kind)
    dense = dense_hermite_mass(2.0, e, idx, coef)
    banded = hermite_beam_mass(2.0, e, idx, coef).toarray()
    np.testing.assert_allclose(banded, dense, rtol=0, atol=1e-14 * np.max(np.abs(dense)))
    assert np.array_equal(banded != 0, np.abs(dense) > 1e-14 * np.max(np.abs(dense)))


def test_hermite_mass_at_the_limit_is_assembled_without_a_dense_matrix():
    n = MAX_ELEMENTS + 1
    idx, coef = slope_stencil(n, 1.0 / MAX_ELEMENTS, "five_point")
    tracemalloc.start()
    M = hermite_beam_mass(1.0, 1.0 / MAX_ELEMENTS, idx, coef)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert M.nnz <= 11 * n  # a band of 11 diagonals (five-point stencils)
    assert peak < 200 * 8 * n  # O(n): a dense 2n x 2n matrix would be 4 n^2 doubles
