"""Loop assembly at t = 0: the angles of a closed loop's free joints that make it close.

Placing the straight beams outward from the ground leaves every joint that closes a
loop with a gap between its two ends unless the given angles happen to close it.
Newton's method on the gaps, over the angles of the loop's ``free`` joints (torque,
spring and motion joints keep their given angles: they are what a user sets, such as
a crank angle), finds the assemblies: with more free angles than closure equations
each step is the least-norm one.

A loop closes in several assemblies (a four-bar's two branches, mirror images about
the line from the crank's tip to the rocker's pivot), and Newton from the given angles
may land on any of them, several turns away (four_bar with its crank at 2 rad and the
coupler given at 1 rad landed on the other branch, 18 and 22 turns from that branch's
angles). So the assemblies are all found, by Newton from the given angles and then by
deflation, and the one whose beams point nearest to where the given angles point them
wins: the smallest sum of squared differences of the beams' directions, each taken the
short way round. (Joint angles are relative: when a crank turns, the coupler's angle to
it turns back by as much on the same branch, so the nearest joint angles would switch
branches where the beams' directions do not.) Its angles are the ones within half a
turn of the given ones, so that the joint angles and the beams' chord angles start
continuous from the angle0 the scene gives.
"""
import math

import numpy as np

MAX_ITERATIONS = 50
TOLERANCE = 1e-12  # m: the gaps after solving, far below any beam's size
CLOSED = 1e-9  # m: gaps below this are an assembly
MAX_ASSEMBLIES = 4  # a four-bar has two
_STEP = 1e-7  # rad: central differences for the Jacobian of the gaps


def solve_angles(gaps, guess, directions):
    """Of the assemblies (the angles that make ``gaps(angles)`` vanish), the one with the
    beams' ``directions(angles)`` nearest to those of ``guess`` (the given values), its
    angles each within half a turn of its given value; or, where none closes the gaps,
    the nearest miss Newton reaches: the caller decides whether what remains of the
    gaps means the loop cannot close."""
    guess = np.array(guess, dtype=float)
    found = assemblies(gaps, guess)
    if not found:
        return newton(gaps, guess)
    given = directions(guess)
    return min(found, key=lambda a: float(np.sum(_short_way(directions(a) - given) ** 2)))


def assemblies(gaps, guess):
    """The distinct assemblies Newton finds from ``guess``, each as angles within half a
    turn of it: the first one, then others by deflation (Farrell, Birkisson & Funke
    2015): Newton on the gaps divided by their distance from the ones found, which
    pushes it off them, from the given angles or, where one of them is an assembly
    already, from them with one angle turned half a turn; until it finds no other (at
    most MAX_ASSEMBLIES)."""
    found = []
    while len(found) < MAX_ASSEMBLIES:
        def deflated(angles, found=tuple(found)):
            factor = 1.0
            for a in found:
                factor *= 1.0 + 1.0 / max(_turn_distance(angles, a), 1e-300)
            return gaps(angles) * factor
        start = next((s for s in _starts(guess)
                      if all(_turn_distance(s, a) > 1e-6 for a in found)), None)
        if start is None:
            break
        angles = newton(deflated, start)
        if not np.max(np.abs(gaps(angles)), initial=0.0) <= CLOSED:
            break
        found.append(guess + _short_way(angles - guess))
    return found


def _turn_distance(angles, other):
    """The squared distance of two sets of angles modulo full turns (zero on any copy of
    ``other``), sum (2 sin(difference / 2))^2."""
    return float(np.sum((2.0 * np.sin(0.5 * (angles - other))) ** 2))


def _starts(guess):
    """The given angles, then each of them turned half a turn."""
    yield guess
    for k in range(len(guess)):
        turned = guess.copy()
        turned[k] += math.pi
        yield turned


def _short_way(differences):
    """Angle differences taken the short way round, in [-pi, pi]."""
    return np.array([math.remainder(d, 2 * math.pi) for d in differences])


def newton(gaps, start):
    """Newton's method with least-norm steps on the gaps from ``start``: where it
    converges, or the nearest miss it settles at."""
    angles = np.array(start, dtype=float)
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
