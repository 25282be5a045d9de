"""Compiled variable-coefficient diffusion on a crater window (flux form).

Solves ``dz/dt = d/dx(K dz/dx) + d/dy(K dz/dy)`` (MRF15 Section 2.3.3) over a unit of
time with the explicit, second-order central-difference scheme of the v1.1
``util_diffusion_solver`` (ctem-as-coded 2.5):

    z_ij += dt / dx^2 * sum over the 4 neighbours nb of K_face (z_nb - z_ij),
    K_face = (K_ij + K_nb) / 2,

written as fluxes through the faces between window cells, each added to one cell and
subtracted from the other, so the volume is conserved to rounding. No flux crosses the
window border; a window that spans a whole grid axis is periodic along it. The number of
sub-steps is ``ceil(4 K_max dt_total / dx^2)`` (each sub-step ``dt <= dx^2 / (4 K_max)``,
the stability limit of the 5-point scheme). Twin: ``tests/reference/diffusion.py``.
"""

import numpy as np

from ctem._kernels.stamp import WIN_COL0, WIN_HEIGHT, WIN_N, WIN_ROW0, WIN_WIDTH
from ctem._numba import jit


@jit
def diffuse_window(elevation_m, spec, kappa_window_px2, work):
    """Diffuse the elevation inside a window for one time unit; modifies `elevation_m` in place.

    Parameters
    ----------
    elevation_m : ndarray (n, n) float64
        Elevation [m], modified in place inside the window.
    spec : ndarray (WIN_SIZE,) int64
        The window (:func:`ctem._kernels.stamp.window_spec`).
    kappa_window_px2 : ndarray (>= height, >= width) float64
        Diffusivity times the duration over the pixel area, ``K t / dx^2``
        [dimensionless], per window cell; not modified.
    work : ndarray (2, >= height, >= width) float64
        Scratch.

    Returns
    -------
    num_substeps : int
        Explicit sub-steps taken (0 when K is zero everywhere).
    """
    n = spec[WIN_N]
    row0 = spec[WIN_ROW0]
    col0 = spec[WIN_COL0]
    height = spec[WIN_HEIGHT]
    width = spec[WIN_WIDTH]
    periodic_rows = height == n
    periodic_cols = width == n
    kappa_max = 0.0
    for i in range(height):
        for j in range(width):
            kappa_max = max(kappa_max, kappa_window_px2[i, j])
    if kappa_max <= 0.0:
        return 0
    # kappa is K t / dx^2: the scheme is written in pixel units over a unit duration.
    num_substeps = int(np.ceil(4.0 * kappa_max))
    z = work[0]
    dz = work[1]
    for i in range(height):
        row = (row0 + i) % n
        for j in range(width):
            z[i, j] = elevation_m[row, (col0 + j) % n]
    c = 1.0 / num_substeps
    for _ in range(num_substeps):
        dz[:height, :width] = 0.0
        for i in range(height):
            for j in range(width):
                # east face (i, j) - (i, j + 1)
                jn = j + 1
                if jn == width:
                    if not periodic_cols:
                        jn = -1
                    else:
                        jn = 0
                if jn >= 0:
                    k_face = 0.5 * (kappa_window_px2[i, j] + kappa_window_px2[i, jn])
                    if k_face != 0.0:
                        q = c * k_face * (z[i, jn] - z[i, j])
                        dz[i, j] += q
                        dz[i, jn] -= q
                # south face (i, j) - (i + 1, j)
                i_n = i + 1
                if i_n == height:
                    if not periodic_rows:
                        i_n = -1
                    else:
                        i_n = 0
                if i_n >= 0:
                    k_face = 0.5 * (kappa_window_px2[i, j] + kappa_window_px2[i_n, j])
                    if k_face != 0.0:
                        q = c * k_face * (z[i_n, j] - z[i, j])
                        dz[i, j] += q
                        dz[i_n, j] -= q
        for i in range(height):
            for j in range(width):
                z[i, j] += dz[i, j]
    for i in range(height):
        row = (row0 + i) % n
        for j in range(width):
            elevation_m[row, (col0 + j) % n] = z[i, j]
    return num_substeps
