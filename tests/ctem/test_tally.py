"""Tally: measurement against its twin, invariances, degenerate cases, p-score, removal, cadence."""

import numpy as np
import pytest

from ctem._kernels import tally as kernel
from ctem.countability import PAPER, CountabilityParams
from ctem.errors import UserError
from ctem.tags import TagLayers, tag_crater
from ctem.tally import (
    STATUS_MEASURED, STATUS_NO_ORIGINAL_DEPTH, STATUS_NO_RIM_OR_BOWL, STATUS_TOO_FEW_PIXELS,
    crater_area_m2, measure, next_tally_after, tally, tally_due_by_coverage,
)
from tests.reference import tally as reference
from tests.reference.tags import form_parabolic_crater


def form(layers, elevation_m, px, x_m, y_m, d_m, cid, ratio=1.0):
    """Form a synthetic parabolic crater and tag it (the engine's per-impact order)."""
    plane = form_parabolic_crater(elevation_m, layers.tag_id, layers.tag_baseline_m, px, x_m, y_m, d_m)
    return tag_crater(layers, elevation_m, pixel_size_m=px, x_m=x_m, y_m=y_m, diameter_m=d_m,
                      crater_id=cid, plane=plane, cookie_cut_ratio=ratio)


def bombarded(rng, n=64, px=1.0, num=60, smooth=0.0, dmin=2.0, dmax=30.0):
    """A grid with `num` random parabolic craters (N(>D) ~ D^-2), then optional smoothing."""
    layers = TagLayers.empty(n, num_layers=6, max_num_craters=num)
    z = rng.normal(0.0, 0.05, (n, n))
    u = rng.random(num)
    d = dmin * (1 - u * (1 - (dmin / dmax) ** 2)) ** -0.5
    for cid in range(1, num + 1):
        x, y = rng.uniform(0, n * px, 2)
        form(layers, z, px, x, y, d[cid - 1], cid)
    if smooth:
        z += smooth * (np.roll(z, 1, 0) + np.roll(z, -1, 0) + np.roll(z, 1, 1) + np.roll(z, -1, 1) - 4 * z)
    return layers, z


def run_both(layers, z, bowl_fraction=0.2, min_pixels=10, ddof=0):
    m_k = np.empty((layers.crater_diameter_m.size, 5))
    c_k = np.empty((layers.crater_diameter_m.size, 3), dtype=np.int64)
    kernel.measure_craters(layers.tag_id, layers.tag_is_rim, layers.tag_baseline_m,
                           layers.tag_original_depth_m, z, bowl_fraction, min_pixels, ddof, m_k, c_k)
    m_r, c_r = np.empty_like(m_k), np.empty_like(c_k)
    reference.measure_craters(layers.tag_id, layers.tag_is_rim, layers.tag_baseline_m,
                              layers.tag_original_depth_m, z, bowl_fraction, min_pixels, ddof, m_r, c_r)
    return m_k, c_k, m_r, c_r


@pytest.mark.parametrize("ddof, bowl_fraction, min_pixels", [(0, 0.2, 10), (1, 0.2, 10), (0, 0.5, 3)])
def test_measurement_kernel_matches_reference(rng, ddof, bowl_fraction, min_pixels):
    layers, z = bombarded(rng, smooth=0.15)
    z += rng.normal(0.0, 0.2, z.shape)
    m_k, c_k, m_r, c_r = run_both(layers, z, bowl_fraction, min_pixels, ddof)
    np.testing.assert_array_equal(c_k[1:], c_r[1:])
    np.testing.assert_allclose(m_k[1:], m_r[1:], rtol=1e-10, atol=1e-12, equal_nan=True)
    # The test exercises every status the surface can produce and many measured craters.
    assert (c_k[1:, 2] == STATUS_MEASURED).sum() >= 10
    assert (c_k[1:, 2] == STATUS_TOO_FEW_PIXELS).sum() >= 1


