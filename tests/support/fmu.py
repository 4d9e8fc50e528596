"""Shared helpers for the FMU tests: FMUs built once per test process, an FMPy
slave wrapper that records the FMU's log messages, and small masters."""
import atexit
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

import build_fmu
import fmpy
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave
from flexbeam_tools.sweep.fmi import fmi2_callbacks

ROOT = Path(__file__).resolve().parents[2]
SCENES = ROOT / "scenes"

OK, WARNING, DISCARD, ERROR, FATAL = range(5)

_BUILD_DIR = Path(tempfile.mkdtemp(prefix="flexbeam_fmu_tests_"))
atexit.register(shutil.rmtree, _BUILD_DIR, ignore_errors=True)
# XDG_CACHE_HOME of the child processes that run FMUs without this checkout (clean
# environment, C host): fresh per test session, shared so that they compile cold once
CHILD_CACHE = _BUILD_DIR / "xdg-cache"
_built = {}
_extracted = {}


def fmu_path(scene="two_link", fmi_version=2):
    """The FMU (FMI 2.0 or 3.0) of scenes/<scene>.toml, built once per process
    (build_fmu.py, validated)."""
    key = scene if fmi_version == 2 else (scene, fmi_version)
    if key not in _built:
        name = f"{scene}.fmu" if fmi_version == 2 else f"{scene}-fmi{fmi_version}.fmu"
        _built[key] = build_fmu.build_fmu(SCENES / f"{scene}.toml", _BUILD_DIR / name,
                                          fmi_version=fmi_version)
    return _built[key]


def compile_native(folder, program, *flags):
    """tests/fmu/native/<program>.c compiled into ``folder`` with gcc, against FMPy's copy of
    the FMI headers (the C hosts use the standard's own types): the executable."""
    exe = Path(folder) / program
    subprocess.run(["gcc", "-O1", "-Wall", *flags, f"-I{Path(fmpy.__file__).parent / 'c-code'}",
                    "-o", str(exe), str(ROOT / "tests" / "fmu" / "native" / f"{program}.c"), "-ldl"],
                   check=True)
    return exe


def pd_controller_path():
    if "PDController" not in _built:
        sys.path.insert(0, str(ROOT / "examples" / "pd_controller"))  # not installed
        from build import build_pd_controller
        _built["PDController"] = build_pd_controller(_BUILD_DIR / "PDController.fmu")
    return _built["PDController"]


def unpacked(path):
    """(model description, folder) of an FMU, unpacked once per process."""
    path = Path(path)
    if path not in _extracted:
        _extracted[path] = (read_model_description(str(path)),
                            extract(str(path), unzipdir=tempfile.mkdtemp(dir=_BUILD_DIR)))
    return _extracted[path]


_LOGS = {}  # instance name -> message list of the Slave of that name


def _log(instance, status, category, message):
    _LOGS.setdefault(instance, []).append((status, category, message))


# FMPy's native proxy that formats the printf-style message keeps one global Python logger:
# the last one registered gets every message of every instance. So each Slave registers
# fresh callbacks (kept alive here) with the same logger, which routes by instance name;
# this also takes the proxy back from a simulate_fmu(logger=...) whose logger is gone.
_KEEP = []


def _callbacks():
    _KEEP.append(fmi2_callbacks(_log))
    return _KEEP[-1]


def reclaim_logger():
    """Point FMPy's global log proxy back at this module's logger."""
    _callbacks()


class Slave:
    """An FMPy FMU2Slave with value references by name and a log of the FMU's messages
    (logging on: pythonfmu forwards nothing otherwise). Give each live instance its own name."""

    def __init__(self, path, name="instance", logging=True, unzip=None):
        self.md, folder = unpacked(path)
        if unzip is not None:
            folder = unzip
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.var = {v.name: v for v in self.md.modelVariables}
        self.messages = []  # (status, category, message)
        _LOGS[name] = self.messages
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=folder,
                             modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
        self.fmu.instantiate(callbacks=_callbacks(), loggingOn=logging)
        self.freed = False

    def errors(self):
        return [m for s, _, m in self.messages if s >= ERROR]

    def init(self, start_time=0.0, reals=None, integers=None, strings=None):
        self.fmu.setupExperiment(startTime=start_time)
        self.fmu.enterInitializationMode()
        self.set(reals, integers, strings)
        self.fmu.exitInitializationMode()
        return self

    def set(self, reals=None, integers=None, strings=None):
        for values, setter in ((reals, self.fmu.setReal), (integers, self.fmu.setInteger),
                               (strings, self.fmu.setString)):
            if values:
                setter([self.vr[n] for n in values], list(values.values()))

    def get(self, names):
        return np.array(self.fmu.getReal([self.vr[n] for n in names]))

    def step(self, t, h):
        """doStep; returns the FMI status (the FMPy exception turned into its code)."""
        try:
            self.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)
            return OK
        except FMICallException as exc:
            return exc.status

    def free(self):
        if not self.freed:
            self.freed = True
            try:
                self.fmu.terminate()
            except FMICallException:
                pass
            self.fmu.freeInstance()


def status_of(call, *args):
    """The FMI status of an FMPy call (its exception turned into the code)."""
    try:
        call(*args)
        return OK
    except FMICallException as exc:
        return exc.status


def slave_module():
    """The slave package the FMUs built here run in this process (imported by the FMU's
    runtime under a name unique to its sources)."""
    found = [m for n, m in sys.modules.items() if n.startswith("flexbeam_fmu_") and "." not in n]
    assert len(found) == 1, [m.__name__ for m in found]
    return found[0]


def output_names(md):
    return [v.name for v in md.modelVariables if v.causality == "output"]


def run_loop(slave, names, h, n, inputs=None, k0=0):
    """A fixed-step master: steps k0 .. k0+n-1 on the grid t_k = k h (so that runs that
    stop and go on land on the same times as one that does not); ``inputs(t)`` gives
    {input name: value} set before each step. Returns the rows of ``names``, from t_k0."""
    rows = [slave.get(names)]
    for k in range(k0, k0 + n):
        t = k * h
        if inputs is not None:
            slave.set(inputs(t))
        status = slave.step(t, (k + 1) * h - t)
        assert status == OK, f"doStep at t = {t} returned {status}: {slave.errors()}"
        rows.append(slave.get(names))
    return np.array(rows)
