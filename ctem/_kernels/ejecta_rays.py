"""Ray geometry of the ejecta blanket: sectors, azimuth, the ray test and the ray coverage.

Beyond the continuous radius ``l_c`` the azimuth is split into ``N = len(ray_reach_m)``
equal sectors (v1.1 ``ejecta_emplace``, 20 rays, ctem-as-coded 2.4). Sector ``j`` (azimuth
``phi`` from ``-pi + j 2 pi/N``, measured with ``atan2(dy, dx)``) holds a ray reaching
``L_j`` on its centre line and tapering linearly to ``l_c`` at the sector edges. A pixel at
``l`` inside a ray gets ``T(l) / c(l)`` (:mod:`ctem._kernels.ejecta_deposit`), where
``c(l) = (1/N) sum_j max(0, 1 - (l - l_c)/(L_j - l_c))`` is the fraction of the azimuth
the rays cover at ``l`` (floored at ``1/N``), so the rays carry the volume the continuous
profile puts in that annulus instead of discarding the gaps between them.

Which pixels land is decided with a cheap azimuth estimate (:func:`azimuth_estimate`)
wherever it is decisive and with ``atan2`` elsewhere (:func:`in_ray`): the answer is
exactly the v1.1 test's. Runs of a row are classified branch-free (:func:`classify_run`,
:func:`decide_run`); the ends of a ray's interval on a row are found from one landing
pixel (:func:`landing_end`).

No C-library call: ``atan2``, ``sin``, ``cos`` are :mod:`ctem._kernels.fastmath_trig`'s
(fdlibm's algorithms in plain arithmetic, within 1-2 ulp of the library), so the same
bits on every CPU.
"""

import numpy as np

from ctem._kernels.fastmath_trig import arctan2, cos, sin
from ctem._numba import jit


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


#: Bound on ``|azimuth_estimate - (arctan2 + pi)|`` that the ray test relies on [rad] (4x the error).
AZIMUTH_TOLERANCE = 1e-6


@jit(inline="always")
def atan_poly(t2):
    """``P(t^2)`` of :data:`ATAN_COEFFS` (``atan(t) ~ t P(t^2)``), by Estrin's scheme.

    Three levels of products instead of Horner's six in a chain: the ray test waits on this
    polynomial at every pixel. The rounding differs from Horner's by a few 1e-16, far
    inside the estimate's tolerance (:data:`AZIMUTH_TOLERANCE`), which is all it is used for.
    """
    c0, c1, c2, c3, c4, c5, c6 = ATAN_COEFFS
    t4 = t2 * t2
    t8 = t4 * t4
    return ((c0 + c1 * t2) + (c2 + c3 * t2) * t4) + ((c4 + c5 * t2) + c6 * t4) * t8


@jit(inline="always")
def azimuth_estimate(dy, dx):
    """``arctan2(dy, dx) + pi`` to within :data:`AZIMUTH_TOLERANCE` [rad]; -1 at the origin.

    Octant reduction and :func:`atan_poly`: one division and a few multiplications
    instead of the library ``atan2``; no branch (selects).
    """
    ax = abs(dx)
    ay = abs(dy)
    big = max(ax, ay)
    t = min(ax, ay) / (big if big > 0.0 else 1.0)
    angle = t * atan_poly(t * t)
    angle = 0.5 * np.pi - angle if ay > ax else angle
    angle = np.pi - angle if dx < 0.0 else angle
    angle = -angle if dy < 0.0 else angle
    return angle + np.pi if big > 0.0 else -1.0


#: Codes of :func:`ray_estimate`: the pixel is outside the ray, inside it, or the estimate cannot tell.
_EST_OUT, _EST_IN, _EST_UNDECIDED = 0, 1, 2


@jit(inline="always")
def estimate_answer(phi, frac, sector_ok, l_m, cont_m, span_m, centre, sector):
    """The ray test's answer from the azimuth estimate, ``(outside, inside)``, both False where
    the estimate cannot tell; the one rule of :func:`ray_estimate` and :func:`classify_run`.

    `phi` is :func:`azimuth_estimate`, `frac` the fractional part of ``phi / sector`` and
    `sector_ok` whether the pixel lies in the sector whose ray spans ``span_m = L_j - l_c``
    [m] about the centre line at azimuth `centre` [rad].
    The estimate decides unless ``phi`` is within ``2 AZIMUTH_TOLERANCE`` of a sector edge or
    ``l_m`` is so close to the ray's edge that the estimate's error could change the answer.
    A decided answer is the exact formula's: the estimate is within ``AZIMUTH_TOLERANCE / 4``
    of ``arctan2 + pi`` and the margins allow ``2 AZIMUTH_TOLERANCE``, so the few 1e-16 by
    which multiplying by a reciprocal differs from dividing cannot change it. No branch;
    inlined, the reciprocal leaves the caller's loop.
    """
    inv_half_sector = 2.0 / sector
    decided = sector_ok & (min(frac, 1.0 - frac) * sector > 2.0 * AZIMUTH_TOLERANCE)
    rounding_m = 1e-12 * (abs(cont_m) + abs(span_m))
    beyond = l_m > cont_m + span_m + rounding_m  # beyond the ray's reach, whatever u
    u = abs(phi - centre) * inv_half_sector
    limit_m = cont_m + span_m * (1.0 - u)
    margin_m = abs(span_m) * (2.0 * AZIMUTH_TOLERANCE * inv_half_sector) + rounding_m
    outside = beyond | (l_m > limit_m + margin_m)
    inside = (~beyond) & (l_m < limit_m - margin_m)
    return decided & outside, decided & inside


