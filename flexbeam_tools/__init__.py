"""The command-line tools around the FMU, and what they share with the model's own
command line:

- run.py: ``flexbeam-run`` (``python run_fmu.py``), simulate an FMU with FMPy;
- sweep.py: ``flexbeam-sweep`` (``python sweep.py``), parameter sweeps over an FMU
  (the ``sweeps`` package);
- signal_csv.py: the input-signal CSV reader of these and of ``flexbeam simulate``;
- blas_threads.py: one BLAS thread, set before numpy loads.

Nothing here is shipped in an FMU (an FMU carries ``model`` and the slave only), and
this module imports nothing: blas_threads must run before numpy is loaded.
"""
