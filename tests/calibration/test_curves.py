"""Fitting p_d and p_sigma: planted-truth recovery through match and fit, bootstrap
intervals, thresholds, the paper's marginal method, determinism, bad input, and that
fitted parameters change which craters are countable."""

import numpy as np
import pytest

from calibration import curves, match
from calibration.synthetic import oracle_counts
from ctem.countability import PAPER, is_countable, load_countability, p_depth, p_shape, write_countability
from ctem.errors import UserError
from tests.calibration.planted import curves as planted_curves
from tests.calibration.planted import truth_table
from ctem.io import SurfaceMeta

#: Planted curve sets: the paper's Eqs. 15-16 and two others, stricter and more lenient.
PLANTED = {
    "paper": PAPER,
    "strict": planted_curves((0.2, 0.8, 0.3), (-1.2, -0.3)),
    "lenient": planted_curves((0.0, 0.7, -0.5), (-0.8, 0.1)),
}
TOLERANCE = 0.05  # the issue's: recovered curves within 0.05 everywhere on the sampled ranges


def _planted_fit_inputs(params, seed, num=5000):
    """Oracle-count a planted truth, match it, and return the fit inputs."""
    rng = np.random.default_rng(seed)
    truth = truth_table(num, rng)
    meta = {"pixel_size_m": 1.0, "shape": [1000, 1000], "surface_id": "s"}
    counts = oracle_counts(truth, meta, params, rng=rng)
    surface = match.Surface(truth=truth, meta=SurfaceMeta(surface_id="s", pixel_size_m=1.0, shape=(1000, 1000)))
    m = match.match_all([surface], counts)
    return curves.fit_inputs(m)


def _inside(values, low, high):
    return (values >= low - 1e-9) & (values <= high + 1e-9)


@pytest.mark.parametrize("name", list(PLANTED))
@pytest.mark.parametrize("method, num_bootstrap", [("binned", 30), ("mle", 20)])
def test_fit_recovers_planted_curves_within_tolerance(name, method, num_bootstrap):
    planted = PLANTED[name]
    r_d, r_sigma, counted, ignored = _planted_fit_inputs(planted, seed=11)
    assert counted.sum() >= 500  # the issue: 500 or more counted craters
    fit = curves.fit_countability(r_d, r_sigma, counted, rng=np.random.default_rng(2), method=method,
                                  num_bootstrap=num_bootstrap)
    err_d, err_s = curves.curve_error(fit.params, planted, fit.r_d_range, fit.r_sigma_range)
    assert err_d <= TOLERANCE and err_s <= TOLERANCE, (err_d, err_s)
    # The sampled ranges are the planted ones.
    assert fit.r_d_range[0] < 0.01 and fit.r_d_range[1] > 1.09
    assert fit.r_sigma_range[0] < -1.99 and fit.r_sigma_range[1] > 0.29
    # The recovered curves lie inside their bootstrap bands (to 0.01, the percentile
    # band of a few resamples is ragged at the kinks), and every coefficient inside its interval.
    assert _inside(p_depth(fit.band_r_d, fit.params), fit.band_depth_low - 0.01, fit.band_depth_high + 0.01).all()
    assert _inside(p_shape(fit.band_r_sigma, fit.params), fit.band_shape_low - 0.01,
                   fit.band_shape_high + 0.01).all()
    values = {"depth_c0": fit.params.depth_coefficients[0], "depth_zero_below": fit.params.depth_zero_below,
              "shape_c1": fit.params.shape_coefficients[1], "shape_zero_above": fit.params.shape_zero_above}
    for key, value in values.items():
        lo, hi = fit.intervals[key]
        assert lo - 1e-9 <= value <= hi + 1e-9, key
    if method != "binned":
        return  # the warm-started MLE bootstrap is narrower (see docs/calibration.md)
    # The bootstrap's error estimate is honest: the planted curves lie within the 95 %
    # band widened by its own width (about +-3 standard errors) plus 0.01, everywhere.
    for x, truth_p, lo, hi in ((fit.band_r_d, p_depth(fit.band_r_d, planted), fit.band_depth_low,
                                fit.band_depth_high),
                               (fit.band_r_sigma, p_shape(fit.band_r_sigma, planted), fit.band_shape_low,
                                fit.band_shape_high)):
        width = hi - lo
        assert _inside(truth_p, lo - width - 0.01, hi + width + 0.01).all()


def test_marginal_method_recovers_each_curve_when_the_other_is_not_limiting(rng):
    # The paper's 1-D fits are exact when the other curve is 1: plant p_d with every
    # R_sigma below p_sigma's one_below, and p_sigma with every R_d above p_d's one_above.
    truth = truth_table(3000, rng, r_sigma_range=(-2.0, -1.0))
    depth_only = curves.fit_depth_binned(curves.binned_fraction(
        truth.r_d, rng.random(3000) < p_depth(truth.r_d, PAPER), bin_width=0.1))
    x = np.linspace(0, 1.1, 201)
    assert np.max(np.abs(curves.depth_curve(x, *depth_only) - p_depth(x, PAPER))) <= TOLERANCE
    s = rng.uniform(-2, 0.3, 3000)
    shape_only = curves.fit_shape_binned(curves.binned_fraction(s, rng.random(3000) < p_shape(s, PAPER),
                                                                bin_width=0.25))
    y = np.linspace(-2, 0.3, 201)
    assert np.max(np.abs(curves.shape_curve(y, *shape_only) - p_shape(y, PAPER))) <= TOLERANCE


