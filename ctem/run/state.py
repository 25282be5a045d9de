"""The state a run carries from one impact to the next, and its checkpoints.

Owns: :class:`RunState` (surface, tag layers, the formed crater table, the position in
the impact sequence, tally cadence and counters, the incremental tally's cache) and its
checkpoint file, an ``.npz`` written atomically. A checkpoint stores the state and the
position; the resumed run redraws the chunk it was in (:mod:`ctem.run.impacts`), so resume
is bit-identical. The tally cache (stored measures and changed tiles) goes into the
checkpoint too, so a resumed run tallies incrementally at once; a checkpoint without it
(older files) resumes with a full first tally, which gives the same bits.
"""

from __future__ import annotations

import dataclasses
import zipfile
from pathlib import Path

import numpy as np
import pandas as pd

from ctem.config import SimulationConfig
from ctem.errors import UserError
from ctem.io import atomic_writer
from ctem.surface import Surface
from ctem.tags import TagLayers
from ctem.tally import TallyCache, area_scaled_cadence

#: Name of the checkpoint file inside a run directory.
CHECKPOINT_NAME = "checkpoint.npz"
#: Formed columns of the crater table kept during a run (truth.csv's formed part).
FORMED_COLUMNS = ("x_m", "y_m", "diameter_m", "transient_diameter_m", "impactor_diameter_m",
                  "impact_velocity_m_s", "impact_angle_deg")

