"""Automatic crater detectors as counters: countability curves, precision and recall against the truth.

Default mode (``python scripts/detector_comparison.py [--out DIR]``): three small engine
sandbox surfaces (400^2 at the demo's 1.25 mm/px; Terra Alta, Terra Alta at twice the
density, Mare Nostrum) with seeds 41-43, which neither the demo (11-13) nor the tuning
(51-53) uses, are counted by every detector of :mod:`calibration.detectors` (each sees only
the DEM and surface.json), matched to the truth at the paper's tolerances and fitted like a
person (``calibration.pipeline.fit_matches``). Writes ``docs/figures/detector_countability.png``
(fitted p_d and p_sigma of each detector beside the paper's, i.e. one human's) and
``docs/figures/detector_comparison.md`` (the table), and prints the table.

``--tune`` mode: the offline choice of the settings, on surfaces with seeds 51-53 only;
prints, for each detector and setting, the pooled false-positive fraction and completeness,
and the setting chosen by the rule of docs/calibration.md (most completeness of fresh craters
with at most 5 % false positives).
"""

from __future__ import annotations

import argparse
import itertools
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
FIGURES = ROOT / "docs" / "figures"
#: (name, terrain, grid [px], seed, crater density [m^-2] or None for the preset's).
COMPARISON_SURFACES = (("terra-alta", "terra-alta", 400, 41, None),
                       ("terra-alta-saturated", "terra-alta", 400, 42, 2e4),
                       ("mare-nostrum", "mare-nostrum", 400, 43, None))
TUNING_SURFACES = (("terra-alta", "terra-alta", 400, 51, None),
                   ("terra-alta-saturated", "terra-alta", 400, 52, 2e4),
                   ("mare-nostrum", "mare-nostrum", 400, 53, None))
#: Population scored and fitted: live craters of at least this many pixels (the demo's).
SMALLEST_COUNTED_PX = 16
#: Largest false-positive fraction of marks a setting may have to be chosen (a careful
#: person: the paper's made 4 of 744, 0.5 %; the matched filter 0.4-1.9 %).
MAX_FALSE_POSITIVE_FRACTION = 0.05
#: Settings tried by --tune (keyword arguments of each detector).
TUNING_GRID = {
    "hough": {"sun_elevation_deg": (30.0, 45.0), "upsample": (2,), "canny_high": (100.0,),
              "min_perfectness": (0.75, 0.8, 0.85, 0.9)},
    "log": {"min_response": (0.02, 0.03, 0.04, 0.05, 0.06, 0.07, 0.08, 0.10)},
    "template": {"min_correlation": (0.3, 0.4, 0.5, 0.6, 0.7, 0.8)},
}


def make_surfaces(specs, out_dir):
    """Run the engine for each surface spec (skipped if already there); return the run dirs."""
    from ctem.run import run_config
    from ctem.sandbox import sandbox_config, sandbox_pixel_size_m

    px = sandbox_pixel_size_m("mare-nostrum", 500)  # the demo's pixel size
    dirs = []
    for name, terrain, grid, seed, density in specs:
        run_dir = Path(out_dir) / f"{name}-s{seed}"
        if not (run_dir / "truth.csv").is_file():
            cfg = sandbox_config(terrain, grid, seed=seed, crater_density_per_m2=density, pixel_size_m=px)
            run_config(cfg, run_dir, progress=False, command="scripts/detector_comparison.py")
        dirs.append(run_dir)
    return dirs


def score(matches, pixel_size_m):
    """Precision, recall and diameter accuracy of one counter's matches.

    The population is the live craters of at least :data:`SMALLEST_COUNTED_PX` (``in_range``).
    Recall is the fraction of it matched (overall, and split at the engine's p_score 0.5).
    The scored marks are those matched to the population and the false positives that could
    have matched it (marked diameter at least the smallest counted over the paper's factor
    sqrt 2); marks on smaller or erased craters are neither right nor wrong here.
    Precision = matched / scored marks.
    """
    from calibration.match import PAPER_DIAMETER_FACTOR

    live = matches[matches.status.isin(["matched", "missed"]) & matches.in_range]
    ok = live[live.counted]
    fp = matches[(matches.status == "false_positive")
                 & (matches.mark_diameter_m >= SMALLEST_COUNTED_PX * pixel_size_m / PAPER_DIAMETER_FACTOR)]
    ln = np.abs(np.log(ok.mark_diameter_m / ok.diameter_m))
    fresh, degraded = live[live.p_score >= 0.5], live[live.p_score < 0.5]
    return {"marks": len(ok) + len(fp), "false_positives": len(fp), "craters": len(live),
            "fresh": len(fresh), "degraded": len(degraded), "counted": len(ok),
            "counted_fresh": int(fresh.counted.sum()), "counted_degraded": int(degraded.counted.sum()),
            "median_ln_ratio": float(np.median(ln)) if len(ln) else float("nan"),
            "within_10": float(np.mean(ln < np.log(1.1))) if len(ln) else float("nan")}


