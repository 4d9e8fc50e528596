"""Sweep specifications: SPEC strings, typed values, the case grid.

A SPEC is a list ``0,0.1,0.26`` (``rk4,verlet`` for a String parameter) or a
range ``start:stop:count[:lin|log]`` (``1e2:1e4:9:log``, ``0:1:5``). Values get
the type of the FMU variable they set (Real, Integer, Boolean, String), so
``beam1.elements=2,4,8`` sets an Integer and a range that does not land on
integers for an Integer parameter is an error rather than a silent rounding.

A sweep's cases are plain dicts ``{name: value}``: the grid (every combination
of the ``--param`` lists, the first parameter varying slowest) and/or an
explicit list of start-value sets (a CSV with one row per case).
"""
from __future__ import annotations

import csv
import difflib
import itertools
import math

import numpy as np


class SpecError(ValueError):
    """A SPEC string, a parameter name or a value is invalid; the message says why."""


#: FMI 3.0's numeric types as the FMI 2.0 type their values take here
FMI2_TYPES = {"Float32": "Real", "Float64": "Real", **{f"{u}Int{n}": "Integer"
                                                        for u in ("", "U") for n in (8, 16, 32, 64)}}


def variable_types(model_description):
    """``{name: type}`` of the FMU's variables (``Real``, ``Integer``, ``Boolean``,
    ``String``, ``Enumeration``; FMI 3.0's Float64 is Real, its Int32 Integer, ...)."""
    return {v.name: FMI2_TYPES.get(v.type, v.type) for v in model_description.modelVariables}


def settable_names(model_description):
    """Parameters and inputs: the variables a sweep may set."""
    return [v.name for v in model_description.modelVariables
            if v.causality in ("parameter", "input")]


def check_name(name, model_description, what="parameter"):
    names = settable_names(model_description)
    if name in names:
        return
    close = difflib.get_close_matches(name, names, n=3)
    hint = f" Did you mean {', '.join(close)}?" if close else ""
    raise SpecError(f"'{name}' is not a parameter or input of {model_description.modelName}."
                    f"{hint} Settable variables: {', '.join(names)}.")


def coerce(value, kind, name="value"):
    """``value`` (text or number) as a Python value of FMI type ``kind``."""
    if kind == "String":
        return str(value).strip() if isinstance(value, str) else str(value)
    if kind == "Boolean":
        if isinstance(value, str):
            text = value.strip().lower()
            if text in ("1", "true", "yes", "on"):
                return True
            if text in ("0", "false", "no", "off"):
                return False
            raise SpecError(f"{name}: '{value}' is not a Boolean (use true/false or 1/0)")
        return bool(value)
    if isinstance(value, str):
        try:
            number = float(value.strip())
        except ValueError:
            raise SpecError(f"{name}: '{value}' is not a number ({kind} parameter)") from None
    else:
        number = float(value)
    if kind in ("Integer", "Enumeration"):
        nearest = round(number)
        if not math.isfinite(number) or abs(number - nearest) > 1e-9 * max(1.0, abs(number)):
            raise SpecError(f"{name}: {value!r} is not an integer ({kind} parameter)")
        return int(nearest)
    return number


def parse_spec(text, kind="Real", name="value"):
    """Values of a SPEC string (list or range), typed for an FMI variable of ``kind``."""
    text = text.strip()
    if not text:
        raise SpecError(f"{name}: empty SPEC; give a list (0,0.1,0.26) or a range "
                        f"(start:stop:count[:lin|log])")
    if ":" in text and kind != "String":
        return _parse_range(text, kind, name)
    values = [coerce(item, kind, name) for item in text.split(",")]
    if any(isinstance(v, str) and not v for v in values):
        raise SpecError(f"{name}: empty item in list '{text}'")
    return values


