"""``ctem validate sinus-medii [--grid N] [--seed S] --out DIR [--countability FILE] [--resume | --overwrite]``.

Checks the engine, and a countability file, against Gault's (1970) Sinus Medii counts
(MRF15 Fig. 8; ctem.validate): DIR becomes a run directory plus validation.json (our R
beside Gault's in five sqrt(2) bins from 11 to 62.5 m, the mean R_10_60 over the last
half of the tallies, its value in each quarter of the run, and the verdict against
Gault's mean +- 30 %) and validation.png. Run it after ``ctem fit``. The test writes a
checkpoint every tenth of its run: an interrupted test continues with --resume (the same
arguments), which gives the validation.json of an uninterrupted one.
"""

from __future__ import annotations

from ctem.commands.run import add_out_dir_options


def register(subparsers):
    """Add the ``validate`` subcommand."""
    p = subparsers.add_parser("validate", help="check the engine and a countability file against real counts",
                              description=__doc__.split("\n\n")[1])
    p.add_argument("test", choices=("sinus-medii",))
    p.add_argument("--out", required=True, metavar="DIR", help="run directory to write")
    p.add_argument("--grid", type=int, default=None,
                   help="pixels per side at 3.6 m/px (default: the preset's; a smaller grid shrinks the area)")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--num-impacts", type=int, default=None,
                   help="impacts (default: the preset's density of impacts over the grid's area)")
    p.add_argument("--countability", metavar="FILE", default=None, help="countability TOML (ctem fit's output)")
    add_out_dir_options(p)
    p.add_argument("--no-progress", action="store_true")
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    """Build the Sinus Medii config, run it, compare."""
    from ctem.api import with_overrides
    from ctem.errors import UserError
    from ctem.sandbox import SINUS_MEDII_GRID, sinus_medii_config
    from ctem.validate import validate_sinus_medii

    grid = SINUS_MEDII_GRID if args.grid is None else args.grid
    if not 16 <= grid <= 20000:
        raise UserError(f"--grid: must be an integer in [16, 20000] (got {grid})")
    kw = {} if args.num_impacts is None else {"num_impacts": args.num_impacts}
    cfg = with_overrides(sinus_medii_config(grid=grid, seed=args.seed, **kw), countability=args.countability)
    rep = validate_sinus_medii(cfg, args.out, resume=args.resume, overwrite=args.overwrite,
                               progress=False if args.no_progress else None)
    quarters = rep["quarters"]
    if rep["settled"] is None:
        settled = "too few tallies to judge the level"
    elif rep["settled"]:
        settled = "level settled"
    else:  # the two numbers the criterion compares (ctem.validate), so a user sees how far off
        settled = f"level not settled (quarters 3-4: {quarters[2]['mean']:.4f} -> {quarters[3]['mean']:.4f})"
    print(f"{args.out}: Sinus Medii R_10_60 = {rep['R_10_60']:.3f} (Gault {rep['R_10_60_gault']:.3f}; "
          f"{rep['verdict']} {rep['band'][0]:.3f}-{rep['band'][1]:.3f}; {settled}), {rep['num_impacts']} impacts, "
          f"{rep['num_tallies']} tallies")
    return 0
