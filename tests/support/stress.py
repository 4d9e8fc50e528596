"""The counts of the FMU's robustness tests, in one place: CI's, and the stress run's
(``pytest --stress -m stress``, ~30 min on 2 cores). A test that takes ``counts`` runs
twice: at CI's counts (id ``ci``) and at the stress run's (id ``stress``, marked
``stress`` and ``slow``: skipped unless pytest is given ``--stress``)."""
import pytest

#: name: (CI's count, the stress run's count)
COUNTS = {
    "scripts": (4, 50),          # processes of 15 fmpy.simulate_fmu calls each
    "pools": (2, 20),            # spawned pools of 2 workers x 10 fmpy.simulate_fmu calls
    "harness": (6, 50),          # runs of the C host that end through exit()
    "cycles": (300, 1000),       # instantiate/initialize/step/3 states/free cycles
    "race": (6, 30),             # fresh processes whose first instantiations race in 4 threads
    "fuzz_seeds": (3, 40),       # random call sequences, each in a fresh process ...
    "fuzz_calls": (3000, 5000),  # ... of this many calls
    "states": (20_000, 100_000),  # FMU states saved and freed
    "live": (10_000, 100_000),   # FMU states live while a call is timed
    # raw instance cycles after a third as many warm-up ones: ~30 ms each (the slave's
    # scene and model), so CI leaves them to test_fmu_runtime's cycles (a coarser bound)
    "handle_cycles": (0, 3000),
}


def at_counts(*names):
    """Parametrizes a test with ``counts``, {name: count} of these names: CI's, and the
    stress run's."""
    return pytest.mark.parametrize("counts", [
        pytest.param({n: COUNTS[n][0] for n in names}, id="ci"),
        pytest.param({n: COUNTS[n][1] for n in names}, id="stress",
                     marks=(pytest.mark.stress, pytest.mark.slow))])
