"""``ctem demo [--out DIR]``: the whole calibration loop on the embedded defaults.

1. Engine: reduced Gault (1970)-style calibration surfaces (Terra Alta and Mare
   Nostrum, MRF15 Sec. 2.4) in ``mode = "measure"``.
2. Counting packages of them (no truth).
3. Counting by the image counter, which sees only each package's DEM (a person would
   run ``ctem count PKG_DIR --counter NAME`` instead).
4. Matching to the truth and fitting the countability curves; ``countability.toml``.
5. The engine again, in ``mode = "remove"``, once with the paper's curves and once with
   the fitted file: the loop closed.
6. A markdown report with the figures.

This command ties the three packages together, so it imports ``calibration`` inside
its functions (architecture: the CLI is the one place that may).
"""

from __future__ import annotations

import os
import time
from pathlib import Path

#: Smallest counted crater of the demo [px]. The paper's counter's smallest counted
#: craters were 9-21 px (its Table 1, with the pixel sizes ctem.sandbox derives), and the
#: image counter marks nothing below 8 px; 16 px keeps the Gault classes it can see
#: whole (the 20 mm class is 16.4 px at 1.25 mm/px) and leaves out the 10 mm class at
#: 8.1 px, which it would mark only in part.
DEMO_SMALLEST_COUNTED_PX = 16

#: Reduced calibration surfaces: (name, terrain, grid [px], seed). The paper's were
#: 2000^2 (three, about 4 mm/px), 500^2 and 100^2 (about 1.1-1.3 mm/px); the demo's are
#: 700^2 at the pixel size of the paper's 500^2 surface (:data:`DEMO_PIXEL_TERRAIN_GRID`),
#: so that the 2-17 cm classes are 16-136 px across and the whole loop runs in a few
#: minutes on 2 cores.
DEMO_SURFACES = (
    ("terra-alta", "terra-alta", 700, 11),
    ("terra-alta-saturated", "terra-alta", 700, 12),
    ("mare-nostrum", "mare-nostrum", 700, 13),
)
#: Whose pixel size the demo surfaces use: ctem.sandbox's for Mare Nostrum on 500^2 (1.25 mm).
DEMO_PIXEL_TERRAIN_GRID = ("mare-nostrum", 500)


def register(subparsers):
    """Add the ``demo`` subcommand."""
    p = subparsers.add_parser("demo", help="the whole loop on the embedded defaults (the main job)",
                              description=__doc__.split("\n\n")[0])
    p.add_argument("--out", default="demo-out", metavar="DIR", help="output folder (default demo-out)")
    p.add_argument("--seed", type=int, default=2015, help="seed of the fit's bootstrap (default 2015)")
    p.add_argument("--grid", type=int, default=None,
                   help="grid of every calibration surface (default 700; 128-2000)")
    p.add_argument("--bootstrap", type=int, default=200, help="bootstrap resamples (default 200)")
    p.add_argument("--overwrite", action="store_true", help="replace an earlier demo in DIR")
    p.set_defaults(func=run)
    return p


#: What a demo writes into its folder (an overwrite removes these and nothing else).
DEMO_ENTRIES = ("runs", "packages", "counts", "calibration", "loop", "report.md")


def prepare_demo_dir(out: Path, *, overwrite: bool) -> Path:
    """A new or empty demo folder, or an earlier demo's folder emptied when `overwrite`
    (:func:`ctem.io.prepare_output_folder`)."""
    from ctem.io import prepare_output_folder

    return prepare_output_folder(out, ours=DEMO_ENTRIES.__contains__, overwrite=overwrite,
                                 hint="give --overwrite to replace the demo it holds")


def _say(msg):
    print(f"[demo] {msg}", flush=True)


