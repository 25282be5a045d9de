"""Shaded relief of a DEM, as a counter sees it: re-exported from :mod:`ctem.hillshade`.

The one hillshade of the toolkit lives in ``ctem`` so that the plugin and the automatic
detectors of :mod:`calibration.detectors` (which may not import ``counting``) share it.
This module adds what the plugin's sliders need: the same shading re-lit fast
(:class:`HillshadeRenderer`) and the contrast limits from a subsample.
"""

import numpy as np

from ctem.hillshade import check_lighting, hillshade, slope_components

class HillshadeRenderer:
    """The hillshade of one DEM, re-lit fast: slopes computed once per exaggeration.

    A sun step costs three multiply-adds per pixel instead of the gradients and a
    square root: ``I = max(0, (-sin A cos e) p n + (-cos A cos e) q n + sin e n)`` with
    ``n = 1 / sqrt(1 + p^2 + q^2)`` kept from the last call (:func:`hillshade`'s
    formula, Horn 1981), in float32, which is what the display takes. Agrees with
    :func:`hillshade` to float32 rounding (~1e-7).

    The arguments `elevation_m` [m], `pixel_size_m` [m] and `periodic` are those of
    :func:`hillshade`.
    """

    def __init__(self, elevation_m, pixel_size_m, *, periodic=True):
        self._slopes = slope_components(elevation_m, pixel_size_m, periodic=periodic)
        self._exaggeration = None
        self._terms = None

    def render(self, *, azimuth_deg=315.0, elevation_deg=45.0, vertical_exaggeration=1.0):
        """The shaded relief in [0, 1], float32 (arguments as :func:`hillshade`)."""
        check_lighting(azimuth_deg, elevation_deg, vertical_exaggeration)
        if self._exaggeration != vertical_exaggeration:
            p = vertical_exaggeration * self._slopes[0]
            q = vertical_exaggeration * self._slopes[1]
            n = 1.0 / np.sqrt(1.0 + p * p + q * q)
            self._terms = ((p * n).astype(np.float32), (q * n).astype(np.float32),
                           n.astype(np.float32))
            self._exaggeration = vertical_exaggeration
        pn, qn, n = self._terms
        az, el = np.deg2rad(azimuth_deg), np.deg2rad(elevation_deg)
        shade = np.float32(-np.sin(az) * np.cos(el)) * pn
        shade += np.float32(-np.cos(az) * np.cos(el)) * qn
        shade += np.float32(np.sin(el)) * n
        return np.clip(shade, 0.0, 1.0, out=shade)


#: Pixels sampled for the contrast percentiles of a large image: a regular subsample of
#: about this many (every k-th row and column) gives the clip limits to ~0.1 % in rank.
CONTRAST_SAMPLE_PIXELS = 250_000


def contrast_limits(shade, clip_percent):
    """``(lo, hi)``: the `clip_percent` and ``100 - clip_percent`` percentiles of `shade`.

    Images above :data:`CONTRAST_SAMPLE_PIXELS` use every k-th row and column; ``(0, 1)``
    if the limits coincide (a flat image).
    """
    shade = np.asarray(shade)
    k = max(1, int(np.sqrt(shade.size / CONTRAST_SAMPLE_PIXELS)))
    lo, hi = np.percentile(shade[::k, ::k], [clip_percent, 100.0 - clip_percent])
    if not hi > lo:
        return 0.0, 1.0
    return float(lo), float(hi)


__all__ = ["slope_components", "hillshade", "HillshadeRenderer", "contrast_limits",
           "CONTRAST_SAMPLE_PIXELS"]
