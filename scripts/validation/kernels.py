"""Validation section of the terrain kernels (issue 4): the Orientale experiment (MRF15 Figs. 3-4)."""

import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", ".."))
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

import numpy as np  # noqa: E402

from ctem import morphology, scaling  # noqa: E402


def section() -> str:
    """Markdown section; every number is computed here."""
    import orientale

    res = orientale.run(n=1024, num_craters=1000, seed=2015, save=True)
    dtr = float(scaling.transition_diameter_m(1.62))
    rims = {m: float(morphology.rim_height_m(930e3, dtr, model=m)) for m in morphology.RIM_HEIGHT_MODELS}
    rims10 = {m: float(morphology.rim_height_m(1.0001 * dtr, dtr, model=m)) for m in morphology.RIM_HEIGHT_MODELS}
    form, blanket = res["form"], res["blanket"]
    lines = [
        "## Terrain kernels: the Orientale experiment (MRF15 Figs. 3-4)",
        "",
        f"A D = 930 km crater formed at the centre of a 1024 x 1024 px, 2 km/px periodic grid "
        f"(the paper's pixel size, a smaller grid) cratered first by 1000 craters of 8-200 km "
        f"(N(>D) ~ D^-2), once with the ejecta-blanketing diffusion off and once with "
        f"K_d = 2.5 b_e l_px (`scripts/orientale.py`). Impactor for 930 km with TP2 at 15 km/s "
        f"vertical (K1 0.22, mu 0.55): {res['impactor_diameter_m'] / 1e3:.1f} km (the paper quotes 75 km), "
        f"transient radius {res['transient_radius_m'] / 1e3:.1f} km.",
        "",
        "| quantity | this code | Fassett et al. (2011) |",
        "|---|---|---|",
        f"| ejecta thickness at the rim | {res['rim_thickness_m'] / 1e3:.2f} km | 2.9 km |",
        f"| proximal power-law slope (R to 2R) | {res['proximal_slope']:.2f} | -2.8 |",
        f"| ejected (in blanket) / excavated volume | {res['deposited_to_excavated']:.3f} | - |",
        "",
        "Why they differ: the blanket's volume is normalised to the excavated cavity "
        f"({form.cavity_volume_m3() / 1e9:.3g} km^3 below the pre-impact plane, floor at the Pike depth "
        f"{float(scaling.pike_floor_depth_m(930e3)) / 1e3:.2f} km below the rim crest), and its shape comes "
        "from the ballistic model of Eqs. 1-5; the paper instead tuned the basin ejecta volume "
        "(v1.1 `0.5 * 1.150 * pi * |r2^3 - r1^3|`) to Orientale. The proximal slope is steeper than the "
        "far-field point-source value -(2 + 3 mu / 2) = -2.83 because the gravity term of Eq. 1 slows the "
        "material launched near the transient rim.",
        "",
        f"Rim height of a 930 km crater by model: continuous {rims['continuous'] / 1e3:.2f} km, "
        f"Pike (1977) {rims['pike1977'] / 1e3:.2f} km, as coded {rims['as-coded'] / 1e3:.2f} km; just above "
        f"D_tr = {dtr / 1e3:.2f} km: {rims10['continuous']:.0f} m, {rims10['pike1977']:.0f} m, "
        f"{rims10['as-coded']:.0f} m (the Pike law jumps at D_tr; the default is continuous).",
        "",
        f"Blanketing diffusion: {res['substeps_on']} explicit sub-steps; rms relief of the terrain beneath the "
        f"new ejecta between 1.1 R and 2 R: {res['relief_rms_m_off']:.0f} m with the diffusion off, "
        f"{res['relief_rms_m_on']:.0f} m with it on (pre-impact surface {res['relief_rms_m_pre']:.0f} m; the "
        "new rim uplift is included in both).",
        "",
        "![shaded relief](figures/orientale_shaded.png)",
        "",
        "![centre-line profile](figures/orientale_profile.png)",
        "",
    ]
    return "\n".join(lines)


if __name__ == "__main__":
    print(section())
