"""FMU instances stepping in parallel threads: throughput, and results bit-identical to
stepping them one after the other.

    python benchmarks/fmu/fmu_threads.py [--fmu FMU] [--steps 2000] [--repeats 3]
                                     [--elements 16] [--baseline REV]

Builds the FMU of scenes/two_link.toml (or takes ``--fmu``) and measures, at a
communication step of 1e-3 s (each step a doStep and a getReal of all outputs):

- FMPy: 1, 2 and 4 threads, each with its own ``FMU2Slave`` instance, all started
  together: the throughput (steps of all instances per wall second) relative to one
  thread, and the process's CPU time over the wall time (how many cores the threads
  kept busy; 1 when one lock serializes them);
- libcosim (libcosimpy): one execution of two slaves against one of one slave, both
  stepped by libcosim's fixed-step algorithm on its thread pool;
- the same for the scene with ``--elements`` elements per beam and the automatic
  step (start values), where the compiled work is a larger part of a step;
- :func:`threaded_matches_sequential`: the outputs after every step of 2 and 4
  instances (each with its own joint2.angle0, so that instances that shared any
  state would differ) stepped in threads, against the same instances stepped one
  after the other.

Wall times on a shared machine: every figure is the best of ``--repeats``, the
thread counts interleaved, and only ratios of one run mean anything.
"""
import argparse
import atexit
import math
import shutil
import sys
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "lib"))  # _setup does the rest
import _setup  # noqa: E402,F401,I001  (the environment: before numpy loads BLAS)
import fmpy
import numpy as np
from fmpy.fmi2 import FMU2Slave
from fmpy.simulation import apply_start_values

H = 1e-3
THREADS = (1, 2, 4)
WARM_UP = 50  # steps run untimed before the timed runs
_UNZIPPED = {}  # FMU path -> its folder, unpacked once per process


def unzipped(fmu):
    """The folder ``fmu`` is unpacked in (once per process, removed at exit)."""
    key = str(Path(fmu).resolve())
    if key not in _UNZIPPED:
        _UNZIPPED[key] = fmpy.extract(key)
        atexit.register(shutil.rmtree, _UNZIPPED[key], ignore_errors=True)
    return _UNZIPPED[key]


class Instance:
    """One FMPy ``FMU2Slave`` of an FMU, started with its own start values."""

    def __init__(self, fmu, name, start=None):
        self.md = fmpy.read_model_description(str(fmu))
        self.unzip = unzipped(fmu)
        self.start = dict(start or {})
        self.outputs = [v.valueReference for v in self.md.modelVariables if v.causality == "output"]
        self.slave = FMU2Slave(guid=self.md.guid, unzipDirectory=self.unzip,
                               modelIdentifier=self.md.coSimulation.modelIdentifier,
                               instanceName=name)
        self.slave.instantiate()
        self.initialized = False

    def restart(self):
        """Back to t = 0 with the start values, initialized."""
        if self.initialized:
            self.slave.reset()
        self.slave.setupExperiment(startTime=0.0)
        left = apply_start_values(self.slave, self.md, self.start)
        if left:
            raise KeyError(f"{', '.join(left)}: not variables of {self.md.modelName}")
        self.slave.enterInitializationMode()
        self.slave.exitInitializationMode()
        self.initialized = True

    def run(self, steps, h=H, record=None):
        """``steps`` doSteps of h, each followed by getReal of all outputs (into row k of
        ``record`` if given)."""
        do_step, get_real, outputs = self.slave.doStep, self.slave.getReal, self.outputs
        for k in range(steps):
            t = k * h
            do_step(currentCommunicationPoint=t, communicationStepSize=(k + 1) * h - t)
            y = get_real(outputs)
            if record is not None:
                record[k] = y

    def free(self):
        if self.initialized:
            self.slave.terminate()
        self.slave.freeInstance()


def in_threads(jobs):
    """Run the callables of ``jobs``, each in its own thread, started together; returns
    (wall seconds, process CPU seconds) from the start to the last one's end. An
    exception in a job is raised here."""
    barrier = threading.Barrier(len(jobs) + 1)
    errors = []

    def work(job):
        barrier.wait()
        try:
            job()
        except BaseException as exc:  # re-raised in the calling thread
            errors.append(exc)

    threads = [threading.Thread(target=work, args=(job,)) for job in jobs]
    for thread in threads:
        thread.start()
    barrier.wait()
    wall, cpu = time.perf_counter(), time.process_time()
    for thread in threads:
        thread.join()
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    if errors:
        raise errors[0]
    return wall, cpu


