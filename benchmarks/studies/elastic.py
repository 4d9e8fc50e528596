"""What elastic joints cost: nothing on a scene without them, and their own share on
scenes/elastic_joint.toml.

1. A scene without elastic joints compiles none of their code: the cost per RK4 step of
   two_link (8 elements per beam, its own configuration) in this checkout against
   another checkout of the code (``--baseline DIR``, e.g. ``git worktree add /tmp/main
   main``), each in its own process, the processes alternated ``--rounds`` times, every
   time the best CPU time of the stepping thread.
2. elastic_joint as shipped against the same link on a torque joint with the reflected
   rotor (rotor_inertia J geared N:1): what the motor coordinate, the spring and the
   friction cost per step.

    python benchmarks/studies/elastic.py [--baseline DIR] [--rounds 3] [--results]
"""
import argparse
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "lib"))  # _setup does the rest
import _setup  # noqa: E402,F401,I001  (the environment: before numpy loads BLAS)
from _results import recorded, results_option  # noqa: E402
from _setup import ROOT  # noqa: E402

#: measures one scene's cost per RK4 step in the checkout it runs in (argv: the scene's
#: file, its overrides as name=value, steps): prints microseconds per step (CPU, best of 7)
PROBE = """
import json, math, sys, time
sys.path.insert(0, '.')
import model
path, steps, *sets = sys.argv[1:]
overrides = {k: json.loads(v) for k, v in (s.split('=') for s in sets)}
m = model.assemble(model.load_scene(path, overrides=overrides))
sim = model.Simulation(m)
n, dt = int(steps), sim.integrator.dt
sim.advance(10 * dt)
best = math.inf
for _ in range(7):
    sim.reset()
    c = time.thread_time()
    sim.advance(n * dt)
    best = min(best, time.thread_time() - c)
print(1e6 * best / n)
"""


def step_cost(tree, scene, steps, **overrides):
    """Microseconds per RK4 step of ``scene`` (a path) in the checkout ``tree``."""
    out = subprocess.run([sys.executable, "-c", PROBE, str(scene), str(steps),
                          *(f"{k}={v}" for k, v in overrides.items())], cwd=tree,
                         capture_output=True, text=True,
                         env={**os.environ, "FLEXBEAM_QUIET": "1"})
    if out.returncode:
        raise RuntimeError(f"measuring {scene} in {tree} failed:\n{out.stderr}")
    return float(out.stdout.split()[-1])


def geared_torque_joint(path):
    """elastic_joint.toml with its joint a torque joint geared N:1 to a rotor of the same
    inertia (the elastic joint's rigid limit), written to ``path``."""
    text = (ROOT / "scenes" / "elastic_joint.toml").read_text()
    text = re.sub(r'type = "elastic"', 'type = "torque"', text)
    text = re.sub(r"(?m)^(stiffness|damping) = .*\n", "", text)
    path.write_text(text)
    return path


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline", type=Path, help="another checkout to compare with")
    parser.add_argument("--rounds", type=int, default=3)
    results_option(parser, "elastic")
    args = parser.parse_args()
    scenes = ROOT / "scenes"
    with recorded(args.results, "elastic"):
        eight = {"beam1.elements": 8, "beam2.elements": 8, "solver.dt": 1e-4}
        if args.baseline:
            here, there = [], []
            for _ in range(args.rounds):
                here.append(step_cost(ROOT, scenes / "two_link.toml", 20000, **eight))
                there.append(step_cost(args.baseline, scenes / "two_link.toml", 20000, **eight))
            print(f"two_link, 8 elements per beam, RK4: {min(here):.3f} us per step here, "
                  f"{min(there):.3f} us in {args.baseline}: ratio {min(here) / min(there):.4f} "
                  f"(rounds here {', '.join(f'{t:.3f}' for t in here)}; there "
                  f"{', '.join(f'{t:.3f}' for t in there)})")
        elastic = step_cost(ROOT, scenes / "elastic_joint.toml", 20000)
        with tempfile.TemporaryDirectory() as folder:
            torque = step_cost(ROOT, geared_torque_joint(Path(folder) / "geared.toml"), 20000)
        print(f"elastic_joint (6 elements, RK4): {elastic:.3f} us per step; the same link on "
              f"a geared torque joint with the reflected rotor: {torque:.3f} us: ratio "
              f"{elastic / torque:.3f}")


if __name__ == "__main__":
    main()
