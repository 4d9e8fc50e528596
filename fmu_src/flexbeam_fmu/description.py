"""The FMU's variables, one table for every model description the project writes: the
additions to the FMI 2.0 modelDescription.xml pythonfmu writes, and the whole FMI 3.0
one (build time).

:func:`variables` lists them in value-reference order (vr = index): the outputs of
the simulation, its inputs, the scene's parameters, then the continuous states of
Model Exchange and their derivatives (local variables). Each has the letter the
runtime knows it by (o, i, r, n, s: output, input, Real, Integer, String parameter;
x, d: state, derivative). :func:`dependencies` is the one rule for what the outputs
and state derivatives depend on, in both model descriptions and at run time (FMI
3.0's fmi3GetVariableDependencies).
"""
from dataclasses import dataclass
from xml.etree.ElementTree import Element, SubElement, tostring

# SI exponents of the units the model uses (FMI UnitDefinitions/BaseUnit)
BASE_UNITS = {
    "m": dict(m=1), "kg": dict(kg=1), "s": dict(s=1), "rad": dict(rad=1),
    "rad/s": dict(rad=1, s=-1), "rad/s2": dict(rad=1, s=-2), "m/s2": dict(m=1, s=-2),
    "N": dict(kg=1, m=1, s=-2), "N.m": dict(kg=1, m=2, s=-2), "J": dict(kg=1, m=2, s=-2),
    "N.m2": dict(kg=1, m=3, s=-2), "N.m/rad": dict(kg=1, m=2, s=-2, rad=-1),
    "N.m.s/rad": dict(kg=1, m=2, s=-1, rad=-1), "W": dict(kg=1, m=2, s=-3),
    "1/m": {"m": -1}, "m/s": dict(m=1, s=-1),
}
#: the model description's author, license and version (both FMI versions)
AUTHOR, LICENSE, VERSION = "flexbeam-fmu", "MIT", "0.1.0"
KIND = {"Real": "r", "Integer": "n", "String": "s"}  # parameters, by type


#: the units of the states (model.analysis.states names them ...x, ...vx, energy.*)
STATE_UNITS = {"x": "m", "y": "m", "vx": "m/s", "vy": "m/s", "input_work": "J", "dissipated": "J",
               "angle": "rad", "rate": "rad/s"}  # ... and <joint>.motor.angle, .rate
DERIVATIVE_UNITS = {"m": "m/s", "m/s": "m/s2", "J": "W", "rad": "rad/s", "rad/s": "rad/s2"}
#: a position state's last name part -> its velocity's: its derivative depends on it alone
VELOCITY_OF = {"x": "vx", "y": "vy", "angle": "rate"}


@dataclass(frozen=True)
class Variable:
    name: str
    kind: str         # o, i, r, n, s, x, d
    type: str         # Real, Integer, String
    causality: str    # output, input, parameter, local
    variability: str  # continuous, fixed
    unit: str         # "" for none
    description: str
    start: object     # None where the FMU calculates it (outputs, states, derivatives)
    derivative: int = 0  # a derivative: the index (1-based, FMI) of its state variable


def variables(sim, parameters, state_names):
    """The FMU variables of a Simulation, its model's parameters (model.scene.parameters) and the
    names of its continuous states (model.analysis.states)."""
    table = [Variable(q.name, "o", "Real", "output", "continuous", q.unit, q.description, None)
             for q in sim.quantities]
    table += [Variable(q.name, "i", "Real", "input", "continuous", q.unit, q.description,
                       float(v)) for q, v in zip(sim.model.input_quantities, sim.inputs)]
    table += [Variable(p.name, KIND[p.type], p.type, "parameter", "fixed",
                       p.unit if p.type == "Real" else "", p.description, p.value)
              for p in parameters]
    # a state that is an output (the energies) is that output variable; the others are
    # local variables
    index = {v.name: i for i, v in enumerate(table)}
    for name in state_names:
        if name not in index:
            index[name] = len(table)
            table.append(Variable(name, "x", "Real", "local", "continuous",
                                  STATE_UNITS[name.rsplit(".", 1)[1]],
                                  f"continuous state: {name}", None))
    for name in state_names:
        unit = STATE_UNITS[name.rsplit(".", 1)[1]]
        table.append(Variable(f"der({name})", "d", "Real", "local", "continuous",
                              DERIVATIVE_UNITS[unit], f"time derivative of {name}", None,
                              index[name] + 1))
    return table


