"""Impacts of a batch formed on several cores, with the bits of the one-core loop.

The impact loop (:mod:`ctem._kernels.loop`) forms the impacts of a batch one after the
other, and each impact reads and writes only the wrapped window of its stages (the union
window of :func:`ctem._kernels.loop.form_impact`: crater form, ejecta with its
blanketing diffusion, tagged footprint, collapse box, plus a margin). Two impacts whose
windows do not meet therefore commute: forming them in either order, or at the same
time, leaves every pixel, tag and counter as the sequential order does. This is the
classical wavefront (level) schedule of a dependency graph:

* :func:`assign_waves` gives each impact ``wave = 1 + max(wave of every earlier impact
  whose window meets its window)``, on a coarse tile grid (two windows "meet" when they
  share a tile, which is conservative: it can only add dependencies). Within a wave no
  two windows meet; an impact that meets an earlier one comes in a later wave. So
  forming the waves in order, the impacts of a wave in any order or at once, gives what
  forming the impacts in their drawn order gives, bit for bit (every floating-point
  operation of an impact sees the same inputs; the counters are integer sums).
* :func:`form_waves` forms the waves in order; within a wave each thread (``numba.prange``,
  each with its own scratch and counters) takes the next impact not yet taken from a shared
  atomic counter (:func:`ctem._kernels.bitcast.fetch_add`) until none is left, so that a
  thread that drew a large crater does not hold the others at the wave's end (crater costs
  span orders of magnitude; a split into equal blocks of impacts left one thread idle for
  much of each wave). Impacts whose window is wider than the per-thread scratch are formed
  first in their wave, one at a time, with the full-size scratch.

Layered targets (:func:`ctem._kernels.loop.form_batch_layered`): the layer of an impact is
chosen from the ejecta cover at its centre pixel (:func:`ctem._kernels.loop.choose_formed`).
The cover at a centre pixel can only be changed by an impact whose window holds that
pixel; no other impact of the wave has such a window, and every earlier impact that has
one is in an earlier wave, so the choice is the sequential one whether it is made before the wave is
formed or by the thread that forms the impact. The threads make it for a wave of several
impacts none of which is big; the main thread for the others (:func:`choose_layers`),
before the wave (on a 1000^2 Sinus Medii state, two threads, the choice was 6 % of the CPU
samples, made by the main thread alone while the other waited). Tracked craters get their
ids in the drawn order of the impacts that are formed. An impact that leaves a resolvable
mark in both layers is formed whatever the layer, so its id is known before the run (its
rank among such impacts); an impact to be tracked that is formable in one layer only is a
*barrier*: it gets a wave of its own, after every earlier impact and before every later
one, and the ids after it start from the count it leaves.

The tile grid of the waves is independent of the tally's dirty tiles
(:func:`ctem._kernels.tally.mark_window`), which :func:`ctem._kernels.loop.form_impact`
still marks (concurrent marks of the same tile all write 1).
"""

import numba
import numpy as np

from ctem._kernels.bitcast import borrowed, fetch_add
from ctem._kernels.ejecta import EJECTA_DTYPE
from ctem._kernels.loop import (IMPACT_DIAMETER_M, IMPACT_ID, IMPACT_X_M, IMPACT_Y_M, LAYER_NOT_FORMED, STAT_SIZE,
                                choose_formed, form_impact)
from ctem._kernels.stamp import FORM_DTYPE, WIN_COL0, WIN_HEIGHT, WIN_ROW0, WIN_SIZE, WIN_WIDTH, window_spec
from ctem._kernels.tags import footprint_radius_m
from ctem._kernels.tally import TILES_MAX, TILES_SET, visit_tiles
from ctem._numba import jit

#: Side of the wave tiles [px]: large enough that a small crater's window meets a few
#: tiles, small enough that nearby small craters rarely share one.
WAVE_TILE_PX = 8

#: Extra pixels added around each impact's window when its tiles are found: the stage
#: kernels read and write inside the union window (margin 1 px included); one more pixel
#: keeps the schedule safe against a stage that reads its neighbours' cells.
WAVE_MARGIN_PX = 2

#: Row length [8-byte words] of the per-thread window specs and counters: 512 bytes, so
#: that no two threads' rows share a cache line.
PAD_WORDS = 64

#: A wave with fewer impacts than this is formed on one thread (a parallel launch costs
#: more than it saves), unless its windows are large (:data:`PARALLEL_MIN_WINDOW_PX`).
PARALLEL_MIN_IMPACTS = 32

