"""Benchmark of the tag layers and the tally at the issue's scale.

A 2000 x 2000 grid with 10 tag layers, per-crater arrays for 10^6 formed craters, and
10^5 craters tagged (N(>D) ~ D^-2 between 3 and 300 px, random centres, paper cookie
cutting). Measures: the memory held (and the process's peak RSS), the time per tagging
call, and the time of one full tally (measure + p-score + removal).

Run: ``.venv/bin/python benchmarks/bench_tally.py [--grid N] [--tracked M]``.
"""

import argparse
import os
import platform
import resource
import time

import numpy as np


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--grid", type=int, default=2000)
    parser.add_argument("--layers", type=int, default=10)
    parser.add_argument("--tracked", type=int, default=100_000)
    parser.add_argument("--formed", type=int, default=1_000_000)
    args = parser.parse_args(argv)

    from ctem.tags import TagLayers, tag_crater
    from ctem.tally import tally
    import numba

    print(f"machine: {platform.machine()} {platform.processor() or ''}, {os.cpu_count()} cpus, "
          f"python {platform.python_version()}, numpy {np.__version__}, numba {numba.__version__}")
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
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e6
    print(f"peak RSS: {peak:.2f} GB")


if __name__ == "__main__":
    main()
