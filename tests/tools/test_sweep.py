"""Parameter sweeps over the FMU (sweep.py, the flexbeam_tools.sweep package).

FMUs are built once per session with build_fmu.py. Cases are kept short
(t_end 0.2-1 s of the two_link scenes, ~0.05 s of wall time each) so the whole
file runs in well under two minutes on 2 cores.
"""
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from flexbeam_tools.sweep import SpecError, make_cases, parse_spec, read_csv, read_npz, run_sweep
from flexbeam_tools.sweep.results import STATS

ROOT = Path(__file__).resolve().parents[2]


def _build(scene, out):
    subprocess.run([sys.executable, str(ROOT / "build_fmu.py"), str(ROOT / "scenes" / scene),
                    "-o", str(out)], check=True, cwd=ROOT, capture_output=True, text=True)
    return out


@pytest.fixture(scope="session")
def two_link(tmp_path_factory):
    return _build("two_link.toml", tmp_path_factory.mktemp("fmu") / "two_link.fmu")


@pytest.fixture(scope="session")
def two_link_torque(tmp_path_factory):
    return _build("two_link_torque.toml", tmp_path_factory.mktemp("fmu") / "two_link_torque.fmu")


def numeric_columns(result):
    return [c for c in result.columns
            if c not in ("status", "message", "wall_time") and c not in result.parameters]


def assert_same_numbers(a, b):
    """Equal to the last bit: same statuses, same parameters, same figures (NaN == NaN)."""
    assert a.columns == b.columns
    assert [r["status"] for r in a.rows] == [r["status"] for r in b.rows]
    for p in a.parameters:
        assert [r[p] for r in a.rows] == [r[p] for r in b.rows]
    for c in numeric_columns(a):
        np.testing.assert_array_equal(a[c], b[c], err_msg=c)  # exact, no tolerance
    for sa, sb in zip(a.series, b.series):
        assert sa.dtype == sb.dtype
        for name in sa.dtype.names:
            np.testing.assert_array_equal(sa[name], sb[name], err_msg=name)


# -- SPEC strings ------------------------------------------------------------------
def test_spec_lists_and_ranges():
    assert parse_spec("0,0.1,0.26") == [0.0, 0.1, 0.26]
    assert parse_spec("0:1:5") == [0.0, 0.25, 0.5, 0.75, 1.0]
    log = parse_spec("1e2:1e4:3:log")
    assert log == pytest.approx([1e2, 1e3, 1e4], rel=1e-12)
    assert parse_spec("2,4,8", "Integer") == [2, 4, 8]
    assert all(type(v) is int for v in parse_spec("2:32:5:log", "Integer"))  # 2,4,8,16,32
    assert parse_spec("2:32:5:log", "Integer") == [2, 4, 8, 16, 32]
    assert parse_spec("rk4,verlet", "String") == ["rk4", "verlet"]
    assert parse_spec("5", "Real") == [5.0]
    for bad, kind in [("2:5:3", "Integer"),      # 2, 3.5, 5: not integers
                      ("2.5", "Integer"), ("1:2", "Real"), ("0:1:3:cubic", "Real"),
                      ("-1:10:3:log", "Real"), ("a,b", "Real"), ("1,,2", "String")]:
        with pytest.raises(SpecError):
            parse_spec(bad, kind)


@pytest.mark.slow
def test_grid_typing_and_unknown_names(two_link):
    from fmpy import read_model_description
    md = read_model_description(str(two_link))
    names, cases = make_cases(md, {"beam1.elements": "2,4", "solver.method": "rk4,verlet",
                                   "beam1.EI": "1e3"})
    assert names == ["beam1.elements", "solver.method", "beam1.EI"]
    assert [c for _, c in cases][:2] == [
        {"beam1.elements": 2, "solver.method": "rk4", "beam1.EI": 1000.0},
        {"beam1.elements": 2, "solver.method": "verlet", "beam1.EI": 1000.0}]
    assert len(cases) == 4 and [i for i, _ in cases] == [0, 1, 2, 3]
    with pytest.raises(SpecError, match="beam1.EI"):  # suggests the close name
        make_cases(md, {"beam1.ei": "1,2"})


