"""What a doStep of the two_link FMU costs besides its compiled work, host by host.

    python benchmarks/fmu/fmu_overhead.py [--repeats N] [--fmu FMU] [--baseline REV]

Builds the FMU of scenes/two_link.toml (build_fmu.py; or takes ``--fmu``) and runs it
2 s at a communication step of 1e-3 s, each step a doStep and a getReal of all its
outputs, in three hosts, against the compiled work alone:

(a) ``fmpy.simulate_fmu`` (per step: a 2 s run minus a 1-step run, which leaves out
    extracting and instantiating);
(b) FMPy's ``FMU2Slave.doStep`` and ``getReal`` in a tight Python loop;
(c) a C host (benchmarks/fmu/native/step_timer.c) that times the steps with clock_gettime;
(d) the compiled work: ``model.Simulation.advance`` over the 2 s in one segment,
    divided per 1 ms of simulated time (the integration alone, with no communication
    point in between).

The differences are what each layer adds: (c) - (d) the FMU's own cost per step
besides its compiled work (runtime, slave, outputs, checks), (b) - (c) FMPy's
wrappers and ctypes, (a) - (b) FMPy's simulation loop and recorder. The FMPy floor,
a native C FMU with as many outputs that does no work (benchmarks/fmu/native/floor_fmu.c),
runs in the same hosts: what the host itself costs. Also the whole runs: simulate_fmu
against the direct ``model.simulate`` of the same scene.

``--baseline REV`` builds the FMU of an older revision (its own build_fmu.py and
sources, exported with git archive) and measures it beside this checkout's, its
compiled work in a process of its own with that revision's ``model``, so that a
speed-up compares two builds measured together.

Times are the CPU time of the working thread (best of several repeats, the runs
interleaved); the C host reports its thread's CPU time too.
"""
import argparse
import math
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "lib"))  # _setup does the rest
import _setup  # noqa: E402,F401,I001  (the environment: before numpy loads BLAS)
import fmpy

import model
from _models import SCENE, baseline_fmu, baseline_tree, two_link_fmu
from _results import recorded, results_option
from _setup import BENCHMARKS, CLOCK, PYTHON
from compiled_work import compiled_segments, compiled_work
from fmu_threads import Instance
from native_fmus import build_floor, c_host_step

T_END, H = 2.0, 1e-3
N = int(round(T_END / H))

def baseline_compiled_work(rev, workdir, repeats):
    _, tree = baseline_tree(rev, workdir)
    r = subprocess.run([PYTHON, str(BENCHMARKS / "performance" / "compiled_work.py"), str(tree),
                        str(tree / "scenes" / "two_link.toml"), repr(T_END), str(repeats)],
                       capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"the compiled work of --baseline {rev} failed:\n{r.stderr[-1500:]}")
    return float(r.stdout.split()[-1])


def measure(fmu, repeats, workdir, baseline=None):
    """Seconds per run of every measurement, keyed by (label, what); labels "current",
    "floor" and, with ``baseline``, "baseline"."""
    fmus = {"current": Path(fmu)}
    if baseline:
        fmus["baseline"] = baseline_fmu(baseline, workdir)
    n_outputs = sum(v.causality == "output" for v in fmpy.read_model_description(str(fmu)).modelVariables)
    fmus["floor"] = build_floor(workdir, n_outputs)
    instances = {label: Instance(path, f"overhead_{label}") for label, path in fmus.items()}

    def simulate_fmu(path, stop):
        return lambda: fmpy.simulate_fmu(str(path), stop_time=stop, output_interval=H,
                                         validate=False)

    def stepping(inst):
        def run():
            inst.restart()
            t = CLOCK()
            inst.run(N)
            return CLOCK() - t  # the steps only
        return run

    def direct(stop):  # as the FMU does: scene, model, Simulation, segments
        return lambda: model.simulate(model.assemble(model.load_scene(SCENE)), stop, interval=H)

    runs = {("current", "direct"): direct(T_END), ("current", "direct_1"): direct(H)}
    for label, path in fmus.items():
        runs[(label, "simulate_fmu")] = simulate_fmu(path, T_END)
        runs[(label, "simulate_fmu_1")] = simulate_fmu(path, H)
        runs[(label, "fmu2slave")] = stepping(instances[label])
    for fn in runs.values():
        fn()  # warm: compiled code, the FMU's model copies, imports
    t = {key: math.inf for key in runs}
    for _ in range(repeats):  # interleaved: the machine's load affects all alike
        for key, fn in runs.items():
            start = CLOCK()
            inner = fn()
            t[key] = min(t[key], inner if isinstance(inner, float) else CLOCK() - start)
    for inst in instances.values():
        inst.free()
    for label, path in fmus.items():
        try:
            t[(label, "c_host")] = c_host_step(workdir, path, N, H, repeats)[0] * N
        except RuntimeError as exc:  # a revision whose linux64 binary needs libpython loaded
            if label != "baseline":
                raise
            print(f"fmu_overhead: the baseline's FMU does not run in the C host: {exc}",
                  file=sys.stderr)
    t[("current", "compiled")] = compiled_work(model, SCENE, T_END, repeats)
    t[("current", "segments")] = compiled_segments(model, SCENE, T_END, H, repeats)
    if baseline:
        t[("baseline", "compiled")] = baseline_compiled_work(baseline, workdir, repeats)
    return t


