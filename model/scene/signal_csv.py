"""The input-signal CSV file: a header row of names, the first of them or any one
``time``, then one row of numbers per sample time.

One reader for every program that takes such a file: the simulator's command line
(``flexbeam simulate --input``), ``flexbeam-run --input`` and sweeps
(``flexbeam-sweep --input``). It lives in the scene wing, below all of them: the tools
import it from here (it needs only numpy, not the compiled model).
Each then checks what it needs on top (the simulator: strictly increasing times;
FMPy: a repeated time is a jump).
"""
import csv
import math

import numpy as np


def read_columns(path):
    """``{name: float array}`` of a signal CSV, in file order. Raises ValueError, with
    the file, line and column, on a missing ``time`` column, a repeated name, a row
    of the wrong length, a value that is not a finite number or a time that goes back."""
    with open(path, newline="") as f:
        reader = csv.reader(f)
        try:
            header = [h.strip() for h in next(reader)]
        except StopIteration:
            raise ValueError(f"{path}: empty file; expected a header such as "
                             f"'time,joint1.torque'") from None
        rows = []
        for row in reader:
            if not row or not any(x.strip() for x in row):
                continue
            line = reader.line_num
            if len(row) != len(header):
                raise ValueError(f"{path}, line {line}: {len(row)} values for "
                                 f"{len(header)} columns ({', '.join(header)})")
            rows.append([_number(x, path, line, name) for x, name in zip(row, header)])
    if "time" not in header:
        raise ValueError(f"{path}: no 'time' column (columns: {', '.join(header)})")
    repeated = sorted({h for h in header if header.count(h) > 1})
    if repeated or "" in header:
        raise ValueError(f"{path}: every column needs its own name (repeated: "
                         f"{', '.join(repeated) or 'an empty name'})")
    if not rows:
        raise ValueError(f"{path}: no rows")
    data = np.array(rows, dtype=float)
    columns = {h: data[:, i] for i, h in enumerate(header)}
    back = np.flatnonzero(np.diff(columns["time"]) < 0)
    if back.size:
        raise ValueError(f"{path}: the time column must not decrease (it goes back after "
                         f"t = {columns['time'][back[0]]:g})")
    return columns


def _number(text, path, line, name):
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"{path}, line {line}, column '{name}': {text.strip()!r} is not a "
                         f"number") from None
    if not math.isfinite(value):
        raise ValueError(f"{path}, line {line}, column '{name}': {text.strip()} is not finite")
    return value
