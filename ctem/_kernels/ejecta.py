"""Compiled ejecta-blanket kernels: thickness on a crater window, then emplacement.

Kernel rules (docs/architecture.md): only ndarrays and scalars, outputs modified in
place, only the wrapped window of the crater, no grid allocated, no random numbers (the
ray reaches are drawn by the caller). Twins in ``tests/reference/ejecta.py``.

The blanket is computed into a window (see :func:`ctem._kernels.stamp.window_spec`): a
float64 scratch array of at least ``(height, width)``. Window cell ``(i, j)`` is grid
pixel ``((row0 + i) mod n, (col0 + j) mod n)``. When the ejecta reach exceeds half the
grid the window is the whole periodic grid and the thickness of every periodic image of
the crater within the reach is summed into it.

Thickness profile. ``profile[0]`` is ``ln(l_0 / R_t)`` of the first bin centre,
``profile[1]`` the bin width in ``ln(l / R_t)``, ``profile[2:]`` the dimensionless
thickness ``T_hat`` at the bin centres (:func:`ctem.ejecta.ejecta_table`). At landing
distance ``l`` the continuous-blanket thickness is
``params[EJ_THICKNESS_SCALE_M] * T_hat(ln(l / params[EJ_TRANSIENT_RADIUS_M]))``,
interpolated linearly between bin centres, 0 outside ``[R, l_max]``.

Rays. Beyond the continuous radius ``l_c`` the azimuth is split into ``N =
len(ray_reach_m)`` equal sectors (v1.1 ``ejecta_emplace``, 20 rays, ctem-as-coded 2.4).
Sector ``j`` (azimuth ``phi`` from ``-pi + j 2 pi/N``, measured with ``atan2(dy, dx)``)
holds a ray reaching ``L_j`` on its centre line and tapering linearly to ``l_c`` at the
sector edges. A pixel at ``l`` inside a ray gets ``T(l) / c(l)``, where
``c(l) = (1/N) sum_j max(0, 1 - (l - l_c)/(L_j - l_c))`` is the fraction of the azimuth
the rays cover at ``l`` (floored at ``1/N``), so the rays carry the volume the
continuous profile puts in that annulus instead of discarding the gaps between them.

Speed (issue 4). :func:`ejecta_window` works row by row on contiguous runs of pixels:
the continuous blanket of a row is one run per side of the centre, and the landing
pixels of each sector's ray on a row are an interval (the ray is convex in the row's
half-plane), whose ends are found with the exact ray test from one landing pixel; runs
are deposited whole, with vectorised loops and :func:`ctem._kernels.fastmath.log_pos`
(the ray coverage of a run from the spans sorted once per crater, :func:`_run_coverage`).
Short or undecided pieces are classified pixel by pixel (branch-free, with the sector's
span) as before. Which pixels receive ejecta is unchanged (each is the v1.1 test, with
``atan2`` wherever the estimate is not decisive); the thickness is the same to
rounding.

Same bits on every CPU (issue 13): no C-library call is left. ``atan2``, ``sin``, ``cos``
are :mod:`ctem._kernels.fastmath`'s (fdlibm's algorithms in plain arithmetic, within
1-2 ulp of the library), every logarithm is :func:`~ctem._kernels.fastmath.log_pos`.
"""

import numpy as np

from ctem._kernels.fastmath import arctan2, cos, horner, log_pos, sin
from ctem._kernels.stamp import disk_columns, offset_range, window_fields
from ctem._numba import jit

# Layout of the ``params`` vector of :func:`ejecta_window`.
EJ_TRANSIENT_RADIUS_M = 0  #: R_t, the length unit of the profile [m]
EJ_THICKNESS_SCALE_M = 1  #: thickness unit of the profile [m]
EJ_INNER_RADIUS_M = 2  #: final rim radius R; no ejecta inside [m]
EJ_CONTINUOUS_RADIUS_M = 3  #: outer radius of the continuous blanket l_c [m]
EJ_MAX_RADIUS_M = 4  #: truncation radius l_max (>= every ray reach) [m]
EJ_SIZE = 5