@jit(inline="always")
def ray_estimate(dy, dx, l_m, cont_m, ray_reach_m, sector):
    """:func:`in_ray` from the azimuth estimate alone (:func:`estimate_answer` in the pixel's
    own sector): :data:`_EST_OUT`, :data:`_EST_IN` or :data:`_EST_UNDECIDED` (also at the
    origin). No branch: every step is a select, so that the pixels of a row overlap in the
    processor; inlined, the reciprocals leave the caller's loop.
    """
    num_rays = ray_reach_m.shape[0]
    inv_sector = 1.0 / sector
    phi = azimuth_estimate(dy, dx)
    q = phi * inv_sector
    j = np.int64(q) if q > 0.0 else np.int64(0)
    jc = min(j, num_rays - 1)
    outside, inside = estimate_answer(phi, q - np.float64(j), (phi >= 0.0) & (j < num_rays), l_m, cont_m,
                                      ray_reach_m[jc] - cont_m, (np.float64(jc) + 0.5) * sector, sector)
    return _EST_OUT if outside else (_EST_IN if inside else _EST_UNDECIDED)


@jit(inline="always")
def in_ray(dy, dx, l_m, cont_m, ray_reach_m, sector):
    """Whether a pixel at ``l_m > l_c`` lies inside its sector's ray (v1.1 ``ejecta_emplace``).

    The sector is ``j = int(phi / sector)`` of the azimuth ``phi = arctan2(dy, dx) + pi``;
    the pixel is outside when ``l_m > l_c + (L_j - l_c)(1 - u)``, ``u`` its angular
    distance from the sector's centre line in half-sectors. The answer is exactly that of
    this formula with ``arctan2``: the azimuth is first estimated (:func:`ray_estimate`),
    and the formula with ``arctan2`` (:func:`in_ray_exact`) is evaluated only for the few
    pixels within ``2 AZIMUTH_TOLERANCE`` of a sector edge or so close to the ray's edge
    that the estimate's error could change the answer.
    """
    code = ray_estimate(dy, dx, l_m, cont_m, ray_reach_m, sector)
    if code != _EST_UNDECIDED:
        return code == _EST_IN
    return in_ray_exact(dy, dx, l_m, cont_m, ray_reach_m, sector)


@jit
def in_ray_exact(dy, dx, l_m, cont_m, ray_reach_m, sector):
    """:func:`in_ray`'s formula with ``arctan2`` (the v1.1 rule itself)."""
    num_rays = ray_reach_m.shape[0]
    phi = arctan2(dy, dx) + np.pi
    j = min(int(phi / sector), num_rays - 1)
    u = abs(phi - (j + 0.5) * sector) / (0.5 * sector)
    return not l_m > cont_m + (ray_reach_m[j] - cont_m) * (1.0 - u)


@jit(inline="always")
def lands(l, dy, col_fr, dy2, pixel_size_m, cont_m, ray_reach_m, sector):
    """Whether the ray-zone pixel at row offset ``l`` receives ejecta: :func:`in_ray` at its ``dx``, ``l``."""
    dx = np.float64(l) - col_fr
    return in_ray(dy, dx, np.sqrt(dx * dx + dy2) * pixel_size_m, cont_m, ray_reach_m, sector)


@jit
def landing_end(off_end, on_end, guess, dy, col_fr, dy2, pixel_size_m, cont_m, ray_reach_m, sector):
    """The landing offset next to the edge between ``off_end`` (does not land, or lies just outside
    the segment) and ``on_end`` (lands), in a segment whose landing offsets form an interval.

    ``off_end < on_end`` finds the interval's first offset, ``off_end > on_end`` its last.
    Gallops from ``guess`` (the previous row's end, if strictly between), then bisects.
    """
    d = 1 if on_end > off_end else -1
    if min(off_end, on_end) < guess < max(off_end, on_end):
        step = 1
        if lands(guess, dy, col_fr, dy2, pixel_size_m, cont_m, ray_reach_m, sector):
            on_end = guess  # gallop toward the off end
            while (on_end - d * step - off_end) * d > 0:
                p = on_end - d * step
                if lands(p, dy, col_fr, dy2, pixel_size_m, cont_m, ray_reach_m, sector):
                    on_end = p
                    step *= 2
                else:
                    off_end = p
                    break
        else:
            off_end = guess  # gallop toward the on end
            while (on_end - off_end - d * step) * d > 0:
                p = off_end + d * step
                if lands(p, dy, col_fr, dy2, pixel_size_m, cont_m, ray_reach_m, sector):
                    on_end = p
                    break
                off_end = p
                step *= 2
    while abs(on_end - off_end) > 1:
        mid = (off_end + on_end) >> 1
        if lands(mid, dy, col_fr, dy2, pixel_size_m, cont_m, ray_reach_m, sector):
            on_end = mid
        else:
            off_end = mid
    return on_end


