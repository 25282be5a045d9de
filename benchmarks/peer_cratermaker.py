"""Replay the peer benchmark list on Cratermaker (the peer); run BY the peer's Python.

This script never imports ``ctem``: it runs in a separate virtual environment holding
Cratermaker 2026.5.0a0 (the recipe is in ``benchmarks/README.md``) and is started by
``benchmarks/bench_peer.py --peer-python PATH``, which alternates it with our engine.

What it sets up, the same list and the same grid as ``bench_peer.py``:

* a ``hireslocal`` surface on the Moon with 1 m faces inside a local disk of the area of a
  1000 x 1000 px square (radius 1000 / sqrt(pi) m = 564.2 m), centred at (0, 0) deg; the
  superdomain outside it is Cratermaker's own default;
* ``basicmoon`` morphology with ``ejecta_truncation`` (in crater radii from the centre,
  ``BasicMoonMorphology.rmax``) set to ``--truncation`` (4 by default), counting on,
  everything else Cratermaker's defaults;
* the craters of ``peer-2000-craters.csv`` by final diameter (``Crater.maker(diameter=...)``,
  metres), at ``x_px, y_px`` metres from the local centre, mapped onto the sphere as
  longitude ``x / R`` and latitude ``y / R`` (radians; R the target radius; error under
  1e-7 of a pixel across the patch).

What it times (``time.perf_counter`` wall and ``time.process_time`` CPU seconds):

* ``setup``: ``cratermaker.Simulation(...)``, which builds the grid or reloads it from
  ``--simdir`` when an earlier run left it there (``grid_reused`` says which);
* ``warmup``: the first crater of the list emplaced on its own, reported and not counted
  per crater (Cratermaker's first emplacement on a fresh process is slow: 425-538 s wall,
  126-135 s CPU on the 1-million-face grid, on a loaded 2-core machine);
* ``emplace``: the other N-1 craters in one ``Simulation.emplace(list)`` call; the
  tallies Cratermaker runs inside it (``Counting.tally`` at the end of the call, and after
  every 2000 craters) are timed apart by wrapping the method, so the per-crater figure is
  given with and without them;
* ``tally``: one more ``Counting.tally()`` of the final surface, the "one tally" figure.

Output: one line ``RESULT {json}`` on standard output (progress bars go to stderr).

Usage (by the peer's Python)::

    /work/peer-venv/bin/python benchmarks/peer_cratermaker.py --num 200 --simdir /tmp/peer-grid
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import resource
import sys
import time
from pathlib import Path

DEFAULT_CSV = Path(__file__).resolve().parents[2] / "shared" / "bench" / "peer-2000-craters.csv"
#: The list's square patch: 1000 x 1000 px at 1 m/px (shared/bench/README.md).
PATCH_SIDE_M = 1000.0
PIXEL_SIZE_M = 1.0


def read_list(path, num=None):
    """The list's rows as (x_m, y_m, diameter_m) tuples, the first `num` of them."""
    with open(path, newline="") as fh:
        rows = [(float(r["x_px"]) * PIXEL_SIZE_M, float(r["y_px"]) * PIXEL_SIZE_M, float(r["d_px"]) * PIXEL_SIZE_M)
                for r in csv.DictReader(fh)]
    return rows[:num]


class _Clock:
    """Wall and CPU seconds accumulated over the calls of a wrapped function."""

    def __init__(self, fn):
        self.fn, self.wall_s, self.cpu_s, self.calls = fn, 0.0, 0.0, 0

    def __call__(self, *args, **kwargs):
        w, c = time.perf_counter(), time.process_time()
        try:
            return self.fn(*args, **kwargs)
        finally:
            self.wall_s += time.perf_counter() - w
            self.cpu_s += time.process_time() - c
            self.calls += 1


def _timed(fn):
    w, c = time.perf_counter(), time.process_time()
    out = fn()
    return out, time.perf_counter() - w, time.process_time() - c


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--csv", default=str(DEFAULT_CSV))
    p.add_argument("--num", type=int, default=None, help="replay only the first N craters (N >= 2)")
    p.add_argument("--truncation", type=float, default=4.0,
                   help="ejecta truncation in crater radii; 0 for Cratermaker's default reach")
    p.add_argument("--simdir", required=True,
                   help="Cratermaker's simulation folder; its grid is reused by later runs")
    a = p.parse_args(argv)
    rows = read_list(a.csv, a.num)
    if len(rows) < 2:
        p.error("--num: at least 2 craters (the first one is the warm-up)")

    w0, c0 = time.perf_counter(), time.process_time()
    import cratermaker as cm
    import numpy as np
    import_wall_s, import_cpu_s = time.perf_counter() - w0, time.process_time() - c0

    simdir = Path(a.simdir)
    grid_reused = (simdir / "surface" / "grid.nc").exists()
    local_radius_m = PATCH_SIDE_M / math.sqrt(math.pi)
    sim, setup_wall_s, setup_cpu_s = _timed(lambda: cm.Simulation(
        target="Moon", surface="hireslocal", pix=PIXEL_SIZE_M, local_radius=local_radius_m,
        local_location=(0.0, 0.0), morphology="basicmoon",
        ejecta_truncation=a.truncation if a.truncation > 0 else None,
        simdir=str(simdir), ask_overwrite=False, reset=True, rng_seed=42, save_actions=None))
    radius_m = sim.target.radius
    craters = [sim.Crater.maker(diameter=d, location=(float(np.degrees(x / radius_m)), float(np.degrees(y / radius_m))))
               for x, y, d in rows]

    counting = sim.morphology.counting
    clock = _Clock(counting.tally)
    object.__setattr__(counting, "tally", clock)
    _, warm_wall_s, warm_cpu_s = _timed(lambda: sim.emplace(craters[:1]))
    clock.wall_s = clock.cpu_s = 0.0
    clock.calls = 0
    _, emp_wall_s, emp_cpu_s = _timed(lambda: sim.emplace(craters[1:]))
    tallies = {"calls": clock.calls, "wall_s": clock.wall_s, "cpu_s": clock.cpu_s}
    object.__setattr__(counting, "tally", clock.fn)
    _, tally_wall_s, tally_cpu_s = _timed(lambda: counting.tally(quiet=True))

    n = len(craters) - 1
    out = {
        "engine": "cratermaker", "version": cm.__version__, "python": sys.version.split()[0],
        "num_craters": len(craters), "timed_craters": n, "truncation_radii": a.truncation or None,
        "n_face": int(sim.surface.n_face), "n_face_local": int(sim.surface.local.n_face),
        "grid_reused": grid_reused,
        "import_s": {"wall": import_wall_s, "cpu": import_cpu_s},
        "setup_s": {"wall": setup_wall_s, "cpu": setup_cpu_s},
        "warmup_first_crater_s": {"wall": warm_wall_s, "cpu": warm_cpu_s},
        "emplace_s": {"wall": emp_wall_s, "cpu": emp_cpu_s},
        "tallies_inside_emplace_s": tallies,
        "ms_per_crater": {"wall": 1e3 * (emp_wall_s - tallies["wall_s"]) / n,
                          "cpu": 1e3 * (emp_cpu_s - tallies["cpu_s"]) / n},
        "ms_per_crater_incl_tallies": {"wall": 1e3 * emp_wall_s / n, "cpu": 1e3 * emp_cpu_s / n},
        "one_tally_s": {"wall": tally_wall_s, "cpu": tally_cpu_s},
        "num_emplaced": len(sim.counting.emplaced), "num_observed": int(sim.n_observed or 0),
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
    }
    print("RESULT " + json.dumps(out), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
