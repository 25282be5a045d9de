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

from ctem._kernels import fastmath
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


@jit(inline="always")
def interior_height_m(r2_ratio, depth_m, rim_height_m, floor_m):
    """Crater interior relative to the pre-impact plane [m] (ctem-as-coded 2.3, v1.1).

    Parabolic bowl ``-(d - h) + d (r/R)^2`` (rim crest ``h`` above the plane at ``r = R``,
    vertex ``d - h`` below it), clipped from below at the flat floor ``floor_m``;
    ``r2_ratio = (r/R)^2``.
    """
    return max(-(depth_m - rim_height_m) + depth_m * r2_ratio, floor_m)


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


@jit(inline="always")
def _bowl_value(l, col_fr, dy2, inv_r2_crater, plane_row_m, plane_step_m, dcol0, depth_m, rim_height_m, floor_m):
    """New elevation of the interior pixel at offset `l` of a row [m]: plane plus :func:`interior_height_m`."""
    dx = l - col_fr
    return (plane_row_m + (l - dcol0) * plane_step_m) + interior_height_m((dx * dx + dy2) * inv_r2_crater, depth_m,
                                                                          rim_height_m, floor_m)


@jit(inline="always")
def _uplift_value(r2, r2_crater, rim_height_m, half_drop):
    """Exterior rim uplift ``h (R^2/r^2)^(rimdrop/2)`` [m] at ``r^2 = r2`` [px^2], as plain arithmetic
    (:func:`ctem._kernels.fastmath.pow_pos`, for the vectorised runs)."""
    return rim_height_m * fastmath.pow_pos(r2_crater / r2, half_drop)


@jit(inline="always")
def _blend_weight(r2, blend_px, blend_width_px):
    """Rim-blending weight ``(blend R - r)/((blend - 1) R)`` at ``r^2 = r2`` [px^2], at least :data:`_TINY`."""
    return max((blend_px - np.sqrt(r2)) / blend_width_px, _TINY)


@jit(inline="always")
def _blended_m(z_old, l, plane_row_m, plane_step_m, dcol0, weight):
    """Old terrain pulled toward the plane by ``weight`` (the blending weight to the power ``p``) [m]."""
    return z_old + ((plane_row_m + (l - dcol0) * plane_step_m) - z_old) * weight


@jit
def _bowl_run(erow, jrow, c0, m, l0, col_fr, dy2, inv_r2_crater, plane_row_m, plane_step_m, dcol0, depth_m,
              rim_height_m, floor_m):
    """Interior of one contiguous run: ``m`` grid columns from ``c0`` (offsets from ``l0``).

    Branch-free, unsigned column indices: the loop vectorises.
    """
    for t in range(m):
        j = np.uint64(c0 + t)
        z_new = _bowl_value(l0 + t, col_fr, dy2, inv_r2_crater, plane_row_m, plane_step_m, dcol0, depth_m,
                            rim_height_m, floor_m)
        jrow[j] = max(jrow[j] + z_new - erow[j], 0.0)
        erow[j] = z_new


@jit
def _rim_run(erow, uplift_m, c0, m, l0, col_fr, dy2, r2_crater, rim_height_m, half_drop):
    """Exterior of one contiguous run (``m`` grid columns from ``c0``, offsets from ``l0``): add
    the rim uplift, also written to ``uplift_m[:m]``. Branch-free: the loop vectorises."""
    for t in range(m):
        j = np.uint64(c0 + t)
        dx = (l0 + t) - col_fr
        up = _uplift_value(dx * dx + dy2, r2_crater, rim_height_m, half_drop)
        erow[j] += up
        uplift_m[t] = up


@jit
def _blend_run(erow, uplift_m, c0, m, l0, col_fr, dy2, r2_crater, rim_height_m, half_drop, plane_row_m,
               plane_step_m, dcol0, blend_px, blend_width_px, blend_exponent):
    """:func:`_rim_run` in the blending annulus, the old terrain blended first (:func:`_blended_m`)."""
    for t in range(m):
        j = np.uint64(c0 + t)
        dx = (l0 + t) - col_fr
        r2 = dx * dx + dy2
        up = _uplift_value(r2, r2_crater, rim_height_m, half_drop)
        weight = fastmath.pow_pos(_blend_weight(r2, blend_px, blend_width_px), blend_exponent)
        erow[j] = _blended_m(erow[j], l0 + t, plane_row_m, plane_step_m, dcol0, weight) + up
        uplift_m[t] = up


@jit
def _raise_tags(tid_row, tb_row, uplift_m, c0, m):
    """Add ``uplift_m[t]`` to the baseline of every occupied tag layer of grid column ``c0 + t``
    (adding 0.0 to the empty layers leaves their float32 baselines unchanged)."""
    num_layers = tid_row.shape[1]
    for t in range(m):
        j = np.uint64(c0 + t)
        up = uplift_m[t]
        for layer in range(num_layers):
            tb_row[j, layer] += up if tid_row[j, layer] != 0 else 0.0


