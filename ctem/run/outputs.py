"""The run directory: never overwritten or mixed, complete or visibly incomplete.

Owns the run directory of interfaces.md (``config.toml``, ``dem.tif``, ``surface.json``,
``truth.csv``, the R-plot tables and figure, ``run.json``) and its life cycle:

* **Fresh, resumed or replaced, never mixed.** :class:`RunDirectory` refuses a path that
  is a file, and a non-empty directory unless the caller asks to ``resume`` it (its
  checkpoint, same config) or to ``overwrite`` it; an overwrite removes the earlier run's
  files first, and refuses a directory that holds anything that is not a run's file.
* **One writer.** While a process writes a run directory it holds an exclusive
  ``flock`` on ``.ctem-run.lock`` inside it (the file holds its pid, for the message). A
  second writer is refused with one line. The kernel releases the lock when the process
  dies, so a lock left by a killed process is cleared by the next writer.
* **Complete or visibly incomplete.** ``run.json`` is removed when a writer starts and
  written last, atomically, with ``"complete": true``: a directory without it is
  incomplete, and every reader refuses it (:func:`ctem.io.require_complete_run`).
  Every file is written atomically (temporary file, then rename), and the temporary files
  of a killed writer are removed by the next one.
"""

from __future__ import annotations

import errno
import fcntl
import hashlib
import json
import math
import os
import shutil
import subprocess
import time
from pathlib import Path

from ctem import __version__
from ctem import io
from ctem.config import ProvenanceSection, SimulationConfig, to_toml
from ctem.errors import UserError
from ctem.rplot import plot_rplot, rplot_table
from ctem.run.state import CHECKPOINT_NAME

#: The lock file of a run directory being written.
LOCK_NAME = ".ctem-run.lock"
#: The completion marker: written last.
RUN_JSON = "run.json"
#: The tally series of a ``ctem validate`` run (:mod:`ctem.validate`).
VALIDATION_SERIES_NAME = "validation_series.json"
#: Files a run directory may hold (anything else makes an overwrite refuse).
RUN_FILES = frozenset({"config.toml", "dem.tif", "surface.json", "truth.csv", "truth.parquet",
                       RUN_JSON, "rplot.png", "rplot_produced.csv", "rplot_tracked.csv",
                       "rplot_countable.csv", CHECKPOINT_NAME, LOCK_NAME, "validation.json",
                       "validation.png", VALIDATION_SERIES_NAME})
#: Folders a run directory may hold.
RUN_FOLDERS = frozenset({"snapshots"})


def _is_temporary(name: str) -> bool:
    """True for the temporary file of an atomic write (``.NAME.XXXX.tmp``)."""
    return name.startswith(".") and name.endswith(".tmp")


def _remove_temporaries(folder: Path) -> None:
    for sub in (folder, folder / "snapshots"):
        if sub.is_dir():
            for p in sub.iterdir():
                if _is_temporary(p.name) and p.is_file():
                    p.unlink(missing_ok=True)