@jit
def profile_thickness(profile, log_ratio):
    """Dimensionless thickness at ``log_ratio = ln(l / R_t)`` (linear between bin centres)."""
    num_bins = profile.shape[0] - 2
    t = (log_ratio - profile[0]) / profile[1]
    if t <= 0.0:
        return profile[2]
    if t >= num_bins - 1:
        return profile[num_bins + 1]
    i = int(t)
    w = t - i
    return (1.0 - w) * profile[2 + i] + w * profile[3 + i]


@jit
def ray_coverage(ray_reach_m, continuous_m, l_m):
    """Azimuthal fraction covered by the rays at distance ``l_m`` [dimensionless], >= 1/N."""
    num_rays = ray_reach_m.shape[0]
    total = 0.0
    for j in range(num_rays):
        span = ray_reach_m[j] - continuous_m
        if span > 0.0:
            total += max(0.0, 1.0 - (l_m - continuous_m) / span)
    return max(total / num_rays, 1.0 / num_rays)


#: Odd polynomial ``atan(t) ~ t P(t^2)`` on ``[0, 1]``, coefficients of ``t^1, t^3, ..., t^13``
#: (iteratively reweighted least squares on Chebyshev nodes; max error 2.5e-7 rad, measured
#: on 2e6 points; ``tests/ctem/test_paths_ejecta.py`` checks the bound).
ATAN_COEFFS = (0.9999961121546526, -0.3331736893331785, 0.1980781938407707, -0.13233348447941326,
               0.07962370126088845, -0.03360419850805701, 0.006811775824313563)
#: :data:`ATAN_COEFFS` highest power first, for :func:`ctem._kernels.fastmath.horner`.
_ATAN_HIGH_FIRST = ATAN_COEFFS[::-1]
#: Bound on ``|_azimuth_estimate - (arctan2 + pi)|`` that the ray test relies on [rad] (4x the error).
AZIMUTH_TOLERANCE = 1e-6


@jit
def _azimuth_estimate(dy, dx):
    """``arctan2(dy, dx) + pi`` to within :data:`AZIMUTH_TOLERANCE` [rad]; -1 at the origin.

    Octant reduction and :data:`ATAN_COEFFS`: one division and a few multiplications
    instead of the library ``atan2``.
    """
    ax = abs(dx)
    ay = abs(dy)
    big = max(ax, ay)
    if big == 0.0:
        return -1.0
    t = min(ax, ay) / big
    t2 = t * t
    p = horner(t2, _ATAN_HIGH_FIRST)
    angle = t * p
    if ay > ax:
        angle = 0.5 * np.pi - angle
    if dx < 0.0:
        angle = np.pi - angle
    if dy < 0.0:
        angle = -angle
    return angle + np.pi


@jit
def _in_ray(dy, dx, l_m, cont_m, ray_reach_m, sector):
    """Whether a pixel at ``l_m > l_c`` lies inside its sector's ray (v1.1 ``ejecta_emplace``).

    The sector is ``j = int(phi / sector)`` of the azimuth ``phi = arctan2(dy, dx) + pi``;
    the pixel is outside when ``l_m > l_c + (L_j - l_c)(1 - u)``, ``u`` its angular
    distance from the sector's centre line in half-sectors. The answer is exactly that of
    this formula with ``arctan2``: the azimuth is first estimated
    (:func:`_azimuth_estimate`), and the formula with ``arctan2`` is evaluated only for
    the few pixels within ``2 AZIMUTH_TOLERANCE`` of a sector edge or so close to the
    ray's edge that the estimate's error could change the answer.
    """
    num_rays = ray_reach_m.shape[0]
    half_sector = 0.5 * sector
    phi = _azimuth_estimate(dy, dx)
    if phi >= 0.0:
        q = phi / sector
        j = int(q)
        frac = q - j
        if min(frac, 1.0 - frac) * sector > 2.0 * AZIMUTH_TOLERANCE and j < num_rays:
            span_m = ray_reach_m[j] - cont_m
            rounding_m = 1e-12 * (abs(cont_m) + abs(span_m))
            if l_m > cont_m + span_m + rounding_m:  # beyond the ray's reach, whatever u
                return False
            u = abs(phi - (j + 0.5) * sector) / half_sector
            limit_m = cont_m + span_m * (1.0 - u)
            margin_m = abs(span_m) * (2.0 * AZIMUTH_TOLERANCE / half_sector) + rounding_m
            if l_m > limit_m + margin_m:
                return False
            if l_m < limit_m - margin_m:
                return True
    phi = arctan2(dy, dx) + np.pi
    j = min(int(phi / sector), num_rays - 1)
    u = abs(phi - (j + 0.5) * sector) / half_sector
    return not l_m > cont_m + (ray_reach_m[j] - cont_m) * (1.0 - u)


