"""Slow, obviously correct twins of ctem._kernels.tally and of the tally's p-score.

``measure_craters``, ``erase_craters`` and the incremental tally's ``crater_window``,
``mark_window``, ``stale_craters``, ``measure_listed`` and ``erase_listed`` have the
kernels' names and arguments; they work on whole-grid masks.
``p_scores`` restates the paper's Eqs. 15-16 (Minton et al. 2015, Section 2.4) and
interfaces.md piecewise, directly from the printed cases, to check
:func:`ctem.tally.tally`'s p_d, p_sigma and p columns.
"""

import numpy as np

from tests.reference.tags import footprint_radius_m


def measure_craters(tag_id, tag_is_rim, tag_baseline_m, tag_original_depth_m, elevation_m,
                    bowl_fraction, min_pixels, sigma_ddof, measures, counts):
    """Same contract as the kernel: fill `measures` (num_ids, 5) and `counts` (num_ids, 3)."""
    measures[:] = np.nan
    counts[:] = 0
    height_m = elevation_m[:, :, None] - tag_baseline_m.astype(np.float64)
    for cid in range(1, measures.shape[0]):
        mine = tag_id == cid
        rim = mine & (tag_is_rim == 1)
        bowl = mine & (tag_is_rim == 0)
        n_rim, n_bowl = int(rim.sum()), int(bowl.sum())
        counts[cid, :2] = n_rim, n_bowl
        if n_rim + n_bowl <= min_pixels:
            counts[cid, 2] = 1
            continue
        if n_rim == 0 or n_bowl < 2 or n_bowl <= sigma_ddof:
            counts[cid, 2] = 2
            continue
        rim_mean_m = height_m[rim].mean()
        now_m = rim_mean_m - height_m[bowl]
        then_m = tag_original_depth_m[bowl].astype(np.float64)
        sigma_m = np.std(now_m - then_m, ddof=sigma_ddof)
        n_sel = max(1, int(np.ceil(bowl_fraction * n_bowl)))
        cutoff_m = np.sort(then_m)[::-1][n_sel - 1]
        deepest = then_m >= cutoff_m  # the n_sel deepest and any tied with the last
        current_m, original_m = now_m[deepest].mean(), then_m[deepest].mean()
        if not original_m > 0:
            counts[cid, 2] = 3
            continue
        if current_m <= 0:
            r_sigma = np.inf
        elif sigma_m == 0:
            r_sigma = -np.inf
        else:
            r_sigma = np.log10(sigma_m / current_m)
        measures[cid] = current_m / original_m, r_sigma, sigma_m, current_m, original_m


def erase_craters(tag_id, tag_is_rim, tag_baseline_m, tag_original_depth_m, erase):
    """Same contract as the kernel."""
    gone = (tag_id != 0) & (erase[tag_id] != 0)
    for arr in (tag_id, tag_is_rim, tag_baseline_m, tag_original_depth_m):
        arr[gone] = 0
    return int(gone.sum())


def p_scores(r_d, r_sigma, *, threshold=0.5):
    """(p_d, p_sigma, p, countable) from the paper's printed cases (Eqs. 15-16), elementwise.

    The middle range of Eq. 16 uses the continuous breakpoints -0.93 and -0.073
    (interfaces.md). Not-measured (NaN) craters get p = 0 and are not countable.
    """
    p_d, p_s = [], []
    for rd, rs in zip(np.atleast_1d(r_d), np.atleast_1d(r_sigma)):
        if np.isnan(rd) or np.isnan(rs):
            p_d.append(0.0)
            p_s.append(0.0)
            continue
        if rd <= 0.082:
            p_d.append(0.0)
        elif rd >= 0.92:
            p_d.append(1.0)
        else:
            p_d.append(min(1.0, max(0.0, -0.024 + 0.209 * rd + 0.993 * rd**2)))
        if rs <= -0.93:
            p_s.append(1.0)
        elif rs >= -0.073:
            p_s.append(0.0)
        else:
            p_s.append(min(1.0, max(0.0, -0.0856 - 1.167 * rs)))
    p_d, p_s = np.array(p_d), np.array(p_s)
    p = np.minimum(p_d, p_s)
    return p_d, p_s, p, p >= threshold