class RunDirectory:
    """A run directory held for writing (module docstring); use as a context manager.

    Parameters
    ----------
    path : path
        The run directory; made (with its parents) if missing.
    resume : bool
        Continue the checkpoint that the directory holds.
    overwrite : bool
        Replace the run that the directory holds.

    Raises
    ------
    UserError
        One line: the path is a file, is not writable, holds another writer's lock, is
        not empty (neither `resume` nor `overwrite`), holds no checkpoint to resume, or
        holds files that are not a run's (`overwrite`).
    """

    def __init__(self, path, *, resume: bool = False, overwrite: bool = False):
        if resume and overwrite:
            raise UserError("out_dir: resume and overwrite exclude each other")
        self.path = Path(path)
        self.resume, self.overwrite = bool(resume), bool(overwrite)
        self._lock_fd = None

    # -- locking
    def _acquire(self) -> None:
        p = self.path
        if p.exists() and not p.is_dir():
            raise UserError(f"out_dir: {p} is a file, not a directory")
        try:
            p.mkdir(parents=True, exist_ok=True)
            fd = os.open(p / LOCK_NAME, os.O_RDWR | os.O_CREAT, 0o666)
        except OSError as exc:
            raise UserError(f"out_dir: cannot write to {p} ({exc.strerror or exc.__class__.__name__})") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            if exc.errno not in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                os.close(fd)
                raise
            holder = os.pread(fd, 64, 0).decode("ascii", "replace").strip() or "another process"
            os.close(fd)
            raise UserError(f"out_dir: {p} is being written by process {holder}; wait for it or "
                            "choose another directory") from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, str(os.getpid()).encode(), 0)
        self._lock_fd = fd

    def _release(self) -> None:
        if self._lock_fd is None:
            return
        try:
            (self.path / LOCK_NAME).unlink(missing_ok=True)
        finally:
            fcntl.flock(self._lock_fd, fcntl.LOCK_UN)
            os.close(self._lock_fd)
            self._lock_fd = None

    # -- the contents
    def _entries(self) -> list:
        return sorted(e for e in os.listdir(self.path) if e != LOCK_NAME and not _is_temporary(e))

    def _prepare(self) -> None:
        p = self.path
        entries = self._entries()
        if self.resume:
            if not (p / CHECKPOINT_NAME).is_file():
                done = (p / RUN_JSON).is_file()
                raise UserError(f"resume: {p} " + ("is a complete run; nothing to resume" if done
                                                   else "holds no checkpoint to resume"))
        elif entries and not self.overwrite:
            raise UserError(f"out_dir: {p} is not empty; continue its run with resume, replace it with "
                            "overwrite, or choose a new directory")
        elif entries:
            foreign = [e for e in entries if e not in RUN_FILES | RUN_FOLDERS]
            if foreign:
                raise UserError(f"overwrite: {p} holds {foreign[0]!r}, which is not a run's file; "
                                "refusing to replace it")
            for e in entries:
                target = p / e
                shutil.rmtree(target) if target.is_dir() else target.unlink()
        _remove_temporaries(p)
        (p / RUN_JSON).unlink(missing_ok=True)  # incomplete from here until the last write

    def __enter__(self) -> "RunDirectory":
        self._acquire()
        try:
            self._prepare()
        except BaseException:
            self._release()
            raise
        return self

    def __exit__(self, *exc) -> None:
        self._release()


# ------------------------------------------------------------------- contents
def surface_id_for(cfg: SimulationConfig) -> str:
    """A stable id of a run's surface: a short hash of its resolved config."""
    return "ctem-" + hashlib.sha256(to_toml(cfg.to_dict()).encode()).hexdigest()[:12]


def _git_revision():
    """The git revision of the source tree, or None outside a checkout."""
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], cwd=Path(__file__).parent, capture_output=True,
                             text=True, timeout=5)
        return out.stdout.strip() or None if out.returncode == 0 else None
    except (OSError, subprocess.SubprocessError):
        return None


def resolved_config(cfg: SimulationConfig, note: str, command: str = "ctem run") -> SimulationConfig:
    """`cfg` with the ``[provenance]`` filled in (version, git revision, inversion note)."""
    return cfg.replace(provenance=ProvenanceSection(ctem_version=__version__, git_revision=_git_revision(),
                                                    command=command, crater_inversion=note or None))


def smallest_counted_m(cfg: SimulationConfig) -> float:
    """v1.1 smallest counted crater ``2/(1+0.05) sqrt(N_min/pi) px`` (ctem-as-coded 2.1) [m]."""
    return 2.0 / 1.05 * math.sqrt(cfg.tally.smallest_countable_px / math.pi) * cfg.surface.pixel_size_m


def base_config(cfg: SimulationConfig) -> SimulationConfig:
    """`cfg` without provenance: the config that the surface id is a hash of."""
    return cfg.replace(provenance=type(cfg.provenance)())


def surface_meta(cfg: SimulationConfig) -> io.SurfaceMeta:
    """The ``surface.json`` of a run (interfaces.md): geometry and id, no truth."""
    return io.SurfaceMeta(pixel_size_m=cfg.surface.pixel_size_m, shape=(cfg.surface.grid_size,) * 2,
                          periodic=True, surface_id=surface_id_for(base_config(cfg)),
                          smallest_counted_diameter_m=smallest_counted_m(cfg))


def run_summary(cfg: SimulationConfig, result) -> dict:
    """The ``run.json`` of a finished loop (without the completion marker)."""
    t, st = result.truth, result.state
    out = {"surface_id": surface_id_for(base_config(cfg)), "num_impacts": int(result.num_impacts),
           "num_craters": int(st.num_craters), "num_skipped": int(st.num_skipped),
           "num_tallies": int(st.num_tallies),
           "num_countable": int(t["countable"].sum()), "num_tracked": int((~t["erased"]).sum())}
    if cfg.impactors is not None and cfg.impactors.track_min_diameter_m is not None:
        out["num_untracked"] = int(st.num_untracked)  # formed below the tracking size: no truth.csv row
    if cfg.target.layered:
        out.update(num_formed_regolith=int(st.num_regolith), num_formed_bedrock=int(st.num_bedrock))
    out.update(result.rules)  # max_crater_diameter_m, stop rule (ctem.run.loop.LoopResult.rules)
    out.update(timings_s={k: round(v, 4) for k, v in result.timings_s.items()},
               crater_inversion=result.inversion_note)
    return out


