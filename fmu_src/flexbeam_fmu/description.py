"""The FMU's variables, one table for every model description the project writes, and
additions to the FMI 2.0 modelDescription.xml pythonfmu writes (build time).

:func:`variables` lists them in value-reference order (vr = index): the outputs of
the simulation, its inputs, then the scene's parameters. Each has the letter the
runtime knows it by (o, i, r, n, s: output, input, Real, Integer, String
parameter).
"""
from dataclasses import dataclass
from xml.etree.ElementTree import Element, SubElement

# SI exponents of the units the model uses (FMI UnitDefinitions/BaseUnit)
BASE_UNITS = {
    "m": dict(m=1), "kg": dict(kg=1), "s": dict(s=1), "rad": dict(rad=1),
    "rad/s": dict(rad=1, s=-1), "rad/s2": dict(rad=1, s=-2), "m/s2": dict(m=1, s=-2),
    "N": dict(kg=1, m=1, s=-2), "N.m": dict(kg=1, m=2, s=-2), "J": dict(kg=1, m=2, s=-2),
    "N.m2": dict(kg=1, m=3, s=-2), "N.m/rad": dict(kg=1, m=2, s=-2, rad=-1),
    "N.m.s/rad": dict(kg=1, m=2, s=-1, rad=-1),
}
KIND = {"Real": "r", "Integer": "n", "String": "s"}  # parameters, by type


@dataclass(frozen=True)
class Variable:
    name: str
    kind: str         # o, i, r, n, s
    type: str         # Real, Integer, String
    causality: str    # output, input, parameter
    variability: str  # continuous, fixed
    unit: str         # "" for none
    description: str
    start: object     # None for outputs (calculated)


def variables(sim, parameters):
    """The FMU variables of a Simulation and its model's parameters (model.parameters)."""
    table = [Variable(q.name, "o", "Real", "output", "continuous", q.unit, q.description, None)
             for q in sim.quantities]
    table += [Variable(q.name, "i", "Real", "input", "continuous", q.unit, q.description,
                       float(v)) for q, v in zip(sim.model.input_quantities, sim.inputs)]
    table += [Variable(p.name, KIND[p.type], p.type, "parameter", "fixed",
                       p.unit if p.type == "Real" else "", p.description, p.value)
              for p in parameters]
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


def add_initial_unknowns(root, table):
    """pythonfmu 0.7.0 writes ModelStructure/Outputs only; FMI 2.0 also wants every
    output (initial="calculated", the default for outputs) in InitialUnknowns."""
    structure = root.find("ModelStructure")
    indices = [i + 1 for i, v in enumerate(table) if v.causality == "output"]
    if indices:
        node = SubElement(structure, "InitialUnknowns")
        for i in indices:
            SubElement(node, "Unknown", index=str(i))
