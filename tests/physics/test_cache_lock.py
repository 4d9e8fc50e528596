"""The kernel cache's lock (model/physics/compiled.py, Cache): loading a cached kernel
never waits for it, and a compile waits a bounded time, saying for whom.

Each case runs in fresh processes (a process that has a kernel in memory never asks the
cache again), one of them holding the lock as a compile, a debugger or valgrind would."""
import contextlib
import os
import subprocess
import sys

import pytest

from support.models import ROOT
from model.physics.compiled import LOCK  # this environment's (the subprocesses inherit it)

HOLD = r"""
import fcntl, os, sys, time
with open(sys.argv[1], "a+") as f:
    fcntl.flock(f, fcntl.LOCK_EX)
    f.seek(0); f.truncate(); f.write(f"{os.getpid()} (held by the test)\n"); f.flush()
    print("held", flush=True)
    time.sleep(float(sys.argv[2]))
"""

INSTANTIATE = r"""
import sys, model
sim = model.Simulation(model.assemble(model.load_scene(sys.argv[1])))
sim.advance(1e-3)
print("stepped")
"""

SMALL = r"""
import numpy as np
from model.physics.banded import ldl_factor
from model.physics.compiled import entry_point
R, d, w = np.zeros((3, 2)), np.zeros(3), np.zeros(2)
R[:, 0] = 1.0  # the identity, in band storage
print(entry_point(ldl_factor, R, d, w, 3)(R, d, w, 3))
"""


def run(code, *args, env=None):
    return subprocess.run([sys.executable, "-c", code, *map(str, args)], capture_output=True,
                          text=True, cwd=ROOT, env={**os.environ, **(env or {})}, timeout=600)


@contextlib.contextmanager
def holding(lock):
    """Another process holding the cache lock ``lock`` for up to ten minutes."""
    lock.parent.mkdir(parents=True, exist_ok=True)
    holder = subprocess.Popen([sys.executable, "-c", HOLD, str(lock), "600"],
                              stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        yield holder
    finally:
        holder.kill()
        holder.wait()


@pytest.fixture
def compiled_two_link():
    """two_link's rk4 kernels in the cache (compiled with the lock free)."""
    scene = ROOT / "scenes" / "two_link.toml"
    warm = run(INSTANTIATE, scene)
    assert warm.returncode == 0, warm.stderr
    return scene


def test_an_instantiation_loads_its_kernels_while_another_process_holds_the_lock(
        compiled_two_link):
    with holding(LOCK) as holder:
        loaded = run(INSTANTIATE, compiled_two_link, env={"FLEXBEAM_COMPILE_WAIT": "600"})
        assert holder.poll() is None  # the lock was held all along
    assert loaded.returncode == 0 and "stepped" in loaded.stdout, loaded.stderr
    assert "waiting" not in loaded.stderr  # a wait says so


def test_a_compile_waits_a_bounded_time_saying_for_whom_then_compiles_without_the_cache(
        tmp_path):
    with holding(tmp_path / "flexbeam.lock") as holder:
        out = run(SMALL, env={"NUMBA_CACHE_DIR": str(tmp_path), "FLEXBEAM_COMPILE_WAIT": "1"})
        assert holder.poll() is None
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "True"
    assert f"waiting up to 1 s for process {holder.pid} (held by the test)" in out.stderr
    assert "without it" in out.stderr
    assert not list(tmp_path.rglob("*.nbi"))  # nothing written into the held cache
