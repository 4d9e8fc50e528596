"""Input signals for FMPy from the project's signal CSV
(``flexbeam_tools.signal_csv``): a ``time`` column and one column per FMU input. FMPy sets the inputs at every communication
point, interpolating linearly; a repeated time is a jump."""
from __future__ import annotations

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
