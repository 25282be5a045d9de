"""Compiled crater-form kernels: the pre-impact mean plane and the crater form.

Kernel rules (docs/architecture.md): only ndarrays, records and scalars as arguments, outputs
modified in place, only the wrapped window of pixels a crater affects is visited, no
grid is allocated, no random numbers. The pure-NumPy twins with the same names are in
``tests/reference/stamp.py``.

Geometry. The crater centre ``(x_m, y_m)`` is at the fractional pixel
``(row_c, col_c) = (y_m, x_m) / pixel_size_m``. Its *centre pixel* is the nearest pixel,
``(floor(row_c + 1/2), floor(col_c + 1/2))``. Distances are from the fractional centre
to pixel centres, minimum image (periodic).

Periodic accumulation. Inside the *near zone* (the crater interior and the rim-blending
zone, ``r <= blend_factor * R``) each pixel is treated once, at its minimum-image
offset; the caller guarantees ``2 * blend_factor * R <= n * pixel_size_m``. The
exterior rim uplift ``h (R/r)^rimdrop`` is an additive field: when its reach exceeds
half the grid the contributions of every periodic image of the crater within the reach
are summed (each pixel receives the uplift of all the copies of the crater that reach
it), after the near zone has been formed, so the result does not depend on visiting
order.
"""

from collections import namedtuple

import numpy as np

from ctem._kernels.form_runs import ROW_RUNS_MIN_WIDTH, blend_run, bowl_run, mixed_run, raise_tags, rim_run
from ctem._numba import jit

#: The record of one crater's form, the ``form`` argument of :func:`form_crater` (all SI);
#: an array of them, one per impact, is what the impact loop reads. Its fields:
#:
#: - ``radius_m``: final rim radius R [m]
#: - ``depth_m``: bowl depth d, rim crest to parabola vertex [m]
#: - ``rim_height_m``: rim height h above the pre-impact plane [m]
#: - ``floor_m``: flat-floor elevation relative to the plane [m] (-inf: no floor)
#: - ``rim_drop``: exterior rim power-law index [dimensionless]
#: - ``blend_factor``: outer radius of the rim-blending zone in units of R [dimensionless]
#: - ``reach_m``: outer radius of the exterior rim uplift [m]
#: - ``plane_z0_m``, ``plane_dzdx``, ``plane_dzdy``: the pre-impact mean plane (height at
#:   the centre [m], slopes [dimensionless]; set per impact by the loop, :func:`mean_plane`)
#: - ``blend_exponent``: exponent p of the rim-blending weight ``w^p`` [dimensionless]
FORM_DTYPE = np.dtype([("radius_m", np.float64), ("depth_m", np.float64), ("rim_height_m", np.float64),
                       ("floor_m", np.float64), ("rim_drop", np.float64), ("blend_factor", np.float64),
                       ("reach_m", np.float64), ("plane_z0_m", np.float64), ("plane_dzdx", np.float64),
                       ("plane_dzdy", np.float64), ("blend_exponent", np.float64)])


@jit(inline="always")
def wrap(i, n):
    """``i mod n`` for an integer index `i` and a grid size ``n > 0``: in ``[0, n)``, as Python's ``%``.

    The kernels' periodic indices go through here, except where an index is known to
    overshoot on one side only (``col - n if col >= n``, a column counter reset at ``n``).
    Almost all lie in ``[-n, 2n)`` (a window row or column next to the grid), where one
    comparison and one addition give the answer; ``%`` on a 64-bit integer is a division,
    about 6 ns against 1.3 ns measured apart on a 2-core AMD EPYC (Zen 1), and a small
    crater needs some 60 of them. Further out, ``%`` itself. The same integers, so the same bits.
    """
    if i >= n:
        i -= n
        if i >= n:
            i %= n
    elif i < 0:
        i += n
        if i < 0:
            i %= n
    return i


