"""The lunar highlands study (MRF15 Sec. 3): run the ensembles, draw the fast path, write the docs.

    python scripts/lunar_study.py ensembles [--root DIR]   # the reduced ensembles (resumable)
    python scripts/lunar_study.py fastpath  [--root DIR] [--draws 100000]
    python scripts/lunar_study.py replay    [--root DIR]   # terrain-free draws for Figs. 14 and 17
    python scripts/lunar_study.py docs      [--root DIR]   # docs/lunar-study.md and docs/figures/lunar_*.png

``docs`` reads only what the other steps left in DIR (default ``/work/study_runs``): the
study folders (``ctem study`` run directories and rows), ``fastpath.json`` and
``replay.json``; it states the ensembles' sizes as found. Nothing is tuned to a quoted
number: every setting is the paper's (``ctem.study.configs``).
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from ctem import datasets, production, scaling  # noqa: E402
from ctem.config import describe_all  # noqa: E402
from ctem.io import atomic_write_text, save_figure  # noqa: E402
from ctem.rplot import bin_edge_m, rplot_table  # noqa: E402
from ctem.study import configs, driver, fastpath, results, sequence, stats  # noqa: E402

DOCS = REPO / "docs"
FIGURES = DOCS / "figures"
#: The reduced ensembles run on this machine: folder -> (kind, levels, runs per level, grid).
ENSEMBLES = {
    "regional_250": ("regional", (4e-6, 4.5e-6, 5e-6, 5.5e-6), 40, 250),
    "regional_2000": ("regional", (5e-6,), 8, 2000),
    "global_250": ("global", (1e-6, 5e-6), 8, 250),
    "ebelt_250": ("ebelt", (2e-6, 2.5e-6), 8, 250),
    "ebelt_1000": ("ebelt", (2e-6, 2.5e-6), 8, 1000),
    "regional_500": ("regional", (4e-6, 4.5e-6, 5e-6, 5.5e-6), 40, 500),
}
#: The paper's ensembles (MRF15 Sec. 3: "100-1000 CTEM simulations" per set), for the cost projection.
PAPER_RUNS = {"regional": (6, 1000), "global": (7, 1000), "ebelt": (8, 1000)}
FAST_LEVELS = {"global": configs.STUDY_KINDS["global"].levels_per_km2,
               "ebelt": (1e-6, 1.5e-6, 1.75e-6, 2e-6, 2.25e-6, 2.5e-6, 2.75e-6, 3e-6)}
VARIANTS = ("paper", "as-coded")
REPLAY_LEVELS = (4e-6, 5e-6, 6e-6, 7e-6, 8e-6, 9e-6)
#: The paper's numbers quoted in the issue and MRF15 Secs. 3-4.
PAPER = {
    "regional_none_below": 4e-6, "regional_5e-6": (0.556, 0.024), "global_4e-6": (0.008, 0.0028),
    "global_5e-6": (8, 1000), "first_violating_npf": 9.2e-7, "ebelt_1.75e-6": (0.16, 0.023),
    "ebelt_2.25e-6": (0.0059, 0.008), "observable_gt_90": (0.89, 0.024),
}


def _inputs(root):
    return configs.write_inputs(Path(root) / "inputs")


# ----------------------------------------------------------------------------- steps
def run_ensembles(root, workers=None):
    """Run (or finish) every ensemble of :data:`ENSEMBLES` under `root`."""
    for name, (kind, levels, runs, grid) in ENSEMBLES.items():
        driver.run_study(kind, levels, runs, Path(root) / name, grid_size=grid, workers=workers)


def run_fastpath(root, draws):
    """The terrain-free basin statistics, both basin variants, into ``root/fastpath.json``."""
    out = {}
    geom = configs.study_kind(configs.EBELT_BASIN_GEOMETRY)
    for kind, levels in FAST_LEVELS.items():
        for variant in VARIANTS:
            print(f"fast path {kind} {variant}: {draws} runs x {len(levels)} levels", flush=True)
            out[f"{kind}/{variant}"] = fastpath.basin_statistics(
                levels, draws, kind_name=kind, area_m2=geom.area_m2, allowed=configs.ALLOWED_MEGABASINS[kind],
                megabasin_m=configs.MEGABASIN_DIAMETER_M, basin_variant=variant)
    atomic_write_text(Path(root) / "fastpath.json", json.dumps(out, indent=1, sort_keys=True) + "\n")


def run_replay(root, seeds=150):
    """Produced (not countable) 90.5-128 km craters of regional runs at several levels, and the
    impactors of the 90.5-128 km and > 1200 km craters of global runs at 5e-6 (Fig. 17)."""
    inputs = _inputs(root)
    lo, hi = float(bin_edge_m(stats.REGIONAL_BIN_K)), float(bin_edge_m(stats.REGIONAL_BIN_K + 1))
    reg = configs.study_kind("regional")
    produced = {}
    for level in REPLAY_LEVELS:
        counts = []
        for s in range(seeds):
            cfg = configs.study_config(reg, level, inputs=inputs, seed=1 + s)
            rp = sequence.replay(cfg, level, megabasin_m=configs.MEGABASIN_DIAMETER_M, keep_ranges_m=[(lo, hi)])
            counts.append(int(rp["kept"][0]["diameter_m"].size))
        produced[f"{level:.3e}"] = counts
    glob_kind = configs.study_kind("global")
    fig17 = {"bin": [], "bin_crater": [], "mega": [], "mega_crater": []}
    for s in range(60):
        cfg = configs.study_config(glob_kind, 5e-6, inputs=inputs, seed=1 + s)
        rp = sequence.replay(cfg, 5e-6, megabasin_m=configs.MEGABASIN_DIAMETER_M,
                             keep_ranges_m=[(lo, hi), (configs.MEGABASIN_DIAMETER_M, np.inf)])
        fig17["bin"] += rp["kept"][0]["impactor_diameter_m"].tolist()
        fig17["bin_crater"] += rp["kept"][0]["diameter_m"].tolist()
        fig17["mega"] += rp["kept"][1]["impactor_diameter_m"].tolist()
        fig17["mega_crater"] += rp["kept"][1]["diameter_m"].tolist()
    d = fastpath.draw_runs(5e-6, 60, kind_name="global", area_m2=glob_kind.area_m2,
                           rng=np.random.default_rng(17), megabasin_m=configs.MEGABASIN_DIAMETER_M,
                           basin_variant="as-coded")
    fig17["mega_as_coded"] = d["megabasin_impactor_m"].tolist()
    out = {"seeds": seeds, "produced_90_128": produced, "fig17_seeds": 60, "fig17": fig17}
    atomic_write_text(Path(root) / "replay.json", json.dumps(out) + "\n")


def load_study(folder):
    """Aggregate the finished rows of a study folder (whatever completed), or None."""
    folder = Path(folder)
    sj = folder / driver.STUDY_JSON
    if not sj.is_file():
        return None
    meta = json.loads(sj.read_text())
    rows = [json.loads(p.read_text()) for p in sorted(folder.glob("level_*/run_*.json"))]
    if not rows:
        return None
    levels = sorted({r["level_per_km2"] for r in rows})
    res = results.aggregate(meta["kind"], rows, levels=levels, runs=max(r["index"] for r in rows) + 1,
                            grid_size=meta["grid_size"])
    res["rows"] = rows
    return res


# ----------------------------------------------------------------------------- figures
def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _catalog_r(diameter_m, area_m2):
    t = rplot_table(diameter_m[diameter_m >= 20e3], area_m2)
    return t["diameter_mean_m"].to_numpy() / 1e3, t["r"].to_numpy()


def fig_rplots(study, catalog, area_m2, path, title):
    """Box-and-whisker R-plots (25-75 % box, median, 99 % whiskers) per level, catalog as points."""
    plt = _plt()
    levels = list(study["levels"].values())
    ncol = 2 if len(levels) > 1 else 1
    nrow = math.ceil(len(levels) / ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(5.5 * ncol, 4.2 * nrow), squeeze=False)
    cx, cr = _catalog_r(catalog, area_m2)
    for ax, lv in zip(axes.ravel(), levels):
        boxes = [b for b in lv["rplot_boxes"] if b["bin_low_m"] >= 16e3]
        x = np.array([math.sqrt(b["bin_low_m"] * b["bin_high_m"]) / 1e3 for b in boxes])
        for xi, b in zip(x, boxes):
            w = xi * 0.12
            ax.add_patch(plt.Rectangle((xi - w, max(b["q25"], 1e-4)), 2 * w, max(b["q75"] - b["q25"], 1e-9),
                                       fill=False, color="tab:blue"))
            ax.plot([xi - w, xi + w], [b["median"]] * 2, color="tab:blue")
            ax.plot([xi, xi], [max(b["whisker_low"], 1e-4), b["q25"]], color="tab:blue", lw=0.8)
            ax.plot([xi, xi], [b["q75"], b["whisker_high"]], color="tab:blue", lw=0.8)
        ax.plot(cx, cr, "ko", ms=4, label="LOLA catalog")
        ax.axvspan(90.5, 128, color="0.9", zorder=0)
        ax.set(xscale="log", yscale="log", xlim=(15, 4000), ylim=(1e-3, 1.0), xlabel="crater diameter [km]",
               ylabel="R", title=f"N_pf = {lv['level_per_km2']:.2e} km^-2 ({lv['runs']} runs)")
        ax.legend(fontsize=8, loc="lower left")
    for ax in axes.ravel()[len(levels):]:
        ax.set_visible(False)
    fig.suptitle(title)
    save_figure(fig, path, dpi=100)


def fig_fractions(series, path, title, xlabel="N_pf(D_i > 10 km) [km^-2]"):
    """Fraction satisfied against N_pf with error bars; `series`: label -> (x, p, err, style)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for label, (x, p, err, style) in series.items():
        ax.errorbar(np.asarray(x), 100 * np.asarray(p), yerr=100 * np.asarray(err), fmt=style, capsize=3,
                    label=label, ms=5)
    ax.set(xscale="log", xlabel=xlabel, ylabel="runs satisfying the constraint [%]", ylim=(-3, 103), title=title)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    save_figure(fig, path, dpi=100)


