"""Compiled slope collapse to the angle of repose on a crater window (link colouring).

Slopes are measured between each pixel and its 8 neighbours: along the 4 faces (distance
``dx``) and the 4 diagonals (distance ``sqrt(2) dx``), so the steepest of the 8
directional slopes is within ``cos(22.5 deg) = 0.92`` of the gradient magnitude for any
plane (the v1.1 ``crater_slope_collapse`` combined one-sided differences, ctem-as-coded
2.6). A link whose height difference ``|dz|`` over distance ``L`` exceeds ``t_c L``
(``t_c`` the critical tangent, 0.7 as coded) by more than ``tolerance_m`` is relaxed
fully: the volume ``(|dz| - t_c L) / 2`` per unit pixel area moves from the higher to the
lower pixel, which leaves the link at exactly the critical slope. Each transfer is added
to one cell and subtracted from another, so volume is conserved to rounding; the ejecta
cover changes by the same amounts as the elevation, floored at 0.

Order (Gauss-Seidel over colours of links). The links of one direction (E ``(0, 1)``, S
``(1, 0)``, SE ``(1, 1)``, SW ``(1, -1)``, from their origin pixel) fall into colours by
the parity of the origin's index along the axis that separates them (the column for E,
the row for the others): the links of one colour share no pixel, so they are relaxed all
at once from the same heights and the order inside a colour does not matter. On a
periodic axis of odd length the wrap-around links (origin index ``size - 1``) form a
third colour. A pass relaxes the colours in the order E0, S0, SE0, SW0, E1, S1, SE1, SW1,
(E, S, SE, SW wrap) in even passes, with E and S, SE and SW swapped in odd passes (see
:func:`pass_direction`), each from the heights left by the one before. The first
:data:`GENTLE_PASSES` = 8 passes move only :data:`GENTLE_FRACTION` = 1/16 of each excess
(the former Jacobi step), later ones :data:`RELAX_FRACTION` = 1/2 (:func:`pass_fraction`).
Passes repeat until no link of a pass was too steep, or ``max_num_iter`` passes have been
made. Twin: ``tests/reference/collapse.py``.

Why this scheme. The former Jacobi scheme moved ``1/16`` of every excess per
pass (``w = 1/8`` per link so that no pixel is over-drawn): its passes grow like ``D^2``
and its cost like ``D^4``. Relaxing each link fully within a colour cannot over-draw a
pixel (one link per pixel per colour). Fresh bowls of the crater form on a 1 m/px plane
(wall slope 0.76), measured in one process on this machine (2 shared cores): D = 32, 64,
128, 200 px: 79, 265, 1005, 2280 passes and 0.36, 2.8, 35, 199 ms before; 9, 24, 71, 152
passes and 0.09, 0.41, 3.5, 16 ms now (4x to 12x); the end states differ by at most
1.3e-6 px (the tolerance is 1e-6 px), volume is kept to 2e-11 m^3, and a bowl centred on
a pixel centre stays symmetric under ``x -> -x``, ``y -> -y`` and ``x <-> y`` to 1e-6 px.
Evidence for the choices: with full relaxation from the first pass in one fixed order
(E0, E1, S0, S1, ...) white noise of 0.5 px (2 px) collapsed with mean x slopes 4.6 %
(22 %) below the y ones, the Jacobi scheme 0.1 % (0.8 %); the interleaved, alternating
order and the 8 gentle passes bring that to 0.8 % (1 %) at the cost of a few passes (D =
200: 144 -> 152). Reversing the whole order from pass to pass doubles the passes. On
walls steeper than any fresh crater's (slope 1.0) the order leaves a trace: 0.02-0.04 px
from the Jacobi end state and of asymmetry, 2-4 % of the largest change; a 100 m step
ends with rows equal to 1e-5 of the step (row-parity colours of the diagonals). The
tests (``tests/ctem/test_degradation.py``) hold these bounds.

Implementation. A link is too steep only if its height difference changed since it was
last relaxed, and within a pass a move can spread by at most one pixel per colour, 6
pixels along each axis over the 8 colours of a closed window (E0, E1, SE0, SE1, SW0, SW1
each shift along x by 1; S0, S1, SE0..SW1 along y): so after the first pass (the whole
window) a pass visits only the box of the pixels that moved in the pass before, grown by
:data:`BOX_GROWTH_PX` = 6 pixels, and gives the same numbers, bit for bit, as a pass over
the whole window. Each colour is relaxed row by row in branch-free loops over contiguous
row views with unsigned indices (vectorised; :func:`_relax_run`, :func:`_relax_east`).
Windows that span a whole periodic axis take the scalar :func:`_collapse_periodic` (whole
window each pass, wrap-around colours). The grid is untouched until the end, when each
changed cell takes its new height and its ejecta cover the change (:func:`_write_back`).
A closed window is first scanned for a too-steep link straight on the grid
(:func:`_any_steep`, the test of the first pass): with none, nothing can move and the
kernel returns at once, without copying the window (most small craters: their
pixel-scale walls are below the critical slope).
"""