@jit
def offset_range(center_px, reach_px, n):
    """Integer offsets ``k`` from ``floor(center_px)`` that a footprint of radius ``reach_px`` covers.

    Returns ``(all_lo, all_hi, near_lo, near_hi)``: the offsets with
    ``|k - frac| <= reach_px`` (``frac = center_px - floor(center_px)``), and the subset
    whose offset is the minimum image, ``-n/2 <= k - frac < n/2`` (each row at most once).
    """
    frac = center_px - np.floor(center_px)
    all_lo = int(np.ceil(frac - reach_px))
    all_hi = int(np.floor(frac + reach_px))
    near_lo = max(all_lo, int(np.ceil(frac - 0.5 * n)))
    near_hi = min(all_hi, int(np.ceil(frac + 0.5 * n)) - 1)
    return all_lo, all_hi, near_lo, near_hi


@jit
def mean_plane(elevation_m, pixel_size_m, x_m, y_m, radius_m):
    """Least-squares plane of the pre-impact surface inside the crater radius.

    Fits ``z = z0_m + dcol*pixel_size_m*dzdx + drow*pixel_size_m*dzdy`` by least squares
    to the pixels whose minimum-image distance from ``(x_m, y_m)`` is at most
    ``radius_m``; ``(drow, dcol)`` are integer offsets from the centre pixel (the
    nearest pixel). This is the v1.1 ``crater_averages`` (mean elevation and mean slopes
    inside R, ctem-as-coded 1.3 step 7), with a least-squares fit instead of mean forward
    differences, so that the plane of an exactly planar surface is recovered exactly.

    Parameters
    ----------
    elevation_m : ndarray (n, n) float64
        Elevation [m]; not modified.
    pixel_size_m : float
        Pixel side [m].
    x_m, y_m : float
        Crater centre [m].
    radius_m : float
        Crater radius [m]; the caller guarantees ``2 * radius_m <= n * pixel_size_m``.

    Returns
    -------
    z0_m : float
        Plane elevation at the centre pixel [m].
    dzdx, dzdy : float
        Slopes along +x (columns) and +y (rows) [dimensionless].

    Notes
    -----
    With fewer than 3 pixels inside ``radius_m``, or pixels on one line (degenerate
    normal equations), the slopes are 0 and ``z0_m`` is the mean of those pixels; with
    no pixel inside, ``z0_m`` is the elevation of the centre pixel.
    """
    n = elevation_m.shape[0]
    row_c = y_m / pixel_size_m
    col_c = x_m / pixel_size_m
    row_f = np.floor(row_c)
    col_f = np.floor(col_c)
    drow0 = int(np.floor(row_c + 0.5) - row_f)  # offset of the centre pixel from floor()
    dcol0 = int(np.floor(col_c + 0.5) - col_f)
    reach_px = radius_m / pixel_size_m
    _, _, r_lo, r_hi = offset_range(row_c, reach_px, n)
    _, _, c_lo, c_hi = offset_range(col_c, reach_px, n)
    r2_max = reach_px * reach_px
    s1 = 0.0
    sx = 0.0
    sy = 0.0
    sxx = 0.0
    syy = 0.0
    sxy = 0.0
    sz = 0.0
    szx = 0.0
    szy = 0.0
    for k in range(r_lo, r_hi + 1):
        dy = k - (row_c - row_f)
        row = wrap(int(row_f + k), n)
        py = float(k - drow0)
        for l in range(c_lo, c_hi + 1):
            dx = l - (col_c - col_f)
            if dx * dx + dy * dy > r2_max:
                continue
            z = elevation_m[row, wrap(int(col_f + l), n)]
            px = float(l - dcol0)
            s1 += 1.0
            sx += px
            sy += py
            sxx += px * px
            syy += py * py
            sxy += px * py
            sz += z
            szx += z * px
            szy += z * py
    if s1 == 0.0:
        return elevation_m[wrap(int(row_f + drow0), n), wrap(int(col_f + dcol0), n)], 0.0, 0.0
    det = s1 * (sxx * syy - sxy * sxy) - sx * (sx * syy - sxy * sy) + sy * (sx * sxy - sxx * sy)
    if s1 < 3.0 or abs(det) <= 1e-9 * s1 * s1 * s1:
        return sz / s1, 0.0, 0.0
    # Cramer's rule for [[s1 sx sy][sx sxx sxy][sy sxy syy]] (a, b, c) = (sz, szx, szy)
    det_a = sz * (sxx * syy - sxy * sxy) - sx * (szx * syy - sxy * szy) + sy * (szx * sxy - sxx * szy)
    det_b = s1 * (szx * syy - szy * sxy) - sz * (sx * syy - sxy * sy) + sy * (sx * szy - szx * sy)
    det_c = s1 * (sxx * szy - sxy * szx) - sx * (sx * szy - szx * sy) + sz * (sx * sxy - sxx * sy)
    return det_a / det, det_b / det / pixel_size_m, det_c / det / pixel_size_m


