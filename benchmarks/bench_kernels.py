"""Benchmark of the terrain kernels (issue 4).

Craters from a cumulative power law N(>D) ~ D^-2 between 4 and 200 px diameter (1 m
pixels, simple craters, gravity-regime ejecta table, 20 rays) are formed one after
another on a 2000 x 2000 periodic grid: mean plane, crater form, ballistic ejecta with
its blanketing diffusion (K_d = 2.5 b_e l_px), and slope collapse in a window of
half-width D (the per-impact contract of docs/architecture.md, without the tags).

Three measurements:

* per kernel, called from Python one crater at a time (each call timed): seconds,
  affected-pixel updates per second and craters per second. Updates are: pixels the
  crater form changed; pixels that received ejecta; window cells x sub-steps
  (diffusion); window cells x passes (collapse: the work of a full-window pass, although
  the kernel visits only the pixels near those moved in the pass before);
* the same craters through one compiled loop (no Python between craters): craters/s;
* tiny craters (1, 2, 4, 8 px, the bulk of a run) through the compiled loop: microseconds each;

then each kernel against its NumPy twin (256 x 256 grid, D = 40 px), peak memory and the
machine.

Run: ``.venv/bin/python benchmarks/bench_kernels.py [--num-craters N] [--grid N] [--json OUT]``.
``--write-section docs/performance.md --before B1.json [B2.json ...] --after A1.json [...]`` writes
the ``## Kernels`` section of that file (replacing the section, keeping the rest) from
``--json`` runs, e.g. on the previous kernels and on these, each figure the least time of
its runs (:func:`best_of`).
"""

import argparse
import json
import os
import resource
import sys
import time

import numba
import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from bench_runs import machine  # noqa: E402  (the benchmarks' one machine line)

from ctem import ejecta, morphology, scaling  # noqa: E402
from ctem._kernels import collapse, diffusion, stamp  # noqa: E402
from ctem._kernels import ejecta as ejecta_kernel  # noqa: E402
from ctem.degradation import COLLAPSE_TOLERANCE_PX, CRITICAL_TANGENT  # noqa: E402

KERNELS = ("plane+form", "ejecta", "diffusion", "collapse")
#: Diameters [px] of the tiny-crater runs (the bulk of a run's craters).
TINY_DIAMETERS_PX = (1.0, 2.0, 4.0, 8.0)
#: Diameters [px] of the stamping runs by crater size.
SIZE_DIAMETERS_PX = (4, 8, 16, 32, 64, 128, 200)
#: Crater-form pixels (about) per size of the stamping runs by size: ``max(SIZE_PIXELS / D^2, 8)`` craters.
SIZE_PIXELS = 400_000
#: Bound on collapse passes (as ctem.degradation).
MAX_COLLAPSE_ITER = 100000


def draw_diameters_px(num, d_min, d_max, rng):
    """Cumulative power law N(>D) ~ D^-2 truncated to [d_min, d_max] (inverse CDF)."""
    u = rng.random(num)
    a, b = d_min**-2.0, d_max**-2.0
    return (a - u * (a - b)) ** -0.5


class Craters:
    """Crater form records (plane fields left 0), ejecta records and ray reaches, precomputed."""

    def __init__(self, n, pixel_size_m, xy_m, diameter_m, rays_u):
        table = ejecta.ejecta_table(0.55)
        dtr_m = float(scaling.transition_diameter_m(1.62))
        self.xy_m, self.diameter_m, self.profile = xy_m, diameter_m, table.profile
        m = diameter_m.size
        self.forms = np.zeros(m, dtype=stamp.FORM_DTYPE)
        self.params = np.zeros(m, dtype=ejecta_kernel.EJECTA_DTYPE)
        self.rays_m = np.zeros_like(rays_u)
        for k, d in enumerate(diameter_m):
            form = morphology.crater_dimensions(float(d), transition_diameter_m=dtr_m, pixel_size_m=pixel_size_m,
                                                side_m=n * pixel_size_m)
            blanket = ejecta.ejecta_blanket(form, float(d) / 2 / 1.25, table)
            self.forms[k] = form.kernel_record()
            self.params[k] = blanket.kernel_record()
            cont_m, max_m = blanket.continuous_radius_m, blanket.max_radius_m
            self.rays_m[k] = cont_m + (max_m - cont_m) * rays_u[k]
        reach_m = max(self.params["max_radius_m"].max(), diameter_m.max())
        w = min(n, int(2 * reach_m / pixel_size_m) + 8)
        self.scratch = (np.zeros((w, w)), np.zeros((w, w)), np.zeros((3, w, w)))


