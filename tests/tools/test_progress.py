"""The progress display (flexbeam_tools/progress.py): how often it writes, on a terminal and
elsewhere, on a clock the test turns (no real waiting)."""
import io

import pytest

from flexbeam_tools import progress


class Clock:
    def __init__(self):
        self.now = 100.0

    def __call__(self):
        return self.now


class Terminal(io.StringIO):
    def isatty(self):
        return True


@pytest.fixture
def clock(monkeypatch):
    c = Clock()
    monkeypatch.setattr(progress.time, "monotonic", c)
    return c


def run(bar, clock, calls, seconds):
    """``calls`` updates spread evenly over ``seconds`` of the clock."""
    for k in range(1, calls + 1):
        clock.now += seconds / calls
        bar(bar.total * k / calls)
    bar.close()


def test_a_log_gets_a_line_every_five_seconds_whatever_the_number_of_updates(clock):
    out = io.StringIO()
    run(progress.Progress(20.0, "s simulated", "two_link", stream=out), clock, 20000, 30.0)
    lines = out.getvalue().splitlines()
    # the first after the 2 s delay, then every 5 s up to 30 s, then the end
    assert len(lines) == 1 + 5 + 1
    assert lines[-1].startswith("two_link: 20 of 20 s simulated (100 %)")


def test_a_terminal_is_redrawn_at_most_ten_times_a_second(clock):
    out = Terminal()
    run(progress.Progress(20.0, "s simulated", "two_link", stream=out), clock, 20000, 10.0)
    redraws = out.getvalue().count("\r")
    assert 70 <= redraws <= 10 * 8 + 1  # 8 s after the delay, and the end
    assert out.getvalue().endswith("\n")


def test_quiet_work_and_short_work_show_nothing(clock):
    quiet, short = io.StringIO(), io.StringIO()
    run(progress.Progress(20.0, "s", "a", stream=quiet, quiet=True), clock, 1000, 60.0)
    run(progress.Progress(20.0, "s", "b", stream=short), clock, 1000, 1.5)
    assert quiet.getvalue() == "" and short.getvalue() == ""
