"""Running sweep cases on one FMU instance.

A :class:`FMURunner` extracts the FMU once, instantiates one ``FMU2Slave`` (an FMI
3.0 FMU: ``FMU3Slave``) with a logger, and runs each case through FMPy's ``simulate_fmu``
with ``fmu_instance=`` (and the extracted directory, so nothing is extracted
again), then ``reset()`` s the instance. A case that fails (invalid parameters:
fmi2ExitInitializationMode fails; a diverged integration: fmi2DoStep returns
discard or error) becomes a result with status ``failed`` and a message built
from the FMI error and the FMU's own log; the instance is reset, or replaced by a
new one after fmi2Fatal or a failed reset (see FMURunner._recover), so the next
case starts clean.

Plain data in, plain data out: a case is ``(index, {name: value})``, a result a
dict (see :func:`empty_result`), :class:`Settings` holds what every case shares.
"""
from __future__ import annotations

import atexit
import hashlib
import math
import os
import shutil
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .fmi import cs_slave, instantiate

#: outputs recorded in addition to the requested ones, to compute ``energy.error``
ENERGY_BALANCE = ("energy.total", "energy.input_work", "energy.dissipated")
FMI_STATUS = {0: "ok", 1: "warning", 2: "discard", 3: "error", 4: "fatal", 5: "pending"}


@dataclass
class Settings:
    """What every case of a sweep shares."""
    outputs: list                 # output names summarised (min, max, final) and recorded
    start_time: float
    stop_time: float
    output_interval: float        # communication step and sampling interval [s]
    start_values: dict = field(default_factory=dict)  # set in every case (a case overrides)
    input: object = None          # FMPy input signals (structured array with a 'time' field)
    keep_series: bool = False     # return each case's time series
    energy_error: bool = True     # add energy.error if the FMU has the energy outputs


def make_settings(model_description, outputs=None, t_end=None, start_time=None,
                  output_interval=None, start_values=None, input=None, keep_series=False):
    """Settings checked against the FMU; defaults from its DefaultExperiment."""
    from .signals import check_input_columns
    from .spec import SpecError, resolve_values, variable_types
    md = model_description
    names = {v.name: v for v in md.modelVariables}
    types = variable_types(md)
    if outputs is None:
        outputs = [v.name for v in md.modelVariables if v.causality == "output"]
    elif isinstance(outputs, str):
        outputs = [o.strip() for o in outputs.split(",") if o.strip()]
    outputs = list(outputs)
    if not outputs:
        raise SpecError("no outputs given")
    for name in outputs:
        if name not in names:
            import difflib
            close = difflib.get_close_matches(name, list(names), n=3)
            raise SpecError(f"'{name}' is not a variable of {md.modelName}." +
                            (f" Did you mean {', '.join(close)}?" if close else "") +
                            " Outputs: " + ", ".join(v.name for v in md.modelVariables
                                                     if v.causality == "output"))
        if types[name] not in ("Real", "Integer", "Boolean", "Enumeration"):
            raise SpecError(f"'{name}' is a {names[name].type} variable; outputs must be numeric")
    ex = md.defaultExperiment
    t0 = start_time if start_time is not None else (
        float(ex.startTime) if ex is not None and ex.startTime is not None else 0.0)
    t1 = t_end if t_end is not None else (
        float(ex.stopTime) if ex is not None and ex.stopTime is not None else t0 + 1.0)
    if output_interval is None:
        output_interval = float(ex.stepSize) if ex is not None and ex.stepSize else (t1 - t0) / 500
    if not t1 > t0:
        raise SpecError(f"t_end = {t1:g} must be after the start time {t0:g}")
    if not output_interval > 0:
        raise SpecError(f"output interval {output_interval:g} must be positive")
    fixed = resolve_values(start_values or {}, md)
    if input is not None:
        try:
            check_input_columns(input.dtype.names, md)
        except ValueError as exc:
            raise SpecError(str(exc)) from None
    return Settings(outputs=outputs, start_time=float(t0), stop_time=float(t1),
                    output_interval=float(output_interval), start_values=fixed,
                    input=input, keep_series=keep_series)


def empty_result(index, values):
    return {"case": index, "values": dict(values), "status": "failed", "message": "",
            "summary": {}, "series": None, "wall_time": float("nan"),
            "cpu_time": float("nan"), "log": []}


