"""The constant mass matrix (docs/method.md §2) and its banded Cholesky solve.

Every option is a node matrix M_n, the same in X and in Y (M = M_n (x) I2), so
the kinetic energy is invariant under rotations and M stays constant:

- ``consistent`` (the paper): the displacement is linear inside an element,
  m_e/6 [[2, 1], [1, 2]] per element;
- ``lumped``: m_e/2 on each node;
- ``hermite``: the displacement inside an element is the Hermite cubic through
  the nodal values and the stencil slopes (theta = D w, the same slopes the
  bending energy uses), M_n = G^T M_h G with G = [I; D] and M_h the cubic's
  consistent mass. Rigid motions stay exact (the stencils are exact for linear
  fields) and, with the five-point stencils, the mass no longer limits the
  frequencies to second order.

The free-free block is factorised once, in banded form (the node order from
topology keeps the band narrow); every evaluation then costs two banded
triangular solves.
"""
import numpy as np
import scipy.linalg
from scipy.sparse import coo_matrix

from .compiled import jit_inner


def hermite_beam_mass(mass, e, idx, coef):
    """Sparse node mass matrix of one beam for the ``hermite`` option: G^T M_h G with
    both factors sparse, so the work and memory are O(n) (the product of stencil and
    element bands is a band of a few dozen entries per node)."""
    n = idx.shape[0]
    rho_e = mass / (n - 1) / 420.0
    Me = rho_e * np.array([[156, 22 * e, 54, -13 * e], [22 * e, 4 * e * e, 13 * e, -3 * e * e],
                           [54, 13 * e, 156, -22 * e], [-13 * e, -3 * e * e, -22 * e, 4 * e * e]])
    # M_h: the 4x4 element matrices on the (w_k, theta_k, w_k+1, theta_k+1) dofs
    first = 2 * np.arange(n - 1)
    local = first[:, None] + np.arange(4)
    Mh = coo_matrix((np.broadcast_to(Me, (n - 1, 4, 4)).ravel(),
                     (np.repeat(local, 4, axis=1).ravel(), np.tile(local, (1, 4)).ravel())),
                    shape=(2 * n, 2 * n)).tocsr()
    # G = [I; D] interleaved: w_k = w_k, theta_k = sum_m coef[k, m] w[idx[k, m]]
    width = idx.shape[1]
    G = coo_matrix((np.concatenate([np.ones(n), coef.ravel()]),
                    (np.concatenate([2 * np.arange(n), np.repeat(2 * np.arange(n) + 1, width)]),
                     np.concatenate([np.arange(n), idx.ravel()]))), shape=(2 * n, n)).tocsr()
    return (G.T @ Mh @ G).tocoo()


def node_mass_matrix(beam_nodes, element_masses, n_nodes, kind, stencils=None, spacing=None):
    """Sparse (n_nodes x n_nodes) mass matrix of one coordinate direction."""
    rows, cols, vals = [], [], []
    for beam, (nodes, me) in enumerate(zip(beam_nodes, element_masses)):
        if kind == "hermite":
            Mb = hermite_beam_mass(me * (len(nodes) - 1), spacing[beam], *stencils[beam])
            nonzero = Mb.data != 0
            rows.append(nodes[Mb.row[nonzero]])
            cols.append(nodes[Mb.col[nonzero]])
            vals.append(Mb.data[nonzero])
            continue
        a, b = nodes[:-1], nodes[1:]
        if kind == "lumped":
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
    """Upper banded Cholesky factor U (M = U^T U) of a sparse SPD matrix, in LAPACK 'ab'
    storage, except that the diagonal row holds 1 / U_jj: the substitutions are
    latency-bound chains, and a multiply is several times quicker than a divide."""
    coo = M_ff.tocoo()
    u = int(np.max(np.abs(coo.row - coo.col))) if coo.nnz else 0
    n = M_ff.shape[0]
    ab = np.zeros((u + 1, n))
    upper = coo.row <= coo.col
    ab[u + coo.row[upper] - coo.col[upper], coo.col[upper]] = coo.data[upper]
    factor = scipy.linalg.cholesky_banded(ab, lower=False)
    factor[u] = 1.0 / factor[u]
    return factor


@jit_inner
def solve_mass(ab, rhs, n):
    """Solve M x = rhs in place for the first n rows of rhs (n x 2), M = U^T U banded
    (``ab`` from banded_cholesky, reciprocal diagonal). Column-oriented: each solved
    unknown updates the rows below (above) it, so the dependency chain per row is one
    multiply and one multiply-add whatever the bandwidth."""
    u = ab.shape[0] - 1
    for i in range(n):  # U^T z = rhs
        d = ab[u, i]
        zx = rhs[i, 0] * d
        zy = rhs[i, 1] * d
        rhs[i, 0] = zx
        rhs[i, 1] = zy
        for j in range(i + 1, min(n, i + u + 1)):
            cf = ab[u + i - j, j]
            rhs[j, 0] -= cf * zx
            rhs[j, 1] -= cf * zy
    for i in range(n - 1, -1, -1):  # U x = z
        d = ab[u, i]
        xx = rhs[i, 0] * d
        xy = rhs[i, 1] * d
        rhs[i, 0] = xx
        rhs[i, 1] = xy
        for j in range(max(0, i - u), i):
            cf = ab[u + j - i, i]
            rhs[j, 0] -= cf * xx
            rhs[j, 1] -= cf * xy
