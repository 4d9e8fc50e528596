"""Shared helpers for the FMU tests: FMUs built once per test process, an FMPy
slave wrapper that records the FMU's log messages, and small masters."""
import atexit
import ctypes
import fcntl
import gc
import os
import shutil
import subprocess
import sys
import tempfile
from collections import namedtuple
from pathlib import Path

import numpy as np

import build_fmu
import fmpy
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Model, FMU2Slave, fmi2LastSuccessfulTime, fmi2Terminated
from fmpy.fmi3 import FMU3Model, FMU3Slave, fmi3Boolean, fmi3Float64
from flexbeam_tools.sweep.fmi import fmi2_callbacks

ROOT = Path(__file__).resolve().parents[2]
SCENES = ROOT / "scenes"
SESSION_VARIABLE = "FLEXBEAM_TEST_SESSION"

OK, WARNING, DISCARD, ERROR, FATAL = range(5)

_BUILD_DIR = Path(tempfile.mkdtemp(prefix="flexbeam_fmu_tests_"))
atexit.register(shutil.rmtree, _BUILD_DIR, ignore_errors=True)
if SESSION_VARIABLE not in os.environ:  # the session's first process (tests/conftest.py)
    os.environ[SESSION_VARIABLE] = tempfile.mkdtemp(prefix="flexbeam_tests_")
    atexit.register(shutil.rmtree, os.environ[SESSION_VARIABLE], ignore_errors=True)
#: the test session's folder, which pytest-xdist's workers inherit from the first process
#: and share: the FMUs built once per session (built_once), the children's kernel cache
SESSION = Path(os.environ[SESSION_VARIABLE])
#: XDG_CACHE_HOME of the child processes that run FMUs without this checkout (clean
#: environment, C host): fresh per test session, shared so that they compile cold once
#: (children of both workers at once: the cache's lock, model/physics/compiled.py)
CHILD_CACHE = SESSION / "xdg-cache"
_built = {}
_extracted = {}
#: what glibc and Python print on stderr when the heap is corrupted
HEAP_CORRUPTION = ("corrupted", "double free", "free(): invalid", "malloc(): ", "Aborted")


#: the suite's one configuration per measure (tests/conftest.py), for the FMUs of children
#: in environments of their own
EVERY_FEATURE = {"FLEXBEAM_EVERY_FEATURE": "1"}


def clean_env(**extra):
    """The environment of a child that runs FMUs without this checkout's variables (and
    with the session's fresh kernel cache, one BLAS thread, the suite's configurations),
    updated with ``extra``."""
    env = {"PATH": os.environ["PATH"], "HOME": os.environ.get("HOME", "/tmp"),
           "XDG_CACHE_HOME": str(CHILD_CACHE), "OPENBLAS_NUM_THREADS": "1", **EVERY_FEATURE}
    env.update(extra)
    return env


def built_once(name, build):
    """SESSION/fmus/<name>, which ``build(path)`` writes and returns, built once per test
    session: a worker that finds another building it waits for it (a file lock) and takes
    its file, instead of staging, compiling the runtime and validating again."""
    if name not in _built:
        final = SESSION / "fmus" / name
        final.parent.mkdir(parents=True, exist_ok=True)
        with open(final.with_name(name + ".lock"), "a") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)  # released when the file closes
            if not final.is_file():  # built in a folder of this process, then moved in whole
                os.replace(build(Path(tempfile.mkdtemp(dir=_BUILD_DIR)) / name), final)
        _built[name] = final
    return _built[name]


def fmu_path(scene="two_link", fmi_version=2):
    """The FMU (FMI 2.0 or 3.0) of scenes/<scene>.toml, built once per test session
    (build_fmu.py, validated)."""
    return built_once(f"{scene}.fmu" if fmi_version == 2 else f"{scene}-fmi{fmi_version}.fmu",
                      lambda out: build_fmu.build_fmu(SCENES / f"{scene}.toml", out,
                                                      fmi_version=fmi_version))


def compile_native(folder, program, *flags):
    """tests/fmu/native/<program>.c compiled into ``folder`` with gcc, against FMPy's copy of
    the FMI headers (the C hosts use the standard's own types): the executable."""
    exe = Path(folder) / program
    subprocess.run(["gcc", "-O1", "-Wall", *flags, f"-I{Path(fmpy.__file__).parent / 'c-code'}",
                    "-o", str(exe), str(ROOT / "tests" / "fmu" / "native" / f"{program}.c"), "-ldl"],
                   check=True)
    return exe