@jit(inline="always")
def _inside(l, frac, dy2, r2_limit, strict):
    """Whether offset ``l`` of a row at ``dy2`` lies inside the disk ``r^2 < r2_limit`` (``<=`` if not strict)."""
    dx = l - frac
    r2 = dx * dx + dy2
    return r2 < r2_limit if strict else r2 <= r2_limit


@jit
def row_run(dy2, r2_limit, frac, lo, hi, strict):
    """The offsets ``l`` in ``[lo, hi]`` of one row inside a disk, as a run ``(a, b)`` (``a > b``: none).

    Inside means ``(l - frac)^2 + dy2 < r2_limit`` (``<=`` when not `strict`), the very
    test a per-pixel loop would make: the ends come from a square root and are then moved
    until that test holds at both and fails just outside (the set is an interval, the
    disk being convex), so a run holds exactly the pixels the per-pixel test accepts.
    """
    half = np.sqrt(max(r2_limit - dy2, 0.0))
    a = max(lo, int(np.ceil(frac - half)))
    b = min(hi, int(np.floor(frac + half)))
    while a <= b and not _inside(a, frac, dy2, r2_limit, strict):
        a += 1
    while a - 1 >= lo and _inside(a - 1, frac, dy2, r2_limit, strict):
        a -= 1
    while b >= a and not _inside(b, frac, dy2, r2_limit, strict):
        b -= 1
    while b + 1 <= hi and _inside(b + 1, frac, dy2, r2_limit, strict):
        b += 1
    return a, b


#: The crater's constants that the steps of :func:`form_crater` read (built once per crater),
#: lengths in pixels unless named ``_m``: grid size ``n``; grid column of offset 0; column of
#: the centre within its pixel; offset of the centre pixel's column; ``reach^2``, ``R^2``,
#: ``1/R^2``, ``(blend R)^2`` [px^2]; rim height [m]; half the rim power-law index; the
#: plane's rise per column [m]; bowl depth and floor [m]; ``blend R`` and ``(blend - 1) R``;
#: the blending exponent ``p``.
_Form = namedtuple("_Form", ["n", "col_base", "col_fr", "dcol0", "r2_reach", "r2_crater", "inv_r2_crater",
                             "r2_blend", "rim_height_m", "half_drop", "plane_step_m", "depth_m", "floor_m",
                             "blend_px", "blend_width_px", "blend_exponent"])


@jit(inline="always")
def _short_row(c, erow, jrow, tid_row, tb_row, half_px, dy2, plane_row_m, c_lo, c_hi):
    """A row narrower than :data:`ROW_RUNS_MIN_WIDTH`: the columns of the reach disk plus one
    each side, each pixel tested (:func:`mixed_run`); returns the pixels changed."""
    a, b = disk_columns(half_px, c.col_fr, c_lo, c_hi)
    col = wrap(c.col_base + a, c.n)
    num_updates = 0
    while a <= b:  # at most two pieces: up to the last grid column, then from column 0
        m = min(b - a + 1, c.n - col)
        num_updates += mixed_run(erow, jrow, tid_row, tb_row, col, m, a, c.col_fr, dy2, c.r2_reach, c.r2_crater,
                                 c.inv_r2_crater, c.r2_blend, c.rim_height_m, c.half_drop, plane_row_m,
                                 c.plane_step_m, c.dcol0, c.depth_m, c.floor_m, c.blend_px, c.blend_width_px,
                                 c.blend_exponent)
        a += m
        col = 0
    return num_updates


