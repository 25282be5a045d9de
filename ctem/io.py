"""Reading and writing the files that cross package boundaries (interfaces.md).

Owns: atomic writes, ``dem.tif`` (32-bit float elevation in metres), ``surface.json``,
``truth.csv`` and the counts CSV. Every reader validates what it reads and raises a
one-line :class:`ctem.errors.UserError` naming the file and the field; nothing is
dropped silently. Owns no physics.
"""

from __future__ import annotations

import contextlib
import errno
import io as _io
import json
import math
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
import tifffile

from ctem.catalog import COUNTS, COUNTS_COLUMNS, COUNTS_OPTIONAL, TRUTH_COLUMNS
from ctem.errors import UserError
from ctem.schema import read_text
from ctem.surface import minimum_image_m


#: OSError numbers that mean "this file cannot be written here" (user-fixable), and the
#: words a one-line error uses for them.
_WRITE_ERRORS = {
    errno.ENOSPC: "disk full", errno.EDQUOT: "disk quota exceeded", errno.EROFS: "read-only file system",
    errno.EACCES: "permission denied", errno.EPERM: "permission denied", errno.EISDIR: "is a folder",
    errno.ENOTDIR: "a parent is not a folder", errno.EEXIST: "a parent is not a folder",
    errno.ENAMETOOLONG: "name too long", errno.EFBIG: "file too large", errno.EIO: "input/output error",
}


def current_umask() -> int:
    """The process's file-mode creation mask, read without changing it when possible.

    Linux shows it in ``/proc/self/status`` (thread-safe); elsewhere it is read by
    setting and restoring it with ``os.umask``.
    """
    try:
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def write_error(path, exc: OSError) -> UserError:
    """A one-line :class:`UserError` for an OSError met writing `path`, e.g. "disk full
    writing out/truth.csv"; an errno not in the user-fixable list is re-raised as is."""
    words = _WRITE_ERRORS.get(exc.errno)
    if words is None:
        raise exc
    return UserError(f"{words} writing {path}" + ("; earlier files are intact" if exc.errno in
                                                  (errno.ENOSPC, errno.EDQUOT) else ""))


@contextlib.contextmanager
def atomic_writer(path):
    """Open `path` for writing atomically; yields a binary file object.

    What is written goes to a temporary file in the same folder (``.NAME.XXXX.tmp``),
    which is flushed, fsynced and renamed over `path` (``os.replace``) when the block
    ends without an error; otherwise it is removed and an earlier `path` is left as it
    was. A reader sees the old file or the new one, never a partial one, even if the
    process is killed mid-write; a killed writer's temporary is removed by the next
    writer of a run directory. Large tables are streamed through it in chunks, so the
    whole file never sits in memory.

    The file gets the mode a plain ``open`` would give (``0o666`` less the umask), not
    the ``0o600`` of a temporary file. A full disk, a read-only or forbidden folder
    raise a one-line :class:`UserError` naming `path` (:func:`write_error`).
    """
    path = Path(path)
    tmp = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
        with os.fdopen(fd, "wb") as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o666 & ~current_umask())
        os.replace(tmp, path)
        tmp = None
    except OSError as exc:
        raise write_error(path, exc) from None
    finally:
        if tmp is not None:
            try:
                os.unlink(tmp)
            except OSError:
                pass
    try:  # make the rename itself durable
        dfd = os.open(path.parent, os.O_RDONLY)
        try:
            os.fsync(dfd)
        finally:
            os.close(dfd)
    except OSError:
        pass


def atomic_write_bytes(path, data: bytes) -> None:
    """Write `data` to `path` atomically (:func:`atomic_writer`)."""
    with atomic_writer(path) as fh:
        fh.write(data)


def atomic_write_text(path, text: str) -> None:
    """Write `text` (UTF-8) to `path` atomically (see :func:`atomic_write_bytes`)."""
    atomic_write_bytes(path, text.encode("utf-8"))


