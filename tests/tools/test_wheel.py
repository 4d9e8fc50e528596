"""The project installed from its wheel (not editable, no checkout beside it): the
commands find the bundled scenes and the FMU's sources in the package, build two_link
by name from an unrelated folder and run it, and say the project's one version.

The fresh venv installs the wheel alone (--no-deps) and takes numpy, scipy, numba,
pythonfmu and fmpy from this venv's site-packages (a .pth line: no registry needed);
that folder's editable install of the checkout is not active there (a .pth file runs
only in a site folder)."""
import subprocess
import sys
import sysconfig
import tomllib
import venv
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def run(*command, cwd, timeout=900):
    r = subprocess.run([str(c) for c in command], cwd=cwd, capture_output=True, text=True,
                       timeout=timeout)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-3000:]
    return r.stdout


@pytest.mark.slow
def test_a_wheel_install_builds_and_runs_two_link_by_name(tmp_path):
    with open(ROOT / "pyproject.toml", "rb") as f:
        version = tomllib.load(f)["project"]["version"]
    run(sys.executable, "-m", "pip", "wheel", "--no-deps", "-q",
        "-w", tmp_path / "dist", ROOT, cwd=tmp_path)
    wheel, = (tmp_path / "dist").glob("flexbeam_fmu-*.whl")
    env = tmp_path / "env"
    venv.create(env, with_pip=False)
    site, = env.glob("lib/python*/site-packages")
    (site / "deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    run(sys.executable, "-m", "pip", "--python", env / "bin" / "python", "install", "-q",
        "--no-deps", wheel, cwd=tmp_path)
    work = tmp_path / "elsewhere"
    work.mkdir()
    where = run(env / "bin" / "python", "-c", "import build_fmu, model; "
                "print(build_fmu.SLAVE); print(model.__file__)", cwd=work)
    assert str(ROOT) not in where and str(site) in where  # the installed copies, not the checkout
    assert run(env / "bin" / "flexbeam", "--version", cwd=work).strip() == f"flexbeam {version}"
    assert "two_link_torque" in run(env / "bin" / "flexbeam", "scenes", cwd=work)
    out = run(env / "bin" / "flexbeam-build", "two_link", "-o", "two_link.fmu", cwd=work)
    assert "validate_fmu: no problems" in out
    out = run(env / "bin" / "flexbeam-run", "two_link.fmu", "--stop-time", "0.01", cwd=work)
    assert "simulated 0 to 0.01 s in 10 steps" in out
    import fmpy
    md = fmpy.read_model_description(str(work / "two_link.fmu"))
    assert (md.version, md.generationTool) == (version, f"flexbeam-fmu {version}")
