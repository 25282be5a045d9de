"""The synthetic counters (oracle and image) and the calibration metrics."""

import numpy as np
import pandas as pd
import pytest

from calibration import match, metrics
from calibration.synthetic import count_package, image_counts, oracle_counts
from ctem.countability import PAPER, p_score
from ctem.io import read_counts, write_dem, write_surface_json
from tests.calibration.planted import truth_table
from ctem.io import SurfaceMeta

META = {"pixel_size_m": 1.0, "shape": [1000, 1000], "surface_id": "s"}


def test_oracle_counts_with_the_planted_probability_and_robbins_errors(rng):
    truth = truth_table(4000, rng)
    truth.loc[:199, "erased"] = True
    c = oracle_counts(truth, META, PAPER, rng=rng, false_positive_fraction=0.0)
    m = match.match_all([match.Surface(truth=truth, meta=SurfaceMeta(surface_id="s", pixel_size_m=1.0, shape=(1000, 1000)))], c)
    live = m[m.status.isin(["matched", "missed"])]
    # Expected number counted = sum of p over live craters; binomial 5-sigma tolerance.
    p = p_score(live.r_d, live.r_sigma)
    assert abs(live.counted.sum() - p.sum()) < 5 * np.sqrt(np.sum(p * (1 - p)))
    assert (m.status == "erased_match").sum() == 0  # erased craters are never counted
    ok = live[live.counted]
    # Position error 7.5 % of D per axis: mean offset/D = 0.075 sqrt(pi/2) = 0.094 (Rayleigh).
    assert (ok.offset_m / ok.diameter_m).mean() == pytest.approx(0.075 * np.sqrt(np.pi / 2), rel=0.1)
    assert np.log(ok.mark_diameter_m / ok.diameter_m).std() == pytest.approx(0.075, rel=0.1)


def test_oracle_false_positives_and_determinism(rng):
    truth = truth_table(3000, np.random.default_rng(1))
    a = oracle_counts(truth, META, PAPER, rng=np.random.default_rng(4), false_positive_fraction=0.05)
    b = oracle_counts(truth, META, PAPER, rng=np.random.default_rng(4), false_positive_fraction=0.05)
    pd.testing.assert_frame_equal(a, b)
    m = match.match_all([match.Surface(truth=truth, meta=SurfaceMeta(surface_id="s", pixel_size_m=1.0, shape=(1000, 1000)))], a)
    num_fp = (m.status == "false_positive").sum()
    num_true = len(a) - num_fp
    assert abs(num_fp - 0.05 * num_true) < 5 * np.sqrt(0.05 * num_true)


def bowl_dem(n, craters, rng, noise_m=0.02):
    """A periodic DEM of parabolic bowls (depth 0.2 D) with raised rims (0.04 D) on noise."""
    z = rng.normal(0, noise_m, (n, n))
    rows, cols = np.indices((n, n))
    for x, y, d in craters:
        dx = (cols - x + n / 2) % n - n / 2
        dy = (rows - y + n / 2) % n - n / 2
        r = np.maximum(np.hypot(dx, dy) / (d / 2), 1e-9)
        z += np.where(r <= 1, 0.24 * d * r**2 - 0.2 * d, 0.04 * d * r**-3.0)
    return z


CRATERS = [(40, 40, 20), (200, 60, 30), (128, 128, 12), (250, 180, 16), (60, 200, 40), (150, 30, 9),
           (100, 230, 14), (3, 128, 18), (180, 252, 22)]  # the last two straddle the borders


def test_image_counter_finds_bowls_with_correct_sizes(rng):
    z = bowl_dem(256, CRATERS, rng)
    c = image_counts(z, {"pixel_size_m": 2.0, "shape": [256, 256], "surface_id": "img"})
    truth = np.array(CRATERS, float) * 2.0  # 2 m pixels
    mark_of, _ = match.assign_marks(truth[:, :2], truth[:, 2], c[["x_m", "y_m"]], c.diameter_m, (512.0, 512.0))
    found = mark_of >= 0
    assert found.sum() >= 8  # at least 8 of 9
    ratio = c.diameter_m.to_numpy()[mark_of[found]] / truth[found, 2]
    assert np.all(np.abs(np.log(ratio)) < np.log(1.15))  # diameters within 15 %
    assert len(c) - found.sum() <= 1  # at most one false positive
    assert set(c.counter) == {"image-counter"} and set(c.surface_id) == {"img"}


def test_image_counter_finds_nothing_on_noise(rng):
    z = rng.normal(0, 0.05, (128, 128))
    assert len(image_counts(z, {"pixel_size_m": 1.0, "shape": [128, 128], "surface_id": "n"})) <= 1


def test_count_package_reads_only_the_dem_and_writes_counts(tmp_path, rng):
    write_dem(tmp_path / "dem.tif", bowl_dem(128, [(64, 64, 24)], rng))
    write_surface_json(tmp_path / "surface.json",
                       {"pixel_size_m": 1.0, "shape": [128, 128], "periodic": True, "surface_id": "pkg"})
    table = count_package(tmp_path)
    back = read_counts(tmp_path / "counts-image-counter.csv")
    assert len(back) == len(table) >= 1
    assert back.diameter_m.iloc[0] == pytest.approx(24, rel=0.15)


