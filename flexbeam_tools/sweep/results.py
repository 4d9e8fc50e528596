"""The result table of a sweep: building it, CSV and .npz files, a failure report, a plot.

One row per case: ``case`` (its index), the parameter values, ``status``
(``ok``/``failed``), ``message``, then ``<output>.min``, ``.max``, ``.final``
for each output, ``energy.error`` (max |E - E0 - W_in + W_diss| [J], when the
FMU has the energy outputs) and ``wall_time`` (seconds for the case, in its
worker). Missing figures (a failed case) are NaN, written as empty CSV cells.

Time series (on request) are one structured array per case (``time`` and the
recorded outputs); they go to a .npz file (or a long CSV), not into the table.
"""
from __future__ import annotations

import csv
import math
import re
from collections import Counter
from dataclasses import dataclass, field

import numpy as np

FIXED_BEFORE = ("status", "message")
FIXED_AFTER = ("wall_time",)
STATS = ("min", "max", "final")


@dataclass
class SweepResult:
    columns: list
    rows: list
    parameters: list
    outputs: list
    series: list | None = None            # per case (in case order) or None
    logs: list = field(default_factory=list)  # per case: [(status, category, message)]
    info: dict = field(default_factory=dict)  # backend, workers, wall time, ...

    def __len__(self):
        return len(self.rows)

    def column(self, name):
        """A column as a numpy array: int64 for integers, float for other numbers (NaN
        for missing), else strings."""
        if name not in self.columns:
            raise KeyError(f"no column '{name}'; columns: {', '.join(self.columns)}")
        values = [row.get(name) for row in self.rows]
        if values and all(isinstance(v, (int, np.integer)) and not isinstance(v, bool)
                          for v in values):
            return np.array(values, dtype=np.int64)
        if all(v is None or isinstance(v, (int, float, np.number)) and not isinstance(v, bool)
               for v in values):
            return np.array([np.nan if v is None else v for v in values], dtype=float)
        return np.array(["" if v is None else str(v) for v in values])

    __getitem__ = column

    @property
    def failed(self):
        return [r for r in self.rows if r["status"] != "ok"]

    @property
    def ok(self):
        return [r for r in self.rows if r["status"] == "ok"]

    def failure_report(self):
        return failure_report(self)


def build_result(results, parameters, outputs, keep_series=False, info=None):
    """A :class:`SweepResult` from the runner's result dicts (in case order)."""
    parameters = list(parameters)
    for r in results:
        for name in r["values"]:
            if name not in parameters:
                parameters.append(name)
    figures = [f"{o}.{s}" for o in outputs for s in STATS]
    extra = []
    for r in results:
        for name in r["summary"]:
            if name not in figures and name not in extra:
                extra.append(name)
    columns = ["case"] + parameters + list(FIXED_BEFORE) + figures + extra + list(FIXED_AFTER)
    rows = []
    for r in results:
        row = {"case": r["case"]}
        for p in parameters:
            row[p] = r["values"].get(p)
        row["status"] = r["status"]
        row["message"] = " ".join(str(r["message"]).split())  # one line
        for name in figures + extra:
            row[name] = r["summary"].get(name, math.nan)
        row["wall_time"] = r["wall_time"]
        rows.append(row)
    return SweepResult(columns=columns, rows=rows, parameters=parameters, outputs=list(outputs),
                       series=[r["series"] for r in results] if keep_series else None,
                       logs=[r["log"] for r in results], info=dict(info or {}))


def _reason(message):
    """A failure message with its numbers blanked, to group alike failures."""
    head = message.split(" FMU log: ")[-1] if " FMU log: " in message else message
    head = re.sub(r"[-+]?\d[\d.eE+-]*", "#", head)
    return head[:160]


def failure_report(result):
    """'N of M cases failed' with the distinct reasons, or '' when none failed."""
    failed = result.failed
    if not failed:
        return ""
    groups = Counter(_reason(r["message"]) for r in failed)
    example = {}
    for r in failed:
        example.setdefault(_reason(r["message"]), r)
    lines = [f"{len(failed)} of {len(result.rows)} cases failed:"]
    for reason, n in groups.most_common():
        r = example[reason]
        values = ", ".join(f"{p}={r[p]}" for p in result.parameters)
        lines.append(f"  {n} x (e.g. case {r['case']}: {values}): {r['message']}")
    return "\n".join(lines)


# -- CSV ---------------------------------------------------------------------------
def _cell(value):
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (float, np.floating)):
        return "" if math.isnan(value) else repr(float(value))
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    return str(value)


def write_csv(result, path):
    """The table as CSV; floats are written with repr, so they read back exactly."""
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(result.columns)
        for row in result.rows:
            w.writerow([_cell(row.get(c)) for c in result.columns])


def _parse_cell(text):
    if text == "":
        return None
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


def read_csv(path):
    """``(columns, rows)`` of a table written by :func:`write_csv` (numbers parsed)."""
    with open(path, newline="") as f:
        reader = csv.reader(f)
        columns = next(reader)
        rows = [{c: _parse_cell(x) for c, x in zip(columns, row)} for row in reader]
    return columns, rows


