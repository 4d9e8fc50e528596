"""What the model tests share: the shipped scenes assembled by name, a probe of one
evaluation at any state, work counts of Python code, and a guard against hangs."""
import contextlib
import copy
import faulthandler
import functools
import sys
from pathlib import Path

import numpy as np

import model
from model.physics.kernels import evaluate

ROOT = Path(__file__).resolve().parents[2]
SCENES = ROOT / "scenes"
#: seconds: a refusal takes milliseconds; this bound only ends a run that hangs
HANG_GUARD = 120.0


@contextlib.contextmanager
def hang_guard(seconds=HANG_GUARD):
    """Ends the test process, printing every thread's traceback, if the block runs
    longer than ``seconds``: also inside compiled code or a blocking call, where no
    Python signal handler would run. Tests assert work counts; this is only a guard."""
    faulthandler.dump_traceback_later(seconds, exit=True)
    try:
        yield
    finally:
        faulthandler.cancel_dump_traceback_later()


class PythonCalls:
    """A work count of Python code: the Python and builtin function calls made in this
    thread inside the ``with`` block (``.calls``). Compiled kernels count their own
    work (``Simulation.steps``, ``.evaluations``)."""

    def __enter__(self):
        self.calls = 0
        sys.setprofile(self._count)
        return self

    def __exit__(self, *exc):
        sys.setprofile(None)

    def _count(self, frame, event, arg):
        if event in ("call", "c_call"):
            self.calls += 1


def python_calls(fn):
    """The Python calls of ``fn()``, which must succeed."""
    with PythonCalls() as work:
        fn()
    return work.calls


def load(name, **overrides):
    """Assemble a shipped scene, with parameters set by name."""
    return model.assemble(model.load_scene(SCENES / f"{name}.toml", overrides=overrides))


def from_dict(raw, **overrides):
    return model.assemble(model.scene_from_dict(copy.deepcopy(raw), overrides=overrides))


class Probe:
    """Direct access to one evaluation of a model at an arbitrary state, with work arrays,
    held inputs ``u`` and a state of its own, as a Simulation starts them. ``sim``, a
    Simulation of the model (for its outputs), is made on first use, and the probe then
    holds its inputs and state: making one compiles the method's kernels (the rk4 loop
    for the model's configuration), which the tests of forces and tangents never call."""

    def __init__(self, m, arrays=None):
        self.model = m
        self.arrays = m.arrays if arrays is None else arrays
        self.nq = 2 * m.arrays.n_free
        inputs = m.default_inputs()
        self.work = m.new_work()
        self.u = m.hold_coefficients(inputs)
        self.state = m.initial_state(inputs)
        self.phi = self.state[m.slice_phi].copy()

    @functools.cached_property
    def sim(self):
        sim = model.Simulation(self.model)
        sim.u[:] = self.u
        sim.state[:] = self.state
        self.u, self.state = sim.u, sim.state
        return sim

    @property
    def q0(self):
        return self.state[self.model.slice_q].copy()

    def evaluate(self, q, v=None, tau=0.0):
        v = np.zeros(self.nq) if v is None else v
        return evaluate(self.arrays, self.work, tau, q, v, self.u, self.phi, True)

    def energy(self, q):
        return self.evaluate(q)[2]

    def force(self, q, v=None):
        """Generalised force on the free coordinates (-dV/dq + loads)."""
        self.evaluate(q, v)
        return self.work.force[:self.arrays.n_free].ravel().copy()

    def acceleration(self, q, v=None):
        self.evaluate(q, v)
        return self.work.acc.copy()

    def stiffness(self, q, h=1e-7):
        """Tangent stiffness -df/dq by central differences of the compiled force."""
        K = np.empty((self.nq, self.nq))
        for i in range(self.nq):
            e = np.zeros(self.nq)
            e[i] = h
            K[:, i] = -(self.force(q + e) - self.force(q - e)) / (2 * h)
        return 0.5 * (K + K.T)

    def mass(self):
        """Free-free mass matrix of all coordinates (x and y interleaved)."""
        nf = self.arrays.n_free
        Mn = self.model.mass_matrix[:nf][:, :nf].toarray()
        return np.kron(Mn, np.eye(2))


def load_example(folder, name="run"):
    """examples/<folder>/<name>.py as a module of its own name (`example_<folder>`): the
    examples' scripts share file names (run.py), which one sys.modules entry would mix up
    between test files in one process."""
    import importlib.util
    path = ROOT / "examples" / folder / f"{name}.py"
    spec = importlib.util.spec_from_file_location(f"example_{folder}", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module
