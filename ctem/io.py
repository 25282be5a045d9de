"""Reading and writing the files that cross package boundaries (interfaces.md).

Owns: atomic writes, ``dem.tif`` (32-bit float elevation in metres), ``surface.json``,
``truth.csv`` and the counts CSV. Every reader validates what it reads and raises a
one-line :class:`ctem.errors.UserError` naming the file and the field; nothing is
dropped silently. Owns no physics.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from pathlib import Path

import numpy as np

from ctem.catalog import COUNTS, COUNTS_COLUMNS, COUNTS_OPTIONAL, TRUTH_COLUMNS
from ctem.errors import UserError


def atomic_write_bytes(path, data: bytes) -> None:
    """Write `data` to `path` atomically: temporary file in the same folder, flush,
    fsync, then ``os.replace``. A reader sees the old file or the new one, never a
    partial one, even if the process is killed mid-write."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    try:  # make the rename itself durable
        dfd = os.open(path.parent, os.O_RDONLY)
        try:
            os.fsync(dfd)
        finally:
            os.close(dfd)
    except OSError:
        pass


def atomic_write_text(path, text: str) -> None:
    """Write `text` (UTF-8) to `path` atomically (see :func:`atomic_write_bytes`)."""
    atomic_write_bytes(path, text.encode("utf-8"))


# ----------------------------------------------------------------------------- DEM
def save_figure(fig, path, *, dpi: int) -> Path:
    """Lay out a matplotlib figure, write it as PNG at `path` (folders made) and close it.

    No "Software" stamp in the PNG, so that the same figure gives the same bytes whatever
    the matplotlib version. Returns the path.
    """
    import matplotlib.pyplot as plt

    path = Path(path)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi, metadata={"Software": None})
    plt.close(fig)
    return path


def write_dem(path, elevation_m) -> None:
    """Write an elevation grid [m] as a 32-bit float single-band TIFF, atomically.

    The bytes depend only on the values (no timestamps), so the same surface gives
    a byte-identical file.
    """
    import io as _io

    import tifffile

    arr = np.ascontiguousarray(elevation_m, dtype=np.float32)
    if arr.ndim != 2:
        raise UserError(f"dem: must be a 2-D grid (got shape {arr.shape})")
    buf = _io.BytesIO()
    tifffile.imwrite(buf, arr, photometric="minisblack", metadata=None, software=None)
    atomic_write_bytes(path, buf.getvalue())


def read_dem(path) -> np.ndarray:
    """Read a single-band elevation TIFF [m] as a float64 ``(n_rows, n_cols)`` array.

    Raises
    ------
    UserError
        If the file is missing, not a TIFF, not 2-D, or holds non-finite values.
    """
    import tifffile

    path = Path(path)
    if not path.is_file():
        raise UserError(f"dem: {path} does not exist")
    try:
        arr = tifffile.imread(path)
    except Exception as exc:  # tifffile raises several types for bad files
        raise UserError(f"dem: {path} is not a readable TIFF ({exc.__class__.__name__})") from None
    arr = np.squeeze(np.asarray(arr))
    if arr.ndim != 2:
        raise UserError(f"dem: {path} must be a single-band 2-D image (got shape {arr.shape})")
    if not np.issubdtype(arr.dtype, np.number):
        raise UserError(f"dem: {path} must hold numbers (got dtype {arr.dtype})")
    arr = arr.astype(np.float64)
    if not np.all(np.isfinite(arr)):
        raise UserError(f"dem: {path} holds {int((~np.isfinite(arr)).sum())} non-finite values")
    return arr


# ------------------------------------------------------------------- surface.json
def write_surface_json(path, meta: dict) -> None:
    """Write the surface metadata (``surface.json``) atomically, keys sorted."""
    meta = validate_surface_meta(dict(meta), where=str(path))
    atomic_write_text(path, json.dumps(meta, indent=2, sort_keys=True) + "\n")


def validate_surface_meta(meta: dict, *, where: str = "surface.json") -> dict:
    """Check the required keys of ``surface.json`` and return `meta`.

    Required: ``pixel_size_m`` (> 0), ``shape`` ([n, n], n >= 2), ``periodic`` (bool),
    ``surface_id`` (non-empty string). Optional: ``smallest_counted_diameter_m`` (> 0).
    """
    for key in ("pixel_size_m", "shape", "periodic", "surface_id"):
        if key not in meta:
            raise UserError(f"{where}: missing key {key!r}")
    px = meta["pixel_size_m"]
    if not isinstance(px, (int, float)) or not math.isfinite(px) or px <= 0:
        raise UserError(f"{where}: pixel_size_m must be a number > 0 (got {px!r})")
    shape = meta["shape"]
    if (not isinstance(shape, (list, tuple)) or len(shape) != 2
            or not all(isinstance(s, int) and s >= 2 for s in shape)):
        raise UserError(f"{where}: shape must be [n_rows, n_cols] with integers >= 2 (got {shape!r})")
    meta["shape"] = [int(s) for s in shape]
    if not isinstance(meta["periodic"], bool):
        raise UserError(f"{where}: periodic must be true or false (got {meta['periodic']!r})")
    if not isinstance(meta["surface_id"], str) or not meta["surface_id"]:
        raise UserError(f"{where}: surface_id must be a non-empty string (got {meta['surface_id']!r})")
    sm = meta.get("smallest_counted_diameter_m")
    if sm is not None and (not isinstance(sm, (int, float)) or not sm > 0):
        raise UserError(f"{where}: smallest_counted_diameter_m must be > 0 (got {sm!r})")
    return meta