import numpy as np

from ctem._kernels.stamp import copy_window_in, window_fields, wrap
from ctem._numba import jit

#: Fraction of a too-steep link's excess height moved from its higher to its lower end (full relaxation).
RELAX_FRACTION = 0.5
#: Fraction moved in the first :data:`GENTLE_PASSES` passes (the former Jacobi step, ``w / 2 = 1/16``).
GENTLE_FRACTION = 0.0625
#: Passes made with :data:`GENTLE_FRACTION` before full relaxation (isotropy on rough ground, module notes).
GENTLE_PASSES = 8
#: Pixels by which the box of the moved pixels grows from one pass to the next (see the module notes).
BOX_GROWTH_PX = 6
#: Link directions ``(d_row, d_col)`` in the order of a pass: E, S, SE, SW.
DIRECTIONS = ((0, 1), (1, 0), (1, 1), (1, -1))


@jit
def pass_fraction(num_iter):
    """Fraction of each excess moved in pass `num_iter` (0-based): :data:`GENTLE_FRACTION`
    for the first :data:`GENTLE_PASSES` passes, then :data:`RELAX_FRACTION`."""
    return GENTLE_FRACTION if num_iter < GENTLE_PASSES else RELAX_FRACTION


@jit
def pass_direction(num_iter, k):
    """The `k`-th direction (index into :data:`DIRECTIONS`) of pass `num_iter`: E, S, SE, SW
    in even passes, S, E, SW, SE in odd ones."""
    return k ^ (num_iter & 1)


@jit
def _relax_run(za, zb, ca, cb, count, limit_m, tolerance_m, fraction):
    """Relax the links ``za[ca + t] -> zb[cb + t]``, ``0 <= t < count`` (no pixel shared).

    A link with ``excess = |zb - za| - limit_m > tolerance_m`` moves ``fraction *
    excess`` [m] from its higher to its lower end. Returns the first and last `t` of a
    too-steep link (``first > last`` when none).
    """
    first = count
    last = -1
    for t in range(count):
        ja = np.uint64(ca + t)
        jb = np.uint64(cb + t)
        a = za[ja]
        b = zb[jb]
        diff = b - a
        excess = abs(diff) - limit_m
        steep = excess > tolerance_m
        q = fraction * excess if steep else 0.0
        q = q if diff > 0.0 else -q
        za[ja] = a + q
        zb[jb] = b - q
        first = min(first, t if steep else count)
        last = max(last, t if steep else -1)
    return first, last


@jit
def _relax_east(row, c0, c_hi, limit_m, tolerance_m, fraction):
    """Relax the E links ``row[j] -> row[j + 1]``, ``j = c0, c0 + 2, ...``, ``j + 1 <= c_hi``.

    Returns the first and last column of a pixel moved (``first > last`` when none).
    """
    count = (c_hi - c0 + 1) // 2
    first = count
    last = -1
    for t in range(count):
        ja = np.uint64(c0 + 2 * t)
        jb = np.uint64(c0 + 2 * t + 1)
        a = row[ja]
        b = row[jb]
        diff = b - a
        excess = abs(diff) - limit_m
        steep = excess > tolerance_m
        q = fraction * excess if steep else 0.0
        q = q if diff > 0.0 else -q
        row[ja] = a + q
        row[jb] = b - q
        first = min(first, t if steep else count)
        last = max(last, t if steep else -1)
    return c0 + 2 * first, c0 + 2 * last + 1