#: Codes of :func:`_classify_run`: no ejecta, continuous blanket, inside a ray, ray test undecided.
_NONE, _CONTINUOUS, _RAY, _UNDECIDED = 0, 1, 2, 3


@jit
def _classify_run(lm_run, code_run, count, col_first, col_fr, dy, pixel_size_m, r2_in, r2_max, cont_m,
                  ray_limit_m, sector_index, span_m, sector):
    """Distance ``l`` [m] and landing code of the row's pixels ``col_first + t``, ``0 <= t < count``.

    Written to ``lm_run[t]`` and ``code_run[t]``. Codes
    (:data:`_CONTINUOUS` ...): 0 no ejecta, 1 continuous blanket (``R <= l <= l_c``),
    2 inside the ray of sector ``sector_index`` (span ``span_m = L_j - l_c``), 3 a ray
    pixel that this pass does not decide: its azimuth estimate is within
    ``2 AZIMUTH_TOLERANCE`` of a sector edge, or in another sector than ``sector_index``
    (``-1``: every ray pixel), or too close to the ray's edge; :func:`_decide_run` decides
    it. Returns the number of undecided pixels.
    The arithmetic is the scalar path's (``dx = col - frac``, ``r^2 = dx^2 + dy^2``,
    ``l = sqrt(r^2) * pixel``, :func:`_azimuth_estimate` and the decided branches of
    :func:`_in_ray`, which answer as ``arctan2`` would), written with selects and with
    one span per call so that the loop vectorises.
    """
    half_sector = 0.5 * sector
    dy2 = dy * dy
    ay = abs(dy)
    rounding_m = 1e-12 * (abs(cont_m) + abs(span_m))
    reach_m = cont_m + span_m + rounding_m
    margin_m = abs(span_m) * (2.0 * AZIMUTH_TOLERANCE / half_sector) + rounding_m
    centre = (sector_index + 0.5) * sector
    num_undecided = 0
    for t in range(count):
        dx = np.float64(col_first + t) - col_fr
        r2 = dx * dx + dy2
        lm = np.sqrt(r2) * pixel_size_m
        ax = abs(dx)
        big = max(ax, ay)
        tt = min(ax, ay) / (big if big > 0.0 else 1.0)
        t2 = tt * tt
        p = horner(t2, _ATAN_HIGH_FIRST)
        angle = tt * p
        angle = 0.5 * np.pi - angle if ay > ax else angle
        angle = np.pi - angle if dx < 0.0 else angle
        angle = -angle if dy < 0.0 else angle
        phi = angle + np.pi
        q = phi / sector
        jq = np.int64(q)
        frac = q - np.float64(jq)
        decided = (min(frac, 1.0 - frac) * sector > 2.0 * AZIMUTH_TOLERANCE) & (jq == sector_index)
        u = abs(phi - centre) / half_sector
        limit_m = cont_m + span_m * (1.0 - u)
        outside = (lm > reach_m) | (lm > limit_m + margin_m)
        inside = (lm <= reach_m) & (lm < limit_m - margin_m)
        ray = _RAY if (decided & inside) else (_NONE if (decided & outside) else _UNDECIDED)
        zone = _CONTINUOUS if lm <= cont_m else (_NONE if lm > ray_limit_m else ray)
        code = zone if ((r2 >= r2_in) & (r2 <= r2_max)) else _NONE
        code_run[t] = code
        lm_run[t] = lm
        num_undecided += code == _UNDECIDED
    return num_undecided


