"""Shared helpers for the FMU tests: FMUs built once per test process, an FMPy
slave wrapper that records the FMU's log messages, and small masters."""
import atexit
import ctypes
import gc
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
from fmpy.fmi3 import FMU3Slave, fmi3Boolean, fmi3Float64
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
    """An FMPy FMU2Slave with value references by name and a log of the FMU's messages,
    (status, category, text) (logging on: pythonfmu forwards nothing otherwise). Give each
    live instance its own name."""
    fmi_version = 2
    #: FMPy's setters of Reals, Integers and Strings, and getter of Reals
    SETTERS, GETTER = ("setReal", "setInteger", "setString"), "getReal"

    def __init__(self, path, name="instance", logging=True, unzip=None):
        self.md, folder = unpacked(path)
        if unzip is not None:
            folder = unzip
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.var = {v.name: v for v in self.md.modelVariables}
        self.messages = []
        self.fmu = self._instantiate(folder, name, logging)
        self.freed = False

    def _instantiate(self, folder, name, logging):
        _LOGS[name] = self.messages
        fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=folder,
                        modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
        fmu.instantiate(callbacks=_callbacks(), loggingOn=logging)
        return fmu

    def errors(self):
        return [m for s, _, m in self.messages if s >= ERROR]

    def init(self, start_time=0.0, reals=None, integers=None, strings=None, tolerance=None):
        self._enter_initialization(start_time, tolerance)
        self.set(reals, integers, strings)
        self.fmu.exitInitializationMode()
        return self

    def _enter_initialization(self, start_time, tolerance):
        self.fmu.setupExperiment(tolerance=tolerance, startTime=start_time)
        self.fmu.enterInitializationMode()

    def set(self, reals=None, integers=None, strings=None):
        for values, setter in zip((reals, integers, strings), self.SETTERS):
            if values:
                getattr(self.fmu, setter)([self.vr[n] for n in values], list(values.values()))

    def get(self, names):
        return np.array(getattr(self.fmu, self.GETTER)([self.vr[n] for n in names]))

    def step(self, t, h):
        """doStep; returns the FMI status (the FMPy exception turned into its code)."""
        return status_of(self.fmu.doStep, t, h)

    def free(self):
        if not self.freed:
            self.freed = True
            # the messages of an instance name its own FMI version's functions only
            other = "fmi3" if self.fmi_version == 2 else "fmi2"
            assert not any(other in m for _, _, m in self.messages), self.messages
            try:
                self.fmu.terminate()
            except FMICallException:
                pass
            self.fmu.freeInstance()


class Slave3(Slave):
    """Slave of an FMI 3.0 FMU (FMPy's FMU3Slave); keyword arguments go to its
    instantiate."""
    fmi_version = 3
    SETTERS, GETTER = ("setFloat64", "setInt32", "setString"), "getFloat64"

    def __init__(self, path, name="fmi3", **instantiate):
        self._options = instantiate
        super().__init__(path, name)

    def _instantiate(self, folder, name, logging):
        fmu = FMU3Slave(guid=self.md.guid, unzipDirectory=folder,
                        modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
        fmu.instantiate(loggingOn=logging, logMessage=self._log, **self._options)
        return fmu

    def _log(self, env, status, category, message):
        self.messages.append((int(status), category.decode(), message.decode()))

    def _enter_initialization(self, start_time, tolerance):
        self.fmu.enterInitializationMode(tolerance=tolerance, startTime=start_time)

    def do_step(self, t, h):
        """fmi3DoStep through the library itself (FMPy raises on fmi3Discard before it
        hands back the results): (status, eventHandlingNeeded, terminateSimulation,
        earlyReturn, lastSuccessfulTime)."""
        out = [fmi3Boolean(), fmi3Boolean(), fmi3Boolean(), fmi3Float64()]
        status = self.fmu.dll.fmi3DoStep(self.fmu.component, t, h, fmi3Boolean(True),
                                         *map(ctypes.byref, out))
        return (status, *(o.value for o in out))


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


class _MallInfo2(ctypes.Structure):
    _fields_ = [(n, ctypes.c_size_t) for n in ("arena", "ordblks", "smblks", "hblks", "hblkhd",
                                              "usmblks", "fsmblks", "uordblks", "fordblks",
                                              "keepcost")]


_LIBC = ctypes.CDLL(None)
HAS_MALLINFO2 = hasattr(_LIBC, "mallinfo2")
if HAS_MALLINFO2:
    _LIBC.mallinfo2.restype = _MallInfo2


def heap_in_use():
    """Bytes malloc has handed out and not got back (glibc mallinfo2), after a garbage
    collection: unlike the RSS, free of the allocator's own settling, which takes ~1000
    cycles here."""
    gc.collect()
    return _LIBC.mallinfo2().uordblks


def stepped(name, n=20, scene="two_link", reals=None, fmi_version=2, h=1e-3):
    """An initialized instance of the scene's FMU (FMI 2.0: Slave, 3.0: Slave3) after n
    steps of h."""
    s = (Slave if fmi_version == 2 else Slave3)(fmu_path(scene, fmi_version), name)
    run_loop(s.init(reals=reals), ["joint1.angle"], h, n)
    return s


def assert_goes_on(s, k0=20, n=5, scene="two_link", h=1e-3):
    """The instance steps on from t = k0 h exactly as an untouched one does."""
    names = output_names(s.md)
    rows = run_loop(s, names, h, n, k0=k0)
    ref = stepped(f"{s.fmu.instanceName}_ref", k0, scene, fmi_version=s.fmi_version, h=h)
    expected = run_loop(ref, names, h, n, k0=k0)
    ref.free()
    assert np.array_equal(rows, expected)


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
