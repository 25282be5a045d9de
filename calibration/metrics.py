"""How well a countability model predicts what was counted, and how complete counts are.

Owns: the reliability diagram (fraction counted in bins of p-score, the paper's
Fig. 7), the expected calibration error, the Brier score, and completeness and
false-positive rate per diameter bin. Inputs are arrays or tables in the
``ctem.catalog`` schema; nothing here fits or matches.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, kw_only=True)
class Reliability:
    """Fraction counted in bins of predicted probability (a reliability diagram).

    Attributes
    ----------
    edges : (k + 1,) ndarray
        Bin edges in p [dimensionless].
    mean_p : (k,) ndarray
        Mean predicted p of the craters in each bin (NaN if empty).
    fraction : (k,) ndarray
        Fraction counted in each bin (NaN if empty).
    num_total : (k,) int ndarray
        Craters per bin.
    calibration_error : float
        Expected calibration error ``sum_i (n_i / N) |fraction_i - mean_p_i|``.
    brier_score : float
        ``mean((p - counted)^2)``; 0 is perfect, 0.25 is a coin toss.
    """

    edges: np.ndarray
    mean_p: np.ndarray
    fraction: np.ndarray
    num_total: np.ndarray
    calibration_error: float
    brier_score: float


def brier_score(p, counted):
    """Mean squared difference between predicted probability and outcome (Brier 1950).

    Examples
    --------
    >>> brier_score([1.0, 0.0, 0.5], [True, False, True])
    0.08333333333333333
    """
    p = np.asarray(p, float)
    c = np.asarray(counted, float)
    return float(np.mean((p - c) ** 2))


def reliability(p, counted, *, num_bins=10):
    """Reliability diagram data, calibration error and Brier score.

    Parameters
    ----------
    p : (n,) array_like
        Predicted probability of being counted (the p-score) [dimensionless].
    counted : (n,) bool array_like
    num_bins : int
        Equal-width bins on [0, 1] (the paper's Fig. 7 uses 10).

    Returns
    -------
    Reliability

    Notes
    -----
    For a perfectly calibrated model the fraction counted equals the mean p in every
    bin (the y = x line of the paper's Fig. 7), and the expected calibration error is
    zero up to binomial noise of order ``sqrt(p (1 - p) / n_i)``.

    References
    ----------
    .. [1] Brier, G. W. (1950). Verification of forecasts expressed in terms of
       probability. Monthly Weather Review, 78, 1-3.

    Examples
    --------
    >>> r = reliability([0.05, 0.95], [False, True], num_bins=2)
    >>> r.fraction.tolist(), round(r.calibration_error, 3)
    ([0.0, 1.0], 0.05)
    """
    p = np.asarray(p, float)
    c = np.asarray(counted, bool)
    edges = np.linspace(0.0, 1.0, num_bins + 1)
    idx = np.clip(np.floor(p * num_bins).astype(int), 0, num_bins - 1)
    n = np.bincount(idx, minlength=num_bins)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean_p = np.bincount(idx, weights=p, minlength=num_bins) / n
        frac = np.bincount(idx, weights=c, minlength=num_bins) / n
    ok = n > 0
    ece = float(np.sum(n[ok] / n.sum() * np.abs(frac[ok] - mean_p[ok]))) if n.sum() else math.nan
    return Reliability(edges=edges, mean_p=mean_p, fraction=frac, num_total=n,
                       calibration_error=ece, brier_score=brier_score(p, c) if len(p) else math.nan)


def diameter_bins_m(diameters_m):
    """Edges of R-plot bins ``1 km * 2^(k/2)`` covering `diameters_m` (interfaces.md).

    Examples
    --------
    >>> [round(float(e), 1) for e in diameter_bins_m([700.0, 1500.0])]
    [500.0, 707.1, 1000.0, 1414.2, 2000.0]
    """
    d = np.asarray(diameters_m, float)
    d = d[np.isfinite(d) & (d > 0)]
    if len(d) == 0:
        return np.array([])
    k_lo = math.floor(2 * math.log2(d.min() / 1000.0) + 1e-9)
    k_hi = math.floor(2 * math.log2(d.max() / 1000.0) + 1e-9) + 1
    return 1000.0 * 2.0 ** (np.arange(k_lo, k_hi + 1) / 2)


def completeness_by_diameter(matches):
    """Completeness and false-positive rate per R-plot diameter bin.

    Completeness in a bin is the fraction of live (not erased) craters with true
    diameter in it that were counted; the false-positive rate is the fraction of marks
    with *marked* diameter in it that matched no crater.

    Parameters
    ----------
    matches : pandas.DataFrame
        A matches table (with the ``status`` column of :mod:`calibration.match`).

    Returns
    -------
    pandas.DataFrame
        ``bin_low_m, bin_high_m, num_craters, num_counted, completeness, num_marks,
        num_false_positives, false_positive_rate``.
    """
    import pandas as pd

    crater = matches["status"].isin(["matched", "missed"])
    marks = matches["status"].isin(["matched", "false_positive", "erased_match"])
    edges = diameter_bins_m(np.concatenate([matches.loc[crater, "diameter_m"].to_numpy(float),
                                            matches.loc[marks, "mark_diameter_m"].to_numpy(float)]))
    rows = []
    for lo, hi in zip(edges[:-1], edges[1:]):
        d = matches["diameter_m"].to_numpy(float)
        dm = matches["mark_diameter_m"].to_numpy(float)
        in_c = crater.to_numpy() & (d >= lo) & (d < hi)
        in_m = marks.to_numpy() & (dm >= lo) & (dm < hi)
        num_c = int(in_c.sum())
        num_counted = int((in_c & (matches["status"] == "matched").to_numpy()).sum())
        num_m = int(in_m.sum())
        num_fp = int((in_m & (matches["status"] == "false_positive").to_numpy()).sum())
        if num_c == 0 and num_m == 0:
            continue
        rows.append({"bin_low_m": lo, "bin_high_m": hi, "num_craters": num_c, "num_counted": num_counted,
                     "completeness": num_counted / num_c if num_c else math.nan, "num_marks": num_m,
                     "num_false_positives": num_fp,
                     "false_positive_rate": num_fp / num_m if num_m else math.nan})
    return pd.DataFrame(rows)


__all__ = ["Reliability", "brier_score", "reliability", "diameter_bins_m", "completeness_by_diameter"]
