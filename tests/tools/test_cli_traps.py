"""What a newcomer meets on the command lines: the bundled scenes by name and what they
offer (``flexbeam scenes``, ``flexbeam info``), no abbreviated options, hints and numbers
that say the truth, one line for an input column that is no input and for a bad
parameter (naming where it came from), a quiet end on a closed pipe, and flexbeam-run
saying what it ran. Most need no compile: the errors come before any run, and the FMU
tests share the two_link FMU the other tests build (support.fmu.fmu_path)."""
import subprocess
import sys
from collections import namedtuple

import numpy as np
import pytest

import build_fmu
import model
from flexbeam_tools import bundled
from flexbeam_tools.cli import main as flexbeam
from flexbeam_tools.plotting import bode_phase, shown_damping
from flexbeam_tools.run_fmu import main as flexbeam_run
from flexbeam_tools.sweep import SpecError, run_sweep
from flexbeam_tools.sweep.cli import main as flexbeam_sweep
from flexbeam_tools.sweep.signals import read_input_csv
from support.fmu import fmu_path
from support.models import ROOT, SCENES


def error_of(main, *argv):
    """The one-line error a command ends with (SystemExit's message, or its stderr)."""
    with pytest.raises(SystemExit) as exc:
        main(list(argv))
    return str(exc.value.code)


# -- the bundled scenes, and what a scene offers -----------------------------------------
def test_flexbeam_scenes_lists_every_bundled_scene_with_its_description(capsys):
    assert flexbeam(["scenes"]) == 0
    out = capsys.readouterr().out
    for path in SCENES.glob("*.toml"):
        scene = model.load_scene(path)
        assert f"{scene.name}  " in out and (scene.description or "") in out


