"""The main job's second half: run_fmu.py simulates a built FMU with FMPy."""
import csv
import subprocess
import sys

import numpy as np

from support.fmu import ROOT, fmu_path


def run(*args):
    return subprocess.run([sys.executable, str(ROOT / "run_fmu.py"), *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=600)


def test_run_fmu_prints_writes_and_plots(tmp_path):
    out, plot = tmp_path / "r.csv", tmp_path / "r.png"
    proc = run(str(fmu_path("two_link")), "--stop-time", "0.5", "--out", str(out),
               "--plot", str(plot), "--set", "beam1.EI=2e3")
    assert proc.returncode == 0, proc.stderr
    assert "simulated 0 to 0.5 s in 500 steps" in proc.stdout
    with open(out) as f:
        rows = list(csv.reader(f))
    assert rows[0][0] == "time" and "beam2.tip.x" in rows[0]
    data = np.array(rows[1:], dtype=float)
    assert data.shape[0] == 501 and np.all(np.isfinite(data))
    assert plot.stat().st_size > 10_000


def test_run_fmu_reports_a_bad_parameter():
    proc = run(str(fmu_path("two_link")), "--set", "beam1.EI=-1")
    assert proc.returncode == 1
    assert "beam1.EI must be > 0" in proc.stderr and "Traceback" not in proc.stderr


def test_run_fmu_with_an_input_file(tmp_path):
    signals = tmp_path / "in.csv"
    signals.write_text("time,joint1.torque\n0,10\n1,10\n")
    proc = run(str(fmu_path("two_link_torque")), "--stop-time", "0.3", "--input", str(signals),
               "--out", str(tmp_path / "r.csv"))
    assert proc.returncode == 0, proc.stderr
    with open(tmp_path / "r.csv") as f:
        rows = list(csv.reader(f))
    work = float(rows[-1][rows[0].index("energy.input_work")])
    assert work > 0.1


def test_run_fmu_types_values_from_the_model_description(tmp_path):
    """An Integer, a String and a Real parameter, each set from text: the FMU's own
    variable types decide, so the run takes them (8 elements: 17 nodes of output)."""
    out = tmp_path / "r.csv"
    proc = run(str(fmu_path("two_link")), "--stop-time", "0.05", "--out", str(out),
               "--set", "beam1.elements=8", "--set", "solver.method=verlet",
               "--set", "solver.dt=1e-4", "--set", "gravity=9")
    assert proc.returncode == 0, proc.stderr
    assert "simulated 0 to 0.05 s in 50 steps" in proc.stdout


def test_run_fmu_refuses_a_value_of_the_wrong_type_before_running():
    proc = run(str(fmu_path("two_link")), "--set", "beam1.elements=4.5")
    assert proc.returncode == 1
    assert "beam1.elements: '4.5' is not an integer (Integer parameter)" in proc.stderr
    assert "Traceback" not in proc.stderr and "simulated" not in proc.stdout


def test_run_fmu_names_the_closest_variables_for_an_unknown_name():
    proc = run(str(fmu_path("two_link")), "--set", "beam1.EJ=2e3")
    assert proc.returncode == 1
    assert "'beam1.EJ' is not a parameter or input" in proc.stderr
    assert "Did you mean beam1.EI" in proc.stderr and "Traceback" not in proc.stderr


def test_run_fmu_reports_a_malformed_input_file(tmp_path):
    signals = tmp_path / "in.csv"
    signals.write_text("time,joint1.torque\n0,10\n0.5,ten\n")
    proc = run(str(fmu_path("two_link_torque")), "--input", str(signals))
    assert proc.returncode == 1
    assert "line 3, column 'joint1.torque': 'ten' is not a number" in proc.stderr
    assert "Traceback" not in proc.stderr