def test_slots_held_as_int32_or_int64_give_the_same_measures(rng):
    # measure_craters keeps the tag slots in int32 where every slot fits (n^2 L < 2^31) and in
    # int64 beyond; the int64 path, run here on the same small grid, must give the same bits
    layers, z = bombarded(rng, smooth=0.15)
    m32, c32, _, _ = run_both(layers, z)
    num_ids = layers.crater_diameter_m.size
    n, num_layers = layers.tag_id.shape[0], layers.tag_id.shape[2]
    start = np.zeros(num_ids + 1, dtype=np.int64)
    np.add.at(start, layers.tag_id[layers.tag_id != 0] + 1, 1)
    start = np.cumsum(start)
    slot = np.empty(start[-1], dtype=np.int64)
    before = start.copy()
    kernel._group_slots(layers.tag_id, start, slot)
    np.testing.assert_array_equal(start, before)  # the offsets are given back as they were
    # each crater's slots, in increasing order, are where its tags are
    flat = layers.tag_id.ravel()
    for cid in range(1, num_ids):
        np.testing.assert_array_equal(slot[start[cid]:start[cid + 1]], np.flatnonzero(flat == cid))
    m64, c64 = np.empty_like(m32), np.empty_like(c32)
    kernel._measure_all(slot, start, n, num_layers, layers.tag_is_rim, layers.tag_baseline_m,
                        layers.tag_original_depth_m, z, 0.2, 10, 0, m64, c64)
    np.testing.assert_array_equal(c64[1:], c32[1:])
    np.testing.assert_array_equal(m64[1:], m32[1:])


def test_fresh_crater_has_r_d_one_and_sigma_zero():
    # Right after formation the current and original depths agree: R_d = 1 and
    # sigma = 0 up to the float32 storage of the tags (sigma / depth < 1e-6).
    n, px = 80, 6.0
    for d_m in (60.0, 150.0, 300.0):
        layers = TagLayers.empty(n, num_layers=2)
        z = np.zeros((n, n))
        form(layers, z, px, 241.3, 238.9, d_m, 1)
        res = tally(layers, z)
        assert res.status[0] == STATUS_MEASURED
        assert res.r_d[0] == pytest.approx(1.0, abs=1e-6)
        assert res.sigma_m[0] / res.current_depth_m[0] < 1e-6
        assert res.p_score[0] == 1.0 and res.countable[0]


def degraded_crater(n=80, px=5.0, tilt=(0.0, 0.0), constant=0.0, infill_m=8.0):
    """One 200 m crater on a (tilted) surface, then infilled and roughened identically."""
    rows, cols = np.indices((n, n)) * px
    x_m, y_m = 201.7, 198.2
    dx_m, dy_m = cols - x_m, rows - y_m
    tilt_m = constant + tilt[0] * dx_m + tilt[1] * dy_m
    z = tilt_m.copy()
    layers = TagLayers.empty(n, num_layers=2)
    form(layers, z, px, x_m, y_m, 200.0, 1)
    rng = np.random.default_rng(3)
    degradation_m = infill_m * np.exp(-(dx_m**2 + dy_m**2) / 80.0**2) + rng.normal(0.0, 1.5, (n, n))
    z += degradation_m
    res = tally(layers, z, mode="measure")
    return res, layers, z


def test_constant_and_tilt_change_neither_measure():
    base, layers, z = degraded_crater()
    assert 0.5 < base.r_d[0] < 0.95 and -2.0 < base.r_sigma[0] < -0.5
    # Adding a constant or a tilt to the surface and, consistently, to the stored baselines.
    n, px = z.shape[0], 5.0
    rows, cols = np.indices((n, n)) * px
    for c, a, b in ((250.0, 0.0, 0.0), (0.0, 0.3, -0.1), (-40.0, -0.2, 0.25)):
        extra = c + a * cols + b * rows
        moved = TagLayers.empty(n, num_layers=2)
        for name in ("tag_id", "tag_is_rim", "tag_original_depth_m", "crater_diameter_m", "erased"):
            setattr(moved, name, getattr(layers, name).copy())
        moved.tag_baseline_m = (layers.tag_baseline_m + np.where(layers.tag_id != 0, extra[:, :, None], 0)).astype(np.float32)
        res = tally(moved, z + extra, mode="measure")
        assert res.r_d[0] == pytest.approx(base.r_d[0], abs=2e-5)
        assert res.r_sigma[0] == pytest.approx(base.r_sigma[0], abs=2e-5)
    # A crater formed on a tilted surface (the plane fit removes the tilt) and degraded the
    # same way measures like one formed on a flat surface.
    for tilt in ((0.2, 0.0), (-0.1, 0.3)):
        res, _, _ = degraded_crater(tilt=tilt, constant=100.0)
        assert res.r_d[0] == pytest.approx(base.r_d[0], abs=1e-4)
        assert res.r_sigma[0] == pytest.approx(base.r_sigma[0], abs=1e-4)


