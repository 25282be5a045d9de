"""Mare Nostrum as a user runs it: ``ctem sandbox mare-nostrum --grid N --seed 1 --out DIR``,
whole command, on one thread and on all cores, alternating, best of ``--repeat``.

The figures of issue 18's target (2000^2 within 60 s wall, at most 2 GB, outputs at most
10 % of the wall time): the command's wall time (process start to exit: imports, numba's
cached kernels, the run, the outputs), its peak resident memory (``os.wait4``), and, from
the run's ``run.json``, the loop's stages and the share of outputs and plots. The one-
thread rows are the baseline measured in the same session; both give the same bits
(``tests/ctem/test_waves.py``), which this script checks by the ``dem.tif`` hash.

Usage::

    .venv/bin/python benchmarks/bench_mare_nostrum.py [--grid 2000] [--repeat 3] [--threads 1,2] [--json OUT]
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import shutil
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_runs import machine, timed_command  # noqa: E402  (the benchmarks' one machine line)


def one_run(grid: int, threads: int, workdir: Path) -> dict:
    """One ``ctem sandbox`` command in a fresh process; its wall time, peak memory and run.json."""
    out = workdir / f"mn{grid}_t{threads}"
    shutil.rmtree(out, ignore_errors=True)
    cmd = [sys.executable, "-m", "ctem.cli", "sandbox", "mare-nostrum", "--grid", str(grid), "--seed", "1",
           "--out", str(out), "--no-progress"]
    wall, peak_mb = timed_command(cmd, {"NUMBA_NUM_THREADS": str(threads)})
    info = json.loads((out / "run.json").read_text())
    digest = hashlib.sha256((out / "dem.tif").read_bytes()).hexdigest()[:16]
    shutil.rmtree(out, ignore_errors=True)
    t = info["timings_s"]
    return {"threads": threads, "wall_s": wall, "peak_mb": peak_mb, "num_craters": info["num_craters"],
            "loop_s": t.get("form_tag", 0.0), "tally_s": t.get("tally", 0.0), "outputs_s": t.get("outputs", 0.0),
            "plots_s": t.get("plots", 0.0), "compile_s": t.get("compile", 0.0), "dem_sha256": digest}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--grid", type=int, default=2000)
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--threads", default=f"1,{os.cpu_count()}", help="thread counts to alternate (default 1,cores)")
    p.add_argument("--json", metavar="OUT")
    args = p.parse_args(argv)
    counts = [int(x) for x in args.threads.split(",")]
    print(f"Machine: {machine()}; load average {os.getloadavg()[0]:.2f} at the start", flush=True)
    rows = []
    with tempfile.TemporaryDirectory(prefix="ctem-bench-mn-") as tmp:
        one_run(min(args.grid, 100), counts[-1], Path(tmp))  # load the kernels once (numba's cache)
        for r in range(args.repeat):
            for th in (counts if r % 2 == 0 else counts[::-1]):
                row = one_run(args.grid, th, Path(tmp))
                row["round"] = r + 1
                rows.append(row)
                print(json.dumps(row), flush=True)
    print(f"load average {os.getloadavg()[0]:.2f} at the end")
    print(f"\nmare-nostrum {args.grid}^2, {rows[0]['num_craters']} craters, best of {args.repeat} per thread count\n")
    print("| threads | wall [s] | loop [s] | tally [s] | outputs + plots [s] | outputs share | peak [MB] | dem.tif |")
    print("|---|---|---|---|---|---|---|---|")
    best = {}
    for th in counts:
        mine = [r for r in rows if r["threads"] == th]
        b = min(mine, key=lambda r: r["wall_s"])
        best[th] = b
        io_s = b["outputs_s"] + b["plots_s"]
        print(f"| {th} | {b['wall_s']:.1f} | {b['loop_s']:.1f} | {b['tally_s']:.1f} | {io_s:.1f} | "
              f"{100 * io_s / b['wall_s']:.0f} % | {max(r['peak_mb'] for r in mine):.0f} | {b['dem_sha256']} |")
    if len(counts) > 1:
        print(f"\nwall ratio {counts[0]} / {counts[-1]} threads: {best[counts[0]]['wall_s'] / best[counts[-1]]['wall_s']:.2f}; "
              f"same dem.tif bits: {len({r['dem_sha256'] for r in rows}) == 1}")
    if args.json:
        Path(args.json).write_text(json.dumps({"machine": machine(), "grid": args.grid, "rows": rows}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