@jit(inline="always")
def _form_run(c, erow, jrow, tid_row, tb_row, uplift_m, a, b, kind, dy2, plane_row_m):
    """Form the offsets ``[a, b]`` of a row, all of one ``kind`` (0 exterior, 1 blending,
    2 interior), in at most two pieces (up to the last grid column, then from column 0)."""
    col = wrap(c.col_base + a, c.n)
    while a <= b:
        m = min(b - a + 1, c.n - col)
        if kind == 2:
            bowl_run(erow, jrow, col, m, a, c.col_fr, dy2, c.inv_r2_crater, plane_row_m, c.plane_step_m, c.dcol0,
                     c.depth_m, c.rim_height_m, c.floor_m)
        else:
            if kind == 1:
                blend_run(erow, uplift_m, col, m, a, c.col_fr, dy2, c.r2_crater, c.rim_height_m, c.half_drop,
                          plane_row_m, c.plane_step_m, c.dcol0, c.blend_px, c.blend_width_px, c.blend_exponent)
            else:
                rim_run(erow, uplift_m, col, m, a, c.col_fr, dy2, c.r2_crater, c.rim_height_m, c.half_drop)
            raise_tags(tid_row, tb_row, uplift_m, col, m)
        a += m
        col = 0


@jit(inline="always")
def _row_runs(c, erow, jrow, tid_row, tb_row, uplift_m, dy2, plane_row_m, c_lo, c_hi):
    """A wide row of the near pass, cut into runs by kind (:func:`row_run`): exterior,
    blending, interior, blending, exterior, left to right; returns the pixels changed."""
    reach_a, reach_b = row_run(dy2, c.r2_reach, c.col_fr, c_lo, c_hi, False)
    blend_a, blend_b = row_run(dy2, c.r2_blend, c.col_fr, reach_a, reach_b, True)
    bowl_a, bowl_b = row_run(dy2, c.r2_crater, c.col_fr, blend_a, blend_b, True)
    if blend_a > blend_b:  # the row misses the blending disk: one exterior run
        blend_a, blend_b = reach_b + 1, reach_b
    if bowl_a > bowl_b:  # the row misses the crater: one blending run
        bowl_a, bowl_b = blend_b + 1, blend_b
    num_updates = 0
    for part in range(5):
        if part == 0:
            a, b, kind = reach_a, blend_a - 1, 0
        elif part == 1:
            a, b, kind = blend_a, bowl_a - 1, 1
        elif part == 2:
            a, b, kind = bowl_a, bowl_b, 2
        elif part == 3:
            a, b, kind = bowl_b + 1, blend_b, 1
        else:
            a, b, kind = blend_b + 1, reach_b, 0
        if a <= b:
            num_updates += b - a + 1
            _form_run(c, erow, jrow, tid_row, tb_row, uplift_m, a, b, kind, dy2, plane_row_m)
    return num_updates


@jit(inline="always")
def _far_row(c, erow, tid_row, tb_row, uplift_m, dy2, b_lo, b_hi, near_lo, near_hi, near_row):
    """Rim uplift of the further periodic images of the crater on one row: the offsets of
    the reach disk in ``[b_lo, b_hi]`` outside the near columns ``[near_lo, near_hi]`` if
    the near pass did this row (``near_row``), all of them otherwise; returns the pixels changed."""
    reach_a, reach_b = row_run(dy2, c.r2_reach, c.col_fr, b_lo, b_hi, False)
    num_updates = 0
    for part in range(2 if near_row else 1):
        if not near_row:
            a, b = reach_a, reach_b
        elif part == 0:
            a, b = reach_a, min(reach_b, near_lo - 1)
        else:
            a, b = max(reach_a, near_hi + 1), reach_b
        if a > b:
            continue
        num_updates += b - a + 1
        col = wrap(c.col_base + a, c.n)
        while a <= b:
            m = min(b - a + 1, c.n - col)
            rim_run(erow, uplift_m, col, m, a, c.col_fr, dy2, c.r2_crater, c.rim_height_m, c.half_drop)
            raise_tags(tid_row, tb_row, uplift_m, col, m)
            a += m
            col = 0
    return num_updates


