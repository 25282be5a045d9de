"""Slow, obviously correct twins of :mod:`ctem._kernels.ejecta` (same names, same arguments).

The blanket is computed on the whole grid, image by image (``np.indices`` offsets plus
whole multiples of the grid), summed, and then read out into the window.
"""

import numpy as np

from ctem._kernels.stamp import WIN_COL0, WIN_HEIGHT, WIN_N, WIN_ROW0, WIN_WIDTH


def _window_indices(spec):
    n = spec[WIN_N]
    rows = (spec[WIN_ROW0] + np.arange(spec[WIN_HEIGHT])) % n
    cols = (spec[WIN_COL0] + np.arange(spec[WIN_WIDTH])) % n
    return rows, cols


def profile_thickness(profile, log_ratio):
    """Dimensionless thickness at ``log_ratio = ln(l / R_t)``: ``np.interp`` between the bin
    centres ``profile[0] + k profile[1]`` of the values ``profile[2:]``, the end values beyond.

    Plain NumPy, also valid under ``numba.njit`` (scalar or array `log_ratio`).
    """
    centres = profile[0] + profile[1] * np.arange(profile.size - 2)
    return np.interp(log_ratio, centres, profile[2:])


def ray_coverage(ray_reach_m, continuous_m, l_m):
    """Azimuthal fraction of the rays reaching past ``l_m`` (v1.1 20-ray splat), at least 1/N.

    A ray of reach ``L`` narrows linearly from its whole sector at ``l_c`` to nothing at ``L``,
    so it covers ``max(0, 1 - (l - l_c) / (L - l_c))`` of its sector; rays with ``L <= l_c``
    cover nothing. Elementwise on arrays; also valid under ``numba.njit`` for a scalar `l_m`.
    """
    num_rays = ray_reach_m.size
    total = 0.0 * l_m
    for k in range(num_rays):
        span = ray_reach_m[k] - continuous_m
        if span > 0:
            total = total + np.maximum(0.0, 1.0 - (l_m - continuous_m) / span)
    return np.maximum(total / num_rays, 1.0 / num_rays)


def ejecta_window(window, spec, pixel_size_m, x_m, y_m, params, profile, ray_reach_m):
    """Whole-grid blanket of every periodic image, read out into ``window``."""
    n = spec[WIN_N]
    rt, scale = params["transient_radius_m"], params["thickness_scale_m"]
    inner, cont, lmax = params["inner_radius_m"], params["continuous_radius_m"], params["max_radius_m"]
    num_rays = ray_reach_m.size
    sector = 2 * np.pi / num_rays
    rows, cols = np.indices((n, n), dtype=float)
    row_c, col_c = y_m / pixel_size_m, x_m / pixel_size_m
    grid = np.zeros((n, n))
    num_images = int(np.ceil(lmax / (n * pixel_size_m))) + 1
    for iy in range(-num_images, num_images + 1):
        for ix in range(-num_images, num_images + 1):
            dy = rows - row_c + iy * n
            dx = cols - col_c + ix * n
            l_m = np.hypot(dx, dy) * pixel_size_m
            sel = (l_m >= inner) & (l_m <= lmax)
            thick = np.zeros((n, n))
            thick[sel] = scale * profile_thickness(profile, np.log(l_m[sel] / rt))
            phi = np.arctan2(dy, dx) + np.pi
            j = np.minimum((phi / sector).astype(int), num_rays - 1)
            u = np.abs(phi - (j + 0.5) * sector) / (0.5 * sector)
            ray_edge = cont + (ray_reach_m[j] - cont) * (1 - u)
            cover = ray_coverage(ray_reach_m, cont, l_m)
            far = l_m > cont
            thick[far] = np.where(l_m[far] <= ray_edge[far], thick[far] / cover[far], 0.0)
            grid += thick
    r_idx, c_idx = _window_indices(spec)
    window[: r_idx.size, : c_idx.size] = grid[np.ix_(r_idx, c_idx)]
    return int(np.count_nonzero(grid))


def add_window(elevation_m, ejecta_thickness_m, spec, window):
    """Add the window into both grids."""
    r_idx, c_idx = _window_indices(spec)
    block = window[: r_idx.size, : c_idx.size]
    elevation_m[np.ix_(r_idx, c_idx)] += block
    ejecta_thickness_m[np.ix_(r_idx, c_idx)] += block
