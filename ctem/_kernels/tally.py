"""Compiled measurement of every tracked crater (R_d, sigma, R_sigma) and tag erasure.

Kernel rules (docs/architecture.md): arguments are only ndarrays and scalars, outputs
are passed in and filled in place, no random numbers. The tally kernels scan the whole
tag grid once (that is their job), and allocate only per-entry work arrays (one int64
per stored tag), never a grid. Pure-NumPy twins with the same names are in
``tests/reference/tally.py``.

The measurement follows ctem-as-coded 2.8 (``crater_tally_observed.f90@1945b54``) and the
paper's Section 2.4 (Eqs. 11-14 of the tex source: ``e:Rddef``, ``e:Rsigdef``,
``e:sigmadef``, ``e:mudef``). For one crater, with ``b`` its stored (rim-raised) baseline:

* rim pixels: ``rim_k = elevation - b``; mean rim height ``h_rim = mean(rim_k)`` [m];
* bowl pixels: current depth below the mean rim ``x_k = h_rim - (elevation - b)`` [m] and
  original depth ``o_k`` (``tag_original_depth_m``) [m];
* the originally deepest ``n_sel = max(1, ceil(bowl_fraction * n_bowl))`` bowl pixels
  (largest ``o_k``), together with any pixel tied with the last of them, so that the
  result does not depend on the order pixels are scanned in (symmetric craters have
  many equal original depths): ``current_depth_m = mean x_k``, ``original_depth_m =
  mean o_k`` over them;
* ``R_d = current_depth_m / original_depth_m`` (paper Eq. ``e:Rddef``);
* ``sigma_m`` = standard deviation over **all** bowl pixels of ``x_k - o_k`` (paper Eq.
  ``e:sigmadef``), with divisor ``n_bowl - sigma_ddof`` (0: the paper's 1/N; 1: the
  code's 1/(n-1));
* ``R_sigma = log10(sigma_m / current_depth_m)`` (paper Eq. ``e:Rsigdef``).

Status codes (``STATUS_*``) and the defined values of the degenerate cases, never 0/0:

* ``STATUS_MEASURED`` (0): as above. ``sigma_m = 0`` gives ``R_sigma = -inf`` (a pristine
  crater); ``current_depth_m <= 0`` (filled to or above its mean rim) gives ``R_sigma =
  +inf`` and ``R_d <= 0``.
* ``STATUS_TOO_FEW_PIXELS`` (1): ``n_rim + n_bowl <= min_pixels`` (v1.1
  ``SMALLESTCOUNTABLE = 10``), including craters with no tag left.
* ``STATUS_NO_RIM_OR_BOWL`` (2): no rim pixel, or fewer than 2 bowl pixels, or no more
  bowl pixels than ``sigma_ddof`` (v1.1: ``n_bowl <= 1 or n_rim = 0``).
* ``STATUS_NO_ORIGINAL_DEPTH`` (3): ``original_depth_m <= 0`` (the crater never was a
  depression below its rim, so R_d has no meaning).

For status 1-3, ``r_d``, ``r_sigma``, ``sigma_m`` and the depths are NaN.

The v1.1 code did not handle ``n_bowl <= 5`` (``ceil(0.2 n) = 1``; its walk stores the
depths at ``i == ntot`` but starts at ``i = 2``, leaving ``R_d = 0/0``). Here those
craters use their single deepest bowl pixel, which is the definition applied to one.
"""

import numba
import numpy as np

from ctem._kernels.bitcast import borrowed, fetch_add
from ctem._kernels.fastmath import log10
from ctem._kernels.stamp import wrap
from ctem._kernels.tags import footprint_radius_m, wrapped_window
from ctem._numba import jit

STATUS_MEASURED = 0
STATUS_TOO_FEW_PIXELS = 1
STATUS_NO_RIM_OR_BOWL = 2
STATUS_NO_ORIGINAL_DEPTH = 3