def fig_scalecompare(rep, path):
    """Fig. 17: impactor sizes of the 90.5-128 km craters (1 km bins) and the > 1200 km ones (10 km)."""
    plt = _plt()
    f = rep["fig17"]
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4))
    n = rep["fig17_seeds"]
    a.hist(np.asarray(f["bin"]) / 1e3, bins=np.arange(0, 21, 1.0), weights=np.full(len(f["bin"]), 1.0 / n))
    a.set(xlabel="impactor diameter [km]", ylabel="craters per run", title="craters of 90.5-128 km")
    for key, label, c in (("mega", "printed Eqs. 12-14 (engine default)", "tab:blue"),
                          ("mega_as_coded", "as coded (fast path)", "tab:red")):
        v = np.asarray(f[key]) / 1e3
        b.hist(v, bins=np.arange(0, 410, 10.0), weights=np.full(v.size, 1.0 / n), histtype="step", color=c,
               label=f"{label}: median {np.median(v):.0f} km" if v.size else label)
    b.set(xlabel="impactor diameter [km]", ylabel="craters per run", title="craters above 1200 km")
    b.legend(fontsize=8)
    fig.suptitle("Impactors of global runs at N_pf = 5e-6 km^-2 (replayed draws, MRF15 Fig. 17)")
    save_figure(fig, path, dpi=100)


def pi_points():
    """Fig. 18 points ``(label, D_i, pi_2, pi_D)`` at 18.3 km/s (the RMS speed), vertical, rho_t
    2700 kg/m^3; the paper's alternates keep the transient crater of our impactor."""
    t = scaling.get_target("lunar-hard-rock")
    t0 = scaling.Target(name="strengthless", gravity_m_s2=t.gravity_m_s2, density_kg_m3=t.density_kg_m3,
                        k1=t.k1, mu=t.mu, strength_pa=0.0)
    v, rho_i = 18.3e3, 2500.0

    def dt_of(di):
        return float(scaling.scale_impactors(di, v, 90.0, t0, thermal_profile="TP1")["transient_diameter_m"])

    d100 = float(scaling.impactor_diameter_for_crater_m(100e3, v, 90.0, t0))
    d1200 = {var: float(scaling.impactor_diameter_for_crater_m(1200e3, v, 90.0, t0, thermal_profile="TP1",
                                                               basin_variant=var)) for var in VARIANTS}
    pts = [("100 km crater", d100, dt_of(d100))]
    pts += [(f"1200 km, TP1, {var}", d1200[var], dt_of(d1200[var])) for var in VARIANTS]
    pts += [("paper alternate 100 km", 2.2e3, dt_of(d100)), ("paper alternate 1200 km", 155e3, dt_of(d1200["paper"]))]
    return [(label, di, 1.61 * t.gravity_m_s2 * di / v**2,
             dt * (t.density_kg_m3 / (rho_i * math.pi / 6.0 * di**3)) ** (1.0 / 3.0)) for label, di, dt in pts]


PI_MATERIALS = ("wet-soil", "dry-soil", "sand", "water", "lunar-hard-rock")


def line_pi_d(name, pi2):
    """pi_D of the gravity-regime scaling of material preset `name` at `pi2` (MRF15 Eq. 6 with
    Ybar = 0; the engine's D_t of a 1 m, 2500 kg/m^3 impactor at the speed giving `pi2`)."""
    t = scaling.get_target(name)
    pi2 = np.asarray(pi2, dtype=float)
    v = np.sqrt(1.61 * t.gravity_m_s2 * 1.0 / pi2)
    t0 = scaling.Target(name=name, gravity_m_s2=t.gravity_m_s2, density_kg_m3=t.density_kg_m3, k1=t.k1,
                        mu=t.mu, strength_pa=0.0)
    dt = 2.0 * scaling.transient_radius_m(1.0, v, 90.0, t0, impactor_density_kg_m3=2500.0)
    return dt * (t.density_kg_m3 / (2500.0 * math.pi / 6.0)) ** (1.0 / 3.0)