@jit
def _decide_run(lm_run, code_run, count, col_first, col_fr, dy, cont_m, ray_reach_m, sector):
    """Replace the undecided codes of a classified run by the exact v1.1 test (:func:`_in_ray`)."""
    for t in range(count):
        if code_run[t] == _UNDECIDED:
            dx = np.float64(col_first + t) - col_fr
            code_run[t] = _RAY if _in_ray(dy, dx, lm_run[t], cont_m, ray_reach_m, sector) else _NONE


@jit
def _collect_run(lm_run, code_run, count, jc, n, cols_c, lm_c, num_c, cols_r, lm_r, num_r):
    """Append the landing pixels of a decided run to the continuous and the ray list.

    ``jc`` is the window column of the run's first pixel; the continuous list (``cols_c``,
    ``lm_c``) and the ray list get window columns and distances [m] (stored at every
    pixel, kept where the code says so: no branch). Returns the new list lengths.
    """
    for t in range(count):
        code = code_run[t]
        lm = lm_run[t]
        cols_c[num_c] = jc
        lm_c[num_c] = lm
        num_c += code == _CONTINUOUS
        cols_r[num_r] = jc
        lm_r[num_r] = lm
        num_r += code == _RAY
        jc = 0 if jc + 1 == n else jc + 1
    return num_c, num_r


@jit
def _bin_position(lm, log_rt, profile):
    """Position ``t`` of ``ln(l / R_t)`` among the profile's bin centres, clamped to ``[0, bins - 1]``.

    The log is :func:`ctem._kernels.fastmath.log_pos` (a few ulp from ``np.log``); ``l = 0``
    (only when ``R = 0``) gives -744, and so, as ``-inf`` would, ``t = 0``.
    """
    last = np.float64(profile.shape[0] - 3)
    t = (log_pos(lm) - log_rt - profile[0]) / profile[1]
    t = 0.0 if t < 0.0 else t
    return last if t > last else t


@jit
def _profile_at(profile, t):
    """:func:`profile_thickness` at the clamped position ``t`` of :func:`_bin_position`.

    The same value: ``t = 0`` gives ``1 * T_0 + 0 * T_1``, ``t = bins - 1`` gives
    ``0 * T_{n-2} + 1 * T_{n-1}``, in between the same formula (needs two bins or more).
    """
    i = np.uint64(t)
    top = np.uint64(profile.shape[0] - 4)
    i = top if i > top else i
    w = t - np.float64(i)
    return (1.0 - w) * profile[i + np.uint64(2)] + w * profile[i + np.uint64(3)]


@jit
def _deposit_continuous(window_row, cols, lm, count, scale_m, log_rt, profile):
    """Add the continuous-blanket thickness [m] at distances ``lm`` [m] into ``window_row[cols]``.

    Two loops: bin positions (vectorised, in place of ``lm``), then the profile look-up
    and the additions in order (columns may repeat when the blanket wraps).
    """
    for t in range(count):
        lm[t] = _bin_position(lm[t], log_rt, profile)
    for t in range(count):
        window_row[np.uint64(cols[t])] += scale_m * _profile_at(profile, lm[t])


@jit(inline="always")
def _ray_cover_bins(lm, cover, count, cont_m, inv_spans, num_spans, num_rays, log_rt, profile):
    """``cover[t]`` = :func:`ray_coverage` at the distance ``lm[t]`` [m], then ``lm[t]`` = its bin
    position (:func:`_bin_position`), ``0 <= t < count``.

    The coverage is summed ray by ray over all the pixels (``inv_spans``: ``1 / (L_j - l_c)``
    of the rays of positive span), so that the loops vectorise; the same value to rounding.
    """
    for t in range(count):
        cover[t] = 0.0
    for k in range(num_spans):
        inv = inv_spans[k]
        for t in range(count):
            cover[t] += max(0.0, 1.0 - (lm[t] - cont_m) * inv)
    floor = 1.0 / num_rays
    for t in range(count):
        cover[t] = max(cover[t] / num_rays, floor)
        lm[t] = _bin_position(lm[t], log_rt, profile)


