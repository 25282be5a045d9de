"""The lunar study's ensembles on Dask, resumable, with progress (``ctem study``).

One *run* is one seed at one level (N_pf(D_i > 10 km) per km^2): its own run directory
``DIR/level_<L>/run_<KKKK>`` (the engine's, complete once ``run.json`` is written) and,
written atomically after it, its row ``DIR/level_<L>/run_<KKKK>.json``: the replayed
megabasins (:func:`ctem.study.sequence.replay`), where the run stopped, and the countable
craters' measures (:func:`ctem.study.stats.run_measures`). Run ``k`` uses seed
``seed + k`` at every level.

Resuming is rerunning the same command: a run whose row exists (for the same config
text) is read, not run; a complete run directory without a row gets its row; any other
run directory (a killed run) is replaced. The rows depend only on the config and the
seed, so a resumed study gives the same results as an uninterrupted one (tested).
``DIR/study.json`` records the kind, grid and seed; a rerun with another kind, grid or
seed is refused (levels and runs may be added).

The kinds' rules are engine config keys (:mod:`ctem.study.configs`): the regional and
E-belt runs form no crater above 628 km (``[impactors] max_crater_diameter_m``); a global
run ends right after the megabasin that breaks "at most one" (SPA; ``[run]
stop_crater_diameter_m``, ``stop_crater_count``), and its run.json records where.
"""

from __future__ import annotations

import hashlib
import json
import logging
import tomllib
from pathlib import Path

from tqdm import tqdm

from ctem.config import parse_config, to_toml
from ctem.errors import UserError
from ctem.io import atomic_write_text, read_truth, require_complete_run
from ctem.run import run_config
from ctem.study import configs, sequence, stats
from ctem.study.results import aggregate

log = logging.getLogger(__name__)

#: Study-level files in DIR.
STUDY_JSON = "study.json"
RESULTS_JSON = "results.json"
INPUTS_DIR = "inputs"


def level_name(level_per_km2: float) -> str:
    """Folder name of a level: ``level_5.000e-06``."""
    return f"level_{float(level_per_km2):.3e}"


def _text_hash(text: str) -> str:
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]


def study_member(spec: dict) -> dict:
    """Run (or read) one member of the study and return its row (module docstring).

    `spec` holds ``kind``, ``level_per_km2``, ``index``, ``seed``, ``config_text``,
    ``run_dir`` and ``row_path`` (plain data, so that it travels to a Dask worker).
    """
    row = _read_row(spec)
    if row is not None:
        return row
    row_path, run_dir = Path(spec["row_path"]), Path(spec["run_dir"])
    digest = _text_hash(spec["config_text"])
    kind = configs.study_kind(spec["kind"])
    cfg = parse_config(tomllib.loads(spec["config_text"]))
    level = float(spec["level_per_km2"])
    rp = sequence.replay(cfg, level, megabasin_m=configs.MEGABASIN_DIAMETER_M)
    try:
        summary = require_complete_run(run_dir)
    except UserError:
        summary = None
    if summary is None:
        again = run_dir.is_dir() and any(run_dir.iterdir())
        run_config(cfg, run_dir, overwrite=again, progress=False, command="ctem study")
        summary = require_complete_run(run_dir)
    truth = read_truth(run_dir)
    area = cfg.surface.side_m ** 2
    rule = summary.get("stop_rule")  # global runs: the megabasins formed and where the run stopped
    if rule is not None:
        formed, stop = rule["craters"], rule["stopped_at_position"]
        # the replayed draws' N_pf of that basin (the engine's stopped_npf_per_m2, in km^-2)
        stop_npf = next((m["npf_per_km2"] for m in rp["megabasins"] if m["position"] == stop), None)
    else:
        formed, stop, stop_npf = rp["megabasins"], None, None
    terrain_mega = int((truth["diameter_m"] > configs.MEGABASIN_DIAMETER_M).sum())
    row = {"kind": kind.name, "level_per_km2": level, "index": int(spec["index"]), "seed": int(spec["seed"]),
           "config_hash": digest, "grid_size": cfg.surface.grid_size, "pixel_size_m": cfg.surface.pixel_size_m,
           "num_impacts": rp["num_impacts"], "num_capped": int(summary.get("num_over_max_crater", 0)),
           "num_impactors_gt_10km": rp["num_impactors_gt_10km"],
           "megabasins": rp["megabasins"], "num_megabasins_drawn": len(rp["megabasins"]),
           "num_megabasins_formed": len(formed), "num_megabasins_terrain": terrain_mega,
           "stopped_at": stop, "stopped_npf_per_km2": stop_npf,
           "wall_s": summary["timings_s"]["total"], "timings_s": summary["timings_s"],
           **stats.run_measures(truth, area)}
    atomic_write_text(row_path, json.dumps(row, indent=1, sort_keys=True) + "\n")
    return row


