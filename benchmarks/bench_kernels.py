"""Benchmark of the terrain kernels (issue 4).

10,000 craters from a cumulative power law N(>D) ~ D^-2 between 4 and 200 px diameter
(1 m pixels, simple craters, gravity-regime ejecta table) are formed one after another on
a 2000 x 2000 periodic grid: mean plane, crater form, ballistic ejecta with its
blanketing diffusion (K_d = 2.5 b_e l_px), and slope collapse in a window of half-width
D. Prints craters per second, affected-pixel updates per second for each kernel, peak
memory, and the speed of each kernel against its NumPy twin (on a 256 x 256 grid), with
the machine it ran on.

Run: ``.venv/bin/python benchmarks/bench_kernels.py [--craters N] [--grid N]``
"""

import argparse
import os
import platform
import resource
import sys
import time

import numba
import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

from ctem import ejecta, morphology, scaling  # noqa: E402
from ctem._kernels import collapse, diffusion, stamp  # noqa: E402
from ctem._kernels import ejecta as ejecta_kernel  # noqa: E402
from ctem.degradation import COLLAPSE_TOLERANCE_PX, CRITICAL_TANGENT  # noqa: E402


def machine() -> str:
    return (f"{platform.platform()} | {platform.processor() or platform.machine()} | "
            f"{os.cpu_count()} CPUs | Python {platform.python_version()} | numpy {np.__version__} | "
            f"numba {numba.__version__}")


def draw_diameters_px(num, d_min, d_max, rng):
    """Cumulative power law N(>D) ~ D^-2 truncated to [d_min, d_max] (inverse CDF)."""
    u = rng.random(num)
    a, b = d_min**-2.0, d_max**-2.0
    return (a - u * (a - b)) ** -0.5


