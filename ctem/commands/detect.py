"""``ctem detect PKG_DIR --method {hough,log,template,matched-filter} --out COUNTS.csv``.

Runs an automatic crater detector on a counting package (``dem.tif`` + ``surface.json``
only, so the truth cannot leak in) and writes its marks as a counts CSV (interfaces.md
"Counts"), which ``ctem match`` and ``ctem fit`` calibrate like a person's. The methods
and their offline-chosen settings are in :mod:`calibration.detectors` and
docs/calibration.md ("Automatic detectors as counters").
"""

from __future__ import annotations

import math

#: The methods, in the order ``--help`` lists them (the keys of calibration.detectors.DETECTORS,
#: repeated here so that building the parser does not import calibration).
METHODS = ("hough", "log", "template", "matched-filter")


def register(subparsers):
    """Add the ``detect`` subcommand."""
    p = subparsers.add_parser("detect", help="an automatic crater detector as a counter (writes counts)",
                              description=__doc__.split("\n\n")[1])
    p.add_argument("pkg_dir", metavar="PKG_DIR", help="counting package folder (dem.tif + surface.json)")
    p.add_argument("--method", required=True, choices=METHODS,
                   help="hough (OpenCV, shaded relief), log (scikit-image blobs), template "
                   "(scikit-image cross-correlation) or matched-filter (the demo's image counter)")
    p.add_argument("--out", required=True, metavar="COUNTS.csv", help="the counts CSV to write")
    p.add_argument("--counter", metavar="NAME", default=None,
                   help="name in the counter column (letters, digits, _ . -; default the method)")
    p.add_argument("--min-diameter-m", type=float, default=None, metavar="D",
                   help="smallest marked diameter [m] (default 8 pixels)")
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    """Validate the flags, run the detector and print how many craters it marked."""
    from calibration.detectors import detect_package
    from counting.session import validate_counter_name
    from ctem.errors import UserError

    d = args.min_diameter_m
    if d is not None and not (math.isfinite(d) and d > 0):
        raise UserError(f"--min-diameter-m: must be > 0 (got {args.min_diameter_m})")
    if args.counter is not None:
        try:
            validate_counter_name(args.counter)
        except UserError as exc:
            raise UserError(f"--{exc}") from None
    table = detect_package(args.pkg_dir, args.method, args.out, min_diameter_m=args.min_diameter_m,
                           counter=args.counter)
    print(f"{args.out}: {len(table)} craters marked by {args.method} on {args.pkg_dir}")
    return 0
