"""The counting package: a run's surface without any of its truth (interfaces.md).

A package holds ``dem.tif`` and ``surface.json`` only. It keeps the run's ``surface_id``,
which is already neutral (a hash of the resolved config: it reveals nothing of the
craters), so that a counter's marks, which carry the package's ``surface_id``, can be
matched to that run's truth by ``ctem match`` without any lookup table.
"""

from __future__ import annotations

from pathlib import Path

from ctem import io
from ctem.errors import UserError

#: The keys of a run's ``surface.json`` that a package keeps (no truth).
PACKAGE_KEYS = ("pixel_size_m", "shape", "periodic", "surface_id", "smallest_counted_diameter_m")


def make_package(run_dir, out_dir) -> dict:
    """Write the counting package of the complete run `run_dir` into `out_dir`; return its
    ``surface.json`` dict.

    Raises
    ------
    UserError
        One line: `run_dir` is not a complete run directory, `out_dir` is the run or holds
        one, or the run's DEM does not match its ``surface.json``.
    """
    run_dir, out_dir = Path(run_dir), Path(out_dir)
    if not run_dir.is_dir() or not io.looks_like_run_directory(run_dir):
        raise UserError(f"run_dir: {run_dir} is not a run directory (no config.toml or truth.csv)")
    io.require_complete_run(run_dir)
    if not (run_dir / "dem.tif").is_file() or not (run_dir / "surface.json").is_file():
        raise UserError(f"run_dir: {run_dir} is not a run directory (needs dem.tif and surface.json)")
    if out_dir.resolve() == run_dir.resolve():
        raise UserError("out_dir: must differ from run_dir (a package must not hold the truth)")
    if out_dir.exists() and io.looks_like_run_directory(out_dir):
        raise UserError(f"out_dir: {out_dir} holds a run (truth.csv or config.toml); choose an empty folder")
    io.check_output_dir(out_dir, what="out_dir")
    meta = io.read_surface_json(run_dir / "surface.json")
    dem = io.read_dem(run_dir / "dem.tif")
    if list(dem.shape) != meta["shape"]:
        raise UserError(f"run_dir: dem.tif shape {list(dem.shape)} != surface.json shape {meta['shape']}")
    pkg = {k: meta[k] for k in PACKAGE_KEYS if k in meta}
    io.write_dem(out_dir / "dem.tif", dem)
    io.write_surface_json(out_dir / "surface.json", pkg)
    return pkg


__all__ = ["make_package", "PACKAGE_KEYS"]