def prepare_study(kind_name: str, levels, runs: int, out_dir, *, grid_size: int, seed: int,
                  basin_variant: str | None = None) -> list[dict]:
    """Check or create ``DIR`` (``study.json``, inputs, configs) and return the member specs."""
    kind = configs.study_kind(kind_name)
    levels = [float(x) for x in levels]
    if not levels or any(not (x > 0 and x < 1) for x in levels):
        raise UserError(f"levels: must be N_pf values in (0, 1) per km^2 (got {levels!r})")
    if not (isinstance(runs, int) and 0 <= runs <= 100000):
        raise UserError(f"runs: must be in [0, 100000] (got {runs!r})")
    configs.pixel_size_for_grid_m(kind, grid_size)
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise UserError(f"out_dir: {out} is a file, not a folder")
    out.mkdir(parents=True, exist_ok=True)
    meta = {"kind": kind.name, "grid_size": int(grid_size), "seed": int(seed), "section": kind.section}
    if basin_variant is not None:  # absent: the engine's default ("paper"), as in studies made before the key
        meta["basin_variant"] = basin_variant
    sj = out / STUDY_JSON
    if sj.is_file():
        old = json.loads(sj.read_text(encoding="utf-8"))
        for key in ("kind", "grid_size", "seed", "basin_variant"):
            if old.get(key) != meta.get(key):
                raise UserError(f"{key}: {out} holds a study with {key} = {old.get(key)!r}, not {meta.get(key)!r}; "
                                "use another out_dir")
    elif any(out.iterdir()):
        raise UserError(f"out_dir: {out} is not empty and holds no {STUDY_JSON}; use an empty folder")
    else:
        atomic_write_text(sj, json.dumps(meta, indent=1, sort_keys=True) + "\n")
    inputs = configs.write_inputs(out / INPUTS_DIR)
    specs = []
    for k in range(runs):  # run k of every level before run k + 1: a partial study covers all levels
        for level in levels:
            folder = out / level_name(level)
            folder.mkdir(exist_ok=True)
            cfg = configs.study_config(kind, level, inputs=inputs, grid_size=grid_size, seed=seed + k,
                                       basin_variant=basin_variant)
            text = to_toml(cfg.to_dict())
            if k == 0:
                atomic_write_text(folder / "config.toml", text)
            specs.append({"kind": kind.name, "level_per_km2": level, "index": k, "seed": seed + k,
                          "config_text": text, "run_dir": str(folder / f"run_{k:04d}"),
                          "row_path": str(folder / f"run_{k:04d}.json")})
    return specs


def _client(scheduler, workers, processes):
    try:  # function-local: dask.distributed is an optional extra (pyproject "distributed")
        from dask.distributed import Client, LocalCluster
    except ImportError:  # pragma: no cover
        raise UserError("study: needs dask.distributed (pip install 'dask[distributed]')") from None
    if scheduler:
        try:
            return Client(scheduler, timeout="10s"), None
        except (OSError, TimeoutError, ValueError) as exc:
            raise UserError(f"scheduler: cannot reach {scheduler!r} ({exc.__class__.__name__})") from None
    if workers is not None and not 1 <= workers <= 4096:
        raise UserError(f"workers: must be in [1, 4096] (got {workers})")
    cluster = LocalCluster(n_workers=workers, processes=processes, threads_per_worker=1, dashboard_address=None,
                           silence_logs=logging.WARNING)
    return Client(cluster), cluster


def run_study(kind_name: str, levels, runs: int, out_dir, *, grid_size: int = 2000, seed: int = 1,
              scheduler=None, workers=None, processes: bool = True, progress: bool = True,
              max_runs=None, basin_variant: str | None = None) -> dict:
    """Run (or finish) a study in `out_dir` and write ``results.json``; return the results.

    `basin_variant` is every run's ``[impactors] basin_variant`` (None: the engine's default,
    ``"paper"``); a study folder keeps the one it was made with. `max_runs` (tests,
    benchmarks) stops after that many members have finished in this call, leaving the study
    unfinished (as a kill would, between runs); the results are then those of the finished
    rows.
    """
    logging.getLogger("distributed").setLevel(logging.WARNING)
    specs = prepare_study(kind_name, levels, runs, out_dir, grid_size=grid_size, seed=seed,
                          basin_variant=basin_variant)
    rows = []
    todo = []
    for s in specs:  # rows already written are read here, without a worker
        row = _read_row(s)
        (rows.append(row) if row is not None else todo.append(s))
    if max_runs is not None:
        todo = todo[: max(0, int(max_runs))]
    bar = tqdm(total=len(specs), initial=len(rows), unit="run", desc=f"ctem study {kind_name}",
               disable=not progress, dynamic_ncols=True)
    failed = []
    if todo:
        from dask.distributed import as_completed  # function-local: an optional extra, as in _client

        client, cluster = _client(scheduler, workers, processes)
        try:
            futures = [client.submit(study_member, s, pure=False) for s in todo]
            for fut in as_completed(futures):
                try:
                    row = fut.result()
                except Exception as exc:  # one failed run must not lose the others: rerun resumes it
                    failed.append(f"{exc.__class__.__name__}: {exc}")
                    log.warning("a study run failed (rerun the command to retry it): %s", failed[-1])
                    continue
                rows.append(row)
                bar.update(1)
                bar.set_postfix(level=f"{row['level_per_km2']:.2e}", wall_s=f"{row['wall_s']:.0f}")
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
    bar.close()
    results = aggregate(kind_name, rows, levels=[float(x) for x in levels], runs=runs, grid_size=grid_size)
    results["complete"] = len(rows) == len(specs)
    results["failed_runs"] = failed
    atomic_write_text(Path(out_dir) / RESULTS_JSON, json.dumps(results, indent=1, sort_keys=True) + "\n")
    return results


def _read_row(spec: dict):
    """The finished row of `spec`, or None."""
    p = Path(spec["row_path"])
    if not p.is_file():
        return None
    try:
        row = json.loads(p.read_text(encoding="utf-8"))
    except ValueError:
        return None
    return row if isinstance(row, dict) and row.get("config_hash") == _text_hash(spec["config_text"]) else None


__all__ = ["study_member", "prepare_study", "run_study", "level_name", "STUDY_JSON", "RESULTS_JSON"]
