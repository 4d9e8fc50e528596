"""The benchmarks' environment, set up once: import this module first, before numpy.

- BLAS in one thread (before numpy is loaded), for this process and the processes
  it starts: the model's dense algebra is small, and threads only contend;
- this checkout importable (``model``, ``flexbeam_tools``, ``build_fmu``, the tests'
  ``support``), whatever the working directory, and every benchmark module by its
  name, whichever folder of benchmarks/ holds it (lib/, performance/, studies/,
  fmu/): a script starts with benchmarks/lib on its path and imports this first;
- the clock of whole runs.

It imports nothing of the model itself, so that a benchmark of FMUs alone (sweeps)
runs them without this checkout's ``model`` in its process; the models the parts
measure are in ``_models.py``, the writer of the results files in ``_results.py``.
The compiled kernels' disk cache needs nothing here: ``model`` drops it whenever a
source of the package changed (see model/physics/compiled.py).
"""
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
BENCHMARKS = ROOT / "benchmarks"
#: the folders of benchmark modules; tests/: support, the tests' references
FOLDERS = ("lib", "performance", "studies", "fmu")
for _path in (ROOT / "tests", *(BENCHMARKS / f for f in FOLDERS), ROOT):
    if str(_path) not in sys.path:
        sys.path.insert(0, str(_path))

from flexbeam_tools.blas_threads import single_thread_blas  # noqa: E402

single_thread_blas()

PYTHON = sys.executable
#: the clock of whole runs: CPU time of this thread. Everything measured runs in it
#: (numba code, the FMU's runtime and Python slave, Exudyn's C++ with one thread),
#: and on a loaded machine it leaves out the time spent waiting for a core
CLOCK = time.thread_time
