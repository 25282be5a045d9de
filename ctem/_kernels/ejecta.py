"""Compiled ejecta-blanket kernel: thickness on a crater window, then emplacement.

Kernel rules (docs/architecture.md): only ndarrays, records and scalars, outputs modified in
place, only the wrapped window of the crater, no grid allocated, no random numbers (the
rays' uniform draws are made by the caller; :func:`ray_reaches_m` turns them into reaches).
Twins in ``tests/reference/ejecta.py``. The ray geometry is :mod:`ctem._kernels.ejecta_rays`, the profile and its deposition
:mod:`ctem._kernels.ejecta_deposit`.

The blanket is computed into a window (see :func:`ctem._kernels.stamp.window_spec`): a
float64 scratch array of at least ``(height, width)``. Window cell ``(i, j)`` is grid
pixel ``((row0 + i) mod n, (col0 + j) mod n)``. When the ejecta reach exceeds half the
grid the window is the whole periodic grid and the thickness of every periodic image of
the crater within the reach is summed into it. At landing distance ``l`` the
continuous-blanket thickness is ``params.thickness_scale_m *
T_hat(ln(l / params.transient_radius_m))``, 0 outside ``[R, l_max]``; beyond ``l_c``
only the pixels inside a ray receive ejecta, ``T(l) / c(l)``.

Speed. :func:`ejecta_window` works row by row on contiguous runs of pixels: the
continuous blanket of a row is one run per side of the centre, and the landing pixels of
each sector's ray on a row are an interval (the ray is convex in the row's half-plane),
whose ends are found with the exact ray test from one landing pixel; runs are deposited
whole, with vectorised loops. Short or undecided pieces are classified pixel by pixel
(branch-free, with the sector's span). Which pixels receive ejecta is the v1.1 test's
(with ``atan2`` wherever the estimate is not decisive); the thickness is the same to
rounding. No C-library call is left (same bits on every CPU).
"""

from collections import namedtuple

import numpy as np

from ctem._kernels.ejecta_deposit import add_interval, deposit_continuous, deposit_rays, profile_thickness
from ctem._kernels.ejecta_rays import (classify_run, collect_run, decide_run, in_ray, landing_end, lands,
                                       ray_coverage, ray_span_table, sector_edges)
from ctem._kernels.fastmath import log_pos
from ctem._kernels.fastmath_trig import cos, sin
from ctem._kernels.stamp import disk_columns, offset_range, window_fields, wrap
from ctem._numba import jit

#: The record of one crater's ejecta blanket, the ``params`` argument of
#: :func:`ejecta_window` (all in m); an array of them, one per impact, is what the impact
#: loop reads. Its fields:
#:
#: - ``transient_radius_m``: R_t, the length unit of the profile [m]
#: - ``thickness_scale_m``: thickness unit of the profile [m]
#: - ``inner_radius_m``: final rim radius R; no ejecta inside [m]
#: - ``continuous_radius_m``: outer radius of the continuous blanket l_c [m]
#: - ``max_radius_m``: truncation radius l_max (>= every ray reach) [m]; 0 = no ejecta
EJECTA_DTYPE = np.dtype([("transient_radius_m", np.float64), ("thickness_scale_m", np.float64),
                         ("inner_radius_m", np.float64), ("continuous_radius_m", np.float64),
                         ("max_radius_m", np.float64)])


@jit(inline="always")
def _radial_holds(l, kind, col_fr, dy2, pixel_size_m, r2_in, r2_max, cont_m, ray_limit_m):
    """Radial predicate ``kind`` at row offset ``l``, with :func:`classify_run`'s arithmetic.

    ``kind`` 0: ``r^2 < R^2`` (inside the rim); 1: ``l <= l_c`` and ``r^2 <= r_max^2``;
    2: ``l <= l_c + max span`` and ``r^2 <= r_max^2``. On one side of the centre each holds
    on a prefix of the pixels taken outward (``r^2`` and ``l`` grow with ``|dx|``, and the
    rounded ``dx^2 + dy^2``, ``sqrt`` and product are monotone too).
    """
    dx = np.float64(l) - col_fr
    r2 = dx * dx + dy2
    if kind == 0:
        return r2 < r2_in
    lm = np.sqrt(r2) * pixel_size_m
    if kind == 1:
        return (lm <= cont_m) and (r2 <= r2_max)
    return (lm <= ray_limit_m) and (r2 <= r2_max)


