"""Sweep throughput and per-case overhead.

    python benchmarks/fmu/sweep_scaling.py [--fmu FMU] [--cases 40] [--t-end 2.0]

Builds the two_link FMU in a temporary folder (unless --fmu), then
measures on a grid of beam2.EI x gravity:

1. cases per second with the serial backend, a pool of 1 and 2 processes and a
   Dask LocalCluster of 1 and 2 workers: overall (with the pool's start-up, which
   includes loading the FMU's compiled code) and steady (first to last result);
2. the per-case cost of the sweep runner (one instance, reset between cases)
   against a bare ``simulate_fmu(path, ...)`` loop (extract + instantiate + free
   per case), at the full t_end and at one output interval (the fixed cost);
3. the results table and the time series as CSV vs .npz: bytes and seconds.

Measured (2 cores, otherwise idle: worker wall time = CPU time per case; 40 cases of
two_link, 2 s each, 2000 communication steps of 1e-3 s; --repeat 3, best run):

    backend    workers  cases/s  steady cases/s  first result after [s]
    serial     1        11.7     11.8            0.11 (FMU already loaded here)
    processes  1        10.1     12.8            0.74
    processes  2        16.8     24.7            0.68
    dask       1         6.9      8.7            1.07
    dask       2        11.8     20.9            1.31

cases/s includes starting the pool (a LocalCluster for dask) and loading the FMU in
each worker; steady is the rate once every worker has its first result.

Per case, warm: runner 0.0817 s vs bare simulate_fmu 0.0858 s at t_end = 2 s; the
fixed cost per case (t_end = one step) is 5.9 ms with the runner (reset + init)
against 15.3 ms for simulate_fmu(path) (extract + instantiate + free), and a new
process pays ~0.7 s to load the FMU's compiled code once. Time series of 16 cases
(32016 samples x 9 columns): .csv 5.18 MB, write 0.35 s, read 0.054 s; .npz
compressed 1.78 MB, 0.071 s, 0.017 s; .npz plain 2.58 MB, 0.0034 s, 0.0051 s. The
results table (16 rows) is 7.1 kB as CSV, 8.6 kB as .npz: CSV is the right format there.
"""
import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "lib"))  # _setup does the rest
import _setup  # noqa: E402,F401,I001  (the environment: before numpy loads BLAS)
from _results import recorded, results_option  # noqa: E402
import numpy as np  # noqa: E402

from _setup import ROOT
from flexbeam_tools.sweep import (make_cases, make_settings, read_csv, read_npz, run_sweep,  # noqa: E402
                    write_csv, write_npz, write_series_csv)
from flexbeam_tools.sweep.backends import run_backend  # noqa: E402
from flexbeam_tools.sweep.runner import FMURunner  # noqa: E402

OUTPUTS = ["beam2.flex.displacement", "beam2.tip.x", "beam2.tip.y", "joint1.angle",
           "joint2.angle", "energy.kinetic"]


def grid_for(n):
    """About n cases: beam2.EI x gravity."""
    n_g = 4
    n_ei = max(1, round(n / n_g))
    return {"beam2.EI": f"3e2:1e4:{n_ei}:log", "gravity": "5,7.5,9.81,12"}


def throughput(fmu, md, params, t_end, backend, workers):
    names, cases = make_cases(md, params)
    settings = make_settings(md, outputs=OUTPUTS, t_end=t_end)
    stamps = []
    start = time.perf_counter()
    results = run_backend(backend, str(fmu), cases, settings, workers=workers,
                          callback=lambda r: stamps.append(time.perf_counter()))
    wall = time.perf_counter() - start
    failed = sum(r["status"] != "ok" for r in results)
    steady = (len(stamps) - workers) / (stamps[-1] - stamps[workers - 1]) \
        if len(stamps) > workers and stamps[-1] > stamps[workers - 1] else float("nan")
    per_case = float(np.median([r["wall_time"] for r in results]))
    cpu = float(np.median([r["cpu_time"] for r in results]))
    return dict(cases=len(cases), wall=wall, rate=len(cases) / wall, steady=steady,
                per_case=per_case, cpu=cpu, failed=failed, startup=stamps[0] - start)


def overhead(fmu, md, t_end, n):
    """Seconds per case: the runner vs a bare simulate_fmu loop (warm, same process)."""
    from fmpy import simulate_fmu
    values = [{"beam2.EI": v} for v in np.geomspace(3e2, 1e4, n)]
    settings = make_settings(md, outputs=OUTPUTS, t_end=t_end)
    kw = dict(stop_time=t_end, output_interval=settings.output_interval, output=OUTPUTS)
    simulate_fmu(str(fmu), start_values=values[0], **kw)  # warm-up: loads the compiled code
    start = time.perf_counter()
    for v in values:
        simulate_fmu(str(fmu), start_values=v, **kw)
    bare = (time.perf_counter() - start) / n
    with FMURunner(fmu) as runner:
        runner.run_case(0, values[0], settings)
        start = time.perf_counter()
        for i, v in enumerate(values):
            r = runner.run_case(i, v, settings)
            assert r["status"] == "ok", r["message"]
        runner_s = (time.perf_counter() - start) / n
    return bare, runner_s


