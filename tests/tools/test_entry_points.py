"""The project as an installed Python tool: `pip install -e .` gives the commands
flexbeam (the model's command line), flexbeam-build, flexbeam-run and flexbeam-sweep;
the scripts in the checkout (build_fmu.py, run_fmu.py, sweep.py, python -m model) are
the same programs; the installed top-level modules are the project's packages and
build_fmu only, and no package code edits sys.path."""
import importlib.metadata
import re
import subprocess
import sys
import sysconfig
import tomllib
from pathlib import Path

import pytest

import build_fmu
from support.fmu import fmu_path

ROOT = Path(__file__).resolve().parents[2]
COMMANDS = {"flexbeam": "flexbeam_tools.cli:main", "flexbeam-build": "build_fmu:main",
            "flexbeam-run": "flexbeam_tools.run_fmu:main",
            "flexbeam-sweep": "flexbeam_tools.sweep.cli:main"}
SCRIPTS = {"flexbeam": ["-m", "model"], "flexbeam-build": ["build_fmu.py"],
           "flexbeam-run": ["run_fmu.py"], "flexbeam-sweep": ["sweep.py"]}
TOP_LEVEL = {"model", "flexbeam_tools", "build_fmu"}
REINSTALL = "the installed project is not this checkout's: pip install -e ."


def distribution():
    return importlib.metadata.distribution("flexbeam-fmu")


def command(name, *args, cwd=ROOT):
    return subprocess.run([str(Path(sysconfig.get_path("scripts")) / name), *args], cwd=cwd,
                          capture_output=True, text=True, timeout=600)


def test_pyproject_declares_the_four_commands_and_the_install_has_them():
    with open(ROOT / "pyproject.toml", "rb") as f:
        assert tomllib.load(f)["project"]["scripts"] == COMMANDS
    installed = {e.name: e.value for e in distribution().entry_points
                 if e.group == "console_scripts"}
    assert installed == COMMANDS, REINSTALL


@pytest.mark.parametrize("name", list(COMMANDS))
@pytest.mark.slow
def test_each_command_and_its_checkout_script_answer_help(name):
    r = command(name, "--help")
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith(f"usage: {name} "), r.stdout[:200]
    script = subprocess.run([sys.executable, *SCRIPTS[name], "--help"], cwd=ROOT,
                            capture_output=True, text=True, timeout=600)
    assert script.returncode == 0, script.stderr
    # the same options, under the script's own name
    options = lambda text: sorted(set(re.findall(r"--[a-z][a-z-]*", text)))  # noqa: E731
    assert options(script.stdout) == options(r.stdout)


@pytest.mark.slow
def test_the_commands_run(tmp_path):
    """flexbeam simulate, flexbeam-run and flexbeam-sweep on short runs, from another
    folder; flexbeam-build refuses a bad scene with its message (a build is
    tests/test_fmu.py's)."""
    scene = ROOT / "scenes" / "two_link.toml"
    r = command("flexbeam", "simulate", str(scene), "--t-end", "0.01", "--out", "sim.csv",
                cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "sim.csv").read_text().startswith("time,")
    fmu = str(fmu_path("two_link"))
    r = command("flexbeam-run", fmu, "--stop-time", "0.01", cwd=tmp_path)
    assert r.returncode == 0 and "simulated 0 to 0.01 s in 10 steps" in r.stdout, r.stderr
    r = command("flexbeam-sweep", fmu, "--param", "beam1.EI=1e3,2e3", "--t-end", "0.01",
                "--backend", "serial", "--outputs", "joint2.angle", "--out", "sweep.csv",
                "--no-progress", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert len((tmp_path / "sweep.csv").read_text().splitlines()) == 3  # header + 2 cases
    (tmp_path / "bad.toml").write_text('name = "bad"\n')
    r = command("flexbeam-build", "bad.toml", "-o", "bad.fmu", cwd=tmp_path)
    assert r.returncode == 1 and "no beams" in r.stderr and "Fix:" in r.stderr, r.stderr
    assert not (tmp_path / "bad.fmu").exists()


def test_the_installed_top_level_modules_are_the_projects_packages_and_build_fmu():
    top = set(distribution().read_text("top_level.txt").split())
    assert top == TOP_LEVEL, REINSTALL


def test_no_package_code_edits_sys_path():
    """Imports resolve through the install; the FMU's slave package gets its path from
    the FMU's runtime."""
    files = [ROOT / "build_fmu.py", *(ROOT / "fmu_src" / "flexbeam_fmu").glob("*.py")]
    for package in TOP_LEVEL - {"build_fmu"}:
        files += (ROOT / package).rglob("*.py")
    edits = [f"{path.relative_to(ROOT)}:{n}" for path in files
             for n, line in enumerate(path.read_text().splitlines(), 1)
             if re.search(r"sys\.path\.(insert|append|extend)|sys\.path\[:0\]", line)]
    assert edits == []


def test_a_build_without_the_fmu_sources_says_what_it_needs(monkeypatch, tmp_path):
    """As from a broken install, with neither the checkout's fmu_src/ nor the installed
    package's copy (tests/tools/test_wheel.py builds from a wheel)."""
    monkeypatch.setattr(build_fmu, "SLAVE", tmp_path / "fmu_src" / "flexbeam_slave.py")
    with pytest.raises(build_fmu.BuildError, match=r"needs the FMU's sources.* reinstall"):
        build_fmu.build_fmu(out=tmp_path / "x.fmu")
    assert not (tmp_path / "x.fmu").exists()
