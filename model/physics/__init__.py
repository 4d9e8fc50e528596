"""The physics wing: the compiled equations of motion M qdd = f(q, qd, t) and what is
computed from a state. Everything here is a numba kernel, or the data layout kernels read.

- compiled.py: how kernels are declared, called, specialised and cached;
- parts.py: the features a scene's kernels are compiled with, and the force parts;
- layout.py: the state vector's layout (the one place that defines it);
- kernels.py: one evaluation of the forces and accelerations;
- tangent.py: its tangent stiffness and damping in closed form (for genalpha, linearize);
- massmatrix.py, banded.py: the constant mass matrix and banded solves;
- outputs.py: the output quantities and the kernel that computes them.

Specialisation: the one way kernels are specialised. A model's arrays carry its
*configuration* in their numba type: the bending measure, the axial measure and the
features its scene has (parts.FEATURES: joints, loads, hubs, rotors, bodies, gauges),
decided by the scene's structure only (a parameter value never changes it). Every kernel
is compiled, and cached, once per configuration. Where the kernels differ between
configurations, a function declared with ``compiled.by_configuration`` chooses, when its
caller compiles, the function that runs (or a composition of several: ``in_order``,
``summed``, ``threaded``, ``constant``): the measure's bending, the force parts' forces
and tangents, the hubs' torques, the rotors' and bodies' inertia, the gauges' curvature.
What a configuration does not choose is never typed or compiled for it, and what it
chooses is called directly (no run-time branch, no indirection).

A force part (parts.PARTS) keeps its force, its potential energy and its tangent
contribution together, as an element keeps its force and its Jacobian together in
Exudyn or Chrono: ``force(A, W, tau, u) -> (input power, dissipated power)`` in pass 2 of
the evaluation (forces on ``W.force``, moments on the beam ends' tangents on
``W.end_moment``), ``energy(A, W, total) -> total`` and ``tangent(A, W, T, K, C, band,
want_c)``. A new force part (a joint end stop, an obstacle contact, an elastic joint's
coupling) is those functions and one entry of ``parts.PARTS`` with the rule that says
when a scene has it; the evaluation, the outputs' energy, the tangent and every
integrator then take it, and a scene without it compiles none of it. A new choice
between implementations (another measure) is one ``by_configuration`` function.
"""
