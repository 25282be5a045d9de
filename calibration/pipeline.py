"""The calibration loop as functions: read, match, fit, write (used by the CLI and the demo).

Owns the glue between files and :mod:`calibration.match`, :mod:`calibration.curves`,
:mod:`calibration.metrics` and :mod:`calibration.plots`: reading several counts and
matches files with validation, the markdown report, and :func:`calibrate`, the one
call ``ctem demo`` makes. File formats are those of ``../shared/interfaces.md``.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from ctem.catalog import MATCHES_COLUMNS
from ctem.errors import UserError


def read_counts_files(paths):
    """Read and concatenate counts CSVs (``ctem.io.read_counts`` validates each).

    Raises
    ------
    UserError
        No file given, or a file is invalid (missing column, NaN, bad diameter).
    """
    import pandas as pd

    from ctem.io import read_counts

    paths = list(paths)
    if not paths:
        raise UserError("paths: give at least one counts CSV")
    frames = [read_counts(p) for p in paths]
    table = pd.concat(frames, ignore_index=True)
    dup = table.duplicated(subset=["counter", "surface_id", "mark_id"])
    if dup.any():
        raise UserError(f"counts: {int(dup.sum())} mark(s) repeat a (counter, surface_id, mark_id) "
                        "across files; each counter's marks must be in one file")
    return table


def write_matches(path, matches) -> None:
    """Write a matches table atomically (interfaces.md columns first)."""
    from ctem.io import atomic_write_text

    atomic_write_text(path, matches.to_csv(index=False, float_format="%.9g"))


def _as_bool(series, name, path):
    from ctem.io import cell_text

    s = series.astype(str).str.strip().str.lower()
    ok = s.isin(["true", "false", "1", "0", "1.0", "0.0"])
    if not ok.all():
        row = int(np.flatnonzero(~ok.to_numpy())[0])
        raise UserError(f"matches: {path} column {name} must be true or false (row {row + 1}: {cell_text(series.iloc[row])})")
    return s.isin(["true", "1", "1.0"])


def read_matches_files(paths):
    """Read and concatenate matches CSVs written by ``ctem match``.

    Raises
    ------
    UserError
        A file is missing, not UTF-8, not a CSV, lacks a column of interfaces.md's
        Matches, or has a non-boolean ``counted``, a non-numeric value, or an infinite
        one (NaN is allowed in ``r_d``/``r_sigma``: unmeasured craters are ignored and
        reported; the tally's two defined infinities are allowed, ``r_sigma = -inf`` for
        sigma = 0 and ``r_sigma = +inf`` for a crater filled to its rim, which has
        ``r_d <= 0``: :mod:`ctem._kernels.tally`).
        The message names the file, the column and the data row.
    """
    import pandas as pd

    from ctem.io import cell_text, read_csv_table

    paths = list(paths)
    if not paths:
        raise UserError("matches: give at least one matches CSV")
    frames = []
    for p in paths:
        p = Path(p)
        t = read_csv_table(p, "matches")
        missing = [c for c in MATCHES_COLUMNS if c not in t.columns]
        if missing:
            raise UserError(f"matches: {p} lacks column(s) {', '.join(missing)}")
        t["counted"] = _as_bool(t["counted"], "counted", p)
        for col in ("erased", "in_range"):
            if col in t.columns:
                t[col] = _as_bool(t[col], col, p)
        for col in ("r_d", "r_sigma", "diameter_m", "mark_diameter_m", "offset_m", "p_score"):
            vals = pd.to_numeric(t[col], errors="coerce")
            bad = vals.isna() & t[col].notna()
            if bad.any():
                row = int(np.flatnonzero(bad.to_numpy())[0])
                raise UserError(f"matches: {p} column {col} must be a number (row {row + 1}: {cell_text(t[col].iloc[row])})")
            inf = np.isinf(vals.to_numpy(float))
            if col == "r_sigma":
                # -inf: sigma = 0, a perfect profile; +inf: filled to the rim (then r_d <= 0)
                filled = (vals.to_numpy(float) > 0) & (t["r_d"].to_numpy(float) <= 0)
                inf &= ~((vals.to_numpy(float) < 0) | filled)
            if inf.any():
                row = int(np.flatnonzero(inf)[0])
                raise UserError(f"matches: {p} column {col} must be finite or empty (row {row + 1}: {vals.iloc[row]})")
            t[col] = vals.astype(float)
        ids = pd.to_numeric(t["crater_id"], errors="coerce")
        bad = (ids.isna() & t["crater_id"].notna()) | ~(ids.isna() | (ids.abs() < 2**53) & (ids % 1 == 0))
        if bad.any():
            row = int(np.flatnonzero(bad.to_numpy())[0])
            raise UserError(f"matches: {p} column crater_id must be an integer or empty "
                            f"(row {row + 1}: {cell_text(t['crater_id'].iloc[row])})")
        t["crater_id"] = pd.array(ids, dtype="Int64")
        t["surface_id"] = t["surface_id"].astype(str)
        if "counter" not in t.columns:
            t["counter"] = p.stem
        frames.append(t)
    return pd.concat(frames, ignore_index=True)


def _fmt(x, nd=3):
    return "n/a" if x is None or (isinstance(x, float) and not math.isfinite(x)) else f"{x:.{nd}f}"


def summary_markdown(summary, agreement=None):
    """Markdown of the per-surface table (paper Table 1 plus false positives) and agreement."""
    lines = ["| surface | counter | grid (px) | smallest counted D (m) | # produced | # counted | "
             "# false positives | # marks on erased craters | completeness |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in summary.itertuples():
        lines.append(f"| {r.surface_id} | {r.counter} | {r.grid_size_px} | {_fmt(r.smallest_counted_diameter_m, 4)} | "
                     f"{r.num_produced} | {r.num_counted} | {r.num_false_positives} | {r.num_erased_matches} | "
                     f"{_fmt(r.completeness)} |")
    if agreement is not None and len(agreement):
        lines += ["", "Agreement between counters (Robbins et al. 2014 style):", "",
                  "| surface | A | B | craters | # A | # B | # both | Jaccard | Cohen kappa | "
                  "scatter of ln(D_A/D_B) | median offset / D |", "|---|---|---|---|---|---|---|---|---|---|---|"]
        for r in agreement.itertuples():
            lines.append(f"| {r.surface_id} | {r.counter_a} | {r.counter_b} | {r.num_craters} | {r.num_a} | "
                         f"{r.num_b} | {r.num_both} | {_fmt(r.jaccard)} | {_fmt(r.cohen_kappa)} | "
                         f"{_fmt(r.diameter_log_scatter)} | {_fmt(r.median_position_offset)} |")
    return "\n".join(lines) + "\n"


def fit_markdown(fit, ignored, reliability, figures=(), *, figure_prefix=""):
    """Markdown section describing a :class:`calibration.curves.CountabilityFit`."""
    from calibration.curves import curve_error
    from ctem.countability import PAPER

    P = fit.params
    ci = fit.intervals
    level = f"{100 * fit.confidence:.0f} %"

    def with_ci(name, value):
        if name in ci:
            return f"{value:.4g} [{ci[name][0]:.4g}, {ci[name][1]:.4g}]"
        return f"{value:.4g}"

    err_d, err_s = curve_error(P, PAPER, fit.r_d_range, fit.r_sigma_range)
    lines = [
        f"Fitted {fit.num_craters} craters ({fit.num_counted} counted) with method `{fit.method}`; "
        f"ignored rows: " + ", ".join(f"{k.replace('_', ' ')} {v}" for k, v in ignored.items()) + ".",
        "",
        f"| parameter | fit [{level} bootstrap interval, {fit.num_bootstrap} resamples] | paper |",
        "|---|---|---|",
    ]
    pc, ps = PAPER.depth_coefficients, PAPER.shape_coefficients
    for i in range(3):
        lines.append(f"| p_d c{i} | {with_ci(f'depth_c{i}', P.depth_coefficients[i])} | {pc[i]} |")
    lines.append(f"| p_d zero_below | {with_ci('depth_zero_below', P.depth_zero_below)} | {PAPER.depth_zero_below} |")
    lines.append(f"| p_d one_above | {with_ci('depth_one_above', P.depth_one_above)} | {PAPER.depth_one_above} |")
    for i in range(2):
        lines.append(f"| p_sigma c{i} | {with_ci(f'shape_c{i}', P.shape_coefficients[i])} | {ps[i]} |")
    lines.append(f"| p_sigma one_below | {with_ci('shape_one_below', P.shape_one_below)} | {PAPER.shape_one_below} |")
    lines.append(f"| p_sigma zero_above | {with_ci('shape_zero_above', P.shape_zero_above)} | {PAPER.shape_zero_above} |")
    lines.append(f"| threshold (in the file) | {P.threshold:.4g} | 0.5 |")
    lines += [
        "",
        f"- Threshold that reproduces the counted total: {fit.threshold_total:.3f} (the paper uses 0.5).",
        f"- Largest difference from the paper's curves over the sampled ranges "
        f"(R_d {fit.r_d_range[0]:.2f} to {fit.r_d_range[1]:.2f}, R_sigma {fit.r_sigma_range[0]:.2f} to "
        f"{fit.r_sigma_range[1]:.2f}): p_d {err_d:.3f}, p_sigma {err_s:.3f}.",
        f"- Reliability (paper Fig. 7): calibration error {reliability.calibration_error:.3f}, "
        f"Brier score {reliability.brier_score:.3f}.",
        "- Methods compared (log-likelihood of all fitted craters under p = min(p_d, p_sigma); "
        "largest p-score difference from the chosen method):",
    ]
    for name, est in fit.estimates.items():
        lines.append(f"  - `{name}`: log L = {est.log_likelihood:.1f}, max |dp| = {fit.method_differences[name]:.3f}")
    if figures:
        lines.append("")
        for f in figures:
            lines.append(f"![{Path(f).stem}]({figure_prefix}{Path(f).name})")
    return "\n".join(lines) + "\n"


def fit_matches(matches, out_toml, *, rng, method="binned", num_bootstrap=200, threshold="paper",
                plots_dir=None, figure_prefix="calibration_", progress=None):
    """Fit a matches table, write the countability TOML (and figures); return a report dict.

    Returns
    -------
    dict
        ``fit`` (CountabilityFit), ``ignored`` (reason -> rows), ``reliability``,
        ``figures`` (paths), ``markdown`` (the report section), ``countability`` (path).
    """
    from calibration import curves, metrics, plots
    from ctem.countability import p_score, write_countability

    r_d, r_sigma, counted, ignored = curves.fit_inputs(matches)
    fit = curves.fit_countability(r_d, r_sigma, counted, rng=rng, method=method,
                                  num_bootstrap=num_bootstrap, threshold=threshold, progress=progress)
    write_countability(out_toml, fit.params)
    rel = metrics.reliability(p_score(r_d, r_sigma, fit.params), counted)
    figures = []
    if plots_dir is not None:
        figures = plots.write_figures(fit, r_d, r_sigma, counted, plots_dir, prefix=figure_prefix)
    md = fit_markdown(fit, ignored, rel, figures)
    return {"fit": fit, "ignored": ignored, "reliability": rel, "figures": figures, "markdown": md,
            "countability": Path(out_toml), "r_d": r_d, "r_sigma": r_sigma, "counted": counted}


def calibrate(run_dirs, counts_files, out_dir, *, rng, method="binned", num_bootstrap=200,
              position_tolerance=None, diameter_factor=None, threshold="paper", min_diameter_m=None,
              progress=None):
    """The whole calibration: match counts to truths, fit, write the countability file.

    Parameters
    ----------
    run_dirs : sequence of path
        Engine run directories (``truth.csv`` + ``surface.json``), one per surface.
    counts_files : sequence of path
        Counts CSVs (any counters, any of those surfaces).
    out_dir : path
        Receives ``matches.csv``, ``countability.toml``, ``calibration_*.png`` and
        ``calibration.md``.
    rng : numpy.random.Generator
        For the bootstrap (keyword-only).
    method, num_bootstrap, threshold
        As :func:`calibration.curves.fit_countability`.
    position_tolerance, diameter_factor : float, optional
        Matching tolerances (default the paper's 0.3 and sqrt(2)).
    min_diameter_m : float, optional
        Smallest counted crater diameter [m]: only craters at or above it form the
        population that is matched and fitted (as ``ctem match --min-diameter-m``;
        default: ``smallest_counted_diameter_m`` of surface.json, else the smallest
        matched crater, see :func:`calibration.match.match_surface`).
    progress : callable, optional
        ``progress(stage: str, done: int, total: int)``.

    Returns
    -------
    dict
        ``matches`` (path), ``countability`` (path), ``params``, ``figures``,
        ``report`` (path of calibration.md), ``markdown`` (its text), ``summary``
        (DataFrame, Table 1), ``agreement``, ``ignored``, ``fit``.
    """
    from calibration import match
    from ctem.io import atomic_write_text

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    say = progress or (lambda stage, done, total: None)
    say("read", 0, 1)
    surfaces = [match.load_surface(d) for d in run_dirs]
    counts = read_counts_files(counts_files)
    say("match", 0, len(surfaces))
    matches = match.match_all(
        surfaces, counts,
        position_tolerance=match.PAPER_POSITION_TOLERANCE if position_tolerance is None else position_tolerance,
        diameter_factor=match.PAPER_DIAMETER_FACTOR if diameter_factor is None else diameter_factor,
        min_diameter_m=min_diameter_m)
    matches_path = out_dir / "matches.csv"
    write_matches(matches_path, matches)
    say("match", len(surfaces), len(surfaces))
    summary = match.summary_table(matches, surfaces)
    agreement = match.counter_agreement(matches, surfaces)
    result = fit_matches(matches, out_dir / "countability.toml", rng=rng, method=method,
                         num_bootstrap=num_bootstrap, threshold=threshold, plots_dir=out_dir,
                         progress=lambda d, t: say("bootstrap", d, t))
    md = ("## Calibration\n\n### Counted surfaces (paper Table 1)\n\n" + summary_markdown(summary, agreement)
          + "\n### Fitted countability (paper Eqs. 15-16, Figs. 5-7)\n\n" + result["markdown"])
    report = out_dir / "calibration.md"
    atomic_write_text(report, md)
    atomic_write_text(out_dir / "calibration.json", json.dumps(
        {"params": result["fit"].params.to_dict(), "ignored": result["ignored"],
         "threshold_total": result["fit"].threshold_total, "intervals": result["fit"].intervals,
         "calibration_error": result["reliability"].calibration_error,
         "brier_score": result["reliability"].brier_score,
         "summary": summary.to_dict(orient="records")}, indent=2, default=float) + "\n")
    return {"matches": matches_path, "countability": result["countability"], "params": result["fit"].params,
            "figures": result["figures"], "report": report, "markdown": md, "summary": summary,
            "agreement": agreement, "ignored": result["ignored"], "fit": result["fit"]}


__all__ = ["read_counts_files", "write_matches", "read_matches_files", "summary_markdown",
           "fit_markdown", "fit_matches", "calibrate"]