@pytest.mark.parametrize("x_px, y_px", [(0.3, 20.0), (20.0, 39.8), (39.5, 0.2), (0.0, 0.0)])
def test_crater_straddling_the_border_measures_like_one_in_the_middle(x_px, y_px):
    n, px = 40, 5.0
    rng = np.random.default_rng(11)
    noise = rng.normal(0.0, 1.0, (n, n))
    results = []
    for xc, yc in ((x_px, y_px), (x_px + n / 2, y_px + n / 2)):
        layers = TagLayers.empty(n, num_layers=2)
        z = np.zeros((n, n))
        form(layers, z, px, xc * px, yc * px, 120.0, 1)
        shift = (int(round(yc - y_px)), int(round(xc - x_px)))
        z += np.roll(noise, shift, axis=(0, 1))
        results.append(tally(layers, z, mode="measure"))
    a, b = results
    assert a.n_pixels[0] == b.n_pixels[0] and a.n_rim[0] == b.n_rim[0]
    assert a.r_d[0] == pytest.approx(b.r_d[0], abs=1e-9)
    assert a.r_sigma[0] == pytest.approx(b.r_sigma[0], abs=1e-9)


def manual_crater(rim_heights, bowl_heights, bowl_original_depths):
    """Layers holding one crater with explicit rim and bowl pixels on a flat baseline."""
    nr, nb = len(rim_heights), len(bowl_heights)
    n = int(np.ceil(np.sqrt(nr + nb))) + 1
    layers = TagLayers.empty(n, num_layers=1, max_num_craters=1)
    layers.crater_diameter_m[1] = 10.0
    z = np.zeros((n, n))
    flat = np.arange(nr + nb)
    r, c = np.unravel_index(flat, (n, n))
    layers.tag_id[r, c, 0] = 1
    layers.tag_is_rim[r[:nr], c[:nr], 0] = 1
    z[r[:nr], c[:nr]] = rim_heights
    z[r[nr:], c[nr:]] = bowl_heights
    layers.tag_original_depth_m[r[nr:], c[nr:], 0] = bowl_original_depths
    return layers, z


def test_degenerate_cases_are_defined_never_zero_over_zero():
    # Five or fewer bowl pixels: ceil(0.2 n) = 1, the single originally deepest pixel is
    # used (v1.1 left R_d = 0/0 here). 8 rim + 4 bowl = 12 > 10 pixels.
    layers, z = manual_crater([2.0] * 8, [-8.0, -6.0, -4.0, -3.0], [10.0, 9.0, 6.0, 5.0])
    res = tally(layers, z)
    assert res.status[0] == STATUS_MEASURED
    assert res.current_depth_m[0] == pytest.approx(10.0) and res.r_d[0] == pytest.approx(1.0)
    diffs = np.array([10.0, 8.0, 6.0, 5.0]) - np.array([10.0, 9.0, 6.0, 5.0])
    assert res.sigma_m[0] == pytest.approx(np.std(diffs))
    # sigma exactly zero: R_sigma = -inf, p_sigma = 1.
    layers, z = manual_crater([1.0] * 8, [-5.0, -4.0, -3.0], [6.0, 5.0, 4.0])
    res = tally(layers, z)
    assert res.r_sigma[0] == -np.inf and res.p_sigma[0] == 1.0 and res.countable[0]
    # Filled to its rim: zero current depth gives R_sigma = +inf and R_d = 0, p = 0.
    layers, z = manual_crater([1.0] * 8, [1.0, 1.0, 1.0, 1.0], [6.0, 5.0, 4.0, 3.0])
    res = tally(layers, z, mode="measure")
    assert res.r_d[0] == 0.0 and res.r_sigma[0] == np.inf and res.p_score[0] == 0.0
    # No rim pixel, or a single bowl pixel: not measurable.
    for rims, bowls in (([], [-1.0] * 12), ([1.0] * 11, [-1.0])):
        layers, z = manual_crater(rims, bowls, [2.0] * len(bowls))
        assert tally(layers, z).status[0] == STATUS_NO_RIM_OR_BOWL
    # Never a depression: original depth <= 0.
    layers, z = manual_crater([0.0] * 8, [0.0] * 5, [0.0] * 5)
    assert tally(layers, z).status[0] == STATUS_NO_ORIGINAL_DEPTH
    # Ten pixels or fewer (v1.1 SMALLESTCOUNTABLE): not measured, NaN, p = 0, removed.
    layers, z = manual_crater([1.0] * 5, [-3.0] * 5, [4.0] * 5)
    res = tally(layers, z)
    assert res.status[0] == STATUS_TOO_FEW_PIXELS and np.isnan(res.r_d[0]) and np.isnan(res.r_sigma[0])
    assert res.p_score[0] == 0.0 and not res.countable[0] and res.erased_now[0]
    assert (layers.tag_id == 1).sum() == 0
    # With min_pixels=5 the same crater is measured.
    layers, z = manual_crater([1.0] * 5, [-3.0] * 5, [4.0] * 5)
    assert tally(layers, z, min_pixels=5).status[0] == STATUS_MEASURED


