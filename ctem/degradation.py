"""Terrain degradation: variable-coefficient diffusion and slope collapse on a :class:`Surface`.

* :func:`diffuse_surface`: the explicit, flux-form diffusion of MRF15 Section 2.3.3
  (``dz/dt = div(K_d grad z)``, second-order central differences, stable sub-steps,
  periodic; :mod:`ctem._kernels.diffusion`). The ejecta-blanketing diffusion of each new
  crater (``K_d = 2.5 b_e l_px``) runs inside :func:`ctem.ejecta.emplace_ejecta` on the
  crater's window; this wrapper applies any coefficient field to the whole grid.
* :func:`collapse_slopes`: slopes steeper than the angle of repose (critical tangent 0.7,
  v1.1 ``CRITSLP``) relax, conserving volume, until none exceeds it
  (:mod:`ctem._kernels.collapse`).
* :func:`diffuse_periodic`: exact spectral diffusion of the whole periodic grid by a
  given ``K t`` (the aggregated degradation of sub-resolution craters and the background
  diffusivity, applied at each tally by the run loop).
"""

import numpy as np

from ctem._kernels import collapse as _collapse
from ctem._kernels import diffusion as _diffusion
from ctem._kernels import stamp as _stamp
from ctem.errors import UserError
from ctem.surface import Surface

#: Critical slope (tangent of the angle of repose, ~35 deg) (v1.1 ``CRITSLP``; ctem-as-coded 2.6).
CRITICAL_TANGENT = 0.7
#: Collapse stops when no link's excess height exceeds this fraction of a pixel.
COLLAPSE_TOLERANCE_PX = 1e-6
#: Default bound on collapse passes per call (the v1.1 code allowed 1000 D_px).
MAX_NUM_COLLAPSE_ITER = 100000


def _whole_grid_spec(n):
    spec = np.zeros(_stamp.WIN_SIZE, dtype=np.int64)
    spec[_stamp.WIN_N] = n
    spec[_stamp.WIN_HEIGHT] = n
    spec[_stamp.WIN_WIDTH] = n
    return spec


def diffuse_surface(surface: Surface, diffusivity_m2) -> int:
    """Diffuse the whole periodic grid for one time unit; modifies `surface` in place.

    Parameters
    ----------
    surface : Surface
    diffusivity_m2 : float or ndarray (n, n)
        ``K_d`` times the duration [m^2], >= 0 (spatially variable allowed).

    Returns
    -------
    num_substeps : int
    """
    n = surface.grid_size
    kappa = np.broadcast_to(np.asarray(diffusivity_m2, dtype=float), (n, n))
    if not np.all(np.isfinite(kappa)) or np.any(kappa < 0):
        raise UserError("diffusivity_m2: must be finite and >= 0")
    kappa_px2 = np.ascontiguousarray(kappa / surface.pixel_size_m**2)
    return int(_diffusion.diffuse_window(surface.elevation_m, _whole_grid_spec(n), kappa_px2, np.empty((2, n, n))))


def collapse_slopes(surface: Surface, *, x_m=None, y_m=None, reach_m=None, critical_tangent=CRITICAL_TANGENT,
                    max_num_iter=MAX_NUM_COLLAPSE_ITER) -> int:
    """Relax slopes steeper than `critical_tangent`; modifies `surface` in place.

    Works on the window within `reach_m` of ``(x_m, y_m)`` (plus one pixel), or on the
    whole grid when those are not given. Volume is conserved to rounding.

    Returns
    -------
    num_iter : int
        Passes made; equal to `max_num_iter` only if the bound stopped it.
    """
    if not critical_tangent > 0:
        raise UserError(f"critical_tangent: must be > 0 (got {critical_tangent!r})")
    if not (int(max_num_iter) == max_num_iter and max_num_iter >= 1):
        raise UserError(f"max_num_iter: must be an integer >= 1 (got {max_num_iter!r})")
    n, pix = surface.grid_size, surface.pixel_size_m
    if x_m is None:
        spec = _whole_grid_spec(n)
    else:
        if reach_m is None or not reach_m > 0:
            raise UserError(f"reach_m: must be > 0 with x_m, y_m (got {reach_m!r})")
        spec = np.zeros(_stamp.WIN_SIZE, dtype=np.int64)
        _stamp.window_spec(spec, n, pix, float(surface.wrap_m(x_m)), float(surface.wrap_m(y_m)), float(reach_m), 1)
    work = np.empty((3, int(spec[_stamp.WIN_HEIGHT]), int(spec[_stamp.WIN_WIDTH])))
    return int(_collapse.collapse_window(surface.elevation_m, surface.ejecta_thickness_m, spec, pix,
                                         float(critical_tangent), COLLAPSE_TOLERANCE_PX * pix,
                                         int(max_num_iter), work))


def max_slope(surface: Surface) -> float:
    """Steepest of the 8-neighbour slopes on the grid (faces and diagonals) [dimensionless]."""
    z, pix = surface.elevation_m, surface.pixel_size_m
    best = 0.0
    for shift, length in (((0, 1), 1.0), ((1, 0), 1.0), ((1, 1), np.sqrt(2.0)), ((1, -1), np.sqrt(2.0))):
        best = max(best, float(np.max(np.abs(np.roll(z, shift, axis=(0, 1)) - z))) / (length * pix))
    return best


def diffuse_periodic(elevation_m: np.ndarray, pixel_size_m: float, kt_m2: float) -> None:
    """Diffuse a periodic grid exactly by ``K t = kt_m2`` [m^2]; modifies it in place.

    Solves ``dz/dt = K laplacian(z)`` spectrally: each Fourier mode of wavenumber
    ``k`` is multiplied by ``exp(-K t |k|^2)``, the exact solution on the torus for the
    discrete-Fourier representation. The mean elevation is conserved exactly.

    Examples
    --------
    >>> z = np.zeros((8, 8)); z[0, 0] = 1.0
    >>> diffuse_periodic(z, 1.0, 0.5); round(float(z.sum()), 12)
    1.0
    """
    if not kt_m2 > 0:
        return
    n = elevation_m.shape[0]
    spec = np.fft.rfft2(elevation_m)
    elevation_m[...] = np.fft.irfft2(spec * _diffusion_filter(n, kt_m2 / pixel_size_m**2), s=elevation_m.shape)


def _diffusion_filter(n, kt_px2):
    """``exp(-K t |k|^2)`` on the rfft2 grid of an n x n periodic grid, K t in px^2."""
    ky = 2.0 * np.pi * np.fft.fftfreq(n)
    kx = 2.0 * np.pi * np.fft.rfftfreq(n)
    return np.exp(-kt_px2 * (ky[:, None] ** 2 + kx[None, :] ** 2))


__all__ = ["CRITICAL_TANGENT", "COLLAPSE_TOLERANCE_PX", "MAX_NUM_COLLAPSE_ITER", "diffuse_surface",
           "collapse_slopes", "max_slope", "diffuse_periodic"]
