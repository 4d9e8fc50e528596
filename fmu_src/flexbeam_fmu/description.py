"""Additions to the modelDescription.xml pythonfmu writes (build time only): unit
definitions and the initial unknowns FMI 2.0 requires."""
from xml.etree.ElementTree import Element, SubElement

from pythonfmu import Fmi2Causality
from pythonfmu.enums import Fmi2Initial

# SI exponents of the units the model uses (FMI UnitDefinitions/BaseUnit)
BASE_UNITS = {
    "m": dict(m=1), "kg": dict(kg=1), "s": dict(s=1), "rad": dict(rad=1),
    "rad/s": dict(rad=1, s=-1), "rad/s2": dict(rad=1, s=-2), "m/s2": dict(m=1, s=-2),
    "N": dict(kg=1, m=1, s=-2), "N.m": dict(kg=1, m=2, s=-2), "J": dict(kg=1, m=2, s=-2),
    "N.m2": dict(kg=1, m=3, s=-2), "N.m/rad": dict(kg=1, m=2, s=-2, rad=-1),
    "N.m.s/rad": dict(kg=1, m=2, s=-1, rad=-1),
}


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


def add_initial_unknowns(root, variables):
    """pythonfmu 0.7.0 writes ModelStructure/Outputs only; FMI 2.0 also wants every
    output with initial="calculated" (the default for outputs) in InitialUnknowns."""
    structure = root.find("ModelStructure")
    indices = [i + 1 for i, v in enumerate(variables) if v.causality == Fmi2Causality.output
               and v.initial in (None, Fmi2Initial.calculated)]
    if indices:
        node = SubElement(structure, "InitialUnknowns")
        for i in indices:
            SubElement(node, "Unknown", index=str(i))