def test_sigma_divisor_follows_paper_by_default_and_code_as_option():
    bowls = [-8.0, -6.0, -4.0, -3.0, -2.0]
    orig = [9.0, 7.0, 6.0, 4.0, 2.0]
    layers, z = manual_crater([2.0] * 8, bowls, orig)
    diffs = (2.0 - np.array(bowls)) - np.array(orig)
    assert tally(layers, z, mode="measure").sigma_m[0] == pytest.approx(np.std(diffs))
    assert tally(layers, z, mode="measure", sigma_ddof=1).sigma_m[0] == pytest.approx(np.std(diffs, ddof=1))


def test_p_scores_match_the_papers_equations(rng):
    layers, z = bombarded(rng, n=96, num=150, smooth=0.2)
    z += rng.normal(0.0, 0.15, z.shape)
    res = tally(layers, z, mode="measure")
    p_d, p_s, p, countable = reference.p_scores(res.r_d, res.r_sigma)
    np.testing.assert_allclose(res.p_d, p_d, atol=1e-12)
    np.testing.assert_allclose(res.p_sigma, p_s, atol=1e-12)
    np.testing.assert_allclose(res.p_score, p, atol=1e-12)
    np.testing.assert_array_equal(res.countable, countable)
    # The sample spans both sides of the threshold.
    assert 5 <= res.countable.sum() <= res.countable.size - 5


def test_remove_erases_uncountable_tags_for_good_and_measure_erases_nothing(rng):
    layers, z = bombarded(rng, n=96, num=150, smooth=0.2)
    z += rng.normal(0.0, 0.15, z.shape)
    z_before = z.copy()
    kept = [getattr(layers, a).copy() for a in ("tag_id", "tag_baseline_m")]
    res = tally(layers, z, mode="measure")
    assert not res.erased_now.any() and res.num_slots_erased == 0
    np.testing.assert_array_equal(layers.tag_id, kept[0])
    res = tally(layers, z, mode="remove")
    np.testing.assert_array_equal(z, z_before)  # topography untouched
    counts = layers.pixel_counts()
    gone = res.crater_id[res.erased_now]
    assert gone.size > 0 and np.all(counts[gone] == 0)
    assert res.num_slots_erased == sum((kept[0] == g).sum() for g in gone)
    assert np.all(counts[res.crater_id[res.countable]] > 0)
    # The next tally reports them as erased, and nothing else changes.
    again = tally(layers, z, mode="remove")
    np.testing.assert_array_equal(again.erased, res.erased | res.erased_now)
    assert not again.erased_now.any()
    np.testing.assert_array_equal(again.countable, res.countable)


def test_fully_cookie_cut_crater_is_reported_erased():
    layers = TagLayers.empty(60, num_layers=3)
    z = np.zeros((60, 60))
    form(layers, z, 1.0, 30.0, 30.0, 12.0, 1)
    form(layers, z, 1.0, 31.0, 30.0, 40.0, 2)
    res = tally(layers, z, mode="measure")
    assert res.erased[0] and not res.erased[1] and res.countable[1]


def test_countability_file_parameters_and_complex_threshold_option():
    layers, z = degraded_crater(infill_m=20.0)[1:]
    res = tally(layers, z, mode="measure")
    p = res.p_score[0]
    assert 0.3 < p < 0.5 and not res.countable[0]
    lenient = CountabilityParams(threshold=0.25)
    assert tally(layers, z, params=lenient, mode="measure").countable[0]
    # As-coded lower threshold above 2 D_tr: 0.5 * min(2 D_tr / D, 1) with D = 200 m.
    res = tally(layers, z, mode="measure", transition_diameter_m=25.0)
    assert res.threshold[0] == pytest.approx(0.5 * 50.0 / 200.0) and res.countable[0]
    assert tally(layers, z, mode="measure", transition_diameter_m=100.0).threshold[0] == PAPER.threshold