@jit
def _prefix_length(l_near, step, count, kind, col_fr, dy2, pixel_size_m, r2_in, r2_max, cont_m, ray_limit_m):
    """Number of pixels ``l_near + step t``, ``t = 0, 1, ...`` (at most ``count``) on which
    :func:`_radial_holds` ``kind`` holds: where the prefix ends, found by bisection."""
    lo = 0
    hi = count  # holds for t < lo, fails for t >= hi
    while lo < hi:
        mid = (lo + hi) >> 1
        if _radial_holds(l_near + step * mid, kind, col_fr, dy2, pixel_size_m, r2_in, r2_max, cont_m, ray_limit_m):
            lo = mid + 1
        else:
            hi = mid
    return lo


#: Ray segments shorter than this are classified pixel by pixel (:func:`ejecta_window`).
SEARCH_MIN_PIXELS = 32


#: "No hint" in :func:`ejecta_window`'s per-sector memory of the previous row's ray interval.
_NO_HINT = -(1 << 62)


#: Windows of fewer pixels than this go pixel by pixel (:func:`_ejecta_window_scalar`).
SECTOR_PARTITION_MIN_PIXELS = 2000


@jit
def _ejecta_window_scalar(window, n, row0, col0, pixel_size_m, row_c, col_c, params, profile, ray_reach_m):
    """:func:`ejecta_window` pixel by pixel (the previous kernel), for small windows.

    Below :data:`SECTOR_PARTITION_MIN_PIXELS` the row passes cost more than they save
    (allocations, short runs); this loop needs no scratch. ``window`` is already zeroed.
    """
    rt_m = params.transient_radius_m
    scale_m = params.thickness_scale_m
    cont_m = params.continuous_radius_m
    num_rays = ray_reach_m.shape[0]
    sector = 2.0 * np.pi / num_rays
    log_rt = log_pos(rt_m)
    max_span_m = 0.0
    for j in range(num_rays):
        max_span_m = max(max_span_m, ray_reach_m[j] - cont_m)
    ray_limit_m = cont_m + max_span_m
    row_f = int(np.floor(row_c))
    col_f = int(np.floor(col_c))
    row_fr = row_c - row_f
    col_fr = col_c - col_f
    reach_px = params.max_radius_m / pixel_size_m
    a_lo, a_hi, _, _ = offset_range(row_c, reach_px, n)
    b_lo, b_hi, _, _ = offset_range(col_c, reach_px, n)
    r2_in = (params.inner_radius_m / pixel_size_m) ** 2
    r2_max = reach_px * reach_px
    num_updates = 0
    for k in range(a_lo, a_hi + 1):
        dy = k - row_fr
        dy2 = dy * dy
        if dy2 > r2_max:
            continue
        i = wrap(row_f + k - row0, n)
        l_lo, l_hi = disk_columns(np.sqrt(r2_max - dy2), col_fr, b_lo, b_hi)
        jc = wrap(col_f + l_lo - col0, n)
        for l in range(l_lo, l_hi + 1):
            dx = l - col_fr
            r2 = dx * dx + dy2
            if r2 >= r2_in and r2 <= r2_max:
                l_m = np.sqrt(r2) * pixel_size_m
                land = True
                coverage = 1.0
                if l_m > cont_m:
                    if l_m > ray_limit_m or not in_ray(dy, dx, l_m, cont_m, ray_reach_m, sector):
                        land = False
                    else:
                        coverage = ray_coverage(ray_reach_m, cont_m, l_m)
                if land:
                    thick_m = scale_m * profile_thickness(profile, log_pos(l_m) - log_rt)
                    window[i, jc] += thick_m / coverage
                    num_updates += 1
            jc += 1
            if jc == n:
                jc = 0
    return num_updates


