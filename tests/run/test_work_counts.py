"""Work counts of the hot path (never wall times): force evaluations per step and per
segment, and no memory allocated by the compiled loops (benchmarks/performance/performance.py
measures the times)."""
import tracemalloc

import numpy as np
import pytest

import model
from model.physics.kernels import evaluate
from model.run.segment import C_OPEN, R_END, R_START, R_TIME

from support.models import load


@pytest.mark.parametrize("method, per_step, per_segment", [("rk4", 4, 0), ("verlet", 1, 1)])
def test_evaluations_per_step(method, per_step, per_segment):
    sim = model.Simulation(load("two_link"), method, 2e-4)
    for k in range(1, 11):
        sim.advance(k * 1e-3)  # 5 internal steps per 1e-3 segment
    assert sim.steps == 50
    assert sim.evaluations == 50 * per_step + 10 * per_segment


def _allocated(fn, repeats):
    """Net and peak bytes that Python's and numpy's allocators hand out while fn runs."""
    fn()  # warm: lazy imports, caches
    tracemalloc.start()
    try:
        before, _ = tracemalloc.get_traced_memory()
        tracemalloc.reset_peak()
        for _ in range(repeats):
            fn()
        after, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    return after - before, peak - before


@pytest.mark.parametrize("method", ["rk4", "verlet"])
def test_compiled_loop_allocates_nothing(method):
    m = load("two_link", **{"beam1.elements": 8, "beam2.elements": 8})
    sim = model.Simulation(m, method, 1e-5)
    integ, S = sim.integrator, sim.record

    def segment():  # 100 steps of 1e-5 s, the compiled loop alone (checks and outputs in)
        S.rec[R_START] = S.rec[R_TIME]
        S.rec[R_END] = S.rec[R_TIME] + 1e-3
        integ._loop(*integ._args)
        S.cnt[C_OPEN] = 0

    net, peak = _allocated(segment, 100)
    # the loops are compiled without numba's runtime (_nrt=False): they cannot allocate
    # arrays; the status int coming back is a small cached Python int (and the request's
    # numpy scalars come and go)
    assert net == 0 and peak < 256
    assert sim.steps == 100 * 101


def test_evaluate_allocates_nothing():
    m = load("two_link")
    sim = model.Simulation(m)
    q, v, phi = (sim.state[m.slice_q].copy(), sim.state[m.slice_v].copy(),
                 sim.state[m.slice_phi].copy())
    from model.physics.compiled import entry_point
    ev = entry_point(evaluate, m.arrays, sim.work, 0.0, q, v, sim.u, phi, False)
    net, peak = _allocated(lambda: ev(m.arrays, sim.work, 0.0, q, v, sim.u, phi, False), 200)
    assert net == 0 and peak < 1024  # only the returned tuple of three floats


def test_advance_does_not_grow_memory():
    sim = model.Simulation(load("two_link"))
    t = [0.0]

    def segment():
        t[0] += 1e-3
        sim.advance(t[0])

    net, _ = _allocated(segment, 500)
    assert net < 4096  # per-segment temporaries are released: no growth with segments
    assert np.all(np.isfinite(sim.outputs))
