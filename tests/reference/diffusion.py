"""Slow, obviously correct twin of :mod:`ctem._kernels.diffusion` (same name, same arguments)."""

import numpy as np

from ctem._kernels.stamp import WIN_COL0, WIN_HEIGHT, WIN_N, WIN_ROW0, WIN_WIDTH


def diffuse_window(elevation_m, spec, kappa_window_px2, work):
    """Whole-array face fluxes with ``np.roll`` (periodic axis) or slicing (closed window)."""
    n, h, w = spec[WIN_N], spec[WIN_HEIGHT], spec[WIN_WIDTH]
    rows = (spec[WIN_ROW0] + np.arange(h)) % n
    cols = (spec[WIN_COL0] + np.arange(w)) % n
    kappa = kappa_window_px2[:h, :w]
    if kappa.max() <= 0:
        return 0
    num_substeps = int(np.ceil(4.0 * kappa.max()))
    z = elevation_m[np.ix_(rows, cols)].copy()
    for _ in range(num_substeps):
        dz = np.zeros_like(z)
        for axis, periodic in ((1, w == n), (0, h == n)):
            if periodic:
                k_face = 0.5 * (kappa + np.roll(kappa, -1, axis=axis))
                flux = k_face * (np.roll(z, -1, axis=axis) - z) / num_substeps
                dz += flux
                dz -= np.roll(flux, 1, axis=axis)
            else:
                a = [slice(None)] * 2
                b = [slice(None)] * 2
                a[axis], b[axis] = slice(0, -1), slice(1, None)
                a, b = tuple(a), tuple(b)
                flux = 0.5 * (kappa[a] + kappa[b]) * (z[b] - z[a]) / num_substeps
                dz[a] += flux
                dz[b] -= flux
        z += dz
    elevation_m[np.ix_(rows, cols)] = z
    return num_substeps