@jit
def _relax_colour(z, direction, parity, r_lo, r_hi, c_lo, c_hi, limit_m, tolerance_m, fraction, box):
    """Relax one colour of links with both ends in the box ``[r_lo, r_hi] x [c_lo, c_hi]``.

    `direction` indexes :data:`DIRECTIONS`; `parity` is that of the origin's column (E)
    or row (S, SE, SW). ``box`` (row_lo, row_hi, col_lo, col_hi) grows to hold every
    pixel of a too-steep link.
    """
    if direction == 0:
        c0 = c_lo + ((parity - c_lo) & 1)
        for i in range(r_lo, r_hi + 1):
            first, last = _relax_east(z[i], c0, c_hi, limit_m, tolerance_m, fraction)
            if first <= last:
                box[0] = min(box[0], i)
                box[1] = max(box[1], i)
                box[2] = min(box[2], first)
                box[3] = max(box[3], last)
        return
    # origin column range and the target's column shift
    shift = 0 if direction == 1 else (1 if direction == 2 else -1)
    ca = c_lo + 1 if shift < 0 else c_lo
    count = c_hi - c_lo + 1 - abs(shift)
    for i in range(r_lo + ((parity - r_lo) & 1), r_hi, 2):
        first, last = _relax_run(z[i], z[i + 1], ca, ca + shift, count, limit_m, tolerance_m, fraction)
        if first <= last:
            box[0] = min(box[0], i)
            box[1] = max(box[1], i + 1)
            box[2] = min(box[2], ca + first + min(shift, 0))
            box[3] = max(box[3], ca + last + max(shift, 0))


@jit
def _collapse_closed(z, height, width, limit_face, limit_diag, tolerance_m, max_num_iter):
    """The passes on a window with no periodic axis: the whole window, then the box of the
    pixels moved in the pass before grown by :data:`BOX_GROWTH_PX`."""
    box = np.empty(4, np.int64)
    r_lo, r_hi, c_lo, c_hi = 0, height - 1, 0, width - 1
    num_iter = 0
    while num_iter < max_num_iter:
        box[0], box[1], box[2], box[3] = height, -1, width, -1
        fraction = pass_fraction(num_iter)
        for parity in range(2):
            for k in range(4):
                direction = pass_direction(num_iter, k)
                limit_m = limit_face if direction < 2 else limit_diag
                _relax_colour(z, direction, parity, r_lo, r_hi, c_lo, c_hi, limit_m, tolerance_m, fraction, box)
        if box[1] < 0:
            break
        num_iter += 1
        r_lo, r_hi = max(box[0] - BOX_GROWTH_PX, 0), min(box[1] + BOX_GROWTH_PX, height - 1)
        c_lo, c_hi = max(box[2] - BOX_GROWTH_PX, 0), min(box[3] + BOX_GROWTH_PX, width - 1)
    return num_iter


@jit
def _colour_of(k, size, periodic):
    """Colour (0, 1, or 2 for a wrap-around link on an odd periodic axis) of a link whose
    origin has index `k` along its colour axis of `size` cells."""
    if periodic and size % 2 == 1 and k == size - 1:
        return 2
    return k & 1


