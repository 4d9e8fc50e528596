"""An FMU as an FMI Cross-Check submission (``flexbeam-build SCENE --cross-check DIR``):
the tree the cross-check repository takes from an exporting tool,

    DIR/fmus/<2.0|3.0>/<cs|me>/<platform>/flexbeam-fmu/<version>/<model>/
        <model>.fmu        the FMU (the same file under cs and me)
        <model>_ref.csv    the reference result: FMPy's co-simulation of the FMU over its
                           DefaultExperiment (every output but a conserved one, at its step)
        <model>_in.csv     the input signals of that run, where the scene has inputs
        <model>_ref.opt    StartTime, StopTime, StepSize, RelTol of the run
        ReadMe.md          what the model is and how the reference was made

within the sizes the rules allow (an FMU at most 10 MB, every other file at most 1 MB:
the reference keeps every k-th sample where the whole grid would be larger).
FMPy's ``fmpy.cross_check.validate_vendor_repo`` checks the tree (tests/tools/
test_cross_check.py), and its result validation accepts FMPy's Model Exchange run at
the FMU's declared tolerance against the reference.
"""
import shutil
from pathlib import Path

import numpy as np

#: the platform folder of the FMU's binary, by FMI version
PLATFORMS = {"2.0": "linux64", "3.0": "x86_64-linux"}
MAX_FILE = 1_000_000  # bytes, every file but the FMU
INTERFACE_NAMES = {"cs": "co-simulation", "me": "Model Exchange"}


def input_signals(md):
    """The input signals of the reference run ({name: values} on its times, None without
    inputs): each input ramps to a tenth of its unit's typical size and back, a smooth
    push that moves the arm without driving it far from its scene's motion."""
    inputs = [v.name for v in md.modelVariables if v.causality == "input"]
    if not inputs:
        return None
    ex = md.defaultExperiment
    t0, t1 = float(ex.startTime or 0.0), float(ex.stopTime)
    times = np.linspace(t0, t1, 9)
    shape = np.sin(np.pi * (times - t0) / (t1 - t0)) ** 2  # 0 at both ends
    signals = np.zeros(len(times), dtype=[("time", float)] + [(n, float) for n in inputs])
    signals["time"] = times
    for k, name in enumerate(inputs):
        signals[name] = (1.0 if k % 2 == 0 else -0.5) * shape
    return signals


def conserved(values):
    """Whether an output only drifts by the integrator's error: it varies, but by less
    than 1e-4 of its size (two_link's energy.total, constant to 1.3e-5 relative). Such an
    output is left out of the reference: the check's band around a signal is a tenth of
    its range, so it would compare one integrator's error with another's."""
    spread = float(np.ptp(values))
    return 0 < spread < 1e-4 * float(np.max(np.abs(values)))


def write_csv(path, table, every=1):
    names = table.dtype.names
    with open(path, "w") as f:
        f.write(",".join(names) + "\n")
        for row in table[::every]:
            f.write(",".join(f"{float(v):.10g}" for v in row) + "\n")


def write_cross_check(fmu, folder, report=lambda text: None):
    """Write the cross-check tree of ``fmu`` under ``folder``: a model folder per
    interface the FMU has; returns their paths."""
    import fmpy
    import model as package
    fmu, folder = Path(fmu), Path(folder)
    md = fmpy.read_model_description(str(fmu))
    identifier = (md.coSimulation or md.modelExchange).modelIdentifier
    ex = md.defaultExperiment
    t0, t1, step = float(ex.startTime or 0.0), float(ex.stopTime), float(ex.stepSize)
    signals = input_signals(md)
    report(f"the reference result: FMPy's co-simulation of {fmu.name}, {t0:g} to {t1:g} s")
    outputs = [v.name for v in md.modelVariables if v.causality == "output"]
    result = fmpy.simulate_fmu(str(fmu), start_time=t0, stop_time=t1, output_interval=step,
                               input=signals, output=outputs)
    left_out = [n for n in outputs if conserved(result[n])]
    result = result[["time", *(n for n in outputs if n not in left_out)]]
    interfaces = [i for i, description in (("cs", md.coSimulation), ("me", md.modelExchange))
                  if description is not None]
    written = []
    for interface in interfaces:
        target = (folder / "fmus" / md.fmiVersion / interface / PLATFORMS[md.fmiVersion] /
                  "flexbeam-fmu" / package.__version__ / identifier)
        target.mkdir(parents=True, exist_ok=True)
        shutil.copy2(fmu, target / f"{identifier}.fmu")
        reference = target / f"{identifier}_ref.csv"
        every = 1
        while True:  # the finest grid within the size the rules allow
            write_csv(reference, result, every)
            if reference.stat().st_size <= MAX_FILE:
                break
            every *= 2
        if signals is not None:
            write_csv(target / f"{identifier}_in.csv", signals)
        (target / f"{identifier}_ref.opt").write_text(
            f"StartTime, {t0!r}\nStopTime, {t1!r}\nStepSize, {step * every!r}\n"
            f"RelTol, {float(ex.tolerance or 1e-6)!r}\n")
        (target / "ReadMe.md").write_text(readme(md, interface, every, signals is not None,
                                                 left_out, fmpy.__version__,
                                                 package.__version__))
        written.append(target)
        report(f"wrote {target}")
    return written


def readme(md, interface, every, has_inputs, left_out, fmpy_version, version):
    step = float(md.defaultExperiment.stepSize) * every
    tolerance = float(md.defaultExperiment.tolerance)
    lines = [
        f"# {md.modelName}", "",
        f"{md.description}.", "",
        f"An FMI {md.fmiVersion} FMU exported by flexbeam-fmu {version} "
        f"(`flexbeam-build {md.modelName} --cross-check DIR`), for {INTERFACE_NAMES[interface]}: "
        "a planar network of flexible beams with large rotations (Lee's method), its "
        "physics in Python (numpy, scipy, numba; `resources/requirements.txt`) behind the "
        "project's C runtime. A C master starts the Python that built the FMU, or the one "
        "`FLEXBEAM_PYTHON` names.", "",
        f"The reference result (`{md.modelName}_ref.csv`, every output at {step:g} s) is "
        f"FMPy {fmpy_version}'s co-simulation of this FMU over its DefaultExperiment"
        + (f", with the inputs of `{md.modelName}_in.csv` (interpolated linearly)"
           if has_inputs else "") + "."
        + (f" Left out: {', '.join(left_out)}, conserved up to the integrator's error (a "
           f"band check around it would compare one integrator's error with another's)."
           if left_out else ""), ""]
    if interface == "me":
        lines += [
            "Model Exchange needs an integrator for stiff systems (CVODE's BDF) at the "
            f"FMU's declared relative tolerance, {tolerance:g}: the beams' undamped bending "
            "modes grow under explicit Euler at any step, and looser tolerances leave the "
            "flexural displacements micrometres off.", ""]
    return "\n".join(lines)
