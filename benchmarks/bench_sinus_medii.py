"""The Sinus Medii test as a user runs it: ``ctem validate sinus-medii --grid N --seed S``,
the whole command in a fresh process, on the machine's cores.

Prints the wall time, the peak resident memory (``os.wait4``), the impacts and craters, the
share of the run's time in the tallies and in the impact loop (``run.json``), the tallies'
cost per tally, and the level R_10_60 with its verdict (``validation.json``). Issue 15's
targets: the default 1000^2 within 20 minutes on 2 cores, the paper's 2000^2 within 90, in
at most 8 GB.

Usage::

    .venv/bin/python benchmarks/bench_sinus_medii.py [--grid 1000] [--seed 1] [--json OUT] [--keep DIR [--resume]]

A run longer than a sitting (the paper's 2000^2 takes hours on a slow machine) goes in
segments: with ``--keep DIR`` a command that stops before its end (killed, interrupted)
is recorded in ``--json`` as an interrupted segment, and ``--resume`` continues it
(``ctem validate ... --resume``) and adds its segment. The wall printed is then the sum
over the segments and the peak the largest; the run's timings (impact loop, tallies) are
those of the last segment, the one that wrote ``run.json`` (a killed process writes none).
The time lost since the last checkpoint (the test writes one every tenth of its run)
counts in the wall.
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

from ctem.run import CHECKPOINT_NAME  # noqa: E402
from ctem.validate import SERIES_NAME  # noqa: E402


def one_run(grid: int, seed: int, out: Path, segments: list | None = None) -> dict:
    """One ``ctem validate sinus-medii`` command in a fresh process: wall, peak, run.json, report.

    With `segments` (the earlier segments of an interrupted run in `out`) the command
    resumes it, and the row's wall is the sum over the segments. A command that fails leaves a row with
    ``"interrupted": True`` where `out` holds a checkpoint to resume, and raises otherwise;
    the run's timings are those of the last segment (module docstring).
    """
    resume = segments is not None
    if not resume:
        shutil.rmtree(out, ignore_errors=True)
    cmd = [sys.executable, "-m", "ctem.cli", "validate", "sinus-medii", "--grid", str(grid), "--seed", str(seed),
           "--out", str(out), "--no-progress"] + (["--resume"] if resume else [])
    segments = list(segments or [])
    try:
        wall, peak_mb = timed_command(cmd)
    except RuntimeError as exc:
        if not (out / CHECKPOINT_NAME).is_file():
            raise
        _, wall, peak_mb = exc.args
        series = json.loads((out / SERIES_NAME).read_text())["series"]
        segments.append({"wall_s": wall, "peak_mb": peak_mb, "interrupted": True})
        return {"grid": grid, "seed": seed, "interrupted": True, "segments": segments,
                "last_tally_position": series[-1]["position"] if series else 0}
    info = json.loads((out / "run.json").read_text())
    report = json.loads((out / "validation.json").read_text())
    t = info["timings_s"]
    segments.append({"wall_s": wall, "peak_mb": peak_mb})
    return {"grid": grid, "seed": seed, "wall_s": sum(s["wall_s"] for s in segments),
            "peak_mb": max(s["peak_mb"] for s in segments), "segments": segments,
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
    p.add_argument("--resume", action="store_true", help="continue the interrupted run in --keep DIR, whose "
                   "earlier segments --json holds")
    args = p.parse_args(argv)
    if args.resume:
        if not (args.keep and args.json and Path(args.json).is_file()):
            p.error("--resume needs --keep DIR and the --json file of the interrupted run")
        old = json.loads(Path(args.json).read_text())
        if not old.get("interrupted") or (old["grid"], old["seed"]) != (args.grid, args.seed):
            p.error(f"--resume: {args.json} is not an interrupted run of grid {args.grid}, seed {args.seed}")
        row = one_run(args.grid, args.seed, Path(args.keep), old["segments"])
    elif args.keep:
        row = one_run(args.grid, args.seed, Path(args.keep))
    else:
        with tempfile.TemporaryDirectory() as tmp:
            row = one_run(args.grid, args.seed, Path(tmp) / "sm")
    print(f"bench_sinus_medii: {machine()}; load average {os.getloadavg()[0]:.2f} at the end")
    if row.get("interrupted"):
        seg = row["segments"][-1]
        print(f"  interrupted after {seg['wall_s'] / 60:.1f} min (peak {seg['peak_mb']:.0f} MB), last tally at impact "
              f"{row['last_tally_position']:,}; continue with --keep {args.keep} --resume --json {args.json}")
        if args.json:
            Path(args.json).write_text(json.dumps({"machine": machine(), **row}, indent=1))
        return 1
    if len(row["segments"]) > 1:
        print(f"  {len(row['segments'])} segments (interrupted, then resumed): the wall below is their sum, the "
              "impact loop and tallies those of the last")
    print(f"  ctem validate sinus-medii --grid {row['grid']} --seed {row['seed']}: {row['wall_s'] / 60:.1f} min wall, "
          f"peak {row['peak_mb']:.0f} MB")
    print(f"  {row['num_impacts']:,} impacts, {row['num_craters']:,} craters tracked, "
          f"{row['num_untracked']:,} formed untracked, {row['num_tallies']} tallies")
    total = max(row["total_s"], 1e-9)
    print(f"  impact loop {row['loop_s']:.0f} s ({100 * row['loop_s'] / total:.0f} %), waiting for the drawing threads "
          f"{row['draw_wait_s']:.0f} s ({100 * row['draw_wait_s'] / total:.0f} %), tallies {row['tally_s']:.0f} s "
          f"({100 * row['tally_s'] / total:.0f} %" + ("" if len(row["segments"]) > 1 else
                                                        f", {row['tally_s'] / max(row['num_tallies'], 1):.2f} s a tally") + ")")
    quarters = " / ".join(f"{q['mean']:.4f}" for q in row["quarters"] or [])
    print(f"  R_10_60 {row['r_10_60']}, verdict {row['verdict']}, settled {row['settled']} (quarters {quarters})")
    if args.json:
        Path(args.json).write_text(json.dumps({"machine": machine(), **row}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