# ----------------------------------------------------------------------------- DEM
def save_figure(fig, path, *, dpi: int) -> Path:
    """Lay out a matplotlib figure, write it as PNG at `path` (folders made, atomically) and
    close it. The name is used as given (no ``.png`` is added).

    No "Software" stamp in the PNG, so that the same figure gives the same bytes whatever
    the matplotlib version. Returns the path.
    """
    import matplotlib.pyplot as plt  # heavy, and only where a figure is drawn

    path = Path(path)
    buf = _io.BytesIO()
    try:
        fig.tight_layout()
        fig.savefig(buf, format="png", dpi=dpi, metadata={"Software": None})
    finally:
        plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())
    return path


def write_dem(path, elevation_m) -> None:
    """Write an elevation grid [m] as a 32-bit float single-band TIFF, atomically.

    The bytes depend only on the values (no timestamps), so the same surface gives
    a byte-identical file.
    """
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
    if not (np.issubdtype(arr.dtype, np.integer) or np.issubdtype(arr.dtype, np.floating)):
        raise UserError(f"dem: {path} must hold real numbers (got dtype {arr.dtype})")
    arr = arr.astype(np.float64)
    if not np.all(np.isfinite(arr)):
        raise UserError(f"dem: {path} holds {int((~np.isfinite(arr)).sum())} non-finite values")
    return arr


# ------------------------------------------------------------------- surface.json
@dataclass(frozen=True, kw_only=True)
class SurfaceMeta:
    """A surface's ``surface.json`` (interfaces.md): its geometry and neutral id, no truth.

    The one description of a surface shared by the engine's runs, the counting packages,
    matching and the plugin. It also reads like the JSON object (``meta["pixel_size_m"]``,
    ``meta.get(...)``, ``dict(meta)``), so code written for the file's dict keeps working.

    Attributes
    ----------
    pixel_size_m : float
        Grid spacing [m].
    shape : (int, int)
        ``(n_rows, n_cols)`` [px].
    surface_id : str
        Neutral id (a hash of the run's config): counts refer to it.
    periodic : bool
        Whether the grid wraps around (distances are minimum-image).
    smallest_counted_diameter_m : float or None
        The smallest crater worth counting [m] (a property of the grid).
    extra : dict
        Any other keys of the file, kept as they are.
    """

    pixel_size_m: float
    shape: tuple
    surface_id: str
    periodic: bool = True
    smallest_counted_diameter_m: float | None = None
    extra: dict = field(default_factory=dict, compare=False)

    def __post_init__(self):
        d = validate_surface_meta(self.to_dict(), where="surface")
        object.__setattr__(self, "shape", tuple(d["shape"]))
        object.__setattr__(self, "pixel_size_m", float(d["pixel_size_m"]))

    @classmethod
    def from_dict(cls, meta, *, where: str = "surface.json") -> "SurfaceMeta":
        """From a ``surface.json`` object (validated; unknown keys go to :attr:`extra`)."""
        if isinstance(meta, SurfaceMeta):
            return meta
        d = validate_surface_meta(dict(meta), where=where)
        known = {k: d.pop(k) for k in ("pixel_size_m", "shape", "surface_id", "periodic",
                                        "smallest_counted_diameter_m") if k in d}
        return cls(**known, extra=d)

    @classmethod
    def read(cls, path) -> "SurfaceMeta":
        """Read ``surface.json`` (a file, or a run or package folder holding one)."""
        path = Path(path)
        return read_surface_json(path / "surface.json" if path.is_dir() else path)

    @classmethod
    def from_package(cls, package_dir) -> "SurfaceMeta":
        """The surface of a counting package (``ctem package``) or of a run directory."""
        return cls.read(Path(package_dir) / "surface.json")

    @classmethod
    def from_result(cls, result) -> "SurfaceMeta":
        """The surface of a :class:`ctem.run.RunResult`."""
        return cls.from_dict(result.meta)

    def to_dict(self) -> dict:
        """The ``surface.json`` object (keys of interfaces.md, then :attr:`extra`)."""
        d = {"pixel_size_m": self.pixel_size_m, "shape": [int(s) for s in self.shape],
             "periodic": self.periodic, "surface_id": self.surface_id}
        if self.smallest_counted_diameter_m is not None:
            d["smallest_counted_diameter_m"] = self.smallest_counted_diameter_m
        return {**self.extra, **d}

    def write(self, path) -> None:
        """Write it as ``surface.json`` atomically."""
        write_surface_json(path, self)

    # -- geometry
    @property
    def side_m(self) -> tuple:
        """Extent ``(x_side_m, y_side_m)`` [m]: columns and rows times the pixel size."""
        return (self.shape[1] * self.pixel_size_m, self.shape[0] * self.pixel_size_m)

    @property
    def area_m2(self) -> float:
        """Area of the surface [m^2]."""
        return self.side_m[0] * self.side_m[1]

    def offset_m(self, x1_m, y1_m, x2_m, y2_m):
        """``(dx, dy)`` from point 1 to point 2 [m], minimum-image when periodic."""
        dx = np.subtract(x2_m, x1_m, dtype=float)
        dy = np.subtract(y2_m, y1_m, dtype=float)
        if self.periodic:
            dx, dy = minimum_image_m(dx, self.side_m[0]), minimum_image_m(dy, self.side_m[1])
        return dx, dy

    def distance_m(self, x1_m, y1_m, x2_m, y2_m):
        """Distance between points 1 and 2 [m] (x first), minimum-image when periodic."""
        return np.hypot(*self.offset_m(x1_m, y1_m, x2_m, y2_m))

    # -- the JSON object's view
    def __eq__(self, other) -> bool:
        if isinstance(other, (SurfaceMeta, dict)):
            return self.to_dict() == dict(other)
        return NotImplemented

    __hash__ = None

    def keys(self):
        return self.to_dict().keys()

    def __getitem__(self, key):
        return self.to_dict()[key]

    def __contains__(self, key) -> bool:
        return key in self.to_dict()

    def __iter__(self):
        return iter(self.to_dict())

    def __len__(self) -> int:
        return len(self.to_dict())

    def get(self, key, default=None):
        return self.to_dict().get(key, default)