def pd_controller_path():
    if str(ROOT / "examples" / "pd_controller") not in sys.path:
        sys.path.insert(0, str(ROOT / "examples" / "pd_controller"))  # not installed
    from build import build_pd_controller
    return built_once("PDController.fmu", build_pd_controller)


def unpacked(path):
    """(model description, folder) of an FMU, unpacked once per process."""
    path = Path(path)
    if path not in _extracted:
        _extracted[path] = (read_model_description(str(path)),
                            extract(str(path), unzipdir=tempfile.mkdtemp(dir=_BUILD_DIR)))
    return _extracted[path]


_LOGS = {}  # instance name -> message list of the client of that name


def _log(instance, status, category, message):
    _LOGS.setdefault(instance, []).append((status, category, message))


def messages_of(name):
    """The messages of the last client instance of this name, also of one whose
    instantiation failed."""
    return _LOGS[name]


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


StepResult = namedtuple("StepResult", "status event terminate early last")
StepResult.__doc__ = """A doStep's status and what a master may ask after it: eventHandlingNeeded,
terminateSimulation, earlyReturn, lastSuccessfulTime."""


class _Instance:
    """An FMPy instance of an FMU with value references by name and a log of the FMU's
    messages, (status, category, text) (logging on: the FMU forwards nothing else). Give
    each live instance its own name. The subclasses say the FMI version and the interface;
    the tests call the FMU through the names of FMI 3.0 (``call``, ``api``, ``raw``)."""
    #: the FMPy class, and the interface's element in the model description
    FMPY, INTERFACE = None, "coSimulation"

    def __init__(self, path, name="instance", logging=True, unzip=None, guid=None, **options):
        self.md, folder = unpacked(path)
        if unzip is not None:
            folder = unzip
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.var = {v.name: v for v in self.md.modelVariables}
        self.messages = _LOGS[name] = []
        self.fmu = self.FMPY(guid=guid or self.md.guid, unzipDirectory=folder,
                             modelIdentifier=getattr(self.md, self.INTERFACE).modelIdentifier,
                             instanceName=name)
        try:
            self._instantiate(logging, **options)
        except Exception:
            self.fmu.freeLibrary()
            raise
        self.freed = False

    def errors(self):
        return [m for s, _, m in self.messages if s >= ERROR]

    def api(self, name):
        """FMPy's wrapper of the FMI function of this FMI 3.0 name (without "fmi3")."""
        call = self.call(name)[4:]
        return getattr(self.fmu, call[0].lower() + call[1:])

    def raw(self, name, *args):
        """The C function of this FMI 3.0 name called on this instance (FMPy raises on an
        error status)."""
        return getattr(self.fmu, self.call(name))(self.fmu.component, *args)

    def set(self, reals=None, integers=None, strings=None):
        for values, setter in zip((reals, integers, strings), ("SetFloat64", "SetInt32",
                                                               "SetString")):
            if values:
                self.api(setter)([self.vr[n] for n in values], list(values.values()))

    def get(self, names):
        return np.array(self.api("GetFloat64")([self.vr[n] for n in names]))

    def get_string(self, name):
        value = self.fmu.getString([self.vr[name]])[0]
        return value.decode() if isinstance(value, bytes) else value  # FMPy's FMI 2.0: bytes

    # FMU states, through this version's FMPy wrappers
    def get_state(self):
        return self.api("GetFMUState")()

    def set_state(self, state):
        self.api("SetFMUState")(state)

    def free_state(self, state):
        self.api("FreeFMUState")(state)

    def serialize(self, state):
        return self.api("SerializeFMUState")(state)

    def deserialize(self, data):
        return self.api("DeserializeFMUState")(data)

    def init(self, start_time=0.0, reals=None, integers=None, strings=None, tolerance=None):
        self.enter_initialization(start_time, tolerance)
        self.set(reals, integers, strings)
        self.fmu.exitInitializationMode()
        return self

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


class _FMI2:
    """The FMI 2.0 side of a client: its function and type names, its logger, its
    initialization."""
    fmi_version = 2
    #: the FMI 2.0 names of the functions that FMI 3.0 names otherwise (after the prefix)
    NAMES = {"GetFloat64": "GetReal", "SetFloat64": "SetReal", "GetInt32": "GetInteger",
             "SetInt32": "SetInteger", "GetFMUState": "GetFMUstate",
             "SetFMUState": "SetFMUstate", "FreeFMUState": "FreeFMUstate",
             "SerializeFMUState": "SerializeFMUstate",
             "DeserializeFMUState": "DeSerializeFMUstate",
             "GetContinuousStateDerivatives": "GetDerivatives",
             "UpdateDiscreteStates": "NewDiscreteStates"}
    #: the FMI 2.0 names of the variable types, by their FMI 3.0 names
    TYPES = {"Float64": "Real", "Int32": "Integer", "String": "String", "Boolean": "Boolean"}

    @classmethod
    def call(cls, name):
        """This version's name of the FMI function FMI 3.0 calls fmi3<name>."""
        return f"fmi2{cls.NAMES.get(name, name)}"

    def _instantiate(self, logging):
        self.fmu.instantiate(callbacks=_callbacks(), loggingOn=logging)

    def enter_initialization(self, start_time=0.0, tolerance=None):
        self.fmu.setupExperiment(tolerance=tolerance, startTime=start_time)
        self.fmu.enterInitializationMode()


