"""Replay the peer benchmark list (../shared/bench/peer-2000-craters.csv) on our engine.

2000 craters given by final diameter (5-144 px) on a 1000 x 1000 periodic grid at 1 m/px,
centred on the grid, with the peer's two ejecta settings: truncated at 4 crater radii, and
our default reach (v1.1: 3 continuous-blanket radii, about 6.9 R). Prints milliseconds per
crater (all stages: form, ejecta with blanketing diffusion, tagging, slope collapse) and
the time of one tally of every tracked crater, beside the peer's figures from the list's
README (Cratermaker 2026.5.0a0 on a 2-core machine of the same kind).

Usage: ``.venv/bin/python benchmarks/bench_peer.py [--csv PATH] [--num N]``
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
DEFAULT_CSV = ROOT.parent / "shared" / "bench" / "peer-2000-craters.csv"
#: The peer's figures (README of the list): ms per crater, tally seconds.
PEER = {"truncated at 4 R": "105.6 ms (77 ms without tallies)", "default reach": "852 ms (first 200 craters)",
        "tally": "29.2 s for 1118 observed craters", "setup": "85 s (43 s reloaded)"}


def config(craters, truncation):
    from ctem.config import (CountabilityConfig, CraterSpec, EjectaConfig, RunSection, SimulationConfig,
                             SurfaceConfig, TallyConfig, TargetConfig)

    return SimulationConfig(
        surface=SurfaceConfig(grid_size=1000, pixel_size_m=1.0),
        target=TargetConfig(preset="ctem-lunar"),
        craters=tuple(CraterSpec(x_m=float(500.0 + x), y_m=float(500.0 + y), diameter_m=float(d))
                      for x, y, d in craters),
        ejecta=EjectaConfig(truncation_radii=truncation),
        tally=TallyConfig(cadence=10**9, adaptive=False),
        countability=CountabilityConfig(mode="remove"),
        run=RunSection(seed=42, progress=False, batch_size=2000))


def main(argv=None):
    import pandas as pd

    from bench_runs import machine
    from ctem import tally
    from ctem.run import simulate

    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--csv", default=str(DEFAULT_CSV))
    p.add_argument("--num", type=int, default=None, help="replay only the first N craters")
    p.add_argument("--append", metavar="FILE.md",
                   help="write the tables as this file's peer section (other sections are kept)")
    a = p.parse_args(argv)
    t = pd.read_csv(a.csv)
    rows = list(zip(t["x_px"], t["y_px"], t["d_px"]))[: a.num]
    print(f"machine: {machine()}")
    simulate(config(rows[:5], 4.0))  # compile / load the numba cache
    out = []
    for label, trunc in (("truncated at 4 R", 4.0), ("default reach", None)):
        t0 = time.perf_counter()
        res = simulate(config(rows, trunc))
        wall = time.perf_counter() - t0
        form_s = res.timings_s["form_tag"]
        t1 = time.perf_counter()
        again = tally.tally(res.state.layers, res.state.surface.elevation_m, mode="measure")
        tally_s = time.perf_counter() - t1
        out.append((label, len(rows), 1e3 * form_s / len(rows), 1e3 * wall / len(rows), tally_s,
                    int(again.countable.sum()), PEER[label]))
    lines = ["## Side by side with the peer (Cratermaker) on ../shared/bench/peer-2000-craters.csv", "",
             f"Machine: {machine()}. 1000^2 periodic grid at 1 m/px, the 2000 craters given by final diameter "
             "(impactors by the inverse scaling at 18.3 km/s, vertical), target ctem-lunar, all stages on; "
             "'ms/crater (loop)' is the compiled impact loop, the whole-run figure adds drawing, scaling, "
             "ejecta tables and the final tally. The peer's figures are from the list's README.", ""]
    print("\n| ejecta | craters | ms/crater (loop) | ms/crater (whole run incl. set-up, final tally, I/O-free) "
          "| one tally [s] | countable | peer (Cratermaker) |")
    print("|---|---|---|---|---|---|---|")
    lines += ["| ejecta | craters | ms/crater (loop) | ms/crater (whole run) | one tally [s] | countable | "
              "peer (Cratermaker) |", "|---|---|---|---|---|---|---|"]
    for r in out:
        row = f"| {r[0]} | {r[1]} | {r[2]:.2f} | {r[3]:.2f} | {r[4]:.2f} | {r[5]} | {r[6]} |"
        print(row)
        lines.append(row)
    print(f"\npeer: one tally {PEER['tally']}; grid set-up {PEER['setup']}")
    lines += ["", f"Peer: one tally {PEER['tally']}; grid set-up {PEER['setup']}. Ours needs no set-up beyond "
              "numba's cached compilation (excluded above).", "",
              "| stages on (ejecta at 4 R) | ms/crater (loop) | stage increment [ms/crater] |", "|---|---|---|"]
    from ctem.config import DegradationConfig, EjectaConfig

    base = config(rows, 4.0)
    variants = {"form + tagging": base.replace(ejecta=EjectaConfig(enabled=False),
                                               degradation=DegradationConfig(slope_collapse=False)),
                "+ ejecta": base.replace(ejecta=EjectaConfig(truncation_radii=4.0, blanketing=False),
                                         degradation=DegradationConfig(slope_collapse=False)),
                "+ blanketing diffusion": base.replace(degradation=DegradationConfig(slope_collapse=False)),
                "+ slope collapse (all)": base}
    print("\n| stages on (ejecta at 4 R) | ms/crater (loop) | stage increment [ms/crater] |")
    print("|---|---|---|")
    prev = 0.0
    increments = {}
    for label, c in variants.items():
        ms = 1e3 * simulate(c).timings_s["form_tag"] / len(rows)
        print(f"| {label} | {ms:.2f} | {ms - prev:+.2f} |")
        lines.append(f"| {label} | {ms:.2f} | {ms - prev:+.2f} |")
        increments[label] = ms - prev
        prev = ms
    top = max(increments, key=increments.get)
    lines += ["", f"The largest increment on this list is '{top.lstrip('+ ')}' ({increments[top]:.2f} ms of "
              f"{prev:.2f} ms per crater). Every fresh bowl is steeper than the critical slope near its rim "
              "(the parabola's rim slope 2d/R = 0.76 > 0.7), so slope collapse works on every crater of more "
              "than about 20 px (`ctem/_kernels/collapse.py` says how many passes it needs).", ""]
    if a.append:
        from bench_runs import replace_sections

        replace_sections(a.append, "\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
