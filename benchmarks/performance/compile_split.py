"""What a first run compiles, and for how long: a fresh process with an empty numba cache
runs a scene's first ``Simulation(...).advance(0.1)`` and records numba's compile events
(``numba.core.event``), function by function: the CPU seconds of each compile itself
(exclusive: without the compiles it started for its callees) and with them (inclusive).
Beside it, what one entry point costs whatever it does: an empty one of the model's arrays
(by reference, as the kernels take them), of the same fields as a plain tuple (by value,
numba's way), and of two floats.

    python benchmarks/performance/compile_split.py [--scene scenes/two_link.toml]
                                                  [--method rk4] [--results]
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "lib"))  # _setup does the rest
import _setup  # noqa: E402,F401,I001  (the environment: before numpy loads BLAS)
from _results import recorded, results_option  # noqa: E402
from _setup import PYTHON, ROOT  # noqa: E402

PROBE = r'''
import collections, json, sys, time
from numba.core import event
import model
from model.physics.compiled import jit

spent = collections.defaultdict(lambda: [0.0, 0.0, 0])  # name: exclusive, inclusive, count
stack = []


class Compiles(event.Listener):
    def on_start(self, ev):
        f = ev.data["dispatcher"].py_func
        module = (f.__module__ or "").rpartition(".")[2] or "(generated)"
        stack.append([f"{module}.{f.__qualname__}", time.process_time(), 0.0])

    def on_end(self, ev):
        name, start, nested = stack.pop()
        took = time.process_time() - start
        entry = spent[name]
        entry[0] += took - nested
        entry[1] += took
        entry[2] += 1
        if stack:
            stack[-1][2] += took


m = model.assemble(model.load_scene(sys.argv[1], overrides={"solver.method": sys.argv[2]}))
start = time.process_time()
with event.install_listener("numba:compile", Compiles()):
    model.Simulation(m).advance(0.1)
total = time.process_time() - start


@jit
def empty_of_arrays(A, x):
    return x


@jit
def empty_of_fields(fields, x):
    return x


@jit
def empty_of_floats(x, y):
    return x


def cpu(call, *args):
    t = time.process_time()
    call(*args)
    return time.process_time() - t


floats = cpu(empty_of_floats, 1.0, 2.0)  # first: numba's own first compile paid here
arrays = cpu(empty_of_arrays, m.arrays, 1.0)
by_value = cpu(empty_of_fields, tuple(m.arrays), 1.0)
fields = len(m.arrays)
print(json.dumps({"total": total, "spent": spent, "arrays": arrays, "by_value": by_value,
                  "floats": floats, "fields": fields}))
'''


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--scene", default="scenes/two_link.toml")
    p.add_argument("--method", default="rk4")
    results_option(p, "compile_split")
    args = p.parse_args(argv)
    with recorded(args.results, "compile_split"), \
            tempfile.TemporaryDirectory(prefix="flexbeam_compile_") as tmp:
        env = dict(os.environ, NUMBA_CACHE_DIR=tmp, FLEXBEAM_NO_CACHE="1")
        out = subprocess.run([PYTHON, "-c", PROBE, args.scene, args.method], cwd=ROOT,
                             env=env, capture_output=True, text=True, check=True)
        got = json.loads(out.stdout.strip().splitlines()[-1])
        print(f"{args.scene}, {args.method}: the first Simulation.advance(0.1), an empty "
              f"kernel cache: {got['total']:.1f} s CPU\n")
        print(f"{'function (module.name)':<34} {'compiles':>8} {'own [s]':>8} "
              f"{'with callees [s]':>17}")
        rows = sorted(got["spent"].items(), key=lambda kv: -kv[1][0])
        for name, (own, inclusive, count) in rows:
            if own >= 0.1:
                print(f"{name:<34} {count:>8} {own:>8.2f} {inclusive:>17.2f}")
        rest = [r for r in rows if r[1][0] < 0.1]
        print(f"{'the other ' + str(len(rest)) + ' functions':<34} "
              f"{sum(r[1][2] for r in rest):>8} {sum(r[1][0] for r in rest):>8.2f}")
        print(f"\none entry point that does nothing, compiled: of the model's arrays "
              f"({got['fields']} fields, by reference) {got['arrays']:.2f} s, of the same "
              f"fields as a plain tuple (passed by value) {got['by_value']:.2f} s, of two "
              f"floats {got['floats']:.3f} s")


if __name__ == "__main__":
    main()
