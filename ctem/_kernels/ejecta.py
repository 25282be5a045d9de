"""Compiled ejecta-blanket kernel: thickness on a crater window, then emplacement.

Kernel rules (docs/architecture.md): only ndarrays and scalars, outputs modified in
place, only the wrapped window of the crater, no grid allocated, no random numbers (the
ray reaches are drawn by the caller). Twins in ``tests/reference/ejecta.py``. The ray
geometry is :mod:`ctem._kernels.ejecta_rays`, the profile and its deposition
:mod:`ctem._kernels.ejecta_deposit`.

The blanket is computed into a window (see :func:`ctem._kernels.stamp.window_spec`): a
float64 scratch array of at least ``(height, width)``. Window cell ``(i, j)`` is grid
pixel ``((row0 + i) mod n, (col0 + j) mod n)``. When the ejecta reach exceeds half the
grid the window is the whole periodic grid and the thickness of every periodic image of
the crater within the reach is summed into it. At landing distance ``l`` the
continuous-blanket thickness is ``params[EJ_THICKNESS_SCALE_M] *
T_hat(ln(l / params[EJ_TRANSIENT_RADIUS_M]))``, 0 outside ``[R, l_max]``; beyond ``l_c``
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

import numpy as np

from ctem._kernels.ejecta_deposit import add_interval, deposit_continuous, deposit_rays, profile_thickness
from ctem._kernels.ejecta_rays import (classify_run, collect_run, decide_run, in_ray, landing_end, lands,
                                       ray_coverage, ray_span_table, sector_edges)
from ctem._kernels.fastmath import cos, log_pos, sin
from ctem._kernels.stamp import disk_columns, offset_range, window_fields
from ctem._numba import jit

# Layout of the ``params`` vector of :func:`ejecta_window`.
EJ_TRANSIENT_RADIUS_M = 0  #: R_t, the length unit of the profile [m]
EJ_THICKNESS_SCALE_M = 1  #: thickness unit of the profile [m]
EJ_INNER_RADIUS_M = 2  #: final rim radius R; no ejecta inside [m]
EJ_CONTINUOUS_RADIUS_M = 3  #: outer radius of the continuous blanket l_c [m]
EJ_MAX_RADIUS_M = 4  #: truncation radius l_max (>= every ray reach) [m]
EJ_SIZE = 5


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
    rt_m = params[EJ_TRANSIENT_RADIUS_M]
    scale_m = params[EJ_THICKNESS_SCALE_M]
    cont_m = params[EJ_CONTINUOUS_RADIUS_M]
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
    reach_px = params[EJ_MAX_RADIUS_M] / pixel_size_m
    a_lo, a_hi, _, _ = offset_range(row_c, reach_px, n)
    b_lo, b_hi, _, _ = offset_range(col_c, reach_px, n)
    r2_in = (params[EJ_INNER_RADIUS_M] / pixel_size_m) ** 2
    r2_max = reach_px * reach_px
    num_updates = 0
    for k in range(a_lo, a_hi + 1):
        dy = k - row_fr
        dy2 = dy * dy
        if dy2 > r2_max:
            continue
        i = (row_f + k - row0) % n
        l_lo, l_hi = disk_columns(np.sqrt(r2_max - dy2), col_fr, b_lo, b_hi)
        jc = (col_f + l_lo - col0) % n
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
    params : ndarray (EJ_SIZE,) float64
        Indexed by the ``EJ_*`` constants.
    profile : ndarray float64
        Dimensionless profile (module docstring), at least two bins.
    ray_reach_m : ndarray (N,) float64
        Reach of each ray [m], in ``[l_c, l_max]``.

    Returns
    -------
    num_updates : int
        Pixels that received ejecta.

    Notes
    -----
    Row by row. (1) On each side of the centre (offsets ``l <= 0`` and ``l >= 1``) the
    radial conditions (``r >= R``, ``l <= l_c``, ``l <= l_c + max span``, ``r <= l_max``)
    are monotone in ``|dx|`` (so are the rounded ``dx^2 + dy^2``, ``sqrt`` and product), so
    the continuous blanket and the ray zone are each one run of pixels, whose ends are
    found by bisection with the exact arithmetic (:func:`_prefix_length`); the continuous
    run is deposited whole (:func:`add_interval`). (2) The row is cut into one piece per
    sector at the sector edges (lines through the centre, crossing the row at
    ``dx = dy cot a_j``), each cut to the disk of radius ``max(L_j, l_c)`` plus one pixel;
    a piece meets each side's ray zone in a segment. (3) In a segment the landing pixels
    form an interval: the ray of sector ``j`` in the open half-plane of the row is
    ``K = {r <= f(phi)}`` over a wedge of angle ``<= pi`` (the sector, ``2 pi / N``, cut by
    the half-plane), ``f = l_c + s_j (1 - |phi - phi_j| / h)``; a star-shaped region over a
    convex wedge is convex iff ``g = 1/f`` has ``g + g'' >= 0`` (the curvature of
    ``r = 1/g``; a line has ``g + g'' = 0``), and here ``g + g'' = g + 2 s_j^2 / (h^2 f^3) > 0``
    off the centre line, with a jump ``+2 s_j / (h f^2)`` of ``g'`` on it (a convex tip). The
    segment is the row's intersection with that convex set, with the piece and with the
    part of ``{l > l_c}`` on one side of the centre (an interval), so an interval too.
    From one landing pixel (:data:`SEARCH_MIN_PIXELS` and longer segments; the middle of
    the previous row's interval, the centre line's crossing, the ends) both ends are found
    with the exact rule of :func:`in_ray` (:func:`landing_end`),
    and the interval deposited whole. Shorter segments, and those without such a pixel
    (no landing pixel, or one not found), are classified pixel by pixel
    (:func:`classify_run`, :func:`decide_run`) into a list deposited at the row's end, as
    is the row through the centre. Small windows go pixel by pixel
    (:func:`_ejecta_window_scalar`).

    Rounding. The rule is evaluated in floating point, so a pixel within ~1e-12 ``l`` of
    the ray's edge may be judged either way. A pixel between two landing pixels can be
    judged outside only if it lies in that band while the segment through it is nearly
    tangent to the edge (the distance to the boundary is concave along a chord of a convex
    set); the edge's radius of curvature is at least about ``min(l_c, s_j/h)`` px, so the band
    meets a row in under 1e-3 px at a tangency and ``< 1e-9 / sin(angle)`` px elsewhere:
    at most one pixel per crossing, which the search tests itself. Pixels of a neighbouring
    sector (edge rounding) lie at a piece's end, where both rays have width ``~0``. The
    tests compare the landing pixels with the plain per-pixel rule for 1-21 rays.
    The thickness is the same to rounding (``log_pos`` for ``np.log``, the coverage a sum
    of products with the inverse spans).
    """
    n, row0, col0, height, width = window_fields(spec)
    window[:height, :width] = 0.0
    if height * width < SECTOR_PARTITION_MIN_PIXELS:
        return _ejecta_window_scalar(window, n, row0, col0, pixel_size_m, y_m / pixel_size_m, x_m / pixel_size_m,
                                     params, profile, ray_reach_m)
    rt_m = params[EJ_TRANSIENT_RADIUS_M]
    scale_m = params[EJ_THICKNESS_SCALE_M]
    inner_m = params[EJ_INNER_RADIUS_M]
    cont_m = params[EJ_CONTINUOUS_RADIUS_M]
    max_m = params[EJ_MAX_RADIUS_M]
    num_rays = ray_reach_m.shape[0]
    sector = 2.0 * np.pi / num_rays
    log_rt = log_pos(rt_m)
    row_c = y_m / pixel_size_m
    col_c = x_m / pixel_size_m
    row_f = int(np.floor(row_c))
    col_f = int(np.floor(col_c))
    row_fr = row_c - row_f
    col_fr = col_c - col_f
    reach_px = max_m / pixel_size_m
    a_lo, a_hi, _, _ = offset_range(row_c, reach_px, n)
    b_lo, b_hi, _, _ = offset_range(col_c, reach_px, n)
    r2_in = (inner_m / pixel_size_m) ** 2
    r2_max = reach_px * reach_px
    run_max = max(b_hi - b_lo + 3, 1)
    floats = np.empty((4, run_max))
    ints = np.empty((3, run_max), np.int64)
    lm_run, lm_c, lm_r, cover = floats[0], floats[1], floats[2], floats[3]
    code_run, cols_c, cols_r = ints[0], ints[1], ints[2]
    ray_table = np.empty((2, num_rays + 1))
    ray_span_table(ray_reach_m, cont_m, ray_table)
    tables = np.empty((4, num_rays))
    sector_span_m, inv_spans, piece_reach2, centre_cot = tables[0], tables[1], tables[2], tables[3]
    hints = np.full((2, 2 * num_rays), _NO_HINT, np.int64)
    hint_first, hint_last = hints[0], hints[1]
    num_spans = 0
    max_span_m = 0.0
    for j in range(num_rays):
        span_m = ray_reach_m[j] - cont_m
        sector_span_m[j] = span_m
        max_span_m = max(max_span_m, span_m)
        piece_reach2[j] = (max(ray_reach_m[j], cont_m) / pixel_size_m + 1.0) ** 2
        if span_m > 0.0:
            inv_spans[num_spans] = 1.0 / span_m
            num_spans += 1
        centre = -np.pi + (j + 0.5) * sector  # the sector's centre line, as an atan2 angle
        s = sin(centre)
        centre_cot[j] = cos(centre) / s if abs(s) > 1e-9 else 0.0
    ray_limit_m = cont_m + max_span_m  # beyond: outside every ray
    cot = sector_edges(num_rays)
    half_rays = num_rays // 2  # sector containing azimuth a = 0+ (the row's first for dy < 0: last)
    num_updates = 0
    zone = np.empty(4, np.int64)  # ray zone of the row: left side [zone[0], zone[1]], right side [zone[2], zone[3]]
    for k in range(a_lo, a_hi + 1):
        dy = k - row_fr
        dy2 = dy * dy
        if dy2 > r2_max:
            continue
        i = (row_f + k - row0) % n
        l_lo, l_hi = disk_columns(np.sqrt(r2_max - dy2), col_fr, b_lo, b_hi)
        if l_hi < l_lo:
            continue
        jc_row = (col_f + l_lo - col0) % n
        window_row = window[i]
        num_c = 0
        num_r = 0
        if dy == 0.0:  # the row through the centre: one run, every ray pixel by the exact test
            count = l_hi - l_lo + 1
            if classify_run(lm_run, code_run, count, l_lo, col_fr, dy, pixel_size_m, r2_in, r2_max, cont_m,
                             ray_limit_m, -1, 0.0, sector):
                decide_run(lm_run, code_run, count, l_lo, col_fr, dy, cont_m, ray_reach_m, sector)
            num_c, num_r = collect_run(lm_run, code_run, count, jc_row, n, cols_c, lm_c, num_c, cols_r, lm_r,
                                        num_r)
        else:
            # (1) radial zones, side by side (left: offsets l <= 0 taken leftward, right: l >= 1):
            # inside the rim, continuous blanket, ray zone, beyond, each a run of pixels
            for side in range(2):
                if side == 0:
                    l_near, step, count = min(0, l_hi), -1, min(0, l_hi) - l_lo + 1
                else:
                    l_near, step, count = max(1, l_lo), 1, l_hi - max(1, l_lo) + 1
                zone[2 * side] = 1
                zone[2 * side + 1] = 0
                if count <= 0:
                    continue
                t_in = _prefix_length(l_near, step, count, 0, col_fr, dy2, pixel_size_m, r2_in, r2_max, cont_m,
                                      ray_limit_m)
                t_c = _prefix_length(l_near, step, count, 1, col_fr, dy2, pixel_size_m, r2_in, r2_max, cont_m,
                                     ray_limit_m)
                t_r = _prefix_length(l_near, step, count, 2, col_fr, dy2, pixel_size_m, r2_in, r2_max, cont_m,
                                     ray_limit_m)
                if t_c > t_in:  # continuous blanket: coverage 1
                    first = l_near + t_in if step > 0 else l_near - t_c + 1
                    add_interval(window_row, (jc_row + first - l_lo) % n, n, first, t_c - t_in, col_fr, dy2,
                                  pixel_size_m, scale_m, log_rt, profile, lm_c, cover, cont_m, ray_table, num_spans,
                                  num_rays, False)
                    num_updates += t_c - t_in
                t_r0 = max(t_in, t_c)
                if t_r > t_r0:
                    if step > 0:
                        zone[2], zone[3] = l_near + t_r0, l_near + t_r - 1
                    else:
                        zone[0], zone[1] = l_near - t_r + 1, l_near - t_r0
            # (2) the ray zone, sector by sector: sectors along the row, left to right: for dy > 0
            # the azimuth a = atan2(dy, dx) falls from pi to 0 (sectors N-1 down to N//2), for dy < 0
            # it rises from -pi to 0 (sectors 0 up to (N+1)//2 - 1); sector j lies between the edges
            # a_j and a_(j+1)
            if dy > 0.0:
                j_first, j_last, step = num_rays - 1, half_rays, -1
            else:
                j_first, j_last, step = 0, (num_rays + 1) // 2 - 1, 1
            lo = l_lo
            j = j_first
            while True:
                # right end of the piece: crossing of its right edge (a_j for dy > 0, a_(j+1) for dy < 0)
                edge = j if step < 0 else j + 1
                if j == j_last:
                    hi = l_hi + 1
                else:
                    hi = min(max(int(np.ceil(col_fr + dy * cot[edge])), lo), l_hi + 1)
                reach2 = piece_reach2[j]
                if reach2 > dy2 and hi > lo:
                    half = np.sqrt(reach2 - dy2)
                    c_lo = max(lo, int(np.ceil(col_fr - half)))
                    c_hi = min(hi - 1, int(np.floor(col_fr + half)))
                    for side in range(2):
                        a = max(c_lo, zone[2 * side])
                        b = min(c_hi, zone[2 * side + 1])
                        if a > b:
                            continue
                        # the landing offsets of the segment form an interval (Notes): find a landing
                        # pixel m (the middle of the previous row's interval of this sector and side, the
                        # crossing of the sector's centre line, either end), then both ends from it with
                        # the exact rule, and deposit the interval whole; short segments, and those where
                        # no such m is found, pixel by pixel into the ray list
                        key = 2 * j + side
                        hf = hint_first[key]
                        hl = hint_last[key]
                        m = _NO_HINT
                        if b - a + 1 >= SEARCH_MIN_PIXELS:
                            if hf != _NO_HINT:
                                g = min(max((hf + hl) >> 1, a), b)
                                if lands(g, dy, col_fr, dy2, pixel_size_m, cont_m, ray_reach_m, sector):
                                    m = g
                            if m == _NO_HINT and centre_cot[j] != 0.0:
                                g = int(np.floor(col_fr + dy * centre_cot[j] + 0.5))  # either ray of the line
                                if a <= g <= b and lands(g, dy, col_fr, dy2, pixel_size_m, cont_m, ray_reach_m,
                                                          sector):
                                    m = g
                            if m == _NO_HINT:
                                if lands(a, dy, col_fr, dy2, pixel_size_m, cont_m, ray_reach_m, sector):
                                    m = a
                                elif lands(b, dy, col_fr, dy2, pixel_size_m, cont_m, ray_reach_m, sector):
                                    m = b
                        if m != _NO_HINT:
                            first = landing_end(a - 1, m, hf, dy, col_fr, dy2, pixel_size_m, cont_m, ray_reach_m,
                                                   sector)
                            last = landing_end(b + 1, m, hl, dy, col_fr, dy2, pixel_size_m, cont_m, ray_reach_m,
                                                 sector)
                            hint_first[key] = first
                            hint_last[key] = last
                            add_interval(window_row, (jc_row + first - l_lo) % n, n, first, last - first + 1, col_fr,
                                          dy2, pixel_size_m, scale_m, log_rt, profile, lm_run, cover, cont_m,
                                          ray_table, num_spans, num_rays, True)
                            num_updates += last - first + 1
                        else:
                            hint_first[key] = _NO_HINT
                            count = b - a + 1
                            if classify_run(lm_run, code_run, count, a, col_fr, dy, pixel_size_m, r2_in, r2_max,
                                             cont_m, ray_limit_m, j, sector_span_m[j], sector):
                                decide_run(lm_run, code_run, count, a, col_fr, dy, cont_m, ray_reach_m, sector)
                            _, num_r = collect_run(lm_run, code_run, count, (jc_row + a - l_lo) % n, n, cols_c, lm_c,
                                                    0, cols_r, lm_r, num_r)
                lo = hi
                if j == j_last:
                    break
                j += step
        # pixels decided one by one (the centre row, segments without a landing pixel found)
        deposit_continuous(window_row, cols_c, lm_c, num_c, scale_m, log_rt, profile)
        deposit_rays(window_row, cols_r, lm_r, cover, num_r, scale_m, log_rt, profile, cont_m, inv_spans,
                      num_spans, num_rays)
        num_updates += num_c + num_r
    return num_updates


@jit
def add_window(elevation_m, ejecta_thickness_m, spec, window):
    """Add ``window`` [m] to ``elevation_m`` and ``ejecta_thickness_m`` in place."""
    n, row0, col0, height, width = window_fields(spec)
    split = min(width, n - col0)  # window columns [0, split) then [split, width) wrap to column 0
    for i in range(height):
        row = (row0 + i) % n
        for j in range(width):
            v = window[i, j]
            if v != 0.0:
                col = col0 + j if j < split else col0 + j - n
                elevation_m[row, col] += v
                ejecta_thickness_m[row, col] += v
