"""Slow, obviously correct twin of :mod:`ctem._kernels.collapse` (same name, same arguments).

Every pass relaxes the colours of links one after the other over the whole window: in
even passes E0, S0, SE0, SW0, E1, S1, SE1, SW1, (E, S, SE, SW wrap), in odd passes the
same with E and S, SE and SW swapped. A too-steep link moves ``fraction * excess`` from
its higher to its lower end: ``GENTLE_FRACTION`` in the first ``GENTLE_PASSES`` passes,
``RELAX_FRACTION`` after. A colour's links share no pixel (checked), so all of them are
relaxed at once with NumPy fancy indexing from the same heights.
"""

import numpy as np

from ctem._kernels.collapse import DIRECTIONS, GENTLE_FRACTION, GENTLE_PASSES, RELAX_FRACTION
from ctem._kernels.stamp import WIN_COL0, WIN_HEIGHT, WIN_N, WIN_ROW0, WIN_WIDTH


def _colours(h, w, di, dj, periodic_rows, periodic_cols):
    """The colours 0, 1, 2 (wrap) of the links ``(i, j) -> (i + di, j + dj)`` in the window:
    a list of three (origin index arrays, target index arrays)."""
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
    k, size, periodic = (j, w, periodic_cols) if di == 0 else (i, h, periodic_rows)
    colour = k % 2
    if periodic and size % 2 == 1:
        colour = np.where(k == size - 1, 2, colour)
    out = []
    for c in range(3):
        sel = ok & (colour == c)
        a, b = (i[sel], j[sel]), (i2[sel], j2[sel])
        ends = np.concatenate([a[0] * w + a[1], b[0] * w + b[1]])
        assert np.unique(ends).size == ends.size, "links of one colour share a pixel"
        out.append((a, b))
    return out


def collapse_window(elevation_m, ejecta_thickness_m, spec, pixel_size_m, critical_tangent, tolerance_m,
                    max_num_iter, work):
    """Colour after colour, full relaxation of each too-steep link, pass after pass."""
    n, h, w = spec[WIN_N], spec[WIN_HEIGHT], spec[WIN_WIDTH]
    rows = (spec[WIN_ROW0] + np.arange(h)) % n
    cols = (spec[WIN_COL0] + np.arange(w)) % n
    z = elevation_m[np.ix_(rows, cols)].copy()
    z_start = z.copy()
    colours = {}  # (direction, colour) -> (origins, targets, limit)
    for d, (di, dj) in enumerate(DIRECTIONS):
        limit_m = critical_tangent * pixel_size_m * (1.0 if di == 0 or dj == 0 else np.sqrt(2.0))
        for c, (a, b) in enumerate(_colours(h, w, di, dj, h == n, w == n)):
            colours[d, c] = (a, b, limit_m)
    num_iter = 0
    while num_iter < max_num_iter:
        moved = False
        fraction = GENTLE_FRACTION if num_iter < GENTLE_PASSES else RELAX_FRACTION
        directions = (0, 1, 2, 3) if num_iter % 2 == 0 else (1, 0, 3, 2)
        for a, b, limit_m in (colours[d, c] for c in range(3) for d in directions):
            za, zb = z[a], z[b]
            diff = zb - za
            excess = np.abs(diff) - limit_m
            steep = excess > tolerance_m
            q = np.where(steep, fraction * excess, 0.0)
            q = np.where(diff > 0.0, q, -q)
            z[a] = za + q
            z[b] = zb - q
            moved |= bool(steep.any())
        if not moved:
            break
        num_iter += 1
    changed = z != z_start
    sub_el = elevation_m[np.ix_(rows, cols)]
    sub_ej = ejecta_thickness_m[np.ix_(rows, cols)]
    sub_ej[changed] = np.maximum(sub_ej[changed] + (z[changed] - z_start[changed]), 0.0)
    sub_el[changed] = z[changed]
    elevation_m[np.ix_(rows, cols)] = sub_el
    ejecta_thickness_m[np.ix_(rows, cols)] = sub_ej
    return num_iter
