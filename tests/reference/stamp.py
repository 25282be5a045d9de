"""Slow, obviously correct twins of :mod:`ctem._kernels.stamp` (same names, same arguments).

Each twin works on the whole grid with ``np.indices`` and modular minimum-image offsets;
array-modifying kernels are twinned by functions that modify their arguments the same way.
"""

import numpy as np


def _offsets_px(n, row_c, col_c):
    """Minimum-image offsets ``(dy, dx)`` in [-n/2, n/2) of every pixel from the centre."""
    rows, cols = np.indices((n, n), dtype=float)
    dy = np.mod(rows - row_c + n / 2, n) - n / 2
    dx = np.mod(cols - col_c + n / 2, n) - n / 2
    return dy, dx


def _plane_offsets(n, row_c, col_c):
    """Integer minimum-image offsets of every pixel from the centre pixel (nearest pixel),
    consistent with the fractional offsets of :func:`_offsets_px`."""
    dy, dx = _offsets_px(n, row_c, col_c)
    drow = np.round(dy + (row_c - np.floor(row_c + 0.5)))
    dcol = np.round(dx + (col_c - np.floor(col_c + 0.5)))
    return drow, dcol


def mean_plane(elevation_m, pixel_size_m, x_m, y_m, radius_m):
    """Least-squares plane through the pixels within ``radius_m`` (``np.linalg.lstsq``)."""
    n = elevation_m.shape[0]
    row_c, col_c = y_m / pixel_size_m, x_m / pixel_size_m
    dy, dx = _offsets_px(n, row_c, col_c)
    drow, dcol = _plane_offsets(n, row_c, col_c)
    inside = np.hypot(dx, dy) <= radius_m / pixel_size_m
    z = elevation_m[inside]
    if z.size == 0:
        return elevation_m[int(np.floor(row_c + 0.5)) % n, int(np.floor(col_c + 0.5)) % n], 0.0, 0.0
    a = np.column_stack([np.ones(z.size), dcol[inside] * pixel_size_m, drow[inside] * pixel_size_m])
    if z.size < 3 or np.linalg.matrix_rank(a) < 3:
        return z.mean(), 0.0, 0.0
    coef = np.linalg.lstsq(a, z, rcond=None)[0]
    return coef[0], coef[1], coef[2]


def form_crater(elevation_m, ejecta_thickness_m, tag_id, tag_baseline_m, pixel_size_m, x_m, y_m, form):
    """Same as the kernel, over the whole grid: interior and blend from the minimum image,
    the rim uplift summed over every periodic image within the reach."""
    n = elevation_m.shape[0]
    radius_m, depth_m, rim_m = form["radius_m"], form["depth_m"], form["rim_height_m"]
    floor_m, drop, blend_m = form["floor_m"], form["rim_drop"], form["blend_factor"] * form["radius_m"]
    reach_m = form["reach_m"]
    z0_m, dzdx, dzdy = form["plane_z0_m"], form["plane_dzdx"], form["plane_dzdy"]
    row_c, col_c = y_m / pixel_size_m, x_m / pixel_size_m
    dy, dx = _offsets_px(n, row_c, col_c)
    drow, dcol = _plane_offsets(n, row_c, col_c)
    r_m = np.hypot(dx, dy) * pixel_size_m
    plane_m = z0_m + dcol * pixel_size_m * dzdx + drow * pixel_size_m * dzdy
    old = elevation_m.copy()
    interior = r_m < radius_m
    bowl = np.maximum(-(depth_m - rim_m) + depth_m * (r_m / radius_m) ** 2, floor_m)
    new = old.copy()
    new[interior] = plane_m[interior] + bowl[interior]
    ejecta_thickness_m[interior] = np.maximum(ejecta_thickness_m[interior] + new[interior] - old[interior], 0.0)
    blend = (~interior) & (r_m < blend_m)
    w = (blend_m - r_m) / (blend_m - radius_m)
    new[blend] += (plane_m[blend] - old[blend]) * w[blend] ** form["blend_exponent"]
    # rim uplift of every periodic image of the crater
    uplift = np.zeros_like(old)
    num_images = int(np.ceil(reach_m / (n * pixel_size_m))) + 1
    for iy in range(-num_images, num_images + 1):
        for ix in range(-num_images, num_images + 1):
            ri_m = np.hypot(dx + ix * n, dy + iy * n) * pixel_size_m
            ext = (ri_m >= radius_m) & (ri_m <= reach_m)
            uplift[ext] += rim_m * (radius_m / ri_m[ext]) ** drop
    new += uplift
    elevation_m[...] = new
    tagged = tag_id != 0
    tag_baseline_m[...] = (tag_baseline_m + np.where(tagged, uplift[:, :, None], 0.0)).astype(tag_baseline_m.dtype)
    return None