def write_surface_json(path, meta) -> None:
    """Write the surface metadata (``surface.json``, a :class:`SurfaceMeta` or its dict)
    atomically, keys sorted."""
    meta = validate_surface_meta(dict(meta), where=str(path))
    atomic_write_text(path, json.dumps(meta, indent=2, sort_keys=True) + "\n")


def validate_surface_meta(meta: dict, *, where: str = "surface.json") -> dict:
    """Check the required keys of ``surface.json`` and return `meta`.

    Required: ``pixel_size_m`` (> 0), ``shape`` ([n_rows, n_cols], each >= 2), ``periodic``
    (bool), ``surface_id`` (non-empty string). Optional: ``smallest_counted_diameter_m`` (> 0).
    """
    for key in ("pixel_size_m", "shape", "periodic", "surface_id"):
        if key not in meta:
            raise UserError(f"{where}: missing key {key!r}")
    px = meta["pixel_size_m"]
    if isinstance(px, bool) or not isinstance(px, (int, float)) or not math.isfinite(px) or px <= 0:
        raise UserError(f"{where}: pixel_size_m must be a number > 0 (got {px!r})")
    shape = meta["shape"]
    if (not isinstance(shape, (list, tuple)) or len(shape) != 2
            or not all(isinstance(s, (int, np.integer)) and not isinstance(s, bool) and s >= 2 for s in shape)):
        raise UserError(f"{where}: shape must be [n_rows, n_cols] with integers >= 2 (got {shape!r})")
    meta["shape"] = [int(s) for s in shape]
    if not isinstance(meta["periodic"], bool):
        raise UserError(f"{where}: periodic must be true or false (got {meta['periodic']!r})")
    if not isinstance(meta["surface_id"], str) or not meta["surface_id"]:
        raise UserError(f"{where}: surface_id must be a non-empty string (got {meta['surface_id']!r})")
    sm = meta.get("smallest_counted_diameter_m")
    if sm is not None and (isinstance(sm, bool) or not isinstance(sm, (int, float)) or not sm > 0):
        raise UserError(f"{where}: smallest_counted_diameter_m must be > 0 (got {sm!r})")
    return meta