@dataclasses.dataclass(eq=False)
class RunState:
    """Everything a run carries from one impact to the next (and into a checkpoint)."""

    surface: object
    layers: object
    craters: dict
    num_craters: int = 0
    position: int = 0
    cadence: int = 5000
    next_tally: int = 5000
    num_tallies: int = 0
    num_skipped: int = 0
    num_too_large: int = 0
    kappa_sum_m2: float = 0.0
    last_countable: int = 0
    snapshot_index: int = 0
    stats: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(7, dtype=np.int64))
    tally_cache: object = None
    #: craters formed without being tracked (below ``impactors.track_min_diameter_m``)
    num_untracked: int = 0
    #: craters formed in the regolith and in the bedrock (layered targets, ctem.run.layers)
    num_regolith: int = 0
    num_bedrock: int = 0

    @classmethod
    def fresh(cls, cfg: SimulationConfig, capacity: int = 1024) -> "RunState":
        """A flat surface with empty layers and room for `capacity` crater ids (allocated once,
        so that the per-crater arrays of a 6-million-crater run are not grown by doubling)."""
        n = cfg.surface.grid_size
        layers = TagLayers.empty(n, num_layers=cfg.tally.num_layers, max_num_craters=int(capacity))
        craters = {k: np.zeros(int(capacity) + 1) for k in FORMED_COLUMNS}
        cadence = area_scaled_cadence(cfg.tally.cadence, n, cfg.tally.cadence_grid_size)
        cache = TallyCache.empty(n, cfg.surface.pixel_size_m, num_ids=int(capacity) + 1)
        surface = Surface.flat(n, cfg.surface.pixel_size_m)
        if cfg.target.regolith_thickness_m:
            surface.ejecta_thickness_m[:] = cfg.target.regolith_thickness_m
        return cls(surface=surface, layers=layers, craters=craters,
                   cadence=cadence, next_tally=cadence, tally_cache=cache)

    def make_room(self, max_crater_id: int) -> None:
        """Grow the per-crater arrays (formed columns, tag layers' ones, tally cache) so that
        ids up to `max_crater_id` fit: to that id or to twice the room, whichever is more."""
        if max_crater_id + 1 > self.craters["x_m"].size:
            size = max(max_crater_id + 1, 2 * self.craters["x_m"].size)
            for k, v in self.craters.items():
                grown = np.zeros(size)
                grown[: v.size] = v
                self.craters[k] = grown
        self.layers.ensure_capacity(max_crater_id)
        self.tally_cache.ensure_capacity(max_crater_id + 1)

    def add_craters(self, chunk: dict, sel: np.ndarray) -> np.ndarray:
        """Give the selected impacts of `chunk` the next ids; return the ids."""
        m = int(sel.sum())
        ids = np.arange(self.num_craters + 1, self.num_craters + m + 1)
        self.make_room(self.num_craters + m)
        for k in FORMED_COLUMNS:
            self.craters[k][ids] = chunk[k][sel]
        if m:
            self.layers.crater_diameter_m[ids] = chunk["diameter_m"][sel]
        self.num_craters += m
        return ids

    # -- checkpoints
    def save(self, path, cfg_text: str) -> None:
        """Write the state atomically to `path` (an ``.npz``)."""

        n = self.num_craters + 1
        arrays = {f"crater_{k}": v[:n] for k, v in self.craters.items()}
        arrays.update(
            elevation_m=self.surface.elevation_m, ejecta_thickness_m=self.surface.ejecta_thickness_m,
            tag_id=self.layers.tag_id, tag_is_rim=self.layers.tag_is_rim,
            tag_baseline_m=self.layers.tag_baseline_m, tag_original_depth_m=self.layers.tag_original_depth_m,
            crater_diameter_m=self.layers.crater_diameter_m[:n], erased=self.layers.erased[:n],
            stats=self.stats,
            scalars=np.array([self.num_craters, self.position, self.cadence, self.next_tally,
                              self.num_tallies, self.num_skipped, self.num_too_large,
                              self.last_countable, self.snapshot_index, self.layers.num_cut,
                              self.layers.num_dropped], dtype=np.int64),
            kappa_sum_m2=np.array([self.kappa_sum_m2]),
            layer_counts=np.array([self.num_untracked, self.num_regolith, self.num_bedrock], dtype=np.int64),
            config=np.array(cfg_text),
        )
        cache = self.tally_cache
        if cache is not None and cache.settings is not None:
            # only the rows of craters not erased: an erased crater's row is an empty
            # crater's (TallyCache), and in remove mode most craters are erased
            bowl_fraction, min_pixels, sigma_ddof = cache.settings
            cache.ensure_capacity(n)
            kept = np.flatnonzero(~self.layers.erased[:n])
            arrays.update(tally_ids=kept, tally_measures=cache.measures[kept], tally_counts=cache.counts[kept],
                          tally_dirty_tiles=cache.dirty_tiles,
                          tally_settings=np.array([bowl_fraction, min_pixels, sigma_ddof, cache.tile_px],
                                                  dtype=np.float64))
        with atomic_writer(path) as fh:  # streamed: no copy of the state in memory
            np.savez(fh, **arrays)

    @classmethod
    def load(cls, path, cfg: SimulationConfig, cfg_text: str) -> "RunState":
        """Read a checkpoint written by :meth:`save` for the same config.

        Raises
        ------
        UserError
            One line if the file is missing, truncated, not a checkpoint, or written for
            another config.
        """
        path = Path(path)
        if not path.is_file():
            raise UserError(f"resume: no checkpoint at {path}")
        try:
            with np.load(path, allow_pickle=False) as z:
                arrays = {k: z[k] for k in z.files}
            st = cls._from_arrays(arrays, cfg, cfg_text, path)
        except UserError:
            raise
        except (OSError, ValueError, KeyError, IndexError, EOFError, zipfile.BadZipFile) as exc:
            raise UserError(f"checkpoint: {path} is truncated or not a ctem checkpoint "
                            f"({exc.__class__.__name__}); rerun with overwrite") from None
        return st

    @classmethod
    def _from_arrays(cls, z: dict, cfg: SimulationConfig, cfg_text: str, path) -> "RunState":
        if str(z["config"]) != cfg_text:
            raise UserError(f"resume: {path} was written for a different config")
        s = z["scalars"]
        n = int(s[0]) + 1
        layers = TagLayers(tag_id=z["tag_id"].copy(), tag_is_rim=z["tag_is_rim"].copy(),
                           tag_baseline_m=z["tag_baseline_m"].copy(),
                           tag_original_depth_m=z["tag_original_depth_m"].copy(),
                           crater_diameter_m=z["crater_diameter_m"].copy(), erased=z["erased"].copy(),
                           num_cut=int(s[9]), num_dropped=int(s[10]))
        craters = {k: z[f"crater_{k}"].copy() for k in FORMED_COLUMNS}
        surface = Surface(elevation_m=z["elevation_m"].copy(), pixel_size_m=cfg.surface.pixel_size_m,
                          ejecta_thickness_m=z["ejecta_thickness_m"].copy())
        st = cls(surface=surface, layers=layers, craters=craters, num_craters=int(s[0]),
                 position=int(s[1]), cadence=int(s[2]), next_tally=int(s[3]), num_tallies=int(s[4]),
                 num_skipped=int(s[5]), num_too_large=int(s[6]), last_countable=int(s[7]),
                 snapshot_index=int(s[8]), kappa_sum_m2=float(z["kappa_sum_m2"][0]),
                 stats=z["stats"].copy(), tally_cache=cls._cache_from_arrays(z, cfg, n))
        if "layer_counts" in z:  # older checkpoints: no untracked craters, one layer
            st.num_untracked, st.num_regolith, st.num_bedrock = (int(v) for v in z["layer_counts"])
        if craters["x_m"].size != n:
            raise UserError(f"resume: {path} is inconsistent (crater table of {craters['x_m'].size - 1} "
                            f"rows for {n - 1} craters)")
        return st

    @staticmethod
    def _cache_from_arrays(z: dict, cfg: SimulationConfig, num_ids: int) -> TallyCache:
        """The tally cache of a checkpoint; an empty one (full next tally) if it has none."""
        n, px = cfg.surface.grid_size, cfg.surface.pixel_size_m
        if "tally_settings" not in z:
            return TallyCache.empty(n, px, num_ids=num_ids)
        bowl_fraction, min_pixels, sigma_ddof, tile_px = z["tally_settings"]
        cache = TallyCache.empty(n, px, tile_px=int(tile_px), num_ids=num_ids)
        kept = z["tally_ids"]
        if z["tally_dirty_tiles"].shape != cache.dirty_tiles.shape or (kept.size and kept.max() >= num_ids):
            raise ValueError("tally cache of another shape")
        cache.measures[kept] = z["tally_measures"]
        cache.counts[kept] = z["tally_counts"]
        cache.dirty_tiles[:] = z["tally_dirty_tiles"]
        cache.settings = (float(bowl_fraction), int(min_pixels), int(sigma_ddof))
        return cache


