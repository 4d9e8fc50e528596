"""The suite's setup: one BLAS thread before numpy loads (the FMUs' child processes
inherit it), the markers, the shared fixtures. The helpers the tests share are in
support/ (tests import them from there, never from one another)."""
from flexbeam_tools.blas_threads import single_thread_blas

single_thread_blas()

from pathlib import Path  # noqa: E402

import pytest  # noqa: E402

from support.models import Probe  # noqa: E402

FMU_TESTS = Path(__file__).resolve().parent / "fmu"


def pytest_collection_modifyitems(items):
    """Every test under tests/fmu/ is an FMU test (``-m fmu``, ``-m "not fmu"``)."""
    for item in items:
        if FMU_TESTS in Path(item.fspath).resolve().parents:
            item.add_marker(pytest.mark.fmu)


@pytest.fixture
def probe():
    return Probe