class FMURunner:
    """One extracted FMU and one FMU2Slave (FMI 3.0: FMU3Slave) instance, reused for many
    cases."""

    def __init__(self, fmu_path, instance_name="sweep"):
        from fmpy import extract, read_model_description
        path = Path(fmu_path)
        self.path = str(path)
        self.model_description = read_model_description(self.path, validate=False)
        if path.is_dir():
            self.unzipdir, self._tempdir = self.path, None
        else:
            self.unzipdir = extract(self.path)
            self._tempdir = self.unzipdir
        self.instance_name = instance_name
        self.log = []
        self.fmu = None
        self.instantiations = 0
        self.resets = 0
        self.abandoned = 0
        self._lock = threading.Lock()
        self._instantiate()

    # -- instance ---------------------------------------------------------
    def _log(self, instance, status, category, message):
        self.log.append((status, category, message))

    def _instantiate(self):
        try:
            fmu = cs_slave(self.model_description, self.unzipdir, self.instance_name)
        except ValueError as exc:
            raise ValueError(f"{self.path}: sweeps need a co-simulation FMU: {exc}") from None
        instantiate(fmu, self._log)
        self.fmu = fmu
        self.instantiations += 1

    def _recover(self, fatal=False):
        """Make the instance ready for the next case: fmi2Reset; after fmi2Fatal, or if
        the reset fails, a new instance. Returns what went wrong, or None.

        The broken instance is abandoned, not freed. This project's FMUs return fmi2Error
        (their own runtime) and reset cleanly; but a plain pythonfmu 0.7.0 FMU reports any
        Python exception in a slave callback as fmi2Fatal, and fmi2Reset or
        fmi2FreeInstance on such an instance crashes the process after two or three cases
        (measured: segfaults inside both calls, once a SystemError "returned a result with
        an exception set"); abandoning it was stable over 200 fatal cases, at ~70 kB each.
        The library stays loaded and the new instance is created from it."""
        if fatal:
            problem = "the FMU returned fatal; continuing on a new instance"
        else:
            try:
                self.fmu.reset()
                self.resets += 1
                return None
            except Exception as exc:
                problem = f"reset failed ({exc}); continuing on a new instance"
        self.abandoned += 1
        try:
            instantiate(self.fmu, self._log)
            self.instantiations += 1
        except Exception as exc:
            self.fmu = None
            problem += f", which failed: {exc}"
        return problem

    def close(self):
        if self.fmu is not None:
            try:
                self.fmu.terminate()
            except Exception:
                pass
            try:
                self.fmu.freeInstance()
            except Exception:
                pass
            self.fmu = None
        if self._tempdir is not None:
            shutil.rmtree(self._tempdir, ignore_errors=True)
            self._tempdir = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # -- a case -----------------------------------------------------------
    def recorded_names(self, settings):
        names = list(settings.outputs)
        if settings.energy_error and self.has_energy():
            names += [n for n in ENERGY_BALANCE if n not in names]
        return names

    def has_energy(self):
        have = {v.name for v in self.model_description.modelVariables}
        return all(n in have for n in ENERGY_BALANCE)

    def run_case(self, index, values, settings):
        """Run one case; returns its result dict and leaves the instance ready."""
        with self._lock:
            return self._run_case(index, values, settings)

    def _run_case(self, index, values, settings):
        from fmpy import simulate_fmu
        from fmpy.fmi1 import FMICallException

        result = empty_result(index, values)
        self.log.clear()
        if self.fmu is None:  # a re-instantiation failed after the previous case
            try:
                self._instantiate()
            except Exception as exc:
                result["message"] = self._message(f"cannot instantiate the FMU: {exc}")
                result["log"] = list(self.log)
                return result
        reached = [settings.start_time]
        fatal = False

        def step_finished(t, recorder):
            reached[0] = t
            return True

        start, cpu = time.perf_counter(), time.process_time()
        res = None
        try:
            res = simulate_fmu(
                self.unzipdir, model_description=self.model_description,
                fmu_instance=self.fmu, start_time=settings.start_time,
                stop_time=settings.stop_time, output_interval=settings.output_interval,
                start_values={**settings.start_values, **values}, input=settings.input,
                output=self.recorded_names(settings), validate=True,
                step_finished=step_finished, terminate=True)
        except FMICallException as exc:
            fatal = getattr(exc, "status", None) == 4
            where = f"step from t = {reached[0]:.6g} s failed" if "DoStep" in str(exc) \
                else "initialization failed"
            result["message"] = self._message(f"{where}: {exc}")
        except Exception as exc:
            result["message"] = self._message(f"{type(exc).__name__}: {exc}")
        else:
            ended = float(res["time"][-1])
            if not math.isclose(ended, settings.stop_time, rel_tol=1e-9, abs_tol=1e-12):
                result["message"] = self._message(
                    f"the step from t = {reached[0]:.6g} s returned discard (the FMU "
                    f"stopped before t_end = {settings.stop_time:g} s)")
                res = res[res["time"] <= reached[0] + 1e-12]
            else:
                result["status"] = "ok"
                result["summary"] = summarize(res, settings.outputs,
                                              energy=settings.energy_error and self.has_energy())
        result["wall_time"] = time.perf_counter() - start
        result["cpu_time"] = time.process_time() - cpu  # this process only (not in the table)
        result["log"] = list(self.log)
        if settings.keep_series and res is not None:
            result["series"] = res
        problem = self._recover(fatal)
        if problem:
            result["log"].append((1, "sweep", problem))
        return result

    def _message(self, what):
        lines = []
        for status, _category, text in self.log:
            if status >= 1 and text and text not in lines:
                lines.append(text)
        text = what + (" FMU log: " + " | ".join(lines) if lines else " (the FMU logged nothing)")
        return " ".join(text.split())  # one line, for the CSV and the console