class Surface:
    """Flat grids, written once so that no page is first touched while timing."""

    def __init__(self, n):
        self.elevation = np.full((n, n), 0.0)
        self.ejecta = np.full((n, n), 0.0)
        self.tag_id = np.full((n, n, 1), 0, np.int32)
        self.tag_baseline = np.full((n, n, 1), 0.0, np.float32)


def python_loop(surface, craters, pixel_size_m):
    """Every crater through the kernels from Python, each kernel call timed."""
    n = surface.elevation.shape[0]
    window, kappa, work = craters.scratch
    spec = np.zeros(stamp.WIN_SIZE, np.int64)
    seconds = dict.fromkeys(KERNELS, 0.0)
    updates = dict.fromkeys(KERNELS, 0)
    tol_m = COLLAPSE_TOLERANCE_PX * pixel_size_m
    for k in range(craters.diameter_m.size):
        x_m, y_m = craters.xy_m[k]
        d_m = craters.diameter_m[k]
        form, params, rays = craters.forms[k], craters.params[k], craters.rays_m[k]
        t0 = time.perf_counter()
        plane = stamp.mean_plane(surface.elevation, pixel_size_m, x_m, y_m, 0.5 * d_m)
        form["plane_z0_m"], form["plane_dzdx"], form["plane_dzdy"] = plane
        updates["plane+form"] += stamp.form_crater(surface.elevation, surface.ejecta, surface.tag_id,
                                                   surface.tag_baseline, pixel_size_m, x_m, y_m, form)
        t1 = time.perf_counter()
        stamp.window_spec(spec, n, pixel_size_m, x_m, y_m, params["max_radius_m"], 1)
        h, w = spec[stamp.WIN_HEIGHT], spec[stamp.WIN_WIDTH]
        updates["ejecta"] += ejecta_kernel.ejecta_window(window, spec, pixel_size_m, x_m, y_m, params,
                                                         craters.profile, rays)
        t2 = time.perf_counter()
        np.multiply(window[:h, :w], ejecta.SOFTEN_FACTOR / pixel_size_m, out=kappa[:h, :w])
        updates["diffusion"] += h * w * diffusion.diffuse_window(surface.elevation, spec, kappa, work)
        t3 = time.perf_counter()
        ejecta_kernel.add_window(surface.elevation, surface.ejecta, spec, window)
        t4 = time.perf_counter()
        stamp.window_spec(spec, n, pixel_size_m, x_m, y_m, d_m, 1)
        h, w = spec[stamp.WIN_HEIGHT], spec[stamp.WIN_WIDTH]
        passes = collapse.collapse_window(surface.elevation, surface.ejecta, spec, pixel_size_m, CRITICAL_TANGENT,
                                          tol_m, MAX_COLLAPSE_ITER, work)
        updates["collapse"] += max(passes, 1) * h * w
        t5 = time.perf_counter()
        seconds["plane+form"] += t1 - t0
        seconds["ejecta"] += (t2 - t1) + (t4 - t3)
        seconds["diffusion"] += t3 - t2
        seconds["collapse"] += t5 - t4
    return seconds, updates


@numba.njit(nogil=True)
def compiled_loop(elevation_m, ejecta_thickness_m, tag_id, tag_baseline_m, pixel_size_m, xy_m, diameter_m, forms,
                  params, profile, rays_m, window, kappa, work, soften, tolerance_m):
    """The same per-crater sequence as :func:`python_loop`, in one compiled call; returns the updates."""
    n = elevation_m.shape[0]
    spec = np.zeros(stamp.WIN_SIZE, np.int64)
    total = 0
    for k in range(diameter_m.size):
        x_m = xy_m[k, 0]
        y_m = xy_m[k, 1]
        d_m = diameter_m[k]
        form = forms[k]
        z0_m, dzdx, dzdy = stamp.mean_plane(elevation_m, pixel_size_m, x_m, y_m, 0.5 * d_m)
        form.plane_z0_m = z0_m
        form.plane_dzdx = dzdx
        form.plane_dzdy = dzdy
        total += stamp.form_crater(elevation_m, ejecta_thickness_m, tag_id, tag_baseline_m, pixel_size_m, x_m, y_m,
                                   form)
        stamp.window_spec(spec, n, pixel_size_m, x_m, y_m, params[k].max_radius_m, 1)
        total += ejecta_kernel.ejecta_window(window, spec, pixel_size_m, x_m, y_m, params[k], profile, rays_m[k])
        for a in range(spec[stamp.WIN_HEIGHT]):
            for b in range(spec[stamp.WIN_WIDTH]):
                kappa[a, b] = soften * window[a, b] / pixel_size_m
        diffusion.diffuse_window(elevation_m, spec, kappa, work)
        ejecta_kernel.add_window(elevation_m, ejecta_thickness_m, spec, window)
        stamp.window_spec(spec, n, pixel_size_m, x_m, y_m, d_m, 1)
        collapse.collapse_window(elevation_m, ejecta_thickness_m, spec, pixel_size_m, CRITICAL_TANGENT, tolerance_m,
                                 MAX_COLLAPSE_ITER, work)
    return total