@jit
def _deposit_rays(window_row, cols, lm, cover, count, scale_m, log_rt, profile, cont_m, inv_spans, num_spans,
                  num_rays):
    """Add the ray thickness ``T(l) / c(l)`` [m] at distances ``lm`` [m] into ``window_row[cols]``.

    ``c(l)`` is :func:`ray_coverage`, summed ray by ray over all the pixels
    (``inv_spans``: ``1 / (L_j - l_c)`` of the rays of positive span) so that the loops
    vectorise; the same value to rounding.
    """
    _ray_cover_bins(lm, cover, count, cont_m, inv_spans, num_spans, num_rays, log_rt, profile)
    for t in range(count):
        window_row[np.uint64(cols[t])] += scale_m * _profile_at(profile, lm[t]) / cover[t]


@jit
def _ray_table(ray_reach_m, cont_m, table):
    """Sorted spans and suffix sums for :func:`_run_coverage`; returns the number of rays of positive span.

    ``table[0, :k]``: the positive spans ``s = L_j - l_c`` [m] in ascending order,
    ``table[0, k] = inf``; ``table[1, i] = sum_{m >= i} 1 / s_m`` [1/m], ``table[1, k] = 0``.
    ``table`` has at least ``N + 1`` columns.
    """
    k = 0
    for j in range(ray_reach_m.shape[0]):
        span_m = ray_reach_m[j] - cont_m
        if span_m > 0.0:
            i = k  # insertion into the sorted prefix
            while i > 0 and table[0, i - 1] > span_m:
                table[0, i] = table[0, i - 1]
                i -= 1
            table[0, i] = span_m
            k += 1
    table[0, k] = np.inf
    table[1, k] = 0.0
    for i in range(k - 1, -1, -1):
        table[1, i] = table[1, i + 1] + 1.0 / table[0, i]
    return k


@jit(inline="always")
def _run_coverage(lm, cover, count, cont_m, table, num_spans, num_rays):
    """``cover[t]`` = :func:`ray_coverage` at ``lm[t]`` [m] for distances that are monotone in ``t``
    (a run of pixels on one side of the centre).

    With ``d = l - l_c`` the rays of span ``s > d`` give ``sum (1 - d/s) = K - d S`` (``K`` of
    them, ``S`` the sum of their ``1/s``, from :func:`_ray_table`); along a monotone run
    ``K`` and ``S`` change only where ``d`` crosses a span, found by bisection, so each
    sub-run is one vectorised loop of ``(K - d S) / N`` (the same value to rounding; a ray
    with ``d`` equal to its span, whose term is 0, may be counted either way). Half the
    cost of :func:`_ray_cover_bins`'s sum over every ray, which the pixel lists keep (their
    distances are not monotone).
    """
    floor = 1.0 / num_rays
    t = 0
    while t < count:
        d = lm[t] - cont_m
        k = 0
        while table[0, k] <= d:  # spans <= d give 0 (table[0, num_spans] is inf)
            k += 1
        lo = table[0, k - 1] if k > 0 else -np.inf  # the sub-run keeps lo <= d < hi
        hi = table[0, k]
        a = t + 1  # holds below a; find the first index >= a where it fails, in [a, count]
        b = count
        while a < b:
            mid = (a + b) >> 1
            dm = lm[mid] - cont_m
            if lo <= dm and dm < hi:
                a = mid + 1
            else:
                b = mid
        num_active = np.float64(num_spans - k)
        inv_sum = table[1, k]
        for u in range(t, a):
            cover[u] = max((num_active - (lm[u] - cont_m) * inv_sum) * floor, floor)
        t = a