def write_series_csv(result, path):
    """All time series in one long CSV: ``case``, ``time``, then the recorded outputs."""
    if not result.series:
        raise ValueError("no time series in this result (run the sweep with series=True)")
    names = None
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        for row, s in zip(result.rows, result.series):
            if s is None:
                continue
            if names is None:
                names = [n for n in s.dtype.names]
                w.writerow(["case"] + names)
            case = row["case"]
            for rec in s:
                w.writerow([case] + [repr(float(rec[n])) for n in names])


# -- .npz ------------------------------------------------------------------------
def write_npz(result, path, compress=True):
    """Table and (if present) time series in one NumPy .npz (no pickles)."""
    arrays = {"columns": np.array(result.columns), "parameters": np.array(result.parameters),
              "outputs": np.array(result.outputs)}
    for c in result.columns:
        arrays["col:" + c] = result.column(c)
    if result.series:
        for row, s in zip(result.rows, result.series):
            if s is not None:
                arrays[f"series:{row['case']}"] = s
    (np.savez_compressed if compress else np.savez)(path, **arrays)


def read_npz(path):
    """A :class:`SweepResult` from :func:`write_npz` (rows hold numpy scalars/strings)."""
    with np.load(path, allow_pickle=False) as z:
        columns = [str(c) for c in z["columns"]]
        data = {c: z["col:" + c] for c in columns}
        rows = []
        for i in range(len(data[columns[0]]) if columns else 0):
            row = {}
            for c in columns:
                v = data[c][i]
                if v.dtype.kind == "f":
                    v = float(v)
                elif v.dtype.kind in "iu":
                    v = int(v)
                else:
                    v = str(v)
                row[c] = v
            rows.append(row)
        keys = [k for k in z.files if k.startswith("series:")]
        series = None
        if keys:
            by_case = {int(k.split(":", 1)[1]): z[k] for k in keys}
            series = [by_case.get(int(r["case"])) for r in rows]
        return SweepResult(columns=columns, rows=rows,
                           parameters=[str(p) for p in z["parameters"]],
                           outputs=[str(o) for o in z["outputs"]], series=series)


def write_table(result, path):
    """By extension: ``.csv`` (the table) or ``.npz`` (table and time series)."""
    path = str(path)
    if path.endswith(".npz"):
        write_npz(result, path)
    else:
        write_csv(result, path)


# -- plot --------------------------------------------------------------------------
def default_figure(result):
    return f"{result.outputs[0]}.max" if result.outputs else "energy.error"


def plot_summary(result, path, value=None, x=None, title=None):
    """``value`` (a table column, e.g. ``beam2.flex.displacement.max``) over the swept
    parameter ``x`` (default: the first with more than one value), one line per
    combination of the other swept parameters; failed cases marked x on the axis."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    value = value or default_figure(result)
    if value not in result.columns:
        raise KeyError(f"cannot plot '{value}': no such column; figures: "
                       + ", ".join(c for c in result.columns if c.endswith(STATS + ("error",))))
    swept = [p for p in result.parameters if len({str(r[p]) for r in result.rows}) > 1]
    if x is None:
        x = swept[0] if swept else (result.parameters[0] if result.parameters else "case")
    others = [p for p in swept if p != x]
    xs_all = [r[x] for r in result.rows]
    numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in xs_all)
    categories = [] if numeric else list(dict.fromkeys(str(v) for v in xs_all))

    def position(v):
        return v if numeric else categories.index(str(v))

    fig, ax = plt.subplots(figsize=(7, 4.5))
    groups = {}
    for r in result.rows:
        groups.setdefault(tuple(r[p] for p in others), []).append(r)
    for key, rows in groups.items():
        ok = sorted((position(r[x]), r[value]) for r in rows if r["status"] == "ok")
        label = ", ".join(f"{p}={v}" for p, v in zip(others, key)) or None
        if ok:
            ax.plot([a for a, _ in ok], [b for _, b in ok], "o-", label=label)
    bad = [position(r[x]) for r in result.rows if r["status"] != "ok"]
    if bad:
        ax.plot(bad, [0.0] * len(bad), "rx", markersize=9, transform=ax.get_xaxis_transform(),
                clip_on=False, label=f"failed ({len(bad)})")
    if numeric:
        pos = [v for v in xs_all if v > 0]
        if len(pos) == len(xs_all) and max(pos) / min(pos) >= 50:
            ax.set_xscale("log")
    else:
        ax.set_xticks(range(len(categories)), categories)
    ys = [r[value] for r in result.rows if r["status"] == "ok"]
    if ys and min(ys) > 0 and max(ys) / min(ys) >= 50:
        ax.set_yscale("log")
    ax.set_xlabel(x)
    ax.set_ylabel(value)
    n_failed = len(result.failed)
    ax.set_title(title or f"{value} over {x} ({len(result.rows)} cases"
                 + (f", {n_failed} failed)" if n_failed else ")"))
    ax.grid(True, alpha=0.3)
    if len(groups) > 1 or bad:
        ax.legend(fontsize=8, ncol=2 if len(groups) > 6 else 1)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
