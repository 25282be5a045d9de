"""The impact loop on several cores (ctem._kernels.waves, ctem.run.parallel): the wave
schedule is a valid level schedule, and every thread count gives the bits of the
one-core loop, on one- and two-layer targets (barriers included)."""

import os
import subprocess
import sys

import numpy as np
import pytest

import ctem
from ctem._kernels import loop, waves
from ctem._kernels.ejecta import EJECTA_DTYPE
from ctem._kernels.stamp import WIN_COL0, WIN_HEIGHT, WIN_ROW0, WIN_SIZE, WIN_WIDTH, window_spec
from ctem.run import parallel
from ctem.run.impacts import form_records
from ctem.tags import TagLayers


def _tiles(spec, n, tile_px):
    """Plain-Python tile set of a wrapped window (the reference of the kernel's tile walk)."""
    rows = {((spec[WIN_ROW0] + i) % n) // tile_px for i in range(min(spec[WIN_HEIGHT], n))}
    cols = {((spec[WIN_COL0] + j) % n) // tile_px for j in range(min(spec[WIN_WIDTH], n))}
    return {(a, b) for a in rows for b in cols}


def _batch(m, n, px, rng, *, big_every=0):
    impacts = np.zeros((m, loop.IMPACT_SIZE))
    impacts[:, loop.IMPACT_X_M] = rng.uniform(0, n * px, m)
    impacts[:, loop.IMPACT_Y_M] = rng.uniform(0, n * px, m)
    d = px * rng.pareto(2.0, m) * 1.5 + 1.2 * px
    if big_every:
        d[::big_every] = 0.5 * n * px * rng.uniform(0.2, 1.0, d[::big_every].size)
    impacts[:, loop.IMPACT_DIAMETER_M] = np.minimum(d, 0.8 * n * px)
    return impacts


def test_waves_are_a_level_schedule_of_the_window_overlaps():
    """Within a wave no two windows share a tile; of two impacts that share one, the earlier
    has the smaller wave; a barrier comes after every earlier impact and before every later."""
    rng = np.random.default_rng(3)
    n, px, tile = 128, 1.0, waves.WAVE_TILE_PX
    impacts = _batch(400, n, px, rng)
    reach = rng.uniform(0.5, 6.0, impacts.shape[0])
    reach[::40] = 70.0  # some windows span the grid
    barrier = np.zeros(impacts.shape[0], dtype=np.uint8)
    barrier[[50, 51, 300]] = 1
    wave = np.zeros(impacts.shape[0], dtype=np.int64)
    window_px = np.zeros(impacts.shape[0], dtype=np.int64)
    num = waves.assign_waves(impacts, reach, barrier, px, n, tile, wave, window_px)
    spec = np.zeros(WIN_SIZE, dtype=np.int64)
    tiles = []
    for i in range(impacts.shape[0]):
        window_spec(spec, n, px, impacts[i, 0], impacts[i, 1], reach[i], waves.WAVE_MARGIN_PX)
        tiles.append(_tiles(spec, n, tile))
        assert window_px[i] == max(spec[WIN_HEIGHT], spec[WIN_WIDTH])
    assert num == wave.max() and wave.min() == 1
    for j in range(len(tiles)):
        for i in range(j):
            if tiles[i] & tiles[j]:
                assert wave[i] < wave[j], (i, j)
    for b in np.flatnonzero(barrier):
        assert (wave[:b] < wave[b]).all() and (wave[b + 1:] > wave[b]).all()
        assert (wave == wave[b]).sum() == 1
    # Not one wave per impact: the schedule has parallel work in it.
    assert num < impacts.shape[0] / 4


def _forms_and_options(impacts, n, px, *, collapse=True):
    forms = form_records(impacts[:, loop.IMPACT_DIAMETER_M], transition_diameter_m=1e9, pixel_size_m=px,
                         side_m=n * px)
    options = loop.LoopOptions(cookie_cut_ratio=1.0, soften_factor=0.0, ejecta=False, collapse=collapse,
                               critical_tangent=0.7, collapse_tolerance_m=1e-3 * px, collapse_max_iter=50)
    return forms, options


def _state(n, m, rng):
    elevation = rng.normal(0.0, 0.05, (n, n))
    cover = np.abs(rng.normal(0.0, 0.3, (n, n)))
    lay = TagLayers.empty(n, num_layers=4, max_num_craters=m + 1)
    return elevation, cover, lay


def _run(threads, n, px, impacts, forms, options, elevation, cover, lay, layered=None, side=None):
    m = impacts.shape[0]
    z, c = elevation.copy(), cover.copy()
    tags = tuple(a.copy() for a in (lay.tag_id, lay.tag_is_rim, lay.tag_baseline_m, lay.tag_original_depth_m))
    dmap = np.zeros(m + 2)
    if layered is None:
        dmap[1:m + 1] = impacts[:, loop.IMPACT_DIAMETER_M]
    if side is None:
        side = int(min(n, 2 * np.ceil(impacts[:, loop.IMPACT_DIAMETER_M].max() / px) + 6))
    scratch = (np.zeros((side, side)), np.zeros((side, side)), np.zeros((3, side, side)))
    stats = np.zeros(loop.STAT_SIZE, dtype=np.int64)
    dirty = np.zeros((-(-n // 8), -(-n // 8)), dtype=np.uint8)
    imp = impacts.copy()
    lay_args = None if layered is None else tuple(a.copy() for a in layered)
    ejecta = (np.zeros(m, dtype=EJECTA_DTYPE), np.zeros(m, dtype=np.int64), np.zeros((1, 3)), np.zeros((m, 1)))
    parallel.form_batch(z, c, tags, dmap, px, imp, forms.copy(), ejecta, options, scratch, stats, dirty, 8,
                        lay_args, threads=threads)
    return z, c, tags, dmap, imp, stats, dirty, lay_args


def _same(a, b):
    for x, y in zip(a, b):
        if isinstance(x, tuple):
            _same(x, y)
        elif x is not None:
            np.testing.assert_array_equal(x, y)


@pytest.fixture
def waves_always(monkeypatch):
    """Every batch through the wave schedule, however small its waves (the rule that sends a
    batch of small waves to the one-core loop set apart); yields the calls of ``waves.form_waves``."""
    calls = []
    real = waves.form_waves

    def spying(*args):
        calls.append(args[5].shape[0])
        return real(*args)

    monkeypatch.setattr(parallel, "MIN_MEAN_WAVE", 0)
    monkeypatch.setattr(waves, "form_waves", spying)
    yield calls


def test_two_threads_give_the_one_thread_bits_on_one_layer(waves_always):
    rng = np.random.default_rng(7)
    n, px = 96, 1.0
    impacts = _batch(600, n, px, rng, big_every=97)
    impacts[:, loop.IMPACT_ID] = np.arange(1, impacts.shape[0] + 1)
    impacts[::5, loop.IMPACT_ID] = 0.0  # some untracked
    forms, options = _forms_and_options(impacts, n, px)
    state = _state(n, impacts.shape[0], rng)
    one = _run(1, n, px, impacts, forms, options, *state)
    two = _run(2, n, px, impacts, forms, options, *state)
    _same(one, two)
    assert one[5][loop.STAT_CUT] > 0 and one[5][loop.STAT_COLLAPSE_ITER] > 0  # the stages did work
    assert waves_always == [impacts.shape[0]]  # the two-thread run went through the waves


def test_a_few_large_craters_go_through_the_waves_on_two_threads(monkeypatch):
    """A batch like the peer list (150 craters of 6-24 px whose windows overlap): its
    waves hold fewer than PARALLEL_MIN_IMPACTS impacts and the batch fewer than MIN_MEAN_WAVE
    a wave, yet their windows are large, so the batch goes through the waves (no patched
    rule) and its large waves run on all threads; the bits are the one-core loop's."""
    calls = []
    real = waves.form_waves

    def spying(*args):
        calls.append(args)
        return real(*args)

    monkeypatch.setattr(waves, "form_waves", spying)
    rng = np.random.default_rng(5)
    n, px, m = 768, 1.0, 150
    impacts = np.zeros((m, loop.IMPACT_SIZE))
    impacts[:, loop.IMPACT_X_M] = rng.uniform(0, n * px, m)
    impacts[:, loop.IMPACT_Y_M] = rng.uniform(0, n * px, m)
    impacts[:, loop.IMPACT_DIAMETER_M] = rng.uniform(6.0, 24.0, m)
    impacts[:, loop.IMPACT_ID] = np.arange(1, m + 1)
    forms, options = _forms_and_options(impacts, n, px)
    side = parallel.THREAD_WINDOW_PX
    _, wave_start, big, _, wave_parallel, area_px = waves.schedule(
        impacts, forms, np.zeros(m, dtype=EJECTA_DTYPE), options, px, n, thread_window_px=side)
    counts = np.diff(wave_start)
    assert m >= parallel.MIN_PARALLEL_BATCH and counts.max() < waves.PARALLEL_MIN_IMPACTS
    assert m < parallel.MIN_MEAN_WAVE * counts.size  # the count rule alone: one core
    assert area_px >= waves.PARALLEL_MIN_WINDOW_PX * counts.size
    assert wave_parallel.sum() >= 2 and (counts[wave_parallel == 1] >= 2).all()
    state = _state(n, m, rng)
    one = _run(1, n, px, impacts, forms, options, *state, side=side)
    assert calls == []
    two = _run(2, n, px, impacts, forms, options, *state, side=side)
    assert len(calls) == 1
    np.testing.assert_array_equal(calls[0][-4], wave_parallel)  # the flags it formed the waves by
    _same(one, two)


def test_two_threads_give_the_one_thread_bits_on_two_layers_with_barriers(waves_always, monkeypatch):
    """Layer choice from the cover, ids in drawn order, impacts formable in one layer only
    (barriers when tracked) and never formed ones: all as the one-core loop. Both ways of
    choosing the layers are exercised: by the threads (waves of several impacts, none big)
    and by the main thread before the wave (barriers, waves with a big impact)."""
    by_threads, before = [], []
    spy = waves.form_waves

    def count_waves(*args):
        order, start, big = args[15], args[16], args[17]
        size = np.diff(start)
        first_big = big[order[np.minimum(start[:-1], order.size - 1)]] != 0
        by_threads.append(int(((size > 1) & ~first_big).sum()))
        before.append(int(((size == 1) | first_big).sum()))
        return spy(*args)

    monkeypatch.setattr(waves, "form_waves", count_waves)
    rng = np.random.default_rng(11)
    n, px = 96, 1.0
    impacts = _batch(600, n, px, rng, big_every=131)
    m = impacts.shape[0]
    tracked = rng.uniform(size=m) < 0.7
    impacts[:, loop.IMPACT_ID] = tracked.astype(float)
    forms, options = _forms_and_options(impacts, n, px)
    alt_d = 0.6 * impacts[:, loop.IMPACT_DIAMETER_M]
    alt_forms, _ = _forms_and_options(np.column_stack([impacts[:, :2], alt_d, impacts[:, 3:]]), n, px)
    formable = rng.choice(np.array([3, 3, 3, 3, 3, 3, 1, 2, 0], dtype=np.uint8), m)
    burial = rng.uniform(0.0, 0.6, m)
    layered = (alt_d, alt_forms, np.zeros(m, dtype=EJECTA_DTYPE), np.zeros(m, dtype=np.int64), burial,
               formable, np.zeros(m, dtype=np.int8), np.array([1], dtype=np.int64))
    state = _state(n, m, rng)
    one = _run(1, n, px, impacts, forms, options, *state, layered=layered)
    two = _run(2, n, px, impacts, forms, options, *state, layered=layered)
    _same(one, two)
    layer_out = one[7][6]
    assert (layer_out == loop.LAYER_BEDROCK).any() and (layer_out == loop.LAYER_REGOLITH).any()
    assert (layer_out >= loop.LAYER_NOT_FORMED).any()
    assert (tracked & ((formable & 3) != 3)).sum() > 10  # barriers were exercised
    assert one[7][7][0] == 1 + int((one[4][:, loop.IMPACT_ID] > 0).sum())  # next id after the formed ones
    assert waves_always == [m]
    assert by_threads[0] > 10 and before[0] > 10


@pytest.mark.parametrize("preset", ["mare-nostrum", "terra-alta"])
def test_a_sandbox_run_has_the_same_bits_on_one_and_two_threads(preset, tmp_path):
    import numba
    cfg = ctem.sandbox_config(preset, 100, seed=4)
    before = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        a = ctem.simulate(cfg)
        numba.set_num_threads(min(2, numba.config.NUMBA_NUM_THREADS))
        b = ctem.simulate(cfg)
    finally:
        numba.set_num_threads(before)
    np.testing.assert_array_equal(a.dem.values, b.dem.values)
    assert a.truth.equals(b.truth)


def test_worker_threads_use_one_thread():
    """Ensembles run one run per dask worker thread: there the loop stays on its thread."""
    import threading
    seen = []
    t = threading.Thread(target=lambda: seen.append(parallel.num_threads()))
    t.start()
    t.join()
    assert seen == [1]
    import numba
    assert parallel.num_threads() == numba.get_num_threads()


def test_the_atomic_counter_hands_out_every_item_once_across_threads():
    """ctem._kernels.bitcast.fetch_add, as form_waves uses it: threads of one parallel loop take
    items from a shared counter; each item is taken exactly once, and the counter ends at the
    number of takes (items plus one failed take per thread)."""
    import numba

    from ctem._kernels.bitcast import fetch_add

    @numba.njit(parallel=True)
    def take_all(n, threads, counters, slot):
        hits = np.zeros(n, dtype=np.int64)
        for t in numba.prange(threads):
            while True:
                q = fetch_add(counters, slot, 1)
                if q >= n:
                    break
                hits[q] += 1
        return hits

    threads = min(2, numba.config.NUMBA_NUM_THREADS)
    counters = np.zeros(3, dtype=np.int64)
    hits = take_all(200_000, threads, counters, 1)
    assert hits.min() == 1 and hits.max() == 1
    assert counters[1] == 200_000 + threads and counters[0] == 0 and counters[2] == 0


def test_borrowed_arrays_are_the_same_memory_in_nested_tuples():
    """ctem._kernels.bitcast.borrowed, as the batch kernels take it of their arguments: every
    array of a nested tuple keeps its data, shape and strides (a write through the borrowed
    view, a strided one included, lands in the caller's array); scalars pass unchanged."""
    import numba

    from ctem._kernels.bitcast import borrowed

    @numba.njit
    def write_through(a, pair):
        a, pair = borrowed((a, pair))
        b, (c, k) = pair
        a[1, 2] = 7.0
        b[3] = -1
        c[0] = k
        return a.shape[0] * 100 + a.shape[1], a.strides[0], b.shape[0], k

    a = np.zeros((4, 6))
    base = np.zeros(10, dtype=np.int64)
    b = base[::2]  # strided
    c = np.zeros(2, dtype=np.uint8)
    out = write_through(a, (b, (c, 5)))
    assert out == (406, 48, 5, 5)
    assert a[1, 2] == 7.0 and a.sum() == 7.0
    assert base[6] == -1 and base.sum() == -1
    assert c[0] == 5


def test_wave_order_is_the_stable_sort_by_wave_with_the_big_impacts_first(rng):
    """waves.wave_order (a counting sort) gives the order of np.lexsort((1 - big, wave)) and the
    wave starts of a search in the sorted waves, empty waves included."""
    m, num_waves = 5000, 40
    wave = rng.integers(1, num_waves + 1, m)
    wave[wave == 17] = 18  # an empty wave
    big = (rng.random(m) < 0.05).astype(np.uint8)
    order = np.empty(m, dtype=np.int64)
    start = np.empty(num_waves + 1, dtype=np.int64)
    waves.wave_order(wave, big, num_waves, order, start)
    want = np.lexsort((1 - big, wave))
    np.testing.assert_array_equal(order, want)
    np.testing.assert_array_equal(start, np.searchsorted(wave[want], np.arange(1, num_waves + 2)))
    assert start[17] == start[16] and start[-1] == m


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc/self/maps, which only Linux has")
@pytest.mark.parametrize("preset", [None, "77"])
def test_the_openmp_spin_count_is_set_before_libgomp_loads_unless_the_user_set_it(preset):
    """ctem._numba sets GOMP_SPINCOUNT (read once, when libgomp loads at the first parallel
    kernel) to its value, and leaves a value the user gave alone; importing the kernels does
    not load libgomp, so the setting is in place when it does."""
    from ctem._numba import GOMP_SPINCOUNT

    env = {k: v for k, v in os.environ.items() if k != "GOMP_SPINCOUNT"}
    if preset is not None:
        env["GOMP_SPINCOUNT"] = preset
    code = ("import os, ctem._kernels.waves, ctem.run; "
            "print(os.environ['GOMP_SPINCOUNT'], 'libgomp' in open('/proc/self/maps').read())")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    assert out.stdout.split() == [preset or GOMP_SPINCOUNT, "False"]
