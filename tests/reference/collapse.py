"""Slow, obviously correct twin of :mod:`ctem._kernels.collapse` (same name, same arguments)."""

import numpy as np

from ctem._kernels.collapse import LINK_WEIGHT
from ctem._kernels.stamp import WIN_COL0, WIN_HEIGHT, WIN_N, WIN_ROW0, WIN_WIDTH


def _pairs(h, w, di, dj, periodic_rows, periodic_cols):
    """Index arrays (a, b) of all links (i, j) -> (i + di, j + dj) inside the window."""
    i, j = np.indices((h, w))
    i2, j2 = i + di, j + dj
    ok = np.ones((h, w), bool)
    if periodic_rows:
        i2 %= h
    else:
        ok &= (i2 >= 0) & (i2 < h)
    if periodic_cols:
        j2 %= w
    else:
        ok &= (j2 >= 0) & (j2 < w)
    return (i[ok], j[ok]), (i2[ok], j2[ok])


def collapse_window(elevation_m, ejecta_thickness_m, spec, pixel_size_m, critical_tangent, tolerance_m,
                    max_num_iter, work):
    """Link-by-link excess transfer with ``np.add.at``, pass after pass."""
    n, h, w = spec[WIN_N], spec[WIN_HEIGHT], spec[WIN_WIDTH]
    rows = (spec[WIN_ROW0] + np.arange(h)) % n
    cols = (spec[WIN_COL0] + np.arange(w)) % n
    z = elevation_m[np.ix_(rows, cols)].copy()
    z_start = z.copy()
    links = [(_pairs(h, w, di, dj, h == n, w == n), length)
             for (di, dj), length in (((0, 1), 1.0), ((1, 0), 1.0), ((1, 1), np.sqrt(2)), ((1, -1), np.sqrt(2)))]
    num_iter = 0
    while num_iter < max_num_iter:
        dz = np.zeros_like(z)
        moved = False
        for (a, b), length in links:
            diff = z[b] - z[a]
            excess = np.abs(diff) - critical_tangent * pixel_size_m * length
            steep = excess > tolerance_m
            if steep.any():
                moved = True
                q = 0.5 * LINK_WEIGHT * excess[steep] * np.sign(diff[steep])
                np.add.at(dz, (a[0][steep], a[1][steep]), q)
                np.add.at(dz, (b[0][steep], b[1][steep]), -q)
        if not moved:
            break
        num_iter += 1
        z += dz
    total = z - z_start
    changed = total != 0
    sub_el = elevation_m[np.ix_(rows, cols)]
    sub_el[changed] = z[changed]
    elevation_m[np.ix_(rows, cols)] = sub_el
    sub_ej = ejecta_thickness_m[np.ix_(rows, cols)]
    sub_ej[changed] = np.maximum(sub_ej[changed] + total[changed], 0.0)
    ejecta_thickness_m[np.ix_(rows, cols)] = sub_ej
    return num_iter
