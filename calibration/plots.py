"""Figures of the calibration, after the paper's Figs. 5-7 (PNG, matplotlib Agg).

Owns only drawing: every number comes from :mod:`calibration.curves` and
:mod:`calibration.metrics`. matplotlib is imported inside the functions so that
``import calibration`` stays light.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ctem.countability import PAPER, p_depth, p_score, p_shape
from ctem.io import save_figure


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _cumulative(ax, values, counted, label):
    for sel, name, style in ((np.ones_like(counted), "all", "k-"), (counted, "counted", "b-"),
                             (~counted, "not counted", "r-")):
        v = np.sort(values[sel])
        if len(v):
            ax.plot(v, np.arange(1, len(v) + 1) / len(v), style, label=f"{name} ({len(v)})")
    ax.set_xlabel(label)
    ax.set_ylabel("cumulative fraction")
    ax.legend(fontsize=8)


def _curve_panel(ax, bins, grid, fitted, paper, band, label, predicted=None):
    ok = bins.num_total > 0
    ax.errorbar(bins.mean_value[ok], bins.fraction[ok], yerr=bins.stderr[ok], fmt="ko", ms=4,
                label="fraction counted")
    if predicted is not None:
        ax.plot(bins.mean_value[ok], predicted[ok], "gs", ms=4, mfc="none",
                label="predicted by fit, min(p_d, p_sigma)")
    if band is not None and band[0] is not None:
        ax.fill_between(grid, band[0], band[1], color="b", alpha=0.2, label="bootstrap band")
    ax.plot(grid, fitted, "b-", label="fit")
    ax.plot(grid, paper, "r--", label="paper (Eqs. 15-16)")
    ax.set_xlabel(label)
    ax.set_ylabel("probability of being counted")
    ax.set_ylim(-0.05, 1.05)
    ax.legend(fontsize=7)


def _predicted_marginal(bins, values, p):
    idx = np.clip(np.searchsorted(bins.edges, values, side="right") - 1, 0, len(bins.edges) - 2)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.bincount(idx, weights=p, minlength=len(bins.num_total)) / bins.num_total


def _marginal_figure(x, counted, p, bins, grid, curve, band, label, path):
    """Two panels: (a) cumulative `x` of counted and uncounted craters, (b) the fraction
    counted in `bins` of `x` with the fitted `curve` (a function of x and params), the
    paper's, the bootstrap `band` and the fit's prediction from the p-scores `p`."""
    plt = _pyplot()
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4))
    _cumulative(a, x, counted, label)
    _curve_panel(b, bins, grid, curve(grid, band[2]), curve(grid, PAPER), band[:2], label,
                 _predicted_marginal(bins, x, p))
    return save_figure(fig, path, dpi=100)


def plot_depth_ratio(fit, r_d, counted, r_sigma, path):
    """Paper Fig. 5: (a) cumulative R_d of counted and uncounted craters, (b) the
    fraction counted in bins of R_d with the fitted p_d and the paper's."""
    return _marginal_figure(r_d, counted, p_score(r_d, r_sigma, fit.params), fit.depth_bins,
                            fit.band_r_d, p_depth, (fit.band_depth_low, fit.band_depth_high, fit.params),
                            "depth ratio R_d", path)


def plot_shape_deviation(fit, r_sigma, counted, r_d, path):
    """Paper Fig. 6: as :func:`plot_depth_ratio` for R_sigma and p_sigma."""
    return _marginal_figure(r_sigma, counted, p_score(r_d, r_sigma, fit.params), fit.shape_bins,
                            fit.band_r_sigma, p_shape, (fit.band_shape_low, fit.band_shape_high, fit.params),
                            "shape deviation R_sigma", path)


def plot_reliability(rel, path, *, title="fraction counted in bins of p-score"):
    """Paper Fig. 7: fraction counted in bins of p-score against y = x, with counts."""
    plt = _pyplot()
    fig, (a, b) = plt.subplots(2, 1, figsize=(5, 6), sharex=True, gridspec_kw={"height_ratios": [3, 1]})
    ok = rel.num_total > 0
    width = np.diff(rel.edges)
    a.bar(rel.edges[:-1][ok], rel.fraction[ok], width=width[ok], align="edge", color="0.7", edgecolor="k")
    a.plot(rel.mean_p[ok], rel.fraction[ok], "bo", ms=4, label="at mean p of bin")
    a.plot([0, 1], [0, 1], "k--", label="y = x")
    a.set_ylabel("fraction counted")
    a.set_title(f"{title}\ncalibration error {rel.calibration_error:.3f}, Brier {rel.brier_score:.3f}",
                fontsize=9)
    a.legend(fontsize=8)
    b.bar(rel.edges[:-1], rel.num_total, width=width, align="edge", color="0.85", edgecolor="k")
    b.set_xlabel("p-score")
    b.set_ylabel("craters")
    return save_figure(fig, path, dpi=100)


def write_figures(fit, r_d, r_sigma, counted, out_dir, *, prefix="calibration_"):
    """Write the three figures into `out_dir`; return their paths.

    Files: ``<prefix>depth_ratio.png`` (Fig. 5), ``<prefix>shape_deviation.png``
    (Fig. 6), ``<prefix>p_score.png`` (Fig. 7).
    """
    from calibration.metrics import reliability

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    r_d = np.asarray(r_d, float)
    r_sigma = np.asarray(r_sigma, float)
    counted = np.asarray(counted, bool)
    p = p_score(r_d, r_sigma, fit.params)
    return [
        plot_depth_ratio(fit, r_d, counted, r_sigma, out_dir / f"{prefix}depth_ratio.png"),
        plot_shape_deviation(fit, r_sigma, counted, r_d, out_dir / f"{prefix}shape_deviation.png"),
        plot_reliability(reliability(p, counted), out_dir / f"{prefix}p_score.png"),
    ]


__all__ = ["plot_depth_ratio", "plot_shape_deviation", "plot_reliability", "write_figures"]