def pooled(scores):
    """Sum of the counts of several :func:`score` dicts, with the derived fractions."""
    keys = ("marks", "false_positives", "craters", "fresh", "degraded", "counted", "counted_fresh",
            "counted_degraded")
    s = {k: sum(x[k] for x in scores) for k in keys}
    s["fp_fraction"] = s["false_positives"] / max(s["marks"], 1)
    s["precision"] = 1.0 - s["fp_fraction"]
    s["recall"] = s["counted"] / max(s["craters"], 1)
    s["recall_fresh"] = s["counted_fresh"] / max(s["fresh"], 1)
    s["recall_degraded"] = s["counted_degraded"] / max(s["degraded"], 1)
    return s


def count_and_match(run_dirs, detector, counter, settings=None):
    """Run `detector` on each surface's DEM (no truth); return (matches of all, scores, seconds)."""
    import pandas as pd

    from calibration import match
    from calibration.synthetic import DEFAULT_MIN_DIAMETER_PX
    from ctem.io import read_dem, read_surface_json

    frames, scores, seconds = [], [], 0.0
    for run_dir in run_dirs:
        meta = read_surface_json(run_dir / "surface.json")
        dem = read_dem(run_dir / "dem.tif")
        t0 = time.perf_counter()
        counts = detector(dem, meta, min_diameter_px=DEFAULT_MIN_DIAMETER_PX, max_diameter_px=None,
                          counter=counter, **(settings or {}))
        seconds += time.perf_counter() - t0
        px = meta["pixel_size_m"]
        m = match.match_all([match.load_surface(run_dir)], counts, min_diameter_m=SMALLEST_COUNTED_PX * px)
        frames.append(m)
        scores.append(score(m, px))
    return pd.concat(frames, ignore_index=True), scores, seconds


def tune(work_dir, methods=None):
    """Try every setting of :data:`TUNING_GRID` on the tuning surfaces; print and return the choice."""
    from calibration.detectors import DETECTORS

    run_dirs = make_surfaces(TUNING_SURFACES, work_dir)
    chosen = {}
    for method, grid in TUNING_GRID.items():
        if methods and method not in methods:
            continue
        rows = []
        for values in itertools.product(*grid.values()):
            settings = dict(zip(grid, values))
            _, scores, seconds = count_and_match(run_dirs, DETECTORS[method], method, settings)
            s = pooled(scores)
            rows.append((settings, s))
            print(f"{method} {settings}: marks {s['marks']}, FP {100 * s['fp_fraction']:.1f} %, "
                  f"recall {s['recall']:.2f}, fresh {s['recall_fresh']:.2f}, degraded {s['recall_degraded']:.2f}, "
                  f"{seconds:.1f} s", flush=True)
        ok = [r for r in rows if r[1]["fp_fraction"] <= MAX_FALSE_POSITIVE_FRACTION]
        # Ties go to the strictest setting (the grid runs from lenient to strict); where no
        # setting keeps to the cap, the one with the fewest false positives.
        if ok:
            best = max(reversed(ok), key=lambda r: (r[1]["recall_fresh"], r[1]["recall"], -r[1]["fp_fraction"]))
        else:
            best = min(rows, key=lambda r: (r[1]["fp_fraction"], -r[1]["recall_fresh"]))
        chosen[method] = best
        print(f"CHOSEN {method} {best[0]}: FP {100 * best[1]['fp_fraction']:.1f} %, "
              f"fresh {best[1]['recall_fresh']:.2f}, all {best[1]['recall']:.2f}", flush=True)
    return chosen


