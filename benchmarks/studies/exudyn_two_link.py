"""The two_link scene (scenes/two_link.toml, docs/method.md §15) in Exudyn, for benchmarks only.

Exudyn (C++ flexible multibody, ``pip install exudyn``, benchmark-only extra) models
each beam with ``ObjectANCFCable2D`` elements (nodes ``NodePoint2DSlope1``: position
and slope vector, cubic Hermite interpolation of the position, axial strain from
|r'|, bending from the curvature; geometrically exact Euler-Bernoulli cable, no
rotary inertia, like the project's model):

- beam1 from (0, 0) to (0, -1), beam2 from (0, -1) to (sin 15 deg, -1 - cos 15 deg),
  each L = 1 m, 5 kg (massPerLength 5 kg/m), EI = 1e3 N m^2, EA = 2.5e6 N, straight
  and stress-free at t = 0, at rest; gravity 9.81 m/s^2 along -Y on every element
  (``Gravity`` load on a ``MarkerBodyMass``);
- pin: the x and y position coordinates of beam1's first node fixed to the ground
  (two ``CoordinateConstraint`` to a ground node; the slope stays free);
- free revolute joint: beam1's last node and beam2's first node are two nodes at
  the same point, their positions tied by two ``CoordinateConstraint`` (x and y);
  the slopes are independent.

Exudyn's explicit solvers handle only coordinates fixed to the ground (Exudyn
docs, "Constraints with explicit solvers"), so the beam-to-beam joint needs the
implicit solvers: generalized-alpha (index 3) or the trapezoidal rule with index-2
constraints, with Newton's method and the dense or sparse linear solver.

    python benchmarks/studies/exudyn_two_link.py [--elements 8] [--steps 2000] [--solver ga]

prints the wall time and the beam2 tip position at 2 s. ``build`` also takes other
stiffnesses and initial angles (benchmarks/studies/bending.py: soft beams released from
horizontal), and ``beam2_path`` returns beam2's tip path and its flexural
displacement, n_start . (r_end - r_start) with n_start the normal of the slope
vector of beam2's first node (its exact tangent).
"""
import argparse
import math
import time

import numpy as np

L, MASS, EI, EA, G = 1.0, 5.0, 1.0e3, 2.5e6, 9.81
PSI1, PSI2 = 0.0, math.radians(15.0)
T_END = 2.0

SOLVERS = ("ga", "trap2")  # generalized-alpha (index 3), trapezoidal rule (index 2)


def build(elements, reduced=False, EI=EI, EA=EA, angles=(PSI1, PSI2)):
    """(SystemContainer, mbs, tip node, tip sensor, beam2 start sensor) of two_link with
    ``elements`` per beam, bending and axial stiffness EI, EA, the beams at ``angles``
    from the downward vertical at t = 0. The start sensor records the first node's
    coordinates: position and slope vector."""
    import exudyn as exu
    from exudyn.beams import GenerateBeamElementsAlongLine
    from exudyn.itemInterface import (CoordinateConstraint, MarkerNodeCoordinate,
                                      ObjectANCFCable2D, SensorNode)

    SC = exu.SystemContainer()
    mbs = SC.AddSystem()
    template = ObjectANCFCable2D(physicsMassPerLength=MASS / L, physicsBendingStiffness=EI,
                                 physicsAxialStiffness=EA,
                                 useReducedOrderIntegration=int(bool(reduced)))
    p0 = np.array([0.0, 0.0, 0.0])
    p1 = p0 + L * np.array([math.sin(angles[0]), -math.cos(angles[0]), 0.0])
    p2 = p1 + L * np.array([math.sin(angles[1]), -math.cos(angles[1]), 0.0])
    gravity = [0.0, -G, 0.0]
    b1 = GenerateBeamElementsAlongLine(mbs, p0.tolist(), p1.tolist(), elements, template,
                                       gravity=gravity, groundConstraintsStart=[1, 1, 0, 0])
    template2 = ObjectANCFCable2D(physicsMassPerLength=MASS / L, physicsBendingStiffness=EI,
                                  physicsAxialStiffness=EA,
                                  useReducedOrderIntegration=int(bool(reduced)))
    b2 = GenerateBeamElementsAlongLine(mbs, p1.tolist(), p2.tolist(), elements, template2,
                                       gravity=gravity)
    # revolute joint: equal positions of beam1's end node and beam2's start node
    na, nb = b1["nodes"][-1], b2["nodes"][0]
    for coordinate in (0, 1):
        ma = mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=na, coordinate=coordinate))
        mb = mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=nb, coordinate=coordinate))
        mbs.AddObject(CoordinateConstraint(markerNumbers=[ma, mb]))
    tip = b2["nodes"][-1]
    sensor = mbs.AddSensor(SensorNode(nodeNumber=tip, storeInternal=True, writeToFile=False,
                                      outputVariableType=exu.OutputVariableType.Position))
    start = mbs.AddSensor(SensorNode(nodeNumber=nb, storeInternal=True, writeToFile=False,
                                     outputVariableType=exu.OutputVariableType.CoordinatesTotal))
    mbs.Assemble()
    return SC, mbs, tip, sensor, start


