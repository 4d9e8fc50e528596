"""Random FMI call sequences through both FMI versions and both interfaces of one scene's
FMUs (tests/support/fmu_fuzz.py says what is drawn and checked), each in a fresh process: nothing
crashes or hangs; a call the state machine does not allow, or with wrong arguments (NULL
arrays with counts, counts that do not match, the other version's handles, freed ones),
is refused; a refused call changes nothing; no OK hands back a non-finite number. And
every array argument of every function, NULL with a count that is not zero: refused.

CI runs SEEDS sequences of CALLS calls (~7 s each on this kind of machine);
benchmarks/fmu/fmu_stress.py runs 40 of 5000."""
import json
import os
import subprocess
import sys
import zipfile

import pytest

from support.fmu import CHILD_CACHE, ROOT, fmu_path

SEEDS = int(os.environ.get("FLEXBEAM_STRESS_FUZZ_SEEDS", 3))
CALLS = int(os.environ.get("FLEXBEAM_STRESS_FUZZ_CALLS", 3000))


@pytest.fixture(scope="module")
def folders(tmp_path_factory):
    """The unpacked FMI 2.0 and 3.0 FMUs of a scene with inputs (two_link_torque)."""
    d = tmp_path_factory.mktemp("fuzz")
    out = []
    for version in (2, 3):
        folder = d / f"fmi{version}"
        with zipfile.ZipFile(fmu_path("two_link_torque", version)) as z:
            z.extractall(folder)
        out.append(str(folder))
    return out


def fuzz(folders, *args):
    """The JSON line of one fuzzer process (asserting that it ended well, in time)."""
    env = {"PATH": os.environ["PATH"], "HOME": os.environ.get("HOME", "/tmp"),
           "XDG_CACHE_HOME": str(CHILD_CACHE), "OPENBLAS_NUM_THREADS": "1"}
    r = subprocess.run([sys.executable, str(ROOT / "tests" / "support" / "fmu_fuzz.py"), *folders,
                        *map(str, args)], env=env, capture_output=True, text=True, timeout=900)
    last = r.stdout.strip().splitlines()[-1:] or [""]
    assert r.returncode == 0, (r.returncode, last[0][-4000:], r.stderr[-3000:])
    return json.loads(last[0])


def test_random_call_sequences_never_crash_and_every_refusal_changes_nothing(folders):
    counts = {}
    for seed in range(SEEDS):
        for key, n in fuzz(folders, seed, CALLS)["counts"].items():
            counts[key] = counts.get(key, 0) + n
    print(f"STRESS fuzz_seeds={SEEDS} fuzz_calls={sum(n for k, n in counts.items() if k.startswith('fmi'))} "
          f"refused={counts.get('status3', 0)}")
    # the sequences got into the runs of every kind of instance
    for call in ("fmi2DoStep", "fmi3DoStep", "fmi2GetDerivatives", "fmi2CompletedIntegratorStep",
                 "fmi3GetFloat64", "fmi2GetDirectionalDerivative", "fmi3SetFMUState",
                 "fmi2DeSerializeFMUstate"):
        assert counts.get(f"ok {call}", 0) > 0, call
    assert counts["status3"] > 1000  # and sent many wrong calls


def test_every_array_argument_that_is_null_with_a_count_is_refused(folders):
    assert fuzz(folders, "nulls")["null_calls"] > 50  # 59: every array of 34 functions