def crater_window(x_m, y_m, diameter_m, pixel_size_m, n):
    """The window the tagging visits: along each axis, with centre ``c`` and reach ``r`` in
    pixels, the indices ``floor(c - r)`` to ``floor(c + r) + 1`` wrapped, or the whole axis
    if that is ``n`` indices or more. Returns ``(row_start, num_rows, col_start, num_cols)``."""
    reach_px = footprint_radius_m(diameter_m, pixel_size_m) / pixel_size_m
    out = []
    for c in (y_m / pixel_size_m, x_m / pixel_size_m):
        first, last = int(np.floor(c - reach_px)), int(np.floor(c + reach_px)) + 1
        out += [0, n] if last - first + 1 >= n else [first, last - first + 1]
    return tuple(out)


def _axis_mask(start, count, n):
    """Boolean mask of the grid indices ``(start + i) mod n``, ``i < count``."""
    mask = np.zeros(n, dtype=bool)
    mask[(start + np.arange(min(count, n))) % n] = True
    return mask


def _tile_mask(row0, num_rows, col0, num_cols, n, tile_px):
    """(T, T) mask of the tiles holding at least one pixel of the wrapped window."""
    pixels = np.outer(_axis_mask(row0, num_rows, n), _axis_mask(col0, num_cols, n))
    num_tiles = -(-n // tile_px)
    padded = np.zeros((num_tiles * tile_px, num_tiles * tile_px), dtype=bool)
    padded[:n, :n] = pixels
    return padded.reshape(num_tiles, tile_px, num_tiles, tile_px).any(axis=(1, 3))


def mark_window(dirty_tiles, tile_px, row0, num_rows, col0, num_cols, n):
    """Same contract as the kernel."""
    dirty_tiles[_tile_mask(row0, num_rows, col0, num_cols, n, tile_px)] = 1


def stale_craters(crater_x_m, crater_y_m, crater_diameter_m, erased, pixel_size_m, n, dirty_tiles,
                  tile_px, stale):
    """Same contract as the kernel."""
    stale[:] = 0
    for cid in range(1, stale.shape[0]):
        if crater_diameter_m[cid] > 0 and not erased[cid]:
            window = crater_window(crater_x_m[cid], crater_y_m[cid], crater_diameter_m[cid], pixel_size_m, n)
            stale[cid] = (dirty_tiles[_tile_mask(*window, n, tile_px)] != 0).any()
    return int(stale.sum())


def measure_listed(ids, crater_x_m, crater_y_m, crater_diameter_m, pixel_size_m, tag_id, tag_is_rim,
                   tag_baseline_m, tag_original_depth_m, elevation_m, bowl_fraction, min_pixels,
                   sigma_ddof, measures, counts):
    """Same contract as the kernel: measure every crater, keep the rows of `ids`."""
    all_m, all_c = np.empty_like(measures), np.empty_like(counts)
    measure_craters(tag_id, tag_is_rim, tag_baseline_m, tag_original_depth_m, elevation_m,
                    bowl_fraction, min_pixels, sigma_ddof, all_m, all_c)
    measures[ids], counts[ids] = all_m[ids], all_c[ids]


def erase_listed(ids, crater_x_m, crater_y_m, crater_diameter_m, pixel_size_m, tag_id, tag_is_rim,
                 tag_baseline_m, tag_original_depth_m):
    """Same contract as the kernel."""
    flag = np.zeros(crater_diameter_m.shape[0], dtype=np.uint8)
    flag[ids] = 1
    return erase_craters(tag_id, tag_is_rim, tag_baseline_m, tag_original_depth_m, flag)
