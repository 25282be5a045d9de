"""Slow, obviously correct twins of ctem._kernels.tally and of the tally's p-score.

``measure_craters`` and ``erase_craters`` have the kernels' names and arguments.
``p_scores`` restates the paper's Eqs. 15-16 (Minton et al. 2015, Section 2.4) and
interfaces.md piecewise, directly from the printed cases, to check
:func:`ctem.tally.tally`'s p_d, p_sigma and p columns.
"""

import numpy as np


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
