"""A standalone, non-Python host (tests/fmu/native/fmu_harness.c, compiled with gcc here)
runs the FMU in an empty environment: the FMU's runtime starts the Python recorded in
the FMU itself (no LD_PRELOAD, PYTHONHOME or PYTHONPATH). Also: exits through exit()
stay clean, and valgrind finds no invalid access in the runtime."""
import os
import shutil
import subprocess
import zipfile
import xml.etree.ElementTree as ET

import pytest

import model
from support.fmu import SCENES, compile_native, fmu_path

CLEAN_ENV = {"PATH": "/usr/bin:/bin"}  # env -i PATH=/usr/bin:/bin
NAMES = ["joint1.angle", "joint2.angle", "energy.total"]
HEAP_CORRUPTION = ("corrupted", "double free", "free(): invalid", "malloc(): ", "Aborted")
EXIT_RUNS = int(os.environ.get("FLEXBEAM_STRESS_HARNESS", 6))  # benchmarks/fmu/fmu_stress.py: 50

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc")


@pytest.fixture(scope="module")
def host(tmp_path_factory):
    """(harness executable, unpacked FMU folder, model description)."""
    import fmpy
    d = tmp_path_factory.mktemp("native")
    exe = compile_native(d, "fmu_harness")
    unzip = d / "two_link"
    with zipfile.ZipFile(fmu_path("two_link")) as z:
        z.extractall(unzip)
    return exe, unzip, fmpy.read_model_description(str(unzip / "modelDescription.xml"))


def run_harness(host, steps, env=CLEAN_ENV, prefix=(), timeout=600):
    exe, unzip, md = host
    vr = {v.name: v.valueReference for v in md.modelVariables}
    return subprocess.run([*prefix, str(exe), str(unzip), "two_link", md.guid, str(steps), "0.001"]
                          + [str(vr[n]) for n in NAMES], cwd=unzip.parent, env=env,
                          capture_output=True, text=True, timeout=timeout)


def values(host, stdout):
    vr = {v.name: v.valueReference for v in host[2].modelVariables}
    got = {int(line.split()[1]): float(line.split()[2])
           for line in stdout.splitlines() if line.startswith("value ")}
    return {n: got[vr[n]] for n in NAMES}


def test_c_host_runs_the_fmu_in_an_empty_environment(host):
    r = run_harness(host, 500)
    assert r.returncode == 0, (r.returncode, r.stdout[-2000:], r.stderr[-2000:])
    assert "done" in r.stdout
    got = values(host, r.stdout)
    sim = model.Simulation(model.assemble(model.load_scene(SCENES / "two_link.toml")))
    for k in range(500):
        sim.advance(k * 1e-3 + ((k + 1) * 1e-3 - k * 1e-3))  # the harness's t + h
    # same compiled code in another process: identical up to 1e-12 (guards a different
    # CPU feature set chosen by a cold compile)
    for n in NAMES:
        assert got[n] == pytest.approx(sim.output(n), abs=1e-12), n


def test_c_host_exits_cleanly_through_exit(host):
    """The harness ends with exit(): every exit-time handler runs with the embedded
    interpreter still alive (it is never finalized). No abort, no heap message."""
    bad = []
    for _ in range(EXIT_RUNS):
        r = run_harness(host, 20)
        if r.returncode != 0 or any(s in r.stderr for s in HEAP_CORRUPTION):
            bad.append((r.returncode, r.stderr[-500:]))
    print(f"STRESS harness={EXIT_RUNS} harness_failures={len(bad)}")
    assert bad == []


def test_a_missing_interpreter_is_reported_and_instantiation_fails(host, tmp_path):
    """FLEXBEAM_PYTHON naming no Python: fmi2Instantiate logs what it tried, returns NULL."""
    env = dict(CLEAN_ENV, FLEXBEAM_PYTHON=str(tmp_path / "no-such-python"))
    r = run_harness(host, 1, env=env)
    assert r.returncode == 2 and "fmi2Instantiate failed" in r.stdout, r.stdout
    assert "FLEXBEAM_PYTHON=" in r.stdout and "no-such-python" in r.stdout, r.stdout


def test_flexbeam_python_points_the_fmu_at_another_interpreter(host):
    import sys
    env = dict(CLEAN_ENV, FLEXBEAM_PYTHON=sys.executable)
    r = run_harness(host, 50, env=env)
    assert r.returncode == 0, (r.stdout[-2000:], r.stderr[-2000:])


def _errors_in(xml_file, library):
    """valgrind's reports whose faulting frame is in ``library`` (or in a libc memory or
    string function called from it): Python's, numba's and ld.so's own reports are not
    the runtime's."""
    found = []
    for error in ET.parse(xml_file).getroot().iter("error"):
        kind = error.findtext("kind")
        if kind.startswith("Leak_"):  # the interpreter is never finalized: it holds memory
            continue
        frames = [(f.findtext("obj") or "", f.findtext("fn") or "") for f in error.find("stack")]
        while frames and ("vgpreload" in frames[0][0] or "libc.so" in frames[0][0]):
            frames = frames[1:]
        if frames and frames[0][0].endswith(library):
            found.append((kind, frames[:4]))
    return found


@pytest.mark.skipif(shutil.which("valgrind") is None, reason="needs valgrind")
def test_valgrind_finds_no_invalid_access_in_the_runtime(host, tmp_path):
    """100 steps of two_link under valgrind with Python's allocator off. valgrind
    emulates a CPU of its own, for which numba would recompile (very slowly, under
    valgrind): both runs compile for a generic CPU, the first one outside valgrind."""
    env = dict(CLEAN_ENV, NUMBA_CPU_NAME="generic")
    r = run_harness(host, 1, env=env)
    assert r.returncode == 0, (r.stdout[-2000:], r.stderr[-2000:])
    xml_file = tmp_path / "valgrind.xml"
    r = run_harness(host, 100, env=dict(env, PYTHONMALLOC="malloc"), timeout=1500,
                    prefix=["valgrind", "--xml=yes", f"--xml-file={xml_file}",
                            "--error-limit=no"])
    assert r.returncode == 0, (r.stdout[-2000:], r.stderr[-2000:])
    assert "done" in r.stdout
    errors = _errors_in(xml_file, f"{host[1]}/binaries/linux64/two_link.so")
    kinds = {}
    for error in ET.parse(xml_file).getroot().iter("error"):
        kinds[error.findtext("kind")] = kinds.get(error.findtext("kind"), 0) + 1
    print(f"STRESS valgrind_in_runtime={len(errors)} valgrind_all={kinds}")
    assert errors == []
