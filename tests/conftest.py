"""The suite's setup: one BLAS thread before numpy loads (the FMUs' child processes
inherit it), the markers and the stress option, the shared fixtures. The helpers the
tests share are in support/ (tests import them from there, never from one another)."""
from flexbeam_tools.blas_threads import single_thread_blas

single_thread_blas()

import functools  # noqa: E402
import os  # noqa: E402
from pathlib import Path  # noqa: E402

import pytest  # noqa: E402

#: one compile per measure for the whole suite (model/physics/parts.py, EVERY_FEATURE),
#: also in the FMUs the suite builds and runs: their copies of the model package, in this
#: process and in its children (support.fmu.clean_env passes it on), read the variable;
#: tests/physics/test_specialisation.py compares the scenes' own configurations with it
os.environ["FLEXBEAM_EVERY_FEATURE"] = "1"

from support.models import Probe  # noqa: E402
from model.physics import parts  # noqa: E402

parts.EVERY_FEATURE = True  # also if a plugin imported the package before this file

FMU_TESTS = Path(__file__).resolve().parent / "fmu"
NOT_STRESSED = pytest.mark.skip(reason="the stress run's counts (tests/support/stress.py): "
                                       "run it with pytest --stress -m stress (~30 min)")


def pytest_configure(config):
    """The session's folder (support.fmu.SESSION) is made where support.fmu is first
    imported: here, in the first process, so that pytest-xdist's workers, started after
    this, inherit it."""
    if not hasattr(config, "workerinput"):  # not a worker: the controller, or the only one
        import support.fmu  # noqa: F401


def pytest_addoption(parser):
    parser.addoption("--stress", action="store_true",
                     help="also run the tests marked stress: the FMU's robustness tests at "
                          "the stress run's counts (tests/support/stress.py); "
                          "`pytest --stress -m stress` runs only them")


def pytest_collection_modifyitems(config, items):
    """Every test under tests/fmu/ is an FMU test (``-m fmu``, ``-m "not fmu"``); the
    stress tests are skipped without ``--stress``."""
    stress = config.getoption("--stress")
    for item in items:
        if FMU_TESTS in Path(item.fspath).resolve().parents:
            item.add_marker(pytest.mark.fmu)
        if not stress and item.get_closest_marker("stress"):
            item.add_marker(NOT_STRESSED)


@pytest.fixture
def probe():
    return Probe


@pytest.fixture(params=[2, 3], ids=["fmi2", "fmi3"])
def fmi_version(request):
    """The FMI version of a test that holds for both: 2.0 and 3.0."""
    return request.param


@pytest.fixture
def client(fmi_version):
    """The co-simulation client of that version (support.fmu.Slave or Slave3)."""
    from support.fmu import SLAVES
    return SLAVES[fmi_version]


@pytest.fixture
def fmu(fmi_version):
    """The FMU of a scene in that version, built once per process: ``fmu("two_link")``."""
    from support.fmu import fmu_path
    return functools.partial(fmu_path, fmi_version=fmi_version)