def fig_pi(path):
    """Fig. 18: pi_2 against pi_D, with the gravity-regime lines of the material presets."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.5, 4.8))
    pi2 = np.geomspace(1e-6, 1e-2, 50)
    for name in PI_MATERIALS:
        t = scaling.get_target(name)
        ax.plot(pi2, line_pi_d(name, pi2), label=f"{name} (K1 {t.k1}, mu {t.mu})")
    for label, _di, p2, pd in pi_points():
        ax.plot(p2, pd, "^" if "alternate" in label else "o", ms=7, label=label)
    ax.set(xscale="log", yscale="log", xlabel="pi_2 = 1.61 g D_i / v^2", ylabel="pi_D = D_t (rho_t/m_i)^(1/3)",
           title="MRF15 Fig. 18 (18.3 km/s, vertical)")
    ax.legend(fontsize=7)
    ax.grid(True, which="both", alpha=0.3)
    save_figure(fig, path, dpi=100)


# ----------------------------------------------------------------------------- the document
def _pct(p, se=None):
    return f"{100 * p:.1f} %" if se is None else f"{100 * p:.1f} +- {100 * se:.1f} %"


def _table(header, rows):
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    return "\n".join(lines + ["| " + " | ".join(str(c) for c in r) + " |" for r in rows])


def _studies(root):
    found = {}
    for folder in sorted(Path(root).iterdir()):
        if (folder / driver.STUDY_JSON).is_file():
            st = load_study(folder)
            if st is not None:
                found[folder.name] = st
    return found


def _pairs(studies, full="regional_2000"):
    """Paired seeds of the full grid and each reduced grid at the full grid's level."""
    if full not in studies:
        return []
    full_rows = {(r["level_per_km2"], r["seed"]): r for r in studies[full]["rows"]}
    out = []
    for name, st in studies.items():
        if name == full or st["kind"] != "regional":
            continue
        pairs = [(full_rows[(r["level_per_km2"], r["seed"])], r) for r in st["rows"]
                 if (r["level_per_km2"], r["seed"]) in full_rows]
        if pairs:
            out.append((name, st["grid_size"], pairs))
    return out


def write_docs(root):
    """Figures and docs/lunar-study.md from what `root` holds."""
    root = Path(root)
    studies = _studies(root)
    fp = json.loads((root / "fastpath.json").read_text()) if (root / "fastpath.json").is_file() else {}
    rep = json.loads((root / "replay.json").read_text()) if (root / "replay.json").is_file() else None
    hl = datasets.highlands_diameters()["diameter_m"].to_numpy()
    lola = datasets.lola_catalog()["diameter_m"].to_numpy()
    reg_area = configs.study_kind("regional").area_m2
    md = ["# The lunar highlands study (MRF15 Sec. 3)", "",
          "Generated by `scripts/lunar_study.py docs` (do not edit by hand) from the runs that this machine "
          f"completed ({platform.node()}, {platform.machine()}, Python {platform.python_version()}). "
          "Every setting is the paper's (`ctem/study/configs.py`, sources there); nothing was tuned to a "
          "quoted number. Our numbers stand beside the paper's; where they differ, the section says why.", "",
          "## How to run it", "",
          "```",
          "ctem study regional --levels 4e-6,4.5e-6,5e-6,5.5e-6 --runs 1000 --out regional   # the paper's size",
          "ctem study global --levels 5e-7,1e-6,2e-6,3e-6,4e-6,5e-6,6e-6 --runs 1000 --out global --fast-runs 100000",
          "ctem study ebelt --runs 1000 --out ebelt --fast-runs 100000",
          "ctem study regional --levels 5e-6 --runs 40 --grid 500 --out reduced    # reduced: same area, 4x pixels",
          "```", "",
          "Each run is one seed at one level with its own run directory (`DIR/level_<L>/run_<KKKK>`) and a row "
          "(`run_<KKKK>.json`); rerunning the same command after a kill redoes no finished run and gives the same "
          "`results.json` (`tests/ctem/test_study.py` kills one and checks). A progress bar counts the runs. "
          "`--scheduler ADDRESS` sends the runs to any dask.distributed scheduler, e.g. on SLURM with dask-jobqueue:", "",
          "```python",
          "from dask_jobqueue import SLURMCluster           # pip install dask-jobqueue",
          "cluster = SLURMCluster(cores=1, processes=1, memory='4GB', walltime='02:00:00')",
          "cluster.scale(jobs=200)                           # 200 one-core workers",
          "print(cluster.scheduler_address)                  # give it to: ctem study ... --scheduler ADDRESS",
          "```", "",
          "(keep that Python process alive while the study runs; each worker needs this package installed and the "
          "study folder on a shared file system). `scripts/lunar_study.py ensembles|fastpath|replay|docs` reruns "
          "what this page shows.", ""]
    md += _keys_section()
    # --- sizes
    md += ["## Ensembles actually run here", ""]
    rows = []
    for name, st in studies.items():
        k = configs.study_kind(st["kind"])
        px = configs.pixel_size_for_grid_m(k, st["grid_size"])
        for key, lv in st["levels"].items():
            rows.append([name, st["kind"], f"{st['grid_size']}^2 at {px / 1e3:.2f} km/px", key, lv["runs"],
                         f"{lv['mean_num_impacts']:.0f}", f"{st['cost'][key]['mean_wall_s']:.0f}"])
    md += [_table(["folder", "kind", "grid", "N_pf [km^-2]", "runs", "impacts per run", "wall s per run"], rows), "",
           "The paper ran 100-1000 runs per level on 2000^2 grids. This machine had 2 cores shared with other jobs "
           "(load 6-16), so the terrain ensembles are reduced: the paper's area with coarser pixels (`--grid`), and "
           f"fewer runs ({_largest_regional_sets(studies)}). The terrain-free fast path carries the global and "
           f"E-belt basin statistics at full size ({fp.get('global/paper', {}).get('runs', 0)} runs per level).", ""]
    md += _summary_section(studies, fp, rep)
    md += _regional_section(studies, rep, hl, reg_area)
    md += _reduction_section(studies)
    md += _global_section(studies, fp, lola)
    md += _ebelt_section(studies, fp)
    md += _fig17_18_section(rep)
    md += _scaling_verdict(fp)
    md += _cost_section(studies)
    atomic_write_text(DOCS / "lunar-study.md", "\n".join(md) + "\n")



def _largest_regional_sets(studies):
    """``"40 runs per level at 4 levels on 250^2, 500^2"``: the regional ensembles' smallest run count per level."""
    sets = {}
    for st in studies.values():
        if st["kind"] == "regional":
            key = (min(lv["runs"] for lv in st["levels"].values()), len(st["levels"]))
            sets.setdefault(key, []).append(f"{st['grid_size']}^2")
    return "; ".join(f"regional: {runs} runs per level at {n} level{'s' * (n > 1)} on {', '.join(grids)}"
                     for (runs, n), grids in sorted(sets.items(), reverse=True))


#: The engine's config keys that carry the study's rules (ctem.study.configs sets them per kind).
STUDY_KEYS = ("impactors.max_crater_diameter_m", "impactors.velocity_median_m_s", "impactors.basin_variant",
              "run.stop_crater_diameter_m", "run.stop_crater_count")


