"""A scene name that is not a short ASCII C identifier still gives a working FMU: its
modelIdentifier, which names the binaries, is derived from the name
(build_fmu.model_identifier) and the name stays the modelName. Before, a 300-character
name built an FMU whose binary file name no host could unpack, and ``ß_ünï`` one that
the FMU Compliance Checker refused as not a C identifier."""
import re
import shutil
import subprocess
import zipfile

import fmpy
import numpy as np
import pytest

import build_fmu
import model
from support.fmu import EVERY_FEATURE, SCENES, compile_native

pytestmark = pytest.mark.slow  # the quick subset, -m "not slow", leaves it to CI

# the C standard's identifier, ASCII only, and the length the build promises
C_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
ODD_NAMES = {"unicode": "ß_ünï", "long": "a" * 300}  # "a" * 300 + ".so": 303 > 255 bytes
OUTPUTS = ["joint1.angle", "joint2.angle", "energy.total"]
STEPS = 20


@pytest.mark.parametrize("name", ["two_link", "_x1", "a" * 64])
def test_a_short_ascii_identifier_is_its_own_model_identifier(name):
    assert build_fmu.model_identifier(name) == name


@pytest.mark.parametrize("name", ["ß_ünï", "a" * 65, "a" * 300, "机械臂", "größe_arm",
                                  "ünï_" + "b" * 100])
def test_any_other_name_gets_a_short_ascii_c_identifier(name):
    identifier = build_fmu.model_identifier(name)
    assert C_IDENTIFIER.fullmatch(identifier), identifier
    assert len(identifier) <= build_fmu.MAX_IDENTIFIER == 64
    assert build_fmu.model_identifier(name) == identifier  # deterministic


def test_derived_identifiers_keep_names_apart_and_stay_readable():
    # names equal in their first 200 characters, or equal once the accents go
    names = ["a" * 200 + "x", "a" * 200 + "y", "grüße", "grusse", "gruße", "ß_ünï", "ß_uni"]
    identifiers = [build_fmu.model_identifier(n) for n in names]
    assert len(set(identifiers)) == len(names), identifiers
    assert build_fmu.model_identifier("größe_arm").startswith("gro_e_arm_")
    assert build_fmu.model_identifier("ß_ünï").startswith("uni_")
    assert build_fmu.model_identifier("机械臂").startswith("scene_")


@pytest.fixture(scope="module", params=list(ODD_NAMES))
def odd_fmu(request, tmp_path_factory):
    """(scene name, its scene file, its FMU): two_link renamed."""
    name = ODD_NAMES[request.param]
    folder = tmp_path_factory.mktemp(request.param)
    scene = folder / "scene.toml"
    text = (SCENES / "two_link.toml").read_text()
    scene.write_text(text.replace('name = "two_link"', f'name = "{name}"'), encoding="utf-8")
    return name, scene, build_fmu.build_fmu(scene, folder / "odd.fmu")  # validate_fmu: clean


def direct_outputs(scene):
    sim = model.Simulation(model.assemble(model.load_scene(scene)))
    for k in range(STEPS):
        sim.advance((k + 1) * 1e-3)
    return np.array([sim.output(n) for n in OUTPUTS])


def test_the_fmu_keeps_the_name_and_names_its_binaries_by_the_identifier(odd_fmu):
    name, _, fmu = odd_fmu
    identifier = build_fmu.model_identifier(name)
    md = fmpy.read_model_description(str(fmu))
    assert md.modelName == name
    assert md.coSimulation.modelIdentifier == identifier
    with zipfile.ZipFile(fmu) as z:
        binaries = [n for n in z.namelist() if n.startswith("binaries/")]
    assert f"binaries/linux64/{identifier}.so" in binaries
    assert all(n.rpartition("/")[2].rpartition(".")[0] == identifier for n in binaries), binaries


def test_the_fmu_loads_and_steps_in_fmpy(odd_fmu):
    name, scene, fmu = odd_fmu
    result = fmpy.simulate_fmu(str(fmu), stop_time=STEPS * 1e-3, output_interval=1e-3,
                               output=OUTPUTS)
    got = np.array([result[n][-1] for n in OUTPUTS])
    np.testing.assert_allclose(got, direct_outputs(scene), rtol=0, atol=1e-12)


@pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc for the C host")
def test_the_fmu_runs_in_a_c_host(odd_fmu, tmp_path):
    """tests/fmu/native/fmu_harness.c opens binaries/linux64/<modelIdentifier>.so as a native
    master (fmusim, the FMU Compliance Checker) does, in an empty environment: no locale,
    so the embedded interpreter must not take ASCII for file names (the FMU is unpacked
    into a folder named in UTF-8, as FMI's paths are)."""
    name, scene, fmu = odd_fmu
    exe = compile_native(tmp_path, "fmu_harness")
    unzip = tmp_path / "entpackt_ß_ünï"
    with zipfile.ZipFile(fmu) as z:
        z.extractall(unzip)
    md = fmpy.read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    r = subprocess.run([str(exe), str(unzip), md.coSimulation.modelIdentifier, md.guid, str(STEPS),
                        "0.001"] + [str(vr[n]) for n in OUTPUTS],
                       env={"PATH": "/usr/bin:/bin", **EVERY_FEATURE},
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0 and "done" in r.stdout, (r.stdout[-2000:], r.stderr[-2000:])
    got = {int(line.split()[1]): float(line.split()[2])
           for line in r.stdout.splitlines() if line.startswith("value ")}
    np.testing.assert_allclose([got[vr[n]] for n in OUTPUTS], direct_outputs(scene), rtol=0,
                               atol=1e-12)
