"""The Orientale experiment of MRF15 Figs. 3-4: a 930 km crater on a cratered 2 km/px surface.

Forms a heavily cratered pre-surface (a few thousand power-law craters with the project's
kernels), then a D = 930 km basin at the centre twice: with the ejecta-blanketing
diffusion off and on (``K_d = 2.5 b_e l_px``). Saves the shaded relief and the centre-line
cross-section before and after (``docs/figures/orientale_*.png``) and prints the ejecta
thickness at the rim and the power-law slope of the proximal blanket, to compare with
Fassett et al. (2011): 2.9 km and -2.8.

Grid: 1024 x 1024 px at 2 km/px (2048 km), smaller than the paper's; the blanket is
truncated where it meets its own periodic images (the continuous blanket reaches
2.5 R = 1160 km from the centre, within the 1024 km half-side only along the axes; the
periodic images' ejecta overlap in the corners, which is the periodic-grid answer).

Run: ``.venv/bin/python scripts/orientale.py [--grid N] [--craters N]``
"""

import argparse
import os
import sys

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

from ctem import degradation, ejecta, morphology, scaling  # noqa: E402
from ctem.io import save_figure  # noqa: E402
from ctem.surface import Surface  # noqa: E402

PIXEL_M = 2000.0
DIAMETER_M = 930e3
FASSETT_RIM_THICKNESS_M = 2900.0  # Fassett et al. (2011), MRF15 Eq. 21
FASSETT_SLOPE = -2.8
FIG_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "docs", "figures")


def orientale_impact():
    """Impactor and transient radius for D = 930 km (TP2, 15 km/s vertical, K1 0.22, mu 0.55)."""
    target = scaling.get_target("lunar-hard-rock")
    d_i = float(np.ravel(scaling.impactor_diameter_for_crater_m(DIAMETER_M, 15e3, 90.0, target,
                                                                 thermal_profile="TP2"))[0])
    rt = float(np.ravel(scaling.transient_radius_m(d_i, 15e3, 90.0, target))[0])
    return d_i, rt, target


def _impact(surface, x_m, y_m, diameter_m, table, dtr, *, rng, soften_factor):
    form = morphology.crater_dimensions(diameter_m, transition_diameter_m=dtr, pixel_size_m=surface.pixel_size_m,
                                        side_m=surface.side_m)
    morphology.form_crater(surface, x_m, y_m, form)
    blanket = ejecta.ejecta_blanket(form, diameter_m / 2 / scaling.SIMPLE_TO_TRANSIENT_RATIO
                                    if diameter_m <= dtr else _transient_radius_m(diameter_m, dtr), table)
    ejecta.emplace_ejecta(surface, x_m, y_m, blanket, rng=rng, soften_factor=soften_factor)
    degradation.collapse_slopes(surface, x_m=x_m, y_m=y_m, reach_m=diameter_m)
    return form, blanket


def _transient_radius_m(diameter_m, dtr):
    """Invert MRF15 Eq. 10 (complex craters): D_s = (D D_tr^0.179)^(1/1.179), R_t = D_s / 2.5."""
    ds = (diameter_m * dtr**scaling.COMPLEX_EXPONENT) ** (1.0 / (1.0 + scaling.COMPLEX_EXPONENT))
    return ds / 2.0 / scaling.SIMPLE_TO_TRANSIENT_RATIO


def cratered_surface(n, num_craters, table, dtr, *, rng):
    """A heavily cratered surface: N(>D) ~ D^-2 between 8 and 200 km, as in a highland terrain."""
    s = Surface.flat(n, PIXEL_M)
    u = rng.random(num_craters)
    a, b = 8e3**-2.0, 200e3**-2.0
    diam = (a - u * (a - b)) ** -0.5
    for d in diam:
        x, y = rng.uniform(0, s.side_m, 2)
        _impact(s, x, y, d, table, dtr, rng=rng, soften_factor=ejecta.SOFTEN_FACTOR)
    return s


