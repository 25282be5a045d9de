"""Measuring tracked craters (R_d, R_sigma), scoring them, and removing uncountable ones.

The tally is the paper's Section 2.4 counting step as the v1.1 code ran it
(ctem-as-coded 2.8): every crater that still has tags is measured from the tag layers
(:mod:`ctem._kernels.tally` gives the exact definitions and the degenerate cases), its
p-score ``min(p_d(R_d), p_sigma(R_sigma))`` is computed with the countability
parameters (:mod:`ctem.countability`; default the paper's Eqs. 15-16), and it is
countable when ``p >= threshold``.

Two modes (interfaces.md, ``[countability] mode``):

* ``"remove"``: every uncountable crater loses all its tags for good (the topography is
  untouched), so it can never be mistaken later for a new crater of similar size and
  place (paper Section 2.4, last paragraph). Craters with too few tagged pixels to be
  measured are uncountable and are removed too, as in v1.1.
* ``"measure"``: nothing is erased here; only cookie cutting erases tags, and every
  tracked crater is measured (surfaces made for human calibration).

Sigma uses the paper's population divisor 1/N (Eq. ``e:sigmadef``) by default; the v1.1
code divided by n - 1 (``sigma_ddof=1``). The v1.1 threshold was lowered for craters
above twice the simple-to-complex transition, ``threshold * min(2 D_tr / D, 1)``; pass
``transition_diameter_m`` to switch that on (off by default: the paper does not
describe it).

Incremental tallies
-------------------
A crater's measure reads only its own tags and the elevation under them, all inside its
footprint window. :class:`TallyCache` keeps the measures of the last tally and a coarse
periodic grid of :data:`DIRTY_TILE_PX`-pixel tiles that the impact loop marks wherever an
impact may change the surface or the tags (``ctem._kernels.loop.form_batch_marking``);
whole-grid operations mark every tile (:meth:`TallyCache.mark_all`). Given a cache,
:func:`tally` measures again only the tracked craters whose footprint window meets a
marked tile, keeps the stored measures of the others, erases by visiting only the erased
craters' windows, and clears the tiles. The measures are the same bits as a full tally's:
the same per-crater code runs on the same tags in the same order
(``ctem._kernels.tally.measure_listed``); tests/ctem/test_tally_incremental.py compares
the two on runs with many tallies. A run on several cores measures those craters on all of
them (``threads``; ``ctem._kernels.tally.measure_listed_threads``): each crater's measure
writes only its own rows, so the order does not matter, and the bits are the same.

Tally cadence (used by the run loop)
------------------------------------
v1.1 tallied every ``cadence`` craters, starting at 5000 and adapting after each tally
(:func:`next_tally_after`); the 2024 code tallies whenever the craters formed since the
last tally cover ``TALLY_COVERAGE = 1 %`` of the grid (:func:`tally_due_by_coverage`).
The recommended policy is the coverage one: it ties the interval to how much the surface
can have changed, whatever the size distribution, whereas the adaptive count can double
repeatedly while nothing is removed and then leave long gaps. A crater's state only
changes between tallies through new craters, so a tally's outcome depends on the
cadence only for craters whose p-score crosses the threshold and crosses back between
two tallies; at 1 % coverage that is rare, and tests/ctem/test_tally.py shows that the
final countable count does not depend on the coverage step.

A cadence in impacts gives a larger grid more tallies for the same cratering (impacts per
unit area). With ``tally.cadence_grid_size`` set, the run loop reads the cadence and its
floor as impacts on a grid of that size and scales them with the grid's area
(:func:`area_scaled_cadence`); the v1.1 adaptive rule is already per px^2, so the number
of tallies per unit of cratering then does not grow with the grid.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from ctem._kernels import tally as _kernel
from ctem.cadence import (TALLY_COVERAGE, TALLY_START, TALLY_TARGET_PER_PX2, area_scaled_cadence, crater_area_m2,
                          next_tally_after, tally_due_by_coverage)
from ctem.countability import PAPER, CountabilityParams, p_depth, p_shape
from ctem.errors import UserError
from ctem.tags import TagLayers

#: v1.1 ``BOWLFRAC``: fraction of bowl pixels, originally deepest first, in R_d.
BOWL_FRACTION = 0.2
#: v1.1 ``SMALLESTCOUNTABLE``: a crater needs more than this many tagged pixels.
MIN_PIXELS = 10
MODES = ("remove", "measure")
#: Side of the tiles of the incremental tally's changed-tile grid [px].
DIRTY_TILE_PX = 8

STATUS_MEASURED = _kernel.STATUS_MEASURED
STATUS_TOO_FEW_PIXELS = _kernel.STATUS_TOO_FEW_PIXELS
STATUS_NO_RIM_OR_BOWL = _kernel.STATUS_NO_RIM_OR_BOWL
STATUS_NO_ORIGINAL_DEPTH = _kernel.STATUS_NO_ORIGINAL_DEPTH


@dataclass(frozen=True, kw_only=True, eq=False)
class TallyResult:
    """Per-crater outcome of one tally: one entry per formed crater id, in id order.

    Attributes
    ----------
    crater_id : int64 ndarray
        Ids of every crater formed so far (``crater_diameter_m > 0``).
    n_pixels, n_rim, n_bowl : int64 ndarrays
        Tagged pixels in all, rim and bowl.
    status : int64 ndarray
        ``STATUS_*`` of :mod:`ctem._kernels.tally` (0 = measured).
    r_d, r_sigma : float64 ndarrays
        Depth ratio [dimensionless] and ``log10(sigma / depth)`` [dimensionless];
        NaN where not measured, ``r_sigma = -inf`` for sigma = 0.
    sigma_m, current_depth_m, original_depth_m : float64 ndarrays
        The measured quantities [m]; NaN where not measured.
    p_d, p_sigma, p_score : float64 ndarrays
        Paper Eqs. 15-16 and their minimum [dimensionless]; 0 where not measured.
    threshold : float64 ndarray
        Threshold each crater was held to [dimensionless].
    countable : bool ndarray
        ``status == 0 and p_score >= threshold``.
    erased : bool ndarray
        The crater had lost all its tags before this tally (cookie cutting, full
        layers, or an earlier tally): the truth.csv ``erased`` column.
    erased_now : bool ndarray
        This tally erased its tags (``mode="remove"`` only).
    num_slots_erased : int
        (pixel, layer) tags freed by this tally.
    num_measured : int
        Craters measured afresh by this tally (every formed one for a full tally; the
        stale tracked ones for an incremental one).
    """

    crater_id: np.ndarray
    n_rim: np.ndarray
    n_bowl: np.ndarray
    status: np.ndarray
    r_d: np.ndarray
    r_sigma: np.ndarray
    sigma_m: np.ndarray
    current_depth_m: np.ndarray
    original_depth_m: np.ndarray
    p_d: np.ndarray
    p_sigma: np.ndarray
    p_score: np.ndarray
    threshold: np.ndarray
    countable: np.ndarray
    erased: np.ndarray
    erased_now: np.ndarray
    num_slots_erased: int
    num_measured: int = 0

    @property
    def n_pixels(self) -> np.ndarray:
        """Tagged pixels, ``n_rim + n_bowl`` (computed when asked: not held per crater)."""
        return self.n_rim + self.n_bowl

    def observed_columns(self) -> dict[str, np.ndarray]:
        """The truth.csv observed columns (``ctem.catalog.TRUTH_OBSERVED``), by crater id order."""
        return {"r_d": self.r_d, "r_sigma": self.r_sigma, "p_d": self.p_d,
                "p_sigma": self.p_sigma, "p_score": self.p_score,
                "countable": self.countable, "erased": self.erased}


def _check_measure(layers: TagLayers, elevation_m: np.ndarray, bowl_fraction, min_pixels,
                   sigma_ddof, *, check_ids: bool = True) -> None:
    """The argument checks shared by :func:`measure` and :func:`measure_changed` (with
    `check_ids`, that every stored id is below ``num_ids``: a pass over the whole grid,
    which the incremental kernels do not need, since they index no array by a stored id)."""
    if not 0.0 < bowl_fraction <= 1.0:
        raise UserError(f"bowl_fraction: must be in (0, 1] (got {bowl_fraction!r})")
    if not (int(min_pixels) == min_pixels and min_pixels >= 0):
        raise UserError(f"min_pixels: must be an integer >= 0 (got {min_pixels!r})")
    if sigma_ddof not in (0, 1):
        raise UserError(f"sigma_ddof: must be 0 (paper) or 1 (as coded) (got {sigma_ddof!r})")
    if elevation_m.shape != layers.tag_id.shape[:2]:
        raise ValueError(f"elevation_m shape {elevation_m.shape} != tag grid {layers.tag_id.shape[:2]}")
    num_ids = layers.crater_diameter_m.shape[0]
    if check_ids and layers.tag_id.size and int(layers.tag_id.max()) >= num_ids:
        raise ValueError("tag_id holds an id beyond crater_diameter_m; call ensure_capacity")


def measure(layers: TagLayers, elevation_m: np.ndarray, *, bowl_fraction: float = BOWL_FRACTION,
            min_pixels: int = MIN_PIXELS, sigma_ddof: int = 0, out=None):
    """Measure every crater id in `layers` (all ids, formed or not, with row 0 unused).

    `out`, optional: ``(measures, counts)`` arrays of the shapes below to fill in place.

    Returns
    -------
    measures : (num_ids, 5) float64 ndarray
        Columns ``r_d, r_sigma, sigma_m, current_depth_m, original_depth_m``.
    counts : (num_ids, 3) int64 ndarray
        Columns ``n_rim, n_bowl, status``.
    """
    _check_measure(layers, elevation_m, bowl_fraction, min_pixels, sigma_ddof)
    num_ids = layers.crater_diameter_m.shape[0]
    if out is None:
        out = (np.empty((num_ids, len(_kernel.MEASURE_COLUMNS)), dtype=np.float64),
               np.empty((num_ids, len(_kernel.COUNT_COLUMNS)), dtype=np.int64))
    measures, counts = out
    _kernel.measure_craters(layers.tag_id, layers.tag_is_rim, layers.tag_baseline_m,
                            layers.tag_original_depth_m,
                            np.ascontiguousarray(elevation_m, dtype=np.float64),
                            float(bowl_fraction), int(min_pixels), int(sigma_ddof), measures, counts)
    return measures, counts


@dataclass(eq=False, kw_only=True)
class TallyCache:
    """What an incremental tally keeps from one tally to the next (module docstring).

    Whoever changes the surface or the tags between two tallies marks the tiles it
    touched (the run loop: ``ctem._kernels.loop.form_batch_marking``; a whole-grid
    change: :meth:`mark_all`). An unmarked change makes the next tally wrong.

    Attributes
    ----------
    pixel_size_m : float
        Pixel side [m] (crater footprint windows are computed in pixels).
    tile_px : int
        Tile side [px].
    dirty_tiles : (T, T) uint8 ndarray
        ``T = ceil(n / tile_px)``; 1 where something may have changed since the last tally.
    measures : (>= num_ids, 5) float64 ndarray
        The last tally's measures by crater id (:func:`measure`).
    counts : (>= num_ids, 3) int64 ndarray
        The last tally's ``n_rim, n_bowl, status`` by crater id.
    settings : tuple or None
        ``(bowl_fraction, min_pixels, sigma_ddof)`` of the stored measures; None: none
        stored yet, so the next tally measures every crater.
    """

    pixel_size_m: float
    tile_px: int
    dirty_tiles: np.ndarray
    measures: np.ndarray
    counts: np.ndarray
    settings: tuple | None = None

    @classmethod
    def empty(cls, grid_size: int, pixel_size_m: float, *, tile_px: int = DIRTY_TILE_PX,
              num_ids: int = 1) -> "TallyCache":
        """A cache with nothing stored, for an ``n x n`` grid and crater ids below `num_ids`.

        Examples
        --------
        >>> TallyCache.empty(100, 1.0).dirty_tiles.shape
        (13, 13)
        """
        if not (int(tile_px) == tile_px and tile_px >= 1):
            raise UserError(f"tile_px: must be an integer >= 1 (got {tile_px!r})")
        num_tiles = -(-int(grid_size) // int(tile_px))
        cache = cls(pixel_size_m=float(pixel_size_m), tile_px=int(tile_px),
                    dirty_tiles=np.ones((num_tiles, num_tiles), dtype=np.uint8),
                    measures=np.zeros((0, len(_kernel.MEASURE_COLUMNS))),
                    counts=np.zeros((0, len(_kernel.COUNT_COLUMNS)), dtype=np.int64))
        cache.ensure_capacity(num_ids)
        return cache

    def ensure_capacity(self, num_ids: int) -> None:
        """Grow the per-crater rows so that ids below `num_ids` fit (new rows: an empty crater)."""
        old = self.measures.shape[0]
        if num_ids <= old:
            return
        size = max(int(num_ids), 2 * old)
        measures = np.full((size, self.measures.shape[1]), np.nan)
        counts = np.zeros((size, self.counts.shape[1]), dtype=np.int64)
        counts[:, 2] = STATUS_TOO_FEW_PIXELS
        measures[:old], counts[:old] = self.measures, self.counts
        self.measures, self.counts = measures, counts

    def mark_all(self) -> None:
        """Record a change of the whole grid (e.g. a spectral diffusion of the surface)."""
        self.dirty_tiles[:] = 1

    def forget(self) -> None:
        """Drop the stored measures: the next tally with this cache measures every crater."""
        self.settings = None
        self.mark_all()


def _by_id(values, num_ids: int) -> np.ndarray:
    """`values` as a contiguous float64 array of exactly `num_ids` entries (zero-padded)."""
    v = np.asarray(values, dtype=np.float64)[:num_ids]
    if v.shape[0] < num_ids:
        v = np.concatenate([v, np.zeros(num_ids - v.shape[0])])
    return np.ascontiguousarray(v)


#: Fewest craters to measure that :func:`measure_changed` shares among threads (measuring
#: fewer costs less than starting the threads).
MIN_THREADED_CRATERS = 256


def measure_changed(layers: TagLayers, elevation_m: np.ndarray, cache: TallyCache, *, crater_x_m,
                    crater_y_m, bowl_fraction: float = BOWL_FRACTION, min_pixels: int = MIN_PIXELS,
                    sigma_ddof: int = 0, threads: int = 1):
    """:func:`measure` with `cache`: measure only the tracked craters whose footprint
    window meets a marked tile, keep the stored measures of the others; then clear the
    tiles. Modifies `cache` in place. The result equals :func:`measure`'s for every formed
    crater, bit for bit.

    Parameters
    ----------
    crater_x_m, crater_y_m : (>= num_ids,) float64 arrays
        Crater centres by id [m] (as given to :func:`ctem.tags.tag_crater`).
    threads : int
        Threads that measure the craters (``ctem._kernels.tally.measure_listed_threads``
        where more than 1 and there are at least :data:`MIN_THREADED_CRATERS` to measure);
        the same bits for every count. Call it with more than 1 only from the main thread
        (``ctem.run.parallel.num_threads`` says why).
    (others as :func:`measure`)

    Returns
    -------
    measures, counts : views of the cache's arrays, ``num_ids`` rows
        As :func:`measure`, for formed craters (rows of ids not formed are not defined).
    num_measured : int
        Craters measured afresh.
    """
    _check_measure(layers, elevation_m, bowl_fraction, min_pixels, sigma_ddof, check_ids=False)
    num_ids = layers.crater_diameter_m.shape[0]
    cache.ensure_capacity(num_ids)
    measures, counts = cache.measures[:num_ids], cache.counts[:num_ids]
    settings = (float(bowl_fraction), int(min_pixels), int(sigma_ddof))
    elevation_m = np.ascontiguousarray(elevation_m, dtype=np.float64)
    if cache.settings != settings:
        measure(layers, elevation_m, bowl_fraction=bowl_fraction, min_pixels=min_pixels,
                sigma_ddof=sigma_ddof, out=(measures, counts))
        num_measured = int(np.count_nonzero(layers.crater_diameter_m[1:] > 0))
    else:
        x_m, y_m = _by_id(crater_x_m, num_ids), _by_id(crater_y_m, num_ids)
        stale = np.empty(num_ids, dtype=np.uint8)
        _kernel.stale_craters(x_m, y_m, layers.crater_diameter_m, layers.erased, cache.pixel_size_m,
                              layers.grid_size, cache.dirty_tiles, cache.tile_px, stale)
        ids = np.flatnonzero(stale).astype(np.int64)
        args = (ids, x_m, y_m, layers.crater_diameter_m, cache.pixel_size_m, layers.tag_id, layers.tag_is_rim,
                layers.tag_baseline_m, layers.tag_original_depth_m, elevation_m, float(bowl_fraction),
                int(min_pixels), int(sigma_ddof), measures, counts)
        if threads > 1 and ids.size >= MIN_THREADED_CRATERS:
            _kernel.measure_listed_threads(*args, int(threads))
        else:
            _kernel.measure_listed(*args)
        num_measured = int(ids.size)
    cache.dirty_tiles[:] = 0
    cache.settings = settings
    return measures, counts, num_measured


def tally(layers: TagLayers, elevation_m: np.ndarray, *, params: CountabilityParams = PAPER,
          mode: str = "remove", min_pixels: int = MIN_PIXELS, bowl_fraction: float = BOWL_FRACTION,
          sigma_ddof: int = 0, transition_diameter_m: float | None = None,
          cache: TallyCache | None = None, crater_x_m=None, crater_y_m=None,
          share_cache: bool = False, threads: int = 1) -> TallyResult:
    """Measure and score every tracked crater; in ``mode="remove"`` erase the uncountable ones.

    Modifies `layers` in place in ``"remove"`` mode (tags and ``layers.erased``), and
    `cache` if given; the topography is never touched.

    Parameters
    ----------
    layers : TagLayers
        The tag layers.
    elevation_m : (n, n) float64 ndarray
        Current elevation [m].
    params : CountabilityParams
        p_d, p_sigma curves and threshold (default the paper's, ``ctem.countability.PAPER``).
    mode : {"remove", "measure"}
        See the module docstring.
    min_pixels : int
        Craters with this many tagged pixels or fewer are not measured (v1.1: 10).
    bowl_fraction : float
        Originally deepest fraction of the bowl in the depth measure (v1.1: 0.2).
    sigma_ddof : {0, 1}
        0: the paper's 1/N sigma; 1: the code's 1/(n-1).
    transition_diameter_m : float, optional
        Simple-to-complex transition diameter D_tr [m]. If given, the threshold is
        ``threshold * min(2 D_tr / D, 1)`` (v1.1 ``complex_correction``); off by default.
    cache : TallyCache, optional
        Tally incrementally (module docstring, :func:`measure_changed`): the same result,
        bit for bit, measuring only the craters whose footprint changed. Without it every
        crater is measured and erasure scans the whole grid. With it, craters flagged in
        ``layers.erased`` are taken to have no tag left (as tallies leave them).
    crater_x_m, crater_y_m : arrays by crater id [m], optional
        Crater centres; needed with `cache`.
    share_cache : bool
        With `cache` in ``"measure"`` mode: the result's measure and count columns may be
        views of the cache's arrays instead of copies (where the scored ids are one run of
        consecutive ids, as at the end of a run without erasures), valid until the cache
        next changes (a ``"remove"`` tally changes it itself, so it always copies). The
        same values; a run's final tally uses it, so that its 6 million craters are not
        held twice (at 64 bytes a crater).
    threads : int
        With `cache`: threads that measure the changed craters (:func:`measure_changed`);
        the same result for every count.

    Returns
    -------
    TallyResult
    """
    if mode not in MODES:
        raise UserError(f"countability.mode: must be 'remove' or 'measure' (got {mode!r})")
    if transition_diameter_m is not None and not transition_diameter_m > 0:
        raise UserError(f"transition_diameter_m: must be > 0 (got {transition_diameter_m!r})")
    ids = np.nonzero(layers.crater_diameter_m > 0)[0]
    ids = ids[ids > 0]
    if cache is None:
        measures, counts = measure(layers, elevation_m, bowl_fraction=bowl_fraction,
                                   min_pixels=min_pixels, sigma_ddof=sigma_ddof)
        num_measured = int(ids.size)
        live = np.ones(ids.shape, dtype=bool)
    else:
        if crater_x_m is None or crater_y_m is None:
            raise ValueError("tally with a cache needs crater_x_m and crater_y_m")
        measures, counts, num_measured = measure_changed(
            layers, elevation_m, cache, crater_x_m=crater_x_m, crater_y_m=crater_y_m,
            bowl_fraction=bowl_fraction, min_pixels=min_pixels, sigma_ddof=sigma_ddof, threads=threads)
        # Craters erased before have no tag and never get one again: their outcome is an
        # empty crater's (the fills of _spread), so only the others are scored.
        live = ~layers.erased[ids]
    sub = ids if live.all() else ids[live]
    if share_cache and cache is not None and mode == "measure" and sub.size and sub[-1] - sub[0] + 1 == sub.size:
        m, c = measures[sub[0]:sub[-1] + 1], counts[sub[0]:sub[-1] + 1]  # views: the ids are consecutive
    else:
        m, c = measures[sub], counts[sub]
    p_d, p_sigma, p, threshold, countable = _score(m, c, live, layers.crater_diameter_m, ids, params,
                                                   transition_diameter_m)
    n_pixels = c[:, 0] + c[:, 1]
    erased_before = layers.erased[sub] | (n_pixels == 0)
    layers.erased[sub] = erased_before
    erased_now = np.zeros(sub.shape, dtype=bool)
    num_slots = 0
    if mode == "remove":
        erased_now = ~countable & ~erased_before
        if erased_now.any():
            num_slots = _erase(layers, sub[erased_now].astype(np.int64), cache, crater_x_m, crater_y_m)
    spread = functools.partial(_spread, live)
    return TallyResult(
        crater_id=ids.astype(np.int64, copy=False), n_rim=spread(c[:, 0], 0),
        n_bowl=spread(c[:, 1], 0), status=spread(c[:, 2], STATUS_TOO_FEW_PIXELS),
        r_d=spread(m[:, 0], np.nan), r_sigma=spread(m[:, 1], np.nan), sigma_m=spread(m[:, 2], np.nan),
        current_depth_m=spread(m[:, 3], np.nan), original_depth_m=spread(m[:, 4], np.nan),
        p_d=spread(p_d, 0.0), p_sigma=spread(p_sigma, 0.0), p_score=spread(p, 0.0), threshold=threshold,
        countable=spread(countable, False), erased=spread(erased_before, True),
        erased_now=spread(erased_now, False), num_slots_erased=num_slots, num_measured=num_measured,
    )


#: Craters scored at a time by :func:`_score` (bounds its temporaries).
SCORE_CHUNK = 1 << 18


def _score(m: np.ndarray, c: np.ndarray, live: np.ndarray, diameter_m: np.ndarray, ids: np.ndarray,
           params: CountabilityParams, transition_diameter_m: float | None):
    """p_d, p_sigma, p-score, threshold and countability of the scored craters.

    `m`, `c`: their measures and counts (rows of :func:`measure`'s outputs); `live`: which
    of the tracked craters (ids `ids`) are scored; `diameter_m`: diameters by crater id [m].
    The p-score is ``min(p_d(R_d), p_sigma(R_sigma))`` (paper Eqs. 15-16), 0 where the
    crater was not measured; the threshold (one per tracked crater) is
    ``threshold * min(2 D_tr / D, 1)`` with a transition diameter, else the parameters'.
    """
    num = m.shape[0]
    measured = c[:, 2] == STATUS_MEASURED
    p_d, p_sigma, p = np.empty(num), np.empty(num), np.empty(num)
    for a in range(0, num, SCORE_CHUNK):  # in chunks: the temporaries do not grow with the crater count
        b = min(a + SCORE_CHUNK, num)
        ok = measured[a:b]
        p_d[a:b] = np.where(ok, p_depth(np.where(ok, m[a:b, 0], 0.0), params), 0.0)
        p_sigma[a:b] = np.where(ok, p_shape(np.where(ok, m[a:b, 1], 0.0), params), 0.0)
        np.minimum(p_d[a:b], p_sigma[a:b], out=p[a:b])
    if transition_diameter_m is None:  # one threshold for all: a read-only view, no array per crater
        threshold = np.broadcast_to(np.float64(params.threshold), live.shape)
        countable = measured & (p >= params.threshold)
    else:
        threshold = params.threshold * np.minimum(2.0 * transition_diameter_m / diameter_m[ids], 1.0)
        countable = measured & (p >= threshold[live])
    return p_d, p_sigma, p, threshold, countable


def _erase(layers: TagLayers, gone: np.ndarray, cache: TallyCache | None, crater_x_m, crater_y_m) -> int:
    """Erase every tag of the craters `gone` (int64 ids) and flag them in ``layers.erased``;
    returns the tag slots cleared. Without a cache a whole-grid pass; with one, each
    crater's footprint window only, its stored measure set to an empty crater's."""
    if cache is None:
        flag = np.zeros(layers.crater_diameter_m.shape[0], dtype=np.uint8)
        flag[gone] = 1
        num_slots = int(_kernel.erase_craters(layers.tag_id, layers.tag_is_rim, layers.tag_baseline_m,
                                              layers.tag_original_depth_m, flag))
    else:
        num_ids = layers.crater_diameter_m.shape[0]
        num_slots = int(_kernel.erase_listed(
            gone, _by_id(crater_x_m, num_ids), _by_id(crater_y_m, num_ids), layers.crater_diameter_m,
            cache.pixel_size_m, layers.tag_id, layers.tag_is_rim, layers.tag_baseline_m,
            layers.tag_original_depth_m))
        # what a measure of a crater without tags gives (its footprint is unmarked)
        cache.measures[gone] = np.nan
        cache.counts[gone] = (0, 0, STATUS_TOO_FEW_PIXELS)
    layers.erased[gone] = True
    return num_slots


def _spread(live: np.ndarray, values: np.ndarray, fill) -> np.ndarray:
    """`values` (one per True of `live`) at the True entries of `live`, `fill` elsewhere."""
    if live.all():
        return values
    out = np.full(live.shape, fill, dtype=values.dtype)
    out[live] = values
    return out


__all__ = ["TallyResult", "TallyCache", "measure", "measure_changed", "tally", "next_tally_after",
           "area_scaled_cadence", "tally_due_by_coverage", "crater_area_m2", "BOWL_FRACTION",
           "MIN_PIXELS", "TALLY_START", "TALLY_TARGET_PER_PX2", "TALLY_COVERAGE", "MODES",
           "DIRTY_TILE_PX"]