@jit
def _sector_edges(num_rays):
    """``cot`` of the sector edges ``a_j = -pi + j 2 pi / N``, ``j = 0..N`` (``np.inf`` where ``sin a_j = 0``).

    Only the row partition of :func:`ejecta_window` uses them, so their rounding does not
    matter (a pixel on the wrong side of an edge is undecided and tested exactly).
    """
    cot = np.empty(num_rays + 1)
    for j in range(num_rays + 1):
        a = -np.pi + j * (2.0 * np.pi / num_rays)
        s = sin(a)
        cot[j] = cos(a) / s if (2 * j != num_rays and j != 0 and j != num_rays) else np.inf
    return cot


@jit(inline="always")
def _radial_holds(l, kind, col_fr, dy2, pixel_size_m, r2_in, r2_max, cont_m, ray_limit_m):
    """Radial predicate ``kind`` at row offset ``l``, with :func:`_classify_run`'s arithmetic.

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


@jit(inline="always")
def _lands(l, dy, col_fr, dy2, pixel_size_m, cont_m, ray_reach_m, sector):
    """Whether the ray-zone pixel at row offset ``l`` receives ejecta: :func:`_in_ray` at its ``dx``, ``l``."""
    dx = np.float64(l) - col_fr
    return _in_ray(dy, dx, np.sqrt(dx * dx + dy2) * pixel_size_m, cont_m, ray_reach_m, sector)


@jit
def _landing_end(off_end, on_end, guess, dy, col_fr, dy2, pixel_size_m, cont_m, ray_reach_m, sector):
    """The landing offset next to the edge between ``off_end`` (does not land, or lies just outside
    the segment) and ``on_end`` (lands), in a segment whose landing offsets form an interval.

    ``off_end < on_end`` finds the interval's first offset, ``off_end > on_end`` its last.
    Gallops from ``guess`` (the previous row's end, if strictly between), then bisects.
    """
    d = 1 if on_end > off_end else -1
    if min(off_end, on_end) < guess < max(off_end, on_end):
        step = 1
        if _lands(guess, dy, col_fr, dy2, pixel_size_m, cont_m, ray_reach_m, sector):
            on_end = guess  # gallop toward the off end
            while (on_end - d * step - off_end) * d > 0:
                p = on_end - d * step
                if _lands(p, dy, col_fr, dy2, pixel_size_m, cont_m, ray_reach_m, sector):
                    on_end = p
                    step *= 2
                else:
                    off_end = p
                    break
        else:
            off_end = guess  # gallop toward the on end
            while (on_end - off_end - d * step) * d > 0:
                p = off_end + d * step
                if _lands(p, dy, col_fr, dy2, pixel_size_m, cont_m, ray_reach_m, sector):
                    on_end = p
                    break
                off_end = p
                step *= 2
    while abs(on_end - off_end) > 1:
        mid = (off_end + on_end) >> 1
        if _lands(mid, dy, col_fr, dy2, pixel_size_m, cont_m, ray_reach_m, sector):
            on_end = mid
        else:
            off_end = mid
    return on_end


@jit
def _add_interval(window_row, jc, n, l_first, count, col_fr, dy2, pixel_size_m, scale_m, log_rt, profile, lm_buf,
                  cover, cont_m, ray_table, num_spans, num_rays, ray):
    """Add the thickness [m] of the pixels ``l_first .. l_first + count - 1`` of a row into
    ``window_row`` from column ``jc`` on (wrapping at ``n``): continuous (coverage 1) or, with
    ``ray``, ``T(l) / c(l)``; the arithmetic of :func:`_deposit_continuous` and
    :func:`_deposit_rays`, on contiguous pixels (no lists), the coverage by
    :func:`_run_coverage` (the pixels lie on one side of the centre). ``lm_buf``,
    ``cover``: scratch; ``ray_table``: :func:`_ray_table`.
    """
    done = 0
    while done < count:
        chunk = min(count - done, n - jc)
        l0 = l_first + done
        for t in range(chunk):
            dx = np.float64(l0 + t) - col_fr
            lm_buf[t] = np.sqrt(dx * dx + dy2) * pixel_size_m
        if ray:
            _run_coverage(lm_buf, cover, chunk, cont_m, ray_table, num_spans, num_rays)
        for t in range(chunk):
            lm_buf[t] = _bin_position(lm_buf[t], log_rt, profile)
        row = window_row[jc:jc + chunk]
        if ray:
            for t in range(chunk):
                row[t] += scale_m * _profile_at(profile, lm_buf[t]) / cover[t]
        else:
            for t in range(chunk):
                row[t] += scale_m * _profile_at(profile, lm_buf[t])
        done += chunk
        jc = 0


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
                    if l_m > ray_limit_m or not _in_ray(dy, dx, l_m, cont_m, ray_reach_m, sector):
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
    run is deposited whole (:func:`_add_interval`). (2) The row is cut into one piece per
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
    with the exact rule of :func:`_in_ray` (:func:`_landing_end`),
    and the interval deposited whole. Shorter segments, and those without such a pixel
    (no landing pixel, or one not found), are classified pixel by pixel
    (:func:`_classify_run`, :func:`_decide_run`) into a list deposited at the row's end, as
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
    _ray_table(ray_reach_m, cont_m, ray_table)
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
    cot = _sector_edges(num_rays)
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
            if _classify_run(lm_run, code_run, count, l_lo, col_fr, dy, pixel_size_m, r2_in, r2_max, cont_m,
                             ray_limit_m, -1, 0.0, sector):
                _decide_run(lm_run, code_run, count, l_lo, col_fr, dy, cont_m, ray_reach_m, sector)
            num_c, num_r = _collect_run(lm_run, code_run, count, jc_row, n, cols_c, lm_c, num_c, cols_r, lm_r,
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
                    _add_interval(window_row, (jc_row + first - l_lo) % n, n, first, t_c - t_in, col_fr, dy2,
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
                                if _lands(g, dy, col_fr, dy2, pixel_size_m, cont_m, ray_reach_m, sector):
                                    m = g
                            if m == _NO_HINT and centre_cot[j] != 0.0:
                                g = int(np.floor(col_fr + dy * centre_cot[j] + 0.5))  # either ray of the line
                                if a <= g <= b and _lands(g, dy, col_fr, dy2, pixel_size_m, cont_m, ray_reach_m,
                                                          sector):
                                    m = g
                            if m == _NO_HINT:
                                if _lands(a, dy, col_fr, dy2, pixel_size_m, cont_m, ray_reach_m, sector):
                                    m = a
                                elif _lands(b, dy, col_fr, dy2, pixel_size_m, cont_m, ray_reach_m, sector):
                                    m = b
                        if m != _NO_HINT:
                            first = _landing_end(a - 1, m, hf, dy, col_fr, dy2, pixel_size_m, cont_m, ray_reach_m,
                                                   sector)
                            last = _landing_end(b + 1, m, hl, dy, col_fr, dy2, pixel_size_m, cont_m, ray_reach_m,
                                                 sector)
                            hint_first[key] = first
                            hint_last[key] = last
                            _add_interval(window_row, (jc_row + first - l_lo) % n, n, first, last - first + 1, col_fr,
                                          dy2, pixel_size_m, scale_m, log_rt, profile, lm_run, cover, cont_m,
                                          ray_table, num_spans, num_rays, True)
                            num_updates += last - first + 1
                        else:
                            hint_first[key] = _NO_HINT
                            count = b - a + 1
                            if _classify_run(lm_run, code_run, count, a, col_fr, dy, pixel_size_m, r2_in, r2_max,
                                             cont_m, ray_limit_m, j, sector_span_m[j], sector):
                                _decide_run(lm_run, code_run, count, a, col_fr, dy, cont_m, ray_reach_m, sector)
                            _, num_r = _collect_run(lm_run, code_run, count, (jc_row + a - l_lo) % n, n, cols_c, lm_c,
                                                    0, cols_r, lm_r, num_r)
                lo = hi
                if j == j_last:
                    break
                j += step
        # pixels decided one by one (the centre row, segments without a landing pixel found)
        _deposit_continuous(window_row, cols_c, lm_c, num_c, scale_m, log_rt, profile)
        _deposit_rays(window_row, cols_r, lm_r, cover, num_r, scale_m, log_rt, profile, cont_m, inv_spans,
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