@jit
def _collapse_periodic(z, height, width, periodic_rows, periodic_cols, limit_face, limit_diag, tolerance_m,
                       max_num_iter):
    """The passes on a window that spans a whole periodic axis (scalar, whole window each pass)."""
    num_iter = 0
    while num_iter < max_num_iter:
        moved = False
        fraction = pass_fraction(num_iter)
        for colour in range(3):
            for k in range(4):
                direction = pass_direction(num_iter, k)
                di = 0 if direction == 0 else 1
                dj = 1 if direction == 0 else (0 if direction == 1 else (1 if direction == 2 else -1))
                limit_m = limit_face if direction < 2 else limit_diag
                for i in range(height):
                    a = i + di
                    if a >= height:
                        if not periodic_rows:
                            continue
                        a -= height
                    for j in range(width):
                        b = j + dj
                        if b < 0 or b >= width:
                            if not periodic_cols:
                                continue
                            b %= width
                        if direction == 0:
                            c = _colour_of(j, width, periodic_cols)
                        else:
                            c = _colour_of(i, height, periodic_rows)
                        if c != colour:
                            continue
                        diff = z[a, b] - z[i, j]
                        excess = abs(diff) - limit_m
                        if excess > tolerance_m:
                            q = fraction * excess
                            q = q if diff > 0.0 else -q
                            z[i, j] += q
                            z[a, b] -= q
                            moved = True
        if not moved:
            break
        num_iter += 1
    return num_iter


@jit
def _any_steep(elevation_m, row0, col0, height, width, n, limit_face, limit_diag, tolerance_m):
    """Whether any link of a closed window (E, S, SE, SW of each cell, both ends inside) is too
    steep, read straight from the grid; when none is, a pass moves nothing."""
    for i in range(height):
        row = wrap(row0 + i, n)
        row_below = wrap(row0 + i + 1, n)
        below = i + 1 < height
        for j in range(width):
            col = col0 + j
            col = col - n if col >= n else col
            z = elevation_m[row, col]
            if j + 1 < width:
                right = col + 1 if col + 1 < n else 0
                if abs(elevation_m[row, right] - z) - limit_face > tolerance_m:
                    return True
                if below and abs(elevation_m[row_below, right] - z) - limit_diag > tolerance_m:
                    return True
            if below:
                if abs(elevation_m[row_below, col] - z) - limit_face > tolerance_m:
                    return True
                if j > 0:
                    left = col - 1 if col > 0 else n - 1
                    if abs(elevation_m[row_below, left] - z) - limit_diag > tolerance_m:
                        return True
    return False


@jit
def _write_back(elevation_m, ejecta_thickness_m, z, row0, col0, height, width, n):
    """Give each changed window cell its new height; its ejecta cover changes as much, floored at 0."""
    for i in range(height):
        row = wrap(row0 + i, n)
        for j in range(width):
            col = col0 + j
            if col >= n:
                col -= n
            old = elevation_m[row, col]
            if z[i, j] != old:
                ejecta_thickness_m[row, col] = max(ejecta_thickness_m[row, col] + (z[i, j] - old), 0.0)
                elevation_m[row, col] = z[i, j]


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
        Scratch (``work[0]`` holds the window's heights).

    Returns
    -------
    num_iter : int
        Passes that found a too-steep link (0: nothing was too steep; ``max_num_iter``:
        stopped by the bound, slopes may still exceed the critical one).
    """
    n, row0, col0, height, width = window_fields(spec)
    periodic_rows = height == n
    periodic_cols = width == n
    limit_face = critical_tangent * pixel_size_m
    limit_diag = critical_tangent * pixel_size_m * np.sqrt(2.0)
    if not (periodic_rows or periodic_cols) and not _any_steep(elevation_m, row0, col0, height, width, n,
                                                                limit_face, limit_diag, tolerance_m):
        return 0  # the first pass would move nothing (most small craters): skip the set-up
    z = work[0]
    copy_window_in(z, elevation_m, row0, col0, height, width, n)
    if periodic_rows or periodic_cols:
        num_iter = _collapse_periodic(z, height, width, periodic_rows, periodic_cols, limit_face, limit_diag,
                                      tolerance_m, max_num_iter)
    else:
        num_iter = _collapse_closed(z, height, width, limit_face, limit_diag, tolerance_m, max_num_iter)
    if num_iter > 0:
        _write_back(elevation_m, ejecta_thickness_m, z, row0, col0, height, width, n)
    return num_iter
