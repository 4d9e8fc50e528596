"""A, B, C, D of single_link from its FMU alone, as a tool that imports Model Exchange FMUs
would get them: FMPy's Model Exchange interface gives the states at the operating point,
fmi2GetDirectionalDerivative the columns of the Jacobians. They match model.linearize
(bode.py beside this file).

    python examples/linearize/from_fmu.py [FMU]     (default: builds build/single_link.fmu)

The states are the FMU's continuous states (model.analysis.states names them: the free nodes'
positions and velocities, the input work and the dissipated energy); the operating
point is the FMU's initial state, the link at rest, the hub torque zero.
"""
import argparse
import ctypes
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
INPUT = "hub.torque"
OUTPUTS = ["link.tip.y", "link.flex.displacement"]


def fmu_matrices(path, inputs=(INPUT,), outputs=OUTPUTS):
    """(A, B, C, D, state names) at the initial state of the FMU at ``path``, from its
    directional derivatives (one call per column)."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Model
    md = read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU2Model(guid=md.guid, unzipDirectory=extract(str(path)),
                    modelIdentifier=md.modelExchange.modelIdentifier, instanceName="linear")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    fmu.newDiscreteStates()
    fmu.enterContinuousTimeMode()
    derivatives = [u.variable.valueReference for u in md.derivatives]
    states = [u.variable.derivative for u in md.derivatives]
    unknowns = derivatives + [vr[n] for n in outputs]
    knowns = [s.valueReference for s in states] + [vr[n] for n in inputs]
    J = np.column_stack([fmu.getDirectionalDerivative(unknowns, [k], [1.0]) for k in knowns])
    x = (ctypes.c_double * len(states))()
    fmu.getContinuousStates(x, len(states))
    fmu.terminate()
    fmu.freeInstance()
    n = len(states)
    return J[:n, :n], J[:n, n:], J[n:, :n], J[n:, n:], [s.name for s in states]


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("fmu", nargs="?", help="FMU of single_link (default: build it)")
    args = parser.parse_args(argv)
    path = args.fmu
    if path is None:
        sys.path.insert(0, str(ROOT))
        import build_fmu
        path = build_fmu.build_fmu(ROOT / "scenes" / "single_link.toml",
                                   ROOT / "build" / "single_link.fmu")
    A, B, C, D, names = fmu_matrices(path)
    import model
    lm = model.linearize(model.assemble(model.load_scene(ROOT / "scenes" / "single_link.toml")),
                         inputs=[INPUT], outputs=OUTPUTS)
    n = len(lm.state_names)  # model.linearize's states: q, v (the FMU adds the energies)
    assert names[:n] == lm.state_names
    for label, ours, theirs in (("A", A[:n, :n], lm.A), ("B", B[:n], lm.B),
                                ("C", C[:, :n], lm.C), ("D", D, lm.D)):
        scale = max(np.max(np.abs(theirs)), 1e-300)
        print(f"{label}: {ours.shape[0]} x {ours.shape[1]}, largest difference from "
              f"model.linearize {np.max(np.abs(ours - theirs)) / scale:.1e} of its largest entry")
    return 0


if __name__ == "__main__":
    sys.exit(main())
