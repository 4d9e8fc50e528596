"""The benchmarks' environment, set up once: import this module first.

- BLAS in one thread (before numpy is loaded), for this process and the processes
  it starts: the model's dense algebra is small, and threads only contend;
- this checkout importable (``model``, ``sweeps``, ``build_fmu``), whatever the
  working directory, and the other benchmark modules beside this one;
- the shared settings: the paper's example, the two discretisations compared, the
  clock of whole runs, and the steps placed relative to the stability limit.

The compiled kernels' disk cache needs nothing here: ``model`` drops it whenever
a source of the package changed (see model/compiled.py).
"""
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BENCHMARKS = ROOT / "benchmarks"
for _path in (BENCHMARKS, ROOT):
    if str(_path) not in sys.path:
        sys.path.insert(0, str(_path))

from blas_threads import single_thread_blas  # noqa: E402

single_thread_blas()

import model  # noqa: E402
from model.integrators import METHODS  # noqa: E402
from model.stability import step_limit  # noqa: E402

SCENE = ROOT / "scenes" / "two_link.toml"
PYTHON = sys.executable
#: the paper's discretisation and the project's default one (overrides of the scene)
DISCRETISATIONS = {
    "paper": {"bending": "paper", "mass_matrix": "consistent", "axial": "chord"},
    "default": {},  # five_point, hermite, stretch
}
TIP = ("beam2.tip.x", "beam2.tip.y")
#: the clock of whole runs: CPU time of this thread. Everything measured runs in it
#: (numba code, the FMU's Python through pythonfmu, Exudyn's C++ with one thread),
#: and on a loaded machine it leaves out the time spent waiting for a core
CLOCK = time.thread_time


def load(elements=None, disc="default", scene=SCENE, **overrides):
    """The assembled model of ``scene`` (default two_link) with ``elements`` per beam
    and discretisation ``disc``, plus any other overrides by parameter name."""
    ov = dict(DISCRETISATIONS[disc])
    if elements is not None:
        beams = model.load_scene(scene).beams
        ov.update({f"{b}.elements": elements for b in beams})
    ov.update(overrides)
    return model.assemble(model.load_scene(scene, overrides=ov))


def limit(m, method="rk4"):
    """Largest stable fixed step of an explicit ``method`` for model ``m`` at its
    initial state (the package's own estimate: omega_max and the method's bound)."""
    sim = model.Simulation(m)
    return step_limit(m, METHODS[method], sim.work, sim.state)


def warm_up(discretisations=DISCRETISATIONS, methods=METHODS):
    """Compile (or load from the cache) every method's loop for each discretisation,
    so that no timing includes it."""
    for disc in discretisations:
        for method in methods:
            model.simulate(load(4, disc), 2e-3, method, 1e-4, 1e-3)


def two_link_fmu(workdir, given=None):
    """The two_link FMU: ``given`` if not None, else built (once) into workdir."""
    if given is not None:
        return Path(given)
    fmu = Path(workdir) / "two_link.fmu"
    if not fmu.exists():
        subprocess.run([PYTHON, str(ROOT / "build_fmu.py"), str(SCENE), "-o", str(fmu)],
                       check=True, capture_output=True, text=True)
    return fmu
