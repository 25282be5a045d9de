"""The run loop: impacts in order through the compiled batch loop, tallies at the cadence.

Order of one run: the explicit ``[[craters]]`` first, in order, then the random impacts
(:mod:`ctem.run.impacts`). Boundaries (tally, snapshot, checkpoint, a requested stop) are
positions in that sequence; the compiled loop (:func:`ctem._kernels.loop.form_batch`)
runs between two boundaries and returns to Python only there.

Sub-resolution craters: with ``impactors.subresolution = "skip"`` (default, as v1.1) an
unresolvable impact is dropped: not formed, not tracked, not in truth.csv, but counted.
With ``"diffuse"`` its degradation is aggregated as in the 2024 code's
``crater_subpixel_diffusion``: each one adds ``kappa = subresolution_factor *
(D/2)^subresolution_slope`` [m^2], and at each tally the whole grid is diffused (exactly,
spectrally on the periodic grid, :func:`ctem.degradation.diffuse_periodic`) with
``K t = sum kappa / n^2`` [m^2] plus ``degradation.background_diffusivity_m2``.

Layered targets (``[target] regolith_*``, :mod:`ctem.run.layers`): every impact is
scaled in both layers in Python, in bulk, and the compiled loop
(:func:`ctem._kernels.loop.form_batch_layered`) forms each in the layer its excavation
reaches, from the ejecta cover at its centre at that moment; the crater table's formed
columns are then set to the layer chosen. An impact is resolvable if it is in either
layer; one that is not resolvable in the layer chosen is not formed and counts as skipped
(with its diffusivity under ``"diffuse"``, from its size in that layer). The layer of an
impact skipped before the loop (unresolvable in both) is taken from the cover at the
start of its segment, for its diffusivity only.

Untracked craters (``impactors.track_min_diameter_m``): a crater smaller than this in
every layer is formed (surface, ejecta cover, older tags' baselines) but gets no id, no
tags and no truth.csv row; ``state.num_untracked`` counts them. A tracked crater is
always formed, in either layer. The elevation is that of the run tracking every crater.

Rules on the sequence (MRF15 Secs. 3.1-3.2). ``impactors.max_crater_diameter_m``: a random
impact whose crater is larger (in the layer that makes it largest) is not formed and
counts in run.json's ``num_over_max_crater``, not as skipped. ``run.stop_crater_diameter_m``
with ``run.stop_crater_count`` N: the run ends right after the impact that forms the N-th
crater larger than that diameter, with its final tally; run.json's ``stop_rule`` lists those
craters (position, diameter, N_pf) and where it stopped. Neither rule changes a draw: the
impacts before the stop are those of the run without it.

Cadence. Tallies run every ``tally.cadence`` impacts, adapted after each tally as v1.1
(:func:`ctem.tally.next_tally_after`) when ``tally.adaptive``, never below
``tally.min_cadence``; with ``tally.cadence_grid_size`` both are scaled with the grid's
area (:func:`ctem.tally.area_scaled_cadence`). In ``mode = "measure"`` intermediate
tallies change nothing and are not run.

Tallies are incremental (:mod:`ctem.tally`, "Incremental tallies"): the compiled loop
marks the tiles each impact may change (``form_batch_marking``), the whole-grid diffusion
marks them all, and a tally measures again only the craters whose footprint meets a marked
tile. ``simulate(..., full_tally=True)`` measures every crater at every tally instead
(the same bits; for tests and benchmarks).

Drawing ahead. Drawing and scaling a chunk and making its records for the compiled loop
(:meth:`_Run.chunk_records`: crater forms, ejecta parameters, ray reaches) is Python and
numpy, about 0.7 us an impact on one core in a Sinus Medii run (1000^2, 2-core AMD EPYC,
2026-12-21), more than the loop takes early in the run (on the bare bedrock most impacts are
not formed), a fifth of it later. So when the run is in the main thread and numba may use several cores
(:func:`ctem.run.parallel.num_threads`), the next :data:`DRAW_AHEAD_CHUNKS` random chunks
are drawn, each with its records, in background threads while the loop (which releases the
GIL) forms the current one (:meth:`_Run.draw_ahead`). A chunk depends only on its index and
its bounds (its seed is ``[run.seed, 1, index]``) and each record only on its impact, so the
surface is the same bits whichever thread draws it; ``draw_scale`` then counts the time the
loop waited for it. The ejecta tables the records point to are made by whichever thread
needs one first (their order in the table list may differ, their values depend on their
key alone). On Linux the drawing threads run at the lowest priority (:data:`DRAW_NICE`):
the loop's threads wait for each other at the end of every wave, so a drawing thread that
takes a core from one of them stalls both; at the lowest priority the drawing fills the
cores' idle moments, and where it falls behind the loop waits for it with the cores free
(Sinus Medii 1000^2, 6 M impacts from the state at 60 M, 2-core AMD EPYC: 18.6-20.1 s
instead of 19.3-21.1 s, 2026-12-21).
"""

