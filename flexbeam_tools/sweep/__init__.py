"""Parameter sweeps over an FMI 2.0 or 3.0 co-simulation FMU with FMPy.

    from flexbeam_tools.sweep import run_sweep
    result = run_sweep("build/two_link.fmu", {"beam1.EI": "1e2:1e4:5:log"},
                       outputs=["beam2.flex.displacement", "joint2.angle"], t_end=1.0)
    result["beam2.flex.displacement.max"]      # a column as a numpy array
    print(result.failure_report())

Data flows one way::

    SPEC strings -> spec (typed values, case grid) -> backends (serial | processes | dask)
      -> runner (one FMU instance per worker, reset between cases) -> results (table, files, plot)
"""
from __future__ import annotations

import time

from ..progress import Progress
from .backends import BACKENDS, run_backend
from .results import (SweepResult, build_result, failure_report, plot_summary, read_csv,
                      read_npz, write_csv, write_npz, write_series_csv, write_table)
from .runner import FMURunner, Settings, make_settings
from .signals import read_input_csv
from .spec import (SpecError, build_grid, combine, parse_spec, read_cases_csv, resolve_params,
                   resolve_values)

__all__ = ["run_sweep", "SweepResult", "SpecError", "FMURunner", "Settings", "BACKENDS",
           "parse_spec", "build_grid", "plot_summary", "write_csv", "write_npz", "read_csv",
           "read_npz", "write_series_csv", "write_table", "failure_report", "read_input_csv",
           "read_cases_csv", "make_cases", "make_settings"]


def make_cases(model_description, params=None, cases=None):
    """The typed cases of a sweep: the grid of ``params`` ({name: SPEC or values})
    crossed with the explicit list ``cases`` ([{name: value}]); returns
    (parameter names, [(index, values)])."""
    grid = build_grid(resolve_params(params, model_description)) if params else None
    listed = [resolve_values(c, model_description) for c in cases] if cases else None
    if not grid and not listed:
        raise SpecError("nothing to sweep: give params (a grid) and/or cases (a list)")
    combined = combine(listed, grid)
    names = []
    for c in combined:
        names += [n for n in c if n not in names]
    return names, list(enumerate(combined))


def run_sweep(fmu, params=None, *, cases=None, outputs=None, t_end=None, start_time=None,
              output_interval=None, start_values=None, input=None, backend="processes",
              workers=None, scheduler=None, client=None, series=False, progress=True):
    """Run a sweep over ``fmu`` and return a :class:`SweepResult` (the table, and the
    time series when ``series=True``).

    params        {name: SPEC string ("0,0.1,0.26", "1e2:1e4:9:log") or list of values};
                  several make a grid (the first varies slowest)
    cases         a list of start-value sets [{name: value}] (crossed with the grid)
    outputs       output names (list or "a,b"); default: all outputs
    t_end, start_time, output_interval   default: the FMU's DefaultExperiment
    start_values  {name: value} set in every case
    input         input signals: a structured array (``time`` + input columns) or a CSV path
    backend       "serial", "processes" (default) or "dask" (scheduler/client, or a new
                  LocalCluster of ``workers`` processes)
    """
    from fmpy import read_model_description

    if scheduler or client is not None:
        backend = "dask"
    if backend not in BACKENDS:
        raise SpecError(f"unknown backend '{backend}'; choose one of {', '.join(BACKENDS)}")
    try:
        md = read_model_description(str(fmu), validate=False)
    except Exception as exc:
        raise SpecError(f"{fmu}: not a readable FMU ({type(exc).__name__}: {exc})") from None
    if isinstance(input, str) or hasattr(input, "__fspath__"):
        input = read_input_csv(input)
    settings = make_settings(md, outputs=outputs, t_end=t_end, start_time=start_time,
                             output_interval=output_interval, start_values=start_values,
                             input=input, keep_series=series)
    names, case_list = make_cases(md, params, cases)

    bar = Progress(len(case_list), "cases", "sweep", quiet=not progress)
    done = [0]

    def callback(result):
        done[0] += 1
        bar(done[0])

    start = time.perf_counter()
    try:
        results = run_backend(backend, str(fmu), case_list, settings, workers=workers,
                              scheduler=scheduler, client=client, callback=callback)
    finally:
        bar.close()
    wall = time.perf_counter() - start
    info = {"fmu": str(fmu), "backend": backend, "workers": workers, "wall_time": wall,
            "cases": len(case_list), "failed": sum(r["status"] != "ok" for r in results),
            "t_end": settings.stop_time, "output_interval": settings.output_interval}
    return build_result(results, names, settings.outputs, keep_series=series, info=info)
