"""Validation section of the Sinus Medii equilibrium test (MRF15 Sec. 2.4, Fig. 8).

The test is ``ctem validate sinus-medii`` (:func:`ctem.validate.validate_sinus_medii`) on the
preset :func:`ctem.sandbox.sinus_medii_config` (3.6 m/px) on two seeds, for the default target
(the stored input's regolith over bedrock) and for the one-layer reading of the paper (dry
soil, Ybar 0.18 MPa), at the default exposure on 512^2 px (the smallest grid on which the
level is to be judged). A run takes minutes to tens of minutes, so the run directories are
kept under ``build/validation/`` (or
``$CTEM_VALIDATION_RUNS``) and reused when their config.toml is the config of this script
but for ``[output]`` (a run written with other checkpoints or snapshots has the same surface);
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
#: Other grids or exposures, to show whether the level has settled: (target key, layered, grid,
#: seed, impactors > 1 m per km^2 or None for the default, a note on the run or ""). The default
#: grid and the paper's 2000^2 at the default exposure; their runs at the first exposure (280)
#: are in docs/performance.md.
OTHERS: tuple = (("two-layer", True, 1000, 1, None, ""),
                 ("two-layer", True, 2000, 1, None,
                  "its wall holds 15 min in which the process was stopped (SIGSTOP) while the tests ran; "
                  "it ran alone on the 2-core Zen 1 machine otherwise (docs/performance.md)"))


def runs_dir() -> Path:
    return Path(os.environ.get("CTEM_VALIDATION_RUNS", ROOT / "build" / "validation"))


def _surface_config(cfg) -> dict:
    """`cfg` as the surface sees it: without provenance and ``[output]`` (checkpoints, snapshots and
    R-plots leave the surface as it is)."""
    from ctem.run.outputs import base_config

    return base_config(cfg).replace(output=type(cfg.output)()).to_dict()


def _run(layered: bool, seed: int, grid: int = GRID, exposure=None):
    """``(report, run.json, config)`` of one run (`exposure`: impactors > 1 m per km^2; default:
    the preset's), reused from its directory or made now."""
    from ctem.config import load_config
    from ctem.sandbox import sinus_medii_config
    from ctem.validate import validate_sinus_medii

    kw = {} if exposure is None else {"impactors_over_1m_per_km2": exposure}
    cfg = sinus_medii_config(grid=grid, seed=seed, layered=layered, **kw)
    tag = "" if exposure is None else f"-e{exposure:g}"
    out = runs_dir() / f"sinus-medii-{'two' if layered else 'one'}-layer-{grid}{tag}-s{seed}"
    same = False
    if (out / "validation.json").is_file() and (out / "run.json").is_file():
        same = _surface_config(load_config(out / "config.toml")) == _surface_config(cfg)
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
    from ctem.sandbox import SINUS_MEDII_IMPACTORS_OVER_1M_PER_KM2

    FIGURES.mkdir(parents=True, exist_ok=True)
    results, longer = [], []
    for key, label, layered in TARGETS:
        for seed in SEEDS:
            rep, info, cfg = _run(layered, seed)
            results.append((key, label, seed, rep, info, cfg))
    notes = []
    for key, layered, grid, seed, exposure, note in OTHERS:
        rep, info, cfg = _run(layered, seed, grid, exposure)
        per_km2 = SINUS_MEDII_IMPACTORS_OVER_1M_PER_KM2 if exposure is None else exposure
        longer.append((f"{key}, {grid}^2, {per_km2:g} per km^2", key, seed, rep, info, cfg))
        if note:
            notes.append(f"The {grid}^2 run: {note}.")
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
        "weaker layer (init_domain.f90). The exposure is our choice: "
        f"{SINUS_MEDII_IMPACTORS_OVER_1M_PER_KM2:g} impactors larger than 1 m per km^2 (the same on both targets); "
        f"the table gives {GRID}^2 runs at it, each on the machine's cores (the same bits on any number of "
        "threads), and runs of the default 1000^2 grid and of the paper's 2000^2. The paper gives no exposure. The real mare has had "
        "far more: Neukum et al. (2001)'s chronology gives 0.008-0.017 craters larger than 1 km per km^2 at "
        "its 3.63-3.79 Gyr, which the test's own law (N ~ D_i^-3.25, a 60 m impactor for a 1 km crater in "
        "the bedrock) carries to some 5000-11000 impactors larger than 1 m per km^2. The test needs only the "
        "equilibrium plateau, so the exposure is one at which its own criterion (below) holds on the default "
        "grid: 1.5 times the first choice, 280, at which the 1000^2 and 2000^2 levels of seed 1 were still "
        "creeping (docs/performance.md, the Sinus Medii test: the last quarters 3 % apart, twice their "
        "scatter, on 2000^2); exposures between the two were not tried."
        " Craters below 7.2 m (2 px) in the weaker layer are formed but not tracked; tallies run at a "
        "fixed cadence, 200 per run.",
        "",
    ]
    lines += ["| run | seed | smallest impactor [m] | impacts | craters tracked | formed untracked (< 7.2 m) | "
              "formed in regolith | skipped | R_10_60 (last half) | spread over tallies | quarters | settled | "
              "wall [min] |", "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    per_target = {}
    rows = [(r[0], r) for r in results] + [(r[0], r) for r in longer]
    for key, (_, label, seed, rep, info, cfg) in rows:
        half = _last_half(rep)
        per_target.setdefault(key, []).append(half)
        d_min = Sampler(cfg, resolve_target(cfg)).min_diameter_m
        formed = info.get("num_formed_regolith", 0) + info.get("num_formed_bedrock", 0)
        reg = f"{100 * info['num_formed_regolith'] / formed:.0f} %" if formed else "one layer"
        q = " / ".join(f"{x['mean']:.3f}" for x in rep["quarters"])
        lines.append(f"| {key} | {seed} | {d_min:.4f} | {info['num_impacts']} | {info['num_craters']} | "
                     f"{info.get('num_untracked', 0)} | {reg} | {info['num_skipped']} | {half.mean():.3f} | "
                     f"{half.std(ddof=1):.3f} | {q} | {'yes' if rep['settled'] else 'no'} | "
                     f"{info['timings_s'].get('wall', info['timings_s']['total']) / 60:.0f} |")
    lines += [""] + ([" ".join(notes), ""] if notes else [])
    lines += ["| run | R_10_60, mean of the seeds | spread between seeds | Gault | verdict (band) |",
              "|---|---|---|---|---|"]
    labels = {key: label for key, label, _ in TARGETS}
    for k, halves in per_target.items():
        means = np.array([h.mean() for h in halves])
        level = means.mean()
        verdict = "within" if band[0] <= level <= band[1] else ("above" if level > band[1] else "below")
        spread = f"{np.ptp(means):.3f}" if means.size > 1 else "one seed"
        lines.append(f"| {labels.get(k, k)} | {level:.3f} | {spread} | {gault:.3f} | {verdict} |")
    level = {k: float(np.mean([h.mean() for h in v])) for k, v in per_target.items()}
    settled = {k: [r[3]["settled"] for r in results + longer if r[0] == k] for k in per_target}
    lines += ["", f"At the same exposure the one-layer reading gives R_10_60 = {level['one-layer']:.3f} "
              f"({level['one-layer'] / gault:.1f} times Gault's) and the two layers {level['two-layer']:.3f} "
              f"({level['two-layer'] / gault:.1f} times). The default is the stored input's two layers: that input "
              "is the one stored with Gault's counts for this test, and it is the reading whose level is near "
              "Gault's (the one-layer surface's bins all lie at more than twice Gault's R; table below). "
              + "At the default exposure the two-layer level has settled in "
              f"{sum(settled['two-layer'])} of {len(settled['two-layer'])} runs (settled: the last quarter's mean "
              "within the quarter scatters of the third's; a run that is not has its last quarter above the third), "
              f"and the one-layer level in {sum(settled['one-layer'])} of {len(settled['one-layer'])}."
              + ("" if not longer else " Other runs: " + "; ".join(
                  f"{k}: {level[k]:.3f} ({'settled' if all(settled[k]) else 'not settled'})"
                  for k in per_target if k not in ("two-layer", "one-layer")) + ".")]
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
