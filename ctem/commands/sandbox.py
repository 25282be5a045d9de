"""``ctem sandbox {terra-alta,mare-exemplum,mare-nostrum} --grid N --out DIR [--seed N] [--crater-density PER_M2]``.

A Gault (1970)-style sandbox surface (MRF15 Sec. 2.4, Table 1); geometry in ctem.sandbox.
"""

from __future__ import annotations

from ctem.commands.run import add_out_dir_options

TERRAINS = ("terra-alta", "mare-exemplum", "mare-nostrum")


def register(subparsers):
    """Add the ``sandbox`` subcommand."""
    p = subparsers.add_parser("sandbox", help="a Gault (1970)-style sandbox surface",
                              description=__doc__.split("\n\n")[1])
    p.add_argument("terrain", choices=TERRAINS)
    p.add_argument("--grid", type=int, required=True, help="pixels per side")
    p.add_argument("--out", required=True, metavar="DIR")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--crater-density", type=float, default=None, metavar="PER_M2",
                   help="craters per m^2 (default: 1e4 Terra Alta, 1e5 the maria)")
    p.add_argument("--pixel-size-m", type=float, default=None,
                   help="override the pixel size derived from MRF15 Table 1")
    p.add_argument("--mode", choices=("measure", "remove"), default="measure",
                   help="countability mode (default measure: surfaces for human calibration)")
    p.add_argument("--no-progress", action="store_true")
    add_out_dir_options(p)
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    """Build the preset config and run it."""
    from ctem.config import CountabilityConfig
    from ctem.errors import UserError
    from ctem.run import run_config
    from ctem.sandbox import sandbox_config

    if args.pixel_size_m is not None and not args.pixel_size_m > 0:
        raise UserError(f"--pixel-size-m: must be > 0 (got {args.pixel_size_m})")
    if args.seed < 0:
        raise UserError(f"--seed: must be >= 0 (got {args.seed})")
    cfg = sandbox_config(args.terrain, args.grid, seed=args.seed,
                         crater_density_per_m2=args.crater_density, pixel_size_m=args.pixel_size_m)
    if args.mode != "measure":
        cfg = cfg.replace(countability=CountabilityConfig(mode=args.mode))
    res = run_config(cfg, args.out, resume=args.resume, overwrite=args.overwrite,
                     progress=False if args.no_progress else None,
                     command=f"ctem sandbox {args.terrain} --grid {args.grid}")
    print(f"{args.out}: {args.terrain} {args.grid}^2 at {cfg.surface.pixel_size_m * 1e3:.3g} mm/px, "
          f"{res.info['num_craters']} craters")
    return 0