@numba.njit(nogil=True)
def compiled_stamping(elevation_m, ejecta_thickness_m, tag_id, tag_baseline_m, pixel_size_m, xy_m, diameter_m, forms,
                      params, profile, rays_m, window, with_ejecta):
    """Stamping only, one compiled call: mean plane and form, then (if `with_ejecta`) the ejecta
    window computed and added to the grid. Returns the updates of the form and of the ejecta."""
    n = elevation_m.shape[0]
    spec = np.zeros(stamp.WIN_SIZE, np.int64)
    num_form = 0
    num_ejecta = 0
    for k in range(diameter_m.size):
        x_m = xy_m[k, 0]
        y_m = xy_m[k, 1]
        form = forms[k]
        z0_m, dzdx, dzdy = stamp.mean_plane(elevation_m, pixel_size_m, x_m, y_m, 0.5 * diameter_m[k])
        form.plane_z0_m = z0_m
        form.plane_dzdx = dzdx
        form.plane_dzdy = dzdy
        num_form += stamp.form_crater(elevation_m, ejecta_thickness_m, tag_id, tag_baseline_m, pixel_size_m, x_m,
                                      y_m, form)
        if with_ejecta:
            stamp.window_spec(spec, n, pixel_size_m, x_m, y_m, params[k].max_radius_m, 1)
            num_ejecta += ejecta_kernel.ejecta_window(window, spec, pixel_size_m, x_m, y_m, params[k], profile,
                                                      rays_m[k])
            ejecta_kernel.add_window(elevation_m, ejecta_thickness_m, spec, window)
    return num_form, num_ejecta


def run_stamping(grid, craters, pixel_size_m):
    """Seconds and updates of the form (a run with the form only) and of the ejecta (a run with
    both, minus the first), each on a fresh surface, best of 2 (no clock inside the loop)."""
    seconds = []
    for with_ejecta in (False, True):
        best = np.inf
        for _ in range(2):
            surface = Surface(grid)
            t0 = time.perf_counter()
            num_form, num_ejecta = compiled_stamping(surface.elevation, surface.ejecta, surface.tag_id,
                                                     surface.tag_baseline, pixel_size_m, craters.xy_m,
                                                     craters.diameter_m, craters.forms, craters.params,
                                                     craters.profile, craters.rays_m, craters.scratch[0],
                                                     with_ejecta)
            best = min(best, time.perf_counter() - t0)
        seconds.append(best)
    return {"form_s": seconds[0], "ejecta_s": seconds[1] - seconds[0], "form_updates": int(num_form),
            "ejecta_updates": int(num_ejecta)}


