"""Opening what a counter may see, and exporting what they marked.

Pure Python (no Qt, no napari). Owns: loading a counting package (``dem.tif`` +
``surface.json``) or a bare single-band TIFF DEM, with the blindness checks (a truth
table or an engine run directory is refused, with the reason); and the export of a
session to the counts CSV and to craterstats' ``.diam`` format. The TIFF, JSON and
counts formats themselves belong to :mod:`ctem.io`, which this module uses.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from counting.session import SurfaceInfo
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
    surface: SurfaceInfo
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
        Pixel size [m] of a bare DEM without ``surface.json``; ignored otherwise. A
        bare DEM is taken as non-periodic, with ``surface_id`` its file name stem.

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
        meta = ctem_io.read_surface_json(json_path)
        if tuple(meta["shape"]) != elevation_m.shape:
            raise UserError(f"surface.json: {json_path} gives shape {meta['shape']} but "
                            f"{dem_path.name} is {list(elevation_m.shape)}")
        surface = SurfaceInfo.from_meta(meta)
        is_package = dem_path.name == "dem.tif"
    else:
        if pixel_size_m is None:
            raise UserError(f"pixel_size_m: {dem_path.name} has no surface.json beside it; "
                            "give its pixel size in metres (> 0)")
        if not (isinstance(pixel_size_m, (int, float)) and math.isfinite(pixel_size_m)
                and pixel_size_m > 0):
            raise UserError(f"pixel_size_m: must be > 0 (got {pixel_size_m!r})")
        surface = SurfaceInfo(surface_id=dem_path.stem, pixel_size_m=float(pixel_size_m),
                              shape=elevation_m.shape, periodic=False)
        is_package = False
    return CountingPackage(directory=dem_path.parent, dem_path=dem_path,
                           elevation_m=elevation_m, surface=surface, is_package=is_package)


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


def export_diam(session, path) -> Path:
    """Write a session's marks to a craterstats ``.diam`` file (atomically); return the path.

    The area is the whole surface (:attr:`SurfaceInfo.area_m2`); every crater counts
    fully (no ``fraction`` column), as on a periodic grid no crater is cut by an edge.
    """
    path = Path(path)
    comments = [f"surface_id: {session.surface.surface_id}", f"counter: {session.counter}",
                f"num_marks: {len(session)}"]
    text = diam_text([m.diameter_m for m in session.marks], session.surface.area_m2,
                     comment_lines=comments)
    ctem_io.atomic_write_text(path, text)
    return path


def export_counts(session, path) -> Path:
    """Write a session's marks to a counts CSV at `path` (atomically); return the path."""
    path = Path(path)
    ctem_io.write_counts(path, session.to_table())
    return path


__all__ = [
    "RUN_ONLY_FILES", "TRUTH_MARKER_COLUMNS", "CountingPackage", "refuse_truth", "load_package",
    "diam_text", "export_diam", "export_counts",
]
