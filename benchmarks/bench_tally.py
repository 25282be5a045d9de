"""Benchmark of the tag layers and the tally at the issue's scale, and of incremental tallies.

Part ``layers``: a 2000 x 2000 grid with 10 tag layers, per-crater arrays for 10^6 formed
craters, and 10^5 craters tagged (N(>D) ~ D^-2 between 3 and 300 px, random centres, paper
cookie cutting). Measures: the memory held (and the process's peak RSS), the time per
tagging call, and the time of one full tally (measure + p-score + removal).

Part ``run``: the Sinus Medii test's run (``ctem validate sinus-medii``:
:func:`ctem.sandbox.sinus_medii_config`, remove mode, 200 tallies at a fixed cadence) on a
``--run-grid`` grid with ``--run-impacts`` impacts, run twice on the same machine: with full tallies (every crater measured, ``simulate(full_tally=True)``)
and with incremental ones (the default). Prints each run's tally time and its share of
the run's time, the ratio of the incremental to the full tally time, the craters measured
per tally, and checks that the two runs give the same surface and truth table. Times are
the process's CPU seconds by default (``--clock cpu``: the benchmark machines are shared,
and the loop is single-threaded), or wall seconds (``--clock wall``).

Run: ``.venv/bin/python benchmarks/bench_tally.py [--part layers|run|all] [--grid N]
[--tracked M] [--run-grid N] [--run-impacts M]``.
"""

import argparse
import os
import resource
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from bench_runs import machine  # noqa: E402  (the benchmarks' one machine line)


def bench_layers(args) -> None:
    """Part ``layers`` (module docstring)."""
    from ctem.tags import TagLayers, tag_crater
    from ctem.tally import tally

    n, px = args.grid, 1.0
    rng = np.random.default_rng(1)
    layers = TagLayers.empty(n, num_layers=args.layers, max_num_craters=args.formed)
    print(f"tag layers + per-crater arrays: {layers.nbytes / 1e6:.0f} MB "
          f"(estimate with tally work arrays: {TagLayers.estimate_nbytes(n, args.layers, args.formed) / 1e9:.2f} GB)")
    elevation_m = rng.normal(0.0, 1.0, (n, n))
    dmin, dmax = 3.0, 300.0
    u = rng.random(args.tracked)
    d_px = dmin * (1 - u * (1 - (dmin / dmax) ** 2)) ** -0.5
    xy = rng.uniform(0, n * px, (args.tracked, 2))
    # Ids spread over the formed range, as in a run where most formed craters are gone.
    ids = np.sort(rng.choice(np.arange(1, args.formed + 1), args.tracked, replace=False))
    tag_crater(layers, elevation_m, pixel_size_m=px, x_m=1.0, y_m=1.0, diameter_m=3.0,
               crater_id=int(ids[0]), plane=(0.0, 0.0, 0.0))  # compile
    t0 = time.perf_counter()
    for k in range(args.tracked):
        tag_crater(layers, elevation_m, pixel_size_m=px, x_m=xy[k, 0], y_m=xy[k, 1],
                   diameter_m=d_px[k] * px, crater_id=int(ids[k]), plane=(0.0, 0.0, 0.0))
    t_tag = time.perf_counter() - t0
    small = d_px < 10
    print(f"tagging: {args.tracked} craters in {t_tag:.2f} s "
          f"({1e6 * t_tag / args.tracked:.1f} us per crater on average; {small.mean():.0%} are < 10 px)")
    t0 = time.perf_counter()
    for k in np.nonzero(small)[0][:2000]:
        tag_crater(layers, elevation_m, pixel_size_m=px, x_m=xy[k, 0], y_m=xy[k, 1],
                   diameter_m=d_px[k] * px, crater_id=int(ids[k]), plane=(0.0, 0.0, 0.0))
    t_small = (time.perf_counter() - t0) / min(2000, small.sum())
    print(f"tagging a crater < 10 px across: {1e6 * t_small:.1f} us (incl. Python wrapper)")
    print(f"stored tags: {(layers.tag_id != 0).sum():,} of {layers.tag_id.size:,} slots; "
          f"dropped (full layers): {layers.num_dropped}, cookie-cut: {layers.num_cut}")
    tally(layers, elevation_m, mode="measure")  # compile (and a first full pass)
    t0 = time.perf_counter()
    res = tally(layers, elevation_m, mode="measure")
    t_measure = time.perf_counter() - t0
    t0 = time.perf_counter()
    res = tally(layers, elevation_m, mode="remove")
    t_remove = time.perf_counter() - t0
    tracked = (res.n_pixels > 0).sum()
    print(f"tally (measure): {t_measure:.2f} s; tally (remove, {res.erased_now.sum()} erased): "
          f"{t_remove:.2f} s; tracked craters: {tracked}")