def stamping_by_size(grid, rng, pixel_size_m=1.0):
    """:func:`run_stamping` for craters of one diameter at a time (:data:`SIZE_DIAMETERS_PX`), at
    random places, each size on fresh surfaces; with the cells of the ejecta windows (the
    square of half-width ``l_max`` that the ejecta kernel zeroes, searches and adds)."""
    out = {}
    spec = np.zeros(stamp.WIN_SIZE, np.int64)
    for d_px in SIZE_DIAMETERS_PX:
        num = max(SIZE_PIXELS // d_px**2, 8)
        xy_m = rng.uniform(0, grid * pixel_size_m, size=(num, 2))
        craters = Craters(grid, pixel_size_m, xy_m, np.full(num, d_px * pixel_size_m),
                          rng.random((num, ejecta.NUM_RAYS)))
        cells = 0
        for k in range(num):
            stamp.window_spec(spec, grid, pixel_size_m, xy_m[k, 0], xy_m[k, 1],
                              craters.params[k]["max_radius_m"], 1)
            cells += int(spec[stamp.WIN_HEIGHT] * spec[stamp.WIN_WIDTH])
        out[str(d_px)] = {"num": num, "ejecta_window_cells": cells, **run_stamping(grid, craters, pixel_size_m)}
    return out


def deposit_ns_per_pixel(count=2000, reps=500):
    """Nanoseconds per pixel of the ejecta kernel's run deposit (``_add_interval``) on one long
    run of a row (pixels 50-2049 from the centre), continuous blanket and ray (20 rays of
    random span, crossed along the run), best of 5."""
    table = ejecta.ejecta_table(0.55)
    rng = np.random.default_rng(0)
    cont_m = 40.0
    ray_table = np.empty((2, ejecta.NUM_RAYS + 1))
    num_spans = ejecta_kernel._ray_table(cont_m + rng.uniform(50.0, 2500.0, ejecta.NUM_RAYS), cont_m, ray_table)
    row, lm, cover = np.zeros(count), np.empty(count), np.empty(count)
    out = {}
    for name, ray in (("continuous", False), ("ray", True)):
        def call():
            ejecta_kernel._add_interval(row, 0, count, 50, count, 0.3, 37.0**2, 1.0, 1.0, 0.0, table.profile, lm,
                                        cover, cont_m, ray_table, num_spans, ejecta.NUM_RAYS, ray)
        call()
        best = np.inf
        for _ in range(5):
            t0 = time.perf_counter()
            for _ in range(reps):
                call()
            best = min(best, (time.perf_counter() - t0) / reps)
        out[name] = best / count * 1e9
    return out


def run_compiled(surface, craters, pixel_size_m):
    window, kappa, work = craters.scratch
    t0 = time.perf_counter()
    compiled_loop(surface.elevation, surface.ejecta, surface.tag_id, surface.tag_baseline, pixel_size_m,
                  craters.xy_m, craters.diameter_m, craters.forms, craters.params, craters.profile, craters.rays_m,
                  window, kappa, work, ejecta.SOFTEN_FACTOR, COLLAPSE_TOLERANCE_PX * pixel_size_m)
    return time.perf_counter() - t0


def twin_speed(rng):
    """Seconds per call of each kernel and of its NumPy twin on a 256^2 grid, 40 px crater."""
    from tests.reference import collapse as rc
    from tests.reference import diffusion as rd
    from tests.reference import ejecta as re_
    from tests.reference import stamp as rs

    n, pix, d = 256, 1.0, 40.0
    table = ejecta.ejecta_table(0.55)
    form = morphology.crater_dimensions(d, transition_diameter_m=1e4, pixel_size_m=pix, side_m=n)
    blanket = ejecta.ejecta_blanket(form, d / 2.5, table)
    rays = ejecta.draw_ray_reaches_m(blanket, rng=rng)
    z = rng.normal(size=(n, n))
    spec = np.zeros(stamp.WIN_SIZE, np.int64)
    stamp.window_spec(spec, n, pix, 100.3, 77.8, blanket.max_radius_m, 1)
    h, w = spec[3], spec[4]
    win = np.zeros((h, w))
    ejecta_kernel.ejecta_window(win, spec, pix, 100.3, 77.8, blanket.kernel_record(), table.profile, rays)
    kappa = 2.5 * win / pix
    cspec = np.zeros(stamp.WIN_SIZE, np.int64)
    stamp.window_spec(cspec, n, pix, 100.3, 77.8, d, 1)
    vec = form.kernel_record(0.0, 0.0, 0.0)
    tid, tb = np.zeros((n, n, 1), np.int32), np.zeros((n, n, 1), np.float32)
    cases = {
        "mean_plane": (lambda m: m.mean_plane(z, pix, 100.3, 77.8, d / 2)),
        "form_crater": (lambda m: m.form_crater(z.copy(), z.copy(), tid, tb.copy(), pix, 100.3, 77.8, vec)),
        "ejecta_window": (lambda m: m.ejecta_window(win.copy(), spec, pix, 100.3, 77.8, blanket.kernel_record(),
                                                    table.profile, rays)),
        "diffuse_window": (lambda m: m.diffuse_window(z.copy(), spec, kappa, np.empty((2, h, w)))),
        "collapse_window": (lambda m: m.collapse_window(10 * z, z.copy(), cspec, pix, 0.7, 1e-6, 100000,
                                                        np.empty((3, cspec[3], cspec[4])))),
    }
    modules = {"mean_plane": (stamp, rs), "form_crater": (stamp, rs), "ejecta_window": (ejecta_kernel, re_),
               "diffuse_window": (diffusion, rd), "collapse_window": (collapse, rc)}
    out = {}
    for name, call in cases.items():
        kern, twin = modules[name]
        call(kern)
        reps, best = 5, np.inf
        for _ in range(3):
            t0 = time.perf_counter()
            for _ in range(reps):
                call(kern)
            best = min(best, (time.perf_counter() - t0) / reps)
        t0 = time.perf_counter()
        call(twin)
        out[name] = (best, time.perf_counter() - t0)
    return out


def measure(num_craters, grid, seed, num_tiny):
    rng = np.random.default_rng(seed)
    pix = 1.0
    d_m = draw_diameters_px(num_craters, 4.0, 200.0, rng) * pix
    xy_m = rng.uniform(0, grid * pix, size=(num_craters, 2))
    rays_u = rng.random((num_craters, ejecta.NUM_RAYS))
    t0 = time.perf_counter()
    craters = Craters(grid, pix, xy_m, d_m, rays_u)
    t_setup = time.perf_counter() - t0
    # compile (or load the caches) on a few small craters first
    warm = Craters(64, pix, xy_m[:3] % 64, np.array([3.0, 8.0, 20.0]), rays_u[:3])
    t0 = time.perf_counter()
    python_loop(Surface(64), warm, pix)
    run_compiled(Surface(64), warm, pix)
    run_stamping(64, warm, pix)
    t_compile = time.perf_counter() - t0
    t0 = time.perf_counter()
    seconds, updates = python_loop(Surface(grid), craters, pix)
    t_python = time.perf_counter() - t0
    craters.forms["plane_z0_m"] = craters.forms["plane_dzdx"] = craters.forms["plane_dzdy"] = 0.0
    t_compiled = run_compiled(Surface(grid), craters, pix)
    stamping = run_stamping(grid, craters, pix)
    tiny = {}
    for d_px in TINY_DIAMETERS_PX:  # each size on a fresh surface, compiled loop
        num = max(num_tiny // int(d_px) ** 2, 100)
        craters_d = Craters(grid, pix, rng.uniform(0, grid * pix, size=(num, 2)), np.full(num, d_px * pix),
                            rng.random((num, ejecta.NUM_RAYS)))
        best = min(run_compiled(Surface(grid), craters_d, pix) for _ in range(3))  # shared machine: best of 3
        tiny[f"{d_px:g}"] = {"num": num, "seconds": best}
    by_size = stamping_by_size(grid, rng, pix)
    # the kernels of the --before runs (commit 804010d) have no run deposit with a ray table
    deposit = deposit_ns_per_pixel() if hasattr(ejecta_kernel, "_ray_table") else None
    twins = twin_speed(rng)
    return {
        "machine": machine(), "num_craters": num_craters, "grid": grid, "seed": seed,
        "median_diameter_px": float(np.median(d_m / pix)), "num_over_100_px": int(np.sum(d_m / pix > 100)),
        "setup_s": t_setup, "compile_s": t_compile, "python_loop_s": t_python, "compiled_loop_s": t_compiled,
        "seconds": seconds, "updates": {k: int(v) for k, v in updates.items()},
        "tiny": tiny, "stamping": stamping, "stamping_by_size": by_size, "deposit_ns": deposit,
        "twins": {k: {"kernel_s": a, "twin_s": b} for k, (a, b) in twins.items()},
        "peak_rss_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
    }


def report(r):
    n = r["num_craters"]
    print("machine:", r["machine"])
    print(f"craters: {n} on {r['grid']}^2 (D 4-200 px, N(>D)~D^-2, median {r['median_diameter_px']:.1f} px, "
          f"{r['num_over_100_px']} over 100 px); compile or cache load {r['compile_s']:.1f} s")
    print(f"python loop (each kernel call timed): {r['python_loop_s']:.2f} s = {n / r['python_loop_s']:,.0f} craters/s")
    for name in KERNELS:
        s, u = r["seconds"][name], r["updates"][name]
        print(f"  {name:11s} {s:8.2f} s {u:16,d} updates {u / max(s, 1e-12) / 1e6:8.1f} M updates/s "
              f"{n / max(s, 1e-12):10,.0f} craters/s")
    print(f"compiled loop: {r['compiled_loop_s']:.2f} s = {n / r['compiled_loop_s']:,.0f} craters/s")
    st = r["stamping"]
    print(f"stamping only, compiled loop: form {_rate(st, 'form'):.1f} M updates/s, "
          f"ejecta {_rate(st, 'ejecta'):.1f} M updates/s, together {_rate(st, 'both'):.1f} M updates/s")
    for d, v in r["stamping_by_size"].items():
        print(f"  stamping D = {d:>3s} px ({v['num']} craters): form {_rate(v, 'form'):6.1f} M updates/s, "
              f"ejecta {_rate(v, 'ejecta'):6.1f} M updates/s "
              f"({v['ejecta_window_cells'] / v['ejecta_updates']:.1f} window cells per landed pixel)")
    if r.get("deposit_ns"):
        print("ejecta deposit on a long run: " + ", ".join(f"{k} {v:.1f} ns/pixel" for k, v in r["deposit_ns"].items()))
    print("tiny craters, compiled loop: " + ", ".join(f"D = {d} px: {v['seconds'] / v['num'] * 1e6:.1f} us/crater"
                                                       for d, v in r["tiny"].items()))
    print(f"peak RSS {r['peak_rss_mib']:.0f} MiB")
    print("kernel vs NumPy twin (256^2 grid, D = 40 px; the twin works on the whole grid):")
    for name, v in r["twins"].items():
        print(f"  {name:16s} kernel {v['kernel_s'] * 1e6:10.1f} us  twin {v['twin_s'] * 1e6:12.1f} us  "
              f"speed-up {v['twin_s'] / v['kernel_s']:8.1f}x")


def best_of(results):
    """One result from repeated :func:`measure` runs on the same craters: the least time of each figure
    (the updates are the same in every run; on a shared machine the least time is the least disturbed)."""
    out = dict(results[0])
    out["num_runs"] = len(results)
    out["seconds"] = {k: min(r["seconds"][k] for r in results) for k in KERNELS}
    for key in ("python_loop_s", "compiled_loop_s", "setup_s", "compile_s"):
        out[key] = min(r[key] for r in results)
    out["tiny"] = {d: {"num": v["num"], "seconds": min(r["tiny"][d]["seconds"] for r in results)}
                   for d, v in results[0]["tiny"].items()}
    out["twins"] = {k: {f: min(r["twins"][k][f] for r in results) for f in ("kernel_s", "twin_s")}
                    for k in results[0]["twins"]}
    if all("stamping" in r for r in results):
        st = dict(results[0]["stamping"])
        st["form_s"] = min(r["stamping"]["form_s"] for r in results)
        st["ejecta_s"] = min(r["stamping"]["ejecta_s"] for r in results)
        out["stamping"] = st
    if all(r.get("deposit_ns") for r in results):
        out["deposit_ns"] = {k: min(r["deposit_ns"][k] for r in results) for k in results[0]["deposit_ns"]}
    if all("stamping_by_size" in r for r in results):
        out["stamping_by_size"] = {
            d: {**v, "form_s": min(r["stamping_by_size"][d]["form_s"] for r in results),
                "ejecta_s": min(r["stamping_by_size"][d]["ejecta_s"] for r in results)}
            for d, v in results[0]["stamping_by_size"].items()}
    out["peak_rss_mib"] = max(r["peak_rss_mib"] for r in results)
    return out


def _rate(st, key):
    """M updates/s of a :func:`run_stamping` result: ``form``, ``ejecta`` or ``both``."""
    if key == "both":
        return (st["form_updates"] + st["ejecta_updates"]) / (st["form_s"] + st["ejecta_s"]) / 1e6
    return st[f"{key}_updates"] / st[f"{key}_s"] / 1e6


def _by_size_lines(before, after, deposit_ns):
    """Table and reading of :func:`stamping_by_size` (``before``, ``deposit_ns`` may be ``None``)."""
    lines = ["", f"The same stamping loop by crater size: craters of one diameter at random places on the grid, "
             f"about {SIZE_PIXELS:,} form pixels per size (best of 2 each):", "",
             "| D [px] | craters | form px/crater | form before [M/s] | form after [M/s] | ejecta landed px/crater "
             "| ejecta window cells per landed px | ejecta before [M/s] | ejecta after [M/s] |",
             "|---|---|---|---|---|---|---|---|---|"]
    for d, va in after.items():
        vb = before.get(d) if before else None
        fb = f"{_rate(vb, 'form'):.1f}" if vb else "-"
        eb = f"{_rate(vb, 'ejecta'):.1f}" if vb else "-"
        lines.append(f"| {d} | {va['num']:,} | {va['form_updates'] / va['num']:,.0f} | {fb} | "
                     f"{_rate(va, 'form'):.1f} | {va['ejecta_updates'] / va['num']:,.0f} | "
                     f"{va['ejecta_window_cells'] / va['ejecta_updates']:.1f} | {eb} | {_rate(va, 'ejecta'):.1f} |")
    met = [d for d, v in after.items() if _rate(v, "form") >= 100.0]
    best = max(after, key=lambda d: _rate(after[d], "ejecta"))
    cells = [v["ejecta_window_cells"] / v["ejecta_updates"] for v in after.values()]
    ejecta_met = [d for d, v in after.items() if _rate(v, "ejecta") >= 100.0]
    deposit = (f" ({deposit_ns['continuous']:.1f} ns per continuous-blanket pixel and {deposit_ns['ray']:.1f} ns "
               f"per ray pixel, measured on one long run)" if deposit_ns else "")
    lines += ["", (f"The crater form reaches the aim of 100 M updates/s from D = {met[0]} px on" if met else
                   "The crater form does not reach the aim of 100 M updates/s at any of these sizes") +
              f"; the ejecta blanket reaches {_rate(after[best], 'ejecta'):.0f} M/s at its best (D = {best} px) and "
              f"{_rate(after[min(after, key=int)], 'ejecta'):.0f} M/s on the smallest craters. Per pixel that "
              f"receives ejecta the kernel has {min(cells):.1f}-{max(cells):.1f} window cells to zero, add back "
              "and, in the ray zone, to classify or search (the v1.1 rays cover a fraction of the azimuth that falls "
              "to 0 at their tips), and each row costs a fixed amount of work: the radial runs on both sides and one "
              f"piece per sector crossed (about half the {ejecta.NUM_RAYS} rays). On small craters that fixed work "
              "outweighs the pixels, and on large ones the deposit itself, a square root, a logarithm, a bin "
              f"look-up and, on a ray, the coverage of the {ejecta.NUM_RAYS} rays per pixel, takes much of the "
              f"aim's 10 ns per update{deposit}. " + ("The ejecta blanket reaches the aim at D = " + ", ".join(ejecta_met) + " px."
                            if ejecta_met else "The ejecta blanket reaches the aim at none of these sizes.")]
    return lines


def section(before, after) -> str:
    """The ``## Kernels`` section of docs/performance.md from two :func:`measure` results."""
    n = after["num_craters"]
    lines = ["## Kernels", "",
             f"Generated by `benchmarks/bench_kernels.py` (`--write-section`) from runs on the same craters, "
             f"alternating on the same machine, of the kernels before this round of speed work (commit 804010d) "
             f"and after, each figure the least time of {before.get('num_runs', 1)} and "
             f"{after.get('num_runs', 1)} runs. Machine: {after['machine']}; its 2 cores were shared with other "
             f"work, so times are upper bounds. {n} craters on a {after['grid']}^2 periodic grid at 1 m/px, "
             f"D 4-200 px from N(>D) ~ D^-2 (median {after['median_diameter_px']:.1f} px, "
             f"{after['num_over_100_px']} over 100 px): mean plane, form, ejecta with blanketing diffusion, "
             f"slope collapse (half-width D), one tag layer.", "",
             "Stamping (the issue's aim of 100 M affected-pixel updates per second per core): the mean plane and "
             "crater form, then the ejecta blanket computed and added, through one compiled loop (no Python "
             "between craters); the form's time from a run with the form only, the ejecta's as the difference "
             "from a run with both (best of 2 each):", "",
             "| stamping, compiled loop | before [M updates/s] | after [M updates/s] | speed-up |", "|---|---|---|---|"]
    for key, label in (("form", "plane + form"), ("ejecta", "ejecta (landed pixels)"), ("both", "together")):
        rb, ra = _rate(before["stamping"], key), _rate(after["stamping"], key)
        lines.append(f"| {label} | {rb:.1f} | {ra:.1f} | {ra / rb:.1f}x |")
    if "stamping_by_size" in after:
        lines += _by_size_lines(before.get("stamping_by_size"), after["stamping_by_size"], after.get("deposit_ns"))
    lines += ["", "Every kernel called from Python one crater at a time (each call timed, about a microsecond of "
              "call overhead each), and the whole list through one compiled loop:", "",
              "| kernel | before [s] | after [s] | before [M updates/s] | after [M updates/s] | "
              "after [craters/s] | speed-up |",
              "|---|---|---|---|---|---|---|"]
    for name in KERNELS:
        sb, sa, u = before["seconds"][name], after["seconds"][name], after["updates"][name]
        lines.append(f"| {name} | {sb:.2f} | {sa:.2f} | {before['updates'][name] / sb / 1e6:.1f} | "
                     f"{u / sa / 1e6:.1f} | {n / sa:,.0f} | {sb / sa:.1f}x |")
    lines += [f"| all, Python loop | {before['python_loop_s']:.2f} | {after['python_loop_s']:.2f} | | | "
              f"{n / after['python_loop_s']:,.0f} | {before['python_loop_s'] / after['python_loop_s']:.1f}x |",
              f"| all, compiled loop | {before['compiled_loop_s']:.2f} | {after['compiled_loop_s']:.2f} | | | "
              f"{n / after['compiled_loop_s']:,.0f} | {before['compiled_loop_s'] / after['compiled_loop_s']:.1f}x |",
              "", "Updates: pixels the crater form changed; pixels that received ejecta; window cells x sub-steps "
              "(diffusion); window cells x passes (collapse: the work of full-window passes; the two schemes "
              "differ, so compare the seconds: the Jacobi scheme before needed 79-2280 passes for D = 32-200 px, "
              "the ordered relaxation after 9-152).", ""]
    lines += ["Tiny craters (the bulk of a run) through the compiled loop, each size on a fresh surface (best of 3; "
              "at random places on a 2000^2 grid):", "",
              "| D [px] | craters | before [us/crater] | after [us/crater] | speed-up |", "|---|---|---|---|---|"]
    for d, va in after["tiny"].items():
        vb = before["tiny"][d]
        ub, ua = vb["seconds"] / vb["num"] * 1e6, va["seconds"] / va["num"] * 1e6
        lines.append(f"| {d} | {va['num']:,} | {ub:.1f} | {ua:.1f} | {ub / ua:.1f}x |")
    lines += ["", f"Peak memory {after['peak_rss_mib']:.0f} MiB (before {before['peak_rss_mib']:.0f} MiB).", "",
              "| kernel (256^2 grid, D = 40 px) | before [us] | after [us] | NumPy twin [us] | after vs twin |",
              "|---|---|---|---|---|"]
    for name, v in after["twins"].items():
        lines.append(f"| {name} | {before['twins'][name]['kernel_s'] * 1e6:.0f} | {v['kernel_s'] * 1e6:.0f} | "
                     f"{v['twin_s'] * 1e6:.0f} | {v['twin_s'] / v['kernel_s']:.0f}x |")
    lines += ["", "What changed (details in each kernel's module docstring): the kernels compile with numba's "
              "NumPy error model (no zero test before each division, which had kept every dividing loop from "
              "vectorising); logs, exponentials and powers inside pixel loops are "
              "`ctem/_kernels/fastmath.py`'s arithmetic versions (a few ulp from the C library). The crater form "
              "cuts each row into exact runs (interior, blending annulus, exterior: the pixels a per-pixel test "
              "would take) handled by branch-free vectorised loops, short rows pixel by pixel. The ejecta kernel "
              "cuts each row at the sector edges into one piece per ray; the continuous blanket is one run per "
              "side of the centre, found by bisection, and a ray's landing pixels on a piece are one interval "
              "(the ray is convex within the row's half-plane) whose ends are found with the exact v1.1 test, "
              "both deposited whole (the ray coverage of such a run from the rays sorted by span: one "
              "vectorised loop per stretch between two span crossings); short pieces are classified pixel by "
              "pixel without branches, and windows "
              "under 2000 pixels keep the plain loop. The same pixels receive ejecta as before and the thickness "
              "agrees to a few 1e-15. The blanketing diffusion steps only the window cells whose own or a "
              "neighbour's diffusivity is not 0 (bit for bit). Slope collapse relaxes steep links in place, in 8 "
              "groups of links that share no pixel (vectorised), fully to the critical slope after 8 gentle passes, "
              "instead of the Jacobi scheme's 1/16 per pass (the end state of a fresh bowl agrees with the Jacobi "
              "one to 1.3e-6 px), and returns at once when no link of a closed window is too steep.", ""]
    return "\n".join(lines)


def write_section(path, text):
    """Replace the ``## Kernels`` section of `path` (up to the next ``## `` heading) or append it."""
    with open(path) as f:
        doc = f.read()
    start = doc.find("\n## Kernels\n")
    if start < 0:
        doc = doc.rstrip("\n") + "\n\n" + text
    else:
        end = doc.find("\n## ", start + 1)
        doc = doc[:start + 1] + text + (doc[end:] if end >= 0 else "")
    with open(path, "w") as f:
        f.write(doc.rstrip("\n") + "\n")


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--num-craters", "--craters", dest="num_craters", type=int, default=10000)
    p.add_argument("--grid", type=int, default=2000)
    p.add_argument("--seed", type=int, default=4)
    p.add_argument("--num-tiny", type=int, default=40000,
                   help="1 px craters for the compiled loop (D px: num_tiny / D^2)")
    p.add_argument("--json", help="also write the results to this JSON file")
    p.add_argument("--write-section", metavar="MARKDOWN", help="write the '## Kernels' section of this file")
    p.add_argument("--before", nargs="+", help="JSON of the runs before (with --write-section; best of them)")
    p.add_argument("--after", nargs="+", help="JSON of the runs after (with --write-section; best of them)")
    args = p.parse_args(argv)
    if args.write_section:
        runs = {}
        for name, paths in (("before", args.before), ("after", args.after)):
            loaded = []
            for path in paths:
                with open(path) as f:
                    loaded.append(json.load(f))
            runs[name] = best_of(loaded)
        write_section(args.write_section, section(runs["before"], runs["after"]))
        return
    r = measure(args.num_craters, args.grid, args.seed, args.num_tiny)
    report(r)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(r, f, indent=1)


if __name__ == "__main__":
    main()
