"""``ctem run CONFIG.toml --out DIR [--seed N] [--countability FILE] [--resume | --overwrite]``.

One simulation from a config file; writes the run directory of interfaces.md. DIR must be new
or empty, unless --resume continues its checkpoint or --overwrite replaces the run it holds.
"""

from __future__ import annotations


def register(subparsers):
    """Add the ``run`` subcommand."""
    p = subparsers.add_parser("run", help="one simulation from a config file",
                              description=__doc__.split("\n\n")[1])
    p.add_argument("config", metavar="CONFIG.toml")
    p.add_argument("--out", required=True, metavar="DIR", help="run directory to write")
    p.add_argument("--seed", type=int, default=None, help="override [run] seed")
    p.add_argument("--countability", metavar="FILE", default=None,
                   help="countability TOML (overrides [countability] file)")
    add_out_dir_options(p)
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)
    return p


def add_out_dir_options(p) -> None:
    """``--resume`` and ``--overwrite``, the two ways into a non-empty run directory."""
    g = p.add_mutually_exclusive_group()
    g.add_argument("--resume", action="store_true", help="continue the run in DIR from its checkpoint")
    g.add_argument("--overwrite", action="store_true", help="replace the run that DIR holds")


def describe_run(out, res) -> str:
    """The one line a run command prints when it is done."""
    info = res.info
    return (f"{out}: {info['num_impacts']} impacts, {info['num_craters']} craters formed, "
            f"{info['num_countable']} countable, {info['timings_s']['total']:.1f} s")


def run(args) -> int:
    """Load, override, simulate, write."""
    from ctem.api import with_overrides
    from ctem.config import load_config
    from ctem.run import run_config

    cfg = with_overrides(load_config(args.config), seed=args.seed, countability=args.countability)
    res = run_config(cfg, args.out, resume=args.resume, overwrite=args.overwrite,
                     progress=False if args.no_progress else None)
    print(describe_run(args.out, res))
    return 0