#: A wave of at least two impacts (besides its ``big`` ones) whose windows hold this many
#: pixels in all (each window counted as the square of its larger side) is formed on
#: several threads however few its impacts: a parallel launch costs some microseconds, the
#: stages some tens of nanoseconds a window pixel, so a launch is then under 1 % of the
#: wave. By impact counts alone the peer list (200 craters of 5-55 px with ejecta to 4 R,
#: ``benchmarks/bench_peer.py``; 8 waves of 1-98 impacts) went wholly to the one-core loop
#: (``ctem.run.parallel.MIN_MEAN_WAVE``), and of its waves only two held 32 impacts; small
#: craters (a Sinus Medii wave: hundreds of windows of 5-7 px) still go by their count.
PARALLEL_MIN_WINDOW_PX = 16384


@jit
def impact_reach_m(form, diameter_m, pixel_size_m, ejecta_max_radius_m, do_ejecta, do_collapse):
    """Radius of the union window of an impact's stages around its centre [m]: the crater
    form's reach, the tagged footprint, the ejecta truncation radius (if emplaced) and the
    collapse box's half-width ``D`` (if collapse is on); as
    :func:`ctem._kernels.loop.form_impact`."""
    reach_m = max(form.reach_m, footprint_radius_m(diameter_m, pixel_size_m))
    if do_ejecta and ejecta_max_radius_m > 0.0:
        reach_m = max(reach_m, ejecta_max_radius_m)
    if do_collapse:
        reach_m = max(reach_m, diameter_m)
    return reach_m


@jit
def _wave_tiles(tile_wave, tile_px, spec, n, op, value):
    """:func:`ctem._kernels.tally.visit_tiles` on the window `spec`."""
    return visit_tiles(tile_wave, tile_px, spec[WIN_ROW0], spec[WIN_HEIGHT], spec[WIN_COL0], spec[WIN_WIDTH], n,
                       op, value)


@jit
def batch_reach_m(impacts, forms, ej_params, options, pixel_size_m, reach_m):
    """:func:`impact_reach_m` of every impact of a batch, into `reach_m` (the larger of the
    value already there and the impact's: call it for each layer of a layered target)."""
    do_ejecta = options.ejecta
    do_collapse = options.collapse
    for i in range(impacts.shape[0]):
        r = impact_reach_m(forms[i], impacts[i, IMPACT_DIAMETER_M], pixel_size_m, ej_params[i].max_radius_m,
                           do_ejecta, do_collapse)
        reach_m[i] = max(reach_m[i], r)


@jit
def assign_waves(impacts, reach_m, barrier, pixel_size_m, n, tile_px, wave, window_px):
    """Wave of every impact of a batch (module docstring), in place; returns the number of
    waves.

    Parameters
    ----------
    impacts : (m, IMPACT_SIZE) float64 ndarray
        Centres in the ``IMPACT_X_M``, ``IMPACT_Y_M`` columns [m].
    reach_m : (m,) float64 ndarray
        Radius of each impact's union window [m] (:func:`batch_reach_m`).
    barrier : (m,) uint8 ndarray
        1 for an impact that must have a wave of its own, after every earlier impact and
        before every later one.
    pixel_size_m : float
        Pixel side [m].
    n : int
        Grid size [px].
    tile_px : int
        Side of the wave tiles [px].
    wave : (m,) int64 ndarray
        Written: the wave of each impact, from 1.
    window_px : (m,) int64 ndarray
        Written: the larger side of each impact's window [px] (its scratch need).
    """
    num_tiles = (n + tile_px - 1) // tile_px
    tile_wave = np.zeros((num_tiles, num_tiles), dtype=np.int64)
    spec = np.zeros(WIN_SIZE, dtype=np.int64)
    num_waves = 0
    floor = 1
    for i in range(impacts.shape[0]):
        window_spec(spec, n, pixel_size_m, impacts[i, IMPACT_X_M], impacts[i, IMPACT_Y_M], reach_m[i],
                    WAVE_MARGIN_PX)
        if barrier[i] != 0:
            w = num_waves + 1
            floor = w + 1
        else:
            w = max(_wave_tiles(tile_wave, tile_px, spec, n, TILES_MAX, 0) + 1, floor)
        _wave_tiles(tile_wave, tile_px, spec, n, TILES_SET, w)
        wave[i] = w
        window_px[i] = max(spec[WIN_HEIGHT], spec[WIN_WIDTH])
        num_waves = max(num_waves, w)
    return num_waves


