"""Compiled tagging of a freshly formed crater into the per-pixel tag layers.

Kernel rules (docs/architecture.md): arguments are only ndarrays and scalars, the tag
arrays are modified in place, only the wrapped window of pixels the crater touches is
visited, no grid is allocated, no random numbers are drawn. The pure-NumPy twin with
the same name is in ``tests/reference/tags.py``.

The tag arrays (all ``(n, n, L)``, indexed ``[row, col, layer]``):

* ``tag_id`` int32: crater id, 0 = empty slot, ids start at 1;
* ``tag_is_rim`` uint8: 1 rim pixel, 0 bowl pixel;
* ``tag_baseline_m`` float32: pre-impact reference plane at the pixel [m];
* ``tag_original_depth_m`` float32: depth below the crater's mean rim just after
  formation [m].

Footprint, rim and bowl (paper Section 2.3.1; ctem-as-coded 2.7)
----------------------------------------------------------------
The paper tags "the pixels interior to a circle of diameter 1.05 D_c" (COUNTING_RIM =
0.05, the v1.1 ``COUNTINGRIM``). The discrete v1.1 code instead tagged the disk of
integer offsets ``i^2 + j^2 <= (floor(R/px) + 1)^2``, which reaches between 0 and 1 px
beyond the rim crest whatever the crater size. Here a pixel (centre at ``x = col*px``,
``y = row*px``) is tagged when its minimum-image distance ``r`` from the (fractional)
crater centre satisfies ``r <= R_f`` with

    R_f = max((1 + COUNTING_RIM) * R, R + MIN_RIM_WIDTH_PX * px),

i.e. the paper's 1.05 D_c circle, widened for small craters to reach at least one pixel
beyond the rim crest, as the discrete code always did. (For R < 20 px the paper's ring
``R <= r <= 1.05 R`` is thinner than a pixel and would often hold no pixel at all, which
would leave small craters without a measurable rim.) Pixels with ``r >= R`` are rim
pixels, those with ``r < R`` are bowl pixels, as in ctem-as-coded 2.7 step 2.
"""

import numpy as np

from ctem._kernels.stamp import wrap
from ctem._numba import jit

#: Half-width of the counting rim as a fraction of the diameter: the tagged disk has
#: diameter ``(1 + COUNTING_RIM) * D`` (paper Section 2.3.1; v1.1 ``COUNTINGRIM = 0.05``).
COUNTING_RIM = 0.05
#: The tagged disk reaches at least this many pixels beyond the rim crest (the v1.1
#: discrete disk ``floor(R/px) + 1`` reached up to one pixel beyond; ctem-as-coded 2.7).
MIN_RIM_WIDTH_PX = 1.0


@jit
def footprint_radius_m(diameter_m, pixel_size_m):
    """Radius of the tagged disk ``max(1.05 R, R + 1 px)`` [m] (see the module docstring)."""
    radius_m = 0.5 * diameter_m
    return max((1.0 + COUNTING_RIM) * radius_m, radius_m + MIN_RIM_WIDTH_PX * pixel_size_m)


@jit
def wrapped_window(center_px, reach_px, n):
    """First index and number of indices of a wrapped 1-D window (each index at most once)."""
    start = int(np.floor(center_px - reach_px))
    stop = int(np.floor(center_px + reach_px)) + 1
    count = stop - start + 1
    if count >= n:
        return 0, n
    return start, count


@jit
def _min_image(d_px, n):
    """Minimum-image version of a pixel offset on a periodic axis of length n [px]."""
    return d_px - n * np.floor(d_px / n + 0.5)


@jit(inline="always")
def _rim_mean_m(elevation_m, pixel_size_m, row_c, col_c, row0, num_rows, col0, num_cols, radius_m, reach_m, z0_m,
                dzdx, dzdy):
    """Mean rim height above the reference plane [m] (ctem-as-coded 2.7 step 4): the mean of
    ``elevation_m - b`` over the footprint's rim pixels (``R <= r <= R_f``), 0 if none."""
    n = elevation_m.shape[0]
    rim_sum = 0.0
    num_rim = 0
    for i in range(num_rows):
        row = wrap(row0 + i, n)
        dy_m = _min_image(row - row_c, n) * pixel_size_m
        for j in range(num_cols):
            col = wrap(col0 + j, n)
            dx_m = _min_image(col - col_c, n) * pixel_size_m
            r_m = np.sqrt(dx_m * dx_m + dy_m * dy_m)
            if r_m <= reach_m and r_m >= radius_m:
                rim_sum += elevation_m[row, col] - (z0_m + dx_m * dzdx + dy_m * dzdy)
                num_rim += 1
    return rim_sum / num_rim if num_rim > 0 else 0.0


@jit(inline="always")
def _cookie_cut(tag_id, tag_is_rim, tag_baseline_m, tag_original_depth_m, row, col, crater_diameter_m, cut_below_m,
                diameter_m):
    """Erase a pixel's tags of craters smaller than ``cut_below_m`` [m] and find a layer for a
    new tag of diameter ``diameter_m`` [m]; returns ``(free, smallest, num_cut)``: the lowest
    free layer (-1: none), the layer of the smallest stored crater smaller than the new one
    (-1: none) and the tags erased."""
    free = -1
    smallest = -1
    smallest_d_m = diameter_m
    num_cut = 0
    for k in range(tag_id.shape[2]):
        other = tag_id[row, col, k]
        if other != 0 and crater_diameter_m[other] < cut_below_m:
            tag_id[row, col, k] = 0
            tag_is_rim[row, col, k] = 0
            tag_baseline_m[row, col, k] = 0.0
            tag_original_depth_m[row, col, k] = 0.0
            num_cut += 1
            other = 0
        if other == 0:
            if free < 0:
                free = k
        elif crater_diameter_m[other] < smallest_d_m:
            smallest = k
            smallest_d_m = crater_diameter_m[other]
    return free, smallest, num_cut