#: Columns of the ``measures`` output of :func:`measure_craters`.
MEASURE_COLUMNS = ("r_d", "r_sigma", "sigma_m", "current_depth_m", "original_depth_m")
#: Columns of the ``counts`` output of :func:`measure_craters`.
COUNT_COLUMNS = ("n_rim", "n_bowl", "status")


@jit
def measure_craters(tag_id, tag_is_rim, tag_baseline_m, tag_original_depth_m, elevation_m,
                    bowl_fraction, min_pixels, sigma_ddof, measures, counts):
    """Measure R_d, sigma and R_sigma of every crater id, filling `measures` and `counts`.

    Parameters
    ----------
    tag_id, tag_is_rim, tag_baseline_m, tag_original_depth_m : (n, n, L) ndarrays
        The tag layers (int32, uint8, float32, float32); read only.
    elevation_m : (n, n) float64 ndarray
        Current elevation [m].
    bowl_fraction : float
        Fraction of the bowl pixels, originally deepest first, in the depth measure
        [dimensionless] (v1.1 ``BOWLFRAC = 0.2``).
    min_pixels : int
        A crater needs more than this many tagged pixels to be measured (v1.1: 10).
    sigma_ddof : int
        Delta degrees of freedom of sigma: 0 (paper Eq. ``e:sigmadef``) or 1 (as coded).
    measures : (num_ids, 5) float64 ndarray
        Output, one row per crater id (row 0 unused): :data:`MEASURE_COLUMNS`.
        Overwritten in full.
    counts : (num_ids, 3) int64 ndarray
        Output: :data:`COUNT_COLUMNS` (rim pixels, bowl pixels, status). Overwritten.

    Notes
    -----
    Precondition (checked by :func:`ctem.tally.measure`): every stored id is < num_ids.
    Cost: one pass over the ``n*n*L`` slots, then sum over craters of
    ``n_bowl log n_bowl`` for the sort by original depth.
    """
    n = tag_id.shape[0]
    num_layers = tag_id.shape[2]
    num_ids = measures.shape[0]
    # CSR grouping of the stored tags by crater id: start[c] .. start[c + 1] are crater c's
    # slots, each ``(row * n + col) * L + k``, in int32 where every slot fits (half the
    # memory: 4 bytes a stored tag, on a 2000^2 grid of 10 layers 80 MB less)
    start = np.zeros(num_ids + 1, dtype=np.int64)
    for row in range(n):
        for col in range(n):
            for k in range(num_layers):
                cid = tag_id[row, col, k]
                if cid != 0:
                    start[cid + 1] += 1
    for cid in range(num_ids):
        start[cid + 1] += start[cid]
    # int32 slots where every slot fits, else int64 (two calls: numba types a variable once)
    if n * n * num_layers <= np.iinfo(np.int32).max:
        _measure_all(_group_slots(tag_id, start, np.empty(start[num_ids], dtype=np.int32)), start, n, num_layers,
                     tag_is_rim, tag_baseline_m, tag_original_depth_m, elevation_m, bowl_fraction, min_pixels,
                     sigma_ddof, measures, counts)
    else:
        _measure_all(_group_slots(tag_id, start, np.empty(start[num_ids], dtype=np.int64)), start, n, num_layers,
                     tag_is_rim, tag_baseline_m, tag_original_depth_m, elevation_m, bowl_fraction, min_pixels,
                     sigma_ddof, measures, counts)


@jit
def _group_slots(tag_id, start, slot):
    """Fill `slot` with the slots of each crater in grid order, using `start` (the CSR
    offsets) as the write positions and then restoring it (no copy of `start`); returns `slot`."""
    n = tag_id.shape[0]
    num_layers = tag_id.shape[2]
    for row in range(n):
        for col in range(n):
            for k in range(num_layers):
                cid = tag_id[row, col, k]
                if cid != 0:
                    slot[start[cid]] = (row * n + col) * num_layers + k
                    start[cid] += 1
    for cid in range(start.shape[0] - 1, 0, -1):  # start[c] is now c's end, start[c + 1]'s old value
        start[cid] = start[cid - 1]
    start[0] = 0
    return slot


