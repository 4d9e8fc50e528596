"""What an evaluation costs as the mesh grows, here against another checkout: two_link
under ``bending = "five_point"`` at 8, 32, 128 and 256 elements per beam, microseconds
per evaluation in the compiled RK4 loop (a step is four), each checkout in its own
processes, alternated ``--rounds`` times, the best of each. Made to see whether the
kernels taking the model's arrays by reference (model/physics/compiled.py, Passing)
cost anything where the inner loops are long.

    python benchmarks/studies/mesh_cost.py --baseline DIR [--rounds 3] [--results]

``DIR``: another checkout, e.g. ``git worktree add /tmp/before 3f9ebd5``.
"""
import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "lib"))  # _setup does the rest
import _setup  # noqa: E402,F401,I001  (the environment: before numpy loads BLAS)
from _results import recorded, results_option  # noqa: E402
from _setup import ROOT  # noqa: E402
from elastic import step_cost  # noqa: E402

#: elements per beam, and the RK4 steps each measurement takes (about 0.1 s of work)
MESHES = {8: 20000, 32: 6000, 128: 1500, 256: 800}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline", type=Path, required=True,
                        help="another checkout to compare with")
    parser.add_argument("--rounds", type=int, default=3)
    results_option(parser, "mesh_cost")
    args = parser.parse_args()
    scene = ROOT / "scenes" / "two_link.toml"
    with recorded(args.results, "mesh_cost"):
        print(f"{'elements per beam':>17}  {'here [us]':>9}  {'baseline [us]':>13}  ratio")
        for elements, steps in MESHES.items():
            settings = {"bending": '"five_point"', "beam1.elements": elements,
                        "beam2.elements": elements, "solver.method": '"rk4"',
                        "solver.dt": 1e-7}
            here, there = [], []
            for _ in range(args.rounds):
                here.append(step_cost(ROOT, scene, steps, **settings) / 4)
                there.append(step_cost(args.baseline, scene, steps, **settings) / 4)
            print(f"{elements:>17}  {min(here):>9.3f}  {min(there):>13.3f}  "
                  f"{min(here) / min(there):.3f}")


if __name__ == "__main__":
    main()
