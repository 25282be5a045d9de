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

Implementation (same numbers, bit for bit, as visiting every link of the window in
row-major order of its origin pixel, E, S, SE, SW, and scattering each transfer into
both ends). A link whose two ends did not move in a pass keeps its height difference,
and a link with an end outside the box of the pixels moved in the pass before, grown
by one pixel, has no end that moved: so after the first pass (the whole window) a pass
visits only that box, and links leaving it count as 0. On a box at least
:data:`ROWS_MIN_WIDTH` wide a pass goes row by row (:func:`_rows_pass`): the transfers
of the row's E, S, SE and SW links are computed once each, in vectorised loops, into
rows of scratch, then every pixel of the row sums its 8 transfers in the scatter's
order (:func:`_pixel_change`) and is updated at once (the row below still holds the
old heights: the pass stays Jacobi). Narrower boxes take the scalar scatter
(:func:`_scatter_pass`); windows that span a whole periodic axis or have fewer than 7
rows (the row passes keep 7 rows of transfers in ``work[1]``), and tolerances of 1e-300
m or less (where a steep link's transfer could round to 0), the plain loop
(:func:`_collapse_scatter`). The kernels' column indices are unsigned where a loop
must vectorise (no negative-index wrap-around compiled in).
"""

import numpy as np

from ctem._kernels.stamp import WIN_COL0, WIN_HEIGHT, WIN_N, WIN_ROW0, WIN_WIDTH, copy_window_in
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
def _transfer(z_origin, z_target, limit_m, tolerance_m, half_w):
    """Signed transfer to the origin of one link and whether the link is too steep.

    ``diff = z_target - z_origin``; when ``|diff| - limit_m > tolerance_m`` the origin
    gains ``half_w * (|diff| - limit_m)`` if ``diff > 0`` (loses it otherwise) and the
    target the opposite [m]; else 0.
    """
    diff = z_target - z_origin
    excess = abs(diff) - limit_m
    steep = excess > tolerance_m
    q = half_w * excess if steep else 0.0
    return (q if diff > 0.0 else -q), steep


@jit
def _link_row(z, i_origin, i_target, shift, links, k, c_lo, count, limit_m, tolerance_m, half_w):
    """``links[k, c_lo + t]`` = signed transfer of the link from ``z[i_origin, c_lo + t]`` to
    ``z[i_target, c_lo + t + shift]``, ``0 <= t < count``.

    Column indices are unsigned, so that no negative-index wrap-around is compiled in
    and the loop vectorises.
    """
    for t in range(count):
        j = np.uint64(c_lo + t)
        jt = np.uint64(c_lo + t + shift)
        links[k, j] = _transfer(z[i_origin, j], z[i_target, jt], limit_m, tolerance_m, half_w)[0]


@jit
def _pixel_change(a, p_s, b, e, c_e, c_s, c_se, c_sw):
    """Change of one pixel from its 8 signed link transfers, and whether one is not 0.

    The order is that of a row-major scatter over link origins (E, S, SE, SW each): the
    links from ``(i-1, j-1)`` (``a``), ``(i-1, j)``, ``(i-1, j+1)`` (``b``), ``(i, j-1)``
    (``e``), then its own four.
    """
    d = (((((((0.0 - a) - p_s) - b) - e) + c_e) + c_s) + c_se) + c_sw
    moved = ((a != 0.0) | (p_s != 0.0) | (b != 0.0) | (e != 0.0) | (c_e != 0.0) | (c_s != 0.0) | (c_se != 0.0)
             | (c_sw != 0.0))
    return d, moved


@jit
def _apply_pixel(z, total, links, i, j, prev, cur, a, b, e):
    """Apply the change of pixel ``(i, j)`` given its in-row/above transfers; returns whether it moved."""
    d, moved = _pixel_change(a, links[prev, j], b, e, links[6, j], links[cur, j], links[cur + 1, j],
                             links[cur + 2, j])
    z[i, j] += d
    total[i, j] += d
    return moved


@jit
def _row_change(z, total, links, i, prev, cur, c_lo, c_hi):
    """Apply the changes of pixels ``c_lo..c_hi`` of row ``i``; returns the first and last moved column.

    ``links[prev + 0..2]``: S, SE, SW transfers of the row above; ``links[cur + 0..2]``
    and ``links[6]``: S, SE, SW and E transfers of this row. Transfers from outside the
    box are 0. ``first > last`` when none moved.
    """
    first = c_hi + 1
    last = -1
    if c_lo == c_hi:
        if _apply_pixel(z, total, links, i, c_lo, prev, cur, 0.0, 0.0, 0.0):
            return c_lo, c_lo
        return first, last
    if _apply_pixel(z, total, links, i, c_lo, prev, cur, 0.0, links[prev + 2, c_lo + 1], 0.0):
        first = c_lo
        last = c_lo
    lo_moved = c_hi + 1
    hi_moved = -1
    for t in range(1, c_hi - c_lo):
        j = np.uint64(c_lo + t)
        jl = np.uint64(c_lo + t - 1)
        jr = np.uint64(c_lo + t + 1)
        d, moved = _pixel_change(links[prev + 1, jl], links[prev, j], links[prev + 2, jr], links[6, jl], links[6, j],
                                 links[cur, j], links[cur + 1, j], links[cur + 2, j])
        z[i, j] += d
        total[i, j] += d
        lo_moved = min(lo_moved, c_lo + t if moved else c_hi + 1)
        hi_moved = max(hi_moved, c_lo + t if moved else -1)
    first = min(first, lo_moved)
    last = max(last, hi_moved)
    if _apply_pixel(z, total, links, i, c_hi, prev, cur, links[prev + 1, c_hi - 1], 0.0, links[6, c_hi - 1]):
        first = min(first, c_hi)
        last = c_hi
    return first, last


@jit
def _rows_pass(z, total, links, r_lo, r_hi, c_lo, c_hi, limit_face, limit_diag, tolerance_m, half_w):
    """One pass over the box ``[r_lo, r_hi] x [c_lo, c_hi]`` of a closed window, row by row.

    ``links`` (>= 7 rows of >= width) holds the signed transfers of the links of the
    current row (S, SE, SW in rows ``cur..cur+2``, E in row 6) and of the row above (S,
    SE, SW in rows ``prev..prev+2``); rows 0-2 and 3-5 alternate. Each link is computed
    once (vectorised). A row is updated in place as soon as all its links are known (the
    rows below still see the old heights, so the pass is Jacobi). Links leaving the box
    are not steep (module notes) and count as 0. Returns the box of the moved pixels
    ``(row_lo, row_hi, col_lo, col_hi)``, ``row_hi < 0`` when none moved.
    """
    m_rlo, m_rhi, m_clo, m_chi = r_hi + 1, -1, c_hi + 1, -1
    count = c_hi - c_lo + 1
    above = 3 * ((r_lo + 1) & 1)
    for k in range(above, above + 3):
        for j in range(c_lo, c_hi + 1):
            links[k, j] = 0.0
    for i in range(r_lo, r_hi + 1):
        cur = 3 * (i & 1)
        prev = 3 - cur
        _link_row(z, i, i, 1, links, 6, c_lo, count - 1, limit_face, tolerance_m, half_w)
        links[6, c_hi] = 0.0
        if i < r_hi:
            _link_row(z, i, i + 1, 0, links, cur, c_lo, count, limit_face, tolerance_m, half_w)
            _link_row(z, i, i + 1, 1, links, cur + 1, c_lo, count - 1, limit_diag, tolerance_m, half_w)
            _link_row(z, i, i + 1, -1, links, cur + 2, c_lo + 1, count - 1, limit_diag, tolerance_m, half_w)
            links[cur + 1, c_hi] = 0.0
            links[cur + 2, c_lo] = 0.0
        else:
            for k in range(cur, cur + 3):
                for j in range(c_lo, c_hi + 1):
                    links[k, j] = 0.0
        first, last = _row_change(z, total, links, i, prev, cur, c_lo, c_hi)
        if first <= last:
            m_rlo = min(m_rlo, i)
            m_rhi = i
            m_clo = min(m_clo, first)
            m_chi = max(m_chi, last)
    return m_rlo, m_rhi, m_clo, m_chi


@jit
def _scatter_link(z, dz, i, j, a, b, limit_m, tolerance_m, half_w):
    """Scatter the transfer of the link ``(i, j) -> (a, b)`` into `dz`; returns whether it is too steep."""
    diff = z[a, b] - z[i, j]
    excess = abs(diff) - limit_m
    if excess > tolerance_m:
        q = half_w * excess
        if diff > 0.0:
            dz[a, b] -= q
            dz[i, j] += q
        else:
            dz[a, b] += q
            dz[i, j] -= q
        return True
    return False


@jit
def _scatter_pass(z, dz, total, r_lo, r_hi, c_lo, c_hi, limit_face, limit_diag, tolerance_m, half_w):
    """:func:`_rows_pass` as a scalar scatter over link origins (cheaper on narrow boxes).

    Same links, same order of the sums, same result bit for bit.
    """
    for i in range(r_lo, r_hi + 1):
        for j in range(c_lo, c_hi + 1):
            dz[i, j] = 0.0
    m_rlo, m_rhi, m_clo, m_chi = r_hi + 1, -1, c_hi + 1, -1
    for i in range(r_lo, r_hi + 1):
        below = i < r_hi
        for j in range(c_lo, c_hi + 1):
            right = j < c_hi
            steep_e = right and _scatter_link(z, dz, i, j, i, j + 1, limit_face, tolerance_m, half_w)
            steep_s = below and _scatter_link(z, dz, i, j, i + 1, j, limit_face, tolerance_m, half_w)
            steep_se = below and right and _scatter_link(z, dz, i, j, i + 1, j + 1, limit_diag, tolerance_m, half_w)
            steep_sw = below and j > c_lo and _scatter_link(z, dz, i, j, i + 1, j - 1, limit_diag, tolerance_m,
                                                            half_w)
            if steep_e or steep_s or steep_se or steep_sw:
                m_rlo = min(m_rlo, i)
                m_rhi = max(m_rhi, i + 1 if (steep_s or steep_se or steep_sw) else i)
                m_clo = min(m_clo, j - 1 if steep_sw else j)
                m_chi = max(m_chi, j + 1 if (steep_e or steep_se) else j)
    for i in range(m_rlo, m_rhi + 1):
        for j in range(m_clo, m_chi + 1):
            z[i, j] += dz[i, j]
            total[i, j] += dz[i, j]
    return m_rlo, m_rhi, m_clo, m_chi


#: Box width from which a pass is computed row by row (vectorised) rather than by a scatter.
ROWS_MIN_WIDTH = 16


@jit
def _collapse_closed(z, dz, total, height, width, limit_face, limit_diag, tolerance_m, max_num_iter):
    """The passes on a closed window (``height >= 7``): the whole window, then the box of
    the pixels moved in the pass before grown by one pixel. Needs ``tolerance_m >
    1e-300``, so that a link is too steep exactly when its transfer is not 0."""
    half_w = 0.5 * LINK_WEIGHT
    num_iter = 0
    r_lo, r_hi, c_lo, c_hi = 0, height - 1, 0, width - 1
    while num_iter < max_num_iter:
        if c_hi - c_lo + 1 >= ROWS_MIN_WIDTH:
            m_rlo, m_rhi, m_clo, m_chi = _rows_pass(z, total, dz, r_lo, r_hi, c_lo, c_hi, limit_face, limit_diag,
                                                    tolerance_m, half_w)
        else:
            m_rlo, m_rhi, m_clo, m_chi = _scatter_pass(z, dz, total, r_lo, r_hi, c_lo, c_hi, limit_face,
                                                       limit_diag, tolerance_m, half_w)
        if m_rhi < 0:
            break
        num_iter += 1
        r_lo, r_hi = max(m_rlo - 1, 0), min(m_rhi + 1, height - 1)
        c_lo, c_hi = max(m_clo - 1, 0), min(m_chi + 1, width - 1)
    return num_iter


@jit
def _write_back(elevation_m, ejecta_thickness_m, z, total, row0, col0, height, width, n):
    """Copy the changed window cells back; the ejecta cover changes by ``total``, floored at 0."""
    for i in range(height):
        row = (row0 + i) % n
        for j in range(width):
            t = total[i, j]
            if t != 0.0:
                col = col0 + j
                if col >= n:
                    col -= n
                elevation_m[row, col] = z[i, j]
                ejecta_thickness_m[row, col] = max(ejecta_thickness_m[row, col] + t, 0.0)


@jit
def _collapse_scatter(z, dz, total, height, width, periodic_rows, periodic_cols, limit_face, limit_diag,
                      tolerance_m, max_num_iter):
    """The passes as a row-major scatter over link origins (any window, periodic or not)."""
    half_w = 0.5 * LINK_WEIGHT
    num_iter = 0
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
    return num_iter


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
    copy_window_in(z, elevation_m, row0, col0, height, width, n)
    total[:height, :width] = 0.0
    limit_face = critical_tangent * pixel_size_m
    limit_diag = critical_tangent * pixel_size_m * np.sqrt(2.0)
    if periodic_rows or periodic_cols or height < 7 or not tolerance_m > 1e-300:
        num_iter = _collapse_scatter(z, dz, total, height, width, periodic_rows, periodic_cols, limit_face,
                                     limit_diag, tolerance_m, max_num_iter)
    else:
        num_iter = _collapse_closed(z, dz, total, height, width, limit_face, limit_diag, tolerance_m,
                                    max_num_iter)
    if num_iter > 0:
        _write_back(elevation_m, ejecta_thickness_m, z, total, row0, col0, height, width, n)
    return num_iter
