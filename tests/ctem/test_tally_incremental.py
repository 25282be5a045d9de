"""Incremental tallies: the same bits as full tallies on runs with many tallies, the changed
tiles cover every change, the kernels against their twins, checkpoints, the area-scaled cadence."""

import numpy as np
import pytest

from ctem import tally as tally_mod
from ctem import scaling
from ctem._kernels import loop
from ctem._kernels import tally as kernel
from ctem.config import parse_config
from ctem.run import EjectaModel, form_records, resolve_target, simulate
from ctem.run.loop import loop_options
from ctem.tags import TagLayers, tag_crater
from tests.reference import tally as reference
from tests.reference.tags import form_parabolic_crater

#: Every column of a TallyResult that the incremental tally must reproduce.
RESULT_ARRAYS = ("crater_id", "n_pixels", "n_rim", "n_bowl", "status", "r_d", "r_sigma", "sigma_m",
                 "current_depth_m", "original_depth_m", "p_d", "p_sigma", "p_score", "threshold",
                 "countable", "erased", "erased_now")


def small_run(**changes):
    """A 256^2 remove-mode power-law run with a fixed cadence of 40 impacts (39 tallies).

    Few impacts per tally for the grid, so that most tracked craters keep their footprint
    unchanged from one tally to the next (about half are measured again)."""
    data = {
        "surface": {"grid_size": 256, "pixel_size_m": 1.0},
        "target": {"preset": "ctem-lunar"},
        "impactors": {"population": "power-law", "size_of": "crater", "slope": 2.0,
                      "min_diameter_m": 0.6, "max_diameter_m": 10.0, "num_impacts": 1600,
                      "velocity": "fixed"},
        "tally": {"cadence": 40, "adaptive": False},
        "countability": {"mode": "remove"},
        "run": {"seed": 5, "batch_size": 1000, "progress": False},
    }
    for section, values in changes.items():
        data[section] = {**data.get(section, {}), **values}
    return parse_config(data)


def tallies_of(cfg, **kwargs):
    """(run result, [(position, TallyResult)] of every intermediate tally)."""
    seen = []
    res = simulate(cfg, progress=False, on_tally=lambda pos, state, r: seen.append((pos, r)), **kwargs)
    return res, seen


def assert_same_tally(a, b, where):
    for name in RESULT_ARRAYS:
        x, y = getattr(a, name), getattr(b, name)
        assert x.dtype == y.dtype and x.shape == y.shape, (where, name)
        assert np.array_equal(x, y, equal_nan=x.dtype.kind == "f"), (where, name)
    assert a.num_slots_erased == b.num_slots_erased, where


@pytest.mark.parametrize("case", ["impacts", "whole-grid diffusion"])
def test_incremental_tallies_equal_full_tallies_bit_for_bit(case):
    # Whole-grid diffusion at every tally (sub-resolution craters aggregated as diffusion,
    # plus a background diffusivity) changes every crater: every tracked one is measured.
    extra = {} if case == "impacts" else {
        "impactors": {"min_diameter_m": 0.3, "subresolution": "diffuse", "min_ejecta_px": 5.0},
        "degradation": {"background_diffusivity_m2": 0.01}}
    cfg = small_run(**extra)
    full, full_tallies = tallies_of(cfg, full_tally=True)
    inc, inc_tallies = tallies_of(cfg)
    assert len(full_tallies) == len(inc_tallies) >= 30
    for (pos_a, a), (pos_b, b) in zip(full_tallies, inc_tallies):
        assert pos_a == pos_b
        assert_same_tally(a, b, pos_a)
    assert np.array_equal(full.state.surface.elevation_m, inc.state.surface.elevation_m)
    assert np.array_equal(full.state.layers.tag_id, inc.state.layers.tag_id)
    assert full.truth.equals(inc.truth)
    # The run removed craters all along, and the incremental tallies skipped craters
    # (the first one measures everything: it has no stored measures).
    assert sum(int(r.erased_now.sum()) for _, r in inc_tallies) > 100
    tracked = np.array([int((~r.erased).sum()) for _, r in inc_tallies[1:]])
    measured = np.array([r.num_measured for _, r in inc_tallies[1:]])
    assert inc_tallies[0][1].num_measured == inc_tallies[0][1].crater_id.size
    if case == "impacts":
        assert measured.sum() < 0.7 * tracked.sum()
    else:
        np.testing.assert_array_equal(measured, tracked)


