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


def run(args) -> int:
    """Write the package and name it."""
    from ctem.packaging import make_package

    pkg = make_package(args.run_dir, args.out)
    rows, cols = pkg["shape"]
    print(f"{args.out}: package {pkg['surface_id']} ({cols}x{rows} px)")
    return 0
