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
"""

import numpy as np

from ctem._kernels.stamp import WIN_COL0, WIN_HEIGHT, WIN_N, WIN_ROW0, WIN_WIDTH, offset_range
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


@jit
def _coverage_tables(ray_reach_m, continuous_m):
    """Ray spans ``L_j - l_c`` sorted increasingly, and the suffix sums of their inverses.

    With ``x = l - l_c`` and ``m`` the number of spans ``<= x``, the sum of
    :func:`ray_coverage` is ``(N - m) - x * suffix[m]`` (the rays that still reach ``l``
    contribute ``1 - x / span`` each); O(N) per crater instead of per pixel.
    """
    num_rays = ray_reach_m.shape[0]
    spans = np.sort(ray_reach_m - continuous_m)
    suffix = np.zeros(num_rays + 1)
    for k in range(num_rays - 1, -1, -1):
        suffix[k] = suffix[k + 1] + (1.0 / spans[k] if spans[k] > 0.0 else 0.0)
    return spans, suffix


@jit
def _coverage(spans, suffix, x_m):
    """:func:`ray_coverage` at ``x_m = l - l_c > 0`` from :func:`_coverage_tables` (same value to rounding)."""
    num_rays = spans.shape[0]
    m = 0
    for k in range(num_rays):
        m += spans[k] <= x_m
    total = (num_rays - m) - x_m * suffix[m]
    return max(total / num_rays, 1.0 / num_rays)


#: Windows of more pixels than this take the ray coverage from sorted spans.
COVERAGE_TABLE_MIN_PIXELS = 400

#: Odd polynomial ``atan(t) ~ t P(t^2)`` on ``[0, 1]``, coefficients of ``t^1, t^3, ..., t^13``
#: (iteratively reweighted least squares on Chebyshev nodes; max error 2.5e-7 rad, measured
#: on 2e6 points; ``tests/ctem/test_kernel_paths.py`` checks the bound).
ATAN_COEFFS = (0.9999961121546526, -0.3331736893331785, 0.1980781938407707, -0.13233348447941326,
               0.07962370126088845, -0.03360419850805701, 0.006811775824313563)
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
    p = ATAN_COEFFS[6]
    p = p * t2 + ATAN_COEFFS[5]
    p = p * t2 + ATAN_COEFFS[4]
    p = p * t2 + ATAN_COEFFS[3]
    p = p * t2 + ATAN_COEFFS[2]
    p = p * t2 + ATAN_COEFFS[1]
    p = p * t2 + ATAN_COEFFS[0]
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
    this formula with ``np.arctan2``: the azimuth is first estimated
    (:func:`_azimuth_estimate`), and the formula with ``np.arctan2`` is evaluated only for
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
    phi = np.arctan2(dy, dx) + np.pi
    j = min(int(phi / sector), num_rays - 1)
    u = abs(phi - (j + 0.5) * sector) / half_sector
    return not l_m > cont_m + (ray_reach_m[j] - cont_m) * (1.0 - u)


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
        Dimensionless profile (module docstring).
    ray_reach_m : ndarray (N,) float64
        Reach of each ray [m], in ``[l_c, l_max]``.

    Returns
    -------
    num_updates : int
        Pixels that received ejecta.

    Notes
    -----
    Each row visits only the columns of the disk of radius ``l_max`` (plus one pixel),
    with the wrapped window column stepped without a modulo. A pixel farther than
    ``l_c + max(L_j - l_c)`` lies outside every ray and is skipped before its azimuth is
    computed; the ray test estimates the azimuth and calls ``np.arctan2`` only where the
    estimate could change the answer (:func:`_in_ray`); the ray coverage comes from
    sorted spans (:func:`_coverage_tables`); the thickness is evaluated only where ejecta
    land.
    """
    n = spec[WIN_N]
    row0 = spec[WIN_ROW0]
    col0 = spec[WIN_COL0]
    height = spec[WIN_HEIGHT]
    width = spec[WIN_WIDTH]
    window[:height, :width] = 0.0
    rt_m = params[EJ_TRANSIENT_RADIUS_M]
    scale_m = params[EJ_THICKNESS_SCALE_M]
    inner_m = params[EJ_INNER_RADIUS_M]
    cont_m = params[EJ_CONTINUOUS_RADIUS_M]
    max_m = params[EJ_MAX_RADIUS_M]
    num_rays = ray_reach_m.shape[0]
    sector = 2.0 * np.pi / num_rays
    log_rt = np.log(rt_m)
    # sorted spans pay off from a few hundred pixels; below, the plain sum over the rays
    use_tables = height * width > COVERAGE_TABLE_MIN_PIXELS
    if use_tables:
        spans, suffix = _coverage_tables(ray_reach_m, cont_m)
    else:
        spans, suffix = ray_reach_m, ray_reach_m
    max_span_m = 0.0
    for j in range(num_rays):
        max_span_m = max(max_span_m, ray_reach_m[j] - cont_m)
    ray_limit_m = cont_m + max_span_m  # beyond: outside every ray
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
    num_updates = 0
    for k in range(a_lo, a_hi + 1):
        dy = k - row_fr
        dy2 = dy * dy
        if dy2 > r2_max:
            continue
        i = (row_f + k - row0) % n
        half_px = np.sqrt(r2_max - dy2)
        l_lo = max(b_lo, int(np.floor(col_fr - half_px)) - 1)
        l_hi = min(b_hi, int(np.ceil(col_fr + half_px)) + 1)
        jc = (col_f + l_lo - col0) % n
        for l in range(l_lo, l_hi + 1):
            dx = l - col_fr
            r2 = dx * dx + dy2
            if r2 >= r2_in and r2 <= r2_max:
                l_m = np.sqrt(r2) * pixel_size_m
                land = True
                coverage = 1.0
                if l_m > cont_m:
                    if l_m > ray_limit_m:
                        land = False
                    elif not _in_ray(dy, dx, l_m, cont_m, ray_reach_m, sector):
                        land = False
                    elif use_tables:
                        coverage = _coverage(spans, suffix, l_m - cont_m)
                    else:
                        coverage = ray_coverage(ray_reach_m, cont_m, l_m)
                if land:
                    thick_m = scale_m * profile_thickness(profile, np.log(l_m) - log_rt)
                    window[i, jc] += thick_m / coverage
                    num_updates += 1
            jc += 1
            if jc == n:
                jc = 0
    return num_updates


@jit
def add_window(elevation_m, ejecta_thickness_m, spec, window):
    """Add ``window`` [m] to ``elevation_m`` and ``ejecta_thickness_m`` in place."""
    n = spec[WIN_N]
    row0 = spec[WIN_ROW0]
    col0 = spec[WIN_COL0]
    width = spec[WIN_WIDTH]
    split = min(width, n - col0)  # window columns [0, split) then [split, width) wrap to column 0
    for i in range(spec[WIN_HEIGHT]):
        row = (row0 + i) % n
        for j in range(width):
            v = window[i, j]
            if v != 0.0:
                col = col0 + j if j < split else col0 + j - n
                elevation_m[row, col] += v
                ejecta_thickness_m[row, col] += v