def run(args) -> int:
    """Run the demo and print where the report is."""
    import numpy as np

    from calibration.pipeline import calibrate
    from calibration.synthetic import count_package
    from ctem.packaging import make_package
    from ctem.config import CountabilityConfig
    from ctem.countability import PAPER, load_countability
    from ctem.errors import UserError
    from ctem.io import read_truth
    from ctem.run import run_config
    from ctem.sandbox import sandbox_config, sandbox_pixel_size_m

    if args.grid is not None and not 128 <= args.grid <= 2000:
        raise UserError(f"--grid: must be in [128, 2000] (got {args.grid})")
    if not 0 <= args.bootstrap <= 10000:
        raise UserError(f"--bootstrap: must be in [0, 10000] (got {args.bootstrap})")
    out = prepare_demo_dir(Path(args.out), overwrite=args.overwrite)
    t_start = time.perf_counter()
    timings = {}

    # 1-2. calibration surfaces and their counting packages
    run_dirs, packages, surfaces = [], [], []
    t0 = time.perf_counter()
    for name, terrain, grid, seed in DEMO_SURFACES:
        grid = args.grid or grid
        density = 2e4 if name.endswith("saturated") else None
        cfg = sandbox_config(terrain, grid, seed=seed, crater_density_per_m2=density,
                             pixel_size_m=sandbox_pixel_size_m(*DEMO_PIXEL_TERRAIN_GRID))
        _say(f"engine: {name} {grid}^2 at {cfg.surface.pixel_size_m * 1e3:.2f} mm/px (mode measure)")
        res = run_config(cfg, out / "runs" / name, command=f"ctem demo ({name})")
        run_dirs.append(out / "runs" / name)
        pkg = make_package(out / "runs" / name, out / "packages" / name)
        packages.append(out / "packages" / name)
        surfaces.append({"name": name, "terrain": terrain, "grid": grid,
                         "pixel_size_m": cfg.surface.pixel_size_m, "num_craters": int(res.info["num_craters"]),
                         "surface_id": pkg["surface_id"]})
    timings["engine"] = time.perf_counter() - t0

    # 3. counting: the image counter sees only each package
    t0 = time.perf_counter()
    counts_files = []
    for s, pkg in zip(surfaces, packages):
        table = count_package(pkg, out / "counts" / f"counts-image-counter-{s['name']}.csv")
        counts_files.append(out / "counts" / f"counts-image-counter-{s['name']}.csv")
        s["num_marks"] = len(table)
        _say(f"counting: image counter marked {len(table)} craters on {s['name']} (DEM only)")
    timings["counting"] = time.perf_counter() - t0

    # 4. match and fit
    t0 = time.perf_counter()
    _say("calibration: matching marks to the truth and fitting p_d(R_d), p_sigma(R_sigma)")
    smallest_m = DEMO_SMALLEST_COUNTED_PX * max(s["pixel_size_m"] for s in surfaces)
    _say(f"calibration: smallest counted crater {smallest_m * 1e3:.1f} mm ({DEMO_SMALLEST_COUNTED_PX} px)")
    cal = calibrate(run_dirs, counts_files, out / "calibration", rng=np.random.default_rng(args.seed),
                    num_bootstrap=args.bootstrap, min_diameter_m=smallest_m,
                    progress=lambda stage, done, total: None)
    fitted = load_countability(cal["countability"])
    timings["calibration"] = time.perf_counter() - t0

    # 5. close the loop: the engine in remove mode with the paper's and the fitted curves
    t0 = time.perf_counter()
    loop = {}
    name, terrain, grid, seed = DEMO_SURFACES[0]
    grid = args.grid or grid
    for label, file in (("paper", None), ("fitted", str(cal["countability"].resolve()))):
        cfg = sandbox_config(terrain, grid, seed=seed, pixel_size_m=sandbox_pixel_size_m(*DEMO_PIXEL_TERRAIN_GRID))
        cfg = cfg.replace(countability=CountabilityConfig(mode="remove", file=file))
        _say(f"engine again: {name} in mode remove with the {label} countability")
        run_config(cfg, out / "loop" / f"{name}-{label}", command=f"ctem demo (loop, {label})")
        truth = read_truth(out / "loop" / f"{name}-{label}")
        loop[label] = {"countable": int(truth["countable"].sum()), "formed": len(truth)}
    timings["loop"] = time.perf_counter() - t0

    report = _report(out, surfaces, cal, fitted, PAPER, loop, timings, time.perf_counter() - t_start)
    _say(f"done in {time.perf_counter() - t_start:.0f} s: report {report}")
    return 0


