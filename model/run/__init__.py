"""The run wing: a model integrated in time.

- simulation.py: :class:`Simulation` (state, time, inputs, outputs; ``step`` and
  ``advance``) and :func:`simulate`;
- segment.py: one input segment in compiled code (the checks before, the undo buffer,
  the outputs and checks after);
- integrators/: the methods by name (rk4, verlet, dopri5, genalpha) and their contract;
- stability.py: the highest natural frequency and the stable explicit step;
- state_format.py: a saved simulation state as bytes that can only be read as numbers.
"""