@jit
def choose_layers(order, lo, hi, ejecta_thickness_m, crater_diameter_m, pixel_size_m, impacts, forms, ejecta,
                  layered, rank, ids):
    """Choose the layer of the impacts ``order[lo:hi]`` (one wave) as
    :func:`ctem._kernels.loop.form_batch_layered` does, copy the bedrock's rows over the
    regolith's where it is chosen, and give the tracked ones formed their ids.

    `ids` is an (2,) int64 array ``(base, count)``: an impact with ``rank[i] >= 0``
    (tracked, formable in both layers) gets the id ``base + rank[i]`` and adds 1 to
    ``count``; one with ``rank[i] < 0`` to be tracked (a barrier, alone in its wave) gets
    ``base + count`` if it is formed, and then starts a new count: ``base`` moves past it.
    The impacts not formed get id 0 and ``layer_out >= LAYER_NOT_FORMED``.
    """
    for k in range(lo, hi):
        i = order[k]
        tracked = impacts[i, IMPACT_ID] > 0.0
        if rank[i] < 0 and tracked:  # a barrier: close the count before it
            ids[0] += ids[1]
            ids[1] = 0
            if choose_formed(i, ejecta_thickness_m, crater_diameter_m, pixel_size_m, impacts, forms, ejecta, layered,
                             ids[0]):
                ids[0] += 1
        elif choose_formed(i, ejecta_thickness_m, crater_diameter_m, pixel_size_m, impacts, forms, ejecta, layered,
                           ids[0] + rank[i]) and tracked:
            ids[1] += 1