def read_surface_json(path) -> dict:
    """Read and validate ``surface.json``; see :func:`validate_surface_meta`."""
    path = Path(path)
    if not path.is_file():
        raise UserError(f"surface.json: {path} does not exist")
    try:
        meta = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise UserError(f"surface.json: {path} is not valid JSON ({exc.msg} at line {exc.lineno})") from None
    if not isinstance(meta, dict):
        raise UserError(f"surface.json: {path} must hold a JSON object")
    return validate_surface_meta(meta, where=str(path))


def looks_like_run_directory(path) -> bool:
    """True if `path` is an engine run directory (it holds truth.csv or config.toml).

    A counting package must not be one: a counter must never see the truth.
    """
    path = Path(path)
    if path.is_file():
        path = path.parent
    return (path / "truth.csv").exists() or (path / "config.toml").exists()


# ---------------------------------------------------------------------- tables
def _read_csv(path, what):
    import pandas as pd

    path = Path(path)
    if not path.is_file():
        raise UserError(f"{what}: {path} does not exist")
    try:
        return pd.read_csv(path, keep_default_na=True)
    except pd.errors.EmptyDataError:
        raise UserError(f"{what}: {path} is empty") from None
    except pd.errors.ParserError as exc:
        raise UserError(f"{what}: {path} is not a valid CSV ({str(exc).splitlines()[0]})") from None


def _require_columns(table, required, path, what):
    missing = [c for c in required if c not in table.columns]
    if missing:
        raise UserError(f"{what}: {path} lacks column(s) {', '.join(missing)}")


def _require_numeric(table, cols, path, what, *, positive=()):
    import pandas as pd

    for col in cols:
        vals = pd.to_numeric(table[col], errors="coerce")
        bad = vals.isna() & table[col].notna() | ~np.isfinite(vals.fillna(0.0))
        if table[col].isna().any():
            row = int(np.flatnonzero(table[col].isna().to_numpy())[0])
            raise UserError(f"{what}: {path} column {col} is empty or NaN at data row {row + 1}")
        if bad.any():
            row = int(np.flatnonzero(bad.to_numpy())[0])
            raise UserError(f"{what}: {path} column {col} must be a finite number (row {row + 1}: {table[col].iloc[row]!r})")
        if col in positive and (vals <= 0).any():
            row = int(np.flatnonzero((vals <= 0).to_numpy())[0])
            raise UserError(f"{what}: {path} column {col} must be > 0 (row {row + 1}: {vals.iloc[row]})")
        table[col] = vals.astype(float)


def read_counts(path):
    """Read a counts CSV (interfaces.md "Counts") into a DataFrame.

    Required columns: ``mark_id, surface_id, x_m, y_m, diameter_m, counter, created_utc``;
    optional ``confidence``, ``modified_utc``; extra columns are kept.

    Raises
    ------
    UserError
        Missing column, NaN or non-numeric coordinate, non-positive diameter,
        duplicate ``mark_id`` within one counter.
    """
    table = _read_csv(path, "counts")
    _require_columns(table, COUNTS_COLUMNS, path, "counts")
    _require_numeric(table, ["x_m", "y_m", "diameter_m"], path, "counts", positive=("diameter_m",))
    for col in ("surface_id", "counter"):
        table[col] = table[col].astype(str)
    dup = table.duplicated(subset=["counter", "surface_id", "mark_id"])
    if dup.any():
        row = int(np.flatnonzero(dup.to_numpy())[0])
        raise UserError(f"counts: {path} has a duplicate mark_id {table['mark_id'].iloc[row]!r} (row {row + 1})")
    return table


def write_counts(path, table) -> None:
    """Write a counts table atomically, required columns first, in interfaces.md order."""
    cols = list(COUNTS_COLUMNS)
    missing = [c for c in cols if c not in table.columns]
    if missing:
        raise UserError(f"counts: table lacks column(s) {', '.join(missing)}")
    extra = [c for c in table.columns if c not in cols]
    ordered = table[cols + extra]
    atomic_write_text(path, ordered.to_csv(index=False, float_format="%.6f"))


def read_truth(path):
    """Read a run's ``truth.csv`` (interfaces.md) into a DataFrame.

    `path` may be the file or the run directory.
    """
    path = Path(path)
    if path.is_dir():
        path = path / "truth.csv"
    table = _read_csv(path, "truth")
    _require_columns(table, TRUTH_COLUMNS, path, "truth")
    _require_numeric(table, ["x_m", "y_m", "diameter_m"], path, "truth", positive=("diameter_m",))
    for col in ("countable", "erased"):
        if table[col].dtype != bool:
            table[col] = table[col].astype(str).str.lower().isin(["true", "1"])
    return table


def write_truth(path, table) -> None:
    """Write a truth table atomically, interfaces.md columns first, with fixed formatting
    so that the same run gives a byte-identical file."""
    cols = list(TRUTH_COLUMNS)
    missing = [c for c in cols if c not in table.columns]
    if missing:
        raise UserError(f"truth: table lacks column(s) {', '.join(missing)}")
    extra = [c for c in table.columns if c not in cols]
    atomic_write_text(path, table[cols + extra].to_csv(index=False, float_format="%.9g"))


__all__ = [
    "atomic_write_bytes", "atomic_write_text", "write_dem", "read_dem", "write_surface_json",
    "read_surface_json", "validate_surface_meta", "looks_like_run_directory", "read_counts",
    "write_counts", "read_truth", "write_truth", "COUNTS", "COUNTS_OPTIONAL",
]
