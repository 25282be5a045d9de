"""Compiled slope collapse to the angle of repose on a crater window (flux form).

Slopes are measured between each pixel and its 8 neighbours: along the 4 faces (distance
``dx``) and the 4 diagonals (distance ``sqrt(2) dx``), so the steepest of the 8
directional slopes is within ``cos(22.5 deg) = 0.92`` of the gradient magnitude for any
plane (the v1.1 ``crater_slope_collapse`` combined one-sided differences, ctem-as-coded
2.6). Where a height difference ``|dz|`` over distance ``L`` exceeds ``t_c L``
(``t_c`` the critical tangent, 0.7 as coded), a volume ``w (|dz| - t_c L) / 2`` per unit
pixel area moves from the higher to the lower pixel, with ``w = 1/8`` (each pixel has 8
such links, so no pixel can be over-drawn). All transfers of a pass are computed from
the same heights (Jacobi) and then applied; every transfer is added to one cell and
subtracted from another, so volume is conserved to rounding. Passes repeat until no
excess exceeds ``tolerance_m`` or ``max_num_iter`` passes have been made. The ejecta
cover changes by the same amounts, floored at 0. Twin: ``tests/reference/collapse.py``.
"""

import numpy as np

from ctem._kernels.stamp import WIN_COL0, WIN_HEIGHT, WIN_N, WIN_ROW0, WIN_WIDTH
from ctem._numba import jit

#: Fraction of a link's excess moved per pass (1 / number of links per pixel).
LINK_WEIGHT = 0.125


@jit
def _neighbour(i, di, size, periodic):
    """Index ``i + di`` inside a window axis of `size` cells, or -1 when outside."""
    k = i + di
    if k < 0 or k >= size:
        if not periodic:
            return -1
        k %= size
    return k


@jit
def collapse_window(elevation_m, ejecta_thickness_m, spec, pixel_size_m, critical_tangent, tolerance_m,
                    max_num_iter, work):
    """Relax slopes steeper than `critical_tangent` inside a window; modifies the grids in place.

    Parameters
    ----------
    elevation_m, ejecta_thickness_m : ndarray (n, n) float64
        Elevation and ejecta cover [m], modified in place inside the window.
    spec : ndarray (WIN_SIZE,) int64
        The window (:func:`ctem._kernels.stamp.window_spec`).
    pixel_size_m : float
        Pixel side [m].
    critical_tangent : float
        Tangent of the angle of repose [dimensionless].
    tolerance_m : float
        A link counts as too steep when its excess height exceeds this [m].
    max_num_iter : int
        Upper bound on the number of passes.
    work : ndarray (3, >= height, >= width) float64
        Scratch.

    Returns
    -------
    num_iter : int
        Passes that moved material (0: nothing was too steep; ``max_num_iter``:
        stopped by the bound, slopes may still exceed the critical one).
    """
    n = spec[WIN_N]
    row0 = spec[WIN_ROW0]
    col0 = spec[WIN_COL0]
    height = spec[WIN_HEIGHT]
    width = spec[WIN_WIDTH]
    periodic_rows = height == n
    periodic_cols = width == n
    z = work[0]
    dz = work[1]
    total = work[2]
    for i in range(height):
        row = (row0 + i) % n
        for j in range(width):
            z[i, j] = elevation_m[row, (col0 + j) % n]
    total[:height, :width] = 0.0
    limit_face = critical_tangent * pixel_size_m
    limit_diag = critical_tangent * pixel_size_m * np.sqrt(2.0)
    half_w = 0.5 * LINK_WEIGHT
    num_iter = 0
    # Links whose two ends did not move in the last pass keep their slope, so each pass
    # only visits the links touching the bounding box of the cells moved in the pass
    # before (exactly the same result as visiting the whole window).
    i_lo, i_hi, j_lo, j_hi = 0, height - 1, 0, width - 1
    while num_iter < max_num_iter:
        if periodic_rows:
            a_lo, a_hi = 0, height - 1
        else:
            a_lo, a_hi = max(i_lo - 1, 0), min(i_hi, height - 1)
        if periodic_cols:
            b_lo, b_hi = 0, width - 1
        else:
            b_lo, b_hi = max(j_lo - 1, 0), min(j_hi + 1, width - 1)
        i_lo, i_hi, j_lo, j_hi = height, -1, width, -1
        if periodic_rows or periodic_cols:
            dz[:height, :width] = 0.0
        else:  # every cell a link from the visited origins can reach
            for i in range(a_lo, min(a_hi + 2, height)):
                for j in range(max(b_lo - 1, 0), min(b_hi + 2, width)):
                    dz[i, j] = 0.0
        for i in range(a_lo, a_hi + 1):
            for j in range(b_lo, b_hi + 1):
                zij = z[i, j]
                for d in range(4):
                    # E (0, 1), S (1, 0), SE (1, 1), SW (1, -1)
                    di = 0 if d == 0 else 1
                    dj = 1 if d == 0 else (0 if d == 1 else (1 if d == 2 else -1))
                    a = _neighbour(i, di, height, periodic_rows)
                    b = _neighbour(j, dj, width, periodic_cols)
                    if a < 0 or b < 0:
                        continue
                    diff = z[a, b] - zij
                    excess = abs(diff) - (limit_face if d < 2 else limit_diag)
                    if excess > tolerance_m:
                        q = half_w * excess
                        if diff > 0.0:
                            dz[a, b] -= q
                            dz[i, j] += q
                        else:
                            dz[a, b] += q
                            dz[i, j] -= q
                        i_lo = min(i_lo, i)
                        i_hi = max(i_hi, a)
                        j_lo = min(j_lo, min(j, b))
                        j_hi = max(j_hi, max(j, b))
        if i_hi < 0:
            break
        num_iter += 1
        if periodic_rows or periodic_cols:
            i_lo, i_hi, j_lo, j_hi = 0, height - 1, 0, width - 1
        for i in range(i_lo, i_hi + 1):
            for j in range(j_lo, j_hi + 1):
                z[i, j] += dz[i, j]
                total[i, j] += dz[i, j]
    for i in range(height):
        row = (row0 + i) % n
        for j in range(width):
            if total[i, j] != 0.0:
                col = (col0 + j) % n
                elevation_m[row, col] = z[i, j]
                ejecta_thickness_m[row, col] = max(ejecta_thickness_m[row, col] + total[i, j], 0.0)
    return num_iter