def test_bad_options_raise_user_error():
    layers, z = manual_crater([1.0] * 8, [-3.0] * 5, [4.0] * 5)
    with pytest.raises(UserError, match="countability.mode"):
        tally(layers, z, mode="delete")
    with pytest.raises(UserError, match="bowl_fraction"):
        measure(layers, z, bowl_fraction=0.0)
    with pytest.raises(UserError, match="sigma_ddof"):
        measure(layers, z, sigma_ddof=2)


def test_cadence_policies():
    assert next_tally_after(5000, 0, 1000) == 10000
    # 200 removals on 1e6 px is 2e-4 per px^2, twice the 1e-4 target: halve the cadence.
    assert next_tally_after(5000, 200, 1000) == 2500
    assert next_tally_after(3, 10**6, 10) == 1
    area = crater_area_m2([100.0, 100.0])
    assert area.sum() == pytest.approx(2 * np.pi * 2500.0)
    assert tally_due_by_coverage(area.sum(), area.sum() / 0.01)
    assert not tally_due_by_coverage(0.99 * area.sum(), area.sum() / 0.01)


@pytest.mark.slow  # 6 sequences of 400 craters with tallies: about 25 s
def test_coverage_cadence_converges_and_one_percent_is_converged():
    # The same seeded crater sequence (N(>D) ~ D^-2 on a 64^2 grid, with roughening after
    # each crater), tallied in "remove" mode whenever new craters cover a fraction of the
    # grid. Because removal is permanent, the count depends on the cadence through craters
    # whose p-score dips below the threshold and recovers; the dependence vanishes as the
    # step shrinks. Criterion: the count is a sample of ~N craters, uncertain by sqrt(N) (Poisson);
    # a cadence is converged when its effect on the count is below that uncertainty, so the 1 %
    # cadence must agree with the 4x finer one to sqrt(N). A single final tally overcounts (the
    # paper's "artificial inflation" of degraded craters): more than the 0.25 % cadence counts.
    n, px, num = 64, 1.0, 400
    for seed in (7, 8):
        finals = {}
        for coverage in (0.0025, 0.01, None):
            rng = np.random.default_rng(seed)
            layers = TagLayers.empty(n, num_layers=6, max_num_craters=num)
            z = rng.normal(0.0, 0.05, (n, n))
            d = 2.0 * (1 - rng.random(num) * (1 - (2.0 / 30.0) ** 2)) ** -0.5
            xy = rng.uniform(0, n * px, (num, 2))
            since_m2 = 0.0
            for cid in range(1, num + 1):
                form(layers, z, px, *xy[cid - 1], d[cid - 1], cid)
                z += rng.normal(0.0, 0.02, z.shape)
                since_m2 += crater_area_m2(d[cid - 1])
                if coverage and tally_due_by_coverage(since_m2, (n * px) ** 2, coverage=coverage):
                    tally(layers, z, mode="remove")
                    since_m2 = 0.0
            finals[coverage] = int(tally(layers, z, mode="remove").countable.sum())
        assert finals[0.0025] >= 0.1 * num  # enough craters left for sqrt(N) to be a useful scale
        assert abs(finals[0.01] - finals[0.0025]) <= np.sqrt(finals[0.0025])
        assert finals[None] > max(finals[0.01], finals[0.0025])


def test_figure_1_cookie_cutting_erases_the_covered_crater_and_keeps_the_partly_cut_one():
    # Paper Fig. 1: 1000^2 px at 6 m/px; two 1.0 km craters, one at the centre and one
    # offset to the left, then a 2.48 km crater at the centre. The caption's 100 m offset
    # cannot give the figure: the 2.48 km crater's footprint (radius 1.05 x 1.24 km =
    # 1.302 km) covers all of a 1 km crater (footprint radius 0.525 km) whose centre is
    # within 0.777 km of its own. An offset of 1.0 km gives the partial overlap shown.
    n, px = 1000, 6.0
    centre_m = n * px / 2
    layers = TagLayers.empty(n, num_layers=3, max_num_craters=3)
    z = np.zeros((n, n))
    form(layers, z, px, centre_m, centre_m, 1000.0, 1)
    form(layers, z, px, centre_m - 1000.0, centre_m, 1000.0, 2)
    before = tally(layers, z, mode="remove")
    assert before.countable.all()  # Fig. 1A: both counted (equal sizes do not cookie-cut)
    n2 = before.n_pixels[1]
    form(layers, z, px, centre_m, centre_m, 2480.0, 3)
    after = tally(layers, z, mode="remove")
    assert after.erased[0] and after.n_pixels[0] == 0 and not after.countable[0]
    assert 0 < after.n_pixels[1] < 0.5 * n2
    assert after.countable[1] and after.countable[2]