#: The crater's constants that the steps of :func:`ejecta_window` read (built once per crater):
#: grid size ``n``, pixel side [m], column of the centre within its pixel [px], ``R^2`` and
#: ``l_max^2`` [px^2], ``l_c``, ``l_c + max span`` [m], thickness unit [m], ``ln R_t``, sector
#: angle [rad], number of rays and of rays of positive span.
_Crater = namedtuple("_Crater", ["n", "pixel_size_m", "col_fr", "r2_in", "r2_max", "cont_m", "ray_limit_m",
                                 "scale_m", "log_rt", "sector", "num_rays", "num_spans"])


#: Views of the scratch and the per-sector tables of :func:`ejecta_window`, made once per crater:
#: distances [m] of a run, of the continuous and the ray list, coverage; codes of a run, window
#: columns of the continuous and the ray list; :func:`_sector_tables`' rows; the hints (first and
#: last landing offset of the previous row's interval, by sector and side).
_Scratch = namedtuple("_Scratch", ["lm_run", "lm_c", "lm_r", "cover", "code_run", "cols_c", "cols_r", "sector_span_m",
                                   "inv_spans", "piece_reach2", "centre_cot", "hint_first", "hint_last"])


@jit(inline="always")
def _sector_tables(ray_reach_m, cont_m, pixel_size_m, sector, tables):
    """Per-sector tables of :func:`ejecta_window`; returns ``(num_spans, max_span_m)``.

    ``tables[0, j]``: the span ``L_j - l_c`` [m]; ``tables[1, :num_spans]``: ``1 / span`` of
    the rays of positive span [1/m]; ``tables[2, j]``: the squared radius [px^2] to which
    a row's piece of sector ``j`` is cut, ``(max(L_j, l_c) / pixel + 1)^2``;
    ``tables[3, j]``: ``cot`` of the sector's centre line (an ``atan2`` angle), 0 where
    its ``sin`` is below 1e-9.
    """
    num_spans = 0
    max_span_m = 0.0
    for j in range(ray_reach_m.shape[0]):
        span_m = ray_reach_m[j] - cont_m
        tables[0, j] = span_m
        max_span_m = max(max_span_m, span_m)
        tables[2, j] = (max(ray_reach_m[j], cont_m) / pixel_size_m + 1.0) ** 2
        if span_m > 0.0:
            tables[1, num_spans] = 1.0 / span_m
            num_spans += 1
        centre = -np.pi + (j + 0.5) * sector
        s = sin(centre)
        tables[3, j] = cos(centre) / s if abs(s) > 1e-9 else 0.0
    return num_spans, max_span_m


@jit(inline="always")
def _centre_row(c, l_lo, l_hi, jc_row, dy, ray_reach_m, s):
    """The row through the centre (``dy = 0``): one run, every ray pixel by the exact test,
    into the continuous and the ray list; returns their lengths ``(num_c, num_r)``."""
    count = l_hi - l_lo + 1
    if classify_run(s.lm_run, s.code_run, count, l_lo, c.col_fr, dy, c.pixel_size_m, c.r2_in, c.r2_max, c.cont_m,
                    c.ray_limit_m, -1, 0.0, c.sector):
        decide_run(s.lm_run, s.code_run, count, l_lo, c.col_fr, dy, c.cont_m, ray_reach_m, c.sector)
    return collect_run(s.lm_run, s.code_run, count, jc_row, c.n, s.cols_c, s.lm_c, 0, s.cols_r, s.lm_r, 0)


