"""Opening what a counter may see, and exporting what they marked.

Pure Python (no Qt, no napari). Owns: loading a counting package (``dem.tif`` +
``surface.json``) or a bare single-band TIFF DEM, with the blindness checks (a truth
table or an engine run directory is refused, with the reason); and the export of a
session to the counts CSV and to craterstats' ``.diam`` and ``.scc`` formats; the pixel
size of a GeoTIFF DEM from its tags. The TIFF, JSON and counts formats themselves belong
to :mod:`ctem.io`, which this module uses.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ctem import io as ctem_io
from ctem.errors import UserError

#: Names of files that only an engine run directory holds (interfaces.md "Files").
RUN_ONLY_FILES = ("truth.csv", "config.toml")

#: Columns that identify a truth (or matches) table: a counter must never see them.
TRUTH_MARKER_COLUMNS = ("crater_id", "formed_index", "p_score", "countable")


@dataclass(frozen=True, kw_only=True)
class CountingPackage:
    """A surface opened for counting: the elevation and what the session needs.

    Holds nothing of the truth: a package is ``dem.tif`` and ``surface.json`` only.
    """

    directory: Path
    """Folder the counts files go to (the package folder, or the DEM's folder)."""
    dem_path: Path
    """The elevation TIFF."""
    elevation_m: np.ndarray
    """Elevation [m], float64 ``(n_rows, n_cols)``."""
    surface: ctem_io.SurfaceMeta
    """Surface identity, pixel size, shape, periodicity, smallest countable size."""
    is_package: bool
    """True for a counting package, False for a bare DEM."""


def refuse_truth(path) -> None:
    """Raise :class:`UserError` if `path` is, or lies in, something that reveals the truth.

    Refused: a ``truth.csv`` (or any CSV with truth columns such as ``crater_id``), and
    a run directory, i.e. a folder holding ``truth.csv`` or ``config.toml``
    (:func:`ctem.io.looks_like_run_directory`), or any file inside one.

    Examples
    --------
    >>> refuse_truth("truth.csv")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ctem.errors.UserError: PKG_DIR: truth.csv is a truth table; ...
    """
    path = Path(path)
    hint = "make a counting package with `ctem package RUN_DIR --out PKG_DIR` and open that"
    if path.name.lower() == "truth.csv" or _csv_has_truth_columns(path):
        raise UserError(f"PKG_DIR: {path.name} is a truth table; counting is blind, the plugin "
                        f"never opens the truth; {hint}")
    folder = path if path.is_dir() else path.parent
    if ctem_io.looks_like_run_directory(folder):
        found = [n for n in RUN_ONLY_FILES if (folder / n).exists()]
        raise UserError(f"PKG_DIR: {folder} is an engine run directory (it holds "
                        f"{' and '.join(found)}); counting is blind; {hint}")


def _csv_has_truth_columns(path: Path) -> bool:
    if path.suffix.lower() != ".csv" or not path.is_file():
        return False
    with open(path, encoding="utf-8", errors="replace") as fh:
        header = fh.readline()
    columns = {c.strip().strip('"') for c in header.split(",")}
    return any(c in columns for c in TRUTH_MARKER_COLUMNS)


def load_package(path, *, pixel_size_m=None) -> CountingPackage:
    """Open a counting package folder, its ``dem.tif``, or any single-band TIFF DEM.

    Parameters
    ----------
    path : path-like
        A package folder (``dem.tif`` + ``surface.json``), a package's ``dem.tif``, or a
        ``.tif``/``.tiff`` DEM. A DEM with a ``surface.json`` beside it whose ``shape``
        matches takes its pixel size and identity from there.
    pixel_size_m : float, keyword-only
        Pixel size [m] of a bare DEM without ``surface.json``; ignored otherwise. Without
        it, a GeoTIFF's tags give it (:func:`geotiff_pixel_size_m`). A bare DEM is taken
        as non-periodic, with ``surface_id`` its file name stem.

    Returns
    -------
    CountingPackage

    Raises
    ------
    UserError
        A truth table or run directory (see :func:`refuse_truth`); a folder without
        ``dem.tif`` or ``surface.json``; an unreadable DEM or ``surface.json``; a DEM
        whose shape differs from ``surface.json``; a bare DEM without `pixel_size_m`.
    """
    path = Path(path)
    if not path.exists():
        raise UserError(f"PKG_DIR: {path} does not exist")
    refuse_truth(path)
    if path.is_dir():
        dem_path, json_path = path / "dem.tif", path / "surface.json"
        missing = [p.name for p in (dem_path, json_path) if not p.exists()]
        if missing:
            raise UserError(f"PKG_DIR: {path} is not a counting package (no {' or '.join(missing)};"
                            " a package holds dem.tif and surface.json)")
    else:
        if path.suffix.lower() not in (".tif", ".tiff"):
            raise UserError(f"PKG_DIR: {path.name} is neither a package folder nor a .tif DEM")
        dem_path, json_path = path, path.parent / "surface.json"
    elevation_m = ctem_io.read_dem(dem_path)
    if json_path.exists():
        surface = (ctem_io.SurfaceMeta.from_package(path) if path.is_dir()
                   else ctem_io.SurfaceMeta.read(json_path))
        if tuple(surface.shape) != elevation_m.shape:
            raise UserError(f"surface.json: {json_path} gives shape {list(surface.shape)} but "
                            f"{dem_path.name} is {list(elevation_m.shape)}")
        is_package = dem_path.name == "dem.tif"
    else:
        if pixel_size_m is None:
            pixel_size_m, why_not = geotiff_pixel_size_m(dem_path)
            if pixel_size_m is None:
                raise UserError(f"pixel_size_m: {dem_path.name} has no surface.json beside it "
                                f"and {why_not}; give its pixel size in metres (> 0)")
        if not (isinstance(pixel_size_m, (int, float)) and math.isfinite(pixel_size_m)
                and pixel_size_m > 0):
            raise UserError(f"pixel_size_m: must be > 0 (got {pixel_size_m!r})")
        surface = ctem_io.SurfaceMeta(surface_id=dem_path.stem, pixel_size_m=float(pixel_size_m),
                                      shape=elevation_m.shape, periodic=False)
        is_package = False
    return CountingPackage(directory=dem_path.parent, dem_path=dem_path,
                           elevation_m=elevation_m, surface=surface, is_package=is_package)


#: GeoTIFF keys (GeoTIFF 1.1, OGC 19-008r4, section 7 and annex B): the model type and the
#: linear units of a projected CRS, and the values that matter here.
GT_MODEL_TYPE_KEY = 1024
PROJ_LINEAR_UNITS_KEY = 3076
MODEL_TYPE_PROJECTED = 1
#: EPSG linear units -> metres: metre, foot, US survey foot, kilometre.
LINEAR_UNITS_M = {9001: 1.0, 9002: 0.3048, 9003: 1200.0 / 3937.0, 9036: 1000.0}
#: TIFF tags of GeoTIFF: ModelPixelScaleTag and GeoKeyDirectoryTag.
MODEL_PIXEL_SCALE_TAG = 33550
GEO_KEY_DIRECTORY_TAG = 34735


def geotiff_pixel_size_m(path):
    """Pixel size [m] of a GeoTIFF DEM from its tags, or ``None`` and the reason why not.

    The size is ``ModelPixelScaleTag``'s x scale in the linear units of a projected CRS
    (``GTModelTypeGeoKey = 1``), converted to metres by ``ProjLinearUnitsGeoKey``
    (:data:`LINEAR_UNITS_M`; a projected CRS without that key is taken as metres, as
    nearly all are). Refused: no scale tag, a geographic CRS (degrees are no length),
    other units, non-square pixels.

    Returns
    -------
    pixel_size_m : float or None
    reason : str
        ``""`` when a size was found, else why not (for the one-line message).
    """
    import tifffile

    try:
        with tifffile.TiffFile(path) as tif:
            tags = tif.pages[0].tags
            scale = tags.get(MODEL_PIXEL_SCALE_TAG)
            keys = tags.get(GEO_KEY_DIRECTORY_TAG)
            scale = None if scale is None else tuple(float(v) for v in scale.value)
            keys = None if keys is None else tuple(int(v) for v in keys.value)
    except Exception as exc:  # tifffile raises several types for bad files
        return None, f"is not a readable TIFF ({exc.__class__.__name__})"
    if scale is None:
        return None, "has no GeoTIFF ModelPixelScale tag"
    geokeys = {keys[i]: keys[i + 3] for i in range(4, len(keys) - 3, 4)
               if keys[i + 1] == 0} if keys else {}
    model = geokeys.get(GT_MODEL_TYPE_KEY)
    if model != MODEL_TYPE_PROJECTED:
        kind = {2: "geographic (degrees)", 3: "geocentric", None: "not given"}.get(model, str(model))
        return None, f"its GeoTIFF model type is {kind}, not a projected CRS in metres"
    units = geokeys.get(PROJ_LINEAR_UNITS_KEY, 9001)
    if units not in LINEAR_UNITS_M:
        return None, f"its GeoTIFF linear units (EPSG {units}) are not metres or feet"
    sx, sy = abs(scale[0]), abs(scale[1])
    if not (math.isfinite(sx) and sx > 0 and math.isclose(sx, sy, rel_tol=1e-6)):
        return None, f"its GeoTIFF pixels are not square and > 0 (scale {sx:g} x {sy:g})"
    return sx * LINEAR_UNITS_M[units], ""


def diam_text(diameters_m, area_m2, *, comment_lines=()) -> str:
    """The text of a craterstats ``.diam`` crater list.

    The format read by craterstats' ``Cratercount.ReadDiamFile`` (Michael, craterstats,
    ``src/craterstats/Cratercount.py`` and ``sample/sample.diam``, "new format introduced
    2014.03.04"): ``#`` comment lines, ``area = <km^2>``, then a table
    ``crater = {diameter`` with one diameter [km] per line, closed by ``}``. Diameters
    are written largest first, with 10 significant digits.

    Parameters
    ----------
    diameters_m : array_like
        Crater diameters [m], > 0.
    area_m2 : float
        Counted area [m^2], > 0.
    comment_lines : sequence of str, keyword-only
        Extra lines for the header (each is prefixed with ``# ``).

    Returns
    -------
    str

    Examples
    --------
    >>> print(diam_text([1500.0, 250.0], 4.0e6))
    # craterstats crater list (.diam), written by the ctem counting plugin
    # area, km^2
    area = 4
    #
    # diameter, km
    crater = {diameter
    1.5
    0.25
    }
    <BLANKLINE>
    """
    d_m = np.asarray(diameters_m, dtype=float).reshape(-1)
    if d_m.size and not np.all(np.isfinite(d_m) & (d_m > 0)):
        raise UserError("diameter_m: every diameter must be a finite number > 0")
    if not (math.isfinite(area_m2) and area_m2 > 0):
        raise UserError(f"area_m2: must be > 0 (got {area_m2!r})")
    lines = ["# craterstats crater list (.diam), written by the ctem counting plugin"]
    lines += [f"# {line}" for line in comment_lines]
    lines += ["# area, km^2", f"area = {area_m2 / 1e6:.10g}", "#", "# diameter, km",
              "crater = {diameter"]
    lines += [f"{d_km:.10g}" for d_km in np.sort(d_m)[::-1] / 1e3]
    lines += ["}"]
    return "\n".join(lines) + "\n"


def _export_comments(session, marks):
    polygon = session.area_polygon_m
    area = ("the whole surface" if polygon is None
            else f"a polygon of {len(polygon)} vertices (x_m, y_m): "
                 + " ".join(f"({x:.6g}, {y:.6g})" for x, y in polygon))
    return [f"surface_id: {session.surface.surface_id}", f"counter: {session.counter}",
            f"counting area: {area}",
            f"num_marks: {len(marks)} with their centre in the area (of {len(session)})"]


def export_diam(session, path) -> Path:
    """Write a session's marks to a craterstats ``.diam`` file (atomically); return the path.

    The area is the session's counting area (:attr:`CountingSession.area_m2`: its
    polygon, else the whole surface) and the craters those whose centre lies in it
    (:meth:`CountingSession.in_area`), each counting fully (no ``fraction`` column).
    """
    path = Path(path)
    marks = session.in_area()
    text = diam_text([m.diameter_m for m in marks], session.area_m2,
                     comment_lines=_export_comments(session, marks))
    ctem_io.atomic_write_text(path, text)
    return path


#: Mean radius of the Moon [m] (IAU WG 2015, Archinal et al. 2018, Celest. Mech. Dyn.
#: Astr. 130, 22): the sphere an ``.scc`` export maps the flat surface onto by default.
MOON_RADIUS_M = 1737.4e3


def scc_text(marks, boundary_m, area_m2, *, body_radius_m=MOON_RADIUS_M, comment_lines=()) -> str:
    """The text of a craterstats spatial crater count (``.scc``).

    The format of craterstats' ``Spatialcount.readSCCfile`` and ``Cratercount.ReadSCCfile``
    (Michael, craterstats 3, ``src/craterstats/Spatialcount.py`` and
    ``sample/sample.scc``; the files of CraterTools, Kneissl et al. 2011, PSS 59, 1243):
    ``#`` comments; ``a_axis_radius``, ``b_axis_radius``, ``c_axis_radius = <km>``; the
    table ``unit_boundary = {vertex, sub_area, tag, lon, lat`` of one outer (``ext``)
    ring, closed by repeating its first vertex; ``Total_area = <km^2>``; and the table
    ``crater = {diam, fraction, lon, lat`` (diameter [km], fraction 1, centre [deg]).

    The flat surface is laid on a sphere of radius `body_radius_m` at longitude and
    latitude 0 by the equirectangular map ``lon = x / R``, ``lat = -y / R`` (radians;
    north is up, y grows downwards). The sphere's area element is ``cos(lat)`` times the
    map's, so craterstats' spherical area of the boundary is the planar ``Total_area``
    to within ``(L / R)^2 / 2`` for a surface of side ``L``: 1.7e-7 for 1 km on the
    Moon, 6e-14 for a 0.6 m sandbox.

    Parameters
    ----------
    marks : sequence of Mark
        The craters (their ``x_m``, ``y_m``, ``diameter_m``).
    boundary_m : sequence of (x_m, y_m)
        The counting area's vertices [m], 3 or more.
    area_m2 : float
        Its area [m^2].
    body_radius_m : float, keyword-only
        Radius of the sphere [m].
    """
    if not (math.isfinite(body_radius_m) and body_radius_m > 0):
        raise UserError(f"body_radius_m: must be > 0 (got {body_radius_m!r})")
    if not (math.isfinite(area_m2) and area_m2 > 0):
        raise UserError(f"area_m2: must be > 0 (got {area_m2!r})")
    ring = [(float(x), float(y)) for x, y in boundary_m]
    if len(ring) < 3:
        raise UserError(f"boundary_m: needs at least 3 vertices (got {len(ring)})")
    ring.append(ring[0])
    r_km = body_radius_m / 1e3

    def lon_lat(x_m, y_m):
        return math.degrees(x_m / body_radius_m), math.degrees(-y_m / body_radius_m)

    lines = ["# Spatial crater count", "# written by the ctem counting plugin"]
    lines += [f"# {line}" for line in comment_lines]
    lines += ["#", "# Ellipsoid axes:"]
    lines += [f"{axis}_axis_radius = {r_km:.10g} <km>" for axis in "abc"]
    lines += ["#", "# area_shapes:", "unit_boundary = {vertex, sub_area, tag, lon, lat"]
    for i, (x, y) in enumerate(ring, start=1):
        lon, lat = lon_lat(x, y)
        lines.append(f"{i}\t1\text\t{lon:.15f}\t{lat:.15f}")
    lines += ["}", "#", f"Total_area = {area_m2 / 1e6:.10g} <km^2>", "#", "# crater_diameters:",
              "crater = {diam, fraction, lon, lat"]
    for m in sorted(marks, key=lambda m: -m.diameter_m):
        lon, lat = lon_lat(m.x_m, m.y_m)
        lines.append(f"{m.diameter_m / 1e3:.10g}\t1\t{lon:.15f}\t{lat:.15f}")
    lines += ["}"]
    return "\n".join(lines) + "\n"


def export_scc(session, path, *, body_radius_m=MOON_RADIUS_M) -> Path:
    """Write a session's marks in its counting area to a craterstats ``.scc`` (atomically).

    The boundary is the counting polygon, else the surface's outline (pixel edges); the
    craters those whose centre lies in it (see :func:`scc_text`).
    """
    path = Path(path)
    s = session.surface
    half = s.pixel_size_m / 2.0
    width_m, height_m = s.side_m
    boundary = session.area_polygon_m or [(-half, -half), (width_m - half, -half),
                                          (width_m - half, height_m - half),
                                          (-half, height_m - half)]
    marks = session.in_area()
    text = scc_text(marks, boundary, session.area_m2, body_radius_m=body_radius_m,
                    comment_lines=_export_comments(session, marks))
    ctem_io.atomic_write_text(path, text)
    return path


def export_counts(session, path) -> Path:
    """Write a session's marks to a counts CSV at `path` (atomically); return the path."""
    path = Path(path)
    ctem_io.write_counts(path, session.to_table())
    return path


__all__ = [
    "RUN_ONLY_FILES", "TRUTH_MARKER_COLUMNS", "MOON_RADIUS_M", "CountingPackage", "refuse_truth",
    "load_package", "geotiff_pixel_size_m", "diam_text", "export_diam", "scc_text", "export_scc",
    "export_counts",
]