@jit
def form_crater(elevation_m, ejecta_thickness_m, tag_id, tag_baseline_m, pixel_size_m, x_m, y_m, form):
    """Form one crater: bowl, flat floor and exterior rim relative to the mean plane.

    Modifies ``elevation_m``, ``ejecta_thickness_m`` and ``tag_baseline_m`` in place
    (ctem-as-coded 2.3, v1.1 ``crater_form_interior`` / ``crater_form_exterior``):

    * interior, ``r < R``: the elevation is *replaced* by ``plane + interior_height_m``;
      the ejecta cover changes by the same amount, floored at 0;
    * exterior, ``R <= r <= reach``: the rim uplift ``dz = h (R/r)^rimdrop`` is added; for
      ``r < blend*R`` the old terrain is first pulled toward the plane by
      ``(plane - z_old) ((blend R - r)/((blend - 1) R))^p`` (``p = form.blend_exponent``:
      2 in v1.1, 20 in the 2024 code, our default; fully at the rim crest, not at
      all at ``blend*R``); ``dz`` is also added to ``tag_baseline_m[row, col, k]`` for
      every layer with ``tag_id[row, col, k] != 0`` (older craters' reference planes ride
      up on the new rim).

    Parameters
    ----------
    elevation_m, ejecta_thickness_m : ndarray (n, n) float64
        Modified in place [m].
    tag_id : ndarray (n, n, L) int32
        Crater ids per layer, 0 = empty; not modified.
    tag_baseline_m : ndarray (n, n, L) float32
        Reference planes of tagged craters [m]; modified in place.
    pixel_size_m, x_m, y_m : float
        Pixel side and crater centre [m].
    form : FORM_DTYPE record
        Crater parameters (:data:`FORM_DTYPE`).

    Returns
    -------
    num_updates : int
        Number of pixel updates made (for benchmarks).

    Notes
    -----
    Preconditions (checked by :func:`ctem.morphology.form_crater`):
    ``2 * blend * R <= n * pixel_size_m``, ``R > 0``, ``reach >= blend * R``.

    Near pass (every pixel once, at its minimum-image offset): each row at least
    :data:`ROW_RUNS_MIN_WIDTH` wide is cut into runs (:func:`_row_runs`): the interior
    disk, the blending annulus and the rest of the reach disk, each split where the grid
    columns wrap, so every run is a contiguous piece of a grid row that a branch-free loop
    treats (vectorised: :func:`bowl_run`, :func:`blend_run`, :func:`rim_run`, then
    :func:`raise_tags`). A run holds exactly the pixels that the per-pixel distance tests
    accept. Narrower rows classify each pixel (:func:`_short_row`, the same formulas).
    Far pass (:func:`_far_row`): further periodic images add their rim uplift only. The
    powers are :func:`ctem._kernels.fastmath.pow_pos` (a few 1e-16 relative from ``**``).
    """
    n = elevation_m.shape[0]
    radius_m = form.radius_m
    blend_px = form.blend_factor * radius_m / pixel_size_m
    z0_m = form.plane_z0_m
    row_step_m = pixel_size_m * form.plane_dzdy
    row_c = y_m / pixel_size_m
    col_c = x_m / pixel_size_m
    row_f = np.floor(row_c)
    col_f = np.floor(col_c)
    row_fr = row_c - row_f
    drow0 = int(np.floor(row_c + 0.5) - row_f)
    reach_px = form.reach_m / pixel_size_m
    r2_crater = (radius_m / pixel_size_m) ** 2
    c = _Form(n, wrap(int(col_f), n), col_c - col_f, int(np.floor(col_c + 0.5) - col_f), reach_px * reach_px, r2_crater,
              1.0 / r2_crater, blend_px * blend_px, form.rim_height_m, 0.5 * form.rim_drop,
              pixel_size_m * form.plane_dzdx, form.depth_m, form.floor_m, blend_px,
              blend_px - radius_m / pixel_size_m, form.blend_exponent)
    a_lo, a_hi, r_lo, r_hi = offset_range(row_c, reach_px, n)
    b_lo, b_hi, c_lo, c_hi = offset_range(col_c, reach_px, n)
    # scratch for the uplift of a run, only where some row is cut into runs (no allocation for small craters)
    if 2.0 * reach_px + 3.0 >= ROW_RUNS_MIN_WIDTH:
        uplift_m = np.empty(min(b_hi - b_lo + 1, n) + 1)
    else:
        uplift_m = elevation_m[0, :0]
    num_updates = 0
    for k in range(r_lo, r_hi + 1):  # near pass
        dy = k - row_fr
        dy2 = dy * dy
        if dy2 > c.r2_reach:
            continue
        row = wrap(int(row_f + k), n)
        plane_row_m = z0_m + (k - drow0) * row_step_m
        half_px = np.sqrt(c.r2_reach - dy2)
        if 2.0 * half_px + 3.0 < ROW_RUNS_MIN_WIDTH:
            num_updates += _short_row(c, elevation_m[row], ejecta_thickness_m[row], tag_id[row], tag_baseline_m[row],
                                      half_px, dy2, plane_row_m, c_lo, c_hi)
        else:
            num_updates += _row_runs(c, elevation_m[row], ejecta_thickness_m[row], tag_id[row], tag_baseline_m[row],
                                     uplift_m, dy2, plane_row_m, c_lo, c_hi)
    if a_lo == r_lo and a_hi == r_hi and b_lo == c_lo and b_hi == c_hi:
        return num_updates
    for k in range(a_lo, a_hi + 1):  # far pass
        dy = k - row_fr
        dy2 = dy * dy
        if dy2 <= c.r2_reach:
            row = wrap(int(row_f + k), n)
            num_updates += _far_row(c, elevation_m[row], tag_id[row], tag_baseline_m[row], uplift_m, dy2, b_lo, b_hi,
                                    c_lo, c_hi, r_lo <= k <= r_hi)
    return num_updates