from __future__ import annotations

import dataclasses
import os
import sys
import threading
import time
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path

import numpy as np
from tqdm import tqdm

from ctem import degradation, scaling
from ctem import tally as tally_mod
from ctem.run import layers, parallel
from ctem.run.rules import StopRule, rules_summary
from ctem._kernels import loop
from ctem.config import SimulationConfig, to_toml
from ctem.io import write_dem
from ctem.run.impacts import (EjectaModel, Sampler, explicit_impacts, form_records, largest_diameter_m,
                               num_random_impacts, over_max_crater, resolvable, resolve_target)
from ctem.run.state import CHECKPOINT_NAME, RunState, truth_table


@dataclasses.dataclass(frozen=True)
class LoopResult:
    """What :func:`simulate` returns: the final state, the truth table and timings [s]."""

    state: RunState
    truth: object
    timings_s: dict
    num_impacts: int
    inversion_note: str
    rules: dict = dataclasses.field(default_factory=dict)
    """run.json entries of the run's rules (:meth:`_Run.rules_summary`): the craters kept from
    forming by ``impactors.max_crater_diameter_m``, the craters and position of the stop rule."""


#: Chunks drawn ahead at once, each in a thread of its own (at most the loop's threads):
#: early in a Sinus Medii run drawing, scaling and making the records of a chunk on one core
#: takes longer than forming it (module docstring), so two drawing threads and the loop share
#: the two cores.
DRAW_AHEAD_CHUNKS = 2

#: Nice value of the drawing threads on Linux (module docstring, "Drawing ahead"): the lowest priority.
DRAW_NICE = 19


def _lower_drawing_priority() -> None:
    """Give the calling (drawing) thread the nice value :data:`DRAW_NICE`; Linux only, where a
    thread's id names it to ``setpriority`` (elsewhere that id could name another process).
    A refusal leaves the priority as it is: the surface is the same either way."""
    if sys.platform.startswith("linux"):
        try:
            os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), DRAW_NICE)
        except OSError:
            pass


def loop_options(cfg: SimulationConfig, pixel_size_m: float) -> loop.LoopOptions:
    """The ``options`` of :func:`ctem._kernels.loop.form_batch` for a config."""
    return loop.LoopOptions(
        cookie_cut_ratio=float(cfg.tally.cookie_cut_ratio),
        soften_factor=float(cfg.ejecta.soften_factor) if cfg.ejecta.blanketing else 0.0,
        ejecta=bool(cfg.ejecta.enabled),
        collapse=bool(cfg.degradation.slope_collapse),
        critical_tangent=float(cfg.degradation.critical_slope),
        collapse_tolerance_m=float(degradation.COLLAPSE_TOLERANCE_PX * pixel_size_m),
        collapse_max_iter=int(degradation.MAX_NUM_COLLAPSE_ITER))


