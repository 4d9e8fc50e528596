"""Input signals for FMPy from the project's signal CSV
(``flexbeam_tools.signal_csv``): a ``time`` column and one column per FMU input. FMPy sets the inputs at every communication
point, interpolating linearly; a repeated time is a jump."""
from __future__ import annotations

import difflib

import numpy as np
from model.scene.signal_csv import read_columns


def read_input_csv(path):
    """The signals of a CSV file as the structured array ``fmpy.simulate_fmu(input=)``
    takes: ``time`` first, then the other columns in file order."""
    columns = read_columns(path)
    order = ["time"] + [h for h in columns if h != "time"]
    signals = np.zeros(len(columns["time"]), dtype=[(h, np.float64) for h in order])
    for h in order:
        signals[h] = columns[h]
    return signals


def check_input_columns(columns, model_description, source="the input signals"):
    """A ValueError in one line if a column (other than ``time``) is not an input of the
    FMU: it names the column, the closest input and the FMU's inputs. FMPy would only
    warn that the inputs it misses are not set, and run without them."""
    inputs = [v.name for v in model_description.modelVariables if v.causality == "input"]
    unknown = [c for c in columns if c != "time" and c not in inputs]
    if unknown:
        close = difflib.get_close_matches(unknown[0], inputs, n=1)
        hint = f" (did you mean {close[0]}?)" if close else ""
        raise ValueError(f"{source}: column{'s' if len(unknown) > 1 else ''} "
                         f"{', '.join(unknown)} {'are' if len(unknown) > 1 else 'is'} not "
                         f"{'inputs' if len(unknown) > 1 else 'an input'} of "
                         f"{model_description.modelName}{hint}; its inputs: "
                         f"{', '.join(inputs) or 'none'}")
