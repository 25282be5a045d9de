"""The synthetic counters (oracle and image) and the calibration metrics."""

import numpy as np
import pandas as pd
import pytest

from calibration import match, metrics
from calibration.synthetic import count_package, image_counts, oracle_counts
from ctem.countability import PAPER, p_score
from ctem.io import read_counts, write_dem, write_surface_json
from tests.calibration.planted import truth_table

META = {"pixel_size_m": 1.0, "shape": [1000, 1000], "surface_id": "s"}


def test_oracle_counts_with_the_planted_probability_and_robbins_errors(rng):
    truth = truth_table(4000, rng)
    truth.loc[:199, "erased"] = True
    c = oracle_counts(truth, META, PAPER, rng=rng, false_positive_fraction=0.0)
    m = match.match_all([match.Surface(surface_id="s", truth=truth, pixel_size_m=1.0, shape=(1000, 1000))], c)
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
    m = match.match_all([match.Surface(surface_id="s", truth=truth, pixel_size_m=1.0, shape=(1000, 1000))], a)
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