@dataclass
class Identity:
    """Outputs after every step (instances x steps x outputs), stepped one instance after
    the other and stepped in threads."""
    sequential: np.ndarray
    threaded: np.ndarray

    @property
    def identical(self):
        """Bit for bit (NaN and -0.0 included)."""
        return np.array_equal(self.sequential.view(np.uint64), self.threaded.view(np.uint64))

    def first_difference(self):
        """(instance, step, output index, sequential, threaded) of the first bit that
        differs, or None."""
        bad = np.argwhere(self.sequential.view(np.uint64) != self.threaded.view(np.uint64))
        if not len(bad):
            return None
        i, k, j = bad[0]
        return int(i), int(k), int(j), float(self.sequential[i, k, j]), float(self.threaded[i, k, j])


def threaded_matches_sequential(runs, steps, h=H):
    """Step one FMPy instance per (fmu, start values) of ``runs`` for ``steps`` steps
    of h, first one after the other, then all at once, each in its own thread (the
    same instances, restarted); returns the :class:`Identity` of the outputs after
    every step. Instances of one FMU and of different FMUs may be mixed."""
    instances = [Instance(fmu, f"identity{i}", start) for i, (fmu, start) in enumerate(runs)]
    shape = (len(instances), steps, len(instances[0].outputs))
    if any(len(inst.outputs) != shape[2] for inst in instances):
        raise ValueError("the FMUs of runs have different numbers of outputs")
    sequential, threaded = np.empty(shape), np.empty(shape)
    try:
        for inst, record in zip(instances, sequential):
            inst.restart()
            inst.run(steps, h, record)
        for inst in instances:
            inst.restart()
        in_threads([lambda inst=inst, record=record: inst.run(steps, h, record)
                    for inst, record in zip(instances, threaded)])
    finally:
        for inst in instances:
            inst.free()
    return Identity(sequential, threaded)


def fmpy_scaling(fmu, steps, repeats, start=None, threads=THREADS):
    """{n: (best wall, its process CPU)} for n instances of ``fmu`` in n threads, each
    stepping ``steps`` steps; the counts interleaved within each repeat."""
    instances = [Instance(fmu, f"thread{i}", start) for i in range(max(threads))]
    best = {n: (math.inf, math.inf) for n in threads}
    try:
        for inst in instances:  # untimed first steps: every instance's first-touch costs
            inst.restart()
            inst.run(min(steps, WARM_UP))
        for _ in range(repeats):
            for n in threads:
                for inst in instances[:n]:
                    inst.restart()
                wall, cpu = in_threads([lambda inst=inst: inst.run(steps) for inst in instances[:n]])
                if wall < best[n][0]:
                    best[n] = (wall, cpu)
    finally:
        for inst in instances:
            inst.free()
    return best


def libcosim_execution(fmu, slaves, steps, start=None):
    """(wall, process CPU) of one libcosim execution of ``slaves`` instances of ``fmu``
    stepping ``steps`` steps of H after its first step (which initializes them)."""
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    log_output_level(CosimLogLevel.WARNING)  # else libcosim prints debug lines per FMU
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimSlave import CosimLocalSlave

    step_ns = int(round(H * 1e9))
    ex = CosimExecution.from_step_size(step_ns)
    for i in range(slaves):
        index = ex.add_local_slave(CosimLocalSlave(fmu_path=str(fmu), instance_name=f"arm{i}"))
        variables = {v.name.decode(): v for v in ex.slave_variables(index)}
        for name, value in (start or {}).items():
            set_value = ex.integer_initial_value if isinstance(value, int) else ex.real_initial_value
            set_value(index, variables[name].reference, value)
    if not ex.step(1):
        raise RuntimeError(f"libcosim could not initialize and step {fmu}")
    wall, cpu = time.perf_counter(), time.process_time()
    if not ex.simulate_until((steps + 1) * step_ns):
        raise RuntimeError(f"libcosim stopped before {steps + 1} steps of {fmu}")
    return time.perf_counter() - wall, time.process_time() - cpu