def summary(scene):
    """The model description's description of a scene."""
    return scene.description or f"flexbeam scene {scene.name}"


def dependencies(table):
    """{value reference: [the value references it depends on]} of the outputs and the state
    derivatives (value reference = index in ``table``):

    - der(position) depends on its velocity (der(motor angle) on the motor rate);
      der(velocity) and the powers (the energies' derivatives) on every state and input;
    - an output, with Model Exchange (the table has states), on every state and input:
      Model Exchange evaluates the outputs at the master's states and inputs. In
      co-simulation only, on nothing: an output at a communication point is where the
      last step ended, and an input set there acts on the next step only."""
    states = [v.derivative - 1 for v in table if v.kind == "d"]
    inputs = [vr for vr, v in enumerate(table) if v.kind == "i"]
    velocity = {table[i].name: i for i in states}
    found = {}
    for vr, v in enumerate(table):
        if v.kind == "o":
            found[vr] = sorted(states + inputs)
        elif v.kind == "d":
            stem, _, coordinate = table[v.derivative - 1].name.rpartition(".")
            found[vr] = [velocity[f"{stem}.{VELOCITY_OF[coordinate]}"]] \
                if coordinate in VELOCITY_OF else sorted(states + inputs)
    return found


def unit_definitions(units):
    """<UnitDefinitions> of ``units`` (the same element in FMI 2.0 and 3.0)."""
    node = Element("UnitDefinitions")
    for unit in units:
        u = SubElement(node, "Unit", name=unit)
        if unit in BASE_UNITS:
            SubElement(u, "BaseUnit", {k: str(v) for k, v in BASE_UNITS[unit].items()})
    return node


def add_unit_definitions(root, units):
    """<UnitDefinitions> (after <CoSimulation>, as the schema orders it)."""
    if units:
        root.insert(list(root).index(root.find("CoSimulation")) + 1, unit_definitions(units))


def add_model_exchange(root, table):
    """The FMI 2.0 <ModelExchange> element (before <CoSimulation>, same modelIdentifier),
    the derivative attributes of the states' derivatives, and ModelStructure/Derivatives
    with their dependencies (:func:`dependencies`)."""
    cs = root.find("CoSimulation")
    me = Element("ModelExchange", {
        "modelIdentifier": cs.get("modelIdentifier"), "needsExecutionTool": "true",
        "completedIntegratorStepNotNeeded": "false", "canBeInstantiatedOnlyOncePerProcess": "false",
        "canNotUseMemoryManagementFunctions": "true", "canGetAndSetFMUstate": "true",
        "canSerializeFMUstate": "true", "providesDirectionalDerivative": "true"})
    root.insert(list(root).index(cs), me)
    for element, v in zip(root.find("ModelVariables"), table):
        if v.kind == "d":
            element[0].set("derivative", str(v.derivative))
    structure = root.find("ModelStructure")
    derivatives = Element("Derivatives")
    structure.insert(1 if structure.find("Outputs") is not None else 0, derivatives)
    for vr, depends in dependencies(table).items():
        if table[vr].kind == "d":  # FMI 2.0 numbers the variables from 1
            SubElement(derivatives, "Unknown", index=str(vr + 1),
                       dependencies=" ".join(str(i + 1) for i in depends))


def add_initial_unknowns(root, table):
    """pythonfmu 0.7.0 writes ModelStructure/Outputs only; FMI 2.0 also wants every
    output (initial="calculated", the default for outputs) in InitialUnknowns."""
    structure = root.find("ModelStructure")
    indices = [i + 1 for i, v in enumerate(table) if v.causality == "output" or v.kind in "xd"]
    if indices:
        node = SubElement(structure, "InitialUnknowns")
        for i in indices:
            SubElement(node, "Unknown", index=str(i))


