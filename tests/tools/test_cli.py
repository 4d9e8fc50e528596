"""The command line: python -m model simulate / spin-profile."""
import csv
import subprocess
import sys

import numpy as np
import pytest

from support.models import ROOT, SCENES


def run(*args, check=True):
    proc = subprocess.run([sys.executable, "-m", "model", *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=600)
    if check and proc.returncode != 0:
        raise AssertionError(proc.stderr)
    return proc


def read_csv(path):
    with open(path) as f:
        rows = list(csv.reader(f))
    return rows[0], np.array(rows[1:], dtype=float)


def test_simulate_writes_csv_and_plot(tmp_path):
    out, plot = tmp_path / "r.csv", tmp_path / "r.png"
    proc = run("simulate", str(SCENES / "two_link.toml"), "--t-end", "0.2", "--out", str(out),
               "--plot", str(plot), "--set", "beam1.EI=2e3", "--output-interval", "0.01")
    header, data = read_csv(out)
    assert header[0] == "time" and "beam2.flex.displacement" in header
    assert "energy.input_work" in header and "joint2.rate" in header
    assert data.shape == (21, len(header))
    assert data[-1, 0] == pytest.approx(0.2)
    assert plot.stat().st_size > 10_000
    assert "800 steps, 3200 force evaluations" in proc.stdout  # RK4: 4 per step


def test_simulate_with_input_file(tmp_path):
    signals = tmp_path / "in.csv"
    signals.write_text("time,joint1.torque\n0,0\n0.1,30\n0.2,30\n")
    out = tmp_path / "r.csv"
    run("simulate", str(SCENES / "two_link_torque.toml"), "--t-end", "0.2", "--input",
        str(signals), "--out", str(out))
    header, data = read_csv(out)
    work = data[:, header.index("energy.input_work")]
    assert work[-1] > 0.1  # the torque pushed the pendulum
    assert data[-1, header.index("joint1.angle")] > 0.01  # counter-clockwise


def test_bad_parameter_is_a_clear_error():
    proc = run("simulate", str(SCENES / "two_link.toml"), "--set", "beam2.EA=-1", check=False)
    assert proc.returncode != 0
    assert "beam2.EA must be > 0" in proc.stderr and "Traceback" not in proc.stderr


def test_unstable_step_is_a_clear_error():
    proc = run("simulate", str(SCENES / "two_link.toml"), "--dt", "1e-3", "--t-end", "0.5",
               check=False)
    assert proc.returncode != 0
    assert "largest stable step" in proc.stderr and "Traceback" not in proc.stderr


def test_spin_profile(tmp_path):
    out = tmp_path / "spin.csv"
    run("spin-profile", "--omega", "6", "--t-end", "20", "--out", str(out))
    header, data = read_csv(out)
    assert header == ["time", "joint1.angle", "joint1.rate", "joint1.acceleration"]
    assert data[-1, 2] == pytest.approx(6.0)
    # the angle is the integral of the rate: trapezoid check
    t, angle, rate = data[:, 0], data[:, 1], data[:, 2]
    integral = np.concatenate([[0], np.cumsum(0.5 * (rate[1:] + rate[:-1]) * np.diff(t))])
    assert np.max(np.abs(integral - angle)) < 1e-5


def test_bad_scene_or_setting_is_one_error_line(tmp_path):
    garbage = tmp_path / "garbage.toml"
    garbage.write_bytes(b"\x00\xff\xfe\x89PNG")
    two_link = str(SCENES / "two_link.toml")
    cases = [([str(garbage)], "not a text file"),
             ([str(tmp_path)], "is a directory"),
             ([two_link, "--set", "beam1.elements=1e9"], "beam1.elements must be <= "),
             ([two_link, "--set", "gravity=inf"], "gravity = inf is not finite"),
             ([two_link, "--set", "beam1.EI"], "expected NAME=VALUE"),
             ([two_link, "--set", "beam1.EJ=3"], "unknown parameter 'beam1.EJ'")]
    for args, text in cases:
        proc = run("simulate", *args, check=False)
        assert proc.returncode != 0
        lines = proc.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("error: ") and text in lines[0], \
            proc.stderr
        assert "Fix:" in lines[0] and proc.stdout == ""