def read_surface_json(path) -> SurfaceMeta:
    """Read and validate ``surface.json`` as a :class:`SurfaceMeta` (which reads like the
    file's dict); see :func:`validate_surface_meta`."""
    path = Path(path)
    if not path.is_file():
        raise UserError(f"surface.json: {path} does not exist")
    try:
        meta = json.loads(read_text(path, what="surface.json"))
    except json.JSONDecodeError as exc:
        raise UserError(f"surface.json: {path} is not valid JSON ({exc.msg} at line {exc.lineno})") from None
    if not isinstance(meta, dict):
        raise UserError(f"surface.json: {path} must hold a JSON object")
    return SurfaceMeta.from_dict(meta, where=str(path))


def require_complete_run(run_dir) -> dict:
    """Refuse a run directory whose writer did not finish; return its ``run.json``.

    A run is complete when ``run.json`` exists, parses as a JSON object and has
    ``"complete": true``: the run writer writes it last, atomically, so a run killed
    mid-write (or one still being written) has none.

    Raises
    ------
    UserError
        ``"RUN is incomplete (no run.json): rerun with --resume or --overwrite"`` and the
        like, one line.
    """
    run_dir = Path(run_dir)
    hint = "rerun with --resume or --overwrite"
    path = run_dir / "run.json"
    if not path.is_file():
        raise UserError(f"{run_dir} is incomplete (no run.json): {hint}")
    try:
        summary = json.loads(path.read_bytes().decode("utf-8"))
    except (OSError, UnicodeDecodeError, ValueError):
        raise UserError(f"{run_dir} is incomplete (run.json is not valid JSON): {hint}") from None
    if not isinstance(summary, dict) or summary.get("complete") is not True:
        raise UserError(f"{run_dir} is incomplete (run.json lacks \"complete\": true): {hint}")
    return summary


def _same_file(a: Path, b: Path) -> bool:
    try:
        return a.resolve() == b.resolve() or (a.exists() and b.exists() and os.path.samefile(a, b))
    except (OSError, RuntimeError, ValueError):
        return False


def _inside_run(path: Path):
    """The run directory that holds `path` (its folder or any folder above), else None."""
    for folder in path.resolve().parents:
        if any((folder / t).is_file() for t in TRUTH_FILES) or (folder / "config.toml").is_file() and (
                (folder / "surface.json").is_file() or (folder / "run.json").is_file()):
            return folder
    return None


def _check_writable_parent(path: Path, what: str) -> None:
    """The nearest existing folder above `path` must be a writable folder."""
    parent = path.parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if not parent.is_dir():
        raise UserError(f"{what}: {path} cannot be written ({parent} is not a folder)")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise UserError(f"{what}: {path} cannot be written ({parent} is not writable)")


def check_output_file(path, *, inputs=(), what: str = "out") -> Path:
    """Refuse an output file path that would destroy something; return it as a Path.

    Refused: an existing folder; one of the command's `inputs` (same file after
    resolving links); a path inside a run directory (a folder, or a folder above,
    holding ``truth.csv``, or ``config.toml`` with ``surface.json`` or ``run.json``):
    a run's files are its writer's only; a path whose nearest existing parent is not a
    writable folder. `what` names the parameter in the message (the command layer shows
    it as its flag).
    """
    path = Path(path)
    try:
        is_dir = path.is_dir()
        is_input = any(_same_file(path, Path(given)) for given in inputs)
        run = _inside_run(path)
    except (OSError, ValueError, RuntimeError) as exc:  # NUL byte, loop of links
        raise UserError(f"{what}: {path} is not a usable path ({exc.__class__.__name__})") from None
    if is_dir:
        raise UserError(f"{what}: {path} is a folder; give a file name")
    if is_input:
        raise UserError(f"{what}: {path} is also an input; write to another file")
    if run is not None:
        raise UserError(f"{what}: {path} lies inside the run directory {run}; write outside it")
    _check_writable_parent(path, what)
    return path


