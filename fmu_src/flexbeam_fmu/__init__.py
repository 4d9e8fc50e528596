"""The FMI 2.0 co-simulation slave of a flexbeam scene and what it needs at run time
(a package shipped in the FMU resources; the FMU's runtime imports it under a name
unique to its sources, pythonfmu's binary as ``flexbeam_fmu``).

- slave.py: the slave (pythonfmu ``Fmi2Slave``), a thin layer scene -> model ->
  Simulation -> FMU variables;
- loader.py: the ``model`` package from a content-addressed cache, under a unique name;
- description.py: additions to modelDescription.xml (build time);
- interpreter.py: the record of the Python a native host starts;
- requirements.py: the packages the FMU imports where it runs (resources/requirements.txt,
  build time) and the check of a Python against them (run time, before the model).
"""
from .slave import FlexBeamSlave

__all__ = ["FlexBeamSlave"]
