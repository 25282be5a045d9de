"""The pixel runs of the crater form (:func:`ctem._kernels.stamp.form_crater`).

A row of the crater's reach disk is cut into runs of one kind (interior, rim-blending
annulus, exterior; :func:`ctem._kernels.stamp.row_run`), each a contiguous piece of a grid
row. Each kind has a branch-free loop over unsigned column indices that vectorises
(:func:`bowl_run`, :func:`blend_run`, :func:`rim_run`, then :func:`raise_tags` for the
tag baselines); rows too short for runs test each pixel (:func:`mixed_run`) with the same
formulas, so the two paths agree bit for bit. Formulas: ctem-as-coded 2.3, v1.1
``crater_form_interior`` / ``crater_form_exterior``; the powers are
:func:`ctem._kernels.fastmath.pow_pos` (no C-library call: the same bits on every CPU).
Lengths in pixels (``r2``: squared distance [px^2]), elevations [m].
"""

import numpy as np

from ctem._kernels import fastmath
from ctem._numba import jit

#: Rows of the reach disk at least this wide are cut into runs by kind (vectorised loops).
ROW_RUNS_MIN_WIDTH = 16

#: Smallest blending weight passed to the power (``w = 0`` exactly at the blend radius): ``tiny^p = 0``.
_TINY = 1e-300


@jit(inline="always")
def interior_height_m(r2_ratio, depth_m, rim_height_m, floor_m):
    """Crater interior relative to the pre-impact plane [m] (ctem-as-coded 2.3, v1.1).

    Parabolic bowl ``-(d - h) + d (r/R)^2`` (rim crest ``h`` above the plane at ``r = R``,
    vertex ``d - h`` below it), clipped from below at the flat floor ``floor_m``;
    ``r2_ratio = (r/R)^2``.
    """
    return max(-(depth_m - rim_height_m) + depth_m * r2_ratio, floor_m)


@jit(inline="always")
def _bowl_value(l, col_fr, dy2, inv_r2_crater, plane_row_m, plane_step_m, dcol0, depth_m, rim_height_m, floor_m):
    """New elevation of the interior pixel at offset `l` of a row [m]: plane plus :func:`interior_height_m`."""
    dx = l - col_fr
    return (plane_row_m + (l - dcol0) * plane_step_m) + interior_height_m((dx * dx + dy2) * inv_r2_crater, depth_m,
                                                                          rim_height_m, floor_m)


@jit(inline="always")
def _uplift_value(r2, r2_crater, rim_height_m, half_drop):
    """Exterior rim uplift ``h (R^2/r^2)^(rimdrop/2)`` [m] at ``r^2 = r2`` [px^2], as plain arithmetic
    (:func:`ctem._kernels.fastmath.pow_pos`, for the vectorised runs)."""
    return rim_height_m * fastmath.pow_pos(r2_crater / r2, half_drop)


@jit(inline="always")
def _blend_weight(r2, blend_px, blend_width_px):
    """Rim-blending weight ``(blend R - r)/((blend - 1) R)`` at ``r^2 = r2`` [px^2], at least :data:`_TINY`."""
    return max((blend_px - np.sqrt(r2)) / blend_width_px, _TINY)


@jit(inline="always")
def _blended_m(z_old, l, plane_row_m, plane_step_m, dcol0, weight):
    """Old terrain pulled toward the plane by ``weight`` (the blending weight to the power ``p``) [m]."""
    return z_old + ((plane_row_m + (l - dcol0) * plane_step_m) - z_old) * weight


@jit
def bowl_run(erow, jrow, c0, m, l0, col_fr, dy2, inv_r2_crater, plane_row_m, plane_step_m, dcol0, depth_m,
              rim_height_m, floor_m):
    """Interior of one contiguous run: ``m`` grid columns from ``c0`` (offsets from ``l0``).

    Branch-free, unsigned column indices: the loop vectorises.
    """
    for t in range(m):
        j = np.uint64(c0 + t)
        z_new = _bowl_value(l0 + t, col_fr, dy2, inv_r2_crater, plane_row_m, plane_step_m, dcol0, depth_m,
                            rim_height_m, floor_m)
        jrow[j] = max(jrow[j] + z_new - erow[j], 0.0)
        erow[j] = z_new


