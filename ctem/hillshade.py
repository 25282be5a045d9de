"""Shaded relief of a DEM, as a counter sees it: the one hillshade of the toolkit.

Owns the hillshade (Lambertian reflectance of a sun-lit surface) and nothing else: no
display code and no file formats. It lives in ``ctem`` (a leaf: it imports only
:mod:`ctem.errors`) so that both the napari plugin (:mod:`counting.hillshade` re-exports
it) and the automatic detectors of :mod:`calibration.detectors` draw the same image, while
``calibration`` never imports ``counting``. Conventions: the grid is indexed ``[row, col]``;
``x`` grows with ``col`` (east) and row 0 is drawn at the top, so north (azimuth 0) is
towards decreasing ``row``. Azimuth is measured clockwise from north, in degrees, as
in GIS tools (315 = light from the north-west, the cartographic default). Gradients
are periodic central differences, because the surfaces the engine makes are periodic.
"""

from __future__ import annotations

import numpy as np

from ctem.errors import UserError


def slope_components(elevation_m, pixel_size_m, *, periodic=True):
    """Surface gradient ``(dz/dx, dz/dy_north)`` by central differences [dimensionless].

    ``dz/dx = (z[r, c+1] - z[r, c-1]) / (2 h)`` and
    ``dz/dy_north = (z[r-1, c] - z[r+1, c]) / (2 h)`` (north is decreasing row), with
    ``h`` the pixel size [m]. Periodic neighbours are taken across the grid edges
    (``np.roll``); with ``periodic=False`` the edge rows and columns use one-sided
    differences instead (``np.gradient``).

    Parameters
    ----------
    elevation_m : (n_rows, n_cols) array_like
        Elevation [m].
    pixel_size_m : float
        Grid spacing ``h`` [m], > 0.
    periodic : bool, keyword-only
        Whether the grid wraps around.

    Returns
    -------
    dz_dx, dz_dy_north : (n_rows, n_cols) float64 ndarray
        Slopes [m/m].

    Examples
    --------
    >>> z = np.tile(np.arange(4.0), (4, 1))       # rises by 1 m per column
    >>> float(slope_components(z, 1.0, periodic=False)[0][1, 1])
    1.0
    """
    z = np.asarray(elevation_m, dtype=np.float64)
    if z.ndim != 2:
        raise UserError(f"elevation_m: must be a 2-D grid (got shape {z.shape})")
    if not pixel_size_m > 0:
        raise UserError(f"pixel_size_m: must be > 0 (got {pixel_size_m!r})")
    if periodic:
        dz_dx = (np.roll(z, -1, axis=1) - np.roll(z, 1, axis=1)) / (2.0 * pixel_size_m)
        dz_dy_north = (np.roll(z, 1, axis=0) - np.roll(z, -1, axis=0)) / (2.0 * pixel_size_m)
    else:
        dz_drow, dz_dx = np.gradient(z, pixel_size_m)
        dz_dy_north = -dz_drow
    return dz_dx, dz_dy_north


def check_lighting(azimuth_deg, elevation_deg, vertical_exaggeration) -> None:
    """Raise :class:`UserError` (one line naming the parameter) for a sun or exaggeration out of range.

    Ranges as :func:`hillshade`: any finite azimuth, elevation in (0, 90], exaggeration >= 0.
    """
    if not 0.0 < elevation_deg <= 90.0:
        raise UserError(f"sun elevation_deg: must be in (0, 90] (got {elevation_deg!r})")
    if not vertical_exaggeration >= 0.0 or not np.isfinite(vertical_exaggeration):
        raise UserError(f"vertical_exaggeration: must be >= 0 (got {vertical_exaggeration!r})")
    if not np.isfinite(azimuth_deg):
        raise UserError(f"sun azimuth_deg: must be a finite number (got {azimuth_deg!r})")


def hillshade(
    elevation_m,
    pixel_size_m,
    *,
    azimuth_deg=315.0,
    elevation_deg=45.0,
    vertical_exaggeration=1.0,
    periodic=True,
):
    """Lambertian shaded relief of a DEM, in [0, 1].

    The brightness is the cosine of the angle between the surface normal and the
    direction to the sun, clipped at 0 for slopes facing away (Horn 1981, Eq. 7 with a
    Lambertian reflectance map):

    ``I = max(0, (-p sin(A) cos(e) - q cos(A) cos(e) + sin(e)) / sqrt(1 + p^2 + q^2))``,

    where ``p = V dz/dx``, ``q = V dz/dy_north`` are the exaggerated slopes, ``A`` the sun
    azimuth clockwise from north, ``e`` the sun elevation above the horizon and ``V``
    the vertical exaggeration. Cast shadows are not traced.

    Parameters
    ----------
    elevation_m : (n_rows, n_cols) array_like
        Elevation [m].
    pixel_size_m : float
        Grid spacing [m], > 0.
    azimuth_deg : float, keyword-only
        Sun azimuth, clockwise from north (up) [deg], any real value.
    elevation_deg : float, keyword-only
        Sun elevation above the horizon [deg], in (0, 90].
    vertical_exaggeration : float, keyword-only
        Factor applied to the elevations [dimensionless], >= 0.
    periodic : bool, keyword-only
        Periodic gradients across the edges (see :func:`slope_components`).

    Returns
    -------
    shade : (n_rows, n_cols) float64 ndarray
        Brightness in [0, 1]; a flat surface has ``sin(e)``.

    Raises
    ------
    UserError
        If an angle or the exaggeration is out of range.

    References
    ----------
    .. [1] Horn, B. K. P. (1981). Hill shading and the reflectance map.
       Proc. IEEE, 69(1), 14-47. doi:10.1109/PROC.1981.11918

    Examples
    --------
    >>> round(float(hillshade(np.zeros((4, 4)), 1.0, elevation_deg=30.0)[0, 0]), 12)
    0.5
    """
    check_lighting(azimuth_deg, elevation_deg, vertical_exaggeration)
    dz_dx, dz_dy_north = slope_components(elevation_m, pixel_size_m, periodic=periodic)
    p = vertical_exaggeration * dz_dx
    q = vertical_exaggeration * dz_dy_north
    az = np.deg2rad(azimuth_deg)
    el = np.deg2rad(elevation_deg)
    # Sun unit vector (east, north, up); surface normal (-p, -q, 1) / sqrt(1 + p^2 + q^2).
    sun_east = np.sin(az) * np.cos(el)
    sun_north = np.cos(az) * np.cos(el)
    sun_up = np.sin(el)
    shade = (-p * sun_east - q * sun_north + sun_up) / np.sqrt(1.0 + p * p + q * q)
    return np.clip(shade, 0.0, 1.0)


__all__ = ["slope_components", "check_lighting", "hillshade"]
