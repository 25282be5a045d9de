"""``ctem fit``: fit the countability curves to matches and write the countability file.

Fits p_d(R_d) and p_sigma(R_sigma) (Minton et al. 2015, Eqs. 15-16), with bootstrap
intervals and a comparison of methods, and writes the countability TOML of
interfaces.md that ``ctem run --countability`` reads, plus the figures of the
paper's Figs. 5-7 with ``--plots``. The work is done by :mod:`calibration.curves`,
imported inside :func:`run`.
"""

from __future__ import annotations


def register(subparsers):
    """Add the ``fit`` subcommand to `subparsers` and return its parser."""
    p = subparsers.add_parser(
        "fit", help="fit the countability model to matched counts",
        description="Fit p_d(R_d) (quadratic) and p_sigma(R_sigma) (linear) to the craters of one or "
        "more matches CSVs, choose the threshold, and write the countability TOML.")
    p.add_argument("matches", nargs="+", metavar="MATCHES.csv", help="matches CSV(s) from ctem match")
    p.add_argument("--out", required=True, metavar="COUNTABILITY.toml", help="the countability file to write")
    p.add_argument("--plots", metavar="DIR", default=None, help="write the figures (PNG) into DIR")
    p.add_argument("--bootstrap", type=int, default=200, metavar="N",
                   help="bootstrap resamples for the confidence intervals (default 200; 0 for none)")
    p.add_argument("--seed", type=int, default=1, metavar="N", help="seed of the bootstrap (default 1)")
    p.add_argument("--method", choices=("binned", "marginal", "mle"), default="binned",
                   help="binned: least squares on R_d x R_sigma cells (default); marginal: the paper's two "
                   "1-D least-squares fits; mle: unbinned maximum likelihood")
    p.add_argument("--threshold", default="paper",
                   help="'paper' (0.5, default), 'total' (the value that reproduces the counted total) "
                   "or a number in (0, 1]")
    p.add_argument("--report", metavar="FILE.md", default=None, help="also write the report as markdown")
    p.add_argument("--json", action="store_true", help="print the fitted parameters as JSON")
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    """Run ``ctem fit``; return the exit status."""
    import json
    import logging

    import numpy as np

    from calibration import pipeline
    from ctem.errors import UserError
    from ctem.io import atomic_write_text, check_output_dir, check_output_file

    check_output_file(args.out, inputs=args.matches, what="out")
    if args.report:
        check_output_file(args.report, inputs=[*args.matches, args.out], what="report")
    if args.plots:
        check_output_dir(args.plots, what="plots")
    if args.bootstrap < 0 or args.bootstrap > 100000:
        raise UserError(f"--bootstrap: must be in [0, 100000] (got {args.bootstrap})")
    if args.seed < 0:
        raise UserError(f"--seed: must be >= 0 (got {args.seed})")
    log = logging.getLogger("ctem.fit")
    matches = pipeline.read_matches_files(args.matches)
    step = max(args.bootstrap // 10, 1)

    def progress(done, total):
        if done % step == 0 or done == total:
            log.info("bootstrap %d/%d", done, total)

    result = pipeline.fit_matches(matches, args.out, rng=np.random.default_rng(args.seed), method=args.method,
                                  num_bootstrap=args.bootstrap, threshold=args.threshold,
                                  plots_dir=args.plots, progress=progress)
    if args.report:
        atomic_write_text(args.report, "## Countability fit\n\n" + result["markdown"])
    fit = result["fit"]
    if args.json:
        print(json.dumps({"countability": str(args.out), "params": fit.params.to_dict(),
                          "ignored": result["ignored"], "threshold_total": fit.threshold_total,
                          "intervals": fit.intervals, "num_craters": fit.num_craters,
                          "num_counted": fit.num_counted,
                          "calibration_error": result["reliability"].calibration_error,
                          "brier_score": result["reliability"].brier_score}, indent=2, default=float))
    else:
        print(result["markdown"], end="")
        print(f"wrote {args.out}")
    return 0