def _keys_section():
    """The engine keys of :data:`STUDY_KEYS`, their units, ranges and meanings (``ctem.config.describe_all``)."""
    rows = {r[0]: r for r in describe_all()}
    return ["### The engine's config keys for the study's rules", "",
            "Each study kind's rules are ordinary config keys of `ctem run` (set per kind by `ctem/study/configs.py`: "
            "regional and E-belt runs `max_crater_diameter_m = 628e3`, E-belt runs `velocity_median_m_s = 21000`, "
            "global runs `stop_crater_diameter_m = 1.2e6` with `stop_crater_count = 2`; `ctem study --basin-variant` "
            "sets `basin_variant`). Each is range-checked with a one-line error naming it; the table is "
            "`ctem.config.describe_all()`:", "",
            _table(["key", "unit", "allowed", "meaning"], [[c.replace(" | ", " or ") for c in rows[k]] for k in STUDY_KEYS]), ""]


def _level(studies, kind, key):
    """``(name, level)`` of level `key` in the full-grid study of `kind` if it has it, else in the
    study with the most runs at that level."""
    have = [(n, st["levels"][key]) for n, st in studies.items() if st["kind"] == kind and key in st["levels"]]
    if not have:
        return None, None
    full = [h for h in have if studies[h[0]]["grid_size"] == configs.PAPER_GRID_SIZE]
    return full[0] if full else max(have, key=lambda h: h[1]["runs"])


def _summary_section(studies, fp, rep):
    """Every number of the issue and MRF15 Secs. 3-4 beside ours."""
    rows = []
    n, lv = _level(studies, "regional", "4.000e-06")
    if lv:
        rows.append(["regional, runs with N(90.5-128) >= 198 below or at 4e-6", "none below 4e-6",
                     f"{lv['n_90_128']['satisfied']}/{lv['runs']} at 4e-6 ({n}); none at any level run"])
    n, lv = _level(studies, "regional", "5.000e-06")
    if lv:
        x = lv["n_90_128"]
        txt = [f"{st['levels']['5.000e-06']['n_90_128']['satisfied']}/{st['levels']['5.000e-06']['runs']} ({name}, "
               f"mean {st['levels']['5.000e-06']['n_90_128']['mean']:.0f})" for name, st in studies.items()
               if st["kind"] == "regional" and "5.000e-06" in st["levels"]]
        rows.append(["regional, runs with >= 198 at 5e-6", "55.6 +- 2.4 %", "; ".join(txt)])
        o = lv["observable_gt_90"]
        rows.append(["countable fraction of craters > 90.5 km at 5e-6", "89 +- 2.4 %", f"{_pct(o['fraction'])} ({n})"])
    for key, paper in (("4.000e-06", "0.8 +- 0.28 %"), ("5.000e-06", "8 of 1000 (0.8 %)")):
        if fp:
            a = {f"{r['level_per_km2']:.3e}": r for r in fp["global/paper"]["levels"]}.get(key)
            b = {f"{r['level_per_km2']:.3e}": r for r in fp["global/as-coded"]["levels"]}.get(key)
            if a and b:
                rows.append([f"global, runs with <= 1 basin > 1200 km at {float(key):.0e}", paper,
                             f"printed {_pct(a['fraction'], a['stderr'])}, as coded {_pct(b['fraction'], b['stderr'])} "
                             f"(fast path, {a['runs']} runs)"])
    if fp:
        a, b = fp["global/paper"], fp["global/as-coded"]
        rows.append(["mean N_pf at the first constraint-violating basin", "9.2e-7",
                     f"first basin > 1200 km: {a['mean_first_npf_per_km2']:.2e} printed, {b['mean_first_npf_per_km2']:.2e} "
                     f"as coded; second: {a['mean_second_npf_per_km2']:.2e}, {b['mean_second_npf_per_km2']:.2e}"])
        for key, paper in (("1.750e-06", "16 +- 2.3 %"), ("2.250e-06", "0.59 +- 0.8 %")):
            a = {f"{r['level_per_km2']:.3e}": r for r in fp["ebelt/paper"]["levels"]}.get(key)
            b = {f"{r['level_per_km2']:.3e}": r for r in fp["ebelt/as-coded"]["levels"]}.get(key)
            if a and b:
                rows.append([f"E-belt, runs with no basin > 1200 km at {float(key):.3g}", paper,
                             f"printed {_pct(a['fraction'], a['stderr'])}, as coded {_pct(b['fraction'], b['stderr'])}"])
    eb = [(k, lv) for st in studies.values() if st["kind"] == "ebelt" for k, lv in st["levels"].items()]
    if eb:
        rows.append(["E-belt N(64) = 17 +- 5 reached at", "1.5-2.25e-6",
                     "; ".join(f"{k}: {_pct(lv['N64']['fraction'])} of runs (mean {lv['N64']['mean']:.1f})" for k, lv in eb)])
        rows.append(["E-belt N(20) = 135 +- 14 reached at", "2.25-2.75e-6",
                     "; ".join(f"{k}: {_pct(lv['N20']['fraction'])} of runs (mean {lv['N20']['mean']:.0f})" for k, lv in eb)])
    if rep:
        f = rep["fig17"]
        b, m, mc = (np.asarray(f[k]) / 1e3 for k in ("bin", "mega", "mega_as_coded"))
        rows.append(["Fig. 17: impactors of 90.5-128 km craters", "3-15 km, mostly 5-6 km",
                     f"5-95 %: {np.percentile(b, 5):.1f}-{np.percentile(b, 95):.1f} km, median {np.median(b):.1f} km"])
        rows.append(["Fig. 17: impactors of craters > 1200 km", "30-300 km; on average < 70 km",
                     f"printed: median {np.median(m):.0f} km; as coded: median {np.median(mc):.0f} km"])
    pts = {label: di for label, di, _, _ in pi_points()}
    rows.append(["Fig. 18: impactor of a 100 km / 1200 km crater at 18.3 km/s", "5.5 km / 70 km",
                 f"{pts['100 km crater'] / 1e3:.2f} km / {pts['1200 km, TP1, paper'] / 1e3:.0f} km printed, "
                 f"{pts['1200 km, TP1, as-coded'] / 1e3:.0f} km as coded (vertical, TP1)"])
    rows.append(["Fig. 18 alternates (ratio 630)", "2.2 km / 155-156 km",
                 f"with our SFD: N(>2.2)/N(>70) = {_ratio(2.2e3, 70e3):.0f}, N(>5.5)/N(>155) = {_ratio(5.5e3, 155e3):.0f}"])
    return ["## The paper's numbers beside ours", "", _table(["quantity", "paper", "ours"], rows), ""]


