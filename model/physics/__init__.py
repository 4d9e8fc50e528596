"""The physics wing: the compiled equations of motion M qdd = f(q, qd, t) and what is
computed from a state. Everything here is a numba kernel, or the data layout kernels read.

- compiled.py: how kernels are declared, called and cached;
- layout.py: the state vector's layout (the one place that defines it);
- kernels.py: one evaluation of the forces and accelerations (every measure and joint);
- tangent.py: its tangent stiffness and damping in closed form (for genalpha, linearize);
- massmatrix.py, banded.py: the constant mass matrix and banded solves;
- outputs.py: the output quantities and the kernel that computes them.
"""
