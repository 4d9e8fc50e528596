"""Symmetric banded matrices in compiled code: LDL^T without pivoting.

Storage by rows: ``R[i, k]`` holds entry (i, i - k) of the lower triangle, k = 0 (the
diagonal) .. kb (the half bandwidth); entries with i - k < 0 are unused. Rows are
contiguous, so the factorisation (row by row) and both triangular solves run over
contiguous memory. No allocation: the caller passes the scratch.
"""
import math

from .compiled import jit


@jit
def ldl_factor(R, d, w, n):
    """In place: R holds the lower band of a symmetric matrix S and becomes the strictly
    lower part of the unit lower triangular L of S = L D L^T; d receives D; w is scratch
    of length kb + 1. No pivoting: returns False on a pivot that is zero (below 1e-13 of
    the diagonal entry it comes from) or not finite, True otherwise. Negative pivots
    (an indefinite S) are accepted."""
    kb = R.shape[1] - 1
    for i in range(n):
        k0 = max(0, i - kb)
        for j in range(k0, i):
            # L(i, j) = (S(i, j) - sum_{k < j} L(i, k) L(j, k) d_k) / d_j
            s = R[i, i - j]
            for k in range(max(k0, j - kb), j):
                s -= w[k - k0] * R[j, j - k]
            lij = s / d[j]
            R[i, i - j] = lij
            w[j - k0] = lij * d[j]
        s = R[i, 0]
        scale = abs(s)
        for k in range(k0, i):
            s -= w[k - k0] * R[i, i - k]
        if not (abs(s) > 1e-13 * scale and math.isfinite(s)):
            return False
        d[i] = s
    return True


@jit
def ldl_solve(R, d, b, n):
    """Solve L D L^T x = b in place (R, d from ldl_factor). Both substitutions are
    column-oriented: each solved unknown updates the others, so no chain of dependent
    multiply-adds runs along a row (the substitutions are latency-bound otherwise)."""
    kb = R.shape[1] - 1
    for i in range(n):  # L z = b
        zi = b[i]
        for k in range(1, min(kb, n - 1 - i) + 1):
            b[i + k] -= R[i + k, k] * zi
    for i in range(n):
        b[i] /= d[i]
    for i in range(n - 1, -1, -1):  # L^T x = z
        xi = b[i]
        for k in range(1, min(i, kb) + 1):
            b[i - k] -= R[i, k] * xi


@jit
def band_times(R, x, out, n):
    """out = S x for the symmetric S whose lower band R holds (not factorised)."""
    kb = R.shape[1] - 1
    for i in range(n):
        out[i] = R[i, 0] * x[i]
    for i in range(n):
        xi = x[i]
        s = out[i]
        for k in range(1, min(i, kb) + 1):
            c = R[i, k]
            s += c * x[i - k]
            out[i - k] += c * xi
        out[i] = s


@jit
def band_times_2(R, x, out, n):
    """out = (S (x) I_2) x for x, out interleaved in pairs (x0, y0, x1, y1, ...): the
    product with S applied to each coordinate direction (n: number of pairs)."""
    kb = R.shape[1] - 1
    for i in range(n):
        out[2 * i] = R[i, 0] * x[2 * i]
        out[2 * i + 1] = R[i, 0] * x[2 * i + 1]
    for i in range(n):
        xi, yi = x[2 * i], x[2 * i + 1]
        sx, sy = out[2 * i], out[2 * i + 1]
        for k in range(1, min(i, kb) + 1):
            c = R[i, k]
            j = 2 * (i - k)
            sx += c * x[j]
            sy += c * x[j + 1]
            out[j] += c * xi
            out[j + 1] += c * yi
        out[2 * i] = sx
        out[2 * i + 1] = sy