def _regional_section(studies, rep, hl, area):
    md = ["## Regional runs (MRF15 Sec. 3.1, Figs. 13-14)", "",
          "2.0e7 km^2 (the paper's 2000^2 px at 2.24 km/px), craters below 628 km only (`[impactors] "
          "max_crater_diameter_m = 628e3`; run.json counts the impacts kept from forming), the Marchi et al. (2014) "
          "main-belt SFD, lunar main-belt speeds, Eq. 18 angles, impactors of 2500 kg/m^3, the paper's "
          "countability. Per run: the countable craters in 90.5-128 km; the constraint is at least 198 (the "
          f"highlands catalog in `datasets/` has {stats.count_in_bin(hl)}).", ""]
    rows = []
    for name, st in studies.items():
        if st["kind"] != "regional":
            continue
        for key, lv in st["levels"].items():
            n = lv["n_90_128"]
            prod = np.mean([r["n_90_128_produced"] for r in st["rows"] if f"{r['level_per_km2']:.3e}" == key])
            paper = {"4.000e-06": "0 % (none below 4e-6)", "5.000e-06": "55.6 +- 2.4 %"}.get(key, "")
            rows.append([f"{name} ({st['grid_size']}^2)", key, lv["runs"], f"{n['mean']:.1f} +- {n['std']:.1f}",
                         f"{prod:.1f}", f"{n['satisfied']}/{lv['runs']} = {_pct(n['fraction'], n['stderr'])} "
                         f"(95 %: {_pct(n['wilson_low'])}-{_pct(n['wilson_high'])})", paper])
    md += [_table(["ensemble", "N_pf [km^-2]", "runs", "countable N(90.5-128) mean +- sd",
                   "produced in the bin (mean)", "runs with >= 198", "paper"], rows), ""]
    obs = [(name, st["levels"]["5.000e-06"]["observable_gt_90"]) for name, st in studies.items()
           if st["kind"] == "regional" and "5.000e-06" in st["levels"]]
    if obs:
        md += ["Countable fraction of the produced craters above 90.5 km at 5e-6: " + "; ".join(
            f"{name}: {_pct(o['fraction'])} (runs: {_pct(o['mean_of_runs'], o['std_of_runs'])} sd)" for name, o in obs)
            + f" (paper: {_pct(*PAPER['observable_gt_90'])}).", ""]
    if rep:
        rows, need = [], None
        for key, counts in rep["produced_90_128"].items():
            c = np.asarray(counts)
            rows.append([key, c.size, f"{c.mean():.1f} +- {c.std(ddof=1):.1f}",
                         f"{int(np.sum(c >= stats.REGIONAL_OBSERVED))}/{c.size}"])
        levels = np.array([float(k) for k in rep["produced_90_128"]])
        means = np.array([np.mean(v) for v in rep["produced_90_128"].values()])
        per_npf = float(np.polyfit(levels, means, 1)[0]) if levels.size > 1 else means[0] / levels[0]
        need = stats.REGIONAL_OBSERVED / PAPER["observable_gt_90"][0]
        md += ["**Why no run reaches 198: the draws themselves.** The impacts of a run can be drawn without "
               "terrain (`ctem.study.sequence.replay`, the same chunks as the run). Craters *produced* (before any "
               f"erasure) in 90.5-128 km, {rep['seeds']} seeds per level:", "",
               _table(["N_pf [km^-2]", "seeds", "produced in 90.5-128 km, mean +- sd", "seeds with >= 198 produced"],
                      rows), "",
               f"Produced craters in the bin grow by {per_npf * 1e-6:.1f} per 1e-6 km^-2 of N_pf. For the paper's "
               f"55.6 % at 5e-6 with its 89 % observable, its runs must have produced about 198/0.89 = {need:.0f} "
               f"craters in the bin on average; ours produce {np.interp(5e-6, levels, means):.0f} at 5e-6 "
               f"(ratio {need / np.interp(5e-6, levels, means):.2f}), and reach {need:.0f} only at N_pf = "
               f"{np.interp(need, means, levels):.2e}. The number of 90.5-128 km craters per impactor above 10 km is "
               "set by the SFD between about 4 and 10 km and by the scaling of 5-7 km impactors (`docs/validation.md`: "
               "a 100 km crater needs 5.29 km vertically, 6.4 km at 45 deg). With the Marchi et al. (2014) table, "
               f"N(>5.5 km)/N(>10 km) = {_ratio(5.5e3, 10e3):.2f} and N(>4 km)/N(>10 km) = {_ratio(4e3, 10e3):.2f}; "
               "the paper's WISE + SKADS model SFD (its Fig. 11) is not shipped, and its N(>5.5)/N(>70) of about 100 "
               f"(ours {_ratio(5.5e3, 70e3):.0f}) shows the two SFDs differ in shape.", ""]
        obs5 = [o for name, o in obs if name == "regional_2000"] or [o for _, o in obs]
        if obs5:
            f_obs = obs5[0]["fraction"]
            made = float(np.interp(5e-6, levels, means))
            md += [f"Decomposition at 5e-6: the paper's median countable N(90.5-128) is about 198 (55.6 % of runs reach "
                   f"it); ours is {f_obs * made:.0f} = {made:.0f} produced x {100 * f_obs:.0f} % countable. The "
                   f"production is short by a factor {need / made:.2f} (198/0.89 = {need:.0f} against {made:.0f}) and "
                   f"the countable fraction by {PAPER['observable_gt_90'][0] / f_obs:.2f} (89 % against "
                   f"{100 * f_obs:.0f} %, a measured fraction of craters above 90.5 km, erased by later craters and "
                   f"their ejecta); together {need / made * PAPER['observable_gt_90'][0] / f_obs:.2f}. Even with the "
                   f"paper's 89 % countable, our production gives {0.89 * made:.0f} < 198 at 5e-6. So the regional "
                   "result at 5e-6 is not reproduced; the larger part of the difference is the production of "
                   "90.5-128 km craters per impactor above 10 km (the SFD table between 4 and 10 km, which is not the "
                   "paper's, and the 5-7 km scaling), the smaller part the erasure: our runs make more of these craters "
                   "uncountable than the paper's did (cookie cutting, ejecta and blanketing diffusion together; these "
                   "runs do not separate the three).",
                   ""]
    md += ["![Fig. 13](figures/lunar_fig13_regional_rplot.png)", "",
           "![Fig. 14](figures/lunar_fig14_constraints.png)", ""]
    return md


def _ratio(a_m, b_m):
    mb = production.main_belt_sfd()
    return float(mb.number_larger(a_m) / mb.number_larger(b_m))


def _reduction_section(studies):
    md = ["## The reduced grids against the full grid", ""]
    pairs = _pairs(studies)
    if not pairs:
        return md + ["(no paired full-grid runs found)", ""]
    for name, grid, pr in pairs:
        full = np.array([a["n_90_128"] for a, _ in pr])
        red = np.array([b["n_90_128"] for _, b in pr])
        d = red - full
        md += [f"{name}: {len(pr)} seeds run on both {pr[0][0]['grid_size']}^2 (2.24 km/px) and {grid}^2 "
               f"({pr[0][1]['pixel_size_m'] / 1e3:.2f} km/px), same area and the same impacts (one seed, one "
               "sequence):", "",
               _table(["seed", "N(90.5-128) full", f"N(90.5-128) {grid}^2", "produced (both)"],
                      [[a["seed"], a["n_90_128"], b["n_90_128"], a["n_90_128_produced"]] for a, b in pr]), "",
               f"Effect of the reduction on N(90.5-128): {d.mean():+.1f} +- {d.std(ddof=1) / np.sqrt(d.size) if d.size > 1 else 0:.1f} "
               f"craters (mean paired difference +- its standard error; full-grid mean {full.mean():.1f}), i.e. "
               f"{100 * d.mean() / full.mean():+.1f} %. Wall time per run here: full "
               f"{np.mean([a['wall_s'] for a, _ in pr]):.0f} s, reduced {np.mean([b['wall_s'] for _, b in pr]):.0f} s.", ""]
    return md