def check_output_dir(path, *, what: str = "out") -> Path:
    """Refuse an output folder that is an existing file, lies inside a run directory or
    cannot be made (nearest existing parent not a writable folder); return it as a Path."""
    path = Path(path)
    try:
        is_file = path.exists() and not path.is_dir()
        run = _inside_run(path / "_")
    except (OSError, ValueError, RuntimeError) as exc:
        raise UserError(f"{what}: {path} is not a usable path ({exc.__class__.__name__})") from None
    if is_file:
        raise UserError(f"{what}: {path} is a file, not a folder")
    if run is not None:
        raise UserError(f"{what}: {path} lies inside the run directory {run}; write outside it")
    _check_writable_parent(path / "_", what)
    return path


def looks_like_run_directory(path) -> bool:
    """True if `path` is an engine run directory (it holds a truth file or config.toml).

    A counting package must not be one: a counter must never see the truth.
    """
    path = Path(path)
    if path.is_file():
        path = path.parent
    return any((path / t).exists() for t in TRUTH_FILES) or (path / "config.toml").exists()


# ---------------------------------------------------------------------- tables
def read_csv_table(path, what: str):
    """Read a CSV file into a DataFrame, with one-line errors naming `what` and the file.

    Refused: a missing file or a folder, an unreadable file, bytes that are not UTF-8
    (the files of interfaces.md are UTF-8 text), an empty file, a malformed CSV.
    """
    path = Path(path)
    text = read_text(path, what=what)
    if "\x00" in text:
        raise UserError(f"{what}: {path} holds NUL bytes; is it a CSV?")
    try:
        return pd.read_csv(_io.StringIO(text), keep_default_na=True)
    except pd.errors.EmptyDataError:
        raise UserError(f"{what}: {path} is empty") from None
    except (pd.errors.ParserError, ValueError, OverflowError) as exc:
        first = (str(exc).splitlines() or [exc.__class__.__name__])[0]
        raise UserError(f"{what}: {path} is not a valid CSV ({first})") from None


def _require_columns(table, required, path, what):
    missing = [c for c in required if c not in table.columns]
    if missing:
        raise UserError(f"{what}: {path} lacks column(s) {', '.join(missing)}")


def _require_numeric(table, cols, path, what, *, positive=()):
    for col in cols:
        vals = pd.to_numeric(table[col], errors="coerce")
        bad = vals.isna() & table[col].notna() | ~np.isfinite(vals.fillna(0.0))
        if table[col].isna().any():
            row = int(np.flatnonzero(table[col].isna().to_numpy())[0])
            raise UserError(f"{what}: {path} column {col} is empty or NaN at data row {row + 1}")
        if bad.any():
            row = int(np.flatnonzero(bad.to_numpy())[0])
            raise UserError(f"{what}: {path} column {col} must be a finite number (row {row + 1}: {cell_text(table[col].iloc[row])})")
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
    table = read_csv_table(path, "counts")
    _require_columns(table, COUNTS_COLUMNS, path, "counts")
    _require_numeric(table, ["x_m", "y_m", "diameter_m"], path, "counts", positive=("diameter_m",))
    check_confidence(table, path)
    for col in ("surface_id", "counter"):
        table[col] = table[col].astype(str)
    dup = table.duplicated(subset=["counter", "surface_id", "mark_id"])
    if dup.any():
        row = int(np.flatnonzero(dup.to_numpy())[0])
        raise UserError(f"counts: {path} has a duplicate mark_id {table['mark_id'].iloc[row]!r} (row {row + 1})")
    return table


