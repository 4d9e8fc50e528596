"""The assembly wing: a validated scene becomes the constant arrays of the compiled
kernels.

- network.py: :func:`assemble` and :class:`Model` (the arrays, the work, the initial state);
- topology.py: node numbering, shared joint nodes, ground pins, initial placement;
- loops.py: the free joint angles that close a loop at t = 0;
- stencils.py: the slope stencils of the bending measures.
"""
