"""Loop assembly at t = 0: the angles of a closed loop's free joints that make it close.

Placing the straight beams outward from the ground leaves every joint that closes a
loop with a gap between its two ends unless the given angles happen to close it.
Newton's method on the gaps, over the angles of the loop's ``free`` joints (torque,
spring and motion joints keep their given angles: they are what a user sets, such as
a crank angle), starting from the given angles, finds the assembly nearest to them:
with more free angles than closure equations each step is the least-norm one, so the
given values pick the assembly branch.
"""
import numpy as np

MAX_ITERATIONS = 50
TOLERANCE = 1e-12  # m: the gaps after solving, far below any beam's size
_STEP = 1e-7  # rad: central differences for the Jacobian of the gaps


def solve_angles(gaps, guess):
    """The angles (guess: the starting values) that make ``gaps(angles)`` vanish, or
    the nearest miss Newton reaches: the caller decides whether what remains of the
    gaps means the loop cannot close."""
    angles = np.array(guess, dtype=float)
    residual = gaps(angles)
    for _ in range(MAX_ITERATIONS):
        if np.max(np.abs(residual)) < TOLERANCE:
            break
        jacobian = np.empty((len(residual), len(angles)))
        for k in range(len(angles)):
            h = np.zeros(len(angles))
            h[k] = _STEP
            jacobian[:, k] = (gaps(angles + h) - gaps(angles - h)) / (2 * _STEP)
        step = np.linalg.lstsq(jacobian, -residual, rcond=None)[0]
        # halve the step until the gaps shrink: beyond its reach (a crank too long)
        # the loop then settles at its nearest miss instead of wandering
        for _ in range(30):
            trial = gaps(angles + step)
            if np.linalg.norm(trial) < np.linalg.norm(residual):
                break
            step = step / 2
        else:
            break
        angles, residual = angles + step, trial
    return angles
