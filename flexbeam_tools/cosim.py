"""FMUs connected output to input and stepped side by side (Jacobi) at one
communication step, in two masters: FMPy (the fixed-step loop written here) and OSP
libcosim (libcosimpy, from an OSP system structure file, ``OspSystemStructure.xml``,
written next to the FMUs). The examples' closed loops (examples/single_link_pd,
examples/tip_control) run through them; ``build_python_fmu`` builds and validates
their pythonfmu controllers.

In both masters each step runs every FMU from t_k to t_k+1 on the inputs connected at
t_k, then the outputs are passed on: an FMU's output reaches the FMU it feeds one step
later (a sampled loop). At initialization the FMUs leave initialization mode in the
order of ``System.fmus``, each after its inputs are set from the outputs of those
before it (the others' initial values).
"""
import os
import shutil
from dataclasses import dataclass, field
from pathlib import Path
from xml.etree.ElementTree import Element, ElementTree, SubElement, indent

import numpy as np

OSP_NAMESPACE = "http://opensimulationplatform.com/MSMI/OSPSystemStructure"


@dataclass
class System:
    """FMUs by instance name, connections (source instance, output, target instance,
    input), start values {instance: {variable: value}} (Real), the communication step."""
    fmus: dict
    connections: list
    step: float
    start_values: dict = field(default_factory=dict)

    def steps(self, t_end):
        return int(round(t_end / self.step))


def build_python_fmu(script, out, project_files=()):
    """The pythonfmu co-simulation FMU of ``script`` (with ``project_files`` and
    pythonfmu_description.py, which completes its model description, in its resources)
    at ``out``, checked with fmpy.validation.validate_fmu: a problem removes the file
    and raises."""
    from fmpy.validation import validate_fmu
    from pythonfmu.builder import FmuBuilder

    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    files = [*project_files, Path(__file__).with_name("pythonfmu_description.py")]
    path = Path(FmuBuilder.build_FMU(script, dest=out, project_files=files))
    problems = [str(p) for p in validate_fmu(str(path))]
    if problems:
        path.unlink()
        raise RuntimeError(f"{path} failed validation:\n  " + "\n  ".join(problems))
    return path


def run_fmpy(system, t_end, watch):
    """The system in FMPy to t_end: the times after each step and the rows of ``watch``
    ((instance, variable) pairs) there."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    fmus, refs, folders = {}, {}, []
    for name, path in system.fmus.items():
        md = read_model_description(str(path))
        folders.append(extract(str(path)))
        fmu = FMU2Slave(guid=md.guid, unzipDirectory=folders[-1],
                        modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        fmu.instantiate()
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmus[name], refs[name] = fmu, {v.name: v.valueReference for v in md.modelVariables}
        values = system.start_values.get(name, {})
        if values:
            fmu.setReal([refs[name][n] for n in values], list(values.values()))

    def transfer(targets):
        for source, output, target, input_ in system.connections:
            if target in targets:
                value = fmus[source].getReal([refs[source][output]])
                fmus[target].setReal([refs[target][input_]], value)

    for name in fmus:
        transfer({name})
        fmus[name].exitInitializationMode()
    watched = [(fmus[i], refs[i][v]) for i, v in watch]
    n = system.steps(t_end)
    rows = []
    for k in range(n):
        transfer(fmus)
        t = k * system.step
        for fmu in fmus.values():
            fmu.doStep(currentCommunicationPoint=t, communicationStepSize=system.step)
        rows.append([fmu.getReal([vr])[0] for fmu, vr in watched])
    for fmu in fmus.values():
        fmu.terminate()
        fmu.freeInstance()  # and unloads the binary
    for folder in folders:
        shutil.rmtree(folder, ignore_errors=True)
    return system.step * np.arange(1, n + 1), np.array(rows)


def write_osp(system, folder):
    """``folder``/OspSystemStructure.xml: the FMUs (by their paths relative to folder),
    their start values, the connections and the step (libcosim's fixedStep algorithm)."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    root = Element("OspSystemStructure", xmlns=OSP_NAMESPACE, version="0.1")
    SubElement(root, "StartTime").text = "0.0"
    SubElement(root, "BaseStepSize").text = repr(system.step)
    SubElement(root, "Algorithm").text = "fixedStep"
    simulators = SubElement(root, "Simulators")
    for name, path in system.fmus.items():
        source = Path(os.path.relpath(Path(path).resolve(), folder.resolve()))
        simulator = SubElement(simulators, "Simulator", name=name, source=source.as_posix(),
                               stepSize=repr(system.step))
        values = system.start_values.get(name, {})
        if values:
            initial = SubElement(simulator, "InitialValues")
            for variable, value in values.items():
                SubElement(SubElement(initial, "InitialValue", variable=variable), "Real",
                           value=repr(float(value)))
    connections = SubElement(root, "Connections")
    for source, output, target, input_ in system.connections:
        connection = SubElement(connections, "VariableConnection")
        SubElement(connection, "Variable", simulator=source, name=output)
        SubElement(connection, "Variable", simulator=target, name=input_)
    indent(root)
    path = folder / "OspSystemStructure.xml"
    ElementTree(root).write(path, encoding="utf-8", xml_declaration=True)
    return path


def run_libcosim(osp_file, t_end, watch):
    """The system of an OSP system structure file in libcosim to t_end: the times after
    each step and the rows of ``watch`` ((instance, variable) pairs) there."""
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    log_output_level(CosimLogLevel.WARNING)  # else it prints debug lines per FMU
    from xml.etree.ElementTree import parse

    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimObserver import CosimObserver

    step = float(parse(osp_file).getroot().find(f"{{{OSP_NAMESPACE}}}BaseStepSize").text)
    step_ns = int(round(step * 1e9))  # libcosim's time is integer nanoseconds
    n = int(round(t_end / step))
    ex = CosimExecution.from_osp_config_file(str(osp_file))
    obs = CosimObserver.create_time_series()
    ex.add_observer(obs)
    index, refs = {}, {}
    for instance, _ in watch:
        if instance not in index:
            index[instance] = ex.slave_index_from_instance_name(instance)
            refs[instance] = {v.name.decode(): v.reference
                              for v in ex.slave_variables(index[instance])}
    for instance, variable in watch:
        obs.start_time_series(index[instance], refs[instance][variable],
                              CosimVariableType.REAL)
    if not ex.simulate_until(n * step_ns):
        raise RuntimeError("libcosim stopped before t_end")
    columns = []
    for instance, variable in watch:  # from step 1: from step 0 libcosim drops the last one
        times, _, values = obs.time_series_real_samples(
            index[instance], refs[instance][variable], from_step=1, sample_count=n + 10)
        columns.append(values)
    return np.array(times) / 1e9, np.array(columns).T