def libcosim_scaling(fmu, steps, repeats, start=None):
    """{slaves: (best wall, its process CPU)} for one execution of 1 and of 2 slaves."""
    best = {1: (math.inf, math.inf), 2: (math.inf, math.inf)}
    libcosim_execution(fmu, 1, min(steps, WARM_UP), start)  # untimed: libcosim's first load
    for _ in range(repeats):
        for n in best:
            wall, cpu = libcosim_execution(fmu, n, steps, start)
            if wall < best[n][0]:
                best[n] = (wall, cpu)
    return best


def scaling_rows(label, best, steps, what):
    """(quantity, value, unit, note) rows of a {n: (wall, cpu)} result."""
    wall1 = best[1][0]
    rows = []
    for n, (wall, cpu) in best.items():
        rows.append((f"{label}: {n} {what}, throughput relative to 1", n * wall1 / wall, "",
                     f"{wall / (n * steps) * 1e6:.3g} us wall per step; cores busy "
                     f"{cpu / wall:.2f}"))
    return rows


def measure(fmus, steps, repeats, elements=None, libcosim=True):
    """Rows for every (label, FMU) of ``fmus``: FMPy thread scaling and libcosim 1 vs 2
    slaves of the scene as built, and with ``elements`` per beam; the bit-identity of
    2 and 4 threaded instances of the first FMU."""
    rows = []
    scenes = [("as built", {})]
    if elements:
        # solver.dt = 0: the step from the finer mesh's highest frequency
        scenes.append((f"{elements} el/beam", {"beam1.elements": elements,
                                               "beam2.elements": elements, "solver.dt": 0.0}))
    for label, fmu in fmus.items():
        for scene, start in scenes:
            rows += scaling_rows(f"{label}, {scene}, FMPy", fmpy_scaling(fmu, steps, repeats, start),
                                 steps, "thread(s)")
            if libcosim:
                rows += scaling_rows(f"{label}, {scene}, libcosim",
                                     libcosim_scaling(fmu, steps, repeats, start), steps,
                                     "slave(s)")
    fmu = next(iter(fmus.values()))
    for n in (2, 4):
        runs = [(fmu, {"joint2.angle0": math.radians(15.0 + 5.0 * i)}) for i in range(n)]
        identity = threaded_matches_sequential(runs, min(steps, 500))
        rows.append((f"{n} instances in threads bit-identical to sequential", str(identity.identical),
                     "", "" if identity.identical else f"first difference {identity.first_difference()}"))
    return rows


def libcosim_available():
    try:
        import libcosimpy  # noqa: F401
        return True
    except ImportError:
        return False


def run(table, args, workdir):
    """Part ``threads`` of benchmarks/performance/performance.py: these rows in its
    table, at 16 elements per beam besides two_link as built."""
    from _models import baseline_fmu, two_link_fmu
    fmus = {"current": two_link_fmu(workdir, args.fmu)}
    if args.baseline:
        fmus[f"baseline {args.baseline}"] = baseline_fmu(args.baseline, workdir)
    steps, repeats = (500, 2) if args.quick else (2000, 5)
    rows = measure(fmus, steps, repeats, elements=16, libcosim=libcosim_available())
    for quantity, value, unit, note in rows:
        table.add("threads", quantity, value, unit, note)
    return rows


def main(argv=None):
    from _models import baseline_fmu, two_link_fmu
    from _results import recorded, results_option
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--fmu", help="use this two_link FMU instead of building one")
    p.add_argument("--steps", type=int, default=2000, help="steps per instance and run")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--elements", type=int, default=16,
                   help="elements per beam of the heavier scene (0: none)")
    p.add_argument("--baseline", help="also measure the FMU built from this git revision")
    results_option(p, "fmu_threads")
    a = p.parse_args(argv)
    with recorded(a.results, "fmu_threads"), \
            tempfile.TemporaryDirectory(prefix="flexbeam_threads_") as tmp:
        fmus = {"current": two_link_fmu(tmp, a.fmu)}
        if a.baseline:
            fmus[f"baseline {a.baseline}"] = baseline_fmu(a.baseline, tmp)
        rows = measure(fmus, a.steps, a.repeats, a.elements, libcosim_available())
        w = max(len(r[0]) for r in rows)
        for q, v, u, note in rows:
            print(f"{q:<{w}}  {v if isinstance(v, str) else f'{v:.3g}':>6}  {note}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