def cell_text(value) -> str:
    """A table cell as an error message shows it: text quoted, numbers plainly (``1.5``,
    not ``np.float64(1.5)``)."""
    return repr(value) if isinstance(value, str) else str(value)


def check_confidence(table, path) -> None:
    """Refuse a counts ``confidence`` (when the column exists) that is not a number in
    [0, 1]; an empty cell is allowed (no confidence given). Converts the column to float."""
    if "confidence" not in table.columns:
        return
    vals = pd.to_numeric(table["confidence"], errors="coerce")
    bad = (vals.isna() & table["confidence"].notna()) | ~((vals >= 0) & (vals <= 1) | vals.isna())
    if bad.any():
        row = int(np.flatnonzero(bad.to_numpy())[0])
        raise UserError(f"counts: {path} column confidence must be a number in [0, 1] "
                        f"(row {row + 1}: {cell_text(table['confidence'].iloc[row])})")
    table["confidence"] = vals.astype(float)


def write_counts(path, table) -> None:
    """Write a counts table atomically, required columns first, in interfaces.md order."""
    cols = list(COUNTS_COLUMNS)
    missing = [c for c in cols if c not in table.columns]
    if missing:
        raise UserError(f"counts: table lacks column(s) {', '.join(missing)}")
    extra = [c for c in table.columns if c not in cols]
    ordered = table[cols + extra]
    atomic_write_text(path, ordered.to_csv(index=False, float_format="%.6f"))


#: The truth files a run directory may hold: the CSV of interfaces.md, or its Parquet twin.
TRUTH_FILES = ("truth.csv", "truth.parquet")
#: A run with more craters than this writes ``truth.parquet`` unless asked for CSV
#: (``[output] truth_format``): the CSV of 6 million craters is 580 MB of text and takes
#: minutes to write; the Parquet file is a third of it, written at disk speed.
TRUTH_CSV_MAX_ROWS = 200_000
#: Rows per chunk when a truth table is streamed to its file.
TRUTH_CHUNK_ROWS = 100_000


def truth_file(run_dir) -> Path:
    """The truth file of a run directory: ``truth.csv`` or ``truth.parquet``.

    Raises
    ------
    UserError
        If it holds neither (or both, which no writer makes).
    """
    run_dir = Path(run_dir)
    found = [run_dir / name for name in TRUTH_FILES if (run_dir / name).is_file()]
    if len(found) != 1:
        raise UserError(f"truth: {run_dir} holds " + ("no truth.csv or truth.parquet" if not found
                                                      else "both truth.csv and truth.parquet"))
    return found[0]


def read_truth(path):
    """Read a run's truth table (interfaces.md ``truth.csv``, or ``truth.parquet``) into a
    DataFrame.

    `path` may be the file or the run directory. A truth in an engine run directory (its
    folder holds ``config.toml``) is read only from a complete run
    (:func:`require_complete_run`).
    """
    path = Path(path)
    if (path if path.is_dir() else path.parent).joinpath("config.toml").is_file():
        require_complete_run(path if path.is_dir() else path.parent)
    if path.is_dir():
        path = truth_file(path)
    if path.suffix == ".parquet":
        if not path.is_file():
            raise UserError(f"truth: {path} does not exist")
        try:
            table = pd.read_parquet(path)
        except Exception as exc:  # pyarrow raises several types for a damaged file
            raise UserError(f"truth: {path} is not a readable Parquet file ({exc.__class__.__name__})") from None
    else:
        table = read_csv_table(path, "truth")
    _require_columns(table, TRUTH_COLUMNS, path, "truth")
    _require_numeric(table, ["x_m", "y_m", "diameter_m"], path, "truth", positive=("diameter_m",))
    for col in ("countable", "erased"):
        if table[col].dtype != bool:
            table[col] = table[col].astype(str).str.lower().isin(["true", "1"])
    return table


