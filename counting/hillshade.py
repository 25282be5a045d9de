"""Shaded relief of a DEM, as a counter sees it: re-exported from :mod:`ctem.hillshade`.

The one hillshade of the toolkit lives in ``ctem`` so that the plugin and the automatic
detectors of :mod:`calibration.detectors` (which may not import ``counting``) share it.
"""

from ctem.hillshade import hillshade, slope_components

__all__ = ["slope_components", "hillshade"]