def test_craters_measured_on_two_threads_give_the_one_thread_tallies_bit_for_bit(monkeypatch):
    """The run's incremental tallies on two threads (ctem._kernels.tally.measure_listed_threads,
    each thread taking blocks of craters from a shared counter) equal the full tallies of the
    same run, every column of every tally; the threaded kernel measured the craters."""
    from ctem.run import parallel

    cfg = small_run()
    full, full_tallies = tallies_of(cfg, full_tally=True)
    calls = []
    threaded = kernel.measure_listed_threads

    def spying(ids, *args):
        calls.append((ids.size, args[-1]))
        return threaded(ids, *args)

    monkeypatch.setattr(kernel, "measure_listed_threads", spying)
    monkeypatch.setattr(tally_mod, "MIN_THREADED_CRATERS", 2 * kernel.MEASURE_BLOCK)
    monkeypatch.setattr(parallel, "num_threads", lambda: 2)
    inc, inc_tallies = tallies_of(cfg)
    assert len(full_tallies) == len(inc_tallies) >= 30
    for (pos_a, a), (pos_b, b) in zip(full_tallies, inc_tallies):
        assert pos_a == pos_b
        assert_same_tally(a, b, pos_a)
    assert full.truth.equals(inc.truth)
    # most tallies measured enough craters for the threads, each with 2 of them
    assert len(calls) > 20 and all(threads == 2 and size >= 2 * kernel.MEASURE_BLOCK for size, threads in calls)


def test_resume_from_checkpoints_equals_the_uninterrupted_run(tmp_path):
    cfg = small_run(impactors={"num_impacts": 1000}, output={"checkpoint_every": 300})
    whole, whole_tallies = tallies_of(cfg)
    # stop between tallies, in the middle of a batch; the checkpoint holds the cache
    part = simulate(cfg, out_dir=tmp_path / "a", stop_after=777, progress=False)
    with np.load(tmp_path / "a" / "checkpoint.npz") as z:
        assert {"tally_ids", "tally_measures", "tally_counts", "tally_dirty_tiles", "tally_settings"} <= set(z.files)
        assert 0 < z["tally_ids"].size < 0.5 * part.state.num_craters  # the erased rows are not stored
        assert z["tally_dirty_tiles"].any()
    assert part.state.num_tallies == 19
    resumed, resumed_tallies = tallies_of(cfg, out_dir=tmp_path / "a", resume=True)
    for (pos_a, a), (pos_b, b) in zip(whole_tallies[19:], resumed_tallies):
        assert pos_a == pos_b
        assert_same_tally(a, b, pos_a)
    # the first tally after resume used the stored measures (it did not measure everything)
    assert resumed_tallies[0][1].num_measured < int((~resumed_tallies[0][1].erased).sum())
    assert np.array_equal(whole.state.surface.elevation_m, resumed.state.surface.elevation_m)
    assert whole.truth.equals(resumed.truth)
    # A checkpoint without the cache (an older file) resumes with a full first tally: same bits.
    simulate(cfg, out_dir=tmp_path / "b", stop_after=777, progress=False)
    with np.load(tmp_path / "b" / "checkpoint.npz") as z:
        arrays = {k: z[k] for k in z.files if not k.startswith("tally_")}
    np.savez(tmp_path / "b" / "checkpoint.npz", **arrays)
    old, old_tallies = tallies_of(cfg, out_dir=tmp_path / "b", resume=True)
    assert old_tallies[0][1].num_measured == old_tallies[0][1].crater_id.size
    assert whole.truth.equals(old.truth)