@jit(inline="always")
def disk_columns(half_px, frac, lo, hi):
    """Offsets ``l`` in ``[lo, hi]`` of a row whose chord through a disk is ``|l - frac| <= half_px``,
    one pixel more each side (the rounding of ``half_px``): the callers test every pixel."""
    return max(lo, int(np.floor(frac - half_px)) - 1), min(hi, int(np.ceil(frac + half_px)) + 1)


# Layout of a window specification (int64 vector): the wrapped rectangle of pixels a
# crater's ejecta, diffusion or collapse may touch.
WIN_ROW0 = 0  #: grid row of window row 0 (window row i is grid row (row0 + i) mod n)
WIN_COL0 = 1  #: grid column of window column 0
WIN_N = 2  #: grid size n
WIN_HEIGHT = 3  #: window rows (== n: periodic along rows)
WIN_WIDTH = 4  #: window columns (== n: periodic along columns)
WIN_SIZE = 5


@jit(inline="always")
def window_fields(spec):
    """``(n, row0, col0, height, width)`` of a window specification (the ``WIN_*`` entries)."""
    return spec[WIN_N], spec[WIN_ROW0], spec[WIN_COL0], spec[WIN_HEIGHT], spec[WIN_WIDTH]


@jit
def copy_window_in(z, elevation_m, row0, col0, height, width, n):
    """``z[i, j] = elevation_m[(row0 + i) % n, (col0 + j) % n]``, in place, in at most 2 runs
    per row (no modulo per pixel); ``0 <= col0 < n`` and ``width <= n``. Shared by the
    diffusion and collapse kernels to load their wrapped window."""
    split = min(width, n - col0)
    for i in range(height):
        row = wrap(row0 + i, n)
        for j in range(split):
            z[i, j] = elevation_m[row, col0 + j]
        for j in range(split, width):
            z[i, j] = elevation_m[row, col0 + j - n]


@jit
def window_spec(spec, n, pixel_size_m, x_m, y_m, reach_m, margin_px):
    """Fill `spec` (int64, ``WIN_SIZE``) with the window covering a disk, in place.

    The window holds every pixel within ``reach_m`` of ``(x_m, y_m)`` plus `margin_px`
    pixels on each side. When that is ``n`` or more pixels along an axis, the window is
    the whole (periodic) axis: ``height`` (or ``width``) ``= n``.
    """
    for axis in range(2):
        center_px = (y_m if axis == 0 else x_m) / pixel_size_m
        lo, hi, _, _ = offset_range(center_px, reach_m / pixel_size_m, n)
        size = hi - lo + 1 + 2 * margin_px
        start = int(np.floor(center_px)) + lo - margin_px
        if size >= n:
            size = n
        spec[WIN_ROW0 + axis] = wrap(start, n)
        spec[WIN_HEIGHT + axis] = size
    spec[WIN_N] = n