class _Run:
    """One run in progress: the config's fixed parts, the state, the timings.

    Reads: the config, the impact chunks. Writes: the state (surface, layers, crater
    table, counters), snapshots and checkpoints under ``out_dir``.
    """

    def __init__(self, cfg: SimulationConfig, out_dir, resume: bool, full_tally: bool = False):
        self.t_start = time.perf_counter()
        self.timings = {"draw_scale": 0.0, "form_tag": 0.0, "tally": 0.0, "diffusion": 0.0, "io": 0.0}
        self.cfg = cfg
        self.target = resolve_target(cfg)
        self.transition_m = float(scaling.transition_diameter_m(self.target.gravity_m_s2))
        self.explicit, note = explicit_impacts(cfg, self.target)
        self.num_explicit = self.explicit["x_m"].size
        n_rand = num_random_impacts(cfg)
        self.total = self.num_explicit + n_rand
        self.sampler = Sampler(cfg, self.target) if cfg.impactors is not None and n_rand else None
        if self.sampler is not None and cfg.impactors.crater_sizes:
            note = (note + "; " if note else "") + (f"random craters given by diameter: impactor from the "
                                                    f"inverse scaling at {cfg.impactors.velocity_m_s:g} m/s, vertical")
        self.note = note
        self.cfg_text = to_toml(cfg.to_dict())
        self.out_dir = Path(out_dir) if out_dir is not None else None
        self.checkpoint = self.out_dir / CHECKPOINT_NAME if self.out_dir is not None else None
        self.snapshots = [int(round(self.total * (i + 1) / (cfg.output.snapshots + 1)))
                          for i in range(cfg.output.snapshots)]
        self.kappa_on = cfg.impactors is not None and cfg.impactors.subresolution == "diffuse"
        self.ejecta_model = EjectaModel(cfg, self.target)
        self.options = loop_options(cfg, cfg.surface.pixel_size_m)
        self.params = cfg.countability.params()
        self.full_tally = bool(full_tally)
        self._ahead = {}  # (chunk_id, c0, c1) -> future of the chunks drawn ahead (draw_ahead)
        self._drawer = None  # their executor, made at the first draw ahead
        self.min_cadence = tally_mod.area_scaled_cadence(cfg.tally.min_cadence, cfg.surface.grid_size,
                                                         cfg.tally.cadence_grid_size)
        self.regolith = layers.regolith_target(cfg.target, self.target.gravity_m_s2)
        self.track_min_m = cfg.impactors.track_min_diameter_m if cfg.impactors is not None else None
        self.num_random = n_rand
        if resume:
            self.state = RunState.load(self.checkpoint, cfg, self.cfg_text)
            self._grow_after_resume()
        else:
            self.state = RunState.fresh(cfg, capacity=self.expected_craters())
        self.stop_rule = None if cfg.run.stop_count is None else StopRule(cfg.run.stop_crater_diameter_m,
                                                                          cfg.run.stop_count)
        if self.stop_rule is not None and self.state.position > 0:
            self._recount_large(self.state.position)

    def formable(self, chunk: dict, random: bool = False):
        """``(ok, formable, tracked, over)`` of a chunk's impacts: whether each leaves a resolvable
        mark in some layer and may form; with a regolith layer, uint8 flags of the layers it does
        (bit ``LAYER_REGOLITH``, bit ``LAYER_BEDROCK``; else None); whether it is tracked; for a
        `random` chunk, whether ``impactors.max_crater_diameter_m`` keeps it from forming (None
        without the key)."""
        over = over_max_crater(chunk, self.cfg) if random else None
        ok, flags, tracked = self._formable(chunk)
        if over is not None:
            ok = ok & ~over
            if flags is not None:
                flags = np.where(over, 0, flags).astype(np.uint8)
        return ok, flags, tracked, over

    def _formable(self, chunk: dict):
        d_b = chunk["diameter_m"]
        ok_b = resolvable(d_b, self.cfg)
        if self.regolith is None:
            tracked = None if self.track_min_m is None else d_b >= self.track_min_m
            return ok_b, None, tracked
        d_r = chunk["regolith"]["diameter_m"]
        ok_r = resolvable(d_r, self.cfg)
        tracked = None if self.track_min_m is None else np.maximum(d_b, d_r) >= self.track_min_m
        flags = (ok_r.astype(np.uint8) << loop.LAYER_REGOLITH) | (ok_b.astype(np.uint8) << loop.LAYER_BEDROCK)
        if tracked is not None:  # a tracked crater is always formed, in either layer
            flags[tracked & (flags > 0)] = (1 << loop.LAYER_REGOLITH) | (1 << loop.LAYER_BEDROCK)
        return flags > 0, flags, tracked

    def expected_craters(self) -> int:
        """Room for the crater ids the run is expected to give, allocated once: every explicit
        crater, and of the random impacts the share that the first chunk forms and tracks,
        with a tenth and 1024 to spare; the per-crater arrays grow by doubling beyond. (Room
        for every impact would be 130 bytes an impact: 10 GB for the 81 million impacts of a
        512^2 Sinus Medii run, of which 0.6 % are tracked.)"""
        if self.num_random == 0:
            return self.total
        key = (0, self.num_explicit, min(self.num_explicit + self.cfg.run.batch_size, self.total))
        drawn = Future()
        drawn.set_result(self.chunk_at(*key))
        self._ahead[key] = drawn  # the loop's first random chunk: not drawn again
        _, (ok, _, tracked, _), _ = drawn.result()
        share = float(np.mean(ok if tracked is None else ok & tracked))
        return self.num_explicit + min(self.num_random, int(np.ceil(1.1 * share * self.num_random)) + 1024)

    def _grow_after_resume(self):
        """A checkpoint holds the crater ids formed so far: make room for the rest of the run
        (:meth:`expected_craters`, less those already formed)."""
        self.state.make_room(self.state.num_craters + max(self.expected_craters() - self.state.num_craters, 1024))

    # -- the sequence
    def chunk_at(self, chunk_id: int, c0: int, c1: int):
        """``(chunk, formable, records)`` of chunk `chunk_id` (-1: the explicit craters) at positions
        ``c0:c1`` (the one drawn ahead, if it is that chunk); `records` is :meth:`chunk_records`
        where the chunk was drawn ahead, else None (made when the chunk is formed)."""
        future = self._ahead.pop((chunk_id, c0, c1), None)
        for key in [k for k in self._ahead if k[0] <= chunk_id]:  # drawn with other bounds (the end moved)
            del self._ahead[key]
        if future is not None:
            return future.result()
        return self._draw(chunk_id, c0, c1)

    def _draw(self, chunk_id: int, c0: int, c1: int, records: bool = False):
        """Draw chunk `chunk_id` and find its formable impacts, with its records if `records`."""
        chunk = self.explicit if chunk_id < 0 else self.sampler.chunk(chunk_id, c1 - c0)
        prep = self.formable(chunk, random=chunk_id >= 0)
        return chunk, prep, (self.chunk_records(chunk, prep) if records else None)

    def chunk_records(self, chunk: dict, prep: tuple):
        """The compiled loop's records of every formable impact of `chunk` (`prep`: :meth:`formable`),
        one row per impact where ``ok``, in position order: ``(forms, ejecta)`` of the target
        or, on a layered target or with untracked craters, ``((forms, ejecta), (alt_forms,
        alt_ejecta))`` of the regolith and the bedrock (each layer's rows only where the impact
        can form in it, zero elsewhere: :meth:`_records_where`), the same arrays twice on one
        layer. ``ejecta`` is ``(params, table_index, ray_u)``, the last the rays' draws of the
        impacts (the rows of ``chunk["rays_u"]``), one array that both layers share. Every
        record depends on its own impact only, so the rows of a segment are a slice of these
        (:meth:`form_segment`), the values those of records made for the segment; a chunk
        drawn ahead has them made in the drawing thread."""
        ok, flags, tracked_all, _ = prep
        ray_u = np.compress(ok, chunk["rays_u"], axis=0)

        def with_rays(records):  # (forms, (params, table_index)) -> (forms, (params, table_index, ray_u))
            forms, ejecta = records
            return forms, (*ejecta, ray_u)

        if self.regolith is None and tracked_all is None:
            return with_rays(self._records(chunk, ok, None))
        if self.regolith is None:  # one layer: the "regolith" is the target itself, the bedrock never chosen
            own = with_rays(self._records(chunk, ok, self.target))
            return own, own
        reg_chunk = {**chunk, **chunk["regolith"]}
        flags_ok = flags[ok]
        return (with_rays(self._records_where(reg_chunk, ok, flags_ok, loop.LAYER_REGOLITH, self.regolith)),
                with_rays(self._records_where(chunk, ok, flags_ok, loop.LAYER_BEDROCK, None)))

    def draw_ahead(self, position: int, end: int) -> None:
        """Start drawing the random chunks from the one that holds `position` (at most
        :data:`DRAW_AHEAD_CHUNKS`, none at or after `end`) in background threads (module
        docstring, "Drawing ahead"); nothing in a worker thread or on one core."""
        threads = parallel.num_threads()  # 1 in any thread but the main one
        if threads <= 1:
            return
        workers = min(threads, DRAW_AHEAD_CHUNKS)
        if self._drawer is None:
            self._drawer = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="ctem-draw",
                                              initializer=_lower_drawing_priority)
        for _ in range(workers):
            if position >= min(end, self.total):
                return
            key = self.chunk_bounds(position)
            if key[0] < 0:
                return
            if key not in self._ahead:
                self._ahead[key] = self._drawer.submit(self._draw, *key, records=True)
            position = key[2]

    def close(self) -> None:
        """Stop the drawing threads (after the chunks they are drawing, if any)."""
        self._ahead = {}
        if self._drawer is not None:
            self._drawer.shutdown(wait=True)
            self._drawer = None

    def watch_stop(self, chunk: dict, ok: np.ndarray, c0: int, first: int, end: int) -> None:
        """Feed the stop rule (:class:`ctem.run.rules.StopRule`) the formable impacts at
        positions ``first:end`` of a chunk that starts at `c0`; at its last crater the run
        ends right after it (``self.total``)."""
        if self.stop_rule is not None:
            end_at = self.stop_rule.watch(largest_diameter_m(chunk), ok, c0, first, end)
            if end_at is not None:
                self.total = end_at

    def _recount_large(self, position: int) -> None:
        """A resumed run: the stop rule's craters before `position`, from the chunks drawn again."""
        pos = 0
        while pos < position:
            j, c0, c1 = self.chunk_bounds(pos)
            chunk, prep, _ = self.chunk_at(j, c0, c1)
            self.watch_stop(chunk, prep[0], c0, c0, min(c1, position))
            pos = c1

    def rules_summary(self) -> dict:
        """run.json entries of the run's rules (:func:`ctem.run.rules.rules_summary`)."""
        return rules_summary(self.cfg, self.stop_rule, position=self.state.position,
                             num_explicit=self.num_explicit, num_random=self.num_random,
                             num_too_large=self.state.num_too_large)

    def chunk_bounds(self, pos: int):
        """``(chunk_id, first, end)`` of the chunk holding position `pos`: -1 for the
        explicit craters, else the index of the random chunk."""
        if pos < self.num_explicit:
            return -1, 0, self.num_explicit
        batch = self.cfg.run.batch_size
        j = (pos - self.num_explicit) // batch
        return j, self.num_explicit + j * batch, min(self.num_explicit + (j + 1) * batch, self.total)

    def next_stop(self, pos: int, chunk_end: int, stop_after) -> int:
        """The next boundary after `pos`: chunk end, tally, snapshot, checkpoint or stop."""
        stops = [chunk_end, self.state.next_tally] + [s for s in self.snapshots if s > pos]
        every = self.cfg.output.checkpoint_every
        if every:
            stops.append((pos // every + 1) * every)
        if stop_after is not None:
            stops.append(max(int(stop_after), pos + 1))
        return min(s for s in stops if s > pos)

    # -- one segment of impacts between two boundaries
    def skip(self, diameter_m: np.ndarray) -> None:
        """Count impacts that leave no resolvable mark; add their diffusivity with ``"diffuse"``."""
        self.state.num_skipped += int(diameter_m.size)
        if self.kappa_on and diameter_m.size:
            deg = self.cfg.degradation
            self.state.kappa_sum_m2 += float(np.sum(deg.subresolution_factor
                                                    * (0.5 * diameter_m) ** deg.subresolution_slope))

    def form_segment(self, chunk: dict, prep: tuple, records, a: int, b: int) -> None:
        """Form the resolvable impacts ``a:b`` of `chunk` (positions within the chunk; `prep`
        is :meth:`formable` of the chunk, `records` its :meth:`chunk_records`); count the
        others as skipped (and add their diffusivity with ``"diffuse"``)."""
        cfg, state, px = self.cfg, self.state, self.cfg.surface.pixel_size_m
        ok, flags, tracked_all, over = prep
        rows = slice(int(np.count_nonzero(ok[:a])), int(np.count_nonzero(ok[:b])))  # of `records`
        sel = np.zeros(chunk["x_m"].size, dtype=bool)
        sel[a:b] = ok[a:b]
        skipped = np.zeros_like(sel)
        skipped[a:b] = ~ok[a:b]
        if over is not None:  # above impactors.max_crater_diameter_m: not formed, counted apart
            skipped[a:b] &= ~over[a:b]
            state.num_too_large += int(over[a:b].sum())
        if self.regolith is None:
            self.skip(chunk["diameter_m"][skipped])
        else:  # the layer of an impact that is not formed: from the cover now (its diffusivity only)
            reg = chunk["regolith"]
            cover = layers.centre_cover_m(state.surface.ejecta_thickness_m, chunk["x_m"][skipped],
                                          chunk["y_m"][skipped], px)
            bedrock = layers.scaled_in_bedrock(layers.burial_depth_m(reg["transient_diameter_m"][skipped]), cover)
            self.skip(np.where(bedrock, chunk["diameter_m"][skipped], reg["diameter_m"][skipped]))
        tracked = sel if tracked_all is None else sel & tracked_all
        m = int(sel.sum())
        impacts = np.empty((m, loop.IMPACT_SIZE))
        impacts[:, loop.IMPACT_X_M] = chunk["x_m"][sel]
        impacts[:, loop.IMPACT_Y_M] = chunk["y_m"][sel]
        impacts[:, loop.IMPACT_ID] = 0.0
        if self.regolith is not None or tracked_all is not None:
            if m:
                impacts[tracked[sel], loop.IMPACT_ID] = 1.0  # to be tracked if formed: the loop gives the ids
                self._form_layered(chunk, sel, None if flags is None else flags[sel], impacts,
                                   tuple(_rows(part, rows) for part in records))
            return
        ids = state.add_craters(chunk, tracked)
        if not m:
            return
        state.num_untracked += m - ids.size
        impacts[tracked[sel], loop.IMPACT_ID] = ids
        impacts[:, loop.IMPACT_DIAMETER_M] = chunk["diameter_m"][sel]
        forms, (ej_params, ej_index, ray_u) = _rows(records, rows)
        lay, cache = state.layers, state.tally_cache
        parallel.form_batch(state.surface.elevation_m, state.surface.ejecta_thickness_m,
                           (lay.tag_id, lay.tag_is_rim, lay.tag_baseline_m, lay.tag_original_depth_m),
                           lay.crater_diameter_m, px, impacts, forms,
                           (ej_params, ej_index, self.ejecta_model.profiles(), ray_u), self.options,
                           self._scratch(ej_params, chunk["diameter_m"][sel]), state.stats,
                           cache.dirty_tiles, cache.tile_px)

    def _records(self, chunk: dict, sel: np.ndarray, target):
        """Form records and ``(params, table_index)`` of the selected impacts, sized by `chunk`
        in `target`."""
        forms = form_records(chunk["diameter_m"][sel], transition_diameter_m=self.transition_m,
                             pixel_size_m=self.cfg.surface.pixel_size_m, side_m=self.cfg.surface.side_m,
                             blend_exponent=self.cfg.degradation.rim_blend_exponent)
        return forms, self.ejecta_model.arrays(chunk, sel, forms, target)

    def _records_where(self, chunk: dict, sel: np.ndarray, flags: np.ndarray, layer: int, target):
        """:meth:`_records` of the selected impacts, made only where `flags` (one per selected
        impact, bits as :func:`ctem._kernels.loop.form_batch_layered`'s ``formable``) has the bit
        of `layer`; the other rows are zero (no form, no ejecta)."""
        need = ((flags >> layer) & 1).astype(bool)
        if need.all():
            return self._records(chunk, sel, target)
        sub = np.zeros_like(sel)
        sub[np.flatnonzero(sel)[need]] = True
        part_forms, part_ejecta = self._records(chunk, sub, target)

        def widen(part):  # the rows of `sub` back in their places among the selected impacts
            out = np.zeros((need.size,) + part.shape[1:], dtype=part.dtype)
            out[need] = part
            return out

        return widen(part_forms), tuple(widen(p) for p in part_ejecta)

    def _scratch(self, *reaches):
        """Kernel scratch as large as the widest ejecta or collapse window of `reaches`
        (ejecta record arrays and diameters [m])."""
        px, n = self.cfg.surface.pixel_size_m, self.cfg.surface.grid_size
        reach = max(float(np.max(r["max_radius_m"] if r.dtype.names else r)) for r in reaches)
        size = int(min(n, 2 * np.ceil(reach / px) + 6))
        return np.zeros((size, size)), np.zeros((size, size)), np.zeros((3, size, size))

    def _form_layered(self, chunk: dict, sel: np.ndarray, flags, impacts: np.ndarray, records) -> None:
        """The selected impacts of `chunk` through :func:`ctem._kernels.loop.form_batch_layered`
        (module docstring); `impacts` has its id column 1 where an impact is to be tracked;
        `records` are the regolith's and the bedrock's records of the selected impacts
        (:meth:`chunk_records`). A one-layer target (untracked craters only, `flags` None) is
        given as a "regolith" that is the target itself, with the bedrock never chosen
        (excavation depth -1 m)."""
        state, px = self.state, self.cfg.surface.pixel_size_m
        m = impacts.shape[0]
        state.layers.ensure_capacity(state.num_craters + m)
        one_layer = self.regolith is None
        if one_layer:
            reg = {k: chunk[k] for k in ("diameter_m", "transient_diameter_m", "gravity_transient_radius_m")}
            flags = np.full(m, 1 << loop.LAYER_REGOLITH, dtype=np.uint8)
        else:
            reg = chunk["regolith"]
        impacts[:, loop.IMPACT_DIAMETER_M] = reg["diameter_m"][sel]
        (forms, (ej_params, ej_index, ray_u)), (alt_forms, (alt_params, alt_index, _)) = records
        scratch = self._scratch(ej_params, alt_params, reg["diameter_m"][sel], chunk["diameter_m"][sel])
        layer_out = np.zeros(m, dtype=np.int8)
        next_id = np.array([state.num_craters + 1], dtype=np.int64)
        layered = (np.ascontiguousarray(chunk["diameter_m"][sel]), alt_forms, alt_params, alt_index,
                   np.full(m, -1.0) if one_layer else layers.burial_depth_m(reg["transient_diameter_m"][sel]),
                   np.ascontiguousarray(flags), layer_out, next_id)
        lay, cache = state.layers, state.tally_cache
        parallel.form_batch(state.surface.elevation_m, state.surface.ejecta_thickness_m,
                           (lay.tag_id, lay.tag_is_rim, lay.tag_baseline_m, lay.tag_original_depth_m),
                           lay.crater_diameter_m, px, impacts, forms,
                           (ej_params, ej_index, self.ejecta_model.profiles(), ray_u), self.options,
                           scratch, state.stats, cache.dirty_tiles, cache.tile_px, layered)
        bedrock = (layer_out & 1) == loop.LAYER_BEDROCK
        formed = layer_out < loop.LAYER_NOT_FORMED
        self.skip(impacts[~formed, loop.IMPACT_DIAMETER_M])
        if not one_layer:
            state.num_bedrock += int((bedrock & formed).sum())
            state.num_regolith += int((~bedrock & formed).sum())
        tracked = impacts[:, loop.IMPACT_ID] > 0  # formed and tracked, with the ids the loop gave
        state.num_untracked += int((formed & ~tracked).sum())
        rows = np.zeros_like(sel)
        rows[np.flatnonzero(sel)[tracked]] = True
        ids = state.add_craters(chunk, rows)
        if not np.array_equal(ids, impacts[tracked, loop.IMPACT_ID]):
            raise RuntimeError("the layered loop's crater ids are out of step with the crater table")
        # the crater table holds what was formed, in the layer chosen
        d_formed = impacts[tracked, loop.IMPACT_DIAMETER_M]
        state.craters["diameter_m"][ids] = d_formed
        state.layers.crater_diameter_m[ids] = d_formed
        state.craters["transient_diameter_m"][ids] = np.where(bedrock[tracked], chunk["transient_diameter_m"][sel][tracked],
                                                              reg["transient_diameter_m"][sel][tracked])

    # -- tallies
    def tally(self, final: bool = False):
        """Diffuse the aggregated sub-resolution degradation, then tally (``mode = "remove"``
        or the final tally); adapt the cadence. Returns the tally result or None."""
        cfg, state, n = self.cfg, self.state, self.cfg.surface.grid_size
        t0 = time.perf_counter()
        kt = cfg.degradation.background_diffusivity_m2 + (state.kappa_sum_m2 / n**2 if self.kappa_on else 0.0)
        if kt > 0:
            degradation.diffuse_periodic(state.surface.elevation_m, cfg.surface.pixel_size_m, kt)
            state.kappa_sum_m2 = 0.0
            state.tally_cache.mark_all()
        t1 = time.perf_counter()
        self.timings["diffusion"] += t1 - t0
        res = None
        mode = cfg.countability.mode
        if final or mode == "remove":
            cache = None if self.full_tally else state.tally_cache
            res = tally_mod.tally(state.layers, state.surface.elevation_m, params=self.params, mode=mode,
                                  min_pixels=cfg.tally.smallest_countable_px, cache=cache,
                                  crater_x_m=state.craters["x_m"], crater_y_m=state.craters["y_m"],
                                  share_cache=final,  # nothing changes the cache after the final tally
                                  threads=parallel.num_threads())
            if cache is None:
                state.tally_cache.forget()  # its stored measures are out of date now
            state.num_tallies += 1
            state.last_countable = int(res.countable.sum())
            if not final and cfg.tally.adaptive:
                killed = int(res.erased_now.sum())
                state.cadence = max(self.min_cadence, tally_mod.next_tally_after(
                    state.cadence, killed, n, target_per_px2=cfg.tally.target_kills_per_px2))
        self.timings["tally"] += time.perf_counter() - t1
        return res

    def observe(self):
        """The measurement of a stopped run: a "measure" tally on a copy of the surface."""
        return tally_mod.tally(self.state.layers, self.state.surface.elevation_m.copy(), params=self.params,
                               mode="measure", min_pixels=self.cfg.tally.smallest_countable_px)

    # -- boundaries
    def write_snapshot(self) -> None:
        t0 = time.perf_counter()
        self.state.snapshot_index += 1
        write_dem(self.out_dir / "snapshots" / f"dem_{self.state.snapshot_index:04d}.tif",
                  self.state.surface.elevation_m)
        self.timings["io"] += time.perf_counter() - t0

    def write_checkpoint(self) -> None:
        t0 = time.perf_counter()
        self.state.save(self.checkpoint, self.cfg_text)
        self.timings["io"] += time.perf_counter() - t0

    def at_boundary(self, end: int, stopping: bool, on_tally) -> None:
        """Tally, snapshot and checkpoint as the boundary `end` asks."""
        state, every = self.state, self.cfg.output.checkpoint_every
        if end == state.next_tally and end < self.total:
            tres = self.tally()
            state.next_tally = end + state.cadence
            if on_tally is not None and tres is not None:
                on_tally(end, state, tres)
        if end in self.snapshots and self.out_dir is not None:
            self.write_snapshot()
        if self.checkpoint is not None and ((every and end % every == 0 and end < self.total) or stopping):
            self.write_checkpoint()


def _rows(records, rows: slice):
    """The rows `rows` of ``(forms, (params, table_index, ray_u))`` (views: the loop writes
    into them)."""
    forms, ejecta = records
    return forms[rows], tuple(part[rows] for part in ejecta)


def _progress_bar(run: _Run, show: bool):
    if not show:
        return None
    return tqdm(total=run.total, initial=run.state.position, unit="impact", dynamic_ncols=True, leave=False)


def _update_bar(bar, run: _Run, num: int) -> None:
    if bar is None:
        return
    bar.update(num)
    el = max(time.perf_counter() - run.t_start, 1e-9)
    state = run.state
    # before the first tally (always, in measure mode) nothing has been measured yet
    bar.set_postfix(craters_s=f"{state.num_craters / el:.0f}",
                    countable=state.last_countable if state.num_tallies else "-")


def simulate(cfg: SimulationConfig, *, out_dir=None, resume: bool = False, stop_after=None,
             progress=None, on_tally=None, full_tally: bool = False) -> LoopResult:
    """Run one simulation; write checkpoints and snapshots under `out_dir` if given.

    This is the loop alone: :func:`ctem.run.run_config` (and :func:`ctem.simulate`) wrap
    it with the run directory (lock, completion marker, outputs).

    Parameters
    ----------
    cfg : SimulationConfig
    out_dir : path, optional
        Run directory (checkpoints, snapshots).
    resume : bool
        Continue from ``out_dir/checkpoint.npz``.
    stop_after : int, optional
        Stop (after writing a checkpoint) once this many impacts of the sequence are done;
        used to test resuming. The truth of a stopped run is that of its state then.
    progress : bool, optional
        Show a tqdm bar (default ``cfg.run.progress``).
    on_tally : callable, optional
        Called as ``on_tally(position, state, tally_result)`` after every intermediate
        tally (read-only use: for time series such as the approach to equilibrium).
    full_tally : bool
        Measure every crater at every tally instead of only those whose footprint changed
        (the same bits; module docstring).

    Returns
    -------
    LoopResult
    """
    run = _Run(cfg, out_dir, resume, full_tally=full_tally)
    state = run.state
    bar = _progress_bar(run, cfg.run.progress if progress is None else progress)
    stopped = False
    try:
        while state.position < run.total and not stopped:
            chunk_id, c0, c1 = run.chunk_bounds(state.position)
            t0 = time.perf_counter()
            chunk, prep, records = run.chunk_at(chunk_id, c0, c1)
            run.watch_stop(chunk, prep[0], c0, state.position, c1)
            c1 = min(c1, run.total)  # the stop rule may end the run inside this chunk
            run.draw_ahead(c1, run.total if stop_after is None else stop_after)
            run.timings["draw_scale"] += time.perf_counter() - t0
            if records is None:  # not drawn ahead: made here, as part of forming the chunk
                t0 = time.perf_counter()
                records = run.chunk_records(chunk, prep)
                run.timings["form_tag"] += time.perf_counter() - t0
            while state.position < c1 and not stopped:
                pos = state.position
                end = run.next_stop(pos, c1, stop_after)
                t0 = time.perf_counter()
                run.form_segment(chunk, prep, records, pos - c0, end - c0)
                run.timings["form_tag"] += time.perf_counter() - t0
                state.position = end
                stopped = stop_after is not None and end >= stop_after and end < run.total
                run.at_boundary(end, stopped, on_tally)
                _update_bar(bar, run, end - pos)
    finally:
        run.close()
    if bar is not None:
        bar.close()
    res = run.tally(final=True) if state.position >= run.total else run.observe()
    truth = truth_table(state, res)
    run.timings["total"] = time.perf_counter() - run.t_start
    return LoopResult(state=state, truth=truth, timings_s=run.timings, num_impacts=run.total,
                      inversion_note=run.note, rules=run.rules_summary())


__all__ = ["simulate", "LoopResult", "loop_options"]
