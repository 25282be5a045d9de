"""Validation section of the simulation runs (issue 6): MRF15 Table 1.

Every number is computed when this runs: the five calibration surfaces of
:mod:`ctem.sandbox` are drawn exactly as ``ctem sandbox`` draws them (the produced
counts depend only on the draws) and the two small ones are run in full. The Sinus
Medii test has its own section (``scripts/validation/sinus_medii.py``).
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
    return "\n".join(lines)


if __name__ == "__main__":
    print(section())
