"""The FMU slave of a flexbeam scene and what it needs at run time (a package shipped in
the FMU resources; the FMU's runtime imports it under a name unique to its sources,
pythonfmu's builder and binary as ``flexbeam_fmu``).

- slave.py: the slave, a plain class the runtime calls: scene -> model -> Simulation
  -> FMU variables;
- adapter.py: pythonfmu's view of it (the build's model description, the win64 binary);
- description.py: the variable table of every model description;
- loader.py: the bootstrap the runtime runs, and the ``model`` package from a
  content-addressed cache, under a unique name;
- interpreter.py: the record of the Python a native host starts;
- requirements.py: the packages the FMU imports where it runs (resources/requirements.txt,
  build time) and the check of a Python against them (run time, before the model).

Importing this package imports nothing: the runtime loads the slave through loader.py,
pythonfmu the adapter through fmu_src/flexbeam_slave.py.
"""