@jit
def _measure_all(slot, start, n, num_layers, tag_is_rim, tag_baseline_m, tag_original_depth_m, elevation_m,
                 bowl_fraction, min_pixels, sigma_ddof, measures, counts):
    """:func:`_measure_one` of every crater id, from the grouped slots."""
    num_ids = measures.shape[0]
    max_entries = 0
    for cid in range(num_ids):
        max_entries = max(max_entries, start[cid + 1] - start[cid])
    cur = np.empty(max_entries, dtype=np.float64)
    orig = np.empty(max_entries, dtype=np.float64)
    for cid in range(num_ids):
        _measure_one(cid, slot, start[cid], start[cid + 1], n, num_layers, tag_is_rim, tag_baseline_m,
                     tag_original_depth_m, elevation_m, bowl_fraction, min_pixels, sigma_ddof, cur, orig,
                     measures, counts)


@jit
def _measure_one(cid, slot, lo, hi, n, num_layers, tag_is_rim, tag_baseline_m, tag_original_depth_m,
                 elevation_m, bowl_fraction, min_pixels, sigma_ddof, cur, orig, measures, counts):
    """Measure crater `cid` from its tags ``slot[lo:hi]`` (``(row * n + col) * L + k``, in
    increasing order); fill ``measures[cid]`` and ``counts[cid]`` (the module docstring).

    The one place the measurement is computed: the full tally (:func:`measure_craters`)
    and the incremental one (:func:`measure_listed`) both call it with a crater's tags in
    the same (increasing) order, so they give the same bits. `cur`, `orig`: float64
    scratch of at least ``hi - lo`` entries.
    """
    for c in range(measures.shape[1]):
        measures[cid, c] = np.nan
    n_rim = 0
    n_bowl = 0
    rim_sum = 0.0
    for e in range(lo, hi):
        s = slot[e]
        k = s % num_layers
        pix = s // num_layers
        row = pix // n
        col = pix % n
        height_m = elevation_m[row, col] - tag_baseline_m[row, col, k]
        if tag_is_rim[row, col, k] != 0:
            rim_sum += height_m
            n_rim += 1
        else:
            cur[n_bowl] = height_m
            orig[n_bowl] = tag_original_depth_m[row, col, k]
            n_bowl += 1
    counts[cid, 0] = n_rim
    counts[cid, 1] = n_bowl
    if n_rim + n_bowl <= min_pixels:
        counts[cid, 2] = STATUS_TOO_FEW_PIXELS
        return
    if n_rim == 0 or n_bowl < 2 or n_bowl <= sigma_ddof:
        counts[cid, 2] = STATUS_NO_RIM_OR_BOWL
        return
    rim_mean_m = rim_sum / n_rim
    # Change in depth of every bowl pixel; its mean and spread (two-pass, exact
    # equivalent of the code's Welford recurrence).
    diff_sum = 0.0
    for b in range(n_bowl):
        cur[b] = rim_mean_m - cur[b]  # now the current depth below the mean rim
        diff_sum += cur[b] - orig[b]
    diff_mean = diff_sum / n_bowl
    sq_sum = 0.0
    for b in range(n_bowl):
        d = cur[b] - orig[b] - diff_mean
        sq_sum += d * d
    sigma_m = np.sqrt(sq_sum / (n_bowl - sigma_ddof))
    # The originally deepest n_sel bowl pixels.
    n_sel = max(1, int(np.ceil(bowl_fraction * n_bowl)))
    order = np.argsort(-orig[:n_bowl])
    # Pixels tied with the last selected one are all included, so the selection (and
    # the measure) does not depend on the order in which pixels are scanned.
    cutoff_m = orig[order[n_sel - 1]]
    cur_sum = 0.0
    orig_sum = 0.0
    n_deep = 0
    for i in range(n_bowl):
        if orig[order[i]] < cutoff_m:
            break
        cur_sum += cur[order[i]]
        orig_sum += orig[order[i]]
        n_deep += 1
    current_depth_m = cur_sum / n_deep
    original_depth_m = orig_sum / n_deep
    if not original_depth_m > 0.0:
        counts[cid, 2] = STATUS_NO_ORIGINAL_DEPTH
        return
    counts[cid, 2] = STATUS_MEASURED
    measures[cid, 0] = current_depth_m / original_depth_m
    if current_depth_m <= 0.0:
        measures[cid, 1] = np.inf
    elif sigma_m == 0.0:
        measures[cid, 1] = -np.inf
    else:
        measures[cid, 1] = log10(sigma_m / current_depth_m)  # fastmath: the same bits on every CPU
    measures[cid, 2] = sigma_m
    measures[cid, 3] = current_depth_m
    measures[cid, 4] = original_depth_m


