"""Calibration of the countability model against crater counts (Minton et al. 2015, Section 2.4).

Modules: :mod:`calibration.match` (marks to craters), :mod:`calibration.curves`
(fitting p_d and p_sigma), :mod:`calibration.metrics` (reliability, Brier score,
completeness), :mod:`calibration.synthetic` (oracle and image counters),
:mod:`calibration.plots` (figures), :mod:`calibration.pipeline` (the loop).
Imports from ``ctem`` only its schemas, readers and countability curves; never
napari, Qt or ``counting``. Submodules are imported on use, so this is light.
"""

__all__ = ["match", "curves", "metrics", "synthetic", "plots", "pipeline"]

from calibration.pipeline import calibrate  # noqa: E402  (the one call ctem demo makes)

__all__ = [*__all__, "calibrate"]
