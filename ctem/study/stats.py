"""Statistics of the lunar study: per-run measures of the countable craters, and ensemble
fractions with their binomial errors (MRF15 Sec. 3).

Per run (:func:`run_measures`): the countable craters in the 90.5-128 km R-plot bin (the
regional constraint, at least 198: the highlands catalog's count), the Nectaris densities
N(>20 km) and N(>64 km) per 10^6 km^2 (Fassett et al. 2012), the countable R-plot bin
counts (for the box plots), and the fraction of produced craters above 90.5 km that are
countable (the paper's 89 +- 2.4 %).

Per level (:func:`binomial_fraction`): the fraction ``p = k / n`` of runs satisfying a
constraint and its standard error ``sqrt(p (1 - p) / n)`` (the paper's "+-"), with the
Wilson 95 % interval, which stays informative at ``k = 0`` or ``k = n``.
"""

from __future__ import annotations

import math

import numpy as np

from ctem.errors import UserError
from ctem.rplot import bin_edge_m, bin_index

#: The regional constraint's bin, 1 km * 2^(13/2) to 2^(14/2) (90.5-128 km; MRF15 Sec. 3.1).
REGIONAL_BIN_K = 13
#: Highlands craters in that bin (datasets/NonMareNonSpa-Highlands.csv; MRF15 Sec. 3.1: 198).
REGIONAL_OBSERVED = 198
#: Nectaris crater densities per 10^6 km^2 (Fassett et al. 2012, via MRF15 Sec. 3.3):
#: name -> (diameter [m], value, 1-sigma).
NECTARIS = {"N20": (20e3, 135.0, 14.0), "N64": (64e3, 17.0, 5.0)}
#: Smallest R-plot bin kept per run (1 km * 2^(8/2) = 16 km; the catalogs start at 20 km).
MIN_BIN_K = 8
#: z of a two-sided 95 % interval.
Z95 = 1.959963984540054


def count_in_bin(diameter_m, k: int = REGIONAL_BIN_K) -> int:
    """Craters whose diameter lies in R-plot bin `k` ``[1 km 2^(k/2), 1 km 2^((k+1)/2))``."""
    d = np.asarray(diameter_m, dtype=float)
    return int(np.sum(bin_index(d[d > 0]) == k)) if d.size else 0


def density_per_1e6_km2(diameter_m, min_diameter_m: float, area_m2: float) -> float:
    """Cumulative density ``N(>= min_diameter_m)`` per 10^6 km^2 of a crater list."""
    d = np.asarray(diameter_m, dtype=float)
    return float(np.sum(d >= min_diameter_m)) / (area_m2 / 1e12)


def bin_counts(diameter_m, *, min_k: int = MIN_BIN_K) -> dict:
    """``{k: (n, geometric mean diameter [m])}`` of the R-plot bins from `min_k` up."""
    d = np.asarray(diameter_m, dtype=float)
    d = d[d >= bin_edge_m(min_k)]
    if not d.size:
        return {}
    k = bin_index(d)
    out = {}
    for kk in np.unique(k):
        sel = d[k == kk]
        out[int(kk)] = (int(sel.size), float(np.exp(np.mean(np.log(sel)))))
    return out


def run_measures(truth, area_m2: float) -> dict:
    """The per-run measures of one run's truth table (module docstring)."""
    countable = truth.loc[truth["countable"], "diameter_m"].to_numpy(float)
    produced = truth["diameter_m"].to_numpy(float)
    big = produced >= bin_edge_m(REGIONAL_BIN_K)
    big_countable = countable >= bin_edge_m(REGIONAL_BIN_K)
    out = {"n_90_128": count_in_bin(countable), "n_90_128_produced": count_in_bin(produced),
           "num_countable": int(countable.size), "num_craters": int(produced.size),
           "produced_gt_90": int(big.sum()), "countable_gt_90": int(big_countable.sum()),
           "bins": {str(k): v for k, v in bin_counts(countable).items()}}
    for name, (d_min, _, _) in NECTARIS.items():
        out[name] = density_per_1e6_km2(countable, d_min, area_m2)
    return out


def nectaris_satisfied(value: float, name: str) -> bool:
    """True when a density lies within the Nectaris value +- 1 sigma (MRF15 Sec. 3.3)."""
    _, centre, sigma = NECTARIS[name]
    return bool(centre - sigma <= value <= centre + sigma)


def binomial_fraction(k: int, n: int) -> dict:
    """Fraction ``k/n``, its standard error ``sqrt(p(1-p)/n)`` and the Wilson 95 % interval.

    Examples
    --------
    The paper's 55.6 % of 428 runs has a standard error of 2.4 %:

    >>> r = binomial_fraction(238, 428)
    >>> round(r["fraction"], 3), round(r["stderr"], 3)
    (0.556, 0.024)
    """
    if not (isinstance(n, (int, np.integer)) and n >= 1 and isinstance(k, (int, np.integer)) and 0 <= k <= n):
        raise UserError(f"k, n: need integers 0 <= k <= n, n >= 1 (got k={k!r}, n={n!r})")
    p = k / n
    se = math.sqrt(p * (1.0 - p) / n)
    z2 = Z95 * Z95
    centre = (p + z2 / (2 * n)) / (1 + z2 / n)
    half = Z95 * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n)) / (1 + z2 / n)
    return {"fraction": p, "stderr": se, "wilson_low": max(0.0, centre - half),
            "wilson_high": min(1.0, centre + half)}


def box_statistics(values) -> dict:
    """The paper's box-and-whisker numbers: median, 25-75 % box, 99 % whiskers (0.5-99.5 %)."""
    v = np.asarray(values, dtype=float)
    q = np.percentile(v, [0.5, 25.0, 50.0, 75.0, 99.5]) if v.size else np.full(5, np.nan)
    return dict(zip(("whisker_low", "q25", "median", "q75", "whisker_high"), map(float, q)))


__all__ = ["REGIONAL_BIN_K", "REGIONAL_OBSERVED", "NECTARIS", "count_in_bin", "density_per_1e6_km2",
           "bin_counts", "run_measures", "nectaris_satisfied", "binomial_fraction", "box_statistics"]