def summarize(res, outputs, energy=True):
    """Per-case figures: ``<name>.min``, ``.max``, ``.final`` of each output, and
    ``energy.error`` = max over the samples of |E - E0 - W_in + W_diss| [J]."""
    out = {}
    for name in outputs:
        x = np.asarray(res[name], dtype=float)
        out[f"{name}.min"] = float(x.min())
        out[f"{name}.max"] = float(x.max())
        out[f"{name}.final"] = float(x[-1])
    if energy:
        total, work, diss = (np.asarray(res[n], dtype=float) for n in ENERGY_BALANCE)
        out["energy.error"] = float(np.max(np.abs(total - total[0] - work + diss)))
    return out


# -- FMUs shipped to workers, and one runner per worker process/thread ---------
class FMUBlob:
    """An FMU's bytes, for workers that may not see the submitter's files (Dask)."""

    def __init__(self, path):
        self.name = Path(path).name
        self.data = Path(path).read_bytes()
        self.sha256 = hashlib.sha256(self.data).hexdigest()

    def materialize(self):
        """The FMU as a file on this machine (written once per process)."""
        with _LOCK:
            path = _BLOB_FILES.get(self.sha256)
            if path is None or not os.path.exists(path):
                folder = tempfile.mkdtemp(prefix="sweep-fmu-")
                path = os.path.join(folder, self.name)
                with open(path, "wb") as f:
                    f.write(self.data)
                _BLOB_FILES[self.sha256] = path
            return path


_LOCK = threading.RLock()
_BLOB_FILES = {}
_RUNNERS = {}


def cached_runner(fmu):
    """This process's runner for ``fmu`` (a path or an FMUBlob): the FMU is
    extracted and instantiated on first use only. One instance per process
    (calls are serialised by the runner's lock: a Python FMU holds the GIL, so
    threads would not run cases in parallel anyway).

    Instantiate it first from the process's main thread where possible: a pythonfmu
    FMU whose Python code (numba, numpy) is first imported from another thread
    corrupts the heap at process exit ("free(): corrupted unsorted chunks")."""
    if isinstance(fmu, FMUBlob):
        key = fmu.sha256
    else:
        st = os.stat(fmu)
        key = (os.path.abspath(fmu), st.st_mtime_ns, st.st_size)
    with _LOCK:
        runner = _RUNNERS.get(key)
        if runner is None:
            if not _RUNNERS:
                # free the instances before the interpreter shuts down
                atexit.register(close_cached_runners)
            path = fmu.materialize() if isinstance(fmu, FMUBlob) else fmu
            runner = _RUNNERS[key] = FMURunner(path, instance_name=f"sweep-{os.getpid()}")
        return runner


def close_cached_runners():
    for runner in list(_RUNNERS.values()):
        try:
            runner.close()
        except Exception:
            pass
    _RUNNERS.clear()