@jit
def erase_craters(tag_id, tag_is_rim, tag_baseline_m, tag_original_depth_m, erase):
    """Erase, in place, every tag of the craters flagged in `erase`; return the slots freed.

    Parameters
    ----------
    tag_id, tag_is_rim, tag_baseline_m, tag_original_depth_m : (n, n, L) ndarrays
        The tag layers. Modified in place: erased slots become empty (all fields 0).
    erase : (num_ids,) uint8 ndarray
        1 for each crater id whose tags go. Every stored id must be < num_ids.

    Returns
    -------
    num_slots : int
        Number of (pixel, layer) tags erased. Topography is never touched.
    """
    n = tag_id.shape[0]
    num_layers = tag_id.shape[2]
    num_slots = 0
    for row in range(n):
        for col in range(n):
            for k in range(num_layers):
                cid = tag_id[row, col, k]
                if cid != 0 and erase[cid] != 0:
                    tag_id[row, col, k] = 0
                    tag_is_rim[row, col, k] = 0
                    tag_baseline_m[row, col, k] = 0.0
                    tag_original_depth_m[row, col, k] = 0.0
                    num_slots += 1
    return num_slots


# ---------------------------------------------------------------- the incremental tally
# A crater's measure reads only its own tags and the elevation under them, and all its
# tags lie in its footprint window (``ctem._kernels.tags.wrapped_window`` of the footprint
# radius: the window ``tag_crater`` visited). So it can change only where something
# changed the elevation, a tag baseline or the tags inside that window. The impact loop
# marks, on a coarse periodic grid of ``tile_px``-pixel tiles, every tile its stages
# touched (:func:`mark_window`); a tally measures again only the craters whose footprint
# window meets a marked tile (:func:`stale_craters`, :func:`measure_listed`) and keeps
# the stored measures of the others.


@jit
def axis_runs(start, count, n):
    """The wrapped 1-D window ``{(start + i) mod n : 0 <= i < count}`` as two increasing
    runs of grid indices ``[lo1, hi1)`` then ``[lo2, hi2)`` (the first empty if it does
    not wrap): visiting them in that order visits the window in increasing grid order."""
    if count >= n:
        return 0, n, 0, 0
    s = wrap(start, n)
    if s + count <= n:
        return s, s + count, 0, 0
    return 0, s + count - n, s, n


@jit
def crater_window(x_m, y_m, diameter_m, pixel_size_m, n):
    """``(row_start, num_rows, col_start, num_cols)`` of a crater's footprint window: the
    very window ``ctem._kernels.tags.tag_crater`` tagged in, so it holds all the crater's tags."""
    reach_px = footprint_radius_m(diameter_m, pixel_size_m) / pixel_size_m
    row0, num_rows = wrapped_window(y_m / pixel_size_m, reach_px, n)
    col0, num_cols = wrapped_window(x_m / pixel_size_m, reach_px, n)
    return row0, num_rows, col0, num_cols


#: Operations of :func:`visit_tiles`.
TILES_SET = 0  #: set every tile met to `value`; returns `value`
TILES_ANY = 1  #: 1 at the first tile met that is not 0, else 0
TILES_MAX = 2  #: the largest value of the tiles met (0 if none)


