"""Validation section: crater tags, cookie cutting and the countability tally (issue 5).

Every number is computed when this runs: the paper's Fig. 1 experiment (with and without
the rim blending of the crater form), the fresh-crater and invariance checks on the
engine's crater form, the cadence check and a reduced storage/timing benchmark. Fig. 2
(sandblasting) is run by ``scripts/fig2_degradation.py`` (minutes); here a short
version of it runs (fewer blocks).
"""

import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]


def _script(name):
    from scripts._load import load_script

    return load_script(name)


def _fresh_and_invariances():
    from ctem import morphology, scaling
    from ctem.surface import Surface
    from ctem.tags import TagLayers, tag_crater
    from ctem.tally import tally

    n, px, d_m = 200, 6.0, 600.0
    d_tr = float(scaling.transition_diameter_m(1.62))
    out = []
    rng = np.random.default_rng(1)
    noise = rng.normal(0.0, 3.0, (n, n))
    for label, tilt, xy in (("flat, centred", (0.0, 0.0), (600.3, 597.1)),
                            ("tilted 0.1/0.05, centred", (0.1, 0.05), (600.3, 597.1)),
                            ("flat, across the corner", (0.0, 0.0), (0.3, 1197.1))):
        rows, cols = np.indices((n, n)) * px
        surface = Surface(elevation_m=tilt[0] * cols + tilt[1] * rows + 50.0, pixel_size_m=px)
        layers = TagLayers.empty(n, num_layers=4)
        form = morphology.crater_dimensions(d_m, transition_diameter_m=d_tr, pixel_size_m=px,
                                            side_m=surface.side_m)
        plane = morphology.form_crater(surface, *xy, form, tag_id=layers.tag_id,
                                       tag_baseline_m=layers.tag_baseline_m)
        tag_crater(layers, surface.elevation_m, pixel_size_m=px, x_m=xy[0], y_m=xy[1],
                   diameter_m=d_m, crater_id=1, plane=plane)
        fresh = tally(layers, surface.elevation_m, mode="measure")
        shift = (int(round((xy[1] - 597.1) / px)), int(round((xy[0] - 600.3) / px)))
        surface.elevation_m += np.roll(noise, shift, axis=(0, 1))
        rough = tally(layers, surface.elevation_m, mode="measure")
        out.append((label, fresh.r_d[0], fresh.sigma_m[0] / fresh.current_depth_m[0],
                    rough.r_d[0], rough.r_sigma[0]))
    return out


def _benchmark(grid=1000, tracked=25_000):
    from ctem.tags import TagLayers, tag_crater
    from ctem.tally import tally

    rng = np.random.default_rng(1)
    layers = TagLayers.empty(grid, num_layers=10, max_num_craters=10 * tracked)
    z = rng.normal(size=(grid, grid))
    u = rng.random(tracked)
    d = 3.0 * (1 - u * (1 - 0.01**2)) ** -0.5
    xy = rng.uniform(0, grid, (tracked, 2))
    t0 = time.perf_counter()
    for k in range(tracked):
        tag_crater(layers, z, pixel_size_m=1.0, x_m=xy[k, 0], y_m=xy[k, 1], diameter_m=d[k],
                   crater_id=10 * k + 1, plane=(0.0, 0.0, 0.0))
    t_tag = (time.perf_counter() - t0) / tracked
    tally(layers, z, mode="measure")
    t0 = time.perf_counter()
    res = tally(layers, z, mode="measure")
    t_tally = time.perf_counter() - t0
    return t_tag, t_tally, int((res.n_pixels > 0).sum()), layers.nbytes