def file_formats(fmu, params, t_end, workdir):
    result = run_sweep(fmu, params, outputs=OUTPUTS, t_end=t_end, series=True, workers=2,
                       progress=False)
    rows = []

    def measure(label, write, read, path):
        start = time.perf_counter()
        write(result, path)
        w = time.perf_counter() - start
        start = time.perf_counter()
        read(path)
        r = time.perf_counter() - start
        rows.append((label, os.path.getsize(path), w, r))

    d = Path(workdir)
    measure("table .csv", write_csv, read_csv, d / "t.csv")
    table_only = type(result)(columns=result.columns, rows=result.rows,
                              parameters=result.parameters, outputs=result.outputs)
    measure("table .npz", lambda _r, p: write_npz(table_only, p), read_npz, d / "t.npz")
    measure("series .csv (long)", write_series_csv,
            lambda p: np.loadtxt(p, delimiter=",", skiprows=1), d / "s.csv")
    measure("series .npz (compressed)", write_npz, read_npz, d / "s.npz")
    measure("series .npz (plain)", lambda r, p: write_npz(r, p, compress=False), read_npz,
            d / "s_plain.npz")
    samples = sum(len(s) for s in result.series)
    return rows, len(result), samples


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--fmu", help="FMU to use (default: build scenes/two_link.toml)")
    p.add_argument("--cases", type=int, default=40)
    p.add_argument("--t-end", type=float, default=2.0)
    p.add_argument("--no-dask", action="store_true")
    p.add_argument("--repeat", type=int, default=1,
                   help="runs per configuration; the fastest is shown (for a busy machine)")
    results_option(p, "sweep_scaling")
    args = p.parse_args(argv)
    with recorded(args.results, "sweep_scaling"):
        from fmpy import read_model_description

        tmp = tempfile.mkdtemp(prefix="sweep_bench_")
        try:
            fmu = args.fmu or os.path.join(tmp, "two_link.fmu")
            if not args.fmu:
                subprocess.run([sys.executable, str(ROOT / "build_fmu.py"),
                                str(ROOT / "scenes" / "two_link.toml"), "-o", fmu], check=True,
                               capture_output=True)
            md = read_model_description(fmu)
            params = grid_for(args.cases)
            # warm-up in a fresh process: a cold numba compile (~30-60 s, after any change to
            # model/) lands in the on-disk cache instead of in the first measurement
            throughput(fmu, md, {"gravity": "9.81"}, 0.01, "processes", 1)
            print(f"# python benchmarks/fmu/sweep_scaling.py --cases {args.cases} --t-end {args.t_end:g}"
                  f" --repeat {args.repeat}")
            print("# cases/s: all cases over the wall time from the call (pool start-up included);"
                  " steady: after each worker's first result")
            print(f"# {md.modelName}, {os.cpu_count()} cores, t_end = {args.t_end:g} s, "
                  f"output interval 1e-3 s, grid {params}, load average "
                  f"{os.getloadavg()[0]:.2f} at start")
            print()
            print("| backend | workers | cases | wall [s] | cases/s | steady cases/s | "
                  "first result after [s] | median wall s/case in worker | median CPU s/case |")
            print("|---|---|---|---|---|---|---|---|---|")
            configs = [("serial", 1), ("processes", 1), ("processes", 2)]
            if not args.no_dask:
                configs += [("dask", 1), ("dask", 2)]
            best = {}
            for _ in range(args.repeat):  # interleaved: each configuration gets several moments
                for config in configs:
                    m = throughput(fmu, md, params, args.t_end, *config)
                    if config not in best or m["rate"] > best[config]["rate"]:
                        best[config] = m
            for (backend, workers), m in best.items():
                print(f"| {backend} | {workers} | {m['cases']} | {m['wall']:.2f} | {m['rate']:.2f} | "
                      f"{m['steady']:.2f} | {m['startup']:.2f} | {m['per_case']:.4f} | {m['cpu']:.4f} |"
                      + (f" {m['failed']} failed" if m["failed"] else ""), flush=True)
            print()
            print("| per case, warm, one process | bare simulate_fmu loop [s] | sweep runner [s] | "
                  "overhead saved [s] |")
            print("|---|---|---|---|")
            for t_end in (args.t_end, md.defaultExperiment.stepSize and
                          float(md.defaultExperiment.stepSize) or 1e-3):
                runs = [overhead(fmu, md, t_end, n=10) for _ in range(args.repeat)]
                bare, runner = min(b for b, _ in runs), min(r for _, r in runs)
                print(f"| t_end = {t_end:g} s | {bare:.4f} | {runner:.4f} | {bare - runner:.4f} |",
                      flush=True)
            print()
            rows, n, samples = file_formats(fmu, grid_for(16), args.t_end, tmp)
            print(f"| file ({n} cases, {samples} samples x {len(OUTPUTS) + 3} series) | bytes | "
                  f"write [s] | read [s] |")
            print("|---|---|---|---|")
            for label, size, w, r in rows:
                print(f"| {label} | {size:,} | {w:.4f} | {r:.4f} |")
        finally:
            shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
