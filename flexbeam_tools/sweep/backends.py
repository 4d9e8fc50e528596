"""Where cases run: in this process, in a local pool of processes, or on Dask.

Each backend takes the FMU path, a list of cases ``[(index, {name: value})]``
and :class:`~flexbeam_tools.sweep.runner.Settings`, and returns the result dicts in case
order. Every worker (a process; Python FMUs hold the GIL, so threads would not
run in parallel) extracts and instantiates the FMU once, on its first case, and
resets it between cases (:func:`flexbeam_tools.sweep.runner.cached_runner`).

Cases are sent one by one (not in fixed partitions as in FMPy's
``dask.bag.map_partitions`` example) so that the progress bar moves per case
and a slow corner of the grid does not hold back one partition; a case costs
~0.1 s, far more than the ~1 ms of scheduling per task.
"""
from __future__ import annotations

import contextlib
import os

from ..blas_threads import SINGLE_THREAD, single_thread_blas

from .runner import FMUBlob, cached_runner, empty_result

BACKENDS = ("serial", "processes", "dask")


def run_serial(fmu_path, cases, settings, callback=None, **_):
    """All cases in this process, on one FMU instance."""
    from .runner import FMURunner
    results = []
    with FMURunner(fmu_path) as runner:
        for index, values in cases:
            results.append(runner.run_case(index, values, settings))
            if callback:
                callback(results[-1])
    return results


# -- a local pool of processes ------------------------------------------------
_WORKER = {}


def _init_process(fmu_path, settings):
    _WORKER["fmu"], _WORKER["settings"] = fmu_path, settings
    try:
        cached_runner(fmu_path)  # extract + instantiate now, not inside the first case
    except Exception as exc:  # reported per case, instead of a broken pool
        _WORKER["error"] = f"cannot load the FMU in worker {os.getpid()}: " \
                           f"{type(exc).__name__}: {exc}"


def _process_case(case):
    index, values = case
    if "error" in _WORKER:
        result = empty_result(index, values)
        result["message"] = _WORKER["error"]
        return result
    return cached_runner(_WORKER["fmu"]).run_case(index, values, _WORKER["settings"])


@contextlib.contextmanager
def _single_thread_workers():
    """BLAS in one thread in the processes started inside (each loads it with numpy when
    it starts); this process's own environment is restored afterwards. Dask's nanny
    sets the same variables for its workers by default."""
    saved = {k: os.environ.get(k) for k in SINGLE_THREAD}
    single_thread_blas()
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def run_processes(fmu_path, cases, settings, workers=None, callback=None, **_):
    """A pool of ``workers`` fresh (spawned) processes, one FMU instance each."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed
    from concurrent.futures.process import BrokenProcessPool

    workers = max(1, min(workers or os.cpu_count() or 1, len(cases)))
    with _single_thread_workers():
        ctx = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_init_process,
                                 initargs=(os.path.abspath(fmu_path), settings)) as pool:
            futures = {pool.submit(_process_case, case): case for case in cases}

            def failure(exc):
                if isinstance(exc, BrokenProcessPool):
                    return f"worker process died ({exc}); the FMU may have crashed the process"
                return f"worker error: {type(exc).__name__}: {exc}"
            return _collect(futures, as_completed(futures), failure, cases, callback)


def _collect(futures, completed, failure, cases, callback):
    """The results of ``futures`` ({future: case}) as they complete, in case order; a
    future that raised becomes a failed case whose message is ``failure(exception)``."""
    results = {}
    for future in completed:
        index, values = futures[future]
        try:
            result = future.result()
        except Exception as exc:
            result = empty_result(index, values)
            result["message"] = failure(exc)
        results[index] = result
        if callback:
            callback(result)
        release = getattr(future, "release", None)  # a Dask future: free it on the cluster
        if release is not None:
            release()
    return [results[index] for index, _ in cases]


# -- Dask -----------------------------------------------------------------------
def _dask_case(key, settings, case):
    from .runner import _RUNNERS
    index, values = case
    runner = _RUNNERS.get(key)
    if runner is None:
        raise RuntimeError("the FMU is not loaded on this worker (the sweep's worker plugin "
                           "did not run here)")
    return runner.run_case(index, values, settings)


def _fmu_plugin(blob):
    from dask.distributed import WorkerPlugin

    class SweepFMU(WorkerPlugin):
        """Loads the FMU on each worker from its main thread (setup runs on the worker's
        event loop), and frees it there when the sweep unregisters the plugin."""
        name = f"sweep-fmu-{blob.sha256[:16]}"

        def __init__(self):
            self.blob = blob

        def setup(self, worker):
            cached_runner(self.blob)

        def teardown(self, worker):
            from .runner import _RUNNERS
            runner = _RUNNERS.pop(self.blob.sha256, None)
            if runner is not None:
                runner.close()

    return SweepFMU()


def dask_client(scheduler=None, workers=None):
    """A Client on ``scheduler`` (an address such as tcp://host:8786), or on a new
    LocalCluster of ``workers`` single-threaded worker processes. Returns
    (client, cluster or None); close both when done."""
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        raise ImportError("the dask backend needs dask.distributed: "
                          "pip install 'dask[distributed]' (or the project's [sweep] extra)") \
            from None
    if scheduler:
        return Client(scheduler), None
    cluster = LocalCluster(n_workers=workers or os.cpu_count() or 1, threads_per_worker=1,
                           processes=True, dashboard_address=None)
    return Client(cluster), cluster


def run_dask(fmu_path, cases, settings, workers=None, scheduler=None, client=None,
             callback=None, **_):
    """Each case a Dask task. The FMU's bytes go to every worker with a worker plugin,
    which writes, extracts and instantiates the FMU once per worker process and frees
    it at the end; workers need this project and its dependencies importable.
    Give workers one thread each (``dask worker --nthreads 1``): a Python FMU holds
    the GIL, so more threads per worker only queue behind one instance."""
    own = client is None
    cluster = None
    if own:
        client, cluster = dask_client(scheduler, workers)
    plugin = None
    try:
        from dask.distributed import as_completed
        blob = FMUBlob(fmu_path)
        plugin = _fmu_plugin(blob)
        client.register_plugin(plugin)
        [shared] = client.scatter([settings], broadcast=True)
        futures = {client.submit(_dask_case, blob.sha256, shared, case, pure=False): case
                   for case in cases}
        return _collect(futures, as_completed(list(futures)),
                        lambda exc: f"dask task failed: {type(exc).__name__}: {exc}", cases,
                        callback)
    finally:
        if plugin is not None and cluster is None:  # a cluster that outlives the sweep
            try:
                client.unregister_worker_plugin(plugin.name)
            except Exception:
                pass
        if own:
            client.close()
            if cluster is not None:
                cluster.close()


def run_backend(name, fmu_path, cases, settings, **options):
    runners = {"serial": run_serial, "processes": run_processes, "dask": run_dask}
    if name not in runners:
        raise ValueError(f"unknown backend '{name}'; choose one of {', '.join(BACKENDS)}")
    return runners[name](fmu_path, cases, settings, **options)
