"""The Python front door: run, open, package, match and fit from a notebook.

Everything here is reachable as ``ctem.<name>`` (``ctem/__init__.py`` imports this module
only when one of them is first used, so ``import ctem`` stays fast)::

    import ctem

    cfg = ctem.sandbox_config("mare-nostrum", 200, seed=3)
    run = ctem.simulate(cfg, out_dir="runs/mn")         # a RunResult
    run.dem                                            # xarray.DataArray, metres
    run.truth, run.countable                           # pandas tables (truth.csv)
    run.rplot()                                        # the R-plot table
    again = ctem.open_run("runs/mn")                   # the same parts, from the files

:func:`match` and :func:`fit` are thin wrappers over :mod:`calibration` (the engine's own
modules never import it; only this front door does). Errors name
the Python parameters; the ``ctem`` command line names its flags.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from calibration import curves, pipeline
from calibration import match as cmatch
from ctem.config import (CountabilityConfig, RunSection, SimulationConfig, check_memory, load_config,
                         parse_config)
from ctem.errors import UserError
from ctem.packaging import make_package
from ctem.run import RunResult, open_run, run_config
from ctem.run import simulate as _loop
from ctem.sandbox import sandbox_config, sinus_medii_config


def as_config(config) -> SimulationConfig:
    """A :class:`SimulationConfig` from a config, a TOML path or a dict of sections."""
    if isinstance(config, SimulationConfig):
        return config
    if isinstance(config, (str, Path)):
        return load_config(config)
    if isinstance(config, dict):
        return parse_config(config)
    raise UserError(f"config: must be a SimulationConfig, a TOML path or a dict (got {type(config).__name__})")


def with_overrides(cfg: SimulationConfig, *, seed=None, countability=None) -> SimulationConfig:
    """`cfg` with another ``[run] seed`` and/or ``[countability] file``."""
    if seed is not None:
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not 0 <= seed <= 2**63 - 1:
            raise UserError(f"seed: must be an integer in [0, 2^63-1] (got {seed!r})")
        cfg = cfg.replace(run=RunSection.from_dict({**cfg.run.to_dict(), "seed": int(seed)}))
    if countability is not None:
        path = Path(countability)
        if not path.is_file():
            raise UserError(f"countability: file {str(countability)!r} does not exist")
        cfg = cfg.replace(countability=CountabilityConfig.from_dict(
            {**cfg.countability.to_dict(), "file": str(path.resolve())}))
    return cfg


def simulate(config, out_dir=None, *, seed=None, countability=None, resume: bool = False,
             overwrite: bool = False, progress: bool = False) -> RunResult:
    """Run one simulation and return its :class:`~ctem.run.RunResult`.

    Parameters
    ----------
    config : SimulationConfig, path or dict
        The run's config (:func:`load_config`, :func:`sandbox_config`, a TOML file).
    out_dir : path, optional
        Write the run directory there (``ctem run``'s files); it must be new or empty
        unless `resume` or `overwrite`. Without it nothing is written.
    seed : int, optional
        Override ``[run] seed``.
    countability : path, optional
        A countability TOML (``ctem fit``'s output) to use instead of ``[countability] file``.
    resume, overwrite : bool
        Continue the checkpoint in `out_dir`, or replace the run it holds.
    progress : bool
        Show a progress bar.
    """
    cfg = with_overrides(as_config(config), seed=seed, countability=countability)
    if out_dir is None:
        if resume or overwrite:
            raise UserError("resume/overwrite: need out_dir")
        check_memory(cfg)
        return RunResult.from_loop(cfg, _loop(cfg, progress=progress))
    return run_config(cfg, out_dir, resume=resume, overwrite=overwrite, progress=progress,
                      command="ctem.simulate")


def _run_dir(run) -> Path:
    if isinstance(run, RunResult):
        if run.path is None:
            raise UserError("run: this RunResult has no run directory (simulate it with out_dir)")
        return run.path
    return Path(run)


def package(run, out_dir) -> Path:
    """Write the counting package (DEM and ``surface.json``, no truth) of a run; return its folder."""
    make_package(_run_dir(run), out_dir)
    return Path(out_dir)


def _as_list(x):
    return list(x) if isinstance(x, (list, tuple)) else [x]


def match(runs, counts, *, position_tolerance: float | None = None, diameter_factor: float | None = None,
          min_diameter_m: float | None = None, classes=None):
    """Match counts to the true craters of one or more runs; return the matches table.

    Parameters
    ----------
    runs : RunResult or path, or a list of them
        Complete run directories (their ``truth.csv`` and ``surface.json``).
    counts : path or DataFrame, or a list of them
        Counts tables (interfaces.md "Counts"): a counter's CSV, a detector's output.
    position_tolerance, diameter_factor : float, optional
        The matching tolerances (default the paper's 0.3 D and sqrt(2)).
    min_diameter_m : float, optional
        Smallest diameter of the counted population [m].
    classes : list of str, optional
        Match only marks of these classes (``ctem.catalog.CRATER_CLASSES``, ``"none"`` for
        unclassed marks); default every mark.
    """
    surfaces = [cmatch.load_surface(_run_dir(r)) for r in _as_list(runs)]
    tables = [c for c in _as_list(counts) if isinstance(c, pd.DataFrame)]
    files = [c for c in _as_list(counts) if not isinstance(c, pd.DataFrame)]
    if files:
        tables.append(pipeline.read_counts_files(files))
    if not tables:
        raise UserError("counts: give at least one counts file or table")
    kw = {k: v for k, v in (("position_tolerance", position_tolerance), ("diameter_factor", diameter_factor))
          if v is not None}
    marks = cmatch.select_classes(pd.concat(tables, ignore_index=True), classes)
    return cmatch.match_all(surfaces, marks, min_diameter_m=min_diameter_m, **kw)


def fit(matches, out=None, *, method: str = "binned", num_bootstrap: int = 200, threshold="paper",
        seed: int = 0, plots_dir=None):
    """Fit the countability model to a matches table; write it to `out` if given.

    Parameters
    ----------
    matches : DataFrame or path
        :func:`match`'s table, or a matches CSV (``ctem match``'s output).
    out : path, optional
        Write the countability TOML there (the file :func:`simulate` reads as `countability`).
    method : {"binned", "mle"}
    num_bootstrap : int
        Bootstrap resamples for the uncertainties.
    threshold : "paper", "fit" or float
        The p-score threshold (as ``ctem fit --threshold``).
    seed : int
        Seed of the bootstrap.
    plots_dir : path, optional
        Write the fit figures there (needs `out`).

    Returns
    -------
    calibration.curves.CountabilityFit
        ``.params`` holds the fitted curves (a :class:`ctem.countability.CountabilityParams`).
    """
    if not isinstance(matches, pd.DataFrame):
        matches = pipeline.read_matches_files(_as_list(matches))
    rng = np.random.default_rng(seed)
    if out is not None:
        return pipeline.fit_matches(matches, out, rng=rng, method=method, num_bootstrap=num_bootstrap,
                                    threshold=threshold, plots_dir=plots_dir)["fit"]
    if plots_dir is not None:
        raise UserError("plots_dir: needs out (the countability file the figures describe)")
    r_d, r_sigma, counted, _ = curves.fit_inputs(matches)
    return curves.fit_countability(r_d, r_sigma, counted, rng=rng, method=method, num_bootstrap=num_bootstrap,
                                   threshold=threshold)


__all__ = ["simulate", "open_run", "package", "match", "fit", "as_config", "with_overrides", "load_config",
           "sandbox_config", "sinus_medii_config", "SimulationConfig", "CountabilityConfig", "RunResult"]
