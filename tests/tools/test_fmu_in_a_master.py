"""The FMU in a user's master, as docs/fmu_in_your_master.md has it: the model
description says the project's name, version and the tolerance Model Exchange needs;
FMPy's CVODE with no tolerance given (the declared one) agrees with co-simulation; the
libcosim snippet of the page runs and gives FMPy's numbers. On the two_link FMU the
other tests build (support.fmu.fmu_path)."""
import re
import tomllib

import fmpy
import numpy as np
import pytest

import build_fmu
from support.fmu import fmu_path
from support.models import ROOT

PAGE = ROOT / "docs" / "fmu_in_your_master.md"


def test_the_model_description_says_the_project_version_and_the_tolerance(fmu):
    with open(ROOT / "pyproject.toml", "rb") as f:
        version = tomllib.load(f)["project"]["version"]
    md = fmpy.read_model_description(str(fmu("two_link")))
    assert (md.version, md.generationTool) == (version, f"flexbeam-fmu {version}")
    assert float(md.defaultExperiment.tolerance) == build_fmu.ME_TOLERANCE == 1e-9
    assert "tolerance of **1e-9**" in PAGE.read_text()


@pytest.mark.slow
def test_fmpy_cvode_at_the_declared_tolerance_is_within_a_micrometre_of_co_simulation():
    """Every position output over 2 s (measured: 1.1e-7 m; benchmarks/fmu/me_tolerance.py)."""
    fmu = str(fmu_path("two_link"))
    md = fmpy.read_model_description(fmu)
    names = [v.name for v in md.modelVariables if v.causality == "output" and v.unit == "m"]
    me = fmpy.simulate_fmu(fmu, fmi_type="ModelExchange", stop_time=2.0, output_interval=1e-3,
                           output=names)
    cs = fmpy.simulate_fmu(fmu, stop_time=2.0, output_interval=1e-3, output=names,
                           relative_tolerance=1e-10, start_values={"solver.method": "dopri5"})
    difference = max(float(np.max(np.abs(me[n] - cs[n]))) for n in names)
    assert difference < 1e-6, difference


@pytest.mark.slow
def test_the_pages_libcosim_snippet_runs_and_gives_fmpys_result():
    pytest.importorskip("libcosimpy")
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    log_output_level(CosimLogLevel.WARNING)
    section = PAGE.read_text().split("## OSP libcosim", 1)[1]
    snippet = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    fmu = str(fmu_path("two_link"))
    scope = {}
    exec(snippet.replace('"build/two_link.fmu"', repr(fmu)), scope)
    r = fmpy.simulate_fmu(fmu, stop_time=2.0, output_interval=1e-3, output=["beam2.tip.x"],
                          start_values={"beam1.EI": 2e3})
    assert scope["tip_x"] == pytest.approx(float(r["beam2.tip.x"][-1]), abs=1e-12)


def test_a_python_without_the_packages_gets_the_pinned_pip_line(tmp_path):
    """The runtime's interpreter check (``interpreter.py --check``, run by the Python it
    asks) gives the line of the FMU's requirements.txt, with its pins, not bare names."""
    import shutil
    import subprocess
    bare = shutil.which("python3", path="/usr/bin:/bin")
    if bare is None or subprocess.run([bare, "-c", "import numba"],
                                      capture_output=True).returncode == 0:
        pytest.skip("needs a system python3 without numba")
    package = tmp_path / "flexbeam_fmu"
    package.mkdir()
    for name in ("interpreter.py", "requirements.py"):
        shutil.copy(build_fmu.SLAVE_PACKAGE / name, package / name)
    (tmp_path / "requirements.txt").write_text("numpy>=2.0,<3\nscipy>=1.11,<2\nnumba==0.68.*\n")
    r = subprocess.run([bare, "-I", str(package / "interpreter.py"), "--check"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 3, r.stdout + r.stderr
    assert r.stdout.startswith("flexbeam.problem=") and "numba is missing" in r.stdout
    assert "-m pip install" in r.stdout and "'numba==0.68.*'" in r.stdout, r.stdout