def read_number_columns(path, *, names, what: str) -> np.ndarray:
    """Read a whitespace-separated table of numbers (``#`` comments) with at least
    ``len(names)`` columns; return a float ``(rows, columns)`` array.

    `names` name the columns in the error messages (``("diameter_m", "N per m^2")``).
    Same parsing as ``numpy.loadtxt(path, ndmin=2)``.

    Raises
    ------
    UserError
        One line naming `what` and the file: missing, not UTF-8, not numbers, too few
        columns or rows, a non-finite value.
    """
    path = Path(path)
    text = read_text(path, what=what)
    try:
        arr = np.loadtxt(_io.StringIO(text), ndmin=2, dtype=float)
    except ValueError as exc:
        first = (str(exc).splitlines() or ["not numbers"])[0]
        raise UserError(f"{what}: {path} must hold columns of numbers ({first})") from None
    if arr.shape[0] < 2 or arr.shape[1] < len(names):
        raise UserError(f"{what}: {path} needs at least 2 rows of {len(names)} columns "
                        f"({', '.join(names)}) (got {arr.shape[0]} x {arr.shape[1]})")
    bad = ~np.isfinite(arr)
    if bad.any():
        row, col = map(int, np.argwhere(bad)[0])
        raise UserError(f"{what}: {path} row {row + 1} column {col + 1} must be a finite number (got {arr[row, col]})")
    return arr


def write_truth(path, table) -> None:
    """Write a truth table atomically, interfaces.md columns first; ``.parquet`` paths as
    Parquet (full float64 values), others as CSV (9 significant digits).

    Both are streamed in chunks of :data:`TRUTH_CHUNK_ROWS` rows, so the memory does not
    grow with the number of craters, and both give byte-identical files for the same run
    (with the same pyarrow for Parquet).
    """
    cols = list(TRUTH_COLUMNS)
    missing = [c for c in cols if c not in table.columns]
    if missing:
        raise UserError(f"truth: table lacks column(s) {', '.join(missing)}")
    ordered = table[cols + [c for c in table.columns if c not in cols]]
    path = Path(path)
    with atomic_writer(path) as fh:
        if path.suffix == ".parquet":
            _write_parquet_chunks(fh, ordered)
        else:
            for start in range(0, max(len(ordered), 1), TRUTH_CHUNK_ROWS):
                part = ordered.iloc[start:start + TRUTH_CHUNK_ROWS]
                fh.write(part.to_csv(index=False, header=start == 0, float_format="%.9g").encode("utf-8"))


def _write_parquet_chunks(fh, table) -> None:
    import pyarrow as pa  # only where a Parquet truth is written
    import pyarrow.parquet as pq

    schema = pa.Schema.from_pandas(table.iloc[:0], preserve_index=False)
    with pq.ParquetWriter(fh, schema, compression="zstd") as writer:
        for start in range(0, max(len(table), 1), TRUTH_CHUNK_ROWS):
            part = table.iloc[start:start + TRUTH_CHUNK_ROWS]
            writer.write_table(pa.Table.from_pandas(part, schema=schema, preserve_index=False))


__all__ = [
    "atomic_write_bytes", "atomic_write_text", "current_umask", "write_error", "check_output_file",
    "check_output_dir", "require_complete_run", "read_csv_table", "check_confidence",
    "read_number_columns", "cell_text", "write_dem", "read_dem", "write_surface_json",
    "read_surface_json", "validate_surface_meta", "SurfaceMeta", "looks_like_run_directory", "read_counts",
    "write_counts", "read_truth", "write_truth", "truth_file", "atomic_writer", "TRUTH_FILES",
    "TRUTH_CSV_MAX_ROWS", "COUNTS", "COUNTS_OPTIONAL",
]