def _global_section(studies, fp, lola):
    md = ["## Global runs and the basin constraint (MRF15 Sec. 3.2, Figs. 14-15)", "",
          "3.6e7 km^2 (2000^2 px at 3 km/px), no crater cap; the constraint is at most one basin above 1200 km "
          "(SPA allowed). A terrain run stops right after the basin that breaks the constraint (`[run] "
          "stop_crater_diameter_m = 1.2e6`, `stop_crater_count = 2`) and its run.json records the position and N_pf "
          "at which each such basin formed. The fast path (`ctem.study.fastpath`) draws only the impactors that can "
          "make one (D_i > 35 km, checked), with speeds, angles and TP1/TP2, and scales them without a terrain.", ""]
    glob_terrain = {key: lv for st in studies.values() if st["kind"] == "global" for key, lv in st["levels"].items()}
    rows = []
    for i, row in enumerate(fp.get("global/paper", {}).get("levels", [])):
        key = f"{row['level_per_km2']:.3e}"
        coded = fp["global/as-coded"]["levels"][i]
        t = glob_terrain.get(key, {}).get("basin_constraint")
        terr = f"{t['satisfied']}/{len(t['first_npf_per_km2'])} = {_pct(t['fraction'], t['stderr'])}" if t else ""
        agree = ""
        if t:
            z = (t["fraction"] - row["fraction"]) / max(math.hypot(math.sqrt(row["fraction"] * (1 - row["fraction"])
                                                                             / len(t["first_npf_per_km2"])),
                                                                   row["stderr"]), 1e-12)
            agree = f"z = {z:+.1f}"
        paper = {"4.000e-06": "0.8 +- 0.28 %", "5.000e-06": "8/1000 = 0.8 %"}.get(key, "")
        rows.append([key, _pct(row["fraction"], row["stderr"]), _pct(coded["fraction"], coded["stderr"]), terr,
                     agree, paper])
    md += [_table(["N_pf [km^-2]", "fast path, printed Eqs. 12-14", "fast path, as coded",
                   "terrain runs (printed)", "terrain vs fast", "paper"], rows), ""]
    if fp:
        a, b = fp["global/paper"], fp["global/as-coded"]
        md += [f"Mean N_pf at the first and second basin above 1200 km ({a['runs']} unbounded fast-path runs): "
               f"printed equations {a['mean_first_npf_per_km2']:.2e} and {a['mean_second_npf_per_km2']:.2e} "
               f"(medians {a['median_first_npf_per_km2']:.2e}, {a['median_second_npf_per_km2']:.2e}); as coded "
               f"{b['mean_first_npf_per_km2']:.2e} and {b['mean_second_npf_per_km2']:.2e} (medians "
               f"{b['median_first_npf_per_km2']:.2e}, {b['median_second_npf_per_km2']:.2e}). The paper's "
               f"'first constraint-violating basin' at {PAPER['first_violating_npf']:.1e} matches our *first* basin "
               "above 1200 km, not the second (the one that violates 'at most one'): the second comes at twice the "
               f"first's N_pf (a Poisson process), {min(a['mean_second_npf_per_km2'], b['mean_second_npf_per_km2']):.2e} "
               "or more in either variant. With the as-coded relation our "
               f"first basin comes at a mean of {b['mean_first_npf_per_km2']:.2e} (median "
               f"{b['median_first_npf_per_km2']:.2e}), with the printed equations at {a['mean_first_npf_per_km2']:.2e}.",
               ""]
        tm = [(key, lv["basin_constraint"]) for key, lv in glob_terrain.items()]
        for key, t in tm:
            f1 = [x for x in t["first_npf_per_km2"] if x is not None]
            md += [f"Terrain runs at {key}: the megabasins formed equal the replayed draws in "
                   f"{t['terrain_matches_draws']} of {len(t['first_npf_per_km2'])} runs; first basin in "
                   f"{len(f1)} runs, at a mean N_pf of {np.mean(f1):.2e} (censored at the level)." if f1 else
                   f"Terrain runs at {key}: the megabasins formed equal the replayed draws in "
                   f"{t['terrain_matches_draws']} of {len(t['first_npf_per_km2'])} runs; no run had a basin above 1200 km."]
        md += [""]
    lam = 1.0 / PAPER["first_violating_npf"]
    pred = {L: math.exp(-lam * L) * (1 + lam * L) for L in (4e-6, 5e-6)}
    md += ["**Are the paper's global numbers consistent with each other?** Megabasins form as a Poisson process "
           "in N_pf (each impactor independently), so P(at most one by L) = exp(-L/m) (1 + L/m) with m the mean N_pf "
           f"of the first (tested in `tests/ctem/test_study.py`). With the paper's m = 9.2e-7 this is "
           f"{_pct(pred[4e-6])} at 4e-6 and {_pct(pred[5e-6])} at 5e-6, not 0.8 % at both; 0.8 % at 4e-6 needs "
           f"m = {4e-6 / _poisson_mean_for(0.008, 1):.2e}. So the paper's 9.2e-7 and its 0.8 % cannot both hold "
           "for one Poisson process; our fast path, which is one, cannot match both, and we match neither exactly.",
           "", "![Fig. 15](figures/lunar_fig15_global_rplot.png)", ""]
    return md


def _poisson_mean_for(p_target, allowed):
    """The Poisson mean x with P(N <= allowed) = p_target (bisection)."""
    lo, hi = 0.0, 100.0
    for _ in range(200):
        x = 0.5 * (lo + hi)
        p = math.exp(-x) * sum(x**k / math.factorial(k) for k in range(allowed + 1))
        lo, hi = (x, hi) if p > p_target else (lo, x)
    return 0.5 * (lo + hi)