def test_reliability_of_true_probabilities_is_calibrated(rng):
    p = rng.random(20000)
    counted = rng.random(20000) < p
    rel = metrics.reliability(p, counted)
    # Binomial noise only: each bin's fraction within 5 sigma of its mean p.
    sigma = np.sqrt(rel.mean_p * (1 - rel.mean_p) / rel.num_total)
    assert np.all(np.abs(rel.fraction - rel.mean_p) < 5 * sigma + 1e-12)
    assert rel.calibration_error < 0.02
    # Brier score of perfect probabilities uniform on [0, 1]: E[p(1-p)] = 1/6.
    assert rel.brier_score == pytest.approx(1 / 6, abs=0.01)
    # A wrong model (always 0.5) is worse.
    assert metrics.brier_score(np.full_like(p, 0.5), counted) > rel.brier_score


def test_completeness_and_false_positive_rate_by_diameter():
    m = pd.DataFrame({
        "diameter_m": [1100.0, 1200.0, 1500.0, np.nan],
        "mark_diameter_m": [1100.0, np.nan, 1500.0, 1600.0],
        "status": ["matched", "missed", "matched", "false_positive"]})
    t = metrics.completeness_by_diameter(m)
    assert t.bin_low_m.tolist() == pytest.approx([1000.0, 1000.0 * 2**0.5])
    assert t.completeness.iloc[0] == 0.5 and t.false_positive_rate.iloc[0] == 0.0
    assert t.completeness.iloc[1] == 1.0 and t.false_positive_rate.iloc[1] == 0.5


@pytest.mark.slow  # an engine run and a count: about 30 s each
@pytest.mark.parametrize("terrain, seed", [("terra-alta", 31), ("mare-nostrum", 34)])
def test_image_counter_on_an_engine_surface_is_precise_and_follows_degradation(tmp_path, terrain, seed):
    """A real Gault sandbox surface (200^2, 1.16 mm/px; seeds apart from the demo's 11-13).

    The counter sees only dem.tif + surface.json; the truth is read here, to score it. Each
    bound comes from outside the counter: a person's diameter scatter (Robbins et al. 2014:
    5-10 %), the Poisson uncertainty of the count, and the paper's p-score as the model of
    which craters are countable (MRF15 Eqs. 15-16).
    """
    from scipy import stats

    from ctem.io import read_dem, read_surface_json
    from ctem.run import run_config
    from ctem.sandbox import sandbox_config

    out = tmp_path / "run"
    run_config(sandbox_config(terrain, 200, seed=seed), out, command="test")
    meta = read_surface_json(out / "surface.json")
    c = image_counts(read_dem(out / "dem.tif"), meta)
    m = match.match_all([match.load_surface(out)], c)
    ok = m[m.status == "matched"]
    assert len(ok) >= 30  # enough matches for the statistics below
    # false marks inflate the count by less than its own Poisson uncertainty sqrt(N)
    assert (m.status == "false_positive").sum() <= np.sqrt(len(c))
    # diameters: no more scattered than a person's (sigma of ln(D_mark/D) at most 10 %; the
    # median of |x| of a normal error is 0.674 sigma) and unbiased to their standard error (3 s.e.)
    ln_ratio = np.log(ok.mark_diameter_m / ok.diameter_m)
    assert np.std(ln_ratio) <= 0.10
    assert np.median(np.abs(ln_ratio)) <= 0.674 * 0.10
    assert abs(np.mean(ln_ratio)) <= 3 * np.std(ln_ratio) / np.sqrt(len(ln_ratio))
    # Completeness follows degradation: among live craters the counter can see (D >= 8 px), the
    # counted ones have higher p-scores than the missed ones (one-sided Mann-Whitney, p < 1e-3).
    px = meta["pixel_size_m"]
    live = m[m.status.isin(["matched", "missed"]) & (m.diameter_m >= 8 * px)]
    counted = live.counted.to_numpy(bool)
    assert counted.sum() >= 10 and (~counted).sum() >= 10
    test = stats.mannwhitneyu(live.p_score[counted], live.p_score[~counted], alternative="greater")
    assert test.pvalue < 1e-3
    assert set(c.diameter_m / px >= 8.0) == {True}  # nothing below min_diameter_px


def test_image_counter_rejects_bad_options(rng):
    from ctem.errors import UserError

    z = rng.normal(0, 0.05, (64, 64))
    meta = {"pixel_size_m": 1.0, "shape": [64, 64], "surface_id": "n"}
    for kw in ({"min_diameter_px": 2.0}, {"min_relief": 1.5}, {"min_sectors": 17}, {"min_contrast": -1.0}):
        with pytest.raises(UserError, match=next(iter(kw))):
            image_counts(z, meta, **kw)


def test_filter_scale_is_the_template_peak_and_the_counter_sizes_the_template(rng):
    # The filter peaks at 0.895 D on the fresh v1.1 form (computed; between 0.85 and 0.95).
    from calibration.synthetic import filter_scale_per_diameter, template_crater

    f = filter_scale_per_diameter()
    assert 0.85 < f < 0.95
    # A lone fresh 30 px template crater off the pixel grid, at a border: sized within 5 %.
    z = template_crater(128, 30.0, centre=(0.4, 77.3)) + rng.normal(0, 0.05, (128, 128))
    c = image_counts(z, {"pixel_size_m": 1.0, "shape": [128, 128], "surface_id": "t"})
    assert len(c) == 1
    assert c.diameter_m.iloc[0] == pytest.approx(30.0, rel=0.05)
    off = match.periodic_offset_m(c.x_m.iloc[0], c.y_m.iloc[0], 77.3, 0.4, (128.0, 128.0))
    assert float(off) < 1.5