def section() -> str:
    from ctem.tags import TagLayers

    fig1 = _script("fig1_cookie_cut")
    from ctem.morphology import RIM_BLEND_EXPONENT, RIM_BLEND_EXPONENT_V11

    a = fig1.simulate(blend_exponent=RIM_BLEND_EXPONENT_V11)
    b = fig1.simulate()
    c = fig1.simulate(blend_factor=1.0)
    no_blend_path = fig1.make_figure(a, b)
    lines = [
        "## Crater tags, cookie cutting and countability (paper Secs. 2.3.1 and 2.4)",
        "",
        "Tags cover the paper's 1.05 D circle (at least 1 px beyond the rim crest for small "
        "craters); cookie cutting erases craters smaller than the new one (ratio 1, the paper; "
        "v1.1 used 3). R_d, sigma (1/N, paper Eq. 13) and R_sigma follow ctem-as-coded 2.8.",
        "",
        "### Fig. 1: cookie cutting",
        "",
        "1000^2 px at 6 m/px; two 1 km craters (centre, and 1.0 km to the left: the caption's "
        "100 m cannot give a partial cut, since the 2.48 km crater's 1.302 km tag disk covers any "
        "1 km crater within 0.777 km), then a 2.48 km crater at the centre.",
        "",
        "| stage | crater | tagged px | R_d | R_sigma | p | countable |",
        "|---|---|---|---|---|---|---|",
    ]
    for label, res in (("A", b["A"][1]), (f"B (v1.1 blending, w^{RIM_BLEND_EXPONENT_V11:g})", a["B"][1]),
                       (f"B' (default blending, w^{RIM_BLEND_EXPONENT:g})", b["B"][1]),
                       ("B'' (no rim blending)", c["B"][1])):
        for cid, npx, rd, rs, p, ok in zip(res.crater_id, res.n_pixels, res.r_d, res.r_sigma,
                                           res.p_score, res.countable):
            lines.append(f"| {label} | {cid} | {npx} | {rd:.3f} | {rs:.2f} | {p:.2f} | {ok} |")
    lines += [
        "",
        "The centred crater is erased by cookie cutting in every case. The rim blending pulls the "
        "old terrain toward the new crater's plane out to 1.5 R = 1.86 km with the weight "
        "((1.5 R - r)/0.5 R)^p. With v1.1's p = 2 it fills the remaining bowl of the partly cut "
        "offset crater, which becomes uncountable, contradicting the paper's Fig. 1; with the "
        "2024 code's p = 20 (our default, `[degradation] rim_blend_exponent`) the blending is "
        "confined to a thin zone at the new rim and the offset crater stays countable, as the "
        "paper shows and as without blending.",
        "",
        f"![Fig. 1]({no_blend_path.relative_to(ROOT / 'docs').as_posix()})",
        "",
        "### Fresh craters and invariances (engine crater form, 600 m at 6 m/px)",
        "",
        "| case | R_d fresh | sigma/depth fresh | R_d roughened | R_sigma roughened |",
        "|---|---|---|---|---|",
    ]
    for label, rd0, s0, rd1, rs1 in _fresh_and_invariances():
        lines.append(f"| {label} | {rd0:.6f} | {s0:.1e} | {rd1:.4f} | {rs1:.4f} |")
    lines += [
        "",
        "(The same 3 m roughening, moved with the crater, is added in each case; a tilt and "
        "the periodic border leave the measures unchanged to the float32 storage of the tags.)",
        "",
        "### Fig. 2: sandblasting (short version)",
        "",
    ]
    fig2 = _script("fig2_degradation")
    t0 = time.perf_counter()
    out = fig2.simulate(blocks=3, coverage_per_block=0.25)
    path2 = fig2.make_figure(out, path=ROOT / "docs" / "figures" / "fig2_degradation_short.png")
    lines += ["| N(>1 m) [km^-2] | R_d | R_sigma | p |", "|---|---|---|---|"]
    for n1, rd, rs, p in zip(out["n_gt_1m_per_km2"], out["r_d"], out["r_sigma"], out["p_score"]):
        lines.append(f"| {n1:.0f} | {rd:.3f} | {rs:.2f} | {p:.2f} |")
    lines += ["", f"({out['num_craters']} craters >= {fig2.MIN_CRATER_PX:g} px with ejecta, "
              f"{time.perf_counter() - t0:.0f} s; the full run is `scripts/fig2_degradation.py`.)",
              "", f"![Fig. 2]({path2.relative_to(ROOT / 'docs').as_posix()})", ""]
    t_tag, t_tally, tracked, nbytes = _benchmark()
    lines += [
        "### Storage and speed",
        "",
        f"A 2000^2 grid with 10 layers and 10^6 crater ids needs "
        f"{TagLayers.estimate_nbytes(2000, 10, 10**6, during_tally=False) / 1e6:.0f} MB of tags, "
        f"at most {TagLayers.estimate_nbytes(2000, 10, 10**6) / 1e9:.2f} GB while tallying "
        "(`benchmarks/bench_tally.py` measures the full size). Here, 1000^2 x 10 layers "
        f"({nbytes / 1e6:.0f} MB) with {tracked} tracked craters: tagging {1e6 * t_tag:.1f} us per "
        f"crater (3-300 px), one tally {t_tally:.2f} s.",
        "",
    ]
    return "\n".join(lines)