# -- backends ----------------------------------------------------------------------
SMALL = dict(params={"beam2.elements": "2,4", "solver.method": "rk4,verlet",
                     "beam2.EI": "3e2,3e3"},
             start_values={"solver.dt": 1e-4},  # stable for verlet at 2 and 4 elements
             outputs=["beam2.flex.displacement", "joint2.angle", "beam2.tip.y"],
             t_end=0.2, series=True, progress=False)


@pytest.fixture(scope="module")
def serial_small(two_link):
    return run_sweep(two_link, backend="serial", **SMALL)


@pytest.mark.slow
def test_serial_sweep_is_sane(serial_small):
    r = serial_small
    assert len(r) == 8 and not r.failed, r.failure_report()
    # the cases differ from each other, so equality across backends is not trivial
    assert len(set(r["beam2.flex.displacement.max"].tolist())) == 8
    assert all(len(s) == 201 for s in r.series)  # 0..0.2 s every 1e-3 s
    # energy is conserved to the integrator's error (~1e-5 J against a swing energy ~0.8 J)
    assert np.all(r["energy.error"] < 1e-3)


@pytest.mark.slow
def test_processes_match_serial_to_the_last_bit(two_link, serial_small):
    # two worker processes, each running a different subset of cases on one instance
    # with reset() between them: any state left over by reset would show here
    r = run_sweep(two_link, backend="processes", workers=2, **SMALL)
    assert_same_numbers(serial_small, r)


@pytest.mark.slow
def test_dask_local_cluster_matches_serial_to_the_last_bit(two_link, serial_small):
    pytest.importorskip("dask.distributed")
    r = run_sweep(two_link, backend="dask", workers=2, **SMALL)
    assert_same_numbers(serial_small, r)


@pytest.mark.slow
def test_dask_scheduler_address_runs_and_cleans_up(two_link):
    # the --scheduler path: a cluster that outlives the sweep (here a LocalCluster on
    # localhost, reached by its address); the FMU goes to the workers with a worker
    # plugin, and the sweep frees it there and unregisters the plugin when done
    distributed = pytest.importorskip("dask.distributed")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        cases = [{"beam2.EI": 1e3}, {"beam2.EI": -1.0}, {"beam2.EI": 1e3}]
        r = run_sweep(two_link, cases=cases, outputs=["joint2.angle"], t_end=0.2,
                      scheduler=cluster.scheduler_address, progress=False)
        assert [row["status"] for row in r.rows] == ["ok", "failed", "ok"]
        assert r.rows[0]["joint2.angle.final"] == r.rows[2]["joint2.angle.final"]
        with distributed.Client(cluster) as client:
            loaded = client.run(lambda: len(__import__("flexbeam_tools.sweep.runner").sweep.runner._RUNNERS))
            plugins = client.run(lambda dask_worker: [p for p in dask_worker.plugins
                                                      if p.startswith("sweep-fmu")])
        assert list(loaded.values()) == [0] and list(plugins.values()) == [[]]


# -- failures ----------------------------------------------------------------------
@pytest.mark.slow
def test_failed_cases_are_recorded_and_the_sweep_goes_on(two_link):
    cases = [{"beam1.EI": 1e3}, {"beam1.EI": -1.0},          # invalid: fails initialization
             {"beam1.EI": 3e3}, {"solver.dt": 2e-3},          # too large a step: diverges
             {"beam1.EI": 1e3}]
    # serial: one instance runs every case, so cases 2 and 4 run right after a failure
    r = run_sweep(two_link, cases=cases, outputs=["beam2.flex.displacement"], t_end=0.3,
                  backend="serial", progress=False)
    assert [row["status"] for row in r.rows] == ["ok", "failed", "ok", "failed", "ok"]
    invalid, diverged = r.rows[1]["message"], r.rows[3]["message"]
    assert "initialization" in invalid and "EI" in invalid and "-1" in invalid
    assert "diverged" in diverged and "solver.dt <=" in diverged  # the FMU's stable-step hint
    assert np.isnan(r["beam2.flex.displacement.max"][[1, 3]]).all()
    # the instance is usable again after each failure: the repeated case is bit-identical
    assert r.rows[4]["beam2.flex.displacement.max"] == r.rows[0]["beam2.flex.displacement.max"]
    report = r.failure_report()
    assert report.startswith("2 of 5 cases failed") and "case 1" in report and "case 3" in report


