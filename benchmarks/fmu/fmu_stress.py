"""The FMU runtime's robustness tests at full counts, with the counts printed.

    python benchmarks/fmu/fmu_stress.py [--results]

Runs, through pytest, the tests that CI runs at smaller counts (tests/fmu/test_fmu_runtime.py,
tests/fmu/test_fmu_native.py, tests/fmu/test_fmu_fuzz.py, tests/fmu/test_fmu_hardening.py)
at the stress run's counts: ``pytest --stress -m stress`` (the counts of both are in
tests/support/stress.py), with valgrind on the C harness beside them:

- 50 scripts of 15 ``fmpy.simulate_fmu`` calls each, and 20 spawn pools of 2 workers x
  10 calls, for each FMI version: non-zero exits and heap-corruption messages;
- 50 runs of the C harness ending through exit();
- 1000 instantiate/initialize/step/getFMUstate x 3/free cycles after as many warm-up
  cycles: growth of the memory malloc has handed out and of the RSS;
- 30 fresh processes whose first instantiations race in 4 threads;
- valgrind on the C harness (100 steps): reports in the runtime, and in all libraries;
- 40 random call sequences of 5000 calls through both FMI versions and interfaces;
- 100 000 FMU states saved and freed, a call with 100 000 states live, and 3000 raw
  instantiate/free cycles after 1000: bytes kept per state and per cycle, the cost of a
  call against the cost with no state live.

Took ~30 min on 2 cores before the FMI 3.0 scripts and pools and the 30 races joined it:
~15 min the first four, 10 min the 40 call sequences and ~4 min the handles (these two
measured one by one, 2026-12-22); not measured since. Prints the STRESS lines of the
tests, then pytest's result of each of the two runs.
"""
import argparse
import os
import subprocess
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "lib"))  # _setup does the rest
import _setup  # noqa: E402,F401,I001  (the environment: before numpy loads BLAS)
from _results import recorded, results_option  # noqa: E402
from _setup import ROOT  # noqa: E402

VALGRIND = "tests/fmu/test_fmu_native.py::test_valgrind_finds_no_invalid_access_in_the_runtime"


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    results_option(parser, "fmu_stress")
    args = parser.parse_args()
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    pytest = [sys.executable, "-m", "pytest", "-q", "-s", "-p", "no:cacheprovider"]
    failed = 0
    with recorded(args.results, "fmu_stress"):
        for selection in (["--stress", "-m", "stress", "tests/fmu"], [VALGRIND]):
            r = subprocess.run(pytest + selection, cwd=ROOT, env=env, capture_output=True,
                               text=True)
            for line in r.stdout.splitlines():
                if line.lstrip(".Fs").startswith("STRESS "):
                    print(line.lstrip(".Fs"))
            print(r.stdout.strip().splitlines()[-1])
            failed = failed or r.returncode
    return failed


if __name__ == "__main__":
    sys.exit(main())
