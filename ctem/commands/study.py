"""``ctem study {regional,global,ebelt} --levels L1,L2,... --runs N --out DIR [--grid N] [--scheduler ADDRESS] [--workers N]``.

The lunar highlands study of MRF15 Sec. 3: each level is an expected N_pf(D_i > 10 km)
per km^2, each run one seed at one level with its own run directory under DIR
(``DIR/level_<L>/run_<KKKK>``). ``--grid`` keeps the paper's area and scales the pixel
size. Rerunning the same command resumes: finished runs are read, not run again, and
the results are the same. Runs go to dask.distributed: a LocalCluster unless a scheduler
address is given. ``--fast-runs N`` also draws the terrain-free basin statistics (global
and ebelt) with N runs per level into DIR/fastpath.json. Results: DIR/results.json.
"""

from __future__ import annotations

import json
from pathlib import Path

from ctem.errors import UserError


def register(subparsers):
    """Add the ``study`` subcommand."""
    p = subparsers.add_parser("study", help="the lunar highlands study (MRF15 Sec. 3) on Dask",
                              description=__doc__.split("\n\n")[1])
    p.add_argument("kind", choices=("regional", "global", "ebelt"))
    p.add_argument("--levels", default=None, metavar="L1,L2,...",
                   help="N_pf(D_i > 10 km) per km^2, comma-separated (default: the paper's levels)")
    p.add_argument("--runs", type=int, required=True, help="runs (seeds) per level")
    p.add_argument("--out", required=True, metavar="DIR")
    p.add_argument("--grid", type=int, default=2000, help="pixels per side (the paper's area; default 2000)")
    p.add_argument("--seed", type=int, default=1, help="seed of run 0 (run k: seed + k)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="dask.distributed scheduler address (default: a LocalCluster)")
    p.add_argument("--workers", type=int, default=None, help="LocalCluster workers (default: cores)")
    p.add_argument("--basin-variant", choices=("paper", "as-coded"), default=None,
                   help="basin scaling of every run ([impactors] basin_variant; default: the engine's, 'paper')")
    p.add_argument("--fast-runs", type=int, default=0, metavar="N",
                   help="also draw the terrain-free basin statistics with N runs per level (global, ebelt)")
    p.add_argument("--threads", action="store_true",
                   help="LocalCluster with threads in one process (processes=False)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)
    return p


#: Library parameters of :func:`ctem.study.driver.run_study` whose flag is not their name.
FLAGS = {"grid_size": "--grid", "out_dir": "--out", "runs": "--runs", "levels": "--levels", "seed": "--seed",
         "basin_variant": "--basin-variant"}


def parse_levels(text):
    """``"4e-6,5e-6"`` -> ``[4e-06, 5e-06]``; UserError naming ``levels`` otherwise."""
    try:
        levels = [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise UserError(f"levels: must be comma-separated numbers (got {text!r})") from None
    if not levels:
        raise UserError(f"levels: give at least one level (got {text!r})")
    return levels


def run(args) -> int:
    """Run or resume the study and print one line per level."""
    # function-local: `ctem --help` imports every command module to register it; the study
    # (ctem.run, numba, dask) loads only when the command runs
    from ctem.io import atomic_write_text
    from ctem.study import configs, driver, fastpath

    kind = configs.study_kind(args.kind)
    levels = parse_levels(args.levels) if args.levels else list(kind.levels_per_km2)
    if args.fast_runs < 0:
        raise UserError(f"fast_runs: must be >= 0 (got {args.fast_runs})")
    try:
        res = driver.run_study(args.kind, levels, args.runs, args.out, grid_size=args.grid, seed=args.seed,
                               scheduler=args.scheduler, workers=args.workers, processes=not args.threads,
                               progress=not args.no_progress, basin_variant=args.basin_variant)
    except UserError as exc:  # the library names its parameters; name the flags
        msg = str(exc)
        for param, flag in FLAGS.items():
            if msg.startswith(param + ":"):
                msg = flag + msg[len(param):]
        raise UserError(msg) from None
    for name, lv in res["levels"].items():
        line = f"{args.kind} N_pf {name}: {lv['runs']} runs, N(90.5-128) {lv['n_90_128']['mean']:.1f}"
        if "basin_constraint" in lv:
            b = lv["basin_constraint"]
            line += f", <= {b['allowed']} megabasin: {100 * b['fraction']:.1f} +- {100 * b['stderr']:.1f} %"
        else:
            n = lv["n_90_128"]
            line += f", >= 198: {100 * n['fraction']:.1f} +- {100 * n['stderr']:.1f} %"
        print(line)
    if args.fast_runs and args.kind in ("global", "ebelt"):
        geom = configs.study_kind(configs.EBELT_BASIN_GEOMETRY)
        allowed = configs.ALLOWED_MEGABASINS[args.kind]
        fp = fastpath.basin_statistics(levels, args.fast_runs, kind_name=args.kind, area_m2=geom.area_m2,
                                       allowed=allowed, megabasin_m=configs.MEGABASIN_DIAMETER_M, seed=args.seed,
                                       basin_variant=args.basin_variant or "paper")
        atomic_write_text(Path(args.out) / "fastpath.json", json.dumps(fp, indent=1, sort_keys=True) + "\n")
        for row in fp["levels"]:
            print(f"fast path N_pf {row['level_per_km2']:.3e}: {row['runs']} runs, <= {allowed} megabasin "
                  f"{100 * row['fraction']:.2f} +- {100 * row['stderr']:.2f} %")
    return 0