@jit
def tag_crater(tag_id, tag_is_rim, tag_baseline_m, tag_original_depth_m, elevation_m,
               pixel_size_m, x_m, y_m, diameter_m, crater_id, z0_m, dzdx, dzdy,
               crater_diameter_m, cookie_cut_ratio):
    """Tag a just-formed crater into the tag layers, cookie-cutting smaller ones, in place.

    For every pixel of the footprint (module docstring) the kernel:

    1. computes the pre-impact reference plane ``b = z0_m + dx_m*dzdx + dy_m*dzdy``
       (ctem-as-coded 2.7 step 3), with ``(dx_m, dy_m)`` the minimum-image offset of the
       pixel centre from the crater centre ``(x_m, y_m)``;
    2. finds the mean rim height ``h_rim = mean(elevation_m - b)`` over the rim pixels
       (step 4, :func:`_rim_mean_m`);
    3. stores the original depth ``h_rim - (elevation_m - b)`` [m] (step 5);
    4. erases, at that pixel, every tag of a crater whose diameter is smaller than
       ``cookie_cut_ratio * diameter_m`` (paper Section 2.3.1; ctem-as-coded 1.4;
       :func:`_cookie_cut`);
    5. writes the new tag into the lowest free layer. If no layer is free, the tag of the
       smallest crater among the stored ones and the new one is dropped (the new one if
       it ties), and the drop is counted.

    Parameters
    ----------
    tag_id, tag_is_rim, tag_baseline_m, tag_original_depth_m : (n, n, L) ndarrays
        The tag layers (int32, uint8, float32, float32). Modified in place.
    elevation_m : (n, n) float64 ndarray
        Elevation just after the crater formed [m]. Read only.
    pixel_size_m : float
        Grid spacing [m].
    x_m, y_m : float
        Crater centre [m] (x along columns, y along rows); any real value, wrapped.
    diameter_m : float
        Final rim diameter D [m].
    crater_id : int
        Identity of the new crater (>= 1).
    z0_m, dzdx, dzdy : float
        Pre-impact plane at the crater centre [m] and its slopes [m/m]
        (from ``ctem._kernels.stamp.mean_plane``).
    crater_diameter_m : (num_ids,) float64 ndarray
        Diameter of every crater by id [m] (index 0 unused), for cookie cutting and for
        choosing the tag to drop when a pixel's layers are full.
    cookie_cut_ratio : float
        Tags of craters smaller than ``cookie_cut_ratio * diameter_m`` are erased where
        the new crater tags (1.0 = the paper; 3.0 = v1.1 ``COOKIESIZE``; 0 = off).

    Returns
    -------
    num_tagged : int
        Pixels that now hold the new crater's tag.
    num_cut : int
        Tags of other craters erased by cookie cutting.
    num_dropped : int
        Tags lost because a pixel's layers were full (the new crater's or an older
        smaller one's).

    Notes
    -----
    Preconditions enforced by :func:`ctem.tags.tag_crater`: ``crater_id`` indexes
    `crater_diameter_m` and ``crater_diameter_m[crater_id] == diameter_m``; all stored
    ids index `crater_diameter_m`. The plane offset is measured from the exact centre
    rather than the centre pixel: the two differ by a constant, which cancels in every
    quantity the tally computes (all are differences of ``elevation - baseline``).
    A footprint wider than the grid visits each pixel once, at its minimum-image offset.
    """
    n = elevation_m.shape[0]
    radius_m = 0.5 * diameter_m
    reach_m = footprint_radius_m(diameter_m, pixel_size_m)
    reach_px = reach_m / pixel_size_m
    row_c = y_m / pixel_size_m
    col_c = x_m / pixel_size_m
    row0, num_rows = wrapped_window(row_c, reach_px, n)
    col0, num_cols = wrapped_window(col_c, reach_px, n)
    rim_mean_m = _rim_mean_m(elevation_m, pixel_size_m, row_c, col_c, row0, num_rows, col0, num_cols, radius_m,
                             reach_m, z0_m, dzdx, dzdy)
    num_tagged = 0
    num_cut = 0
    num_dropped = 0
    cut_below_m = cookie_cut_ratio * diameter_m
    for i in range(num_rows):
        row = wrap(row0 + i, n)
        dy_m = _min_image(row - row_c, n) * pixel_size_m
        for j in range(num_cols):
            col = wrap(col0 + j, n)
            dx_m = _min_image(col - col_c, n) * pixel_size_m
            r_m = np.sqrt(dx_m * dx_m + dy_m * dy_m)
            if r_m > reach_m:
                continue
            free, smallest, cut = _cookie_cut(tag_id, tag_is_rim, tag_baseline_m, tag_original_depth_m, row, col,
                                              crater_diameter_m, cut_below_m, diameter_m)
            num_cut += cut
            if free < 0:
                num_dropped += 1
                if smallest < 0:
                    continue  # the new crater is the smallest here: its tag is the one dropped
                free = smallest
            baseline_m = z0_m + dx_m * dzdx + dy_m * dzdy
            tag_id[row, col, free] = crater_id
            tag_is_rim[row, col, free] = 1 if r_m >= radius_m else 0
            tag_baseline_m[row, col, free] = baseline_m
            tag_original_depth_m[row, col, free] = rim_mean_m - (elevation_m[row, col] - baseline_m)
            num_tagged += 1
    return num_tagged, num_cut, num_dropped