class _FMI3:
    """The FMI 3.0 side of a client; keyword arguments of the client go to FMPy's
    instantiate."""
    fmi_version = 3
    TYPES = {t: t for t in _FMI2.TYPES}

    @classmethod
    def call(cls, name):
        return f"fmi3{name}"

    def _instantiate(self, logging, **options):
        self.fmu.instantiate(loggingOn=logging, logMessage=self._log, **options)

    def _log(self, env, status, category, message):
        self.messages.append((int(status), category.decode(), message.decode()))

    def enter_initialization(self, start_time=0.0, tolerance=None):
        self.fmu.enterInitializationMode(tolerance=tolerance, startTime=start_time)


class Slave(_FMI2, _Instance):
    """A co-simulation instance of an FMI 2.0 FMU (FMPy's FMU2Slave)."""
    FMPY = FMU2Slave

    def step(self, t, h):
        """doStep; returns the FMI status (the FMPy exception turned into its code)."""
        return status_of(self.fmu.doStep, t, h)

    def step_result(self, t, h):
        """doStep, then fmi2GetBooleanStatus(fmi2Terminated) and
        fmi2GetRealStatus(fmi2LastSuccessfulTime); FMI 2.0 has no events and no early
        return (False)."""
        status = self.step(t, h)
        return StepResult(status, False, self.fmu.getBooleanStatus(fmi2Terminated), False,
                          self.fmu.getRealStatus(fmi2LastSuccessfulTime))


class Slave3(_FMI3, Slave):
    """A co-simulation instance of an FMI 3.0 FMU (FMPy's FMU3Slave)."""
    FMPY = FMU3Slave

    def step_result(self, t, h):
        """fmi3DoStep through the library itself (FMPy raises on fmi3Discard before it
        hands back the results)."""
        out = [fmi3Boolean(), fmi3Boolean(), fmi3Boolean(), fmi3Float64()]
        status = self.fmu.dll.fmi3DoStep(self.fmu.component, t, h, fmi3Boolean(True),
                                         *map(ctypes.byref, out))
        return StepResult(status, *(o.value for o in out))


class Model(_FMI2, _Instance):
    """A Model Exchange instance of an FMI 2.0 FMU (FMPy's FMU2Model), its states as
    numpy arrays."""
    FMPY, INTERFACE = FMU2Model, "modelExchange"

    def __init__(self, scene="two_link", name="me", fmi_version=2):
        super().__init__(fmu_path(scene, fmi_version), name)
        self.n = self.md.numberOfContinuousStates

    def start(self, reals=None):
        """Initialized (with these Real parameters) and in continuous-time mode."""
        self.init(reals=reals)
        self.api("UpdateDiscreteStates")()
        self.fmu.enterContinuousTimeMode()
        return self

    def array(self, values=None, n=None):
        a = (ctypes.c_double * (self.n if n is None else n))()
        if values is not None:
            a[:] = list(values)
        return a

    def states(self):
        a = self.array()
        self.fmu.getContinuousStates(a, self.n)
        return np.array(a[:])

    def set_states(self, x):
        self.fmu.setContinuousStates(self.array(x), len(x))

    def derivatives(self):
        a = self.array()
        self.api("GetContinuousStateDerivatives")(a, self.n)
        return np.array(a[:])


class Model3(_FMI3, Model):
    """A Model Exchange instance of an FMI 3.0 FMU (FMPy's FMU3Model)."""
    FMPY = FMU3Model

    def __init__(self, scene="two_link", name="me3"):
        super().__init__(scene, name, fmi_version=3)


#: the client of each FMI version: co-simulation, Model Exchange
SLAVES, MODELS = {2: Slave, 3: Slave3}, {2: Model, 3: Model3}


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
    found = [m for n, m in sys.modules.items() if n.startswith("flexbeam_fmu_") and "." not in n
             and not n.endswith("_bootstrap")]  # the loader the runtime keeps beside it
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
    s = SLAVES[fmi_version](fmu_path(scene, fmi_version), name)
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
