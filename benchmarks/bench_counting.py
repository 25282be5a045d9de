"""Benchmark of the counting plugin's responsiveness: time per mark, and per hillshade step.

The issue's scale: a ``--grid`` x ``--grid`` package (2000^2) whose counter has already
made ``--marks`` marks (3000; written as a counts file and resumed, as a counter who
comes back). Then, in a real napari viewer (under Xvfb when there is no display):

- ``mark``: ``--new`` marks made by the drag gesture through the marks layer's mouse
  callbacks, as in the widget tests; each is timed from the press to the return of the
  release (press, one drag step and the release), and the release alone, which
  includes the counts file's atomic write (the sidecar follows on a background
  thread), the layer refresh and the count. The table and the panel plot follow once
  the counter pauses (debounced); their refresh is timed apart.
- ``save``: the session's save alone (counts file, sidecar queued) at that number of marks.
- ``shading``: one step of a sun slider: the debounced re-lighting (``update_shading``:
  the cached-slope render, the contrast percentiles and the layer upload), ``--steps``
  times; and, for comparison, the plain :func:`ctem.hillshade.hillshade` of the grid.

Wall-clock times (the GUI is one thread); median and maximum. Targets of issue 17:
<= 100 ms per mark, <= 150 ms per slider step.

Run: ``xvfb-run -a .venv/bin/python benchmarks/bench_counting.py [--grid N] [--marks M]
[--new K] [--steps S] [--profile N]``; best of 3 runs for a number to quote.
"""

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from bench_runs import machine  # noqa: E402  (the benchmarks' one machine line)


def make_package(directory, grid, num_marks, pixel_size_m=1.0):
    """A package of `grid`^2 px with `num_marks` marks of counter ``bench`` already saved."""
    import pandas as pd

    from counting._sample_data import make_sample_package
    from counting.session import CLASS_COLUMN
    from ctem import io as ctem_io

    pkg = make_sample_package(directory, pixel_size_m=pixel_size_m, grid_size=grid)
    rng = np.random.default_rng(17)
    side = grid * pixel_size_m
    table = pd.DataFrame({
        "mark_id": np.arange(1, num_marks + 1), "surface_id": "sample-0001",
        "x_m": rng.uniform(0, side, num_marks), "y_m": rng.uniform(0, side, num_marks),
        "diameter_m": 10 * pixel_size_m * rng.pareto(2.0, num_marks) + 10 * pixel_size_m,
        "counter": "bench", "created_utc": "2026-01-01T00:00:00.000Z",
        "confidence": np.nan, "modified_utc": "2026-01-01T00:00:00.000Z", CLASS_COLUMN: "",
    })
    table["diameter_m"] = table["diameter_m"].clip(upper=side / 4)
    ctem_io.write_counts(pkg / "counts-bench.csv", table)
    return pkg


def summary(times_s):
    ms = [1e3 * t for t in times_s]
    return f"median {statistics.median(ms):.1f} ms, max {max(ms):.1f} ms (n = {len(ms)})"


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--grid", type=int, default=2000)
    parser.add_argument("--marks", type=int, default=3000)
    parser.add_argument("--new", type=int, default=30)
    parser.add_argument("--steps", type=int, default=10)
    parser.add_argument("--profile", type=int, default=0, metavar="N",
                        help="print the N functions taking the most cumulative time in the marks")
    args = parser.parse_args(argv)

    import napari
    from napari.utils._proxies import ReadOnlyWrapper
    from napari.utils.interactions import (
        mouse_move_callbacks,
        mouse_press_callbacks,
        mouse_release_callbacks,
    )
    from qtpy.QtWidgets import QApplication

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "counting"))
    from test_widget import _Event  # the synthetic mouse event of the widget tests

    from counting._widget import MARKS_LAYER, open_in_viewer
    from ctem.hillshade import hillshade

    print(f"machine: {machine()}")
    print(f"napari {napari.__version__}; grid {args.grid}^2, {args.marks} marks before")
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        pkg = make_package(Path(tmp) / "pkg", args.grid, args.marks)
        viewer = napari.Viewer(show=False)
        viewer, widget = open_in_viewer(pkg, counter="bench", viewer=viewer)
        QApplication.processEvents()
        print(f"open and resume: {time.perf_counter() - t0:.1f} s; {len(widget.session)} marks")
        layer = viewer.layers[MARKS_LAYER]
        widget.set_tool("drag")
        side = args.grid * widget.package.surface.pixel_size_m
        rng = np.random.default_rng(3)
        times, releases = [], []
        profiler = None
        if args.profile:
            import cProfile

            profiler = cProfile.Profile()
            profiler.enable()
        for _ in range(args.new):
            y, x = rng.uniform(0.1 * side, 0.9 * side, 2)
            r = rng.uniform(8.0, 40.0)
            t = time.perf_counter()
            mouse_press_callbacks(layer, ReadOnlyWrapper(_Event("mouse_press", (y, x)),
                                                         exceptions=("handled",)))
            mouse_move_callbacks(layer, ReadOnlyWrapper(_Event("mouse_move", (y, x + r / 2),
                                                               is_dragging=True),
                                                        exceptions=("handled",)))
            t_release = time.perf_counter()
            mouse_release_callbacks(layer, ReadOnlyWrapper(_Event("mouse_release", (y, x + r)),
                                                           exceptions=("handled",)))
            times.append(time.perf_counter() - t)
            releases.append(time.perf_counter() - t_release)
            QApplication.processEvents()
        if profiler is not None:
            import pstats

            profiler.disable()
            pstats.Stats(profiler).sort_stats("cumulative").print_stats(args.profile)
        print(f"mark (drag gesture, saved, layers refreshed) at {len(widget.session)} marks: "
              f"{summary(times)}")
        print(f"  of which the release (the mark saved and drawn): {summary(releases)}")
        t = time.perf_counter()
        QApplication.processEvents()
        widget._panel_timer.stop()
        widget.update_panel()
        widget.panel.canvas.draw()
        print(f"table and panel refresh once the counter pauses (debounced, not in the mark): "
              f"{1e3 * (time.perf_counter() - t):.0f} ms")
        saves = []
        for _ in range(10):
            t = time.perf_counter()
            widget.session._save()
            saves.append(time.perf_counter() - t)
        getattr(widget.session, "flush", lambda: None)()     # (sessions before the background sidecar)
        print(f"save alone (counts CSV atomic, sidecar queued): {summary(saves)}")
        steps = []
        for k in range(args.steps):
            widget.azimuth_slider.value = (315.0 + 7.0 * (k + 1)) % 360.0
            t = time.perf_counter()
            widget._shading_timer.stop()
            widget.update_shading()
            steps.append(time.perf_counter() - t)
            QApplication.processEvents()
        print(f"hillshade slider step (debounced re-lighting + contrast + upload): {summary(steps)}")
        z = widget.package.elevation_m
        t = time.perf_counter()
        hillshade(z, widget.package.surface.pixel_size_m)
        print(f"for comparison, one plain hillshade() of the grid: {1e3 * (time.perf_counter() - t):.0f} ms")
        widget.release()
        viewer.close()


if __name__ == "__main__":
    main()