@jit(inline="always")
def _radial_runs(c, window_row, jc_row, l_lo, l_hi, dy2, profile, ray_table, s, zone):
    """Deposit a row's continuous blanket and find its ray zone; returns the pixels deposited.

    On each side of the centre (offsets ``l <= 0`` taken leftward, ``l >= 1`` rightward)
    the radial conditions (``r >= R``, ``l <= l_c``, ``l <= l_c + max span``,
    ``r <= l_max``) are monotone in ``|dx|`` (so are the rounded ``dx^2 + dy^2``, ``sqrt``
    and product): inside the rim, the continuous blanket, the ray zone and beyond are each
    one run of pixels, whose ends are found by bisection with the exact arithmetic
    (:func:`_prefix_length`). The continuous run is deposited whole (coverage 1,
    :func:`add_interval`); the ray zone is written to ``zone``: left side
    ``[zone[0], zone[1]]``, right side ``[zone[2], zone[3]]`` (empty: ``[1, 0]``).
    """
    num_updates = 0
    for side in range(2):
        if side == 0:
            l_near, step, count = min(0, l_hi), -1, min(0, l_hi) - l_lo + 1
        else:
            l_near, step, count = max(1, l_lo), 1, l_hi - max(1, l_lo) + 1
        zone[2 * side] = 1
        zone[2 * side + 1] = 0
        if count <= 0:
            continue
        t_in = _prefix_length(l_near, step, count, 0, c.col_fr, dy2, c.pixel_size_m, c.r2_in, c.r2_max, c.cont_m,
                              c.ray_limit_m)
        t_c = _prefix_length(l_near, step, count, 1, c.col_fr, dy2, c.pixel_size_m, c.r2_in, c.r2_max, c.cont_m,
                             c.ray_limit_m)
        t_r = _prefix_length(l_near, step, count, 2, c.col_fr, dy2, c.pixel_size_m, c.r2_in, c.r2_max, c.cont_m,
                             c.ray_limit_m)
        if t_c > t_in:
            first = l_near + t_in if step > 0 else l_near - t_c + 1
            add_interval(window_row, wrap(jc_row + first - l_lo, c.n), c.n, first, t_c - t_in, c.col_fr, dy2,
                         c.pixel_size_m, c.scale_m, c.log_rt, profile, s.lm_c, s.cover, c.cont_m, ray_table,
                         c.num_spans, c.num_rays, False)
            num_updates += t_c - t_in
        t_r0 = max(t_in, t_c)
        if t_r > t_r0:
            if step > 0:
                zone[2], zone[3] = l_near + t_r0, l_near + t_r - 1
            else:
                zone[0], zone[1] = l_near - t_r + 1, l_near - t_r0
    return num_updates


@jit(inline="always")
def _landing_pixel(c, a, b, dy, dy2, hf, hl, centre_cot, ray_reach_m):
    """A landing offset in the segment ``[a, b]`` of a sector's ray, or :data:`_NO_HINT` if none is found.

    Tried in turn: the middle of the previous row's interval of this sector and side
    (``hf``, ``hl``), the crossing of the sector's centre line (``centre_cot``, either ray
    of the line), either end of the segment.
    """
    m = _NO_HINT
    if hf != _NO_HINT:
        g = min(max((hf + hl) >> 1, a), b)
        if lands(g, dy, c.col_fr, dy2, c.pixel_size_m, c.cont_m, ray_reach_m, c.sector):
            m = g
    if m == _NO_HINT and centre_cot != 0.0:
        g = int(np.floor(c.col_fr + dy * centre_cot + 0.5))
        if a <= g <= b and lands(g, dy, c.col_fr, dy2, c.pixel_size_m, c.cont_m, ray_reach_m, c.sector):
            m = g
    if m == _NO_HINT:
        if lands(a, dy, c.col_fr, dy2, c.pixel_size_m, c.cont_m, ray_reach_m, c.sector):
            m = a
        elif lands(b, dy, c.col_fr, dy2, c.pixel_size_m, c.cont_m, ray_reach_m, c.sector):
            m = b
    return m


