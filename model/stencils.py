"""Slope stencils: the elastic slope theta_i at each node from the transverse
coordinates w_y of its neighbours (METHOD.md eqs. 3-5).

The paper fits a quadratic through three neighbouring nodes: the central
difference inside the beam, the one-sided three-point formula at the ends.
The kernels apply any stencil given as (node indices, coefficients) per node,
so higher-order stencils need no kernel change.
"""
import numpy as np


def slope_stencil(n, e):
    """(idx, coef), each (n, 3): theta_k = sum_m coef[k, m] * w_y[idx[k, m]] on a
    beam of n equally spaced nodes, spacing e."""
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