def truth_name(cfg: SimulationConfig, num_craters: int) -> str:
    """``truth.csv`` or ``truth.parquet``: as ``[output] truth_format`` asks, else CSV up to
    :data:`ctem.io.TRUTH_CSV_MAX_ROWS` craters and Parquet above."""
    fmt = cfg.output.truth_format or ("csv" if num_craters <= io.TRUTH_CSV_MAX_ROWS else "parquet")
    return f"truth.{fmt}"


def crater_masks(truth) -> dict:
    """The produced, tracked (not erased) and countable craters of a truth table, as masks of
    its rows (None: every row)."""
    return {"produced": None, "tracked": ~truth["erased"].to_numpy(bool),
            "countable": truth["countable"].to_numpy(bool)}


def rplot_tables(truth, area_m2: float, *, bin_centre: bool = False) -> dict:
    """:func:`ctem.rplot.rplot_table` of each of :func:`crater_masks`, binned from the
    truth's own diameter column (no copy of a 6-million-row list)."""
    d = truth["diameter_m"].to_numpy(float)
    return {name: rplot_table(d, area_m2, bin_centre=bin_centre, where=mask)
            for name, mask in crater_masks(truth).items()}


def write_run_directory(out_dir, cfg: SimulationConfig, result, *, command="ctem run",
                        started_s: float | None = None, compile_s: float = 0.0) -> dict:
    """Write config.toml, dem.tif, surface.json, the truth, the R-plots and, last, run.json.

    The caller holds the directory (:class:`RunDirectory`). Returns the ``run.json`` dict.

    ``run.json``'s ``timings_s`` add up to the run's wall time: the loop's stages
    (``draw_scale, form_tag, tally, diffusion, io``: snapshots and checkpoints), ``outputs``
    (config, DEM, surface, truth), ``plots`` (R-plot tables and figure) and ``other`` (set
    up and the rest, the wall time less all of them) sum to ``wall`` (from `started_s`, a
    ``time.perf_counter()`` reading, to run.json). ``compile`` is the part of the stages
    spent compiling kernels (`compile_s`; 0 when numba's cache is warm), and ``total``
    the loop's own time.
    """
    t0 = time.perf_counter()
    out = Path(out_dir)
    meta = surface_meta(cfg)
    io.atomic_write_text(out / "config.toml", to_toml(resolved_config(base_config(cfg), result.inversion_note,
                                                                      command).to_dict()))
    io.write_dem(out / "dem.tif", result.state.surface.elevation_m)
    io.write_surface_json(out / "surface.json", meta)
    io.write_truth(out / truth_name(cfg, len(result.truth)), result.truth)
    t1 = time.perf_counter()
    truth = result.truth
    area = cfg.surface.side_m**2
    if cfg.output.rplots:
        tables = rplot_tables(truth, area)
        for name, table in tables.items():
            io.atomic_write_text(out / f"rplot_{name}.csv", table.to_csv(index=False, float_format="%.9g"))
        plot_rplot({k: (t, area) for k, t in tables.items() if len(t)}, out / "rplot.png",
                   title=f"{meta.surface_id}: {truth.shape[0]} craters")
    summary = run_summary(cfg, result)
    t2 = time.perf_counter()
    timings = summary["timings_s"]
    stages = sum(result.timings_s.get(k, 0.0) for k in ("draw_scale", "form_tag", "tally", "diffusion", "io"))
    wall = t2 - (started_s if started_s is not None else t0 - result.timings_s.get("total", 0.0))
    timings.update(outputs=round(t1 - t0, 4), plots=round(t2 - t1, 4), compile=round(compile_s, 4),
                   wall=round(wall, 4), other=round(max(wall - stages - (t2 - t0), 0.0), 4))
    summary["complete"] = True
    io.atomic_write_text(out / RUN_JSON, json.dumps(summary, indent=2, sort_keys=True) + "\n")
    ck = out / CHECKPOINT_NAME
    if ck.exists() and result.state.position >= result.num_impacts:
        ck.unlink()
    return summary


__all__ = ["RunDirectory", "LOCK_NAME", "RUN_JSON", "RUN_FILES", "write_run_directory", "surface_id_for",
           "resolved_config", "smallest_counted_m", "surface_meta", "run_summary", "crater_masks", "rplot_tables", "base_config", "truth_name"]
