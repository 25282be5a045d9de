"""Validation section: MRF15 Fig. 3, craters near a 930 km basin with the blanketing diffusion off and on.

``section()`` runs ``scripts/fig3_basin_erasure.py`` at its full size (1024^2 px at
2 km/px, 1000 tagged pre-craters of 8-200 km; about 15 s), saves
``docs/figures/fig3_basin_erasure.png``, and reports the countable pre-craters by
distance from the basin and by size, and a small coarse-grid run whose corners lie
beyond the basin's longest ray. Every number is computed here; nothing is tuned.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
SIZE_EDGES_KM = (8.0, 16.0, 32.0, 64.0, 200.0)


def _script():
    from scripts._load import load_script

    return load_script("fig3_basin_erasure")


def _size_table(out, lo_r=1.0, hi_r=2.0):
    """Kept fraction of the pre-craters countable before, centred lo_r-hi_r R, by diameter."""
    d_km = out["diameter_m"] / 1e3
    near = (out["dist_r"] >= lo_r) & (out["dist_r"] < hi_r) & out["before"]["countable"]
    cases = list(out["after"])
    lines = ["| diameter | countable before | " + " | ".join(f"kept, {c}" for c in cases) + " |",
             "|" + "---|" * (2 + len(cases))]
    for lo, hi in zip(SIZE_EDGES_KM[:-1], SIZE_EDGES_KM[1:]):
        sel = near & (d_km >= lo) & (d_km < hi)
        cells = [f"{lo:g}-{hi:g} km", str(int(sel.sum()))]
        for c in cases:
            k = int((sel & out["after"][c]["countable"]).sum())
            cells.append(f"{k} ({100 * k / sel.sum():.0f} %)" if sel.any() else "-")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _beyond_reach(mod):
    """Coarse run (512^2 at 16 km/px): pre-craters whose footprint got no basin ejecta."""
    from ctem.tags import footprint_radius_m

    pix = 16e3
    out = mod.experiment(grid=512, pixel_m=pix, num_craters=1500, d_min_m=80e3, d_max_m=240e3, seed=5,
                         num_layers=6)
    pre = out["pre"]
    new = np.zeros(pre.shape, dtype=bool)
    for s, _, _ in out["basin"]["cases"].values():
        new |= (s.ejecta_thickness_m - pre.ejecta_thickness_m) != 0.0
    far = np.array([not new[pre.distance_grid_m(x, y) <= footprint_radius_m(d, pix) + 2 * pix].any()
                    for (x, y), d in zip(out["xy_m"], out["diameter_m"])]) & out["before"]["countable"]
    same = all(np.array_equal(out["after"][c]["r_d"][far], out["after"]["off"]["r_d"][far], equal_nan=True)
               for c in out["after"])
    drift = float(np.max(np.abs(out["after"]["x10"]["r_d"][far] - out["before"]["r_d"][far]))) if far.any() else 0.0
    return out, int(far.sum()), same, drift


def section() -> str:
    from ctem import morphology

    mod = _script()
    blend_p = float(getattr(morphology.CraterForm, "blend_exponent", 2.0))
    out = mod.experiment()
    figure = mod.make_figure(out)
    rows, cases = out["rows"], out["cases"]
    blanket, form = out["basin"]["blanket"], out["basin"]["form"]
    r_km = form.radius_m / 1e3
    by = {r["bin"]: r for r in rows}
    near = [by["1-1.5 R"], by["1.5-2 R"]]
    beyond_blend = [by["1.5-2 R"], by["2-3 R"]]

    def frac(rs, case):
        den = sum(r["num_countable_before"] for r in rs)
        return sum(r[f"num_countable_{case}"] for r in rs) / den if den else float("nan")

    f_off_near, f_on_near, f_x10_near = (frac(near, c) for c in ("off", "on", "x10"))
    f_off_far = frac(beyond_blend, "off")
    # the claim, read as: without diffusion the craters beyond the rim are preserved, with it
    # (stated constant) those near the rim are erased
    reproduced = f_off_far >= 0.9 and f_on_near <= 0.5 * f_off_near
    coarse, num_far, same_far, drift_far = _beyond_reach(mod)

    o = ["## Basin ejecta erase nearby craters (Fig. 3, blanketing diffusion)", ""]
    o += [
        "Script `scripts/fig3_basin_erasure.py` (the experiment of `scripts/orientale.py` with every "
        f"pre-crater tagged). A heavily cratered surface, {out['grid']}^2 px at {out['pixel_m'] / 1e3:g} km/px "
        f"(the paper's 2 km/px; {out['grid'] * out['pixel_m'] / 1e6:g} Mm side), {out['num_craters']} craters "
        f"with N(>D) ~ D^-2 between {out['d_min_m'] / 1e3:g} and {out['d_max_m'] / 1e3:g} km, each formed with "
        "its ejecta (K_d = 2.5 b_e l_px), tagged, and slope-collapsed; then the D = 930 km basin at the centre "
        "(TP2, 15 km/s, K1 0.22, mu 0.55; rim ejecta thickness "
        f"{float(blanket.thickness_m(blanket.radius_m)) / 1e3:.2f} km) three times on copies of that surface, "
        "with the same 20 ray reaches, the blanketing diffusion off (soften factor 0), at the paper's "
        "K_d = 2.5 b_e l_px, and at 10x (25, a sensitivity experiment). The tally (`mode=\"measure\"`, the "
        "paper's p_d, p_sigma curves, threshold 0.5) measures every pre-crater before and after. Distances are "
        f"those of the crater centres from the basin centre, in basin radii R = {r_km:.0f} km; craters centred "
        "inside the rim are left out. A bin's countable count after the basin counts the craters countable "
        "both before and after (percent of those countable before); mean R_d is over the craters countable "
        "before that can still be measured.",
        "",
        mod.markdown_table(rows, cases),
        "",
        f"Diffusion sub-steps: {out['substeps']['on']} at 2.5, {out['substeps']['x10']} at 25. "
        f"Run time {out['elapsed_s']:.0f} s.",
        "",
        f"![Fig. 3 reproduction]({Path(figure).relative_to(ROOT / 'docs').as_posix()})",
        "",
        "The same craters at 1-2 R by size (kept = still countable after the basin):",
        "",
        _size_table(out),
        "",
        "Notes.",
        "",
        f"* With the diffusion off, {100 * f_off_far:.0f} % of the countable pre-craters at 1.5-3 R survive "
        f"(painted over, as in the paper's Fig. 3a-b), and {100 * by['1-1.5 R']['fraction_off']:.0f} % at "
        "1-1.5 R. That bin is the basin's rim-blending zone (v1.1 `RIMFAC`, 1.5 R), where the crater form "
        "pulls the old terrain toward the pre-impact plane with the weight ((1.5 R - r) / 0.5 R)^p "
        f"(`ctem._kernels.stamp.form_crater`; p = {blend_p:g} here, 2 in v1.1, which fills many more of "
        "these craters), and part of it lies under the basin's 1.05 R tag footprint (cookie cutting). "
        "Those losses are the crater form's, not the ejecta's.",
        f"* On this grid every pixel is within the basin's reach (continuous blanket to "
        f"{blanket.continuous_radius_m / 1e3:.0f} km, rays to at most {blanket.max_radius_m / 1e3:.0f} km, "
        f"more than the {out['grid'] * out['pixel_m'] / 2e3:.0f} km half-side), and the > 3 R bin holds only "
        "the corners, so it is small. Beyond the continuous blanket ejecta land only in the 20 rays, so the "
        "erasure there is patchy (the streaks in the relief).",
        f"* Beyond the ejecta's reach nothing changes: on a coarse run ({coarse['grid']}^2 px at "
        f"{coarse['pixel_m'] / 1e3:g} km/px, {coarse['num_craters']} pre-craters of 80-240 km, same basin), "
        f"the {num_far} countable pre-craters whose footprints (+2 px) received no basin ejecta have "
        f"{'identical' if same_far else 'DIFFERENT'} R_d in the three cases, within {drift_far:.1e} of their "
        "values before the basin (the basin's far rim uplift raises elevation and the float32 baselines "
        "alike). `tests/ctem/test_basin_erasure.py` asserts this and the ordering off >= 2.5 > 25 near the rim.",
        "* The erasure depends on the pixel size: K_d = 2.5 b_e l_px makes the diffusion length "
        "sqrt(2.5 b_e l_px) [m] grow with l_px, so the same crater is smoothed more on a coarser grid. The "
        "numbers above are for the paper's 2 km/px.",
        "* The Sinus Medii section finds the stated constant erases *small* craters too slowly to reach "
        "Gault's equilibrium; here, under a basin's kilometre-thick proximal blanket, the same constant "
        "erases most pre-craters of a few pixels. The two are not in conflict: b_e differs by orders of "
        "magnitude between the two regimes.",
        "",
        "**Is the paper's Fig. 3 claim reproduced at the stated constant?** "
        + (f"Yes. With the diffusion off the craters beyond the rim survive ({100 * f_off_far:.0f} % of those "
           f"at 1.5-3 R stay countable); with K_d = 2.5 b_e l_px only {100 * f_on_near:.0f} % of those at 1-2 R "
           f"stay countable, against {100 * f_off_near:.0f} % with it off"
           if reproduced else
           f"No. With the diffusion off {100 * f_off_far:.0f} % of the countable craters at 1.5-3 R survive, "
           f"and with K_d = 2.5 b_e l_px {100 * f_on_near:.0f} % of those at 1-2 R stay countable, against "
           f"{100 * f_off_near:.0f} % with it off")
        + f" (criterion: >= 90 % survive beyond 1.5 R without diffusion, and diffusion at least halves the "
          f"countable fraction at 1-2 R). At 10x, {100 * f_x10_near:.0f} % stay countable at 1-2 R. "
          "The paper's comparison with Fassett et al. (2011) is qualitative (shaded relief), so this is the "
          "direction and size of the effect, not a fit to their infill profile.",
        "",
    ]
    return "\n".join(o)


if __name__ == "__main__":
    print(section())