@jit
def sector_edges(num_rays):
    """``cot`` of the sector edges ``a_j = -pi + j 2 pi / N``, ``j = 0..N`` (``np.inf`` where ``sin a_j = 0``).

    Only the row partition of :func:`ctem._kernels.ejecta.ejecta_window` uses them, so their rounding does not
    matter (a pixel on the wrong side of an edge is undecided and tested exactly).
    """
    cot = np.empty(num_rays + 1)
    for j in range(num_rays + 1):
        a = -np.pi + j * (2.0 * np.pi / num_rays)
        s = sin(a)
        cot[j] = cos(a) / s if (2 * j != num_rays and j != 0 and j != num_rays) else np.inf
    return cot


#: Codes of :func:`classify_run`: no ejecta, continuous blanket, inside a ray, ray test undecided.
_NONE, _CONTINUOUS, _RAY, _UNDECIDED = 0, 1, 2, 3


@jit
def classify_run(lm_run, code_run, count, col_first, col_fr, dy, pixel_size_m, r2_in, r2_max, cont_m,
                  ray_limit_m, sector_index, span_m, sector):
    """Distance ``l`` [m] and landing code of the row's pixels ``col_first + t``, ``0 <= t < count``.

    Written to ``lm_run[t]`` and ``code_run[t]``. Codes
    (:data:`_CONTINUOUS` ...): 0 no ejecta, 1 continuous blanket (``R <= l <= l_c``),
    2 inside the ray of sector ``sector_index`` (span ``span_m = L_j - l_c``), 3 a ray
    pixel that this pass does not decide: its azimuth estimate is within
    ``2 AZIMUTH_TOLERANCE`` of a sector edge, or in another sector than ``sector_index``
    (``-1``: every ray pixel), or too close to the ray's edge; :func:`decide_run` decides
    it. Returns the number of undecided pixels.
    The arithmetic is the scalar path's (``dx = col - frac``, ``r^2 = dx^2 + dy^2``,
    ``l = sqrt(r^2) * pixel``, :func:`azimuth_estimate` and :func:`estimate_answer`, whose
    decided answers are those of ``arctan2``), written with selects and with one span per
    call so that the loop vectorises.
    """
    inv_sector = 1.0 / sector
    dy2 = dy * dy
    centre = (sector_index + 0.5) * sector
    num_undecided = 0
    for t in range(count):
        dx = np.float64(col_first + t) - col_fr
        r2 = dx * dx + dy2
        lm = np.sqrt(r2) * pixel_size_m
        phi = azimuth_estimate(dy, dx)
        q = phi * inv_sector
        jq = np.int64(q)
        outside, inside = estimate_answer(phi, q - np.float64(jq), jq == sector_index, lm, cont_m, span_m, centre,
                                          sector)
        ray = _RAY if inside else (_NONE if outside else _UNDECIDED)
        zone = _CONTINUOUS if lm <= cont_m else (_NONE if lm > ray_limit_m else ray)
        code = zone if ((r2 >= r2_in) & (r2 <= r2_max)) else _NONE
        code_run[t] = code
        lm_run[t] = lm
        num_undecided += code == _UNDECIDED
    return num_undecided


@jit
def decide_run(lm_run, code_run, count, col_first, col_fr, dy, cont_m, ray_reach_m, sector):
    """Replace the undecided codes of a classified run by the exact v1.1 test (:func:`in_ray`)."""
    for t in range(count):
        if code_run[t] == _UNDECIDED:
            dx = np.float64(col_first + t) - col_fr
            code_run[t] = _RAY if in_ray(dy, dx, lm_run[t], cont_m, ray_reach_m, sector) else _NONE


@jit
def collect_run(lm_run, code_run, count, jc, n, cols_c, lm_c, num_c, cols_r, lm_r, num_r):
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
def ray_span_table(ray_reach_m, cont_m, table):
    """Sorted spans and suffix sums for :func:`run_coverage`; returns the number of rays of positive span.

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
def run_coverage(lm, cover, count, cont_m, table, num_spans, num_rays):
    """``cover[t]`` = :func:`ray_coverage` at ``lm[t]`` [m] for distances that are monotone in ``t``
    (a run of pixels on one side of the centre).

    With ``d = l - l_c`` the rays of span ``s > d`` give ``sum (1 - d/s) = K - d S`` (``K`` of
    them, ``S`` the sum of their ``1/s``, from :func:`ray_span_table`); along a monotone run
    ``K`` and ``S`` change only where ``d`` crosses a span, found by bisection, so each
    sub-run is one vectorised loop of ``(K - d S) / N`` (the same value to rounding; a ray
    with ``d`` equal to its span, whose term is 0, may be counted either way). Half the
    cost of :func:`ctem._kernels.ejecta_deposit.ray_cover_bins`'s sum over every ray, which the pixel lists keep (their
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
