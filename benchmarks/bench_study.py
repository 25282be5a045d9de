"""Benchmark of the lunar study: one full-size regional run and one full-size global run.

Usage::

    .venv/bin/python benchmarks/bench_study.py [--level 5e-6] [--out benchmarks/last_study.json]

Each run goes in its own subprocess, so that its peak memory (``ru_maxrss``) is its own,
and reports the wall time of each stage from ``run.json`` (``draw_scale``, ``form_tag``,
``tally``, ``diffusion``, ``io``, outputs) and their shares. The projection of the paper's
ensembles (MRF15 Sec. 3: 100-1000 runs per level) on N cores assumes independent runs
(one per core, as ``ctem study`` schedules them) and the measured time per run at this
level; a global run stops at its second megabasin, so its cost per run is the measured
one times the fraction of the sequence it forms. The numbers are this machine's, printed
with it; on a shared machine they are upper bounds.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import textwrap
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

CASE = textwrap.dedent("""
    import json, resource, sys, tempfile, time
    from pathlib import Path
    from ctem.study import driver
    kind, level, grid = sys.argv[1], float(sys.argv[2]), int(sys.argv[3])
    out = Path(tempfile.mkdtemp())
    t0 = time.perf_counter()
    driver.run_study(kind, [level], 1, out, grid_size=grid, processes=False, workers=1, progress=False)
    wall = time.perf_counter() - t0
    row = json.loads(next(out.glob("level_*/run_0000.json")).read_text())
    print(json.dumps({"kind": kind, "level": level, "grid": grid, "wall_s": wall, "row_wall_s": row["wall_s"],
                      "timings_s": row["timings_s"], "num_impacts": row["num_impacts"],
                      "stopped_at": row["stopped_at"],
                      "max_rss_gb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e6}))
""")


def run_case(kind: str, level: float, grid: int) -> dict:
    """One study run of `kind` in a fresh subprocess; its timings and peak memory."""
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    out = subprocess.run([sys.executable, "-c", CASE, kind, repr(level), str(grid)], capture_output=True,
                         text=True, check=True, env=env, cwd=ROOT)
    return json.loads(out.stdout.strip().splitlines()[-1])


def shares(timings: dict) -> dict:
    """Share of each stage in the run's total [fraction]."""
    total = timings["total"]
    return {k: v / total for k, v in timings.items() if k not in ("total", "wall") and total > 0}


def projection(wall_s: float, runs: int, cores: int) -> float:
    """Wall time [s] of `runs` independent runs of `wall_s` on `cores` cores (whole waves)."""
    return -(-runs // cores) * wall_s


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--level", type=float, default=5e-6)
    p.add_argument("--grid", type=int, default=2000)
    p.add_argument("--out", default=str(ROOT / "benchmarks" / "last_study.json"))
    a = p.parse_args(argv)
    report = {"machine": f"{platform.node()} {platform.machine()} {os.cpu_count()} cores, "
                         f"load {os.getloadavg()[0]:.1f}", "cases": []}
    for kind in ("regional", "global"):
        case = run_case(kind, a.level, a.grid)
        case["shares"] = shares(case["timings_s"])
        case["projection_h"] = {f"{runs} runs x {levels} levels on {cores} cores":
                                projection(case["row_wall_s"], runs * levels, cores) / 3600
                                for levels, runs in ((4, 1000), (7, 1000)) for cores in (2, 64, 512)}
        report["cases"].append(case)
        print(json.dumps(case, indent=1))
    Path(a.out).write_text(json.dumps(report, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