def test_a_bundled_scene_is_found_by_name_and_a_wrong_name_lists_them(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # not the checkout: the name is not a file here
    assert bundled.scene_file("two_link") == SCENES / "two_link.toml"
    assert build_fmu.DEFAULT_SCENE == SCENES / "two_link.toml"
    with pytest.raises(model.SceneError, match=r"no bundled scene .*two_link_torque"):
        bundled.scene_file("two_lnk")
    assert "two_link_torque" in error_of(flexbeam, "info", "two_lnk")


def test_flexbeam_info_lists_inputs_outputs_parameters_and_states(capsys):
    assert flexbeam(["info", "single_link"]) == 0
    out = capsys.readouterr().out
    assert "\n1 input " in out and "hub.torque" in out  # one input, a plural right
    assert "\n20 outputs" not in out and "link.tip.x" in out
    lines = {line.split()[0]: line.split() for line in out.splitlines() if line.startswith("  ")}
    # name, type, default, unit, range, description
    assert lines["link.elements"][1:7] == ["Integer", "8", "-", ">=", "2,", "<="]
    assert lines["link.EI"][1] == "Real" and lines["link.EI"][3] == "N.m2"
    assert lines["solver.method"][1:5] == ["String", "rk4", "-", "rk4|verlet|dopri5|genalpha"]
    states = model.state_names(model.assemble(model.load_scene(SCENES / "single_link.toml")))
    assert f"{len(states)} continuous states" in out and states[0] in out


# -- no abbreviations --------------------------------------------------------------------
@pytest.mark.parametrize("main, argv", [
    (flexbeam, ["linearize", "single_link", "--plot", "bode.png"]),  # was --plot-modes
    (flexbeam, ["simulate", "two_link", "--out-int", "0.1"]),
    (flexbeam_run, ["x.fmu", "--stop", "1"]),
    (flexbeam_sweep, ["x.fmu", "--param", "beam1.EI=1,2", "--out", "s.csv", "--no-prog"]),
    (build_fmu.main, ["two_link", "--fmi", "3"])])
def test_no_command_takes_an_abbreviated_option(main, argv, capsys):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2 and "unrecognized arguments" in capsys.readouterr().err


# -- hints and numbers ---------------------------------------------------------------
def test_the_bode_hint_names_the_scenes_own_input_and_output():
    assert "--pair joint1.torque:beam1.tip.x" in error_of(
        flexbeam, "linearize", "two_link_torque", "--bode", "b.png")
    assert "two_link has no inputs" in error_of(flexbeam, "linearize", "two_link", "--bode",
                                                "b.png")


def test_a_damping_ratio_below_the_eigenvalue_solvers_round_off_is_zero():
    Mode = namedtuple("Mode", "eigenvalue damping_ratio")
    lm = namedtuple("LM", "A")(np.array([[0.0, 1.0], [-1e4, 0.0]]))  # ||A||_1 = 1e4
    noise = np.finfo(float).eps * 1e4  # 2.2e-12
    assert shown_damping(Mode(complex(-0.5 * noise, 100), -0.5 * noise / 100), lm) == 0.0
    real = Mode(complex(-0.1, 100), 1e-3)  # a damping, however small, far above the noise
    assert shown_damping(real, lm) == 1e-3


def test_the_phase_of_a_lag_starts_in_minus_180_to_0_never_at_plus_180():
    w = np.geomspace(1e-2, 1e2, 200)
    lag = bode_phase(1 / (1 + 1j * w))
    assert -180 < lag[0] <= 0 and lag[-1] == pytest.approx(-89.4, abs=0.1)
    inverted = bode_phase(-1 / (1 + 1j * w))  # a negative gain: -180 and further down
    assert inverted[0] == pytest.approx(-180.6, abs=0.1) and inverted[-1] < inverted[0]
    assert bode_phase(1j * w / (1 + 1j * w))[0] == pytest.approx(89.4, abs=0.1)  # a lead


# -- input columns that are no inputs ---------------------------------------------
@pytest.fixture
def misnamed(tmp_path):
    path = tmp_path / "in.csv"
    path.write_text("time,joint1.torq\n0,0\n1,1\n")
    return path


@pytest.mark.parametrize("command", ["simulate", "linearize"])
def test_a_column_that_is_no_input_is_one_line_before_anything_runs(command, misnamed):
    message = error_of(flexbeam, command, "two_link_torque", "--input", str(misnamed))
    assert "\n" not in message and "joint1.torq " in message
    assert "inputs: joint1.torque, joint2.torque" in message


def test_flexbeam_run_and_sweeps_refuse_a_column_that_is_no_input(misnamed, capsys):
    fmu = str(fmu_path("two_link"))  # no inputs
    assert flexbeam_run([fmu, "--input", str(misnamed)]) == 1
    err = capsys.readouterr().err
    last = err.strip().splitlines()[-1]  # (a first build's compile note may come before)
    assert last.endswith("in.csv: column joint1.torq is not an input of two_link; its inputs: "
                         "none"), err
    assert "FMU" not in err and "simulated" not in err  # before the run
    with pytest.raises(SpecError, match="joint1.torq is not an input of two_link"):
        run_sweep(fmu, params={"beam1.EI": [1e3]}, input=read_input_csv(misnamed),
                  backend="serial", progress=False)


# -- a bad parameter names itself and where it came from ----------------------------
def test_a_bad_set_names_the_parameter_and_set_not_the_scene_file():
    message = error_of(flexbeam, "simulate", "two_link", "--set", "beam2.EI=-5")
    assert message.startswith("error: beam2.EI (from --set): EI = -5 is out of range")
    assert "two_link.toml" not in message


def test_a_bad_start_value_names_the_parameter_not_the_fmus_temporary_file(capsys):
    fmu = str(fmu_path("two_link"))
    assert flexbeam_run([fmu, "--stop-time", "0.01", "--set", "beam2.EI=-5"]) == 1
    err = capsys.readouterr().err
    assert "beam2.EI (from a start value): EI = -5 is out of range" in err, err
    assert "flexbeam_scene.toml" not in err and "/tmp" not in err
    r = run_sweep(fmu, params={"beam2.EI": [-5.0]}, t_end=0.01, backend="serial",
                  progress=False)
    assert "beam2.EI (from a start value)" in r.failure_report()
    assert "flexbeam_scene.toml" not in r.failure_report()


# -- a closed pipe -------------------------------------------------------------------
def test_a_closed_pipe_ends_the_command_quietly():
    """The reader is gone before the command writes (``flexbeam scenes | head -0``)."""
    proc = subprocess.Popen([sys.executable, "-m", "model", "scenes"], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    proc.stdout.close()
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=120) == 1 and err == "", err


# -- flexbeam-run says what it ran -----------------------------------------------------
@pytest.mark.parametrize("interface, said", [
    ("cs", "FMI 2.0 co-simulation, simulated 0 to 0.01 s in 10 steps with FMPy ("),
    ("me", "FMI 2.0 Model Exchange, simulated 0 to 0.01 s in 10 steps with FMPy's CVODE, "
           "rtol 1e-09 (")])
def test_flexbeam_run_says_the_fmi_version_and_interface_it_ran(interface, said, capsys):
    assert flexbeam_run([str(fmu_path("two_link")), "--stop-time", "0.01", "--interface",
                         interface]) == 0
    out = capsys.readouterr().out
    assert said in out, out
    # FMPy hands the declared tolerance to co-simulation too: no note that it does not
    # apply to rk4 at every run
    assert "does not apply" not in out


def test_one_version_everywhere(capsys):
    """pyproject.toml's, in flexbeam --version, model.__version__ and the build's (the
    modelDescription's version and generationTool: tests/tools/test_fmu_in_a_master.py)."""
    import tomllib
    with open(ROOT / "pyproject.toml", "rb") as f:
        version = tomllib.load(f)["project"]["version"]
    assert model.__version__ == build_fmu.version() == version
    with pytest.raises(SystemExit):
        flexbeam(["--version"], prog="flexbeam")
    assert capsys.readouterr().out.strip() == f"flexbeam {version}"


@pytest.mark.parametrize("main, argv", [
    (flexbeam, ["simulate", "two_link", "--animate", "arm.avi"]),
    (flexbeam_run, ["x.fmu", "--animate", "arm.avi"])])
def test_an_animation_file_that_cannot_be_written_is_refused_before_the_run(main, argv, capsys):
    try:
        status = main(argv)
    except SystemExit as exc:
        status, err = 1, str(exc.code)
    else:
        err = capsys.readouterr().err
    assert status == 1 and "arm.avi: give a .gif" in err
