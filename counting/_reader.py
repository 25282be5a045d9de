"""napari reader: counting packages and single-band TIFF DEMs, as hillshade + elevation layers.

A thin adapter over :func:`counting.io.load_package` (which refuses truth tables and run
directories, saying why) and :func:`counting.hillshade.hillshade`. Layers are scaled by
the pixel size, so napari's world coordinates are metres ``(y_m, x_m)``.
"""

from __future__ import annotations

from pathlib import Path

from counting.hillshade import hillshade
from counting.io import load_package
from ctem.errors import UserError

#: Metadata key that marks a layer as belonging to the counting plugin.
METADATA_KEY = "ctem_counting"
HILLSHADE_LAYER = "hillshade"
ELEVATION_LAYER = "elevation [m]"


def get_reader(path):
    """npe2 ``get_reader``: the reader for a package folder, a TIFF DEM or a truth CSV.

    A ``*.csv`` (e.g. ``truth.csv``) and a run directory are accepted only so that
    reading them raises the plugin's explanation instead of napari's "no reader".
    """
    if isinstance(path, (list, tuple)):
        if len(path) != 1:
            return None
        path = path[0]
    p = Path(path)
    if p.is_dir() or p.suffix.lower() in (".tif", ".tiff", ".csv"):
        return read_package
    return None


def read_package(path):
    """Read a package or DEM into napari layer-data tuples (UserError if refused)."""
    if isinstance(path, (list, tuple)):
        path = path[0]
    try:
        package = load_package(path)
    except UserError as exc:
        if not str(exc).startswith("pixel_size_m:"):
            raise
        pixel_size_m = _ask_pixel_size(Path(path))
        if pixel_size_m is None:
            raise
        package = load_package(path, pixel_size_m=pixel_size_m)
    return package_layer_data(package)


def _ask_pixel_size(path):
    """Ask for a bare DEM's pixel size in a dialog, if a Qt application runs; else None."""
    try:
        from qtpy.QtWidgets import QApplication, QInputDialog
    except ImportError:
        return None
    if QApplication.instance() is None:
        return None
    value, ok = QInputDialog.getDouble(
        None, "Pixel size", f"{path.name} has no surface.json.\nPixel size [m]:", 1.0, 1e-6, 1e6, 6)
    return float(value) if ok else None


def package_layer_data(package, *, azimuth_deg=315.0, elevation_deg=45.0,
                       vertical_exaggeration=1.0):
    """Layer-data tuples for a :class:`counting.io.CountingPackage`: hillshade, then elevation.

    The elevation layer starts hidden; both carry ``metadata[METADATA_KEY]`` with the DEM
    path, so the dock widget can adopt a package opened through the reader.
    """
    s = package.surface
    scale = (s.pixel_size_m, s.pixel_size_m)
    units = ("m", "m")
    shade = hillshade(package.elevation_m, s.pixel_size_m, azimuth_deg=azimuth_deg,
                      elevation_deg=elevation_deg, vertical_exaggeration=vertical_exaggeration,
                      periodic=s.periodic)
    info = {"dem_path": str(package.dem_path), "pixel_size_m": s.pixel_size_m,
            "surface_id": s.surface_id, "periodic": s.periodic}
    return [
        (shade, {"name": HILLSHADE_LAYER, "scale": scale, "colormap": "gray", "units": units,
                 "contrast_limits": (0.0, 1.0),
                 "metadata": {METADATA_KEY: {**info, "role": "hillshade"}}}, "image"),
        (package.elevation_m, {"name": ELEVATION_LAYER, "scale": scale, "colormap": "gist_earth", "units": units,
                               "visible": False, "opacity": 0.6,
                               "metadata": {METADATA_KEY: {**info, "role": "elevation"}}}, "image"),
    ]
