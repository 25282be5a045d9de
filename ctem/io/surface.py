"""The surface of a run or package: ``surface.json`` (:class:`SurfaceMeta`) and ``dem.tif``."""

from __future__ import annotations

import io as _io
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import tifffile

from ctem.errors import UserError
from ctem.io.files import atomic_write_bytes, atomic_write_text
from ctem.schema import read_text
from ctem.surface import minimum_image_m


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