def truth_table(state: RunState, res):
    """The truth.csv table (interfaces.md) of a state and its final tally."""
    n = state.num_craters
    index_and_ids = np.arange(n + 1)  # formed_index 0..n-1 and crater_id 1..n: views of one array
    ids = index_and_ids[1:]
    t = {"crater_id": ids}
    for k in FORMED_COLUMNS:
        t[k] = state.craters[k][1:n + 1]  # views: the table shares the state's memory
    t["formed_index"] = index_and_ids[:-1]
    obs = res.observed_columns()
    # the tally reports every formed id in increasing order: usually exactly 1..n, and then
    # its columns are taken as they are (no copy of a 6-million-row table)
    if np.array_equal(res.crater_id, ids):
        idx = slice(None)
    else:
        idx = np.searchsorted(res.crater_id, ids)
        if ids.size and not np.array_equal(res.crater_id[np.minimum(idx, res.crater_id.size - 1)], ids):
            raise RuntimeError("the final tally does not report every formed crater")
    for k, v in obs.items():
        t[k] = np.asarray(v)[idx]
    # interfaces.md: erased = tags removed by cookie cutting or by an *earlier* tally; the
    # final tally's own removals show as countable = False, erased = False
    t["erased"] = np.asarray(t["erased"], bool)
    return pd.DataFrame(t, copy=False)


__all__ = ["truth_table", "RunState", "CHECKPOINT_NAME", "FORMED_COLUMNS"]