@jit(parallel=True)
def form_waves(elevation_m, ejecta_thickness_m, tags, crater_diameter_m, pixel_size_m, impacts, forms, ejecta,
               options, scratch, thread_scratch, stats, thread_stats, dirty_tiles, tile_px, order, wave_start,
               big, wave_parallel, layered, rank, use_layers):
    """Form the impacts of a batch wave by wave (module docstring); in place, with the
    effects of :func:`ctem._kernels.loop.form_batch_layered`, bit for bit (or, with
    `use_layers` False and the ids given in the impacts' id column,
    :func:`ctem._kernels.loop.form_batch_marking`).

    Parameters
    ----------
    elevation_m ... tile_px
        As :func:`ctem._kernels.loop.form_batch_marking`; `scratch` is the full-size
        scratch (as large as every window of the batch).
    thread_scratch : tuple (window, kappa, work)
        Per-thread scratch: shapes (T, h, w), (T, h, w), (T, 3, h, w), for impacts whose
        window fits in (h, w).
    thread_stats : (T, PAD_WORDS) int64 ndarray
        Per-thread counters (the first ``STAT_SIZE`` of each row; the rest keeps the rows
        on cache lines of their own), zeroed here and added to `stats` at the end.
    order : (m,) int64 ndarray
        The impacts sorted by wave, the impacts of each wave that need the full-size
        scratch (`big`) first.
    wave_start : (num_waves + 1,) int64 ndarray
        Wave ``w`` is ``order[wave_start[w]:wave_start[w + 1]]``.
    big : (m,) uint8 ndarray
        1 where an impact's window is larger than the per-thread scratch.
    wave_parallel : (num_waves,) uint8 ndarray
        1 where a wave's impacts other than its `big` ones are formed on all threads, 0 on
        one (:func:`parallel_waves`).
    layered, rank, use_layers
        The bedrock's values as :func:`ctem._kernels.loop.form_batch_layered`, and the
        id rank of the tracked impacts formable in both layers (:func:`choose_layers`),
        used where `use_layers` (then `impacts`' id column is 1 for an impact to be
        tracked); else `layered` is any tuple of those types (:func:`no_layers`).
    """
    (elevation_m, ejecta_thickness_m, tags, crater_diameter_m, impacts, forms, ejecta, scratch, thread_scratch,
     stats, thread_stats, dirty_tiles, order, wave_start, big, wave_parallel, layered, rank) = borrowed(
        (elevation_m, ejecta_thickness_m, tags, crater_diameter_m, impacts, forms, ejecta, scratch, thread_scratch,
         stats, thread_stats, dirty_tiles, order, wave_start, big, wave_parallel, layered, rank))
    num_threads = thread_stats.shape[0]
    thread_stats[:, :] = 0
    t_window, t_kappa, t_work = thread_scratch
    spec = np.zeros(WIN_SIZE, dtype=np.int64)
    num_rays = ejecta[3].shape[1]
    reach = np.zeros(num_rays)
    # one cache line and more apart: threads writing neighbouring words of one line would
    # make it bounce between cores at every window computed (false sharing)
    specs = np.zeros((num_threads, PAD_WORDS), dtype=np.int64)
    reaches = np.zeros((num_threads, PAD_WORDS * (1 + num_rays // PAD_WORDS)))
    ids = np.zeros(2, dtype=np.int64)
    if use_layers:
        ids[0] = layered[7][0]
    taken = np.zeros(wave_start.shape[0], dtype=np.int64)  # by wave: impacts taken by the threads so far
    # by thread: tracked craters formed in the wave, when the threads choose the layers (padded rows)
    counts = np.zeros((num_threads, PAD_WORDS), dtype=np.int64)
    for w in range(wave_start.shape[0] - 1):
        lo = wave_start[w]
        hi = wave_start[w + 1]
        # The threads choose the layers of a wave of several impacts none of which is big (no
        # barrier either: a barrier has a wave of its own); the choice of each is its own.
        in_thread = use_layers and hi - lo > 1 and big[order[lo]] == 0
        if use_layers and not in_thread:
            choose_layers(order, lo, hi, ejecta_thickness_m, crater_diameter_m, pixel_size_m, impacts, forms,
                          ejecta, layered, rank, ids)
        k = lo
        while k < hi and big[order[k]] != 0:
            i = order[k]
            if not (use_layers and layered[6][i] >= LAYER_NOT_FORMED):
                form_impact(i, elevation_m, ejecta_thickness_m, tags, crater_diameter_m, pixel_size_m, impacts,
                            forms, ejecta, options, scratch, thread_stats[0], dirty_tiles, tile_px, spec, reach)
            k += 1
        count = hi - k
        blocks = min(num_threads if wave_parallel[w] != 0 else 1, count)
        for t in numba.prange(blocks):
            local = (t_window[t], t_kappa[t], t_work[t])
            local_stats = thread_stats[t]
            local_spec = specs[t]
            local_reach = reaches[t, :num_rays]
            while True:  # each thread takes the wave's next impact until none is left
                q = fetch_add(taken, w, 1)
                if q >= count:
                    break
                i = order[k + q]
                if in_thread:
                    tracked = impacts[i, IMPACT_ID] > 0.0
                    if not choose_formed(i, ejecta_thickness_m, crater_diameter_m, pixel_size_m, impacts, forms,
                                         ejecta, layered, ids[0] + rank[i]):
                        continue
                    if tracked:
                        counts[t, 0] += 1
                elif use_layers and layered[6][i] >= LAYER_NOT_FORMED:
                    continue
                form_impact(i, elevation_m, ejecta_thickness_m, tags, crater_diameter_m, pixel_size_m, impacts,
                            forms, ejecta, options, local, local_stats, dirty_tiles, tile_px, local_spec,
                            local_reach)
        if in_thread:
            for t in range(num_threads):
                ids[1] += counts[t, 0]
                counts[t, 0] = 0
    if use_layers:
        layered[7][0] = ids[0] + ids[1]
    for t in range(num_threads):
        for s in range(STAT_SIZE):
            stats[s] += thread_stats[t, s]


def no_layers():
    """A `layered` argument of :func:`form_waves` for a batch without layers (never read),
    of the types a layered batch passes, so that both use one compiled kernel."""
    one = np.zeros(1)
    return (one, np.zeros(1, dtype=FORM_DTYPE), np.zeros(1, dtype=EJECTA_DTYPE), np.zeros(1, dtype=np.int64),
            one, np.zeros(1, dtype=np.uint8), np.zeros(1, dtype=np.int8), np.zeros(1, dtype=np.int64))


def union_reach_m(impacts, forms, ej_params, options, pixel_size_m, alt=None):
    """:func:`impact_reach_m` of every impact of a batch [m]; on a layered target `alt` gives
    the bedrock's ``(diameter_m, forms, ej_params)`` and the reach is the larger of the two."""
    reach = np.zeros(impacts.shape[0])
    batch_reach_m(impacts, forms, ej_params, options, pixel_size_m, reach)
    if alt is not None:
        alt_impacts = impacts.copy()
        alt_impacts[:, IMPACT_DIAMETER_M] = alt[0]
        batch_reach_m(alt_impacts, alt[1], alt[2], options, pixel_size_m, reach)
    return reach


def schedule(impacts, forms, ej_params, options, pixel_size_m, n, *, alt=None, tracked=None, formable=None,
             thread_window_px=256):
    """``(order, wave_start, big, rank, wave_parallel, window_area_px)`` of a batch for
    :func:`form_waves`; the last is the summed area of its windows other than the `big` ones
    [px^2] (:func:`parallel_waves`).

    The reach of each impact is :func:`union_reach_m` (with the bedrock's `alt` on a
    layered target). `tracked` (m,) bool and `formable` (m,) uint8 (bits as
    :func:`ctem._kernels.loop.form_batch_layered`) give the id ranks and barriers of a
    layered batch. Impacts whose window is wider than `thread_window_px` pixels are `big`.
    """
    m = impacts.shape[0]
    reach = union_reach_m(impacts, forms, ej_params, options, pixel_size_m, alt)
    rank = np.full(m, -1, dtype=np.int64)
    barrier = np.zeros(m, dtype=np.uint8)
    if tracked is not None:
        both = (formable & 3) == 3
        barrier[tracked & ~both] = 1
        segment = np.cumsum(barrier)  # barriers split the batch into segments
        certain = tracked & both
        counts = np.cumsum(certain) - certain  # certain impacts before each, batch-wide
        first = np.zeros(m, dtype=np.int64)  # count before the segment's start
        starts = np.flatnonzero(barrier)
        seg_first = np.concatenate(([0], counts[starts]))
        first = seg_first[segment]
        rank[certain] = (counts - first)[certain]
    wave = np.zeros(m, dtype=np.int64)
    window_px = np.zeros(m, dtype=np.int64)
    num_waves = assign_waves(impacts, reach, barrier, pixel_size_m, n, WAVE_TILE_PX, wave, window_px)
    big = (window_px > thread_window_px).astype(np.uint8)
    order = np.empty(m, dtype=np.int64)
    wave_start = np.empty(num_waves + 1, dtype=np.int64)
    wave_order(wave, big, num_waves, order, wave_start)
    wave_parallel = np.zeros(num_waves, dtype=np.uint8)
    window_area_px = parallel_waves(wave, big, window_px, wave_parallel)
    return order, wave_start, big, rank, wave_parallel, window_area_px


@jit
def parallel_waves(wave, big, window_px, wave_parallel):
    """Which waves :func:`form_waves` forms on all threads, into `wave_parallel`
    (num_waves,) uint8: those with at least two impacts other than their `big` ones and
    either :data:`PARALLEL_MIN_IMPACTS` of them or :data:`PARALLEL_MIN_WINDOW_PX` pixels in
    their windows (each the square of `window_px`, its larger side). Returns the summed
    area of the batch's windows other than its `big` ones [px^2]."""
    num_waves = wave_parallel.shape[0]
    count = np.zeros(num_waves, dtype=np.int64)
    area = np.zeros(num_waves, dtype=np.int64)
    for i in range(wave.shape[0]):
        if big[i] == 0:
            count[wave[i] - 1] += 1
            area[wave[i] - 1] += window_px[i] * window_px[i]
    total = 0
    for w in range(num_waves):
        total += area[w]
        if count[w] >= 2 and (count[w] >= PARALLEL_MIN_IMPACTS or area[w] >= PARALLEL_MIN_WINDOW_PX):
            wave_parallel[w] = 1
    return total


@jit
def wave_order(wave, big, num_waves, order, wave_start):
    """The impacts sorted by wave (from 1), the `big` ones first in each, in batch order
    otherwise, into `order` (m,); ``wave_start[w]`` (num_waves + 1,) the impacts in waves
    ``<= w``. A counting sort (stable): the order of ``np.lexsort((1 - big, wave))`` in O(m)."""
    counts = np.zeros(2 * num_waves + 1, dtype=np.int64)  # key 2 (wave - 1) + (1 - big), shifted by one
    for i in range(wave.shape[0]):
        counts[2 * (wave[i] - 1) + (1 - big[i]) + 1] += 1
    for k in range(1, counts.shape[0]):
        counts[k] += counts[k - 1]
    for w in range(num_waves + 1):
        wave_start[w] = counts[2 * w]
    for i in range(wave.shape[0]):
        key = 2 * (wave[i] - 1) + (1 - big[i])
        order[counts[key]] = i
        counts[key] += 1
