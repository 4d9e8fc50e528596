"""The main job's second half: run_fmu.py simulates a built FMU with FMPy."""
import csv
import subprocess
import sys

import numpy as np

from fmu_helpers import ROOT, fmu_path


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
