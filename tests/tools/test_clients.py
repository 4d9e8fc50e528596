"""The helpers the command line, flexbeam-run and sweeps share (flexbeam_tools): the
signal CSV reader and the BLAS thread setting."""
import pytest

import model
from flexbeam_tools.blas_threads import SINGLE_THREAD, single_thread_blas
from model.scene.signal_csv import read_columns
from flexbeam_tools.sweep import read_input_csv


def write(tmp_path, text):
    path = tmp_path / "signals.csv"
    path.write_text(text)
    return path


def test_one_reader_serves_the_simulator_and_the_fmu_clients(tmp_path):
    path = write(tmp_path, "joint1.torque, time\n1.5,0\n2.5,0.5\n\n-1,1\n")
    columns = read_columns(path)
    assert list(columns) == ["joint1.torque", "time"]
    assert columns["joint1.torque"].tolist() == [1.5, 2.5, -1.0]
    signals = read_input_csv(path)  # FMPy's layout: time first
    assert signals.dtype.names == ("time", "joint1.torque")
    assert signals["time"].tolist() == [0.0, 0.5, 1.0]
    direct = model.InputSignals.from_csv(path)
    assert direct.times.tolist() == [0.0, 0.5, 1.0]
    assert direct.value("joint1.torque", 0.25) == pytest.approx(2.0)


def test_a_repeated_time_is_a_jump_for_fmpy_and_refused_by_the_simulator(tmp_path):
    path = write(tmp_path, "time,joint1.torque\n0,0\n1,0\n1,5\n2,5\n")
    assert read_input_csv(path)["joint1.torque"].tolist() == [0.0, 0.0, 5.0, 5.0]
    with pytest.raises(ValueError, match="must increase strictly"):
        model.InputSignals.from_csv(path)


@pytest.mark.parametrize("text, message", [
    ("", "empty file"),
    ("torque\n1\n", "no 'time' column"),
    ("time,a,a\n0,1,2\n", "repeated: a"),
    ("time,a\n", "no rows"),
    ("time,a\n0,1\n1\n", r"line 3: 1 values for 2 columns"),
    ("time,a\n0,1\n1,x\n", r"line 3, column 'a': 'x' is not a number"),
    ("time,a\n0,nan\n", r"line 2, column 'a': nan is not finite"),
    ("time,a\n0,1\n2,1\n1,1\n", r"must not decrease \(it goes back after t = 2\)"),
])
def test_a_malformed_signal_file_is_refused_with_where_and_why(tmp_path, text, message):
    path = write(tmp_path, text)
    with pytest.raises(ValueError, match=message) as info:
        read_columns(path)
    assert str(path) in str(info.value)


def test_single_thread_blas_fills_in_and_keeps_what_the_user_set():
    env = {"OPENBLAS_NUM_THREADS": "4"}
    assert single_thread_blas(env) is env
    assert env == {**SINGLE_THREAD, "OPENBLAS_NUM_THREADS": "4"}