@jit(inline="always")
def _mixed_run(erow, jrow, tid_row, tb_row, c0, m, l0, col_fr, dy2, r2_reach, r2_crater, inv_r2_crater, r2_blend,
               rim_height_m, half_drop, plane_row_m, plane_step_m, dcol0, depth_m, floor_m, blend_px, blend_width_px,
               blend_exponent):
    """A short piece of a row, each pixel tested on its own (outside the reach, interior,
    blending or exterior); returns the pixels changed. Rows narrower than
    :data:`ROW_RUNS_MIN_WIDTH` go this way: for them the run bounds cost more than they
    save. The formulas and the powers (:func:`ctem._kernels.fastmath.pow_pos`, no C-library
    call: the same bits on every CPU) are those of the runs, so the two paths agree bit for bit."""
    num_layers = tid_row.shape[1]
    num_updates = 0
    for t in range(m):
        j = c0 + t
        l = l0 + t
        dx = l - col_fr
        r2 = dx * dx + dy2
        if r2 > r2_reach:
            continue
        num_updates += 1
        if r2 < r2_crater:
            z_new = _bowl_value(l, col_fr, dy2, inv_r2_crater, plane_row_m, plane_step_m, dcol0, depth_m,
                                rim_height_m, floor_m)
            jrow[j] = max(jrow[j] + z_new - erow[j], 0.0)
            erow[j] = z_new
        else:
            up = _uplift_value(r2, r2_crater, rim_height_m, half_drop)
            z_old = erow[j]
            if r2 < r2_blend:
                weight = fastmath.pow_pos(_blend_weight(r2, blend_px, blend_width_px), blend_exponent)
                z_old = _blended_m(z_old, l, plane_row_m, plane_step_m, dcol0, weight)
            erow[j] = z_old + up
            for layer in range(num_layers):
                tb_row[j, layer] += up if tid_row[j, layer] != 0 else 0.0
    return num_updates


#: Rows of the reach disk at least this wide are cut into runs by kind (vectorised loops).
ROW_RUNS_MIN_WIDTH = 16

#: Smallest blending weight passed to the power (``w = 0`` exactly at the blend radius): ``tiny^p = 0``.
_TINY = 1e-300