@jit
def visit_tiles(tiles, tile_px, row0, num_rows, col0, num_cols, n, op, value):
    """Visit the tiles of a tile grid that meet a wrapped pixel window and apply `op`
    (:data:`TILES_SET`, :data:`TILES_ANY`, :data:`TILES_MAX`) to them; the one tile walk of
    the dirty-tile marks (:func:`mark_window`, :func:`stale_craters`) and of the wave
    schedule (``ctem._kernels.waves.assign_waves``).

    Tile ``(a, b)`` holds the pixels ``a*tile_px <= row < (a+1)*tile_px``, likewise for
    columns; the window is rows ``(row0 + i) mod n`` for ``i < num_rows``, likewise
    columns (``num_rows >= n``: every row).
    """
    r = axis_runs(row0, num_rows, n)
    c = axis_runs(col0, num_cols, n)
    best = 0
    for ra in range(2):
        r_lo, r_hi = (r[0], r[1]) if ra == 0 else (r[2], r[3])
        if r_hi <= r_lo:
            continue
        for ca in range(2):
            c_lo, c_hi = (c[0], c[1]) if ca == 0 else (c[2], c[3])
            if c_hi <= c_lo:
                continue
            for a in range(r_lo // tile_px, (r_hi - 1) // tile_px + 1):
                for b in range(c_lo // tile_px, (c_hi - 1) // tile_px + 1):
                    if op == TILES_SET:
                        if tiles[a, b] != value:  # no store to a line other threads read (false sharing)
                            tiles[a, b] = value
                    elif op == TILES_ANY:
                        if tiles[a, b] != 0:
                            return 1
                    elif tiles[a, b] > best:
                        best = tiles[a, b]
    return value if op == TILES_SET else best


@jit
def mark_window(dirty_tiles, tile_px, row0, num_rows, col0, num_cols, n):
    """Set to 1, in place, every tile of `dirty_tiles` that meets a wrapped pixel window.

    Parameters
    ----------
    dirty_tiles : (T, T) uint8 ndarray
        Tile flags, ``T = ceil(n / tile_px)``; tile ``(a, b)`` holds the pixels
        ``a*tile_px <= row < (a+1)*tile_px``, likewise for columns. Modified in place.
    tile_px : int
        Tile side [px].
    row0, num_rows, col0, num_cols : int
        The window: rows ``(row0 + i) mod n`` for ``i < num_rows``, likewise columns
        (``num_rows >= n``: every row).
    n : int
        Grid size [px].
    """
    visit_tiles(dirty_tiles, tile_px, row0, num_rows, col0, num_cols, n, TILES_SET, 1)


@jit
def stale_craters(crater_x_m, crater_y_m, crater_diameter_m, erased, pixel_size_m, n, dirty_tiles,
                  tile_px, stale):
    """Flag, in `stale`, the tracked craters whose footprint window meets a marked tile.

    Parameters
    ----------
    crater_x_m, crater_y_m, crater_diameter_m : (num_ids,) float64 ndarrays
        Centre [m] and diameter [m] by crater id (0: not formed; row 0 unused).
    erased : (num_ids,) bool ndarray
        Craters with no tag left (``TagLayers.erased``): never stale, they measure as
        empty for good.
    pixel_size_m : float
        Pixel side [m].
    n : int
        Grid size [px].
    dirty_tiles : (T, T) uint8 ndarray
        Tile flags of :func:`mark_window`; read only.
    tile_px : int
        Tile side [px].
    stale : (num_ids,) uint8 ndarray
        Output, overwritten: 1 for every formed, not erased crater whose footprint
        window meets a marked tile, else 0.

    Returns
    -------
    num_stale : int
    """
    num_stale = 0
    stale[0] = 0
    for cid in range(1, stale.shape[0]):
        stale[cid] = 0
        if crater_diameter_m[cid] > 0.0 and not erased[cid]:
            row0, num_rows, col0, num_cols = crater_window(crater_x_m[cid], crater_y_m[cid],
                                                           crater_diameter_m[cid], pixel_size_m, n)
            if visit_tiles(dirty_tiles, tile_px, row0, num_rows, col0, num_cols, n, TILES_ANY, 0) != 0:
                stale[cid] = 1
                num_stale += 1
    return num_stale


@jit
def _gather_tags(tag_id, cid, row0, num_rows, col0, num_cols, slot):
    """Slots ``(row * n + col) * L + k`` of crater `cid` in a window, in increasing order,
    into `slot` (grown by doubling when full); returns ``(slot, count)``."""
    n = tag_id.shape[0]
    num_layers = tag_id.shape[2]
    r = axis_runs(row0, num_rows, n)
    c = axis_runs(col0, num_cols, n)
    count = 0
    for ra in range(2):
        r_lo, r_hi = (r[0], r[1]) if ra == 0 else (r[2], r[3])
        for row in range(r_lo, r_hi):
            for ca in range(2):
                c_lo, c_hi = (c[0], c[1]) if ca == 0 else (c[2], c[3])
                for col in range(c_lo, c_hi):
                    for k in range(num_layers):
                        if tag_id[row, col, k] == cid:
                            if count == slot.shape[0]:
                                grown = np.empty(2 * slot.shape[0], dtype=np.int64)
                                grown[:count] = slot[:count]
                                slot = grown
                            slot[count] = (row * n + col) * num_layers + k
                            count += 1
    return slot, count


@jit
def measure_listed(ids, crater_x_m, crater_y_m, crater_diameter_m, pixel_size_m, tag_id, tag_is_rim,
                   tag_baseline_m, tag_original_depth_m, elevation_m, bowl_fraction, min_pixels,
                   sigma_ddof, measures, counts):
    """Measure the craters `ids` only, each from the tags in its footprint window; the
    rows ``measures[ids]``, ``counts[ids]`` are overwritten, the others are left alone.

    Gives the same bits as :func:`measure_craters` for those craters: the tags are taken
    in the same increasing slot order and measured by the same :func:`_measure_one`.

    Parameters
    ----------
    ids : (m,) int64 ndarray
        Crater ids to measure.
    crater_x_m, crater_y_m, crater_diameter_m : (num_ids,) float64 ndarrays
        Centre and diameter by id [m] (:func:`crater_window`).
    pixel_size_m : float
        Pixel side [m].
    tag_id, tag_is_rim, tag_baseline_m, tag_original_depth_m, elevation_m, bowl_fraction, min_pixels, sigma_ddof
        As :func:`measure_craters`; read only.
    measures, counts : (num_ids, 5) float64, (num_ids, 3) int64 ndarrays
        Modified in place at the rows `ids`.

    Notes
    -----
    Cost: for each listed crater, ``L`` times its footprint window's pixels. Work arrays
    hold one entry per tag of the crater being measured (no grid is allocated).
    """
    _measure_ids(ids, 0, ids.shape[0], crater_x_m, crater_y_m, crater_diameter_m, pixel_size_m, tag_id, tag_is_rim,
                 tag_baseline_m, tag_original_depth_m, elevation_m, bowl_fraction, min_pixels, sigma_ddof, measures,
                 counts, np.empty(1024, dtype=np.int64), np.empty(1024), np.empty(1024))


#: Craters a thread of :func:`measure_listed_threads` takes at a time from the shared counter.
MEASURE_BLOCK = 32


@jit(parallel=True)
def measure_listed_threads(ids, crater_x_m, crater_y_m, crater_diameter_m, pixel_size_m, tag_id, tag_is_rim,
                           tag_baseline_m, tag_original_depth_m, elevation_m, bowl_fraction, min_pixels,
                           sigma_ddof, measures, counts, num_threads):
    """:func:`measure_listed` on `num_threads` threads, with its bits.

    Each crater's measure reads the grids and writes its own rows of `measures` and
    `counts` only, so the craters are measured in any order, or at once, with the same
    result. Each thread (``numba.prange``, with its own work arrays) takes the next
    :data:`MEASURE_BLOCK` craters from a shared atomic counter until none is left (crater
    footprints span orders of magnitude, so equal shares would leave a thread idle). The
    arrays are borrowed (:func:`ctem._kernels.bitcast.borrowed`): no reference counts on
    owners that both threads share.
    """
    (ids, crater_x_m, crater_y_m, crater_diameter_m, tag_id, tag_is_rim, tag_baseline_m, tag_original_depth_m,
     elevation_m, measures, counts) = borrowed((ids, crater_x_m, crater_y_m, crater_diameter_m, tag_id, tag_is_rim,
                                                tag_baseline_m, tag_original_depth_m, elevation_m, measures, counts))
    m = ids.shape[0]
    taken = np.zeros(1, dtype=np.int64)
    for _ in numba.prange(num_threads):
        slot = np.empty(1024, dtype=np.int64)
        cur = np.empty(1024)
        orig = np.empty(1024)
        while True:
            lo = fetch_add(taken, 0, MEASURE_BLOCK)
            if lo >= m:
                break
            slot, cur, orig = _measure_ids(ids, lo, min(lo + MEASURE_BLOCK, m), crater_x_m, crater_y_m,
                                           crater_diameter_m, pixel_size_m, tag_id, tag_is_rim, tag_baseline_m,
                                           tag_original_depth_m, elevation_m, bowl_fraction, min_pixels, sigma_ddof,
                                           measures, counts, slot, cur, orig)


@jit
def _measure_ids(ids, lo, hi, crater_x_m, crater_y_m, crater_diameter_m, pixel_size_m, tag_id, tag_is_rim,
                 tag_baseline_m, tag_original_depth_m, elevation_m, bowl_fraction, min_pixels, sigma_ddof, measures,
                 counts, slot, cur, orig):
    """Measure the craters ``ids[lo:hi]`` (:func:`measure_listed`) with the work arrays `slot`,
    `cur`, `orig`; returns them, grown where a crater needed more room."""
    n = tag_id.shape[0]
    num_layers = tag_id.shape[2]
    for i in range(lo, hi):
        cid = ids[i]
        row0, num_rows, col0, num_cols = crater_window(crater_x_m[cid], crater_y_m[cid],
                                                       crater_diameter_m[cid], pixel_size_m, n)
        slot, count = _gather_tags(tag_id, cid, row0, num_rows, col0, num_cols, slot)
        if cur.shape[0] < count:
            cur = np.empty(slot.shape[0], dtype=np.float64)
            orig = np.empty(slot.shape[0], dtype=np.float64)
        _measure_one(cid, slot, 0, count, n, num_layers, tag_is_rim, tag_baseline_m, tag_original_depth_m,
                     elevation_m, bowl_fraction, min_pixels, sigma_ddof, cur, orig, measures, counts)
    return slot, cur, orig


@jit
def erase_listed(ids, crater_x_m, crater_y_m, crater_diameter_m, pixel_size_m, tag_id, tag_is_rim,
                 tag_baseline_m, tag_original_depth_m):
    """Erase, in place, every tag of the craters `ids`, visiting only their footprint
    windows; return the slots freed. The same effect as :func:`erase_craters` with those
    ids flagged (arguments as :func:`measure_listed`; the tag arrays are modified)."""
    n = tag_id.shape[0]
    num_layers = tag_id.shape[2]
    slot = np.empty(1024, dtype=np.int64)
    num_slots = 0
    for i in range(ids.shape[0]):
        cid = ids[i]
        row0, num_rows, col0, num_cols = crater_window(crater_x_m[cid], crater_y_m[cid],
                                                       crater_diameter_m[cid], pixel_size_m, n)
        slot, count = _gather_tags(tag_id, cid, row0, num_rows, col0, num_cols, slot)
        for e in range(count):
            k = slot[e] % num_layers
            pix = slot[e] // num_layers
            row = pix // n
            col = pix % n
            tag_id[row, col, k] = 0
            tag_is_rim[row, col, k] = 0
            tag_baseline_m[row, col, k] = 0.0
            tag_original_depth_m[row, col, k] = 0.0
        num_slots += count
    return num_slots
