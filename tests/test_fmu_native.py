"""A standalone, non-Python host (tests/native/fmu_harness.c, compiled with gcc here)
runs the FMU: libpython preloaded, PYTHONHOME the interpreter with the dependencies."""
import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import numpy as np
import pytest

import model
from fmu_helpers import CHILD_CACHE, ROOT, SCENES, fmu_path
from blas_threads import SINGLE_THREAD

HARNESS = ROOT / "tests" / "native" / "fmu_harness.c"


def _libpython():
    name = sysconfig.get_config_var("INSTSONAME") or ""
    for d in (sysconfig.get_config_var("LIBDIR"), sys.base_prefix + "/lib"):
        if d and name and (Path(d) / name).is_file():
            return Path(d) / name
    return None


@pytest.mark.skipif(shutil.which("gcc") is None or _libpython() is None,
                    reason="needs gcc and a shared libpython")
def test_c_host_runs_the_fmu(tmp_path):
    exe = tmp_path / "fmu_harness"
    subprocess.run(["gcc", "-O1", "-Wall", "-o", str(exe), str(HARNESS), "-ldl"], check=True)
    unzip = tmp_path / "two_link"
    with zipfile.ZipFile(fmu_path("two_link")) as z:
        z.extractall(unzip)
    import fmpy
    md = fmpy.read_model_description(str(unzip / "modelDescription.xml"))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    names = ["joint1.angle", "joint2.angle", "energy.total"]
    site = sysconfig.get_paths()["purelib"]  # this venv's packages (numpy, numba, pythonfmu)
    env = {"PATH": os.environ.get("PATH", "/usr/bin:/bin"), "HOME": os.environ.get("HOME", "/tmp"),
           "LD_PRELOAD": str(_libpython()), "PYTHONHOME": sys.base_prefix, "PYTHONPATH": site,
           **SINGLE_THREAD}
    env["XDG_CACHE_HOME"] = str(CHILD_CACHE)  # shared with the clean-environment test
    r = subprocess.run([str(exe), str(unzip), "two_link", md.guid, "500", "0.001"] +
                       [str(vr[n]) for n in names], cwd=tmp_path, env=env, capture_output=True,
                       text=True, timeout=600)
    # exit code 0 with a normal exit(): the interpreter's exit-time cleanup does not abort
    # (134 would be the pythonfmu heap corruption FACTS.md describes)
    assert r.returncode == 0, (r.returncode, r.stdout[-2000:], r.stderr[-2000:])
    values = {int(line.split()[1]): float(line.split()[2])
              for line in r.stdout.splitlines() if line.startswith("value ")}
    m = model.assemble(model.load_scene(SCENES / "two_link.toml"))
    sim = model.Simulation(m)
    for k in range(500):
        sim.advance(k * 1e-3 + ((k + 1) * 1e-3 - k * 1e-3))  # the harness's t + h
    # same compiled code in another process: identical up to 1e-12 (guards a different
    # CPU feature set chosen by a cold compile)
    for n in names:
        assert values[vr[n]] == pytest.approx(sim.output(n), abs=1e-12), n
    assert "done" in r.stdout