def compare(work_dir, figures_dir, *, num_bootstrap=50, seed=2015):
    """Count, match and fit every detector on the comparison surfaces; write the table and figure."""
    from calibration.detectors import DETECTORS
    from calibration.pipeline import fit_matches
    from ctem.countability import PAPER
    from ctem.io import atomic_write_text

    run_dirs = make_surfaces(COMPARISON_SURFACES, work_dir)
    results = {}
    for method, detector in DETECTORS.items():
        matches, scores, seconds = count_and_match(run_dirs, detector, method)
        fit = fit_matches(matches, Path(work_dir) / f"countability-{method}.toml",
                          rng=np.random.default_rng(seed), num_bootstrap=num_bootstrap)
        results[method] = {"scores": scores, "pooled": pooled(scores), "seconds": seconds,
                           "params": fit["fit"].params, "fit": fit["fit"]}
    lines = [
        f"Surfaces: {', '.join(f'{n} s{s} ({g}^2)' for n, _, g, s, _ in COMPARISON_SURFACES)} at 1.25 mm/px; "
        f"population: live craters >= {SMALLEST_COUNTED_PX} px; scored marks: those matched to it and the "
        f"false positives >= {SMALLEST_COUNTED_PX}/sqrt(2) px (see `score`); paper's matching tolerances; "
        "fit `binned` of all the population's craters (counted or not).",
        "",
        "| detector | marks | false positives | precision | recall (all) | recall p >= 0.5 | recall p < 0.5 | "
        "median \\|ln(D_mark/D)\\| | within 10 % | fitted p_d 0 / 1 at R_d | fitted p_sigma 1 / 0 at R_sigma | "
        "threshold for the total | time (3 surfaces) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for method, r in results.items():
        s, p = r["pooled"], r["params"]
        ln = np.nanmedian([x["median_ln_ratio"] for x in r["scores"]])
        w10 = np.nanmean([x["within_10"] for x in r["scores"]])
        lines.append(
            f"| {method} | {s['marks']} | {s['false_positives']} | {s['precision']:.3f} | "
            f"{s['recall']:.2f} ({s['counted']}/{s['craters']}) | {s['recall_fresh']:.2f} (of {s['fresh']}) | "
            f"{s['recall_degraded']:.2f} (of {s['degraded']}) | {ln:.3f} | {100 * w10:.0f} % | "
            f"{p.depth_zero_below:.2f} / {p.depth_one_above:.2f} | {p.shape_one_below:.2f} / {p.shape_zero_above:.2f} | "
            f"{r['fit'].threshold_total:.2f} | {r['seconds']:.1f} s |")
    lines.append(f"| paper (one human, Eqs. 15-16) | | | | | | | | | {PAPER.depth_zero_below:.2f} / "
                 f"{PAPER.depth_one_above:.2f} | {PAPER.shape_one_below:.2f} / {PAPER.shape_zero_above:.2f} | 0.50 | |")
    table = "\n".join(lines) + "\n"
    atomic_write_text(Path(figures_dir) / "detector_comparison.md", table)
    plot_curves(results, Path(figures_dir) / "detector_countability.png")
    print(table)
    return results


def plot_curves(results, path):
    """Fitted p_d(R_d) and p_sigma(R_sigma) of each detector beside the paper's (one human)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ctem.countability import PAPER, p_depth, p_shape
    from ctem.io import save_figure

    r_d = np.linspace(0.0, 1.1, 221)
    r_s = np.linspace(-2.0, 0.3, 231)
    fig, (a, b) = plt.subplots(1, 2, figsize=(9, 3.6))
    for method, r in results.items():
        a.plot(r_d, p_depth(r_d, r["params"]), label=method)
        b.plot(r_s, p_shape(r_s, r["params"]), label=method)
    a.plot(r_d, p_depth(r_d, PAPER), "k--", label="paper (human)")
    b.plot(r_s, p_shape(r_s, PAPER), "k--", label="paper (human)")
    a.set(xlabel="R_d (depth ratio)", ylabel="p_d", title="depth countability")
    b.set(xlabel="R_sigma (shape deviation)", ylabel="p_sigma", title="shape countability")
    a.legend(fontsize=8)
    return save_figure(fig, path, dpi=110)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--tune", action="store_true", help="choose the settings on seeds 51-53")
    parser.add_argument("--only", action="append", choices=tuple(TUNING_GRID), default=None,
                        help="with --tune: only this detector (repeatable)")
    parser.add_argument("--work", default="detector-work", help="folder for the engine runs")
    parser.add_argument("--figures", default=str(FIGURES), help="where the table and figure go")
    args = parser.parse_args(argv)
    if args.tune:
        tune(args.work, args.only)
    else:
        compare(args.work, args.figures)


if __name__ == "__main__":
    main()
