"""The impact loop on several cores: a batch's impacts formed wave by wave, with the bits of
the one-core loop (:mod:`ctem._kernels.waves` says why that holds).

:func:`form_batch` is what :class:`ctem.run.loop.Runner` calls for each batch: with one
thread it is the sequential kernel (:func:`ctem._kernels.loop.form_batch_marking` or
:func:`ctem._kernels.loop.form_batch_layered`), with more the wave schedule
(:func:`ctem._kernels.waves.schedule`) and :func:`ctem._kernels.waves.form_waves`. The
number of threads is ``numba.get_num_threads()`` (all cores unless ``NUMBA_NUM_THREADS``
or :func:`numba.set_num_threads` says fewer) in the main thread, and 1 in any other
thread: ensembles (``ctem ensemble``, ``ctem study``) run one run per dask worker thread
and already use every core, and numba's fallback threading layer (workqueue, where
OpenMP and TBB are missing) must not be entered from two threads at once. Every thread
count gives the same surface.
"""

from __future__ import annotations

import threading

import numba
import numpy as np

from ctem._kernels import loop, waves

#: Side of the per-thread scratch windows [px]; impacts with a larger window are formed
#: one at a time with the batch's full-size scratch.
THREAD_WINDOW_PX = 256

#: Batches of fewer impacts go through the sequential kernel (scheduling costs more).
MIN_PARALLEL_BATCH = 64

#: A batch whose waves hold fewer impacts than this on average goes through the
#: sequential kernel: each wave is a parallel launch (some microseconds, more on a busy
#: machine), so small waves cost more than they save. Small grids give small waves (a
#: 128^2 grid has 256 wave tiles); the paper's 2000^2 grids give waves of thousands. A
#: batch of large windows goes through the waves all the same when they hold
#: :data:`ctem._kernels.waves.PARALLEL_MIN_WINDOW_PX` pixels a wave on average.
MIN_MEAN_WAVE = 64


def num_threads() -> int:
    """Threads the impact loop uses: numba's current thread count in the main thread, 1 in
    any other (module docstring)."""
    if threading.current_thread() is not threading.main_thread():
        return 1
    return int(numba.get_num_threads())


def _thread_scratch(threads: int, side: int):
    """Scratch windows of `side` pixels, one set per thread."""
    return (np.zeros((threads, side, side)), np.zeros((threads, side, side)),
            np.zeros((threads, 3, side, side)))


def form_batch(elevation_m, ejecta_thickness_m, tags, crater_diameter_m, pixel_size_m, impacts, forms, ejecta,
               options, scratch, stats, dirty_tiles, tile_px, layered=None, *, threads: int | None = None) -> None:
    """Form a batch of impacts in place: the arguments and effects of
    :func:`ctem._kernels.loop.form_batch_marking` (`layered` None) or
    :func:`ctem._kernels.loop.form_batch_layered`, on `threads` threads (default
    :func:`num_threads`), bit for bit the same for every thread count."""
    threads = num_threads() if threads is None else int(threads)
    m = impacts.shape[0]
    if threads <= 1 or m < MIN_PARALLEL_BATCH:
        if layered is None:
            loop.form_batch_marking(elevation_m, ejecta_thickness_m, tags, crater_diameter_m, pixel_size_m, impacts,
                                    forms, ejecta, options, scratch, stats, dirty_tiles, tile_px)
        else:
            loop.form_batch_layered(elevation_m, ejecta_thickness_m, tags, crater_diameter_m, pixel_size_m, impacts,
                                    forms, ejecta, options, scratch, stats, dirty_tiles, tile_px, layered)
        return
    ej_params = ejecta[0]
    n = elevation_m.shape[0]
    side = min(scratch[0].shape[0], THREAD_WINDOW_PX)
    if layered is None:
        order, wave_start, big, rank, wave_parallel, area_px = waves.schedule(
            impacts, forms, ej_params, options, pixel_size_m, n, thread_window_px=side)
        layered_arg, use_layers = waves.no_layers(), False
    else:
        order, wave_start, big, rank, wave_parallel, area_px = waves.schedule(
            impacts, forms, ej_params, options, pixel_size_m, n, alt=(layered[0], layered[1], layered[2]),
            tracked=impacts[:, loop.IMPACT_ID] > 0.0, formable=layered[5], thread_window_px=side)
        layered_arg, use_layers = layered, True
    num_waves = wave_start.size - 1
    if m < MIN_MEAN_WAVE * num_waves and area_px < waves.PARALLEL_MIN_WINDOW_PX * num_waves:
        form_batch(elevation_m, ejecta_thickness_m, tags, crater_diameter_m, pixel_size_m, impacts, forms, ejecta,
                   options, scratch, stats, dirty_tiles, tile_px, layered, threads=1)
        return
    thread_scratch = _thread_scratch(threads, side)
    thread_stats = np.zeros((threads, waves.PAD_WORDS), dtype=np.int64)
    waves.form_waves(elevation_m, ejecta_thickness_m, tags, crater_diameter_m, pixel_size_m, impacts, forms, ejecta,
                     options, scratch, thread_scratch, stats, thread_stats, dirty_tiles, tile_px, order, wave_start,
                     big, wave_parallel, layered_arg, rank, use_layers)
