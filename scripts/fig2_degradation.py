"""Paper Fig. 2: a 2.5 km test crater degraded by a N(>D) ~ D^-3 bombardment ("sandblasting").

A 2.5 km crater is formed at the centre of a fresh 1000 x 1000 px grid at 6 m/px
(lunar gravity, the ``lunar-hard-rock`` target, 2700 kg/m^3; impactor density
2500 kg/m^3), then impactors with ``N(>D_i) ~ D_i^-3`` and the main-belt lunar impact
speeds (RMS 18.3 km/s; :class:`ctem.production.VelocityDistribution`) are scaled
(:func:`ctem.scaling.scale_impactors`), and formed one by one with the engine's
Python wrappers: crater form (:mod:`ctem.morphology`), tagging (:mod:`ctem.tags`) and
ballistic ejecta with blanketing diffusion (:mod:`ctem.ejecta`). After every block the
tally (``mode="measure"``) records R_d, R_sigma and p of the test crater against the
cumulative density of impactors larger than 1 m, ``N(>1 m)`` per km^2.

Simplifications (stated in the figure): craters smaller than ``MIN_CRATER_PX`` pixels
are not formed (the v1.1 code skipped sub-pixel craters too, and their effect on a
2.5 km crater is small); no slope collapse. This is a Python loop, not the compiled run
loop of ``ctem.run``.

Run: ``.venv/bin/python scripts/fig2_degradation.py [--grid N] [--blocks B]``.
"""

import argparse
import time
from pathlib import Path

import numpy as np

PIXEL_M = 6.0
TEST_D_M = 2500.0
MIN_CRATER_PX = 8.0
FIGURE = Path(__file__).resolve().parents[1] / "docs" / "figures" / "fig2_degradation.png"


def simulate(*, grid=1000, blocks=10, coverage_per_block=0.25, seed=2015, verbose=False):
    """Bombard the test crater; return a dict of per-block arrays."""
    from ctem import ejecta, morphology, production, scaling
    from ctem.surface import Surface
    from ctem.tags import TagLayers, tag_crater
    from ctem.tally import tally

    rng = np.random.default_rng(seed)
    target = scaling.get_target("lunar-hard-rock")
    d_tr = float(scaling.transition_diameter_m(target.gravity_m_s2))
    surface = Surface.flat(grid, PIXEL_M)
    layers = TagLayers.empty(grid, num_layers=10, max_num_craters=1000)
    area_km2 = surface.area_m2 / 1e6
    velocities = production.VelocityDistribution.from_table()
    sfd = production.PowerLawSFD(exponent=3.0, d_min_m=0.25, d_max_m=200.0)
    tables = {}

    def one_crater(x_m, y_m, d_m, transient_d_m, cid):
        form = morphology.crater_dimensions(d_m, transition_diameter_m=d_tr, pixel_size_m=PIXEL_M,
                                            side_m=surface.side_m)
        plane = morphology.form_crater(surface, x_m, y_m, form, tag_id=layers.tag_id,
                                       tag_baseline_m=layers.tag_baseline_m)
        if "t" not in tables:
            tables["t"] = ejecta.ejecta_table(target.mu)
        blanket = ejecta.ejecta_blanket(form, transient_d_m / 2, tables["t"])
        ejecta.emplace_ejecta(surface, x_m, y_m, blanket, rng=rng)
        # Tag after the crater's own ejecta (docs/architecture.md stage order), so the
        # original depth includes its ejecta rim.
        tag_crater(layers, surface.elevation_m, pixel_size_m=PIXEL_M, x_m=x_m, y_m=y_m,
                   diameter_m=d_m, crater_id=cid, plane=plane)

    centre = grid * PIXEL_M / 2
    s0 = scaling.scale_impactors(200.0, 18.3e3, 90.0, target)
    one_crater(centre, centre, TEST_D_M, float(s0["transient_diameter_m"]) * TEST_D_M / float(s0["final_diameter_m"]), 1)
    cid = 1
    n_gt_1m = [0.0]
    first = tally(layers, surface.elevation_m, mode="measure")
    rows = [(first.r_d[0], first.r_sigma[0], first.p_score[0])]
    if verbose:
        print(f"fresh: R_d {rows[0][0]:.3f}, R_sigma {rows[0][1]:.2f}, p {rows[0][2]:.2f}")
    impactors_gt_1m = 0
    t0 = time.perf_counter()
    mean_area_m2 = 3 * np.pi / 4 * (MIN_CRATER_PX * PIXEL_M) ** 2
    per_block = int(coverage_per_block * surface.area_m2 / mean_area_m2)
    for block in range(blocks):
        formed = 0
        while formed < per_block:
            m = 20000
            d_i = sfd.sample(m, rng=rng)
            v = velocities.sample(m, rng=rng)
            ang = production.sample_impact_angles_deg(m, rng=rng)
            xy = rng.uniform(0, surface.side_m, (m, 2))
            sc = scaling.scale_impactors(d_i, v, ang, target, thermal_profile="TP2")
            keep = sc["final_diameter_m"] >= MIN_CRATER_PX * PIXEL_M
            for k in np.nonzero(keep)[0]:
                cid += 1
                layers.ensure_capacity(cid)
                one_crater(xy[k, 0], xy[k, 1], float(sc["final_diameter_m"][k]),
                           float(sc["transient_diameter_m"][k]), cid)
                formed += 1
            impactors_gt_1m += int((d_i > 1.0).sum())
        res = tally(layers, surface.elevation_m, mode="measure")
        n_gt_1m.append(impactors_gt_1m / area_km2)
        rows.append((res.r_d[0], res.r_sigma[0], res.p_score[0]))
        if verbose:
            print(f"block {block + 1}: {cid} craters, N(>1 m) = {n_gt_1m[-1]:.3g} /km^2, "
                  f"R_d {rows[-1][0]:.3f}, R_sigma {rows[-1][1]:.2f}, p {rows[-1][2]:.2f} "
                  f"({time.perf_counter() - t0:.0f} s)")
    rows = np.array(rows)
    return {"n_gt_1m_per_km2": np.array(n_gt_1m), "r_d": rows[:, 0], "r_sigma": rows[:, 1],
            "p_score": rows[:, 2], "num_craters": cid, "elevation_m": surface.elevation_m.copy()}


def make_figure(out, path=FIGURE):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5))
    n = out["n_gt_1m_per_km2"]
    axes[0].plot(n, out["r_d"], "o-", label="$R_d$")
    axes[0].plot(n, out["r_sigma"].clip(-3, None), "s-", label=r"$R_\sigma$ (clipped at -3)")
    axes[0].plot(n, out["p_score"], "^-", label="p-score")
    axes[0].axhline(0.5, color="k", ls=":", lw=1, label="threshold 0.5")
    axes[0].set_xlabel("cumulative impactors N(>1 m) [km$^{-2}$]")
    axes[0].set_title("2.5 km test crater (paper Fig. 2)")
    axes[0].legend(fontsize=8)
    z = out["elevation_m"]
    axes[1].imshow(z, cmap="gray")
    axes[1].set_title(f"final DEM ({out['num_craters']} craters >= {MIN_CRATER_PX:g} px)")
    from ctem.io import save_figure

    return save_figure(fig, path, dpi=110)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--grid", type=int, default=1000)
    parser.add_argument("--blocks", type=int, default=14)
    parser.add_argument("--coverage-per-block", type=float, default=0.5)
    args = parser.parse_args(argv)
    out = simulate(grid=args.grid, blocks=args.blocks, coverage_per_block=args.coverage_per_block,
                   verbose=True)
    print(make_figure(out))


if __name__ == "__main__":
    main()