def _ebelt_section(studies, fp):
    md = ["## E-belt runs (MRF15 Sec. 3.3, Fig. 16)", "",
          "Speeds shifted to a median of 21 km/s (`[impactors] velocity_median_m_s = 21000`: a constant shift of the "
          "lunar main-belt table, its shape kept; the paper does not say how it changed the distribution). Regional-type terrain runs for the Nectaris densities N(64) = 17 +- 5 and N(20) = 135 +- 14 "
          "per 10^6 km^2 (Fassett et al. 2012); the basin constraint (no basin above 1200 km) at the global "
          "geometry from the fast path.", ""]
    rows = []
    for name, st in studies.items():
        if st["kind"] not in ("ebelt", "regional"):
            continue
        for key, lv in st["levels"].items():
            if st["kind"] == "regional" and key != "5.000e-06":
                continue
            px_km = configs.pixel_size_for_grid_m(configs.study_kind(st["kind"]), st["grid_size"]) / 1e3
            rows.append([f"{name} ({st['kind']})", f"{px_km:.2f} ({20 / px_km:.1f}, {64 / px_km:.1f})", key, lv["runs"],
                         f"{lv['N20']['mean']:.0f} +- {lv['N20']['std']:.0f}", _pct(lv["N20"]["fraction"], lv["N20"]["stderr"]),
                         f"{lv['N64']['mean']:.1f} +- {lv['N64']['std']:.1f}", _pct(lv["N64"]["fraction"], lv["N64"]["stderr"])])
    md += [_table(["ensemble", "pixel [km] (20 km, 64 km in px)", "N_pf [km^-2]", "runs", "N(20) mean +- sd",
                   "within 135 +- 14", "N(64) mean +- sd", "within 17 +- 5"], rows), "",
           "N(D) is a count of countable craters, and a crater of a pixel or two is rarely measured as countable: "
           "on the 250^2 grid a 20 km crater is about one pixel, so its N(20) is far below the resolved grids' and "
           "only the 1000^2 and 2000^2 rows say anything about N(20); N(64) (3.6 px on 250^2) is better resolved. "
           "The regional (main-belt speed) rows at 5e-6 are shown for comparison.", ""]
    eb = [st for st in studies.values() if st["kind"] == "ebelt"]
    if eb:
        fine = max(eb, key=lambda st: st["grid_size"])
        md += [f"On the finest E-belt grid ({fine['grid_size']}^2): " + "; ".join(
            f"at {key} N(64) = {lv['N64']['mean']:.1f} ({_pct(lv['N64']['fraction'])} of runs within 17 +- 5), N(20) = "
            f"{lv['N20']['mean']:.0f} ({_pct(lv['N20']['fraction'])} within 135 +- 14)" for key, lv in fine["levels"].items())
            + ". The paper found N(64) matched at 1.5-2.25e-6 and N(20) at 2.25-2.75e-6. Our N(64) "
            + ("lies within 17 +- 5 in most runs at these levels; " if all(lv["N64"]["fraction"] > 0.5 for lv in
                                                                          fine["levels"].values())
               else "misses 17 +- 5 in most runs at some of these levels; ")
            + ("our N(20) falls short at every level run" if all(lv["N20"]["mean"] < 121 for lv in fine["levels"].values())
               else "our N(20) reaches the range at some level")
            + ", the same shortage of small countable craters that the regional "
            "R-plots show below 50 km (Fig. 13): the Marchi et al. (2014) table starts at 0.41 km impactors (craters of "
            "about 7 km), and craters of a few pixels are rarely countable.", ""]
    rows = []
    for i, row in enumerate(fp.get("ebelt/paper", {}).get("levels", [])):
        key = f"{row['level_per_km2']:.3e}"
        coded = fp["ebelt/as-coded"]["levels"][i]
        paper = {"1.750e-06": "16 +- 2.3 %", "2.250e-06": "0.59 +- 0.8 %"}.get(key, "")
        rows.append([key, _pct(row["fraction"], row["stderr"]), _pct(coded["fraction"], coded["stderr"]), paper])
    md += ["No basin above 1200 km (fast path):", "",
           _table(["N_pf [km^-2]", "printed Eqs. 12-14", "as coded", "paper"], rows), "",
           f"The E-belt constraint is 'no basin': P = exp(-L/m). The paper's own 16 % at 1.75e-6 then predicts "
           f"{_pct(0.16 ** (2.25 / 1.75))} at 2.25e-6, not its 0.59 %; our fractions follow the Poisson law "
           + _ebelt_pair(fp) + ".",
           "", "![Fig. 16](figures/lunar_fig16_ebelt.png)", ""]
    return md


def _ebelt_pair(fp):
    """Our fast-path E-belt fractions at the paper's two levels, as text."""
    out = []
    for variant in VARIANTS:
        rows = {f"{r['level_per_km2']:.3e}": r for r in fp.get(f"ebelt/{variant}", {}).get("levels", [])}
        if "1.750e-06" in rows and "2.250e-06" in rows:
            out.append(f"{variant}: {_pct(rows['1.750e-06']['fraction'])} and {_pct(rows['2.250e-06']['fraction'])}")
    return "(" + "; ".join(out) + ")" if out else ""


def _fig17_18_section(rep):
    md = ["## Impactor against crater size (Figs. 17-18)", ""]
    if rep:
        f = rep["fig17"]
        b, m, mc = (np.asarray(f[k]) / 1e3 for k in ("bin", "mega", "mega_as_coded"))
        q = lambda v: f"median {np.median(v):.1f} km, 5-95 %: {np.percentile(v, 5):.1f}-{np.percentile(v, 95):.1f} km"  # noqa: E731
        md += [f"Global runs at 5e-6 ({rep['fig17_seeds']} seeds, replayed draws): impactors of the 90.5-128 km craters: "
               f"{q(b)} (paper: 3-15 km, mostly 5-6 km). Above 1200 km, printed equations: {q(m)}; as coded: {q(mc)} "
               f"(paper: 30-300 km, 'on average an impactor with D_i < 70 km'); below 70 km: "
               f"{_pct(np.mean(m < 70))} (printed), {_pct(np.mean(mc < 70))} (as coded).", "",
               "![Fig. 17](figures/lunar_fig17_scalecompare.png)", ""]
    rows = [[label, f"{di / 1e3:.1f}", f"{p2:.3g}", f"{pd:.3g}"] for label, di, p2, pd in pi_points()]
    md += ["Fig. 18 points (18.3 km/s, vertical, rho_t 2700 kg/m^3; the paper's alternates keep our transient crater):",
           "", _table(["point", "D_i (km)", "pi_2", "pi_D"], rows), "",
           "The lines are the gravity-regime scaling of the material presets (`ctem targets`), the engine's Eq. 6. "
           + " ".join(_alternate_text(label, p2, pd) for label, _, p2, pd in pi_points() if "alternate" in label)
           + " The paper compares with rock and soil scaling (Wunnemann et al. 2006), for which both alternates lie "
           "outside the lines, as it concludes.", "",
           "![Fig. 18](figures/lunar_fig18_pi2_piD.png)", ""]
    return md


def _alternate_text(label, pi2, pi_d):
    """Where an alternate point lies against the material lines (ratio of its pi_D to each line's)."""
    ratios = {name: pi_d / float(line_pi_d(name, pi2)) for name in PI_MATERIALS}
    near = min(ratios, key=lambda n: abs(math.log(ratios[n])))
    return (f"The {label.removeprefix('paper alternate ')} alternate has pi_D {pi_d:.3g}, "
            f"{ratios['lunar-hard-rock']:.2f} times the lunar-hard-rock line's; nearest line: {near} "
            f"({ratios[near]:.2f}).")


def _scaling_verdict(fp):
    if not fp:
        return []
    a = {r["level_per_km2"]: r for r in fp["global/paper"]["levels"]}
    b = {r["level_per_km2"]: r for r in fp["global/as-coded"]["levels"]}
    return ["## Which basin scaling the numbers need", "",
            f"At 4e-6 the paper has 0.8 +- 0.28 % of runs with at most one basin above 1200 km; the printed equations "
            f"give {_pct(a[4e-6]['fraction'], a[4e-6]['stderr'])}, the as-coded relation "
            f"{_pct(b[4e-6]['fraction'], b[4e-6]['stderr'])}. The as-coded relation makes a 1200 km basin from a smaller "
            "impactor (`docs/validation.md`, Fig. 17: 61-101 km against 82-134 km), so megabasins are more frequent; "
            f"its first basin comes at a mean N_pf of {fp['global/as-coded']['mean_first_npf_per_km2']:.2e} (median "
            f"{fp['global/as-coded']['median_first_npf_per_km2']:.2e}), the printed equations' at "
            f"{fp['global/paper']['mean_first_npf_per_km2']:.2e}, against the paper's 9.2e-7. The paper's numbers need "
            "the as-coded relation "
            "(or a still smaller megabasin impactor, or an SFD richer in > 60 km bodies relative to 10 km ones than the "
            "Marchi et al. 2014 table): neither variant with this SFD gives the paper's 0.8 %. The terrain runs here use "
            "the engine's default (printed equations); `ctem study ... --basin-variant as-coded` runs them with the "
            "as-coded relation (the config key `[impactors] basin_variant`).", ""]