def settings(steps, solver="ga", rho=0.9, sparse=False, interval=1e-3, t_end=T_END,
             newton_rtol=None, modified_newton=True):
    import exudyn as exu
    s = exu.SimulationSettings()
    s.timeIntegration.numberOfSteps = int(steps)
    s.timeIntegration.endTime = t_end
    s.timeIntegration.verboseMode = 0
    s.solution.file.write = False
    s.solution.sensors.writePeriod = interval
    s.show.computationTime = False
    s.show.statistics = False
    s.show.globalTimers = False
    s.parallel.numberOfThreads = 1
    s.linearSolver.solverType = exu.LinearSolverType.EigenSparse if sparse else \
        exu.LinearSolverType.EXUdense
    if solver == "ga":
        s.timeIntegration.generalizedAlpha.spectralRadius = rho
    elif solver == "trap2":
        s.timeIntegration.generalizedAlpha.useIndex2Constraints = True
        s.timeIntegration.generalizedAlpha.useNewmark = True
        s.timeIntegration.generalizedAlpha.newmarkBeta = 0.25
        s.timeIntegration.generalizedAlpha.newmarkGamma = 0.5
    else:
        raise ValueError(f"solver {solver!r} is not one of {SOLVERS}")
    if newton_rtol is not None:
        s.timeIntegration.newton.relativeTolerance = newton_rtol
    s.timeIntegration.newton.useModifiedNewton = modified_newton
    return s


def solver_type(solver):
    import exudyn as exu
    return {"ga": exu.DynamicSolverType.GeneralizedAlpha,
            "trap2": exu.DynamicSolverType.TrapezoidalIndex2}[solver]


def run(elements, steps, solver="ga", rho=0.9, reduced=False, sparse=False, interval=1e-3,
        t_end=T_END, newton_rtol=None, modified_newton=True):
    """Simulate; returns (times, tip xy (n x 2), seconds of SolveDynamic, seconds of
    building + assembling): CPU time of the calling thread, which does all the work
    with parallel.numberOfThreads = 1."""
    import exudyn as exu
    t0 = time.thread_time()
    SC, mbs, tip, sensor, _ = build(elements, reduced)
    s = settings(steps, solver, rho, sparse, interval, t_end, newton_rtol, modified_newton)
    t1 = time.thread_time()
    ok = exu.SolveDynamic(mbs, s, solverType=solver_type(solver))
    t2 = time.thread_time()
    if not ok:
        raise RuntimeError(f"Exudyn SolveDynamic failed ({elements} el, {steps} steps, {solver})")
    data = mbs.GetSensorStoredData(sensor)
    return data[:, 0], data[:, 1:3], t2 - t1, t1 - t0


def beam2_path(elements, steps, t_end, EI, EA, angles, interval=1e-3, newton_rtol=None):
    """Beam2's tip path and flexural displacement (trapezoidal rule, index 2: no numerical
    damping): (times, tip xy (n x 2), flexural displacement (n))."""
    import exudyn as exu
    SC, mbs, tip, sensor, start = build(elements, EI=EI, EA=EA, angles=angles)
    s = settings(steps, "trap2", interval=interval, t_end=t_end, newton_rtol=newton_rtol,
                 sparse=True)
    if not exu.SolveDynamic(mbs, s, solverType=solver_type("trap2")):
        raise RuntimeError(f"Exudyn SolveDynamic failed ({elements} el, {steps} steps)")
    data = mbs.GetSensorStoredData(sensor)
    first = mbs.GetSensorStoredData(start)  # t, x, y, x', y'
    slope = first[:, 3:5] / np.linalg.norm(first[:, 3:5], axis=1)[:, None]
    normal = np.column_stack([-slope[:, 1], slope[:, 0]])
    flex = np.sum(normal * (data[:, 1:3] - first[:, 1:3]), axis=1)
    return data[:, 0], data[:, 1:3], flex


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--elements", type=int, default=8)
    p.add_argument("--steps", type=int, default=2000)
    p.add_argument("--solver", choices=SOLVERS, default="ga")
    p.add_argument("--rho", type=float, default=0.9)
    p.add_argument("--reduced", action="store_true")
    p.add_argument("--sparse", action="store_true")
    a = p.parse_args()
    t, tip, wall, setup = run(a.elements, a.steps, a.solver, a.rho, a.reduced, a.sparse)
    print(f"{a.elements} el/beam, {a.steps} steps, {a.solver}: {wall:.3f} s solve, "
          f"{setup:.3f} s build; {len(t)} samples; tip at t = {t[-1]:g}: {tip[-1]}")


if __name__ == "__main__":
    main()