@jit(inline="always")
def _ray_segment(c, window_row, jc_row, l_lo, a, b, j, key, dy, dy2, profile, ray_reach_m, ray_table, s, num_r):
    """Deposit the landing pixels of sector ``j``'s ray on the segment ``[a, b]`` of a row.

    Returns ``(num_r, num_updates)``: the ray list's new length and the pixels deposited
    whole. ``key`` indexes the sector's and side's hints (``s.hint_first``, ``s.hint_last``:
    the previous row's interval).

    The landing offsets form an interval: the ray of sector ``j`` in the open half-plane
    of the row is ``K = {r <= f(phi)}`` over a wedge of angle ``<= pi`` (the sector,
    ``2 pi / N``, cut by the half-plane), ``f = l_c + s_j (1 - |phi - phi_j| / h)``; a
    star-shaped region over a convex wedge is convex iff ``g = 1/f`` has ``g + g'' >= 0``
    (the curvature of ``r = 1/g``; a line has ``g + g'' = 0``), and here
    ``g + g'' = g + 2 s_j^2 / (h^2 f^3) > 0`` off the centre line, with a jump
    ``+2 s_j / (h f^2)`` of ``g'`` on it (a convex tip). The segment is the row's
    intersection with that convex set, with the piece and with the part of ``{l > l_c}``
    on one side of the centre (an interval), so an interval too. From one landing pixel
    (:data:`SEARCH_MIN_PIXELS` and longer segments, :func:`_landing_pixel`) both ends are
    found with the exact rule of :func:`in_ray` (:func:`landing_end`) and the interval is
    deposited whole. Shorter segments, and those without such a pixel, are classified
    pixel by pixel (:func:`classify_run`, :func:`decide_run`) into the ray list.

    Rounding. The rule is evaluated in floating point, so a pixel within ~1e-12 ``l`` of
    the ray's edge may be judged either way. A pixel between two landing pixels can be
    judged outside only if it lies in that band while the segment through it is nearly
    tangent to the edge (the distance to the boundary is concave along a chord of a
    convex set); the edge's radius of curvature is at least about ``min(l_c, s_j/h)`` px,
    so the band meets a row in under 1e-3 px at a tangency and ``< 1e-9 / sin(angle)`` px
    elsewhere: at most one pixel per crossing, which the search tests itself. Pixels of a
    neighbouring sector (edge rounding) lie at a piece's end, where both rays have width
    ``~0``.
    """
    hf = s.hint_first[key]
    hl = s.hint_last[key]
    m = _NO_HINT
    if b - a + 1 >= SEARCH_MIN_PIXELS:
        m = _landing_pixel(c, a, b, dy, dy2, hf, hl, s.centre_cot[j], ray_reach_m)
    if m != _NO_HINT:
        first = landing_end(a - 1, m, hf, dy, c.col_fr, dy2, c.pixel_size_m, c.cont_m, ray_reach_m, c.sector)
        last = landing_end(b + 1, m, hl, dy, c.col_fr, dy2, c.pixel_size_m, c.cont_m, ray_reach_m, c.sector)
        s.hint_first[key] = first
        s.hint_last[key] = last
        add_interval(window_row, wrap(jc_row + first - l_lo, c.n), c.n, first, last - first + 1, c.col_fr, dy2,
                     c.pixel_size_m, c.scale_m, c.log_rt, profile, s.lm_run, s.cover, c.cont_m, ray_table,
                     c.num_spans, c.num_rays, True)
        return num_r, last - first + 1
    s.hint_first[key] = _NO_HINT
    count = b - a + 1
    if classify_run(s.lm_run, s.code_run, count, a, c.col_fr, dy, c.pixel_size_m, c.r2_in, c.r2_max, c.cont_m,
                    c.ray_limit_m, j, s.sector_span_m[j], c.sector):
        decide_run(s.lm_run, s.code_run, count, a, c.col_fr, dy, c.cont_m, ray_reach_m, c.sector)
    _, num_r = collect_run(s.lm_run, s.code_run, count, wrap(jc_row + a - l_lo, c.n), c.n, s.cols_c, s.lm_c, 0,
                           s.cols_r, s.lm_r, num_r)
    return num_r, 0