def _parse_range(text, kind, name):
    parts = [p.strip() for p in text.split(":")]
    usage = f"{name}: range '{text}' must be start:stop:count[:lin|log], e.g. 1e2:1e4:9:log"
    if len(parts) not in (3, 4):
        raise SpecError(usage)
    scale = parts[3].lower() if len(parts) == 4 else "lin"
    if scale not in ("lin", "log"):
        raise SpecError(f"{usage} (scale '{parts[3]}' is neither lin nor log)")
    try:
        start, stop = float(parts[0]), float(parts[1])
        count = int(parts[2])
    except ValueError:
        raise SpecError(usage) from None
    if count < 1:
        raise SpecError(f"{name}: range '{text}' needs a count >= 1")
    if kind not in ("Real", "Integer", "Enumeration"):
        raise SpecError(f"{name}: a range needs a numeric parameter, not {kind}; give a list")
    if scale == "log":
        if start <= 0 or stop <= 0:
            raise SpecError(f"{name}: a log range needs positive start and stop ('{text}')")
        raw = np.geomspace(start, stop, count) if count > 1 else np.array([start])
    else:
        raw = np.linspace(start, stop, count) if count > 1 else np.array([start])
    values = []
    for v in raw.tolist():
        values.append(coerce(v, kind, f"{name} (range '{text}')"))
    if len(set(values)) != len(values):
        raise SpecError(f"{name}: range '{text}' repeats values: {values}")
    return values


def parse_assignment(item, form="NAME=SPEC, e.g. beam1.EI=1e2:1e4:9:log"):
    """``NAME=SPEC`` (or ``NAME=VALUE``) -> (name, text); ``form`` is what the error
    message asks for instead."""
    name, sep, spec = item.partition("=")
    if not sep or not name.strip():
        raise SpecError(f"'{item}': expected {form}")
    return name.strip(), spec.strip()


def resolve_params(params, model_description):
    """``{name: SPEC text or iterable of values}`` -> ``{name: [typed values]}``."""
    types = variable_types(model_description)
    resolved = {}
    for name, spec in params.items():
        check_name(name, model_description)
        kind = types[name]
        if isinstance(spec, str):
            values = parse_spec(spec, kind, name)
        else:
            values = [coerce(v, kind, name) for v in np.atleast_1d(np.asarray(spec, dtype=object))]
        if not values:
            raise SpecError(f"{name}: no values")
        resolved[name] = values
    return resolved


def resolve_values(values, model_description):
    """A start-value set ``{name: value}`` with each value typed for its variable."""
    types = variable_types(model_description)
    out = {}
    for name, value in values.items():
        check_name(name, model_description)
        out[name] = coerce(value, types[name], name)
    return out


def build_grid(params):
    """Every combination of ``{name: [values]}``; the first name varies slowest."""
    names = list(params)
    return [dict(zip(names, combo)) for combo in itertools.product(*params.values())]


def combine(case_list=None, grid=None):
    """Cases from an explicit list crossed with a grid (either may be None)."""
    case_list = [dict(c) for c in case_list] if case_list else [{}]
    grid = grid if grid else [{}]
    cases = []
    for base in case_list:
        for point in grid:
            overlap = set(base) & set(point)
            if overlap:
                raise SpecError(f"{', '.join(sorted(overlap))} set by both the case list and "
                                f"--param; give each parameter in one place")
            cases.append({**base, **point})
    return cases


def read_cases_csv(path):
    """A list of start-value sets from a CSV: a header of variable names, one row per case
    (values as text; typed later against the FMU)."""
    with open(path, newline="") as f:
        rows = [r for r in csv.reader(f) if r and any(x.strip() for x in r)]
    if len(rows) < 2:
        raise SpecError(f"{path}: needs a header row of parameter names and at least one case")
    header = [h.strip() for h in rows[0]]
    cases = []
    for i, row in enumerate(rows[1:], start=2):
        if len(row) != len(header):
            raise SpecError(f"{path}, line {i}: {len(row)} values for {len(header)} columns")
        cases.append({h: x.strip() for h, x in zip(header, row) if x.strip() != ""})
    return cases