class _CpuClock:
    """Stands in for the ``time`` module of :mod:`ctem.run.loop` so that its timings are
    CPU seconds of this process (``perf_counter`` is the only function it calls)."""

    perf_counter = staticmethod(time.process_time)


def bench_run(args) -> None:
    """Part ``run`` (module docstring)."""
    import ctem.run.loop as run_loop
    from ctem.run import simulate
    from ctem.sandbox import sinus_medii_config

    cfg = sinus_medii_config(grid=args.run_grid, num_impacts=args.run_impacts)
    if args.clock == "cpu":
        run_loop.time = _CpuClock
    # Outside the timing: compile (or load from the numba cache) both paths, and build the
    # ejecta tables of these impacts (cached per process, ctem.ejecta.ejecta_table).
    small = sinus_medii_config(grid=128, num_impacts=20_000)
    for full in (True, False):
        simulate(small, progress=False, full_tally=full)
    print(f"run: the Sinus Medii test, {args.run_grid}^2 px of {cfg.surface.pixel_size_m} m, "
          f"{args.run_impacts} impacts, {args.clock} seconds", flush=True)
    results = {}
    for full in (True, False):
        measured = []
        r = simulate(cfg, progress=False, full_tally=full,
                     on_tally=lambda pos, state, res: measured.append((res.num_measured,
                                                                        int((~res.erased).sum()))))
        t = r.timings_s
        results[full] = r
        label = "full tallies       " if full else "incremental tallies"
        share = t["tally"] / t["total"]
        per = np.array(measured[1:] or [(0, 0)])
        print(f"{label}: {r.state.num_tallies} tallies, run {t['total']:.1f} s, of which tally "
              f"{t['tally']:.1f} s ({share:.1%}), {1e3 * t['tally'] / max(r.state.num_tallies, 1):.1f} ms "
              f"per tally; craters measured per intermediate tally: mean {per[:, 0].mean():.0f} of "
              f"{per[:, 1].mean():.0f} tracked", flush=True)
    full_t, inc_t = results[True].timings_s["tally"], results[False].timings_s["tally"]
    print(f"incremental / full tally time on the same run: {inc_t / full_t:.3f}")
    same = (np.array_equal(results[True].state.surface.elevation_m, results[False].state.surface.elevation_m)
            and results[True].truth.equals(results[False].truth))
    print(f"same surface and truth table: {same}")
    if not same:
        raise SystemExit("incremental and full tallies differ")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--part", choices=("layers", "run", "all"), default="all")
    parser.add_argument("--grid", type=int, default=2000)
    parser.add_argument("--layers", type=int, default=10)
    parser.add_argument("--tracked", type=int, default=100_000)
    parser.add_argument("--formed", type=int, default=1_000_000)
    parser.add_argument("--run-grid", type=int, default=2000)
    parser.add_argument("--run-impacts", type=int, default=50_000)
    parser.add_argument("--clock", choices=("cpu", "wall"), default="cpu")
    args = parser.parse_args(argv)
    print(f"machine: {machine()}; load average {os.getloadavg()[0]:.1f}", flush=True)
    if args.part in ("layers", "all"):
        bench_layers(args)
    if args.part in ("run", "all"):
        bench_run(args)
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e6
    print(f"peak RSS: {peak:.2f} GB")


if __name__ == "__main__":
    main()