@jit(inline="always")
def _ray_pieces(c, window_row, jc_row, l_lo, l_hi, dy, dy2, profile, ray_reach_m, cot, ray_table, s, zone):
    """Deposit a row's rays (``dy != 0``), sector by sector; returns ``(num_r, num_updates)``.

    The row is cut into one piece per sector at the sector edges (lines through the
    centre, crossing the row at ``dx = dy cot a_j``; ``cot``: :func:`sector_edges`), each
    cut to the disk of radius ``max(L_j, l_c)`` plus one pixel; a piece meets each side's
    ray zone (``zone``, :func:`_radial_runs`) in a segment (:func:`_ray_segment`).
    Sectors along the row, left to right: for ``dy > 0`` the azimuth ``a = atan2(dy, dx)``
    falls from pi to 0 (sectors ``N-1`` down to ``N//2``), for ``dy < 0`` it rises from
    -pi to 0 (sectors 0 up to ``(N+1)//2 - 1``); sector ``j`` lies between the edges
    ``a_j`` and ``a_(j+1)``.
    """
    if dy > 0.0:
        j_first, j_last, step = c.num_rays - 1, c.num_rays // 2, -1
    else:
        j_first, j_last, step = 0, (c.num_rays + 1) // 2 - 1, 1
    num_r = 0
    num_updates = 0
    lo = l_lo
    j = j_first
    while True:
        # right end of the piece: crossing of its right edge (a_j for dy > 0, a_(j+1) for dy < 0)
        edge = j if step < 0 else j + 1
        if j == j_last:
            hi = l_hi + 1
        else:
            hi = min(max(int(np.ceil(c.col_fr + dy * cot[edge])), lo), l_hi + 1)
        reach2 = s.piece_reach2[j]
        if reach2 > dy2 and hi > lo:
            half = np.sqrt(reach2 - dy2)
            c_lo = max(lo, int(np.ceil(c.col_fr - half)))
            c_hi = min(hi - 1, int(np.floor(c.col_fr + half)))
            for side in range(2):
                a = max(c_lo, zone[2 * side])
                b = min(c_hi, zone[2 * side + 1])
                if a <= b:
                    num_r, done = _ray_segment(c, window_row, jc_row, l_lo, a, b, j, 2 * j + side, dy, dy2, profile,
                                               ray_reach_m, ray_table, s, num_r)
                    num_updates += done
        lo = hi
        if j == j_last:
            break
        j += step
    return num_r, num_updates


@jit
def ejecta_window(window, spec, pixel_size_m, x_m, y_m, params, profile, ray_reach_m):
    """Ejecta thickness [m] of one crater on its window; overwrites ``window[:h, :w]``.

    Parameters
    ----------
    window : ndarray (>= height, >= width) float64
        Scratch, overwritten with the thickness [m] (cells outside the blanket are 0).
    spec : ndarray (WIN_SIZE,) int64
        Window (:func:`ctem._kernels.stamp.window_spec` with reach ``l_max``, margin 1).
    pixel_size_m, x_m, y_m : float
        Pixel side and crater centre [m].
    params : EJECTA_DTYPE record
        The blanket's radii and thickness unit (:data:`EJECTA_DTYPE`).
    profile : ndarray float64
        Dimensionless profile (:mod:`ctem._kernels.ejecta_deposit`), at least two bins.
    ray_reach_m : ndarray (N,) float64
        Reach of each ray [m], in ``[l_c, l_max]``.

    Returns
    -------
    num_updates : int
        Pixels that received ejecta.

    Notes
    -----
    Row by row: (1) the continuous blanket on each side of the centre, one run each
    (:func:`_radial_runs`); (2) the ray zone, sector by sector (:func:`_ray_pieces`), each
    ray's landing pixels one interval deposited whole or, for short segments, a pixel
    list (:func:`_ray_segment`); (3) the pixel lists (and the row through the centre,
    :func:`_centre_row`) deposited at the row's end. Small windows go pixel by pixel
    (:func:`_ejecta_window_scalar`). The tests compare the landing pixels with the plain
    per-pixel rule for 1-21 rays; the thickness is the same to rounding (``log_pos`` for
    ``np.log``, the coverage a sum of products with the inverse spans).
    """
    n, row0, col0, height, width = window_fields(spec)
    window[:height, :width] = 0.0
    if height * width < SECTOR_PARTITION_MIN_PIXELS:
        return _ejecta_window_scalar(window, n, row0, col0, pixel_size_m, y_m / pixel_size_m, x_m / pixel_size_m,
                                     params, profile, ray_reach_m)
    cont_m = params.continuous_radius_m
    num_rays = ray_reach_m.shape[0]
    sector = 2.0 * np.pi / num_rays
    row_c = y_m / pixel_size_m
    col_c = x_m / pixel_size_m
    row_f = int(np.floor(row_c))
    col_f = int(np.floor(col_c))
    row_fr = row_c - row_f
    reach_px = params.max_radius_m / pixel_size_m
    a_lo, a_hi, _, _ = offset_range(row_c, reach_px, n)
    b_lo, b_hi, _, _ = offset_range(col_c, reach_px, n)
    run_max = max(b_hi - b_lo + 3, 1)
    floats = np.empty((4, run_max))  # distances of a run, of the continuous and the ray list; coverage
    ints = np.empty((3, run_max), np.int64)  # codes of a run, columns of the continuous and the ray list
    ray_table = np.empty((2, num_rays + 1))
    ray_span_table(ray_reach_m, cont_m, ray_table)
    tables = np.empty((4, num_rays))
    num_spans, max_span_m = _sector_tables(ray_reach_m, cont_m, pixel_size_m, sector, tables)
    c = _Crater(n, pixel_size_m, col_c - col_f, (params.inner_radius_m / pixel_size_m) ** 2, reach_px * reach_px,
                cont_m, cont_m + max_span_m, params.thickness_scale_m, log_pos(params.transient_radius_m),
                sector, num_rays, num_spans)
    cot = sector_edges(num_rays)
    hints = np.full((2, 2 * num_rays), _NO_HINT, np.int64)
    s = _Scratch(floats[0], floats[1], floats[2], floats[3], ints[0], ints[1], ints[2], tables[0], tables[1], tables[2],
                 tables[3], hints[0], hints[1])
    zone = np.empty(4, np.int64)
    num_updates = 0
    for k in range(a_lo, a_hi + 1):
        dy = k - row_fr
        dy2 = dy * dy
        if dy2 > c.r2_max:
            continue
        l_lo, l_hi = disk_columns(np.sqrt(c.r2_max - dy2), c.col_fr, b_lo, b_hi)
        if l_hi < l_lo:
            continue
        jc_row = wrap(col_f + l_lo - col0, n)
        window_row = window[wrap(row_f + k - row0, n)]
        num_c = 0
        if dy == 0.0:
            num_c, num_r = _centre_row(c, l_lo, l_hi, jc_row, dy, ray_reach_m, s)
        else:
            num_updates += _radial_runs(c, window_row, jc_row, l_lo, l_hi, dy2, profile, ray_table, s, zone)
            num_r, done = _ray_pieces(c, window_row, jc_row, l_lo, l_hi, dy, dy2, profile, ray_reach_m, cot, ray_table,
                                      s, zone)
            num_updates += done
        deposit_continuous(window_row, s.cols_c, s.lm_c, num_c, c.scale_m, c.log_rt, profile)
        deposit_rays(window_row, s.cols_r, s.lm_r, s.cover, num_r, c.scale_m, c.log_rt, profile, cont_m,
                     s.inv_spans, num_spans, num_rays)
        num_updates += num_c + num_r
    return num_updates


