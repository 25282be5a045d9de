"""The Sinus Medii test as a user runs it: ``ctem validate sinus-medii --grid N --seed S``,
the whole command in a fresh process, on the machine's cores.

Prints the wall time, the peak resident memory (``os.wait4``), the impacts and craters, the
share of the run's time in the tallies and in the impact loop (``run.json``), the tallies'
cost per tally, and the level R_10_60 with its verdict (``validation.json``). Issue 15's
targets: the default 1000^2 within 20 minutes on 2 cores, the paper's 2000^2 within 90, in
at most 8 GB.

Usage::

    .venv/bin/python benchmarks/bench_sinus_medii.py [--grid 1000] [--seed 1] [--json OUT] [--keep DIR]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_runs import machine, timed_command  # noqa: E402  (the benchmarks' one machine line)


def one_run(grid: int, seed: int, out: Path) -> dict:
    """One ``ctem validate sinus-medii`` command in a fresh process: wall, peak, run.json, report."""
    shutil.rmtree(out, ignore_errors=True)
    cmd = [sys.executable, "-m", "ctem.cli", "validate", "sinus-medii", "--grid", str(grid), "--seed", str(seed),
           "--out", str(out), "--no-progress"]
    wall, peak_mb = timed_command(cmd)
    info = json.loads((out / "run.json").read_text())
    report = json.loads((out / "validation.json").read_text())
    t = info["timings_s"]
    return {"grid": grid, "seed": seed, "wall_s": wall, "peak_mb": peak_mb,
            "num_impacts": info["num_impacts"], "num_craters": info["num_craters"],
            "num_untracked": info.get("num_untracked", 0), "num_tallies": info["num_tallies"],
            "loop_s": t.get("form_tag", 0.0), "draw_wait_s": t.get("draw_scale", 0.0), "tally_s": t.get("tally", 0.0),
            "total_s": t.get("total", 0.0), "timings_s": t,
            "r_10_60": report.get("R_10_60"), "verdict": report.get("verdict"), "settled": report.get("settled"),
            "quarters": report.get("quarters")}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--grid", type=int, default=1000)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--json", metavar="OUT")
    p.add_argument("--keep", metavar="DIR", help="make the run directory DIR (replaced if it exists) and keep it, "
                   "e.g. build/validation/sinus-medii-two-layer-1000-s1 for scripts/validation/sinus_medii.py")
    args = p.parse_args(argv)
    if args.keep:
        row = one_run(args.grid, args.seed, Path(args.keep))
    else:
        with tempfile.TemporaryDirectory() as tmp:
            row = one_run(args.grid, args.seed, Path(tmp) / "sm")
    print(f"bench_sinus_medii: {machine()}; load average {os.getloadavg()[0]:.2f} at the end")
    print(f"  ctem validate sinus-medii --grid {row['grid']} --seed {row['seed']}: {row['wall_s'] / 60:.1f} min wall, "
          f"peak {row['peak_mb']:.0f} MB")
    print(f"  {row['num_impacts']:,} impacts, {row['num_craters']:,} craters tracked, "
          f"{row['num_untracked']:,} formed untracked, {row['num_tallies']} tallies")
    total = max(row["total_s"], 1e-9)
    print(f"  impact loop {row['loop_s']:.0f} s ({100 * row['loop_s'] / total:.0f} %), waiting for the drawing threads "
          f"{row['draw_wait_s']:.0f} s ({100 * row['draw_wait_s'] / total:.0f} %), tallies {row['tally_s']:.0f} s "
          f"({100 * row['tally_s'] / total:.0f} %, {row['tally_s'] / max(row['num_tallies'], 1):.2f} s a tally)")
    quarters = " / ".join(f"{q['mean']:.4f}" for q in row["quarters"] or [])
    print(f"  R_10_60 {row['r_10_60']}, verdict {row['verdict']}, settled {row['settled']} (quarters {quarters})")
    if args.json:
        Path(args.json).write_text(json.dumps({"machine": machine(), **row}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
