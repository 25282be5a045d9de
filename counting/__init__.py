"""Blind crater counting: the napari plugin's pure parts (sessions, geometry, shading, io).

The napari adapters (``counting._widget``, ``_reader``, ``_sample_data`` and
``napari.yaml``) are loaded by napari through the manifest, never from here, so
``import counting`` needs neither Qt nor napari. A counted surface is described by
:class:`ctem.io.SurfaceMeta` (its ``surface.json``), the one surface description of the
toolkit.
"""

from counting.geometry import (
    CollinearPointsError,
    circle_from_centre_and_rim,
    circle_through_three_points,
)
from counting.hillshade import hillshade, slope_components
from counting.io import (
    CountingPackage,
    diam_text,
    export_counts,
    export_diam,
    load_package,
    refuse_truth,
)
from counting.session import CountingSession, Mark, min_countable_diameter_m, validate_counter_name

__all__ = [
    "CollinearPointsError", "circle_from_centre_and_rim", "circle_through_three_points",
    "hillshade", "slope_components", "CountingPackage", "diam_text", "export_counts",
    "export_diam", "load_package", "refuse_truth", "CountingSession", "Mark",
    "min_countable_diameter_m", "validate_counter_name",
]