class Impactor:
    """Forms craters with the kernels, with preallocated scratch, timing each kernel."""

    def __init__(self, n, pixel_size_m, max_diameter_m):
        self.n, self.pix = n, pixel_size_m
        self.elevation = np.zeros((n, n))
        self.ejecta = np.zeros((n, n))
        self.tag_id = np.zeros((n, n, 1), np.int32)
        self.tag_baseline = np.zeros((n, n, 1), np.float32)
        self.table = ejecta.ejecta_table(0.55)
        self.dtr = float(scaling.transition_diameter_m(1.62))
        r = max_diameter_m / 2
        w = min(n, int(2 * ejecta.MAX_REACH_FACTOR * ejecta.continuous_radius_m(r) / pixel_size_m) + 8)
        self.window = np.zeros((w, w))
        self.kappa = np.zeros((w, w))
        self.work = np.zeros((3, w, w))
        self.spec = np.zeros(stamp.WIN_SIZE, np.int64)
        self.seconds = dict.fromkeys(("plane+form", "ejecta", "diffusion", "collapse"), 0.0)
        self.updates = dict.fromkeys(self.seconds, 0)

    def impact(self, x_m, y_m, diameter_m, rays_u):
        t0 = time.perf_counter()
        form = morphology.crater_dimensions(diameter_m, transition_diameter_m=self.dtr, pixel_size_m=self.pix,
                                            side_m=self.n * self.pix)
        blanket = ejecta.ejecta_blanket(form, diameter_m / 2 / 1.25, self.table)
        rays = blanket.continuous_radius_m + (blanket.max_radius_m - blanket.continuous_radius_m) * rays_u
        t1 = time.perf_counter()
        plane = stamp.mean_plane(self.elevation, self.pix, x_m, y_m, form.radius_m)
        self.updates["plane+form"] += stamp.form_crater(self.elevation, self.ejecta, self.tag_id, self.tag_baseline,
                                                        self.pix, x_m, y_m, form.kernel_vector(*plane))
        t2 = time.perf_counter()
        stamp.window_spec(self.spec, self.n, self.pix, x_m, y_m, blanket.max_radius_m, 1)
        h, w = self.spec[stamp.WIN_HEIGHT], self.spec[stamp.WIN_WIDTH]
        self.updates["ejecta"] += ejecta_kernel.ejecta_window(self.window, self.spec, self.pix, x_m, y_m,
                                                              blanket.kernel_params(), self.table.profile, rays)
        t3 = time.perf_counter()
        np.multiply(self.window[:h, :w], ejecta.SOFTEN_FACTOR / self.pix, out=self.kappa[:h, :w])
        steps = diffusion.diffuse_window(self.elevation, self.spec, self.kappa, self.work)
        self.updates["diffusion"] += steps * h * w
        t4 = time.perf_counter()
        ejecta_kernel.add_window(self.elevation, self.ejecta, self.spec, self.window)
        t5 = time.perf_counter()
        stamp.window_spec(self.spec, self.n, self.pix, x_m, y_m, diameter_m, 1)
        h, w = self.spec[stamp.WIN_HEIGHT], self.spec[stamp.WIN_WIDTH]
        iters = collapse.collapse_window(self.elevation, self.ejecta, self.spec, self.pix, CRITICAL_TANGENT,
                                         COLLAPSE_TOLERANCE_PX * self.pix, 100000, self.work)
        self.updates["collapse"] += max(iters, 1) * h * w
        t6 = time.perf_counter()
        self.seconds["plane+form"] += t2 - t1
        self.seconds["ejecta"] += (t3 - t2) + (t5 - t4)
        self.seconds["diffusion"] += t4 - t3
        self.seconds["collapse"] += t6 - t5
        return t1 - t0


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
    ejecta_kernel.ejecta_window(win, spec, pix, 100.3, 77.8, blanket.kernel_params(), table.profile, rays)
    kappa = 2.5 * win / pix
    cspec = np.zeros(stamp.WIN_SIZE, np.int64)
    stamp.window_spec(cspec, n, pix, 100.3, 77.8, d, 1)
    vec = form.kernel_vector(0.0, 0.0, 0.0)
    tid, tb = np.zeros((n, n, 1), np.int32), np.zeros((n, n, 1), np.float32)
    cases = {
        "mean_plane": (lambda m: m.mean_plane(z, pix, 100.3, 77.8, d / 2)),
        "form_crater": (lambda m: m.form_crater(z.copy(), z.copy(), tid, tb.copy(), pix, 100.3, 77.8, vec)),
        "ejecta_window": (lambda m: m.ejecta_window(win.copy(), spec, pix, 100.3, 77.8, blanket.kernel_params(),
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
        t0 = time.perf_counter()
        reps = 20
        for _ in range(reps):
            call(kern)
        tk = (time.perf_counter() - t0) / reps
        t0 = time.perf_counter()
        call(twin)
        tt = time.perf_counter() - t0
        out[name] = (tk, tt)
    return out


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--craters", type=int, default=10000)
    p.add_argument("--grid", type=int, default=2000)
    p.add_argument("--seed", type=int, default=4)
    args = p.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    print("machine:", machine())
    d_px = draw_diameters_px(args.craters, 4.0, 200.0, rng)
    xy = rng.uniform(0, args.grid, size=(args.craters, 2))
    rays_u = rng.random((args.craters, ejecta.NUM_RAYS))
    imp = Impactor(args.grid, 1.0, 200.0)
    t0 = time.perf_counter()
    imp.impact(10.0, 10.0, 8.0, rays_u[0])  # compile (or load the cache)
    t_compile = time.perf_counter() - t0
    imp = Impactor(args.grid, 1.0, 200.0)
    setup = 0.0
    t0 = time.perf_counter()
    for k in range(args.craters):
        setup += imp.impact(xy[k, 0], xy[k, 1], d_px[k], rays_u[k])
    total = time.perf_counter() - t0
    print(f"craters: {args.craters} on {args.grid}^2 (D 4-200 px, N(>D)~D^-2, median {np.median(d_px):.1f} px); "
          f"first call incl. compile/cache load {t_compile:.2f} s")
    print(f"total {total:.2f} s = {args.craters / total:,.0f} craters/s "
          f"(Python per-crater set-up {setup:.2f} s)")
    for name in imp.seconds:
        s, u = imp.seconds[name], imp.updates[name]
        print(f"  {name:11s} {s:7.2f} s  {u:14,d} pixel updates  {u / max(s, 1e-12) / 1e6:8.1f} M updates/s")
    print(f"peak RSS {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MiB")
    print("kernel vs NumPy twin (256^2 grid, D = 40 px; twin works on the whole grid):")
    for name, (tk, tt) in twin_speed(rng).items():
        print(f"  {name:16s} kernel {tk * 1e6:10.1f} us  twin {tt * 1e6:12.1f} us  speed-up {tt / tk:8.1f}x")


if __name__ == "__main__":
    main()