def rows(t):
    """(quantity, value, unit, note) rows of the times ``measure`` returned."""
    us = lambda seconds, steps=N: seconds / steps * 1e6  # noqa: E731

    def per_step(label):
        s = {"a": us(t[(label, "simulate_fmu")] - t[(label, "simulate_fmu_1")], N - 1),
             "b": us(t[(label, "fmu2slave")])}
        s.update({k: us(t[(label, key)]) for k, key in (("c", "c_host"), ("d", "compiled"),
                                                        ("e", "segments"))
                  if (label, key) in t})
        return s

    out = [("fmpy.simulate_fmu, 2 s", t[("current", "simulate_fmu")] * 1e3, "ms",
            "extract + instantiate + 2000 doStep"),
           ("direct model.simulate, 2 s", t[("current", "direct")] * 1e3, "ms",
            "Simulation + 2000 segments"),
           ("ratio simulate_fmu / direct (whole run)",
            t[("current", "simulate_fmu")] / t[("current", "direct")], "", "goal <= 1.3"),
           ("ratio simulate_fmu / direct (stepping)",
            (t[("current", "simulate_fmu")] - t[("current", "simulate_fmu_1")])
            / (t[("current", "direct")] - t[("current", "direct_1")]), "",
            "2 s run minus a 1-step run")]
    floor = per_step("floor")
    for label in ("current", "baseline"):
        if (label, "simulate_fmu") not in t:
            continue
        s = per_step(label)
        out += [(f"{label}: per step (a) simulate_fmu", s["a"], "us", "doStep + getReal(all)"),
                (f"{label}: per step (b) FMU2Slave loop", s["b"], "us", "doStep + getReal(all)")]
        if "c" in s:
            out.append((f"{label}: per step (c) C host", s["c"], "us", "doStep + getReal(all)"))
        out.append((f"{label}: per step (d) compiled work", s["d"], "us/ms",
                    "Simulation.advance(2 s) in one segment / 2000"))
        if "e" in s:
            out += [(f"{label}: per step (e) compiled segment call", s["e"], "us",
                     "the step's compiled call alone (its outputs and checks in)"),
                    (f"{label}: split (e) - (d) outputs and checks per step", s["e"] - s["d"],
                     "us", "compiled, and numba's call")]
            if "c" in s:
                out.append((f"{label}: split (c) - (e) runtime and slave, C host",
                            s["c"] - s["e"], "us", "Python and C around the compiled call"))
        if "c" in s:
            out += [(f"{label}: split (c) - (d) besides the compiled work, C host",
                     s["c"] - s["d"], "us", "goal <= 2"),
                    (f"{label}: split (b) - (c) FMPy FMU2Slave + ctypes", s["b"] - s["c"], "us",
                     "")]
        out += [(f"{label}: split (b) - (d) besides the compiled work, FMU2Slave loop",
                 s["b"] - s["d"], "us", ""),
                (f"{label}: split (a) - (b) FMPy simulate_fmu loop", s["a"] - s["b"], "us", ""),
                (f"{label}: (a) minus the floor's (a)", s["a"] - floor["a"], "us",
                 "what this FMU costs in simulate_fmu beyond an FMU that does nothing")]
    out += [(f"floor: per step ({k}) {name}", floor[k], "us", "native C FMU, no work")
            for k, name in (("a", "simulate_fmu"), ("b", "FMU2Slave loop"), ("c", "C host"))]
    if ("baseline", "simulate_fmu") in t:
        out.append(("baseline: fmpy.simulate_fmu, 2 s", t[("baseline", "simulate_fmu")] * 1e3,
                    "ms", "extract + instantiate + 2000 doStep"))
        out.append(("ratio simulate_fmu 2 s, current / baseline",
                    t[("current", "simulate_fmu")] / t[("baseline", "simulate_fmu")], "",
                    "both measured in this run"))
    return out


def table(t):
    lines = rows(t)
    w = max(len(r[0]) for r in lines)
    text = [f"{'quantity':<{w}}  {'value':>9}  {'unit':<7}  note", "-" * (w + 40)]
    text += [f"{q:<{w}}  {v:>9.3g}  {u:<7}  {note}".rstrip() for q, v, u, note in lines]
    return "\n".join(text)


def run(table, args, workdir):
    """Part ``fmu`` of benchmarks/performance/performance.py: these rows in its table."""
    fmu = two_link_fmu(workdir, args.fmu)
    table.add("fmu", "FMU", fmu.name if args.fmu is None else str(fmu))
    if args.baseline:
        table.add("fmu", "baseline", args.baseline, "", "its FMU measured beside this one")
    t = measure(fmu, 3 if args.quick else 7, workdir, args.baseline)
    for quantity, value, unit, note in rows(t):
        table.add("fmu", quantity, value, unit, note)
    return t


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--fmu", help="use this two_link FMU instead of building one")
    p.add_argument("--baseline", help="also measure the FMU built from this git revision")
    results_option(p, "fmu_overhead")
    args = p.parse_args(argv)
    with recorded(args.results, "fmu_overhead"), \
            tempfile.TemporaryDirectory(prefix="flexbeam_overhead_") as tmp:
        t = measure(two_link_fmu(tmp, args.fmu), args.repeats, tmp, args.baseline)
        print(table(t))


if __name__ == "__main__":
    main()
