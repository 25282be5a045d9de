"""Validation section of the Sinus Medii equilibrium test (MRF15 Sec. 2.4, Fig. 8; issue 15).

The test is ``ctem validate sinus-medii`` (:func:`ctem.validate.validate_sinus_medii`) on the
preset :func:`ctem.sandbox.sinus_medii_config`, at 512^2 px (3.6 m/px, the issue's smallest
size) on two seeds, for the default target (the stored input's regolith over bedrock) and
for the one-layer reading of the paper (dry soil, Ybar 0.18 MPa). A run takes tens of
minutes, so the run directories are kept under ``build/validation/`` (or
``$CTEM_VALIDATION_RUNS``) and reused when their config.toml is the config of this script;
a missing one is run. Every number below is read from those runs' validation.json and
run.json. Figures: ``docs/figures/sinus_medii_*.png``.
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))
FIGURES = ROOT / "docs" / "figures"
GRID = 512
SEEDS = (1, 2)
#: (key, label, layered)
TARGETS = (("two-layer", "regolith over bedrock (the stored input; default)", True),
           ("one-layer", "one dry-soil layer, Ybar 0.18 MPa (the paper's wording)", False))


def runs_dir() -> Path:
    return Path(os.environ.get("CTEM_VALIDATION_RUNS", ROOT / "build" / "validation"))


def _run(layered: bool, seed: int):
    """``(report, run.json, config)`` of one run, reused from its directory or made now."""
    from ctem.config import load_config
    from ctem.run.outputs import base_config
    from ctem.sandbox import sinus_medii_config
    from ctem.validate import validate_sinus_medii

    cfg = sinus_medii_config(grid=GRID, seed=seed, layered=layered)
    out = runs_dir() / f"sinus-medii-{'two' if layered else 'one'}-layer-{GRID}-s{seed}"
    same = False
    if (out / "validation.json").is_file() and (out / "run.json").is_file():
        same = base_config(load_config(out / "config.toml")).to_dict() == base_config(cfg).to_dict()
    if not same:
        validate_sinus_medii(cfg, out, overwrite=True, progress=False)
    return (json.loads((out / "validation.json").read_text()), json.loads((out / "run.json").read_text()), cfg)


def _last_half(report) -> np.ndarray:
    s = np.array([p["R_10_60"] for p in report["series"]])
    return s[len(s) // 2:]


def _figures(results) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ctem.io import save_figure

    fig, (ax_r, ax_t) = plt.subplots(1, 2, figsize=(11, 4.5))
    colours = {"two-layer": "tab:blue", "one-layer": "tab:red"}
    gault = results[0][3]["bins"]
    for key, label, seed, rep, _, _ in results:
        centre = [np.sqrt(b["bin_low_m"] * b["bin_high_m"]) for b in rep["bins"]]
        ax_r.plot(centre, [b["r"] for b in rep["bins"]], marker="o", color=colours[key],
                  ls="-" if seed == SEEDS[0] else "--", label=f"{key}, seed {seed} (final tally)")
        ax_t.plot([p["position"] for p in rep["series"]], [p["R_10_60"] for p in rep["series"]], color=colours[key],
                  ls="-" if seed == SEEDS[0] else "--", lw=1, label=f"{key}, seed {seed}")
    ax_r.plot([b["gault_diameter_m"] for b in gault], [b["gault_r"] for b in gault], "ko", mfc="none",
              label="Gault (1970)")
    band = results[0][3]["band"]
    for ax in (ax_r, ax_t):
        ax.axhspan(*band, color="0.88", label="Gault's mean +- 30 %" if ax is ax_r else None)
        ax.set_yscale("log")
    ax_r.set_xscale("log")
    ax_r.set_xlabel("crater diameter D [m]")
    ax_r.set_ylabel("R of countable craters")
    ax_t.set_xlabel("impacts")
    ax_t.set_ylabel("mean R over 11-62.5 m")
    ax_r.legend(fontsize=7)
    ax_t.legend(fontsize=7)
    fig.suptitle(f"Sinus Medii test, {GRID}^2 px at 3.6 m/px")
    save_figure(fig, FIGURES / "sinus_medii_equilibrium.png", dpi=110)


def section() -> str:
    """Markdown section; every number is read from the runs (made here if missing)."""
    from ctem.run import Sampler, resolve_target

    FIGURES.mkdir(parents=True, exist_ok=True)
    results = []
    for key, label, layered in TARGETS:
        for seed in SEEDS:
            rep, info, cfg = _run(layered, seed)
            results.append((key, label, seed, rep, info, cfg))
    gault = results[0][3]["R_10_60_gault"]
    band = results[0][3]["band"]
    lines = [
        "## Simulation runs: the Sinus Medii equilibrium test (MRF15 Sec. 2.4, Fig. 8)",
        "",
        "`ctem validate sinus-medii` bombards a 3.6 m/px surface with impactors of N(>D_i) ~ D_i^-3.25 "
        "(the paper's law; the stored input's production table, MintonLunarProduction.dat, is not stored with "
        "it at MintonGroup/CTEM@8630aab) at the shipped lunar main-belt speeds and isotropic angles, tallies "
        f"in `remove` mode, and compares the countable craters' R in five sqrt(2) bins from 11 to 62.5 m with "
        f"Gault's (1970) counts, whose five-bin mean is R = {gault:.3f} (band {band[0]:.3f}-{band[1]:.3f}). "
        "The level of a run is the mean over the last half of its tallies; the spread is the standard "
        "deviation of the tallies of that half.",
        "",
        "Target. The stored input (trunk/idl/ctem.in, \"compatible with v. 1.1\", next to the Gault counts "
        "file) has two layers: a regolith without strength (mu 0.41, K1 0.24, 1500 kg/m^3) over a bedrock "
        "with Ybar 0.18 MPa (2250 kg/m^3). A crater is scaled in the regolith unless 0.1 of its transient "
        "radius reaches below the ejecta cover at its centre (crater_generate.f90; `ctem.run.layers`); the "
        "cover starts at 0 and grows with the ejecta. The paper's words (\"a dry soil model for the regolith "
        "... Ybar = 0.18 MPa\") read as one layer. Both are run here. The impactors start at the original "
        "cutoff, the smallest impactor that makes a 1 px crater at the top speed (69.5 km/s), vertical, in the "
        "weaker layer (init_domain.f90).",
        "",
    ]
    lines += ["| target | seed | smallest impactor [m] | impacts | craters tracked | formed untracked (< 7.2 m) | "
              "formed in regolith | skipped | R_10_60 (last half) | spread over tallies | quarters | settled | "
              "wall [min] |", "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    per_target = {}
    for key, label, seed, rep, info, cfg in results:
        half = _last_half(rep)
        per_target.setdefault(key, []).append(half)
        d_min = Sampler(cfg, resolve_target(cfg)).min_diameter_m
        formed = info.get("num_formed_regolith", 0) + info.get("num_formed_bedrock", 0)
        reg = f"{100 * info['num_formed_regolith'] / formed:.0f} %" if formed else "one layer"
        q = " / ".join(f"{x['mean']:.3f}" for x in rep["quarters"])
        lines.append(f"| {key} | {seed} | {d_min:.4f} | {info['num_impacts']} | {info['num_craters']} | "
                     f"{info.get('num_untracked', 0)} | {reg} | {info['num_skipped']} | {half.mean():.3f} | "
                     f"{half.std(ddof=1):.3f} | {q} | {'yes' if rep['settled'] else 'no'} | "
                     f"{info['timings_s']['total'] / 60:.0f} |")
    lines += ["", "| target | R_10_60, mean of the seeds | spread between seeds | Gault | verdict (band) |",
              "|---|---|---|---|---|"]
    for key, label, _ in TARGETS:
        means = np.array([h.mean() for h in per_target[key]])
        level = means.mean()
        verdict = "within" if band[0] <= level <= band[1] else ("above" if level > band[1] else "below")
        lines.append(f"| {label} | {level:.3f} | {np.ptp(means):.3f} | {gault:.3f} | {verdict} |")
    lines += ["", "R per bin at the final tally (seed 1):", "",
              "| D bin [m] | Gault (1970) | " + " | ".join(k for k, _, _ in TARGETS) + " |",
              "|---|---|" + "---|" * len(TARGETS)]
    first = {k: rep for k, _, s, rep, _, _ in results if s == SEEDS[0]}
    for i, b in enumerate(first["two-layer"]["bins"]):
        lines.append(f"| {b['bin_low_m']:.1f}-{b['bin_high_m']:.1f} | {b['gault_r']:.3f} | "
                     + " | ".join(f"{first[k]['bins'][i]['r']:.3f}" for k, _, _ in TARGETS) + " |")
    _figures(results)
    lines += ["", "![Sinus Medii equilibrium](figures/sinus_medii_equilibrium.png)", ""]
    return "\n".join(lines)


if __name__ == "__main__":
    print(section())
