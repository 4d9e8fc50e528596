"""pythonfmu entry script of the flexbeam FMU (build with build_fmu.py).

The slave itself is in the flexbeam_fmu package, shipped next to this file in the FMU
resources; pythonfmu's builder, and its binary (win64), find its adapter class here. The
project's runtime (linux64) imports the package itself.

This file only imports the class, because of two pythonfmu 0.7.0 bugs in how it finds the
slave class at every instantiation (findClass): it re-executes this script and keeps a
reference to the MRO of every class bound at its top level (a list it never releases),
so a class *defined* here would leak a copy of itself and all its methods per instance;
and it releases a reference to this module's globals that it never owned (Py_DECREF of
the borrowed PyModule_GetDict), so the module dict would be freed after a few instances
unless something adds one back: the Py_IncRef below, run at every re-execution, does
(net zero per instance).
"""
import ctypes
import os
import sys

ctypes.pythonapi.Py_IncRef(ctypes.py_object(globals()))

# pythonfmu's package and the slave package travel in the FMU as one archive
# (flexbeam_fmu/loader.py: PACKAGES), importable from the path; pythonfmu's builder runs
# this script from fmu_src/, beside the slave package itself
_archive = os.path.join(os.path.dirname(os.path.abspath(__file__)), "flexbeam_python.zip")
if os.path.isfile(_archive) and _archive not in sys.path:
    sys.path.insert(0, _archive)

from flexbeam_fmu.adapter import FlexBeamSlave  # noqa: E402,F401