def test_marginal_method_is_biased_when_both_curves_limit():
    # With independent R_d and R_sigma the fraction counted in an R_d bin is the mean of
    # min(p_d, p_sigma), well below p_d: the joint fits are needed (documented deviation).
    r_d, r_sigma, counted, _ = _planted_fit_inputs(PAPER, seed=5, num=3000)
    fit = curves.fit_countability(r_d, r_sigma, counted, rng=np.random.default_rng(0), method="marginal",
                                  num_bootstrap=0)
    err_d, _ = curves.curve_error(fit.params, PAPER, fit.r_d_range, fit.r_sigma_range)
    assert err_d > 0.2
    assert fit.estimates["mle"].log_likelihood > fit.estimates["marginal"].log_likelihood


def test_binned_fraction_counts_and_standard_errors():
    b = curves.binned_fraction([0.01, 0.02, 0.03, 0.04, 0.25], [True, True, False, False, True], bin_width=0.1)
    assert b.num_total.tolist() == [4, 0, 1] and b.num_counted.tolist() == [2, 0, 1]
    assert b.fraction[0] == 0.5 and b.stderr[0] == pytest.approx(0.25)
    assert np.isnan(b.fraction[1])
    assert b.edges.tolist() == pytest.approx([0.0, 0.1, 0.2, 0.3])


def test_parametrisation_reaches_zero_and_one_at_the_breakpoints_and_matches_the_paper():
    for z, o, k in [(0.082, 0.92, 0.7), (0.2, 0.8, -0.9), (-0.1, 1.3, 1.0)]:
        c0, c1, c2 = curves.depth_coefficients(z, o, k)
        assert c0 + c1 * z + c2 * z * z == pytest.approx(0.0, abs=1e-12)
        assert c0 + c1 * o + c2 * o * o == pytest.approx(1.0, abs=1e-12)
        x = np.linspace(z, o, 50)
        assert (np.diff(curves.depth_curve(x, z, o, k)) >= -1e-12).all()  # monotone
    # Eq. 15's coefficients are this family with k ~ 0.70, to the paper's rounding.
    c = curves.depth_coefficients(0.082, 0.92, 0.697)
    assert c[2] == pytest.approx(0.993, abs=0.01) and c[1] == pytest.approx(0.209, abs=0.015)
    s0, s1 = curves.shape_coefficients(-0.93, -0.073)
    assert s0 == pytest.approx(-0.0856, abs=1e-3) and s1 == pytest.approx(-1.167, abs=1e-3)


def test_threshold_for_total_reproduces_the_counted_number(rng):
    p = rng.random(500)
    counted = rng.random(500) < p
    t = curves.threshold_for_total(p, counted)
    assert (p >= t).sum() == counted.sum()


def test_same_seed_same_fit_bit_for_bit():
    r_d, r_sigma, counted, _ = _planted_fit_inputs(PAPER, seed=3, num=1500)
    a = curves.fit_countability(r_d, r_sigma, counted, rng=np.random.default_rng(9), num_bootstrap=10)
    b = curves.fit_countability(r_d, r_sigma, counted, rng=np.random.default_rng(9), num_bootstrap=10)
    assert a.params == b.params and a.intervals == b.intervals


def test_bad_input_is_refused(rng):
    with pytest.raises(UserError, match="at least 10"):
        curves.fit_countability([0.5] * 5, [-1.0] * 5, [True] * 5, rng=rng)
    with pytest.raises(UserError, match="both counted and uncounted"):
        curves.fit_countability(np.linspace(0, 1, 20), np.full(20, -1.0), np.ones(20, bool), rng=rng)
    with pytest.raises(UserError, match="method: must"):
        curves.fit_countability(np.linspace(0, 1, 20), np.full(20, -1.0), np.arange(20) % 2 == 0, rng=rng,
                                method="greedy")
    with pytest.raises(UserError, match="threshold: must"):
        curves.fit_countability(np.linspace(0, 1, 20), np.full(20, -1.0), np.arange(20) % 2 == 0, rng=rng,
                                threshold=1.5, num_bootstrap=0)


def test_fitted_parameters_change_countability_in_the_expected_direction(tmp_path, rng):
    # Closing the loop: a counter who counts less (the "strict" curves) yields a fitted
    # countability file under which fewer of the same craters are countable, and more
    # with the "lenient" one; the file round-trips through ctem.countability.
    truth = truth_table(2000, rng)
    num_countable = {}
    for name in ("strict", "paper", "lenient"):
        r_d, r_sigma, counted, _ = _planted_fit_inputs(PLANTED[name], seed=21, num=2000)
        fit = curves.fit_countability(r_d, r_sigma, counted, rng=rng, num_bootstrap=0)
        path = tmp_path / f"{name}.toml"
        write_countability(path, fit.params)
        loaded = load_countability(path)
        assert loaded.depth_coefficients == pytest.approx(fit.params.depth_coefficients, rel=1e-12)
        num_countable[name] = int(is_countable(truth.r_d, truth.r_sigma, loaded).sum())
        expected = int(is_countable(truth.r_d, truth.r_sigma, PLANTED[name]).sum())
        assert abs(num_countable[name] - expected) <= 0.05 * len(truth)
    assert num_countable["strict"] < num_countable["paper"] < num_countable["lenient"]


def test_fit_inputs_account_for_every_row():
    import pandas as pd

    m = pd.DataFrame({
        "crater_id": pd.array([1, 2, 3, 4, pd.NA], dtype="Int64"),
        "r_d": [0.5, 0.6, np.nan, 0.4, np.nan], "r_sigma": [-1.0, -1.0, -1.0, -1.0, np.nan],
        "counted": [True, False, False, True, False], "erased": [False, False, False, True, False],
        "in_range": [True, False, True, True, True]})
    r_d, _, counted, ignored = curves.fit_inputs(m)
    assert len(r_d) + sum(ignored.values()) == len(m)
    assert ignored == {"false_positive": 1, "erased": 1, "below_smallest_counted": 1, "unmeasured": 1}
