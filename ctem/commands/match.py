"""``ctem match``: match counts against the truth of one or more runs.

Writes the matches CSV of interfaces.md (one row per tracked crater and per
unmatched mark, for each counter) and prints the per-surface table (the paper's
Table 1 plus false positives) and the agreement between counters. The work is
done by :mod:`calibration.match`, imported inside :func:`run`.
"""

from __future__ import annotations

import math


def register(subparsers):
    """Add the ``match`` subcommand to `subparsers` and return its parser."""
    p = subparsers.add_parser(
        "match", help="match crater counts to the craters the engine formed",
        description="One-to-one optimal matching of counters' marks to the tracked craters of "
        "each run, under the tolerances of Minton et al. (2015): centre within "
        "POSITION_TOLERANCE x D_true (periodic distance) and D_true/FACTOR <= D_mark <= FACTOR x D_true.")
    p.add_argument("--truth", action="append", required=True, metavar="RUN_DIR",
                   help="an engine run directory (truth.csv + surface.json); repeat for several surfaces")
    p.add_argument("--counts", action="append", required=True, metavar="COUNTS.csv",
                   help="a counts CSV (any counters and surfaces); repeat for several files")
    p.add_argument("--out", required=True, metavar="MATCHES.csv", help="the matches CSV to write")
    p.add_argument("--position-tolerance", type=float, default=0.3,
                   help="allowed centre offset as a fraction of the true diameter (default 0.3)")
    p.add_argument("--diameter-factor", type=float, default=math.sqrt(2.0),
                   help="allowed diameter ratio either way (default sqrt(2) = 1.4142)")
    p.add_argument("--min-diameter-m", type=float, default=None,
                   help="smallest diameter of the counted population [m] (default: surface.json's "
                   "smallest_counted_diameter_m, else the smallest matched crater)")
    p.add_argument("--classes", metavar="LIST", default=None,
                   help="match only marks of these classes, comma-separated (fresh, degraded, ghost, secondary; "
                   "none for marks without a class); default: every mark, classes ignored")
    p.add_argument("--summary", metavar="FILE", default=None,
                   help="also write the summary: markdown, or JSON if FILE ends in .json")
    p.add_argument("--json", action="store_true", help="print the summary as JSON instead of a table")
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    """Run ``ctem match``; return the exit status."""
    import json
    from pathlib import Path

    from calibration import match, pipeline
    from ctem.errors import UserError
    from ctem.io import atomic_write_text, check_output_file

    check_output_file(args.out, inputs=args.counts, what="out")
    if args.summary:
        check_output_file(args.summary, inputs=[*args.counts, args.out], what="summary")
    if args.min_diameter_m is not None and not (math.isfinite(args.min_diameter_m) and args.min_diameter_m > 0):
        raise UserError(f"--min-diameter-m: must be > 0 (got {args.min_diameter_m})")
    match.check_tolerances(args.position_tolerance, args.diameter_factor)
    surfaces = [match.load_surface(d) for d in args.truth]
    counts = pipeline.read_counts_files(args.counts)
    if args.classes is not None:
        counts = match.select_classes(counts, args.classes.split(","))
    matches = match.match_all(surfaces, counts, position_tolerance=args.position_tolerance,
                              diameter_factor=args.diameter_factor, min_diameter_m=args.min_diameter_m)
    pipeline.write_matches(args.out, matches)
    summary = match.summary_table(matches, surfaces)
    agreement = match.counter_agreement(matches, surfaces)
    data = {"matches": str(args.out), "num_rows": int(len(matches)),
            "surfaces": summary.to_dict(orient="records"), "agreement": agreement.to_dict(orient="records")}
    text = pipeline.summary_markdown(summary, agreement)
    if args.summary:
        path = Path(args.summary)
        atomic_write_text(path, json.dumps(data, indent=2, default=float) + "\n" if path.suffix == ".json" else text)
    print(json.dumps(data, indent=2, default=float) if args.json else text, end="" if not args.json else "\n")
    return 0