def _curve_rows(fitted, paper):
    from ctem.countability import p_depth, p_shape

    rows = ["| R_d | p_d paper (Eq. 15) | p_d fitted | R_sigma | p_sigma paper (Eq. 16) | p_sigma fitted |",
            "|---|---|---|---|---|---|"]
    for r_d, r_s in zip((0.1, 0.3, 0.5, 0.7, 0.9, 1.0), (-1.5, -1.2, -0.9, -0.6, -0.3, 0.0)):
        rows.append(f"| {r_d:.1f} | {float(p_depth(r_d, paper)):.3f} | {float(p_depth(r_d, fitted)):.3f} | "
                    f"{r_s:.1f} | {float(p_shape(r_s, paper)):.3f} | {float(p_shape(r_s, fitted)):.3f} |")
    return "\n".join(rows)


def _report(out, surfaces, cal, fitted, paper, loop, timings, total_s):
    import os
    import platform

    from ctem import __version__
    from ctem.io import atomic_write_text

    lines = [
        "# ctem demo: the calibration loop on the embedded defaults",
        "",
        f"ctem {__version__}, {platform.platform()}, {os.cpu_count()} CPUs; {total_s:.0f} s in all "
        + "(" + ", ".join(f"{k} {v:.0f} s" for k, v in timings.items()) + ").",
        "",
        "## 1. Calibration surfaces (engine, `mode = \"measure\"`)",
        "",
        "| surface | terrain | grid | pixel [mm] | craters formed | marks by the image counter |",
        "|---|---|---|---|---|---|",
    ]
    for s in surfaces:
        lines.append(f"| {s['name']} | {s['terrain']} | {s['grid']}^2 | {s['pixel_size_m'] * 1e3:.2f} | "
                     f"{s['num_craters']} | {s['num_marks']} |")
    lines += [
        "",
        "Each surface was packaged without its truth (`packages/`) and counted by the image counter, "
        "which sees only `dem.tif` and `surface.json` (`counts/`). Run directories with the truth are "
        "in `runs/`.",
        "",
    ]
    for s in surfaces:
        if (out / "runs" / s["name"] / "rplot.png").is_file():
            lines.append(f"![R-plot of {s['name']}](runs/{s['name']}/rplot.png)")
    lines += [
        "",
        # the calibration section links its figures relative to calibration/
        cal["markdown"].replace("](calibration_", "](calibration/calibration_").replace("## Calibration", "## 2. Calibration", 1),
        "",
        "## 3. Recovered curves against the paper's Eqs. 15-16",
        "",
        _curve_rows(fitted, paper),
        "",
        "The image counter is a matched filter, not a person: it misses shallow, degraded craters "
        "differently from a human, so the fitted curves are the image counter's countability, not the "
        "paper's. The paper's curves came from one human counter (Fassett) on five surfaces.",
        "",
        "## 4. The loop closed: the engine with the fitted curves",
        "",
        "The first surface run again in `mode = \"remove\"` (tallies erase uncountable craters):",
        "",
        "| countability | craters formed | countable at the end |",
        "|---|---|---|",
    ]
    for label in ("paper", "fitted"):
        lines.append(f"| {label} | {loop[label]['formed']} | {loop[label]['countable']} |")
    lines += [
        "",
        f"The fitted file is `{Path(cal['countability']).relative_to(out)}`; any run reads it with "
        "`ctem run CONFIG.toml --countability FILE` or `[countability] file = ...`.",
        "",
        "Check it against real counts with the Sinus Medii equilibrium test (MRF15 Fig. 8; Gault 1970): "
        f"`ctem validate sinus-medii --countability {Path(cal['countability']).relative_to(out)} --out validate` "
        "writes `validate/validation.json` with our R of 11-62.5 m craters beside Gault's and a verdict "
        "(on 2 cores at the default 1000^2, 20-50 minutes depending on the machine, 48 measured on the "
        "slowest so far, with the level's quarters to show whether it has settled; `--grid 256` for a "
        "quick look).",
        "",
        "## How a person counts instead",
        "",
        "1. `ctem package runs/terra-alta --out packages/terra-alta` (already done here).",
        "2. `ctem count packages/terra-alta --counter YOURNAME` opens napari with the counting plugin; "
        "every mark is saved at once to `packages/terra-alta/counts-YOURNAME.csv` (see docs/counting.md).",
        "3. `ctem match --truth runs/terra-alta --counts packages/terra-alta/counts-YOURNAME.csv "
        "--out matches.csv`, then `ctem fit matches.csv --out countability.toml --plots figures/`.",
        "",
    ]
    report = out / "report.md"
    atomic_write_text(report, "\n".join(lines))
    return report