@pytest.mark.slow
def test_a_failing_reset_gets_a_new_instance(two_link, monkeypatch):
    from fmpy.fmi1 import FMICallException
    from fmpy.fmi2 import FMU2Slave
    calls = []
    real_reset = FMU2Slave.reset

    def flaky_reset(self):
        calls.append(1)
        if len(calls) == 1:
            raise FMICallException("fmi2Reset", 3)
        return real_reset(self)

    monkeypatch.setattr(FMU2Slave, "reset", flaky_reset)
    r = run_sweep(two_link, cases=[{"beam2.EI": 2e3}, {"beam2.EI": 2e3}],
                  outputs=["beam2.flex.displacement"], t_end=0.2, backend="serial",
                  progress=False)
    assert calls and [row["status"] for row in r.rows] == ["ok", "ok"]
    assert any("reset failed" in m for _, _, m in r.logs[0])
    assert r.rows[0]["beam2.flex.displacement.max"] == r.rows[1]["beam2.flex.displacement.max"]


# -- physics -----------------------------------------------------------------------
@pytest.mark.slow
def test_results_are_physically_ordered(two_link):
    # a stiffer beam2 deflects less: max |flexural tip displacement| falls with EI
    # (measured: by a factor of 2 or more between neighbouring values: strict order is robust)
    r = run_sweep(two_link, {"beam2.EI": "1e2:1e4:5:log"}, outputs=["beam2.flex.displacement"],
                  t_end=1.0, workers=2, progress=False)
    assert not r.failed, r.failure_report()
    amp = np.maximum(np.abs(r["beam2.flex.displacement.min"]),
                     np.abs(r["beam2.flex.displacement.max"]))
    assert np.all(np.diff(amp) < 0), amp
    # stronger gravity: the pendulum swings faster, max kinetic energy rises (~ with g)
    g = run_sweep(two_link, {"gravity": "2,4,9.81,20"}, outputs=["energy.kinetic"], t_end=1.0,
                  workers=2, progress=False)
    ke = g["energy.kinetic.max"]
    assert not g.failed and np.all(np.diff(ke) > 0), ke


@pytest.mark.slow
def test_input_signals_drive_the_torque_joints(two_link_torque, tmp_path):
    signals = tmp_path / "torque.csv"
    signals.write_text("time,joint1.torque\n0,1.0\n1,1.0\n")
    r = run_sweep(two_link_torque, {"beam1.EI": "1e3,2e3"}, outputs=["energy.input_work"],
                  t_end=0.3, input=signals, backend="serial", progress=False)
    rest = run_sweep(two_link_torque, {"beam1.EI": "1e3,2e3"}, outputs=["energy.input_work"],
                     t_end=0.3, backend="serial", progress=False)
    # a constant 1 N.m on a pendulum starting at rest does positive work; none without it
    assert np.all(r["energy.input_work.final"] > 1e-3), r["energy.input_work.final"]
    assert np.all(np.abs(rest["energy.input_work.final"]) < 1e-12)


