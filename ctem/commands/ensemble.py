"""``ctem ensemble CONFIG.toml --runs N --out DIR [--scheduler ADDRESS] [--workers N]``.

Many seeds of one config on Dask: a local cluster unless a scheduler address is given.
Run ``k`` (0-based) uses seed ``[run] seed + k`` and writes ``DIR/run_KKKK``; a summary
of all runs is aggregated at the end into ``DIR/summary.csv`` and ``DIR/summary.json``.
DIR must be new or empty; ``--resume`` finishes an interrupted ensemble (complete runs are
read, not run again; a run with a checkpoint continues it; any other run starts over),
``--overwrite`` replaces an earlier ensemble.
"""

from __future__ import annotations


def register(subparsers):
    """Add the ``ensemble`` subcommand."""
    p = subparsers.add_parser("ensemble", help="many seeds of one config, on Dask",
                              description=__doc__.split("\n\n")[1])
    p.add_argument("config", metavar="CONFIG.toml")
    p.add_argument("--runs", type=int, required=True, help="number of runs (seeds)")
    p.add_argument("--out", required=True, metavar="DIR")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="dask.distributed scheduler address (default: a LocalCluster)")
    p.add_argument("--workers", type=int, default=None, help="LocalCluster workers (default: cores)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--resume", action="store_true", help="finish an interrupted ensemble in DIR")
    g.add_argument("--overwrite", action="store_true", help="replace the ensemble that DIR holds")
    p.add_argument("--threads", action="store_true",
                   help="LocalCluster with threads in one process (processes=False)")
    p.set_defaults(func=run)
    return p


#: What an ensemble writes into its folder besides the ``run_KKKK`` run directories.
ENSEMBLE_FILES = ("summary.csv", "summary.json")


def prepare_ensemble_dir(out, *, resume: bool, overwrite: bool):
    """A new or empty ensemble folder; with `overwrite` an earlier ensemble's is emptied
    (refusing anything an ensemble does not write); with `resume` it is kept as it is
    (:func:`ctem.io.prepare_output_folder`)."""
    from ctem.io import prepare_output_folder

    return prepare_output_folder(out, ours=lambda e: e in ENSEMBLE_FILES or e.startswith("run_"),
                                 overwrite=overwrite, keep=resume,
                                 hint="give --resume to finish the ensemble it holds or --overwrite to replace it")


def one_run(config_text: str, seed: int, out_dir: str, resume: bool = False) -> dict:
    """Run one member of the ensemble (in a Dask worker) and return its summary row.

    With `resume`, a complete run directory is read instead of run again, one with a
    checkpoint is continued, and any other is started over.
    """
    import json
    import tomllib
    from pathlib import Path

    from ctem.config import RunSection, parse_config
    from ctem.errors import UserError
    from ctem.io import require_complete_run
    from ctem.run import CHECKPOINT_NAME, run_config

    cfg = parse_config(tomllib.loads(config_text))
    cfg = cfg.replace(run=RunSection.from_dict({**cfg.run.to_dict(), "seed": int(seed), "progress": False}))
    run_dir = Path(out_dir)
    summary = None
    if resume and run_dir.is_dir():
        try:
            summary = require_complete_run(run_dir)
        except UserError:
            summary = None
    if summary is None:
        again = resume and run_dir.is_dir() and any(run_dir.iterdir())
        with_ckpt = again and (run_dir / CHECKPOINT_NAME).is_file()
        run_config(cfg, out_dir, progress=False, command="ctem ensemble", resume=with_ckpt,
                   overwrite=again and not with_ckpt)
        summary = json.loads((run_dir / "run.json").read_text())
    return {"seed": int(seed), "run_dir": str(out_dir), "num_craters": summary["num_craters"],
            "num_tracked": summary["num_tracked"], "num_countable": summary["num_countable"],
            "num_skipped": summary["num_skipped"], "wall_s": summary["timings_s"]["total"],
            "surface_id": summary["surface_id"]}


def run_ensemble(cfg, runs: int, out_dir, *, scheduler=None, workers=None, processes=True,
                 resume: bool = False, overwrite: bool = False):
    """Submit `runs` seeds of `cfg` to Dask and aggregate; returns the summary DataFrame."""
    import json
    from pathlib import Path

    import pandas as pd

    from ctem.config import to_toml
    from ctem.errors import UserError
    from ctem.io import atomic_write_text

    if not 1 <= runs <= 100000:
        raise UserError(f"--runs: must be in [1, 100000] (got {runs})")
    if workers is not None and not 1 <= workers <= 4096:  # 0 or fewer: a cluster with no worker waits forever
        raise UserError(f"--workers: must be in [1, 4096] (got {workers})")
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:  # pragma: no cover
        raise UserError("ensemble: needs dask.distributed (pip install 'dask[distributed]')") from None
    out = prepare_ensemble_dir(out_dir, resume=resume, overwrite=overwrite)
    text = to_toml(cfg.to_dict())
    seeds = [cfg.run.seed + k for k in range(runs)]
    cluster = None
    if scheduler:
        try:
            client = Client(scheduler, timeout="10s")
        except (OSError, TimeoutError, ValueError) as exc:
            raise UserError(f"--scheduler: cannot reach {scheduler!r} ({exc.__class__.__name__})") from None
    else:
        cluster = LocalCluster(n_workers=workers, processes=processes, threads_per_worker=1,
                               dashboard_address=None)
        client = Client(cluster)
    try:
        futures = [client.submit(one_run, text, s, str(out / f"run_{k:04d}"), resume, pure=False)
                   for k, s in enumerate(seeds)]
        rows = client.gather(futures)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    table = pd.DataFrame(rows).sort_values("seed").reset_index(drop=True)
    atomic_write_text(out / "summary.csv", table.to_csv(index=False, float_format="%.6g"))
    agg = {"runs": runs, "config": text,
           "num_countable_mean": float(table["num_countable"].mean()),
           "num_countable_std": float(table["num_countable"].std(ddof=1)) if runs > 1 else 0.0,
           "num_craters_mean": float(table["num_craters"].mean())}
    atomic_write_text(out / "summary.json", json.dumps(agg, indent=2, sort_keys=True) + "\n")
    return table


def run(args) -> int:
    """Load the config and run the ensemble."""
    from ctem.config import load_config

    cfg = load_config(args.config)
    table = run_ensemble(cfg, args.runs, args.out, scheduler=args.scheduler, workers=args.workers,
                         processes=not args.threads, resume=args.resume, overwrite=args.overwrite)
    print(f"{args.out}: {len(table)} runs, countable {table['num_countable'].mean():.1f} "
          f"+- {table['num_countable'].std(ddof=1) if len(table) > 1 else 0:.1f}")
    return 0