@jit
def rim_run(erow, uplift_m, c0, m, l0, col_fr, dy2, r2_crater, rim_height_m, half_drop):
    """Exterior of one contiguous run (``m`` grid columns from ``c0``, offsets from ``l0``): add
    the rim uplift, also written to ``uplift_m[:m]``. Branch-free: the loop vectorises."""
    for t in range(m):
        j = np.uint64(c0 + t)
        dx = (l0 + t) - col_fr
        up = _uplift_value(dx * dx + dy2, r2_crater, rim_height_m, half_drop)
        erow[j] += up
        uplift_m[t] = up


@jit
def blend_run(erow, uplift_m, c0, m, l0, col_fr, dy2, r2_crater, rim_height_m, half_drop, plane_row_m,
               plane_step_m, dcol0, blend_px, blend_width_px, blend_exponent):
    """:func:`rim_run` in the blending annulus, the old terrain blended first (:func:`_blended_m`)."""
    for t in range(m):
        j = np.uint64(c0 + t)
        dx = (l0 + t) - col_fr
        r2 = dx * dx + dy2
        up = _uplift_value(r2, r2_crater, rim_height_m, half_drop)
        weight = fastmath.pow_pos(_blend_weight(r2, blend_px, blend_width_px), blend_exponent)
        erow[j] = _blended_m(erow[j], l0 + t, plane_row_m, plane_step_m, dcol0, weight) + up
        uplift_m[t] = up


@jit
def raise_tags(tid_row, tb_row, uplift_m, c0, m):
    """Add ``uplift_m[t]`` to the baseline of every occupied tag layer of grid column ``c0 + t``
    (adding 0.0 to the empty layers leaves their float32 baselines unchanged)."""
    num_layers = tid_row.shape[1]
    for t in range(m):
        j = np.uint64(c0 + t)
        up = uplift_m[t]
        for layer in range(num_layers):
            tb_row[j, layer] += up if tid_row[j, layer] != 0 else 0.0


@jit(inline="always")
def mixed_run(erow, jrow, tid_row, tb_row, c0, m, l0, col_fr, dy2, r2_reach, r2_crater, inv_r2_crater, r2_blend,
               rim_height_m, half_drop, plane_row_m, plane_step_m, dcol0, depth_m, floor_m, blend_px, blend_width_px,
               blend_exponent):
    """A short piece of a row, each pixel tested on its own (outside the reach, interior,
    blending or exterior); returns the pixels changed. Rows narrower than
    :data:`ROW_RUNS_MIN_WIDTH` go this way: for them the run bounds cost more than they
    save. The formulas and the powers (:func:`ctem._kernels.fastmath.pow_pos`, no C-library
    call: the same bits on every CPU) are those of the runs, so the two paths agree bit for bit."""
    num_layers = tid_row.shape[1]
    num_updates = 0
    for t in range(m):
        j = c0 + t
        l = l0 + t
        dx = l - col_fr
        r2 = dx * dx + dy2
        if r2 > r2_reach:
            continue
        num_updates += 1
        if r2 < r2_crater:
            z_new = _bowl_value(l, col_fr, dy2, inv_r2_crater, plane_row_m, plane_step_m, dcol0, depth_m,
                                rim_height_m, floor_m)
            jrow[j] = max(jrow[j] + z_new - erow[j], 0.0)
            erow[j] = z_new
        else:
            up = _uplift_value(r2, r2_crater, rim_height_m, half_drop)
            z_old = erow[j]
            if r2 < r2_blend:
                weight = fastmath.pow_pos(_blend_weight(r2, blend_px, blend_width_px), blend_exponent)
                z_old = _blended_m(z_old, l, plane_row_m, plane_step_m, dcol0, weight)
            erow[j] = z_old + up
            for layer in range(num_layers):
                tb_row[j, layer] += up if tid_row[j, layer] != 0 else 0.0
    return num_updates
