"""``ctem package RUN_DIR --out PKG_DIR``.

The counting package for a human: dem.tif and surface.json with a neutral surface_id,
and no crater information at all (interfaces.md).
"""

from __future__ import annotations


def register(subparsers):
    """Add the ``package`` subcommand."""
    p = subparsers.add_parser("package", help="the counting package of a run (no truth)",
                              description=__doc__.split("\n\n")[1])
    p.add_argument("run_dir", metavar="RUN_DIR")
    p.add_argument("--out", required=True, metavar="PKG_DIR")
    p.set_defaults(func=run)
    return p


def make_package(run_dir, out_dir):
    """Write the package; return its ``surface.json`` dict.

    The package keeps the run's ``surface_id``, which is already neutral (a hash of the
    resolved config: it reveals nothing of the craters), so that a counter's marks
    (which carry the package's ``surface_id``) can be matched to that run's truth by
    ``ctem match`` without any lookup table.
    """
    from pathlib import Path

    from ctem import io
    from ctem.errors import UserError

    run_dir, out_dir = Path(run_dir), Path(out_dir)
    if not (run_dir / "dem.tif").is_file() or not (run_dir / "surface.json").is_file():
        raise UserError(f"RUN_DIR: {run_dir} is not a run directory (needs dem.tif and surface.json)")
    if out_dir.resolve() == run_dir.resolve():
        raise UserError("--out: must differ from RUN_DIR (a package must not hold the truth)")
    if out_dir.exists() and io.looks_like_run_directory(out_dir):
        raise UserError(f"--out: {out_dir} holds a run (truth.csv or config.toml); choose an empty folder")
    meta = io.read_surface_json(run_dir / "surface.json")
    dem = io.read_dem(run_dir / "dem.tif")
    if list(dem.shape) != meta["shape"]:
        raise UserError(f"RUN_DIR: dem.tif shape {list(dem.shape)} != surface.json shape {meta['shape']}")
    pkg = {"pixel_size_m": meta["pixel_size_m"], "shape": meta["shape"], "periodic": meta["periodic"],
           "surface_id": meta["surface_id"]}
    if "smallest_counted_diameter_m" in meta:
        pkg["smallest_counted_diameter_m"] = meta["smallest_counted_diameter_m"]
    io.write_dem(out_dir / "dem.tif", dem)
    io.write_surface_json(out_dir / "surface.json", pkg)
    return pkg


def run(args) -> int:
    """Write the package and name it."""
    pkg = make_package(args.run_dir, args.out)
    print(f"{args.out}: package {pkg['surface_id']} ({pkg['shape'][0]}^2)")
    return 0
