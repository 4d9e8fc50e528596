"""The compiled work of a run alone: ``model.Simulation.advance`` over the whole run in
one segment, with no communication point in between; and (this checkout only) the
compiled segment calls of a co-simulation run, one per communication step, each with
its outputs and checks, called straight (no Python around them but the call).

    python benchmarks/performance/compiled_work.py ROOT SCENE T_END REPEATS

prints the best CPU seconds of the ``model`` package in the checkout ROOT (another
revision's, exported by ``--baseline``), so that it imports nothing of this checkout.
"""
import math
import sys
import time


def compiled_work(model, scene, t_end, repeats):
    """Best CPU seconds of ``Simulation.advance(t_end)`` in one segment from the start
    of ``scene``, with the given ``model`` package (after a warm-up run)."""
    m = model.assemble(model.load_scene(scene))
    model.Simulation(m).advance(t_end)  # compiles or loads the kernels
    best = math.inf
    for _ in range(repeats):
        sim = model.Simulation(m)
        t = time.thread_time()
        sim.advance(t_end)
        best = min(best, time.thread_time() - t)
    return best


def compiled_segments(model, scene, t_end, h, repeats):
    """Best CPU seconds of the ``t_end / h`` compiled segment calls of a run, each from the
    last one's end (the integrator's loop with the segment's checks, undo buffer and
    outputs: what a doStep computes), called directly."""
    from model.run import segment
    m = model.assemble(model.load_scene(scene))
    steps = round(t_end / h)
    best = math.inf
    for k in range(repeats + 1):  # the first: compiles or loads the kernels
        sim = model.Simulation(m)
        loop, args, rec, cnt = sim.integrator._loop, sim.integrator._args, sim.record.rec, \
            sim.record.cnt
        t = time.thread_time()
        for j in range(steps):
            rec[segment.R_START] = j * h
            rec[segment.R_END] = (j + 1) * h
            loop(*args)
            cnt[segment.C_OPEN] = 0
        if k:
            best = min(best, time.thread_time() - t)
    return best


if __name__ == "__main__":
    root, scene, t_end, repeats = sys.argv[1], sys.argv[2], float(sys.argv[3]), int(sys.argv[4])
    sys.path.insert(0, root)
    import model as model_of_root
    if not model_of_root.__file__.startswith(root):
        sys.exit(f"imported {model_of_root.__file__}, not the model package of {root}")
    print(compiled_work(model_of_root, scene, t_end, repeats))