def _cost_section(studies):
    """Wall time, memory and stage shares of full-size runs, and the paper's ensembles projected."""
    md = ["## Cost of a full-size run and of the paper's ensembles", ""]
    bench = REPO / "benchmarks" / "last_study.json"
    cases = json.loads(bench.read_text())["cases"] if bench.is_file() else []
    machine = json.loads(bench.read_text())["machine"] if bench.is_file() else ""
    rows = []
    for c in cases:
        sh = c["shares"]
        rows.append([c["kind"], f"{c['grid']}^2", f"{c['level']:.1e}", c["num_impacts"],
                     "" if c["stopped_at"] is None else c["stopped_at"], f"{c['row_wall_s']:.0f}",
                     f"{c['max_rss_gb']:.2f}", ", ".join(f"{k} {100 * v:.0f} %" for k, v in sh.items()
                                                          if v >= 0.005 and k not in ("wall", "total"))])
    if rows:
        md += [f"`benchmarks/bench_study.py` ({machine}; one process per run, peak RSS of that process):", "",
               _table(["kind", "grid", "N_pf", "impacts", "stopped at", "wall s", "peak GB", "stage shares"], rows), ""]
    full = studies.get("regional_2000")
    if full:
        w = np.array([r["wall_s"] for r in full["rows"]])
        t = {k: np.mean([r["timings_s"].get(k, 0.0) for r in full["rows"]]) for k in full["rows"][0]["timings_s"]}
        md += [f"The {len(w)} full-size regional runs of the comparison took {w.mean():.0f} s each here "
               f"({w.min():.0f}-{w.max():.0f} s; form and tag {100 * t['form_tag'] / t['total']:.0f} %, tally "
               f"{100 * t['tally'] / t['total']:.0f} %, outputs {100 * t['outputs'] / t['total']:.0f} %), two at a "
               "time on the 2 shared cores.", ""]
        per = w.mean()
        rows = []
        for kind, (levels, runs) in PAPER_RUNS.items():
            for cores in (2, 64, 512):
                rows.append([kind, f"{levels} x {runs}", cores, f"{-(-levels * runs // cores) * per / 3600:.1f}"])
        md += ["Projected wall time of the paper's ensembles at that cost per run (an upper bound: a global run "
               "stops at its second megabasin and forms less; an unloaded core is faster):", "",
               _table(["kind", "levels x runs", "cores", "hours"], rows), ""]
    return md


def make_figures(root):
    """The figures of the document from what `root` holds."""
    studies = _studies(root)
    fp = json.loads((Path(root) / "fastpath.json").read_text()) if (Path(root) / "fastpath.json").is_file() else {}
    rep = json.loads((Path(root) / "replay.json").read_text()) if (Path(root) / "replay.json").is_file() else None
    hl = datasets.highlands_diameters()["diameter_m"].to_numpy()
    lola = datasets.lola_catalog()["diameter_m"].to_numpy()
    reg = [st for st in studies.values() if st["kind"] == "regional"]
    if reg:
        full_sets = [st for st in reg if len(st["levels"]) >= 4 and min(lv["runs"] for lv in st["levels"].values()) >= 8]
        best = min(full_sets, key=lambda st: -st["grid_size"]) if full_sets else max(reg, key=lambda st: len(st["levels"]))
        fig_rplots(best, hl, 2.0e7 * 1e6, FIGURES / "lunar_fig13_regional_rplot.png",
                   f"Regional runs ({best['grid_size']}^2) against the LOLA highlands catalog (2e7 km^2)")
    glob = [st for st in studies.values() if st["kind"] == "global"]
    if glob:
        fig_rplots(glob[0], lola, datasets.MOON_AREA_M2, FIGURES / "lunar_fig15_global_rplot.png",
                   f"Global runs ({glob[0]['grid_size']}^2, stopped at the 2nd basin > 1200 km) against the LOLA catalog")
    series = {}
    for name, st in studies.items():
        if st["kind"] == "regional":
            lv = list(st["levels"].values())
            series[f"regional >= 198 ({name})"] = ([x["level_per_km2"] for x in lv], [x["n_90_128"]["fraction"] for x in lv],
                                                    [x["n_90_128"]["stderr"] for x in lv], "s")
        if st["kind"] == "global":
            lv = list(st["levels"].values())
            series[f"basins, terrain ({name})"] = ([x["level_per_km2"] for x in lv],
                                                   [x["basin_constraint"]["fraction"] for x in lv],
                                                   [x["basin_constraint"]["stderr"] for x in lv], "D")
    for variant, style in zip(VARIANTS, ("o-", "o--")):
        if f"global/{variant}" in fp:
            lv = fp[f"global/{variant}"]["levels"]
            series[f"<= 1 basin > 1200 km, fast path ({variant})"] = (
                [x["level_per_km2"] for x in lv], [x["fraction"] for x in lv], [x["stderr"] for x in lv], style)
    series["paper: basins (Sec. 3.2)"] = ([4e-6, 5e-6], [0.008, 0.008], [0.0028, 0.0028], "k*")
    series["paper: regional (Sec. 3.1)"] = ([5e-6], [0.556], [0.024], "kP")
    fig_fractions(series, FIGURES / "lunar_fig14_constraints.png", "MRF15 Fig. 14: fraction of runs satisfying")
    series = {}
    for name, st in studies.items():
        if st["kind"] == "ebelt":
            lv = list(st["levels"].values())
            for key, style in (("N20", "g^"), ("N64", "rs")):
                series[f"{key} within Fassett et al. ({name})"] = (
                    [x["level_per_km2"] for x in lv], [x[key]["fraction"] for x in lv], [x[key]["stderr"] for x in lv], style)
    for variant, style in zip(VARIANTS, ("ko-", "ko--")):
        if f"ebelt/{variant}" in fp:
            lv = fp[f"ebelt/{variant}"]["levels"]
            series[f"no basin > 1200 km, fast path ({variant})"] = (
                [x["level_per_km2"] for x in lv], [x["fraction"] for x in lv], [x["stderr"] for x in lv], style)
    series["paper: basins"] = ([1.75e-6, 2.25e-6], [0.16, 0.0059], [0.023, 0.008], "k*")
    fig_fractions(series, FIGURES / "lunar_fig16_ebelt.png", "MRF15 Fig. 16: E-belt constraints")
    if rep:
        fig_scalecompare(rep, FIGURES / "lunar_fig17_scalecompare.png")
    fig_pi(FIGURES / "lunar_fig18_pi2_piD.png")


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("step", choices=("ensembles", "fastpath", "replay", "docs"))
    p.add_argument("--root", default="/work/study_runs", help="folder of the study runs")
    p.add_argument("--draws", type=int, default=100000, help="fast-path runs per level")
    p.add_argument("--workers", type=int, default=None)
    a = p.parse_args(argv)
    Path(a.root).mkdir(parents=True, exist_ok=True)
    if a.step == "ensembles":
        run_ensembles(a.root, workers=a.workers)
    elif a.step == "fastpath":
        run_fastpath(a.root, a.draws)
    elif a.step == "replay":
        run_replay(a.root)
    else:
        make_figures(a.root)
        write_docs(a.root)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
