"""Paper Fig. 3: do the ejecta of a 930 km basin erase the craters near it?

MRF15 Fig. 3 (Section 2.3.3) shows a heavily cratered surface hit by an Orientale-sized
crater (D = 930 km): with the ejecta-blanketing diffusion off, the pre-existing craters
beneath the proximal blanket survive, merely draped by ejecta; with it on
(``K_d = 2.5 b_e l_px``, integrated for one time unit) they are degraded or erased.

This script repeats the experiment of ``scripts/orientale.py`` (whose impactor, grid and
transient-radius functions it imports) with every pre-crater tagged
(:func:`ctem.tags.tag_crater`), so that the tally (:func:`ctem.tally.tally`,
``mode="measure"``, the paper's countability curves, threshold 0.5) measures each
pre-crater's depth ratio R_d, its R_sigma and p-score before the basin and after it.
The same pre-cratered surface and the same 20 ray reaches are used for every case:

* ``off``: ``soften_factor = 0`` (no blanketing diffusion);
* ``on``: ``soften_factor = 2.5``, the paper's stated constant (the default);
* ``x10``: ``soften_factor = 25``, a sensitivity experiment (the Sinus Medii validation
  found the stated constant erases small craters too slowly; docs/validation.md).

Pre-craters are binned by the distance of their centres from the basin centre in basin
radii R (periodic minimum image): 1-1.5 R, 1.5-2 R, 2-3 R, > 3 R. Craters centred inside
the rim are excluded (the basin excavates them). The figure
``docs/figures/fig3_basin_erasure.png`` shows the shaded relief of the three cases with
the countable pre-craters circled, and the countable fraction against distance.

Stage order per crater, as the engine's (docs/architecture.md): mean plane and form
(rim uplift raises older craters' baselines), ejecta with blanketing diffusion, tagging
(cookie cutting, ratio 1), slope collapse. This is a Python loop over the wrappers, not
the compiled loop of ``ctem.run``. Nothing is tuned.

Run: ``.venv/bin/python scripts/fig3_basin_erasure.py [--grid N] [--pixel-km P] [--craters N]``
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "scripts"))

import orientale  # noqa: E402  (the terrain helper's Orientale experiment: impactor, constants)

FIGURE = ROOT / "docs" / "figures" / "fig3_basin_erasure.png"
#: The cases: label -> soften_factor K_d / (b_e l_px) [dimensionless per unit time].
CASES = {"off": 0.0, "on": 2.5, "x10": 25.0}
#: Distance bins from the basin centre in basin radii (lower edges inclusive).
BIN_EDGES_R = (1.0, 1.5, 2.0, 3.0, np.inf)
BIN_LABELS = ("1-1.5 R", "1.5-2 R", "2-3 R", "> 3 R")


def transient_radius_m(diameter_m, transition_diameter_m):
    """Transient radius of a final crater [m]: ``R / 1.25`` for simple craters (MRF15 Eq. 9),
    the inverse of Eq. 10 (:func:`orientale._transient_radius_m`) for complex ones."""
    from ctem import scaling

    if diameter_m <= transition_diameter_m:
        return diameter_m / 2.0 / scaling.SIMPLE_TO_TRANSIENT_RATIO
    return orientale._transient_radius_m(diameter_m, transition_diameter_m)


def copy_layers(layers):
    """A deep copy of :class:`ctem.tags.TagLayers` (its arrays copied)."""
    return dataclasses.replace(layers, **{f.name: getattr(layers, f.name).copy()
                                          for f in dataclasses.fields(layers)
                                          if isinstance(getattr(layers, f.name), np.ndarray)})


def impact(surface, layers, x_m, y_m, form, blanket, crater_id, *, rng, soften_factor, ray_reach_m=None):
    """Form one tagged crater with its ejecta; modifies `surface` and `layers` in place.

    Returns the :class:`ctem.ejecta.EmplacementReport` of its ejecta.
    """
    from ctem import degradation, ejecta, morphology
    from ctem.tags import tag_crater

    plane = morphology.form_crater(surface, x_m, y_m, form, tag_id=layers.tag_id,
                                   tag_baseline_m=layers.tag_baseline_m)
    report = ejecta.emplace_ejecta(surface, x_m, y_m, blanket, rng=rng, soften_factor=soften_factor,
                                   ray_reach_m=ray_reach_m)
    tag_crater(layers, surface.elevation_m, pixel_size_m=surface.pixel_size_m, x_m=x_m, y_m=y_m,
               diameter_m=form.diameter_m, crater_id=crater_id, plane=plane)
    degradation.collapse_slopes(surface, x_m=x_m, y_m=y_m, reach_m=form.diameter_m)
    return report


def tagged_cratered_surface(grid, pixel_m, num_craters, *, d_min_m=8e3, d_max_m=200e3, rng,
                            num_layers=10, soften_factor=2.5):
    """The heavily cratered pre-surface with every crater tagged (ids 1..num_craters).

    Diameters follow ``N(>D) ~ D^-2`` between `d_min_m` and `d_max_m` (as
    :func:`orientale.cratered_surface`), centres uniform on the periodic grid.

    Returns
    -------
    surface : ctem.surface.Surface
    layers : ctem.tags.TagLayers
    xy_m : (num_craters, 2) ndarray
        Centres [m].
    diameter_m : (num_craters,) ndarray
    """
    from ctem import ejecta, morphology, scaling
    from ctem.surface import Surface
    from ctem.tags import TagLayers

    table = ejecta.ejecta_table(0.55)
    dtr = float(scaling.transition_diameter_m(1.62))
    surface = Surface.flat(grid, pixel_m)
    layers = TagLayers.empty(grid, num_layers=num_layers, max_num_craters=num_craters + 1)
    a, b = d_min_m**-2.0, d_max_m**-2.0
    diameter_m = (a - rng.random(num_craters) * (a - b)) ** -0.5
    xy_m = rng.uniform(0.0, surface.side_m, (num_craters, 2))
    for k in range(num_craters):
        form = morphology.crater_dimensions(float(diameter_m[k]), transition_diameter_m=dtr,
                                            pixel_size_m=pixel_m, side_m=surface.side_m)
        blanket = ejecta.ejecta_blanket(form, transient_radius_m(float(diameter_m[k]), dtr), table)
        impact(surface, layers, xy_m[k, 0], xy_m[k, 1], form, blanket, k + 1, rng=rng,
               soften_factor=soften_factor)
    return surface, layers, xy_m, diameter_m


def basin_cases(surface, layers, *, rng, cases=CASES, diameter_m=orientale.DIAMETER_M):
    """Form the basin at the grid centre once per case, on copies of the pre-surface.

    The 20 ray reaches are drawn once from `rng` and shared by all cases.

    Returns
    -------
    dict
        ``{"form", "blanket", "centre_m", "cases": {label: (surface, layers, report)}}``.
    """
    from ctem import ejecta, morphology, scaling

    dtr = float(scaling.transition_diameter_m(1.62))
    if diameter_m == orientale.DIAMETER_M:
        _, rt_m, _ = orientale.orientale_impact()  # TP2, 15 km/s vertical (orientale.py)
    else:
        rt_m = transient_radius_m(diameter_m, dtr)
    form = morphology.crater_dimensions(diameter_m, transition_diameter_m=dtr,
                                        pixel_size_m=surface.pixel_size_m, side_m=surface.side_m)
    blanket = ejecta.ejecta_blanket(form, rt_m, ejecta.ejecta_table(0.55))
    rays_m = ejecta.draw_ray_reaches_m(blanket, rng=rng)
    centre_m = 0.5 * surface.side_m
    basin_id = int(np.count_nonzero(layers.crater_diameter_m)) + 1  # after the pre-craters
    out = {}
    for label, factor in cases.items():
        s, lay = surface.copy(), copy_layers(layers)
        rep = impact(s, lay, centre_m, centre_m, form, blanket, basin_id, rng=rng,
                     soften_factor=factor, ray_reach_m=rays_m)
        out[label] = (s, lay, rep)
    return {"form": form, "blanket": blanket, "centre_m": centre_m, "basin_id": basin_id,
            "rays_m": rays_m, "cases": out}


def measure_pre_craters(layers, elevation_m, num_pre):
    """Tally (``mode="measure"``, paper curves) restricted to ids 1..num_pre.

    Returns a dict of arrays by pre-crater (index = id - 1): ``countable``, ``r_d``,
    ``r_sigma``, ``p_score``, ``status``.
    """
    from ctem.tally import tally

    res = tally(layers, elevation_m, mode="measure")
    out = {k: np.full(num_pre, np.nan) for k in ("r_d", "r_sigma", "p_score")}
    out["countable"] = np.zeros(num_pre, dtype=bool)
    out["status"] = np.full(num_pre, -1, dtype=np.int64)
    ids = res.crater_id
    sel = (ids >= 1) & (ids <= num_pre)
    idx = ids[sel] - 1
    for key in ("r_d", "r_sigma", "p_score", "countable", "status"):
        out[key][idx] = getattr(res, key)[sel]
    return out


def distance_in_radii(xy_m, centre_m, side_m, radius_m):
    """Periodic (minimum-image) distance of crater centres from the basin centre [basin radii]."""
    d = np.asarray(xy_m, dtype=float) - centre_m
    d -= side_m * np.round(d / side_m)
    return np.hypot(d[:, 0], d[:, 1]) / radius_m


def bin_table(dist_r, before, after):
    """Per distance bin: pre-craters, countable before, countable after per case, mean R_d.

    ``after`` maps a case label to its :func:`measure_pre_craters` dict. The countable
    fraction of a case is (countable before and after) / (countable before); the mean R_d
    is over the craters countable before that are still measured (status 0).
    """
    rows = []
    for lo, hi, label in zip(BIN_EDGES_R[:-1], BIN_EDGES_R[1:], BIN_LABELS):
        inb = (dist_r >= lo) & (dist_r < hi)
        base = inb & before["countable"]
        row = {"bin": label, "lo_r": lo, "hi_r": hi, "num_pre": int(inb.sum()),
               "num_countable_before": int(base.sum()),
               "mean_r_d_before": _nanmean(before["r_d"][base])}
        for case, m in after.items():
            kept = base & m["countable"]
            row[f"num_countable_{case}"] = int(kept.sum())
            row[f"fraction_{case}"] = kept.sum() / base.sum() if base.any() else np.nan
            row[f"mean_r_d_{case}"] = _nanmean(m["r_d"][base & (m["status"] == 0)])
        rows.append(row)
    return rows


def _nanmean(x):
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    return float(x.mean()) if x.size else float("nan")


def experiment(*, grid=1024, pixel_m=orientale.PIXEL_M, num_craters=1000, d_min_m=8e3, d_max_m=200e3,
               seed=2015, cases=CASES, num_layers=10, diameter_m=orientale.DIAMETER_M, verbose=False):
    """Run the whole experiment; return a dict with the table rows and everything plotted."""
    rng = np.random.default_rng(seed)
    t0 = time.perf_counter()
    pre, layers, xy_m, diam_m = tagged_cratered_surface(grid, pixel_m, num_craters, d_min_m=d_min_m,
                                                        d_max_m=d_max_m, rng=rng, num_layers=num_layers)
    t_pre = time.perf_counter() - t0
    before = measure_pre_craters(layers, pre.elevation_m, num_craters)
    basin = basin_cases(pre, layers, rng=rng, cases=cases, diameter_m=diameter_m)
    after = {label: measure_pre_craters(lay, s.elevation_m, num_craters)
             for label, (s, lay, _) in basin["cases"].items()}
    dist_r = distance_in_radii(xy_m, basin["centre_m"], pre.side_m, basin["form"].radius_m)
    rows = bin_table(dist_r, before, after)
    elapsed = time.perf_counter() - t0
    if verbose:
        print(f"pre-surface: {num_craters} craters in {t_pre:.1f} s; total {elapsed:.1f} s")
    return {"grid": grid, "pixel_m": pixel_m, "num_craters": num_craters, "d_min_m": d_min_m,
            "d_max_m": d_max_m, "seed": seed, "cases": dict(cases), "pre": pre, "xy_m": xy_m,
            "diameter_m": diam_m, "dist_r": dist_r, "before": before, "after": after, "rows": rows,
            "basin": basin, "elapsed_s": elapsed,
            "substeps": {k: v[2].num_substeps for k, v in basin["cases"].items()}}


def markdown_table(rows, cases):
    """The bin table as markdown: countable counts (fraction) and mean R_d per case."""
    head = ["distance from basin centre", "pre-craters", "countable before (mean R_d)"]
    head += [f"countable after, {c} (K_d = {f:g} b_e l_px)" for c, f in cases.items()]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        cells = [r["bin"], str(r["num_pre"]), f"{r['num_countable_before']} ({r['mean_r_d_before']:.3f})"]
        for c in cases:
            frac = r[f"fraction_{c}"]
            cells.append(f"{r[f'num_countable_{c}']} = {100 * frac:.0f} % (R_d {r[f'mean_r_d_{c}']:.3f})"
                         if np.isfinite(frac) else "-")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def make_figure(out, path=FIGURE):
    """Shaded relief of each case with countable pre-craters circled, and fraction vs distance."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import LightSource

    cases = list(out["basin"]["cases"])
    ls = LightSource(azdeg=300, altdeg=30)
    side_km = out["pre"].side_m / 1e3
    fig, axes = plt.subplots(1, len(cases) + 1, figsize=(4.6 * (len(cases) + 1), 4.9))
    r_km = out["basin"]["form"].radius_m / 1e3
    c_km = out["basin"]["centre_m"] / 1e3
    outside = out["dist_r"] >= 1.0
    for ax, label in zip(axes, cases):
        s = out["basin"]["cases"][label][0]
        ax.imshow(ls.hillshade(s.elevation_m, vert_exag=5, dx=1, dy=1), cmap="gray", origin="lower",
                  extent=(0, side_km, 0, side_km))
        keep = outside & out["after"][label]["countable"]
        for (x, y), d in zip(out["xy_m"][keep] / 1e3, out["diameter_m"][keep] / 1e3):
            ax.add_patch(plt.Circle((x, y), d / 2, fill=False, color="tab:orange", lw=0.7))
        for k in (1.0, 2.0, 3.0):
            ax.add_patch(plt.Circle((c_km, c_km), k * r_km, fill=False, color="tab:cyan", lw=1.0, ls="--"))
        ax.set_xlim(0, side_km)
        ax.set_ylim(0, side_km)
        ax.set_title(f"{label}: K_d = {out['cases'][label]:g} b_e l_px\n"
                     f"{int(keep.sum())} countable pre-craters beyond R", fontsize=9)
        ax.set_xlabel("x [km]")
    axes[0].set_ylabel("y [km]")
    ax = axes[-1]
    mids = [0.5 * (r["lo_r"] + min(r["hi_r"], 3.5)) for r in out["rows"]]
    for label, marker in zip(cases, "os^v"):
        ax.plot(mids, [r[f"fraction_{label}"] for r in out["rows"]], marker=marker,
                label=f"{label} ({out['cases'][label]:g})")
    ax.set_xticks(mids, [r["bin"] for r in out["rows"]])
    ax.set_ylim(0, 1.05)
    ax.set_xlabel("distance of the pre-crater from the basin centre")
    ax.set_ylabel("countable after / countable before")
    ax.set_title("pre-craters still countable", fontsize=9)
    ax.legend(title="blanketing diffusion", fontsize=8)
    fig.suptitle(f"D = {2 * r_km:.0f} km basin on {out['grid']}$^2$ px at {out['pixel_m'] / 1e3:g} km/px, "
                 f"{out['num_craters']} tagged pre-craters of {out['d_min_m'] / 1e3:g}-{out['d_max_m'] / 1e3:g} km"
                 " (circles: 1, 2, 3 R)", fontsize=10)
    from ctem.io import save_figure

    return save_figure(fig, path, dpi=90)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--grid", type=int, default=1024)
    parser.add_argument("--pixel-km", type=float, default=orientale.PIXEL_M / 1e3)
    parser.add_argument("--craters", type=int, default=1000)
    parser.add_argument("--d-min-km", type=float, default=8.0)
    parser.add_argument("--seed", type=int, default=2015)
    parser.add_argument("--figure", default=str(FIGURE))
    args = parser.parse_args(argv)
    out = experiment(grid=args.grid, pixel_m=args.pixel_km * 1e3, num_craters=args.craters,
                     d_min_m=args.d_min_km * 1e3, seed=args.seed, verbose=True)
    print(markdown_table(out["rows"], out["cases"]))
    print("diffusion sub-steps:", out["substeps"])
    print(make_figure(out, args.figure))


if __name__ == "__main__":
    os.environ.setdefault("MPLBACKEND", "Agg")
    main()