# -- FMI 3.0 -----------------------------------------------------------------------------
FMI3_TYPES = {"Real": "Float64", "Integer": "Int32", "String": "String"}
#: the independent variable of FMI 3.0, after the table's variables
TIME = "time"


def _number(value):
    """A start value as the XML writes it (repr round-trips a float)."""
    return repr(float(value)) if isinstance(value, float) else str(value)


def fmi3_model_description(table, scene, identifier, token, categories, generated,
                           exchange=False, tool="flexbeam-fmu build_fmu.py"):
    """The FMI 3.0 modelDescription.xml (bytes) of the variables ``table`` of ``scene``:
    the variables of the FMI 2.0 one (Float64, Int32 and String for its Real, Integer
    and String; value references, names, units, descriptions and start values alike)
    and the independent variable time; co-simulation, and Model Exchange if
    ``exchange``; ``token`` its instantiationToken, ``categories`` {log category:
    description}, ``generated`` the generation time (ISO 8601)."""
    root = Element("fmiModelDescription", {
        "fmiVersion": "3.0", "modelName": scene.name, "instantiationToken": token,
        "description": summary(scene), "author": AUTHOR, "version": VERSION,
        "license": LICENSE, "generationTool": tool, "generationDateAndTime": generated,
        "variableNamingConvention": "structured"})
    common = {"modelIdentifier": identifier, "needsExecutionTool": "true",
              "canBeInstantiatedOnlyOncePerProcess": "false", "canGetAndSetFMUState": "true",
              "canSerializeFMUState": "true", "providesDirectionalDerivatives": "true"}
    if exchange:
        SubElement(root, "ModelExchange", {**common, "needsCompletedIntegratorStep": "true"})
    SubElement(root, "CoSimulation", {
        **common, "canHandleVariableCommunicationStepSize": "true", "hasEventMode": "false",
        "providesIntermediateUpdate": "false", "mightReturnEarlyFromDoStep": "false",
        "canReturnEarlyAfterIntermediateUpdate": "false"})
    root.append(unit_definitions(sorted({v.unit for v in table if v.unit} | {"s"})))
    logs = SubElement(root, "LogCategories")
    for name, text in categories.items():
        SubElement(logs, "Category", name=name, description=text)
    ex = scene.experiment
    SubElement(root, "DefaultExperiment", startTime=_number(float(ex.start_time)),
               stopTime=_number(float(ex.stop_time)), stepSize=_number(float(ex.step)))
    variables = SubElement(root, "ModelVariables")
    for vr, v in enumerate(table):
        attributes = {"name": v.name, "valueReference": str(vr), "description": v.description,
                      "causality": v.causality, "variability": v.variability}
        if v.unit:
            attributes["unit"] = v.unit
        if v.start is not None and v.type != "String":
            attributes["start"] = _number(v.start)
        if v.derivative:
            attributes["derivative"] = str(v.derivative - 1)  # the state's value reference
        element = SubElement(variables, FMI3_TYPES[v.type], attributes)
        if v.start is not None and v.type == "String":
            SubElement(element, "Start", value=v.start)
    SubElement(variables, "Float64", name=TIME, valueReference=str(len(table)),
               description="simulation time", causality="independent",
               variability="continuous", unit="s")
    structure = SubElement(root, "ModelStructure")
    depends = dependencies(table)
    for kind, tag in (("o", "Output"), ("d", "ContinuousStateDerivative")):
        for vr, v in enumerate(table):
            if v.kind == kind:
                SubElement(structure, tag, valueReference=str(vr),
                           dependencies=" ".join(map(str, depends[vr])))
    for vr, v in enumerate(table):
        if v.causality == "output" or v.kind in "xd":  # initial="calculated", as in FMI 2.0
            SubElement(structure, "InitialUnknown", valueReference=str(vr))
    return tostring(root, encoding="UTF-8", xml_declaration=True)
