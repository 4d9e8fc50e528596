"""The constant mass matrix (METHOD.md eq. 2) and its banded Cholesky solve.

Inside an element the displacement is linear between the two nodes, so per
element of mass m_e the node matrix is m_e/6 [[2, 1], [1, 2]] (consistent) or
m_e/2 on each node (lumped), the same in X and in Y. The free-free block is
factorised once, in banded form (the node order from topology keeps the band
narrow); every evaluation then costs two banded triangular solves.
"""
import numpy as np
import scipy.linalg
from numba import njit
from scipy.sparse import coo_matrix


def node_mass_matrix(beam_nodes, element_masses, n_nodes, lumped):
    """Sparse (n_nodes x n_nodes) mass matrix of one coordinate direction."""
    rows, cols, vals = [], [], []
    for nodes, me in zip(beam_nodes, element_masses):
        a, b = nodes[:-1], nodes[1:]
        if lumped:
            rows += [a, b]
            cols += [a, b]
            vals += [np.full(len(a), me / 2), np.full(len(a), me / 2)]
        else:
            rows += [a, b, a, b]
            cols += [a, b, b, a]
            vals += [np.full(len(a), me / 3), np.full(len(a), me / 3),
                     np.full(len(a), me / 6), np.full(len(a), me / 6)]
    return coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                      shape=(n_nodes, n_nodes)).tocsr()


def banded_cholesky(M_ff):
    """Upper banded Cholesky factor of a sparse SPD matrix, in LAPACK 'ab' storage."""
    coo = M_ff.tocoo()
    u = int(np.max(np.abs(coo.row - coo.col))) if coo.nnz else 0
    n = M_ff.shape[0]
    ab = np.zeros((u + 1, n))
    upper = coo.row <= coo.col
    ab[u + coo.row[upper] - coo.col[upper], coo.col[upper]] = coo.data[upper]
    return scipy.linalg.cholesky_banded(ab, lower=False)


@njit(cache=True, _nrt=False)
def solve_mass(ab, rhs, n):
    """Solve M x = rhs in place for the first n rows of rhs (n x 2), M = U^T U banded."""
    u = ab.shape[0] - 1
    for j in range(n):
        zx = rhs[j, 0]
        zy = rhs[j, 1]
        for i in range(max(0, j - u), j):
            cf = ab[u + i - j, j]
            zx -= cf * rhs[i, 0]
            zy -= cf * rhs[i, 1]
        d = ab[u, j]
        rhs[j, 0] = zx / d
        rhs[j, 1] = zy / d
    for i in range(n - 1, -1, -1):
        zx = rhs[i, 0]
        zy = rhs[i, 1]
        for j in range(i + 1, min(n, i + u + 1)):
            cf = ab[u + i - j, j]
            zx -= cf * rhs[j, 0]
            zy -= cf * rhs[j, 1]
        d = ab[u, i]
        rhs[i, 0] = zx / d
        rhs[i, 1] = zy / d
