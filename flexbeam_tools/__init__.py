"""The tools above the model and its FMU: the command lines, the plots, the sweeps.
Nothing here is shipped in an FMU (an FMU carries ``model`` and the slave only).

- cli.py: ``flexbeam`` (``python -m model``): simulate or linearize a scene;
- plotting.py: the plots of a run;
- schema_doc.py: the reference table of scene keys, rendered from the schema;
- run_fmu.py: ``flexbeam-run`` (``python run_fmu.py``): simulate an FMU with FMPy;
- sweep/: parameter sweeps over an FMU, one instance per worker (its command line,
  ``flexbeam-sweep`` or ``python sweep.py``, is sweep/cli.py);
- cosim.py: FMUs connected in a loop, stepped in FMPy or in libcosim (from an OSP
  system structure file), and the examples' pythonfmu controllers built and validated;
- pythonfmu_description.py: what pythonfmu's model description of those lacks (units,
  initial unknowns), a file of their FMUs' resources;
- blas_threads.py: one BLAS thread.

Importing this package sets one BLAS thread (blas_threads.py) before any tool loads
numpy: the libraries read the setting once, when they are loaded.
"""
from .blas_threads import single_thread_blas

single_thread_blas()