@jit
def form_crater(elevation_m, ejecta_thickness_m, tag_id, tag_baseline_m, pixel_size_m, x_m, y_m, form):
    """Form one crater: bowl, flat floor and exterior rim relative to the mean plane.

    Modifies ``elevation_m``, ``ejecta_thickness_m`` and ``tag_baseline_m`` in place
    (ctem-as-coded 2.3, v1.1 ``crater_form_interior`` / ``crater_form_exterior``):

    * interior, ``r < R``: the elevation is *replaced* by ``plane + interior_height_m``;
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

    Each row at least :data:`ROW_RUNS_MIN_WIDTH` wide is cut into runs (:func:`row_run`): the interior disk, the blending annulus
    and the rest of the reach disk, each split where the grid columns wrap, so every run
    is a contiguous piece of a grid row that a branch-free loop treats (vectorised:
    :func:`_bowl_run`, :func:`_blend_run`, :func:`_rim_run`, then :func:`_raise_tags`). A run holds exactly the pixels that the
    per-pixel distance tests accept. Narrower rows classify each pixel
    (:func:`_mixed_run`, the same formulas; the powers to a few 1e-16). The powers of the runs are :func:`ctem._kernels.fastmath.pow_pos`
    (a few 1e-16 relative from ``**``).
    """
    n = elevation_m.shape[0]
    radius_m = form[FORM_RADIUS_M]
    depth_m = form[FORM_DEPTH_M]
    rim_height_m = form[FORM_RIM_HEIGHT_M]
    floor_m = form[FORM_FLOOR_M]
    half_drop = 0.5 * form[FORM_RIM_DROP]
    blend_px = form[FORM_BLEND_FACTOR] * radius_m / pixel_size_m
    z0_m = form[FORM_PLANE]
    plane_step_m = pixel_size_m * form[FORM_PLANE + 1]
    row_step_m = pixel_size_m * form[FORM_PLANE + 2]
    blend_exponent = form[FORM_BLEND_EXPONENT]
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
    inv_r2_crater = 1.0 / r2_crater
    r2_blend = blend_px * blend_px
    blend_width_px = blend_px - radius_m / pixel_size_m
    a_lo, a_hi, r_lo, r_hi = offset_range(row_c, reach_px, n)
    b_lo, b_hi, c_lo, c_hi = offset_range(col_c, reach_px, n)
    col_base = int(col_f) % n
    # scratch for the uplift of a run, only where some row is cut into runs (no allocation for small craters)
    if 2.0 * reach_px + 3.0 >= ROW_RUNS_MIN_WIDTH:
        uplift_m = np.empty(min(b_hi - b_lo + 1, n) + 1)
    else:
        uplift_m = elevation_m[0, :0]
    num_updates = 0
    # Near pass: every pixel once, at its minimum-image offset.
    for k in range(r_lo, r_hi + 1):
        dy = k - row_fr
        dy2 = dy * dy
        if dy2 > r2_reach:
            continue
        row = int(row_f + k) % n
        erow = elevation_m[row]
        jrow = ejecta_thickness_m[row]
        tid_row = tag_id[row]
        tb_row = tag_baseline_m[row]
        plane_row_m = z0_m + (k - drow0) * row_step_m
        half_px = np.sqrt(r2_reach - dy2)
        if 2.0 * half_px + 3.0 < ROW_RUNS_MIN_WIDTH:
            # short row: the columns of the reach disk plus one each side, each pixel tested
            a, b = disk_columns(half_px, col_fr, c_lo, c_hi)
            col = (col_base + a) % n
            while a <= b:  # at most two pieces: up to the last grid column, then from column 0
                m = min(b - a + 1, n - col)
                num_updates += _mixed_run(erow, jrow, tid_row, tb_row, col, m, a, col_fr, dy2, r2_reach, r2_crater,
                                          inv_r2_crater, r2_blend, rim_height_m, half_drop, plane_row_m,
                                          plane_step_m, dcol0, depth_m, floor_m, blend_px, blend_width_px,
                                          blend_exponent)
                a += m
                col = 0
            continue
        reach_a, reach_b = row_run(dy2, r2_reach, col_fr, c_lo, c_hi, False)
        blend_a, blend_b = row_run(dy2, r2_blend, col_fr, reach_a, reach_b, True)
        bowl_a, bowl_b = row_run(dy2, r2_crater, col_fr, blend_a, blend_b, True)
        if blend_a > blend_b:  # the row misses the blending disk: one exterior run
            blend_a, blend_b = reach_b + 1, reach_b
        if bowl_a > bowl_b:  # the row misses the crater: one blending run
            bowl_a, bowl_b = blend_b + 1, blend_b
        # runs (first, last offset, kind): 0 exterior, 1 blending, 2 interior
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
            if a > b:
                continue
            num_updates += b - a + 1
            col = (col_base + a) % n
            while a <= b:  # at most two pieces: up to the last grid column, then from column 0
                m = min(b - a + 1, n - col)
                if kind == 2:
                    _bowl_run(erow, jrow, col, m, a, col_fr, dy2, inv_r2_crater, plane_row_m, plane_step_m, dcol0,
                              depth_m, rim_height_m, floor_m)
                else:
                    if kind == 1:
                        _blend_run(erow, uplift_m, col, m, a, col_fr, dy2, r2_crater, rim_height_m, half_drop,
                                   plane_row_m, plane_step_m, dcol0, blend_px, blend_width_px, blend_exponent)
                    else:
                        _rim_run(erow, uplift_m, col, m, a, col_fr, dy2, r2_crater, rim_height_m, half_drop)
                    _raise_tags(tid_row, tb_row, uplift_m, col, m)
                a += m
                col = 0
    if a_lo == r_lo and a_hi == r_hi and b_lo == c_lo and b_hi == c_hi:
        return num_updates
    # Far pass: further periodic images of the crater add their rim uplift only, on the
    # offsets of the reach disk outside the near (minimum-image) ranges.
    for k in range(a_lo, a_hi + 1):
        dy = k - row_fr
        dy2 = dy * dy
        if dy2 > r2_reach:
            continue
        row = int(row_f + k) % n
        erow = elevation_m[row]
        tid_row = tag_id[row]
        tb_row = tag_baseline_m[row]
        reach_a, reach_b = row_run(dy2, r2_reach, col_fr, b_lo, b_hi, False)
        near_row = r_lo <= k <= r_hi  # the near columns of this row were done in the near pass
        for part in range(2 if near_row else 1):
            if not near_row:
                a, b = reach_a, reach_b
            elif part == 0:
                a, b = reach_a, min(reach_b, c_lo - 1)
            else:
                a, b = max(reach_a, c_hi + 1), reach_b
            if a > b:
                continue
            num_updates += b - a + 1
            col = (col_base + a) % n
            while a <= b:
                m = min(b - a + 1, n - col)
                _rim_run(erow, uplift_m, col, m, a, col_fr, dy2, r2_crater, rim_height_m, half_drop)
                _raise_tags(tid_row, tb_row, uplift_m, col, m)
                a += m
                col = 0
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
