"""Slow, obviously correct twins of ctem._kernels.tags (same names, same arguments).

Also holds :func:`form_parabolic_crater`, a minimal v1.1-style crater former
(ctem-as-coded 2.3) used by the tag and tally tests to make synthetic craters without
depending on the terrain kernels.
"""

import numpy as np

COUNTING_RIM = 0.05
MIN_RIM_WIDTH_PX = 1.0


def footprint_radius_m(diameter_m, pixel_size_m):
    """``max(1.05 R, R + 1 px)`` [m]."""
    return max(1.05 * diameter_m / 2, diameter_m / 2 + MIN_RIM_WIDTH_PX * pixel_size_m)


def min_image_offsets_m(shape, pixel_size_m, x_m, y_m):
    """Minimum-image offsets (dy_m, dx_m) of every pixel centre from (x_m, y_m)."""
    n = shape[0]
    rows, cols = np.indices(shape, dtype=float)
    dy_px = rows - y_m / pixel_size_m
    dx_px = cols - x_m / pixel_size_m
    dy_px = dy_px - n * np.round(dy_px / n)
    dx_px = dx_px - n * np.round(dx_px / n)
    return dy_px * pixel_size_m, dx_px * pixel_size_m


def tag_crater(tag_id, tag_is_rim, tag_baseline_m, tag_original_depth_m, elevation_m,
               pixel_size_m, x_m, y_m, diameter_m, crater_id, z0_m, dzdx, dzdy,
               crater_diameter_m, cookie_cut_ratio):
    """Same contract as the kernel, on the whole grid (in place; returns the 3 counts)."""
    dy_m, dx_m = min_image_offsets_m(elevation_m.shape, pixel_size_m, x_m, y_m)
    r_m = np.hypot(dx_m, dy_m)
    foot = r_m <= footprint_radius_m(diameter_m, pixel_size_m)
    rim = foot & (r_m >= diameter_m / 2)
    plane_m = z0_m + dx_m * dzdx + dy_m * dzdy
    height_m = elevation_m - plane_m
    rim_mean_m = height_m[rim].mean() if rim.any() else 0.0
    num_tagged = num_cut = num_dropped = 0
    for row, col in zip(*np.nonzero(foot)):
        ids = tag_id[row, col]
        cut = (ids != 0) & (crater_diameter_m[ids] < cookie_cut_ratio * diameter_m)
        num_cut += int(cut.sum())
        for arr in (tag_id, tag_is_rim, tag_baseline_m, tag_original_depth_m):
            arr[row, col, cut] = 0
        free = np.nonzero(tag_id[row, col] == 0)[0]
        if free.size:
            k = free[0]
        else:
            num_dropped += 1
            diam = crater_diameter_m[tag_id[row, col]]
            k = int(np.argmin(diam))  # first of the smallest stored ones
            if not diam[k] < diameter_m:
                continue
        tag_id[row, col, k] = crater_id
        tag_is_rim[row, col, k] = rim[row, col]
        tag_baseline_m[row, col, k] = plane_m[row, col]
        tag_original_depth_m[row, col, k] = rim_mean_m - height_m[row, col]
        num_tagged += 1
    return num_tagged, num_cut, num_dropped


def form_parabolic_crater(elevation_m, tag_id, tag_baseline_m, pixel_size_m, x_m, y_m,
                          diameter_m, *, depth_ratio=0.19, rim_ratio=0.039, rim_drop=4.2):
    """Form a v1.1 parabolic crater in place (ctem-as-coded 2.3); return its plane.

    The plane is the mean elevation and the least-squares slopes of the pre-impact
    surface inside R. The bowl ``z = plane - (d - h) + (d / R^2) r^2`` replaces the
    elevation for r < R; outside, ``h (R/r)^rim_drop`` is added to the elevation and to
    the baseline of every stored tag there (older craters ride up on the new rim).
    No rim blending, no ejecta: a test crater, not the engine's.

    Returns
    -------
    (z0_m, dzdx, dzdy) : the pre-impact plane at the crater centre.
    """
    radius_m = diameter_m / 2
    dy_m, dx_m = min_image_offsets_m(elevation_m.shape, pixel_size_m, x_m, y_m)
    r_m = np.hypot(dx_m, dy_m)
    inside = r_m < radius_m
    if inside.sum() >= 3:
        a = np.column_stack([np.ones(inside.sum()), dx_m[inside], dy_m[inside]])
        z0_m, dzdx, dzdy = np.linalg.lstsq(a, elevation_m[inside], rcond=None)[0]
    else:
        z0_m, dzdx, dzdy = float(elevation_m[inside].mean()) if inside.any() else 0.0, 0.0, 0.0
    plane_m = z0_m + dx_m * dzdx + dy_m * dzdy
    depth_m = depth_ratio * diameter_m
    rim_m = rim_ratio * diameter_m
    elevation_m[inside] = (plane_m - (depth_m - rim_m) + depth_m / radius_m**2 * r_m**2)[inside]
    uplift_m = np.where(inside, 0.0, rim_m * (radius_m / np.maximum(r_m, radius_m)) ** rim_drop)
    elevation_m += uplift_m
    tag_baseline_m += np.where(tag_id != 0, uplift_m[:, :, None], 0.0).astype(np.float32)
    return float(z0_m), float(dzdx), float(dzdy)
