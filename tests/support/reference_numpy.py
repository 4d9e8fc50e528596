"""A plain numpy evaluation of one beam's elastic energy, written directly from
docs/method.md §4-§6 (chord frame, w_x and w_y, finite-difference slopes, linear beam stiffness
K assembled from bar and Hermite elements), to cross-check the compiled kernels.
Deliberately naive: dense matrices, no reuse."""
import numpy as np


def slopes(w, e, kind, root_slope=None):
    n = len(w)
    th = np.empty(n)
    if kind == "five_point" and n >= 5:
        th[2:-2] = (w[:-4] - 8 * w[1:-3] + 8 * w[3:-1] - w[4:]) / (12 * e)
        th[0] = (-25 * w[0] + 48 * w[1] - 36 * w[2] + 16 * w[3] - 3 * w[4]) / (12 * e)
        th[1] = (-3 * w[0] - 10 * w[1] + 18 * w[2] - 6 * w[3] + w[4]) / (12 * e)
        th[-1] = (25 * w[-1] - 48 * w[-2] + 36 * w[-3] - 16 * w[-4] + 3 * w[-5]) / (12 * e)
        th[-2] = (3 * w[-1] + 10 * w[-2] - 18 * w[-3] + 6 * w[-4] - w[-5]) / (12 * e)
    else:
        th[1:-1] = (w[2:] - w[:-2]) / (2 * e)
        th[0] = (-3 * w[0] + 4 * w[1] - w[2]) / (2 * e)
        th[-1] = (w[-3] - 4 * w[-2] + 3 * w[-1]) / (2 * e)
    if root_slope is not None:
        th[0] = root_slope
    return th


def stiffness(n, e, EA, EI):
    """K on u = (w_x,1, w_y,1, theta_1, ..., w_x,n, w_y,n, theta_n)."""
    K = np.zeros((3 * n, 3 * n))
    bar = EA / e * np.array([[1, -1], [-1, 1]])
    herm = EI / e ** 3 * np.array([[12, 6 * e, -12, 6 * e],
                                   [6 * e, 4 * e * e, -6 * e, 2 * e * e],
                                   [-12, -6 * e, 12, -6 * e],
                                   [6 * e, 2 * e * e, -6 * e, 4 * e * e]])
    for k in range(n - 1):
        ax = [3 * k, 3 * (k + 1)]
        K[np.ix_(ax, ax)] += bar
        bd = [3 * k + 1, 3 * k + 2, 3 * (k + 1) + 1, 3 * (k + 1) + 2]
        K[np.ix_(bd, bd)] += herm
    return K


def beam_energy(p, L, EA, EI, axial="stretch", bending="five_point", hub_angle=None):
    """Elastic energy of a beam with node positions p (n x 2, start to end).
    bending: the slope stencils ("paper": three points, "five_point").
    hub_angle: clamped start, tangent direction of the hub (absolute angle)."""
    n = len(p)
    e = L / (n - 1)
    d = p[-1] - p[0]
    phi = np.arctan2(d[1], d[0])
    R = np.array([[np.cos(phi), np.sin(phi)], [-np.sin(phi), np.cos(phi)]])  # Rot(-phi)
    local = (p - p[0]) @ R.T
    wx = local[:, 0] - e * np.arange(n)
    wy = local[:, 1]
    root = None if hub_angle is None else np.angle(np.exp(1j * (hub_angle - phi)))
    th = slopes(wy, e, bending, root)
    u = np.column_stack([wx, wy, th]).ravel()
    if axial == "chord":
        return 0.5 * u @ stiffness(n, e, EA, EI) @ u
    u_bend = np.column_stack([np.zeros(n), wy, th]).ravel()
    bending = 0.5 * u_bend @ stiffness(n, e, EA, EI) @ u_bend
    lengths = np.linalg.norm(np.diff(p, axis=0), axis=1)
    return bending + np.sum(EA / (2 * e) * (lengths - e) ** 2)