# -- command line ------------------------------------------------------------------
@pytest.mark.slow
def test_cli_end_to_end(two_link, tmp_path):
    out, plot, series = tmp_path / "results.csv", tmp_path / "summary.png", tmp_path / "s.npz"
    cmd = [sys.executable, str(ROOT / "sweep.py"), str(two_link),
           "--param", "beam1.elements=2,4", "--param", "beam1.EI=-1,1e3",
           "--outputs", "beam2.flex.displacement,joint1.angle", "--t-end", "0.2",
           "--workers", "2", "--out", str(out), "--plot", str(plot), "--series", str(series)]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert "4 cases" in done.stdout and "2 failed" in done.stdout
    assert "2 of 4 cases failed" in done.stdout  # the reasons, at the end
    columns, rows = read_csv(out)
    figures = [f"{o}.{s}" for o in ("beam2.flex.displacement", "joint1.angle") for s in STATS]
    assert columns == (["case", "beam1.elements", "beam1.EI", "status", "message"] + figures
                       + ["energy.error", "wall_time"])
    assert [r["status"] for r in rows] == ["failed", "ok", "failed", "ok"]
    assert [r["beam1.elements"] for r in rows] == [2, 2, 4, 4]
    assert all(not r["message"] for r in rows if r["status"] == "ok")  # empty cell
    assert all("EI" in r["message"] for r in rows if r["status"] == "failed")
    assert all(isinstance(r[f], float) for r in rows if r["status"] == "ok" for f in figures)
    assert plot.stat().st_size > 10_000
    # the binary file holds the same table (floats round-trip exactly through the CSV)
    table = read_npz(series)
    for c in figures:
        assert [r[c] for r in rows if r["status"] == "ok"] == \
            [r[c] for r in table.rows if r["status"] == "ok"]
    assert table.series[1]["time"][-1] == pytest.approx(0.2)


@pytest.mark.slow
def test_cli_reports_a_bad_spec(two_link, tmp_path):
    done = subprocess.run([sys.executable, str(ROOT / "sweep.py"), str(two_link), "--param",
                           "beam1.elements=2:5:3", "--out", str(tmp_path / "x.csv")],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode != 0 and "not an integer" in done.stderr


# -- both FMI versions --------------------------------------------------------------
@pytest.mark.slow
def test_flexbeam_run_and_the_sweeps_take_an_fmu_of_either_fmi_version(fmu, tmp_path, capsys):
    """flexbeam-run and run_sweep on the FMU of each version: the runs, the sweep's failures
    with the FMU's message, and its values those of the model itself (the FMU's results
    are the direct simulation's, tests/fmu/test_fmu.py)."""
    import model
    from flexbeam_tools.run_fmu import main as run_main
    path = str(fmu("two_link"))
    out = tmp_path / "run.csv"
    assert run_main([path, "--stop-time", "0.05", "--set", "beam1.EI=2e3",
                     "--set", "solver.method=dopri5", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "simulated 0 to 0.05 s in 50 steps" in text and out.is_file()
    r = run_sweep(path, params={"beam1.EI": "1e2:1e3:2", "solver.dt": [0.0, 2e-3]},
                  outputs=["joint2.angle"], t_end=0.02, backend="serial", progress=False)
    assert list(r["status"]) == ["ok", "failed", "ok", "failed"]
    assert "largest stable step" in r.failure_report()
    h = r.info["output_interval"]
    for row in (row for row in r.rows if row["status"] == "ok"):
        sim = model.Simulation(model.assemble(model.load_scene(
            ROOT / "scenes" / "two_link.toml", overrides={"beam1.EI": row["beam1.EI"]})))
        for k in range(round(0.02 / h)):
            sim.advance((k + 1) * h)
        assert row["joint2.angle.final"] == sim.output("joint2.angle"), row


def test_flexbeam_run_fails_a_diverging_run_with_the_fmus_message(fmu, capsys):
    """Also in FMI 2.0, whose FMPy master ends the run on fmi2Discard without raising:
    flexbeam-run sees the result stop short of the stop time."""
    from flexbeam_tools.run_fmu import main as run_main
    assert run_main([str(fmu("two_link")), "--stop-time", "0.05", "--set", "solver.dt=2e-3"]) == 1
    assert "largest stable step" in capsys.readouterr().err  # the FMU's message
