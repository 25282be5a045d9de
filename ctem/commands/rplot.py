"""``ctem rplot CATALOG.csv --area-m2 A [--out FILE.png] [--csv FILE.csv]``.

R-plot and cumulative SFD of any crater list with a ``diameter_m`` (or the LOLA
catalog's ``Diam_km``) column, with the conventions of ``../shared/interfaces.md``.
"""

from __future__ import annotations

import math


def register(subparsers):
    """Add the ``rplot`` subcommand."""
    p = subparsers.add_parser("rplot", help="R-plot and cumulative SFD of a crater list",
                              description=__doc__.split("\n\n")[1])
    p.add_argument("catalog", metavar="CATALOG.csv", help="CSV with diameter_m or Diam_km")
    p.add_argument("--area-m2", type=float, required=True, help="counting area [m^2]")
    p.add_argument("--out", metavar="FILE.png", help="write the two-panel figure here")
    p.add_argument("--csv", metavar="FILE.csv", help="write the R-plot table here")
    p.add_argument("--bin-centre", action="store_true",
                   help="use sqrt(b1*b2) as the bin diameter instead of the geometric mean")
    p.add_argument("--min-diameter-m", type=float, default=None,
                   help="leave out craters smaller than this [m]")
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    """Read the list, write the table (stdout when neither output is given) and figure."""
    from pathlib import Path

    from ctem.errors import UserError
    from ctem.io import atomic_write_text, check_output_file
    from ctem.rplot import plot_rplot, read_crater_list, rplot_table

    if args.out:
        check_output_file(args.out, inputs=[args.catalog], what="out")
    if args.csv:
        check_output_file(args.csv, inputs=[args.catalog, *([args.out] if args.out else [])], what="csv")
    if not (math.isfinite(args.area_m2) and args.area_m2 > 0):
        raise UserError(f"--area-m2: must be > 0 (got {args.area_m2})")
    d = read_crater_list(args.catalog)
    if args.min_diameter_m is not None:
        if not args.min_diameter_m > 0:
            raise UserError(f"--min-diameter-m: must be > 0 (got {args.min_diameter_m})")
        d = d[d >= args.min_diameter_m]
    table = rplot_table(d, args.area_m2, bin_centre=args.bin_centre)
    text = table.to_csv(index=False, float_format="%.9g")
    if args.csv:
        atomic_write_text(args.csv, text)
    if args.out:
        plot_rplot({Path(args.catalog).stem: (d, args.area_m2)}, args.out,
                   title=f"{Path(args.catalog).name}: {d.size} craters on {args.area_m2:.4g} m^2",
                   bin_centre=args.bin_centre)
    if not args.csv and not args.out:
        print(text, end="")
    return 0
