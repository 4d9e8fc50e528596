"""What pythonfmu 0.7.0's model description of a slave lacks, added (a project file of
the examples' pythonfmu controllers: flexbeam_tools.cosim.build_python_fmu puts it in
their resources, where their scripts import it): the variables' units with their
UnitDefinitions, and ModelStructure/InitialUnknowns (the outputs)."""
from xml.etree.ElementTree import Element, SubElement

from pythonfmu import Fmi2Causality

#: the SI base units of the units the controllers use
BASE_UNITS = {"s": dict(s=1), "rad": dict(rad=1), "rad/s": dict(rad=1, s=-1), "m": dict(m=1),
              "N.m": dict(kg=1, m=2, s=-2), "N.m/rad": dict(kg=1, m=2, s=-2, rad=-1),
              "N.m.s/rad": dict(kg=1, m=2, s=-1, rad=-1)}


def complete(root, slave, units):
    """The description ``root`` of ``slave`` with the variables' ``units`` (one unit
    name per variable, in their order) and the outputs as initial unknowns."""
    definitions = Element("UnitDefinitions")
    for name in sorted(set(units)):
        SubElement(SubElement(definitions, "Unit", name=name), "BaseUnit",
                   {k: str(v) for k, v in BASE_UNITS[name].items()})
    root.insert(list(root).index(root.find("CoSimulation")) + 1, definitions)
    for element, unit in zip(root.find("ModelVariables"), units, strict=True):
        element[0].set("unit", unit)
    initial = SubElement(root.find("ModelStructure"), "InitialUnknowns")
    for i, v in enumerate(slave.vars.values()):
        if v.causality == Fmi2Causality.output:
            SubElement(initial, "Unknown", index=str(i + 1))
    return root
