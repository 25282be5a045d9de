"""What a run gives back, the same from a fresh run or from its directory.

:class:`RunResult` has named parts: ``.dem`` (an ``xarray.DataArray`` of the elevation
with ``x_m``/``y_m`` coordinates), ``.truth`` and ``.countable`` (pandas tables of
interfaces.md's ``truth.csv``), ``.meta`` (``surface.json``), ``.info`` (``run.json``:
counts and timings) and ``.config``. :func:`run_config` makes one by running a config
into a run directory, :func:`open_run` by reading one back.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import time
from pathlib import Path

import numpy as np
import pandas as pd
from numba.core import event

from ctem import io
from ctem.config import SimulationConfig, check_memory, load_config
from ctem.errors import UserError
from ctem.rplot import rplot_table
from ctem.run.loop import LoopResult, simulate
from ctem.run.outputs import RUN_JSON, RunDirectory, crater_masks, run_summary, surface_meta, write_run_directory
from ctem.run.state import RunState


@dataclasses.dataclass(frozen=True, eq=False)
class RunResult:
    """One run: its surface, its craters and how it was made.

    Attributes
    ----------
    config : SimulationConfig
        The run's config (with provenance when read from a run directory).
    elevation_m : (n, n) float ndarray
        The final surface [m]; row ``i``, column ``j`` is at ``y_m = i px``, ``x_m = j px``.
    truth : pandas.DataFrame
        One row per tracked crater, interfaces.md's ``truth.csv`` columns.
    meta : ctem.io.SurfaceMeta
        ``surface.json``: ``pixel_size_m``, ``shape``, ``periodic``, ``surface_id``, ...
    info : dict
        ``run.json``: ``num_impacts``, ``num_craters``, ``num_countable``, ``timings_s``, ...
    path : Path or None
        The run directory, if the run has one.
    state : RunState or None
        The loop's final state (only for a run made in this process).
    """

    config: SimulationConfig
    elevation_m: np.ndarray
    truth: pd.DataFrame
    meta: io.SurfaceMeta
    info: dict
    path: Path | None = None
    state: RunState | None = None

    @classmethod
    def from_loop(cls, cfg: SimulationConfig, loop: LoopResult, *, path=None, info=None) -> "RunResult":
        """The result of a loop run in this process (`info` defaults to its run summary)."""
        return cls(config=cfg, elevation_m=loop.state.surface.elevation_m, truth=loop.truth,
                   meta=surface_meta(cfg), info=info if info is not None else run_summary(cfg, loop),
                   path=Path(path) if path is not None else None, state=loop.state)

    @property
    def pixel_size_m(self) -> float:
        return self.meta.pixel_size_m

    @property
    def area_m2(self) -> float:
        """The surface's area [m^2]."""
        ny, nx = self.elevation_m.shape
        return ny * nx * self.pixel_size_m**2

    @property
    def dem(self):
        """The elevation as an ``xarray.DataArray`` (dims ``y_m, x_m``, metres, attributes
        from ``surface.json``)."""
        import xarray as xr  # xarray is imported only where a DataArray is asked for

        ny, nx = self.elevation_m.shape
        px = self.pixel_size_m
        attrs = {"units": "m", "long_name": "elevation",
                 **{k: v for k, v in self.meta.to_dict().items() if k != "shape"}}
        attrs["periodic"] = int(bool(attrs.get("periodic", True)))  # netCDF has no booleans
        return xr.DataArray(self.elevation_m, dims=("y_m", "x_m"),
                            coords={"y_m": ("y_m", np.arange(ny) * px, {"units": "m"}),
                                    "x_m": ("x_m", np.arange(nx) * px, {"units": "m"})},
                            name="elevation_m", attrs=attrs)

    @property
    def countable(self) -> pd.DataFrame:
        """The craters countable at the final tally (rows of :attr:`truth`)."""
        return self.truth[self.truth["countable"]].reset_index(drop=True)

    @property
    def timings_s(self) -> dict:
        return dict(self.info.get("timings_s", {}))

    def rplot(self, which: str = "countable", *, bin_centre: bool = False) -> pd.DataFrame:
        """The R-plot table (:func:`ctem.rplot.rplot_table`) of ``"countable"``,
        ``"tracked"`` (not erased) or ``"produced"`` craters over the whole surface."""
        masks = crater_masks(self.truth)
        if which not in masks:
            raise UserError(f"which: must be one of {', '.join(masks)} (got {which!r})")
        return rplot_table(self.truth["diameter_m"].to_numpy(float), self.area_m2, bin_centre=bin_centre,
                           where=masks[which])

    def __repr__(self) -> str:
        n = self.elevation_m.shape
        return (f"RunResult({self.meta.surface_id}, {n[1]}x{n[0]} px of "
                f"{self.pixel_size_m:g} m, {len(self.truth)} craters, "
                f"{int(self.truth['countable'].sum())} countable"
                + (f", {self.path}" if self.path else "") + ")")


def run_config(cfg: SimulationConfig, out_dir, *, resume: bool = False, overwrite: bool = False,
               progress=None, command: str = "ctem run", on_tally=None) -> RunResult:
    """Simulate `cfg` into the run directory `out_dir` and return its :class:`RunResult`.

    The directory is held for the whole run (:class:`ctem.run.RunDirectory`): it must be
    new or empty unless `resume` (continue its checkpoint) or `overwrite` (replace it);
    it is complete only once ``run.json`` is written, last. `on_tally` is passed to
    :func:`ctem.run.simulate`. A config whose grids cannot fit in memory is refused first
    (:func:`ctem.config.check_memory`), before the directory is touched.
    """
    started = time.perf_counter()
    check_memory(cfg)
    with RunDirectory(out_dir, resume=resume, overwrite=overwrite):
        with compile_timer() as compiled:
            loop = simulate(cfg, out_dir=out_dir, resume=resume, progress=progress, on_tally=on_tally)
        info = write_run_directory(out_dir, cfg, loop, command=command, started_s=started,
                                   compile_s=compiled["s"])
    return RunResult.from_loop(cfg, loop, path=out_dir, info=info)


@contextlib.contextmanager
def compile_timer():
    """Time numba's compilations inside the block: yields a dict whose ``"s"`` holds the
    seconds the compiler lock was held (numba's ``numba:compiler_lock`` event; loading
    kernels from the on-disk cache takes it only briefly)."""
    total = {"s": 0.0}

    def add(seconds):
        total["s"] += seconds

    with event.install_timer("numba:compiler_lock", add):
        yield total


def open_run(path) -> RunResult:
    """Read a complete run directory (``ctem run``, ``ctem sandbox``) as a :class:`RunResult`.

    Raises
    ------
    UserError
        One line if `path` is not a run directory or is incomplete.
    """
    path = Path(path)
    if not path.is_dir():
        raise UserError(f"path: {path} is not a run directory")
    info_path = path / RUN_JSON
    io.require_complete_run(path)
    info = json.loads(info_path.read_text(encoding="utf-8"))
    cfg = load_config(path / "config.toml")
    return RunResult(config=cfg, elevation_m=io.read_dem(path / "dem.tif"), truth=io.read_truth(path),
                     meta=io.read_surface_json(path / "surface.json"), info=info, path=path)


__all__ = ["RunResult", "run_config", "open_run"]
