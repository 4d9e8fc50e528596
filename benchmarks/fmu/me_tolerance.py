"""Which tolerance Model Exchange needs: FMPy's CVODE on the Model Exchange interface of
the two_link FMU at relative tolerances 1e-4 to 1e-10, against co-simulation with dopri5
at 1e-10, and FMPy's explicit Euler at fixed steps.

    python benchmarks/fmu/me_tolerance.py [--fmu FMU] [--results]

Each run is 2 s with outputs every 1 ms (``fmpy.simulate_fmu``). Its error is the
largest difference, over every output in metres (the tip positions and the flexural
displacements) and every output time, from the reference run. The FMU's declared
DefaultExperiment tolerance (build_fmu.ME_TOLERANCE) is the loosest that keeps CVODE
within 1e-6 m; the last CVODE line is a run with no tolerance given (FMPy takes the
declared one). The Euler runs show what an explicit fixed-step master (fmusim's and the
FMU Compliance Checker's default) does to the undamped modes: they grow until the
outputs are not finite, at any step these masters take.
"""
import argparse
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "lib"))  # _setup does the rest
import _setup  # noqa: E402,F401,I001  (the environment: before numpy loads BLAS)
from _results import recorded, results_option  # noqa: E402
import fmpy
import numpy as np

from _models import two_link_fmu

T_END, H = 2.0, 1e-3
GOAL = 1e-6  # m
TOLERANCES = (1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10)
EULER_STEPS = (1e-3, 1e-4, 1e-5)


def position_outputs(fmu):
    md = fmpy.read_model_description(str(fmu))
    return [v.name for v in md.modelVariables if v.causality == "output" and v.unit == "m"]


def run(fmu, names, fmi_type, interval=H, **options):
    """(the outputs ``names`` every H as an array, CPU seconds, the time reached, the FMU's
    last message). FMPy's Euler steps from one output time to the next: its step is the
    output ``interval``."""
    messages = []
    start = time.process_time()
    try:
        res = fmpy.simulate_fmu(str(fmu), fmi_type=fmi_type, stop_time=T_END,
                                output_interval=interval, output=names, validate=False,
                                debug_logging=True,
                                logger=lambda *a: messages.append(a[-1].decode()), **options)
    except Exception as exc:  # FMPy raises on the FMU's error status
        return None, time.process_time() - start, None, messages[-1] if messages else str(exc)
    every = round(H / interval)
    return (np.column_stack([res[n][::every] for n in names]), time.process_time() - start,
            float(res["time"][-1]), None)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--fmu", help="use this two_link FMU instead of building one")
    results_option(p, "me_tolerance")
    args = p.parse_args(argv)
    with recorded(args.results, "me_tolerance"):
        with tempfile.TemporaryDirectory(prefix="flexbeam_me_") as tmp:
            fmu = two_link_fmu(tmp, args.fmu)
            names = position_outputs(fmu)
            declared = fmpy.read_model_description(str(fmu)).defaultExperiment.tolerance
            reference, *_ = run(fmu, names, "CoSimulation", relative_tolerance=1e-10,
                                start_values={"solver.method": "dopri5"})
            print(f"two_link, 2 s, outputs every {H:g} s; error: the largest difference over "
                  f"{len(names)} outputs in m ({', '.join(names)})")
            print("from co-simulation, dopri5, rtol 1e-10; the FMU declares tolerance "
                  f"{declared}\n")
            print(f"{'run':<46} {'error [m]':>10} {'CPU [s]':>8}  note")
            loosest = None
            for rtol in (*TOLERANCES, None):
                y, cpu, _, _ = run(fmu, names, "ModelExchange", relative_tolerance=rtol)
                error = float(np.max(np.abs(y - reference)))
                label = f"FMPy CVODE, rtol {rtol:g}" if rtol else \
                    "FMPy CVODE, no tolerance given (the declared)"
                note = f"within {GOAL:g} m" if error <= GOAL else ""
                if rtol and error <= GOAL and loosest is None:
                    loosest = rtol
                print(f"{label:<46} {error:>10.2g} {cpu:>8.3g}  {note}")
            for step in EULER_STEPS:
                y, cpu, reached, message = run(fmu, names, "ModelExchange", interval=step,
                                               solver="Euler", step_size=step)
                label = f"FMPy explicit Euler, step {step:g} s"
                if y is None:
                    print(f"{label:<46} {'failed':>10} {cpu:>8.3g}  {message}")
                else:
                    error = float(np.max(np.abs(y - reference)))
                    print(f"{label:<46} {error:>10.2g} {cpu:>8.3g}  reached {reached:g} s, "
                          f"largest |position| {np.max(np.abs(y)):.3g} m")
            print(f"\nthe loosest CVODE tolerance within {GOAL:g} m: "
                  f"{loosest:g}" if loosest else f"\nno tolerance reached {GOAL:g} m")


if __name__ == "__main__":
    main()
