"""Validation section: the calibration loop recovers planted countability curves.

Every number below is computed when the section is built: planted-truth craters are
counted by the oracle counter (known curves, Robbins et al. 2014 errors, false
positives), matched with the paper's tolerances and fitted with each method; the
image counter is run on a synthetic DEM of known bowls. Figures go to
``docs/figures/calibration_*.png``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

FIGURES = Path(__file__).resolve().parents[2] / "docs" / "figures"


def _truth(num, rng):
    return pd.DataFrame({
        "crater_id": np.arange(1, num + 1), "x_m": rng.uniform(0, 1000, num), "y_m": rng.uniform(0, 1000, num),
        "diameter_m": rng.uniform(5, 20, num), "r_d": rng.uniform(0, 1.1, num),
        "r_sigma": rng.uniform(-2, 0.3, num), "p_score": np.nan, "erased": False})


def _bowls(n, craters, rng):
    z = rng.normal(0, 0.02, (n, n))
    rows, cols = np.indices((n, n))
    for x, y, d in craters:
        r = np.maximum(np.hypot((cols - x + n / 2) % n - n / 2, (rows - y + n / 2) % n - n / 2) / (d / 2), 1e-9)
        z += np.where(r <= 1, 0.24 * d * r**2 - 0.2 * d, 0.04 * d * r**-3.0)
    return z


def section() -> str:
    """Return the markdown section (computed live; writes three PNGs)."""
    from calibration import curves, match, metrics, plots
    from calibration.synthetic import image_counts, oracle_counts
    from ctem.countability import PAPER, p_score

    planted = {
        "paper (Eqs. 15-16)": PAPER,
        "strict": curves.CurveEstimate(method="p", depth=(0.2, 0.8, 0.3), shape=(-1.2, -0.3),
                                       log_likelihood=0.0).params(),
        "lenient": curves.CurveEstimate(method="p", depth=(0.0, 0.7, -0.5), shape=(-0.8, 0.1),
                                        log_likelihood=0.0).params(),
    }
    rng = np.random.default_rng(2015)
    lines = [
        "## Calibration loop: planted-truth recovery",
        "",
        "5000 craters with R_d uniform on [0, 1.1] and R_sigma on [-2, 0.3] (independent) are counted by the "
        "oracle counter with the planted curves (p = min(p_d, p_sigma)), position and diameter errors of "
        "7.5 % (Robbins et al. 2014) and 0.5 % false positives; marks are matched with the paper's "
        "tolerances (0.3 D, factor sqrt 2) and fitted. Columns: largest |p_fit - p_planted| over the sampled "
        "ranges (the issue asks for <= 0.05) for the joint binned least squares, the unbinned maximum "
        "likelihood and the paper's two marginal 1-D fits.",
        "",
        "| planted | craters counted | binned p_d / p_sigma | MLE p_d / p_sigma | marginal p_d / p_sigma | "
        "calibration error | Brier |",
        "|---|---|---|---|---|---|---|",
    ]
    first = None
    for name, params in planted.items():
        truth = _truth(5000, rng)
        counts = oracle_counts(truth, {"pixel_size_m": 1.0, "shape": [1000, 1000], "surface_id": "v"}, params,
                               rng=rng)
        m = match.match_all([match.Surface(truth=truth, meta=SurfaceMeta(surface_id="v", pixel_size_m=1.0, shape=(1000, 1000)))],
                            counts)
        r_d, r_sigma, counted, _ = curves.fit_inputs(m)
        fit = curves.fit_countability(r_d, r_sigma, counted, rng=rng, method="binned",
                                      num_bootstrap=30 if first is None else 0)
        errs = {}
        for method, est in fit.estimates.items():
            errs[method] = curves.curve_error(est.params(), params, fit.r_d_range, fit.r_sigma_range)
        rel = metrics.reliability(p_score(r_d, r_sigma, fit.params), counted)
        lines.append(f"| {name} | {int(counted.sum())} | {errs['binned'][0]:.3f} / {errs['binned'][1]:.3f} | "
                     f"{errs['mle'][0]:.3f} / {errs['mle'][1]:.3f} | {errs['marginal'][0]:.3f} / "
                     f"{errs['marginal'][1]:.3f} | {rel.calibration_error:.3f} | {rel.brier_score:.3f} |")
        if first is None:
            first = (fit, r_d, r_sigma, counted)
    FIGURES.mkdir(parents=True, exist_ok=True)
    figs = plots.write_figures(first[0], first[1], first[2], first[3], FIGURES, prefix="calibration_")
    lines += [
        "",
        "The marginal fits are the paper's procedure; they are exact only where the other curve is 1, so with "
        "independent R_d and R_sigma they are biased (the fraction counted in an R_d bin is the mean of "
        "min(p_d, p_sigma)); the joint fits account for the minimum. Figures for the paper's curves "
        "(binned fit, 30 bootstrap resamples; green squares are the fit's predicted marginal fractions):",
        "",
    ]
    lines += [f"![{f.stem}](figures/{f.name})" for f in figs]

    # The image counter on a synthetic DEM of known bowls.
    craters = [(40, 40, 20), (200, 60, 30), (128, 128, 12), (250, 180, 16), (60, 200, 40), (150, 30, 9),
               (100, 230, 14), (3, 128, 18), (180, 252, 22)]
    z = _bowls(256, craters, np.random.default_rng(3))
    c = image_counts(z, {"pixel_size_m": 1.0, "shape": [256, 256], "surface_id": "img"})
    truth = np.array(craters, float)
    mark_of, _ = match.assign_marks(truth[:, :2], truth[:, 2], c[["x_m", "y_m"]], c.diameter_m, (256.0, 256.0))
    found = mark_of >= 0
    ratio = c.diameter_m.to_numpy()[mark_of[found]] / truth[found, 2]
    lines += [
        "",
        f"Image counter (sees only the DEM) on a 256^2 DEM with {len(craters)} parabolic bowls of 9-40 px on "
        f"noise, two across the borders: found {int(found.sum())}, false positives {len(c) - int(found.sum())}, "
        f"diameter ratio mark/true {ratio.min():.3f} to {ratio.max():.3f}.",
        "",
    ]
    return "\n".join(lines)


if __name__ == "__main__":  # pragma: no cover
    import sys

    # Run directly, this file's folder would shadow the calibration package.
    sys.path[0] = str(Path(__file__).resolve().parents[2])
    print(section())
