"""Paper Fig. 1: cookie cutting of two 1 km craters by a 2.48 km crater.

1000 x 1000 px at 6 m/px, lunar gravity (1.62 m/s^2), target density 2700 kg/m^3: two
1.0 km craters (one at the centre, one offset to the left), then a 2.48 km crater at the
centre, formed with :mod:`ctem.morphology` (the v1.1 parabolic form, with rim blending),
tagged with :mod:`ctem.tags` (paper cookie cutting, ratio 1) and tallied with
:mod:`ctem.tally`. The final diameters are given directly (the caption's impactors,
76.7 m and 200 m at 15 km/s, scale to them).

The caption says the offset crater is 100 m left of centre, but the 2.48 km crater's
tagged disk (radius 1.05 x 1.24 km = 1.302 km) then covers the whole 1 km crater (disk
radius 0.525 km): any offset below 0.777 km erases it. The figure shows a partial cut,
so the offset used here is 1.0 km (an assumption; say so wherever this is shown).

Run: ``.venv/bin/python scripts/fig1_cookie_cut.py`` (writes docs/figures/fig1_cookie_cut.png).
"""

from pathlib import Path

GRID = 1000
PIXEL_M = 6.0
GRAVITY_M_S2 = 1.62
OFFSET_M = 1000.0
SMALL_D_M = 1000.0
LARGE_D_M = 2480.0
FIGURE = Path(__file__).resolve().parents[1] / "docs" / "figures" / "fig1_cookie_cut.png"


def simulate(*, offset_m=OFFSET_M, blend_factor=None, blend_exponent=None):
    """Form the three craters; return the surfaces and tallies after stages A and B.

    ``blend_factor`` overrides the rim-blending zone of the crater form (v1.1 ``RIMFAC``
    = 1.5 R; 1.0 switches the blending off); ``blend_exponent`` its weight's exponent
    (default :data:`ctem.morphology.RIM_BLEND_EXPONENT` = 20, the 2024 code; v1.1: 2).
    """
    import dataclasses

    from ctem import morphology, scaling
    from ctem.surface import Surface
    from ctem.tags import TagLayers, tag_crater
    from ctem.tally import tally

    surface = Surface.flat(GRID, PIXEL_M)
    layers = TagLayers.empty(GRID, num_layers=10, max_num_craters=3)
    d_tr = float(scaling.transition_diameter_m(GRAVITY_M_S2))
    centre_m = GRID * PIXEL_M / 2
    craters = [(centre_m, centre_m, SMALL_D_M), (centre_m - offset_m, centre_m, SMALL_D_M),
               (centre_m, centre_m, LARGE_D_M)]
    out = {}
    for cid, (x, y, d) in enumerate(craters, start=1):
        form = morphology.crater_dimensions(d, transition_diameter_m=d_tr, pixel_size_m=PIXEL_M,
                                            side_m=surface.side_m)
        if blend_factor is not None:
            form = dataclasses.replace(form, blend_factor=blend_factor)
        if blend_exponent is not None:
            form = dataclasses.replace(form, blend_exponent=blend_exponent)
        plane = morphology.form_crater(surface, x, y, form, tag_id=layers.tag_id,
                                       tag_baseline_m=layers.tag_baseline_m)
        tag_crater(layers, surface.elevation_m, pixel_size_m=PIXEL_M, x_m=x, y_m=y,
                   diameter_m=d, crater_id=cid, plane=plane)
        if cid == 2:
            out["A"] = (surface.elevation_m.copy(), tally(layers, surface.elevation_m, mode="remove"))
    out["B"] = (surface.elevation_m.copy(), tally(layers, surface.elevation_m, mode="remove"))
    out["craters"] = craters
    return out


def make_figure(v11, out, path=FIGURE):
    """Save the three-panel figure (countable craters circled in white, p-scores noted):
    stage A, stage B with v1.1's rim blending (exponent 2), stage B with our default (20)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ctem.hillshade import hillshade

    fig, axes = plt.subplots(1, 3, figsize=(15, 5.4))
    lo, hi = 250, 750  # the central 3 km
    panels = [("A", out["A"], "A) two 1 km craters"),
              ("B", v11["B"], "B) + 2.48 km crater, v1.1 rim blending (w^2)"),
              ("B", out["B"], "B') same, default rim blending (w^20, CTEM 2024)")]
    for ax, (key, (z, res), title) in zip(axes, panels):
        ax.imshow(hillshade(z, PIXEL_M, elevation_deg=30.0)[lo:hi, lo:hi], cmap="gray", origin="upper",
                  extent=(lo * PIXEL_M / 1e3, hi * PIXEL_M / 1e3, hi * PIXEL_M / 1e3, lo * PIXEL_M / 1e3))
        for cid, ok, p in zip(res.crater_id, res.countable, res.p_score):
            x, y, d = out["craters"][cid - 1]
            if ok:
                ax.add_patch(plt.Circle((x / 1e3, y / 1e3), d / 2e3, fill=False, color="white", lw=1.5))
            if res.n_pixels[cid - 1] > 0:
                ax.text(x / 1e3, y / 1e3 + d / 2e3 + 0.1, f"p={p:.2f}", color="yellow",
                        ha="center", fontsize=8)
        ax.set_title(f"{title}\ncountable: {int(res.countable.sum())} of {res.crater_id.size}", fontsize=9)
        ax.set_xlabel("x [km]")
        ax.set_ylabel("y [km]")
    fig.suptitle(f"Cookie cutting (paper Fig. 1; offset {OFFSET_M / 1e3:.1f} km, see text)")
    from ctem.io import save_figure

    return save_figure(fig, path, dpi=110)


def main():
    from ctem.morphology import RIM_BLEND_EXPONENT_V11

    out = simulate()
    v11 = simulate(blend_exponent=RIM_BLEND_EXPONENT_V11)
    for key, res in (("A", out["A"][1]), ("B", out["B"][1]), ("B (v1.1 blending)", v11["B"][1])):
        for cid, n, rd, rs, p, ok in zip(res.crater_id, res.n_pixels, res.r_d, res.r_sigma,
                                         res.p_score, res.countable):
            print(f"{key} crater {cid}: pixels {n}, R_d {rd:.3f}, R_sigma {rs:.2f}, p {p:.2f}, countable {ok}")
    print(make_figure(v11, out))


if __name__ == "__main__":
    main()
