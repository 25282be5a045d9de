"""Compiled crater-form kernels: the pre-impact mean plane and the crater form.

Kernel rules (docs/architecture.md): only ndarrays and scalars as arguments, outputs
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

import numpy as np

from ctem._numba import jit

# Layout of the ``form`` parameter vector of :func:`form_crater` (all SI).
FORM_RADIUS_M = 0  #: final rim radius R [m]
FORM_DEPTH_M = 1  #: bowl depth d, rim crest to parabola vertex [m]
FORM_RIM_HEIGHT_M = 2  #: rim height h above the pre-impact plane [m]
FORM_FLOOR_M = 3  #: flat-floor elevation relative to the plane [m] (-inf: no floor)
FORM_RIM_DROP = 4  #: exterior rim power-law index [dimensionless]
FORM_BLEND_FACTOR = 5  #: outer radius of the rim-blending zone in units of R [dimensionless]
FORM_REACH_M = 6  #: outer radius of the exterior rim uplift [m]
FORM_PLANE = 7  #: first of (z0_m, dzdx, dzdy): the pre-impact mean plane
FORM_BLEND_EXPONENT = 10  #: exponent p of the rim-blending weight ``w^p`` [dimensionless]
FORM_SIZE = 11  #: length of the ``form`` vector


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
        row = int(row_f + k) % n
        py = float(k - drow0)
        for l in range(c_lo, c_hi + 1):
            dx = l - (col_c - col_f)
            if dx * dx + dy * dy > r2_max:
                continue
            z = elevation_m[row, int(col_f + l) % n]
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
        return elevation_m[int(row_f + drow0) % n, int(col_f + dcol0) % n], 0.0, 0.0
    det = s1 * (sxx * syy - sxy * sxy) - sx * (sx * syy - sxy * sy) + sy * (sx * sxy - sxx * sy)
    if s1 < 3.0 or abs(det) <= 1e-9 * s1 * s1 * s1:
        return sz / s1, 0.0, 0.0
    # Cramer's rule for [[s1 sx sy][sx sxx sxy][sy sxy syy]] (a, b, c) = (sz, szx, szy)
    det_a = sz * (sxx * syy - sxy * sxy) - sx * (szx * syy - sxy * szy) + sy * (szx * sxy - sxx * szy)
    det_b = s1 * (szx * syy - szy * sxy) - sz * (sx * syy - sxy * sy) + sy * (sx * szy - szx * sy)
    det_c = s1 * (sxx * szy - sxy * szx) - sx * (sx * szy - szx * sy) + sz * (sx * sxy - sxx * sy)
    return det_a / det, det_b / det / pixel_size_m, det_c / det / pixel_size_m


@jit
def interior_height_m(r_m, radius_m, depth_m, rim_height_m, floor_m):
    """Crater interior relative to the pre-impact plane [m] (ctem-as-coded 2.3, v1.1).

    Parabolic bowl ``-(d - h) + d (r/R)^2`` (rim crest ``h`` above the plane at ``r = R``,
    vertex ``d - h`` below it), clipped from below at the flat floor ``floor_m``.
    """
    z = -(depth_m - rim_height_m) + depth_m * (r_m / radius_m) ** 2
    return max(z, floor_m)


@jit
def _disk_columns(dy2, r2_max, frac, lo, hi):
    """Offsets ``l`` in ``[lo, hi]`` that can satisfy ``(l - frac)^2 + dy2 <= r2_max`` (one extra each side).

    The callers still test every pixel; this only spares the corners of the square.
    """
    half = np.sqrt(max(r2_max - dy2, 0.0))
    return max(lo, int(np.floor(frac - half)) - 1), min(hi, int(np.ceil(frac + half)) + 1)


@jit
def _raise_tags(tag_id, tag_baseline_m, row, col, uplift_m):
    """Add `uplift_m` to the baselines of every occupied tag layer of pixel ``(row, col)``."""
    for layer in range(tag_id.shape[2]):
        if tag_id[row, col, layer] != 0:
            tag_baseline_m[row, col, layer] += uplift_m


@jit
def _far_run(elevation_m, tag_id, tag_baseline_m, row, dy2, l_from, l_to, col_fr, col_start, n, r2_reach,
             r2_crater, rim_height_m, half_drop):
    """Rim uplift of a further periodic image on offsets ``l_from..l_to`` of one row; returns the updates.

    `col_start` is the grid column of offset `l_from`.
    """
    num_updates = 0
    col = col_start
    for l in range(l_from, l_to + 1):
        dx = l - col_fr
        r2 = dx * dx + dy2
        if r2 <= r2_reach:
            uplift_m = rim_height_m * np.exp(half_drop * np.log(r2_crater / r2))
            elevation_m[row, col] += uplift_m
            num_updates += 1
            _raise_tags(tag_id, tag_baseline_m, row, col, uplift_m)
        col += 1
        if col == n:
            col = 0
    return num_updates


@jit
def form_crater(elevation_m, ejecta_thickness_m, tag_id, tag_baseline_m, pixel_size_m, x_m, y_m, form):
    """Form one crater: bowl, flat floor and exterior rim relative to the mean plane.

    Modifies ``elevation_m``, ``ejecta_thickness_m`` and ``tag_baseline_m`` in place
    (ctem-as-coded 2.3, v1.1 ``crater_form_interior`` / ``crater_form_exterior``):

    * interior, ``r < R``: the elevation is *replaced* by ``plane + interior_height_m(r)``;
      the ejecta cover changes by the same amount, floored at 0;
    * exterior, ``R <= r <= reach``: the rim uplift ``dz = h (R/r)^rimdrop`` is added; for
      ``r < blend*R`` the old terrain is first pulled toward the plane by
      ``(plane - z_old) ((blend R - r)/((blend - 1) R))^p`` (``p = form[FORM_BLEND_EXPONENT]``:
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
    form : ndarray (FORM_SIZE,) float64
        Crater parameters, indexed by the ``FORM_*`` constants of this module.

    Returns
    -------
    num_updates : int
        Number of pixel updates made (for benchmarks).

    Notes
    -----
    Preconditions (checked by :func:`ctem.morphology.form_crater`):
    ``2 * blend * R <= n * pixel_size_m``, ``R > 0``, ``reach >= blend * R``.

    Each row visits only the columns of the reach disk (:func:`_disk_columns`), with the
    wrapped grid column stepped without a modulo; the uplift ``h (R/r)^rimdrop`` is
    evaluated as ``h exp((rimdrop/2) ln(R^2/r^2))`` (13 % cheaper than ``pow``, equal to
    a few 1e-16 relative).
    """
    n = elevation_m.shape[0]
    radius_m = form[FORM_RADIUS_M]
    depth_m = form[FORM_DEPTH_M]
    rim_height_m = form[FORM_RIM_HEIGHT_M]
    floor_m = form[FORM_FLOOR_M]
    rim_drop = form[FORM_RIM_DROP]
    blend_m = form[FORM_BLEND_FACTOR] * radius_m
    z0_m = form[FORM_PLANE]
    dzdx = form[FORM_PLANE + 1]
    dzdy = form[FORM_PLANE + 2]
    row_c = y_m / pixel_size_m
    col_c = x_m / pixel_size_m
    row_f = np.floor(row_c)
    col_f = np.floor(col_c)
    row_fr = row_c - row_f
    col_fr = col_c - col_f
    drow0 = int(np.floor(row_c + 0.5) - row_f)
    dcol0 = int(np.floor(col_c + 0.5) - col_f)
    reach_px = form[FORM_REACH_M] / pixel_size_m
    r2_reach = reach_px * reach_px
    r2_crater = (radius_m / pixel_size_m) ** 2
    r2_blend = (blend_m / pixel_size_m) ** 2
    blend_width_m = blend_m - radius_m
    blend_exponent = form[FORM_BLEND_EXPONENT]
    half_drop = 0.5 * rim_drop
    a_lo, a_hi, r_lo, r_hi = offset_range(row_c, reach_px, n)
    b_lo, b_hi, c_lo, c_hi = offset_range(col_c, reach_px, n)
    num_updates = 0
    col_base = int(col_f) % n
    # Near pass: every pixel once, at its minimum-image offset.
    for k in range(r_lo, r_hi + 1):
        dy = k - row_fr
        dy2 = dy * dy
        if dy2 > r2_reach:
            continue
        row = int(row_f + k) % n
        plane_row_m = z0_m + (k - drow0) * pixel_size_m * dzdy
        l_lo, l_hi = _disk_columns(dy2, r2_reach, col_fr, c_lo, c_hi)
        col = (col_base + l_lo) % n
        for l in range(l_lo, l_hi + 1):
            dx = l - col_fr
            r2 = dx * dx + dy2
            if r2 <= r2_reach:
                plane_m = plane_row_m + (l - dcol0) * pixel_size_m * dzdx
                num_updates += 1
                if r2 < r2_crater:
                    r_m = np.sqrt(r2) * pixel_size_m
                    z_new = plane_m + interior_height_m(r_m, radius_m, depth_m, rim_height_m, floor_m)
                    ejecta_thickness_m[row, col] = max(ejecta_thickness_m[row, col] + z_new - elevation_m[row, col],
                                                       0.0)
                    elevation_m[row, col] = z_new
                else:
                    uplift_m = rim_height_m * np.exp(half_drop * np.log(r2_crater / r2))
                    z_old = elevation_m[row, col]
                    if r2 < r2_blend:
                        w = (blend_m - np.sqrt(r2) * pixel_size_m) / blend_width_m
                        z_old += (plane_m - z_old) * w**blend_exponent
                    elevation_m[row, col] = z_old + uplift_m
                    _raise_tags(tag_id, tag_baseline_m, row, col, uplift_m)
            col += 1
            if col == n:
                col = 0
    if a_lo == r_lo and a_hi == r_hi and b_lo == c_lo and b_hi == c_hi:
        return num_updates
    # Far pass: further periodic images of the crater add their rim uplift only.
    for k in range(a_lo, a_hi + 1):
        dy = k - row_fr
        dy2 = dy * dy
        if dy2 > r2_reach:
            continue
        row = int(row_f + k) % n
        l_lo, l_hi = _disk_columns(dy2, r2_reach, col_fr, b_lo, b_hi)
        if r_lo <= k <= r_hi:  # the near columns of this row were done in the near pass
            num_updates += _far_run(elevation_m, tag_id, tag_baseline_m, row, dy2, l_lo, min(l_hi, c_lo - 1),
                                    col_fr, (col_base + l_lo) % n, n, r2_reach, r2_crater, rim_height_m, half_drop)
            start = max(l_lo, c_hi + 1)
            num_updates += _far_run(elevation_m, tag_id, tag_baseline_m, row, dy2, start, l_hi, col_fr,
                                    (col_base + start) % n, n, r2_reach, r2_crater, rim_height_m, half_drop)
        else:
            num_updates += _far_run(elevation_m, tag_id, tag_baseline_m, row, dy2, l_lo, l_hi, col_fr,
                                    (col_base + l_lo) % n, n, r2_reach, r2_crater, rim_height_m, half_drop)
    return num_updates


# Layout of a window specification (int64 vector): the wrapped rectangle of pixels a
# crater's ejecta, diffusion or collapse may touch.
WIN_ROW0 = 0  #: grid row of window row 0 (window row i is grid row (row0 + i) mod n)
WIN_COL0 = 1  #: grid column of window column 0
WIN_N = 2  #: grid size n
WIN_HEIGHT = 3  #: window rows (== n: periodic along rows)
WIN_WIDTH = 4  #: window columns (== n: periodic along columns)
WIN_SIZE = 5


@jit
def copy_window_in(z, elevation_m, row0, col0, height, width, n):
    """``z[i, j] = elevation_m[(row0 + i) % n, (col0 + j) % n]``, in place, in at most 2 runs
    per row (no modulo per pixel); ``0 <= col0 < n`` and ``width <= n``. Shared by the
    diffusion and collapse kernels to load their wrapped window."""
    split = min(width, n - col0)
    for i in range(height):
        row = (row0 + i) % n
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
        spec[WIN_ROW0 + axis] = start % n
        spec[WIN_HEIGHT + axis] = size
    spec[WIN_N] = n