@jit
def ray_reaches_m(params, ray_u, out):
    """The reach of each ray [m], ``l_c + (l_max - l_c) u`` with ``u`` uniform in [0, 1) (the
    v1.1 20-ray splat, ctem-as-coded 2.4; :func:`ctem.ejecta.draw_ray_reaches_m` in Python,
    the same operations), written into `out`.

    `params` is the crater's :data:`EJECTA_DTYPE` record (``l_c`` its
    ``continuous_radius_m``, ``l_max`` its ``max_radius_m``), `ray_u` its ``(N,)`` draws, `out`
    an ``(N,)`` float64 scratch.

    The impact loop makes the reaches here, crater by crater, so that the drawing threads
    keep one row of draws per impact for both layers of a layered target instead of an
    array of reaches per layer (``ctem.run.loop``).
    """
    cont_m = params.continuous_radius_m
    span_m = params.max_radius_m - cont_m
    for j in range(ray_u.shape[0]):
        out[j] = cont_m + span_m * ray_u[j]


@jit
def add_window(elevation_m, ejecta_thickness_m, spec, window):
    """Add ``window`` [m] to ``elevation_m`` and ``ejecta_thickness_m`` in place."""
    n, row0, col0, height, width = window_fields(spec)
    split = min(width, n - col0)  # window columns [0, split) then [split, width) wrap to column 0
    for i in range(height):
        row = wrap(row0 + i, n)
        for j in range(width):
            v = window[i, j]
            if v != 0.0:
                col = col0 + j if j < split else col0 + j - n
                elevation_m[row, col] += v
                ejecta_thickness_m[row, col] += v
