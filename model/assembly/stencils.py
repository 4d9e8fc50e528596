"""Slope stencils: the elastic slope theta_i at each node from the transverse
coordinates w_y of the beam's nodes (docs/method.md §5).

``paper``: a quadratic through three neighbouring nodes (the central difference
inside the beam, the one-sided three-point formula at the ends), second order.
``five_point``: fourth-order five-point differences (central inside, one-sided
near the ends) on beams of at least five nodes; a shorter beam keeps the
paper's stencils. The kernels apply any stencil given as (node indices,
coefficients) per node, so a stencil needs no kernel change.

The same stencils applied to the node positions give the tangent vectors
d = sum_m c_m p_m: every measure's end tangents (joint angles, flexural outputs),
and under ``corotational`` the tangents of every node, on which it bends each
element in its own chord frame; it takes the five-point stencils.

``exact`` (turning angles between element chords) needs no slopes for its energy:
it keeps the paper's three-point stencil, whose neighbourhood (a node and its two
neighbours) is the one its energy couples, for its end tangents (second order), and
the Hermite mass takes its slopes from the five-point stencils (:func:`mass_slopes`).
"""
import numpy as np

# one-sided fourth-order first derivatives at the first two nodes (times 12 e)
_FIRST = np.array([-25.0, 48.0, -36.0, 16.0, -3.0])
_SECOND = np.array([-3.0, -10.0, 18.0, -6.0, 1.0])
_CENTRAL = np.array([1.0, -8.0, 0.0, 8.0, -1.0])


#: the stencil of each bending measure's slopes and tangents
MEASURE_STENCIL = {"paper": "paper", "five_point": "five_point", "exact": "paper",
                   "corotational": "five_point"}


def measure_stencil(bending):
    """The stencil a bending measure takes its slopes and tangents from."""
    return MEASURE_STENCIL[bending]


def mass_slopes(bending):
    """The stencil whose slopes the Hermite mass matrix uses under a bending measure."""
    return "paper" if bending == "paper" else "five_point"


def slope_stencil(n, e, kind="paper"):
    """(idx, coef), each (n, width): theta_k = sum_m coef[k, m] * w_y[idx[k, m]] on a
    beam of n equally spaced nodes, spacing e."""
    if kind == "five_point" and n >= 5:
        idx = np.zeros((n, 5), dtype=np.int64)
        coef = np.zeros((n, 5))
        for k in range(2, n - 2):
            idx[k] = np.arange(k - 2, k + 3)
            coef[k] = _CENTRAL / (12 * e)
        idx[0] = idx[1] = np.arange(5)
        coef[0], coef[1] = _FIRST / (12 * e), _SECOND / (12 * e)
        idx[n - 1] = idx[n - 2] = np.arange(n - 5, n)
        coef[n - 1], coef[n - 2] = -_FIRST[::-1] / (12 * e), -_SECOND[::-1] / (12 * e)
        return idx, coef
    idx = np.zeros((n, 3), dtype=np.int64)
    coef = np.zeros((n, 3))
    for k in range(1, n - 1):
        idx[k] = (k - 1, k, k + 1)
        coef[k] = (-0.5 / e, 0.0, 0.5 / e)
    idx[0] = (0, 1, 2)
    coef[0] = (-1.5 / e, 2.0 / e, -0.5 / e)
    idx[n - 1] = (n - 3, n - 2, n - 1)
    coef[n - 1] = (0.5 / e, -2.0 / e, 1.5 / e)
    return idx, coef

