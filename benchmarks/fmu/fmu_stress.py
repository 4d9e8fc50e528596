"""The FMU runtime's robustness tests at full counts, with the counts printed.

    python benchmarks/fmu/fmu_stress.py [--results]

Runs, through pytest, the tests that CI runs at smaller counts
(tests/fmu/test_fmu_runtime.py, tests/fmu/test_fmu_native.py, tests/fmu/test_fmu_fuzz.py,
tests/fmu/test_fmu_hardening.py), with:

- 50 scripts of 15 ``fmpy.simulate_fmu`` calls each, and 20 spawn pools of 2 workers x
  10 calls: non-zero exits and heap-corruption messages (FLEXBEAM_STRESS_SCRIPTS,
  FLEXBEAM_STRESS_POOLS);
- 50 runs of the C harness ending through exit() (FLEXBEAM_STRESS_HARNESS);
- 1000 instantiate/initialize/step/getFMUstate x 3/free cycles after as many warm-up
  cycles: growth of the memory malloc has handed out and of the RSS
  (FLEXBEAM_STRESS_CYCLES);
- valgrind on the C harness (100 steps): reports in the runtime, and in all libraries;
- 40 random call sequences of 5000 calls through both FMI versions and interfaces
  (FLEXBEAM_STRESS_FUZZ_SEEDS, FLEXBEAM_STRESS_FUZZ_CALLS);
- 100 000 FMU states saved and freed, a call with 100 000 states live, and 3000 raw
  instantiate/free cycles after 1000: bytes kept per state and per cycle, the cost of a
  call against the cost with no state live (FLEXBEAM_STRESS_STATES, FLEXBEAM_STRESS_LIVE,
  FLEXBEAM_STRESS_HANDLE_CYCLES).

Takes ~30 min on 2 cores: ~15 min the first four, 10 min the 40 call sequences and ~4 min
the handles (these two measured one by one, 2026-12-22). Prints the STRESS lines of the
tests, then pytest's result.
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

COUNTS = {"FLEXBEAM_STRESS_SCRIPTS": 50, "FLEXBEAM_STRESS_POOLS": 20,
          "FLEXBEAM_STRESS_HARNESS": 50, "FLEXBEAM_STRESS_CYCLES": 1000,
          "FLEXBEAM_STRESS_FUZZ_SEEDS": 40, "FLEXBEAM_STRESS_FUZZ_CALLS": 5000,
          "FLEXBEAM_STRESS_STATES": 100000, "FLEXBEAM_STRESS_LIVE": 100000,
          "FLEXBEAM_STRESS_HANDLE_CYCLES": 3000}
TESTS = ["tests/fmu/test_fmu_runtime.py::test_scripts_of_many_runs_and_spawned_pools_exit_cleanly",
         "tests/fmu/test_fmu_runtime.py::test_instantiate_free_cycles_and_unfreed_states_leak_nothing",
         "tests/fmu/test_fmu_native.py::test_c_host_exits_cleanly_through_exit",
         "tests/fmu/test_fmu_native.py::test_valgrind_finds_no_invalid_access_in_the_runtime",
         "tests/fmu/test_fmu_fuzz.py::test_random_call_sequences_never_crash_and_every_refusal_changes_nothing",
         "tests/fmu/test_fmu_hardening.py::test_handles_cost_no_memory_once_freed_and_no_time_per_live_one"]


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    results_option(parser, "fmu_stress")
    args = parser.parse_args()
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", **{k: str(v) for k, v in COUNTS.items()})
    with recorded(args.results, "fmu_stress"):
        r = subprocess.run([sys.executable, "-m", "pytest", "-q", "-s", "-p", "no:cacheprovider",
                            *TESTS], cwd=ROOT, env=env, capture_output=True, text=True)
        for line in r.stdout.splitlines():
            if line.lstrip(".F").startswith("STRESS "):
                print(line.lstrip(".F"))
        print(r.stdout.strip().splitlines()[-1])
    return r.returncode


if __name__ == "__main__":
    sys.exit(main())