def test_marked_tiles_cover_every_change_of_a_batch(rng):
    # A batch through the compiled loop, centres near the borders included; every pixel
    # whose elevation, ejecta cover or any tag field changed lies in a marked tile.
    n, px, m, tile = 160, 1.0, 8, 8
    cfg = small_run(surface={"grid_size": n})
    d_m = 1.0 + 3.0 * rng.random(m)
    chunk = {"x_m": rng.random(m) * n, "y_m": rng.random(m) * n, "diameter_m": d_m,
             "rays_u": rng.random((m, 20)), "impactor_diameter_m": d_m / 10,
             "impact_velocity_m_s": np.full(m, 18300.0), "impact_angle_deg": np.full(m, 90.0)}
    chunk["x_m"][0], chunk["y_m"][0] = 0.3, 159.6
    chunk["x_m"][1], chunk["y_m"][1] = 80.0, 0.1
    target = resolve_target(cfg)
    sc = scaling.scale_impactors(scaling.impactor_diameter_for_crater_m(d_m, 18300.0, 90.0, target),
                                 18300.0, 90.0, target)
    chunk.update(transient_diameter_m=sc["transient_diameter_m"],
                 gravity_transient_radius_m=sc["gravity_transient_radius_m"])
    sel = np.ones(m, dtype=bool)
    forms = form_records(d_m, transition_diameter_m=1e4, pixel_size_m=px, side_m=n * px)
    model = EjectaModel(cfg, target)
    params, index = model.arrays(chunk, sel, forms)
    rays = chunk["rays_u"][sel]
    layers = TagLayers.empty(n, num_layers=4, max_num_craters=2 * m)
    z = rng.normal(0.0, 0.3, (n, n))
    ej = np.zeros((n, n))
    # older craters everywhere, so that rims raise baselines and new craters cut tags
    for cid in range(m + 1, 2 * m + 1):
        x, y, d = rng.random() * n, rng.random() * n, 4.0 + 8.0 * rng.random()
        plane = form_parabolic_crater(z, layers.tag_id, layers.tag_baseline_m, px, x, y, d)
        tag_crater(layers, z, pixel_size_m=px, x_m=x, y_m=y, diameter_m=d, crater_id=cid, plane=plane)
    layers.crater_diameter_m[1:m + 1] = d_m
    impacts = np.column_stack([chunk["x_m"], chunk["y_m"], d_m, np.arange(1, m + 1)])
    arrays = (z, ej, layers.tag_id, layers.tag_is_rim, layers.tag_baseline_m, layers.tag_original_depth_m)
    before = [a.copy() for a in arrays]
    dirty = np.zeros((n // tile, n // tile), dtype=np.uint8)
    scratch = (np.zeros((n, n)), np.zeros((n, n)), np.zeros((3, n, n)))
    loop.form_batch_marking(z, ej, arrays[2:], layers.crater_diameter_m, px, impacts, forms,
                            (params, index, model.profiles(), rays), loop_options(cfg, px), scratch,
                            np.zeros(loop.STAT_SIZE, dtype=np.int64), dirty, tile)
    changed = np.zeros((n, n), dtype=bool)
    for new, old in zip(arrays, before):
        diff = new != old
        changed |= diff.any(axis=2) if diff.ndim == 3 else diff
    assert changed.sum() > 500
    marked = np.kron(dirty, np.ones((tile, tile), dtype=np.uint8)).astype(bool)
    assert not (changed & ~marked).any()
    assert marked[0, 0] and marked[-1, 0]  # the wrapped windows
    assert 0.05 < dirty.mean() < 0.9  # and the marking stays local
    # the same tiles as the union window of each impact, marked by the twin
    # (window_spec's window, margin 1: ceil(c - reach) - 1 .. floor(c + reach) + 1)
    expected = np.zeros_like(dirty)
    assert cfg.ejecta.enabled and cfg.degradation.slope_collapse
    for i in range(m):
        reach_m = max(forms[i]["reach_m"], 1.05 * d_m[i] / 2, d_m[i] / 2 + px, params[i]["max_radius_m"],
                      d_m[i])
        first = [int(np.ceil(c - reach_m)) - 1 for c in (impacts[i, 1], impacts[i, 0])]
        last = [int(np.floor(c + reach_m)) + 1 for c in (impacts[i, 1], impacts[i, 0])]
        reference.mark_window(expected, tile, first[0], last[0] - first[0] + 1, first[1],
                              last[1] - first[1] + 1, n)
    np.testing.assert_array_equal(dirty, expected)


def test_tile_and_listed_kernels_match_their_twins(rng):
    n, px, num, tile = 80, 1.5, 70, 16
    layers = TagLayers.empty(n, num_layers=5, max_num_craters=num)
    z = rng.normal(0.0, 0.05, (n, n))
    x_m, y_m = np.zeros(num + 1), np.zeros(num + 1)
    x_m[1:], y_m[1:] = rng.uniform(0, n * px, num), rng.uniform(0, n * px, num)
    x_m[1], y_m[1] = 0.2, 0.4  # on a corner
    d_m = np.zeros(num + 1)
    d_m[1:] = px * (2.0 + 25.0 * rng.random(num) ** 3)
    d_m[2] = 1.2 * n * px  # a footprint wider than the grid
    for cid in range(1, num + 1):
        plane = form_parabolic_crater(z, layers.tag_id, layers.tag_baseline_m, px, x_m[cid], y_m[cid], d_m[cid])
        tag_crater(layers, z, pixel_size_m=px, x_m=x_m[cid], y_m=y_m[cid], diameter_m=d_m[cid],
                   crater_id=cid, plane=plane)
    z += rng.normal(0.0, 0.2, z.shape)
    # windows: the kernel's is the twin's, and holds every tag of the crater
    for cid in range(1, num + 1):
        w = kernel.crater_window(x_m[cid], y_m[cid], d_m[cid], px, n)
        w_ref = reference.crater_window(x_m[cid], y_m[cid], d_m[cid], px, n)
        assert w == w_ref
        mine = (layers.tag_id == cid).any(axis=2)
        rows = reference._axis_mask(w[0], w[1], n)
        cols = reference._axis_mask(w[2], w[3], n)
        assert not (mine & ~np.outer(rows, cols)).any()
    # marking and staleness
    dirty, dirty_ref = (np.zeros((5, 5), dtype=np.uint8) for _ in range(2))
    for row0, h, col0, w in ((70, 20, 3, 9), (-5, 7, 60, 30), (10, 80, 79, 2)):
        kernel.mark_window(dirty, tile, row0, h, col0, w, n)
        reference.mark_window(dirty_ref, tile, row0, h, col0, w, n)
    np.testing.assert_array_equal(dirty, dirty_ref)
    assert 0 < dirty.sum() < dirty.size
    layers.erased[5:9] = True
    stale, stale_ref = (np.zeros(num + 1, dtype=np.uint8) for _ in range(2))
    k = kernel.stale_craters(x_m, y_m, d_m, layers.erased, px, n, dirty, tile, stale)
    r = reference.stale_craters(x_m, y_m, d_m, layers.erased, px, n, dirty, tile, stale_ref)
    np.testing.assert_array_equal(stale, stale_ref)
    assert k == r and 0 < k < num - 4 and not stale[5:9].any()
    # listed measures: the same bits as the full kernel's rows, and the twin's to rounding
    ids = np.flatnonzero(stale).astype(np.int64)
    full_m, full_c = tally_mod.measure(layers, z)
    m, c = np.full_like(full_m, 7.0), np.full_like(full_c, 7)
    kernel.measure_listed(ids, x_m, y_m, d_m, px, layers.tag_id, layers.tag_is_rim, layers.tag_baseline_m,
                          layers.tag_original_depth_m, z, 0.2, 10, 0, m, c)
    np.testing.assert_array_equal(m[ids], full_m[ids])
    np.testing.assert_array_equal(c[ids], full_c[ids])
    assert (c[np.setdiff1d(np.arange(num + 1), ids)] == 7).all()  # other rows untouched
    assert (c[ids, 2] == tally_mod.STATUS_MEASURED).sum() >= 5
    m_ref, c_ref = m.copy(), c.copy()
    reference.measure_listed(ids, x_m, y_m, d_m, px, layers.tag_id, layers.tag_is_rim, layers.tag_baseline_m,
                             layers.tag_original_depth_m, z, 0.2, 10, 0, m_ref, c_ref)
    np.testing.assert_array_equal(c, c_ref)
    np.testing.assert_allclose(m, m_ref, rtol=1e-10, atol=1e-12, equal_nan=True)
    # listed erasure: the same slots as the twin's
    gone = ids[::2]
    tags = [a.copy() for a in (layers.tag_id, layers.tag_is_rim, layers.tag_baseline_m, layers.tag_original_depth_m)]
    num_k = kernel.erase_listed(gone, x_m, y_m, d_m, px, layers.tag_id, layers.tag_is_rim,
                                layers.tag_baseline_m, layers.tag_original_depth_m)
    num_r = reference.erase_listed(gone, x_m, y_m, d_m, px, *tags)
    assert num_k == num_r > 0
    for a, b in zip((layers.tag_id, layers.tag_is_rim, layers.tag_baseline_m, layers.tag_original_depth_m), tags):
        np.testing.assert_array_equal(a, b)


def test_cadence_scaled_with_the_grid_area_keeps_tallies_per_unit_of_cratering():
    assert tally_mod.area_scaled_cadence(150, 128, 64) == 600
    assert tally_mod.area_scaled_cadence(150, 32, 64) == 38  # round(37.5)
    assert tally_mod.area_scaled_cadence(1, 8, 4096) == 1  # never below 1
    # The same crater density (impacts per px^2) on 64^2 and 128^2: with cadence_grid_size
    # the two take the same number of tallies, for a fixed cadence exactly and for the
    # adaptive one (here mostly at its floor, min_cadence) nearly; without it the larger
    # grid takes about 4 times more.
    counts = {}
    for adaptive in (False, True):
        for n, num in ((64, 1200), (128, 4800)):
            for scaled in (None, 64):
                cfg = small_run(surface={"grid_size": n},
                                impactors={"num_impacts": num, "max_diameter_m": 4.0},
                                tally={"cadence": 100, "adaptive": adaptive, "min_cadence": 50,
                                       "cadence_grid_size": scaled})
                counts[adaptive, n, scaled] = simulate(cfg, progress=False).state.num_tallies
    # (num_tallies counts the final tally too)
    assert counts[False, 64, None] == counts[False, 64, 64] == counts[False, 128, 64] == 12
    assert counts[False, 128, None] == 48
    assert counts[True, 64, None] == counts[True, 64, 64] >= 10
    assert counts[True, 128, 64] == pytest.approx(counts[True, 64, 64], rel=0.15)
    assert counts[True, 128, None] >= 3 * counts[True, 64, None]


def test_tally_with_a_cache_needs_the_centres():
    layers = TagLayers.empty(16, num_layers=2, max_num_craters=1)
    cache = tally_mod.TallyCache.empty(16, 1.0)
    with pytest.raises(ValueError, match="crater_x_m"):
        tally_mod.tally(layers, np.zeros((16, 16)), cache=cache)


def test_a_measure_mode_final_tally_shares_the_cache_and_gives_the_copying_tallys_values():
    # A "measure" run tallies once, at its end: with the cache (incremental) the result's
    # measure columns are views of the cache's arrays (no second copy of 64 B a crater),
    # and the truth is the full (copying) tally's, bit for bit.
    cfg = small_run(countability={"mode": "measure"})
    full, _ = tallies_of(cfg, full_tally=True)
    inc, _ = tallies_of(cfg)
    assert full.truth.equals(inc.truth)
    assert inc.state.num_tallies == full.state.num_tallies == 1
    measures = inc.state.tally_cache.measures
    assert np.shares_memory(inc.truth["r_d"].to_numpy(), measures)
    assert not np.shares_memory(full.truth["r_d"].to_numpy(), full.state.tally_cache.measures)
    # a remove-mode tally erases after scoring, so it never shares: its truth keeps the
    # values measured before the erasure (tested bit for bit against full tallies above)
    rem = simulate(small_run(), progress=False)
    assert not np.shares_memory(rem.truth["r_d"].to_numpy(), rem.state.tally_cache.measures)
