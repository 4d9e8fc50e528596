"""The FMU's variables, one table for every model description the project writes, and
additions to the FMI 2.0 modelDescription.xml pythonfmu writes (build time).

:func:`variables` lists them in value-reference order (vr = index): the outputs of
the simulation, its inputs, the scene's parameters, then the continuous states of
Model Exchange and their derivatives (local variables). Each has the letter the
runtime knows it by (o, i, r, n, s: output, input, Real, Integer, String parameter;
x, d: state, derivative).
"""
from dataclasses import dataclass
from xml.etree.ElementTree import Element, SubElement

# SI exponents of the units the model uses (FMI UnitDefinitions/BaseUnit)
BASE_UNITS = {
    "m": dict(m=1), "kg": dict(kg=1), "s": dict(s=1), "rad": dict(rad=1),
    "rad/s": dict(rad=1, s=-1), "rad/s2": dict(rad=1, s=-2), "m/s2": dict(m=1, s=-2),
    "N": dict(kg=1, m=1, s=-2), "N.m": dict(kg=1, m=2, s=-2), "J": dict(kg=1, m=2, s=-2),
    "N.m2": dict(kg=1, m=3, s=-2), "N.m/rad": dict(kg=1, m=2, s=-2, rad=-1),
    "N.m.s/rad": dict(kg=1, m=2, s=-1, rad=-1), "W": dict(kg=1, m=2, s=-3),
    "1/m": {"m": -1},
}
KIND = {"Real": "r", "Integer": "n", "String": "s"}  # parameters, by type


#: the units of the states (model.states names them ...x, ...vx, energy.*)
STATE_UNITS = {"x": "m", "y": "m", "vx": "m/s", "vy": "m/s", "input_work": "J", "dissipated": "J"}
DERIVATIVE_UNITS = {"m": "m/s", "m/s": "m/s2", "J": "W"}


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
    """The FMU variables of a Simulation, its model's parameters (model.parameters) and the
    names of its continuous states (model.states)."""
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


def add_unit_definitions(root, units):
    """<UnitDefinitions> (after <CoSimulation>, as the schema orders it)."""
    if not units:
        return
    node = Element("UnitDefinitions")
    for unit in units:
        u = SubElement(node, "Unit", name=unit)
        if unit in BASE_UNITS:
            SubElement(u, "BaseUnit", {k: str(v) for k, v in BASE_UNITS[unit].items()})
    root.insert(list(root).index(root.find("CoSimulation")) + 1, node)


def add_model_exchange(root, table):
    """The FMI 2.0 <ModelExchange> element (before <CoSimulation>, same modelIdentifier),
    the derivative attributes of the states' derivatives, and ModelStructure/Derivatives
    with their dependencies: der(position) on its velocity; der(velocity) and the
    powers on every state and input."""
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
    states = [v.derivative for v in table if v.kind == "d"]
    inputs = [i + 1 for i, v in enumerate(table) if v.kind == "i"]
    velocity = {table[i - 1].name: i for i in states}
    structure = root.find("ModelStructure")
    derivatives = Element("Derivatives")
    structure.insert(1 if structure.find("Outputs") is not None else 0, derivatives)
    everything = " ".join(map(str, states + inputs))
    for i, v in enumerate(table):
        if v.kind != "d":
            continue
        state = table[v.derivative - 1].name
        stem, _, coordinate = state.rpartition(".")
        if coordinate in ("x", "y"):
            depends = str(velocity[f"{stem}.v{coordinate}"])
        else:
            depends = everything
        SubElement(derivatives, "Unknown", index=str(i + 1), dependencies=depends)


def add_initial_unknowns(root, table):
    """pythonfmu 0.7.0 writes ModelStructure/Outputs only; FMI 2.0 also wants every
    output (initial="calculated", the default for outputs) in InitialUnknowns."""
    structure = root.find("ModelStructure")
    indices = [i + 1 for i, v in enumerate(table) if v.causality == "output" or v.kind in "xd"]
    if indices:
        node = SubElement(structure, "InitialUnknowns")
        for i in indices:
            SubElement(node, "Unknown", index=str(i))
