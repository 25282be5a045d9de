"""Where a Mare Nostrum run's memory goes: the resident memory (RSS) of the process at the
start and end of each phase of ``ctem sandbox mare-nostrum --grid N --seed 1``, and the
peak inside each phase, sampled every 20 ms by a thread.

Phases: the impact loop with its intermediate tallies, the final tally, the truth table,
and the outputs (DEM, truth table, R-plots, run.json). Printed per phase: RSS at its end
[MB], the phase's peak [MB], and the peak per crater [B] above the RSS before the run (the
grids, tag layers and libraries are in that base only in part: the tag layers grow as
craters pile up). Run on demand, on a quiet machine if the times matter (here they do
not).

Usage::

    .venv/bin/python benchmarks/bench_memory.py [--grid 1000] [--json OUT]
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import sys
import tempfile
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_runs import ROOT, machine  # noqa: E402  (the benchmarks' one machine line)

sys.path.insert(0, str(ROOT))


def rss_mb() -> float:
    """Resident memory of this process [MB] (Linux /proc)."""
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


class Sampler:
    """RSS every `period_s` on a thread; :meth:`phase` records each phase's end and peak."""

    def __init__(self, period_s: float = 0.02):
        self.period_s, self.peak, self.rows, self._stop = period_s, rss_mb(), [], False
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self):
        while not self._stop:
            self.peak = max(self.peak, rss_mb())
            time.sleep(self.period_s)

    @contextlib.contextmanager
    def phase(self, name: str):
        self.peak = rss_mb()
        t0 = time.perf_counter()
        try:
            yield
        finally:
            now = rss_mb()
            self.rows.append({"phase": name, "end_mb": now, "peak_mb": max(self.peak, now),
                              "seconds": time.perf_counter() - t0})

    def stop(self):
        self._stop = True
        self._thread.join()


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--grid", type=int, default=1000)
    p.add_argument("--json", type=Path)
    args = p.parse_args(argv)

    from ctem.run import loop as loop_mod
    from ctem.run import result as result_mod
    from ctem.sandbox import sandbox_config

    cfg = sandbox_config("mare-nostrum", grid=args.grid, seed=1)
    sampler = Sampler()
    base = rss_mb()
    real_tally, real_truth, real_write = loop_mod._Run.tally, loop_mod.truth_table, result_mod.write_run_directory
    loop_phase = sampler.phase("impact loop and its tallies")
    loop_phase.__enter__()

    def tally(self, final=False):
        if not final:
            return real_tally(self, final)
        loop_phase.__exit__(None, None, None)
        with sampler.phase("final tally"):
            return real_tally(self, final)

    def truth(*a, **k):
        with sampler.phase("truth table"):
            return real_truth(*a, **k)

    def write(*a, **k):
        with sampler.phase("outputs (dem, truth, R-plots, run.json)"):
            return real_write(*a, **k)

    loop_mod._Run.tally, loop_mod.truth_table, result_mod.write_run_directory = tally, truth, write
    try:
        with tempfile.TemporaryDirectory() as tmp:
            res = result_mod.run_config(cfg, Path(tmp) / "run", progress=False, command="bench_memory")
            num = int(res.info["num_craters"])
    finally:
        sampler.stop()
        loop_mod._Run.tally, loop_mod.truth_table, result_mod.write_run_directory = real_tally, real_truth, real_write
    print(f"bench_memory: mare-nostrum {args.grid}^2 seed 1, {num:,} craters; {machine()}")
    print(f"  RSS before the run: {base:.0f} MB")
    for r in sampler.rows:
        print(f"  {r['phase']:<42} end {r['end_mb']:7.0f} MB  peak {r['peak_mb']:7.0f} MB  "
              f"({(r['peak_mb'] - base) * 2**20 / num:6.0f} B/crater above the base)  {r['seconds']:6.1f} s")
    if args.json:
        args.json.write_text(json.dumps({"grid": args.grid, "num_craters": num, "base_mb": base,
                                         "phases": sampler.rows, "machine": machine()}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
