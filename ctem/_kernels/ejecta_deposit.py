"""Ejecta thickness profile and its deposition on the pixels of a window row.

Thickness profile. ``profile[0]`` is ``ln(l_0 / R_t)`` of the first bin centre,
``profile[1]`` the bin width in ``ln(l / R_t)``, ``profile[2:]`` the dimensionless
thickness ``T_hat`` at the bin centres (:func:`ctem.ejecta.ejecta_table`). At landing
distance ``l`` the continuous-blanket thickness is ``scale_m * T_hat(ln(l / R_t))``
(``scale_m``, ``R_t``: the crater's ejecta parameters, :mod:`ctem._kernels.ejecta`),
interpolated linearly between bin centres, 0 outside ``[R, l_max]``; inside a ray it is
divided by the ray coverage ``c(l)`` (:mod:`ctem._kernels.ejecta_rays`).

Deposition is vectorised: bin positions with :func:`ctem._kernels.fastmath.log_pos` (a
few ulp from ``np.log``, the same on every CPU), then a branch-free, unsigned-index
interpolation (:func:`profile_at`); contiguous runs (:func:`add_interval`) take the
coverage from the spans sorted once per crater (:func:`ctem._kernels.ejecta_rays.run_coverage`),
pixel lists (:func:`deposit_rays`) sum it ray by ray.
"""

import numpy as np

from ctem._kernels.ejecta_rays import run_coverage
from ctem._kernels.fastmath import log_pos
from ctem._numba import jit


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
def bin_position(lm, log_rt, profile):
    """Position ``t`` of ``ln(l / R_t)`` among the profile's bin centres, clamped to ``[0, bins - 1]``.

    The log is :func:`ctem._kernels.fastmath.log_pos` (a few ulp from ``np.log``); ``l = 0``
    (only when ``R = 0``) gives -744, and so, as ``-inf`` would, ``t = 0``.
    """
    last = np.float64(profile.shape[0] - 3)
    t = (log_pos(lm) - log_rt - profile[0]) / profile[1]
    t = 0.0 if t < 0.0 else t
    return last if t > last else t


@jit
def profile_at(profile, t):
    """:func:`profile_thickness` at the clamped position ``t`` of :func:`bin_position`.

    The same value: ``t = 0`` gives ``1 * T_0 + 0 * T_1``, ``t = bins - 1`` gives
    ``0 * T_{n-2} + 1 * T_{n-1}``, in between the same formula (needs two bins or more).
    """
    i = np.uint64(t)
    top = np.uint64(profile.shape[0] - 4)
    i = top if i > top else i
    w = t - np.float64(i)
    return (1.0 - w) * profile[i + np.uint64(2)] + w * profile[i + np.uint64(3)]


@jit
def deposit_continuous(window_row, cols, lm, count, scale_m, log_rt, profile):
    """Add the continuous-blanket thickness [m] at distances ``lm`` [m] into ``window_row[cols]``.

    Two loops: bin positions (vectorised, in place of ``lm``), then the profile look-up
    and the additions in order (columns may repeat when the blanket wraps).
    """
    for t in range(count):
        lm[t] = bin_position(lm[t], log_rt, profile)
    for t in range(count):
        window_row[np.uint64(cols[t])] += scale_m * profile_at(profile, lm[t])


@jit(inline="always")
def ray_cover_bins(lm, cover, count, cont_m, inv_spans, num_spans, num_rays, log_rt, profile):
    """``cover[t]`` = :func:`~ctem._kernels.ejecta_rays.ray_coverage` at the distance ``lm[t]`` [m], then ``lm[t]`` = its bin
    position (:func:`bin_position`), ``0 <= t < count``.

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
        lm[t] = bin_position(lm[t], log_rt, profile)


@jit
def deposit_rays(window_row, cols, lm, cover, count, scale_m, log_rt, profile, cont_m, inv_spans, num_spans,
                  num_rays):
    """Add the ray thickness ``T(l) / c(l)`` [m] at distances ``lm`` [m] into ``window_row[cols]``.

    ``c(l)`` is :func:`~ctem._kernels.ejecta_rays.ray_coverage`, summed ray by ray over all the pixels
    (``inv_spans``: ``1 / (L_j - l_c)`` of the rays of positive span) so that the loops
    vectorise; the same value to rounding.
    """
    ray_cover_bins(lm, cover, count, cont_m, inv_spans, num_spans, num_rays, log_rt, profile)
    for t in range(count):
        window_row[np.uint64(cols[t])] += scale_m * profile_at(profile, lm[t]) / cover[t]


@jit
def add_interval(window_row, jc, n, l_first, count, col_fr, dy2, pixel_size_m, scale_m, log_rt, profile, lm_buf,
                  cover, cont_m, ray_table, num_spans, num_rays, ray):
    """Add the thickness [m] of the pixels ``l_first .. l_first + count - 1`` of a row into
    ``window_row`` from column ``jc`` on (wrapping at ``n``): continuous (coverage 1) or, with
    ``ray``, ``T(l) / c(l)``; the arithmetic of :func:`deposit_continuous` and
    :func:`deposit_rays`, on contiguous pixels (no lists), the coverage by
    :func:`~ctem._kernels.ejecta_rays.run_coverage` (the pixels lie on one side of the centre). ``lm_buf``,
    ``cover``: scratch; ``ray_table``: :func:`~ctem._kernels.ejecta_rays.ray_span_table`.
    """
    done = 0
    while done < count:
        chunk = min(count - done, n - jc)
        l0 = l_first + done
        for t in range(chunk):
            dx = np.float64(l0 + t) - col_fr
            lm_buf[t] = np.sqrt(dx * dx + dy2) * pixel_size_m
        if ray:
            run_coverage(lm_buf, cover, chunk, cont_m, ray_table, num_spans, num_rays)
        for t in range(chunk):
            lm_buf[t] = bin_position(lm_buf[t], log_rt, profile)
        row = window_row[jc:jc + chunk]
        if ray:
            for t in range(chunk):
                row[t] += scale_m * profile_at(profile, lm_buf[t]) / cover[t]
        else:
            for t in range(chunk):
                row[t] += scale_m * profile_at(profile, lm_buf[t])
        done += chunk
        jc = 0
