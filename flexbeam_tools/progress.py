"""Progress of long work on stderr, costing next to nothing per update.

A :class:`Progress` is called with how much is done (simulated seconds, cases) as often
as the work likes: a call costs one clock read until the next display is due. On a
terminal it redraws one bar line at most REDRAW times a second; elsewhere (a log file, a
pipe, CI) it writes a plain line every LINE_INTERVAL seconds; with ``quiet`` nothing.
Nothing is shown for work done within ``delay`` seconds. Measured (``flexbeam simulate
scenes/two_link.toml --t-end 20``, stderr a file, best of 3 each, interleaved): 2.25 s of
CPU with the display, 2.19 s with ``--quiet``; the bar it replaces wrote a line per output
sample (20 000 here) and cost 50 % more than the run without it.
"""
import sys
import time

REDRAW = 10  # bar redraws per second at most (a terminal)
LINE_INTERVAL = 5.0  # seconds between plain lines (not a terminal)
WIDTH = 30  # characters of the bar


class Progress:
    """Progress towards ``total`` (in ``unit``) of the work ``what``, on ``stream``
    (default stderr); ``start`` is where the count begins."""

    def __init__(self, total, unit, what, start=0.0, stream=None, quiet=False, delay=2.0):
        self.total, self.unit, self.what, self.start = total, unit, what, start
        self.stream = sys.stderr if stream is None else stream
        self.quiet = quiet
        self.terminal = _is_terminal(self.stream)
        self.delay = delay
        self.began = self.due = None  # from the first call: the work, not its setup
        self.shown = False
        self.done = start

    def __call__(self, done):
        self.done = done
        now = time.monotonic()
        if self.due is None:
            self.began, self.due = now, now + self.delay
        if now < self.due or self.quiet:
            return
        self.due = now + (1.0 / REDRAW if self.terminal else LINE_INTERVAL)
        self._show(now)

    def _show(self, now):
        elapsed = now - self.began
        span = self.total - self.start
        fraction = min(max((self.done - self.start) / span, 0.0), 1.0) if span > 0 else 1.0
        left = f", about {elapsed * (1 - fraction) / fraction:.0f} s left" \
            if 0 < fraction < 1 else ""
        count = f"{_number(self.done - self.start)} of {_number(span)} {self.unit}"
        if self.terminal:
            bar = "#" * int(WIDTH * fraction)
            self.stream.write(f"\r{self.what} [{bar:<{WIDTH}}] {count}, "
                              f"{elapsed:.0f} s{left}\x1b[K")
        else:
            self.stream.write(f"{self.what}: {count} ({100 * fraction:.0f} %), "
                              f"{elapsed:.0f} s elapsed{left}\n")
        self.stream.flush()
        self.shown = True

    def close(self):
        """Show the end (if anything was shown) and end the bar's line."""
        if self.shown and not self.quiet:
            self._show(time.monotonic())
            if self.terminal:
                self.stream.write("\n")
                self.stream.flush()


def _number(x):
    return f"{x:.3g}" if isinstance(x, float) else str(x)


def _is_terminal(stream):
    try:
        return stream.isatty()
    except (AttributeError, ValueError):
        return False
