"""Validation section of the simulation runs (issue 6): MRF15 Table 1 and the Sinus Medii test.

Every number is computed when this runs. Table 1: the five calibration surfaces of
:mod:`ctem.sandbox` are drawn exactly as ``ctem sandbox`` draws them (the produced
counts depend only on the draws) and the two small ones are run in full. Sinus Medii
(MRF15 Fig. 8): a reduced domain (the paper's 3.6 m/px on 256^2 instead of 2000^2) is
bombarded with ``N(>D_i) ~ D_i^-3.25`` impactors on dry soil, and the countable craters
of 10-40 m are followed tally by tally. Figures: ``docs/figures/sinus_medii_*.png``.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))
FIGURES = ROOT / "docs" / "figures"


def _table1():
    from ctem.run import drawn_diameters, simulate
    from ctem.sandbox import PAPER_TABLE1, sandbox_config

    rows = []
    for name, terrain, grid, d_min, produced, counted, density in PAPER_TABLE1:
        cfg = sandbox_config(terrain, grid, crater_density_per_m2=density, seed=1)
        d = drawn_diameters(cfg)
        ours = int((d >= 0.999 * d_min).sum())
        countable = ""
        if grid <= 500:
            res = simulate(cfg, progress=False)
            t = res.truth
            countable = str(int(((t["diameter_m"] >= 0.999 * d_min) & t["countable"]).sum()))
        rows.append((name, grid, cfg.surface.pixel_size_m, d_min, d_min / cfg.surface.pixel_size_m, produced,
                     ours, (ours - produced) / np.sqrt(produced), counted, countable, d.size))
    return rows


def _blanketing_sensitivity(grid=256, num_impacts=400_000, factors=(2.5, 25.0)):
    """Mean R of countable 10-60 m craters at the end of the Sinus Medii test for several
    blanketing-diffusion constants (an experiment on the sensitivity, not a fit)."""
    import dataclasses

    from ctem.config import RunSection, TallyConfig
    from ctem.rplot import rplot_table
    from ctem.run import simulate
    from ctem.sandbox import sinus_medii_config

    out = []
    for factor in factors:
        cfg = sinus_medii_config(grid=grid, num_impacts=num_impacts, seed=1)
        cfg = cfg.replace(run=RunSection(seed=1, progress=False, batch_size=50_000),
                          tally=TallyConfig(cadence=2000, min_cadence=2000),
                          ejecta=dataclasses.replace(cfg.ejecta, soften_factor=factor))
        t = simulate(cfg).truth
        rp = rplot_table(t.loc[t["countable"], "diameter_m"], cfg.surface.side_m**2)
        rp = rp[(rp["bin_low_m"] >= 10.0) & (rp["bin_high_m"] <= 65.0)]
        out.append((factor, float(rp["r"].mean())))
    return out


def _sinus_medii(grid=256, num_impacts=400_000):
    from ctem import datasets
    from ctem.config import RunSection, TallyConfig
    from ctem.rplot import plot_rplot
    from ctem.run import simulate
    from ctem.sandbox import sinus_medii_config

    cfg = sinus_medii_config(grid=grid, num_impacts=num_impacts, seed=1)
    cfg = cfg.replace(run=RunSection(seed=1, progress=False, batch_size=50_000),
                      tally=TallyConfig(cadence=2000, min_cadence=2000))
    series = []

    def on_tally(pos, state, res):
        d = state.layers.crater_diameter_m[res.crater_id]
        small = (d >= 10.0) & (d < 40.0)
        series.append((pos, int((res.countable & small).sum()), int(small.sum())))

    t0 = time.perf_counter()
    res = simulate(cfg, on_tally=on_tally)
    wall = time.perf_counter() - t0
    area = cfg.surface.side_m**2
    t = res.truth
    gault = datasets.sinus_medii_binned()
    # counting area implied by the binned file: n D^3 / (R (b2 - b1)) with sqrt(2) bins centred on D
    width = gault["diameter_m"] * (2**0.25 - 2**-0.25)
    ok = (gault["r"] > 0) & (gault["n"] > 0)
    gault.attrs["area_m2"] = float(np.median((gault["n"] * gault["diameter_m"] ** 3 / (gault["r"] * width))[ok]))
    plot_rplot({"CTEM produced": (t["diameter_m"].to_numpy(), area),
                "CTEM countable": (t.loc[t["countable"], "diameter_m"].to_numpy(), area)},
               FIGURES / "sinus_medii_rplot.png", reference={"Gault (1970) Sinus Medii": gault},
               title=f"Sinus Medii test: {grid}^2 px at 3.6 m/px, {num_impacts} impacts, dry soil")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ctem.io import save_figure

    s = np.array(series, dtype=float)
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(s[:, 0], s[:, 2] / area * 1e6, color="tab:red", label="produced, 10-40 m")
    ax.plot(s[:, 0], s[:, 1] / area * 1e6, color="tab:blue", label="countable, 10-40 m")
    ax.set_xlabel("impacts")
    ax.set_ylabel("craters per km^2")
    ax.set_yscale("log")
    ax.legend()
    ax.grid(alpha=0.3)
    save_figure(fig, FIGURES / "sinus_medii_equilibrium.png", dpi=110)
    return cfg, res, s, wall, gault


def section() -> str:
    """Markdown section; every number is computed here."""
    FIGURES.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    rows = _table1()
    t_table = time.perf_counter() - t0
    lines = [
        "## Simulation runs: the calibration surfaces (MRF15 Table 1)",
        "",
        "The paper gives no box width; `ctem.sandbox.implied_geometry` derives it from Table 1 "
        "(area = produced / (density x fraction of the population at or above the smallest counted "
        "crater)) and the presets use the rounded pixel sizes. Produced counts are drawn with seed 1 "
        "exactly as `ctem sandbox` draws them; the difference is in units of the Poisson sigma "
        "sqrt(N_paper). The paper's 'counted' is a human's count; ours is the engine's countable "
        "tally (p >= 0.5, all layers measured in `measure` mode), shown for the surfaces run in full here.",
        "",
        "| surface | grid | px [mm] | smallest counted [cm] ([px]) | produced (paper) | produced (ours) | "
        "(ours - paper)/sigma | counted (paper, human) | countable (ours) | all craters (ours) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, grid, px, dmin, dpx, prod, ours, z, counted, countable, total in rows:
        lines.append(f"| {name} | {grid}^2 | {px * 1e3:.2f} | {dmin * 100:.2f} ({dpx:.1f}) | {prod} | {ours} | "
                     f"{z:+.1f} | {counted} | {countable or 'not run here'} | {total} |")
    worst = max(abs(r[7]) for r in rows)
    lines += ["", f"Largest deviation: {worst:.1f} sigma ({t_table:.0f} s to draw and run).", ""]
    cfg, res, s, wall, gault = _sinus_medii()
    half = s[s[:, 0] >= s[-1, 0] / 2]
    third = len(half) // 2
    early, late = half[:third, 1].mean(), half[third:, 1].mean()
    slope = np.polyfit(half[:, 0], half[:, 1], 1)[0] * s[-1, 0] / max(half[:, 1].mean(), 1)
    prod_growth = (s[-1, 2] - half[0, 2]) / max(half[0, 2], 1)
    t = res.truth
    area = cfg.surface.side_m**2
    from ctem.rplot import rplot_table

    rp = rplot_table(t.loc[t["countable"], "diameter_m"], area)
    rp = rp[(rp["bin_low_m"] >= 9.0) & (rp["bin_high_m"] <= 90.0)]
    g = gault[(gault["diameter_m"] >= 9.0) & (gault["diameter_m"] <= 90.0)]
    lines += [
        "## Simulation runs: the Sinus Medii equilibrium test (MRF15 Sec. 2.4, Fig. 8)",
        "",
        f"{cfg.surface.grid_size}^2 px at {cfg.surface.pixel_size_m} m/px (the paper: 2000^2), dry soil "
        f"(mu 0.41, K1 0.24, Ybar 0.18 MPa), {res.num_impacts} impactors with N(>D_i) ~ D_i^-3.25 from "
        f"{cfg.impactors.min_diameter_m:.3g} to {cfg.impactors.max_diameter_m:.3g} m at the lunar main-belt "
        f"speeds, tallies every 2000 impacts in `remove` mode ({wall:.0f} s; {res.state.num_craters} craters "
        f"formed, {res.state.num_skipped} below the resolution skipped).",
        "",
        f"Countable craters of 10-40 m over the second half of the run: {early:.0f} (first part) and "
        f"{late:.0f} (second part), a relative trend of {slope:+.2f} per run length (Poisson scatter "
        f"of one tally about {1 / np.sqrt(max(late, 1)):.2f}), while the produced craters of those sizes grew "
        f"by {100 * prod_growth:.0f} %"
        + (": once the countable density reaches equilibrium it no longer rises (no secular increase)."
           if abs(slope) < 0.1 * prod_growth + 2 / np.sqrt(max(late, 1)) else
           ": the countable density is still changing; run longer."),
        "",
        f"Gault's binned counts imply a counting area of {gault.attrs['area_m2'] / 1e6:.2f} km^2 "
        "(used for their cumulative SFD in the figure).",
        "",
        "| D bin [m] | R countable (ours) | Gault (1970) R near that size |",
        "|---|---|---|",
    ]
    for _, r in rp.iterrows():
        near = g.iloc[int(np.argmin(np.abs(np.log(g["diameter_m"].to_numpy() / r["diameter_mean_m"]))))]
        lines.append(f"| {r['bin_low_m']:.1f}-{r['bin_high_m']:.1f} | {r['r']:.3f} | {near['r']:.3f} "
                     f"(at {near['diameter_m']:.1f} m) |")
    sens = _blanketing_sensitivity(grid=cfg.surface.grid_size)
    g_r = g[(g["diameter_m"] >= 10.0) & (g["diameter_m"] <= 60.0)]["r"].mean()
    lines += ["", "Our equilibrium R of small craters is higher than Gault's Sinus Medii counts, where "
              "the paper reports a close fit. The equilibrium level is set by how fast craters are "
              "erased, and the strongest eraser of small craters here is the ejecta-blanketing "
              "diffusion, whose constant the paper states as K_d = 2.5 b_e l_px (we integrate it for "
              "one time unit with K_d in m^2, as the original `ejecta_soften`). The same run with the "
              "constant multiplied by 10 (an experiment, not a tuning: the default stays 2.5):", "",
              "| soften factor (K_d / (b_e l_px)) | mean R of countable 10-60 m craters | Gault (1970) |",
              "|---|---|---|"]
    for factor, r_mean in sens:
        lines.append(f"| {factor:g} | {r_mean:.3f} | {g_r:.3f} |")
    lines += ["", "So the stated constant, read with SI units, erases small craters too slowly to give "
              "Gault's equilibrium, and a ten times stronger one erases them somewhat too fast: Gault's level "
              "lies between the two. The paper "
              "does not give the time unit of its diffusion step, and its v1.1 code era also had a "
              "box-filter softening of radius 10 b_e / l_px pixels (ctem-as-coded 2.5), which smooths "
              "several times more than the diffusion; either would explain the difference.", "",
              "![Sinus Medii R-plot](figures/sinus_medii_rplot.png)",
              "![Sinus Medii equilibrium](figures/sinus_medii_equilibrium.png)", ""]
    return "\n".join(lines)


if __name__ == "__main__":
    print(section())
