"""A standalone, non-Python host (tests/fmu/native/fmu_harness.c, and fmu3_harness.c for
FMI 3.0, compiled with gcc here) runs the FMU in an empty environment: the FMU's runtime
starts the Python recorded in the FMU itself (no LD_PRELOAD, PYTHONHOME or PYTHONPATH). Also: exits through exit()
stay clean, and valgrind finds no invalid access in the runtime."""
import shutil
import subprocess
import zipfile
import xml.etree.ElementTree as ET

import pytest

import model
from support.fmu import EVERY_FEATURE, HEAP_CORRUPTION, SCENES, compile_native, fmu_path
from support.stress import at_counts

CLEAN_ENV = {"PATH": "/usr/bin:/bin", **EVERY_FEATURE}  # env -i PATH=/usr/bin:/bin (+ the suite's kernels)
NAMES = ["joint1.angle", "joint2.angle", "energy.total"]
#: the host of each FMI version; the FMI 3.0 one prints its values after twice the steps
HARNESS = {2: "fmu_harness", 3: "fmu3_harness"}

pytestmark = [pytest.mark.slow,  # the quick subset, -m "not slow", leaves it to CI
              pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc")]


@pytest.fixture(scope="module")
def hosts(tmp_path_factory):
    """hosts(fmi_version): (harness executable, unpacked FMU folder, model description)
    of that version, built once per module."""
    import fmpy
    built = {}

    def host_of(version):
        if version not in built:
            d = tmp_path_factory.mktemp(f"native{version}")
            exe = compile_native(d, HARNESS[version])
            unzip = d / "two_link"
            with zipfile.ZipFile(fmu_path("two_link", version)) as z:
                z.extractall(unzip)
            built[version] = exe, unzip, fmpy.read_model_description(
                str(unzip / "modelDescription.xml"))
        return built[version]
    return host_of


@pytest.fixture(scope="module")
def host(hosts):
    """The FMI 2.0 host."""
    return hosts(2)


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


def test_c_host_runs_the_fmu_in_an_empty_environment(hosts, fmi_version):
    host = hosts(fmi_version)
    r = run_harness(host, 500 if fmi_version == 2 else 250)
    assert r.returncode == 0, (r.returncode, r.stdout[-2000:], r.stderr[-2000:])
    assert "done" in r.stdout
    if fmi_version == 3:  # the FMI 3.0 host's own checks: a refusal, a state's round trip
        assert "fmi3DoStep is not allowed in state instantiated" in r.stdout
        assert "roundtrip identical" in r.stdout
    got = values(host, r.stdout)
    sim = model.Simulation(model.assemble(model.load_scene(SCENES / "two_link.toml")))
    for k in range(500):
        sim.advance(k * 1e-3 + ((k + 1) * 1e-3 - k * 1e-3))  # the harness's t + h
    # same compiled code in another process: identical up to 1e-12 (guards a different
    # CPU feature set chosen by a cold compile)
    for n in NAMES:
        assert got[n] == pytest.approx(sim.output(n), abs=1e-12), n


@at_counts("harness")
def test_c_host_exits_cleanly_through_exit(host, counts):
    """The harness ends with exit(): every exit-time handler runs with the embedded
    interpreter still alive (it is never finalized). No abort, no heap message."""
    bad = []
    for _ in range(counts["harness"]):
        r = run_harness(host, 20)
        if r.returncode != 0 or any(s in r.stderr for s in HEAP_CORRUPTION):
            bad.append((r.returncode, r.stderr[-500:]))
    print(f"STRESS harness={counts['harness']} harness_failures={len(bad)}")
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
