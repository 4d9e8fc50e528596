"""Timing and reporting for the performance parts: best-of-repeats clocks and the
table of (part, quantity, value, unit, note) rows that the driver prints.

The machine is shared and noisy: every time is the best of several repeats, and
every ratio is between times measured in the same run.
"""
import math
import time

import numpy as np


class Table:
    """Rows (part, quantity, value, unit, note), printed at the end."""

    def __init__(self):
        self.rows = []

    def add(self, part, quantity, value, unit="", note=""):
        self.rows.append((part, quantity, value, unit, note))
        print(f"  [{part}] {quantity}: {fmt(value)} {unit} {note}".rstrip(), flush=True)

    def render(self):
        w0 = max(len(r[0]) for r in self.rows)
        w1 = max(len(r[1]) for r in self.rows)
        w2 = max(len(fmt(r[2])) for r in self.rows)
        w3 = max(len(r[3]) for r in self.rows)
        lines = [f"{'part':<{w0}}  {'quantity':<{w1}}  {'value':>{w2}}  {'unit':<{w3}}  note",
                 "-" * (w0 + w1 + w2 + w3 + 12)]
        for part, q, v, unit, note in self.rows:
            lines.append(f"{part:<{w0}}  {q:<{w1}}  {fmt(v):>{w2}}  {unit:<{w3}}  {note}".rstrip())
        return "\n".join(lines)


def fmt(v):
    if isinstance(v, str):
        return v
    if v is None:
        return "-"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if v == 0 or not math.isfinite(v):
        return str(v)
    a = abs(v)
    if a >= 1e5 or a < 1e-3:
        return f"{v:.3g}"
    return f"{v:.4g}" if a < 100 else f"{v:.0f}"


def best_of(fn, repeats):
    """min wall time of fn() over repeats, and the last result."""
    best, out = math.inf, None
    for _ in range(repeats):
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
    return best, out


def best_cpu_of(fn, repeats):
    """min CPU time of this thread in fn() over repeats (and min wall time), and the
    last result: on a loaded machine the thread's CPU time leaves out the time it
    waits for a core, so single-thread compute costs come out far less noisy."""
    best_cpu = best_wall = math.inf
    out = None
    for _ in range(repeats):
        w, c = time.perf_counter(), time.thread_time()
        out = fn()
        best_cpu = min(best_cpu, time.thread_time() - c)
        best_wall = min(best_wall, time.perf_counter() - w)
    return best_cpu, best_wall, out