def run(n=1024, num_craters=3000, seed=2015, save=True):
    rng = np.random.default_rng(seed)
    table = ejecta.ejecta_table(0.55)
    dtr = float(scaling.transition_diameter_m(1.62))
    d_i, rt, _ = orientale_impact()
    pre = cratered_surface(n, num_craters, table, dtr, rng=rng)
    centre_m = 0.5 * pre.side_m
    form = morphology.crater_dimensions(DIAMETER_M, transition_diameter_m=dtr, pixel_size_m=PIXEL_M,
                                        side_m=pre.side_m)
    blanket = ejecta.ejecta_blanket(form, rt, table)
    rays = ejecta.draw_ray_reaches_m(blanket, rng=rng)
    results = {"impactor_diameter_m": d_i, "transient_radius_m": rt, "form": form, "blanket": blanket}
    surfaces = {}
    for label, factor in (("off", 0.0), ("on", ejecta.SOFTEN_FACTOR)):
        s = pre.copy()
        morphology.form_crater(s, centre_m, centre_m, form)
        rep = ejecta.emplace_ejecta(s, centre_m, centre_m, blanket, rng=rng, soften_factor=factor, ray_reach_m=rays)
        degradation.collapse_slopes(s, x_m=centre_m, y_m=centre_m, reach_m=DIAMETER_M)
        surfaces[label] = s
        results[f"substeps_{label}"] = rep.num_substeps
        results[f"deposited_m3_{label}"] = rep.deposited_volume_m3
    # rim thickness and proximal slope of the continuous blanket (1 R .. 2 R)
    r = np.linspace(blanket.radius_m, 2.0 * blanket.radius_m, 60)
    th = blanket.thickness_m(r)
    results["rim_thickness_m"] = float(blanket.thickness_m(blanket.radius_m))
    results["proximal_slope"] = float(np.polyfit(np.log(r / blanket.radius_m), np.log(th), 1)[0])
    results["deposited_to_excavated"] = blanket.deposited_to_excavated
    # crater-depth survival beyond the rim (a relief measure): rms of the pre-surface relief
    # removed under the blanket, from 1.1 R to 2 R
    dist = pre.distance_grid_m(centre_m, centre_m)
    ring = (dist > 1.1 * blanket.radius_m) & (dist < 2.0 * blanket.radius_m)
    for label, s in surfaces.items():
        under = s.elevation_m - s.ejecta_thickness_m + pre.ejecta_thickness_m  # terrain beneath the new ejecta
        results[f"relief_rms_m_{label}"] = float(np.std(under[ring] - np.mean(under[ring])))
    results["relief_rms_m_pre"] = float(np.std(pre.elevation_m[ring]))
    if save:
        _figures(pre, surfaces, form)
    return results


def _figures(pre, surfaces, form):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import LightSource

    os.makedirs(FIG_DIR, exist_ok=True)
    ls = LightSource(azdeg=300, altdeg=30)
    side_km = pre.side_m / 1e3
    fig, axes = plt.subplots(1, 3, figsize=(15, 5.2))
    for ax, (title, s) in zip(axes, [("pre-impact", pre), ("diffusion off", surfaces["off"]),
                                     ("diffusion on (K_d = 2.5 b_e l_px)", surfaces["on"])]):
        ax.imshow(ls.hillshade(s.elevation_m, vert_exag=5, dx=1, dy=1), cmap="gray", origin="lower",
                  extent=(0, side_km, 0, side_km))
        ax.set_title(title)
        ax.set_xlabel("x [km]")
    axes[0].set_ylabel("y [km]")
    save_figure(fig, os.path.join(FIG_DIR, "orientale_shaded.png"), dpi=90)
    n = pre.grid_size
    x_km = np.arange(n) * pre.pixel_size_m / 1e3 - side_km / 2
    fig, axes = plt.subplots(2, 1, figsize=(11, 7), sharex=True)
    for ax, label in zip(axes, ("off", "on")):
        ax.plot(x_km, pre.elevation_m[n // 2] / 1e3, color="0.5", lw=1, label="pre-impact")
        ax.plot(x_km, surfaces[label].elevation_m[n // 2] / 1e3, color="k", lw=1, label="post-impact")
        ax.axvline(-form.radius_m / 1e3, ls=":", color="r")
        ax.axvline(form.radius_m / 1e3, ls=":", color="r")
        ax.set_ylabel("elevation [km]")
        ax.set_title(f"centre line, ejecta-blanketing diffusion {label}")
        ax.legend(loc="lower right")
    axes[1].set_xlabel("distance from the basin centre [km]")
    save_figure(fig, os.path.join(FIG_DIR, "orientale_profile.png"), dpi=90)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--grid", type=int, default=1024)
    p.add_argument("--craters", type=int, default=3000)
    p.add_argument("--seed", type=int, default=2015)
    args = p.parse_args(argv)
    res = run(args.grid, args.craters, args.seed)
    print(f"impactor {res['impactor_diameter_m'] / 1e3:.1f} km, transient radius {res['transient_radius_m'] / 1e3:.1f} km")
    print(f"ejecta thickness at the rim: {res['rim_thickness_m'] / 1e3:.2f} km (Fassett et al. 2011: 2.9 km)")
    print(f"proximal blanket power-law slope (R..2R): {res['proximal_slope']:.2f} (Fassett et al. 2011: -2.8)")
    print(f"ejected (in blanket) / excavated volume: {res['deposited_to_excavated']:.3f}")
    print(f"relief rms of the buried terrain 1.1-2 R: pre {res['relief_rms_m_pre']:.0f} m, "
          f"diffusion off {res['relief_rms_m_off']:.0f} m, on {res['relief_rms_m_on']:.0f} m "
          f"({res['substeps_on']} diffusion sub-steps)")


if __name__ == "__main__":
    main()
