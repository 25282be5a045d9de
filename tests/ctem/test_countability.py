"""The countability curves (paper Eqs. 15-16) and the parameter file."""

import dataclasses

import numpy as np
import pytest

from ctem.countability import (PAPER, CountabilityParams, is_countable, load_countability, p_depth,
                               p_score, p_shape, write_countability)
from ctem.errors import UserError


def test_paper_curves_breakpoints_are_continuous_to_rounding():
    # Eq. 15: the quadratic reaches 0 and 1 at the printed breakpoints 0.082 and 0.92.
    c0, c1, c2 = PAPER.depth_coefficients
    assert c0 + c1 * 0.082 + c2 * 0.082**2 == pytest.approx(0.0, abs=2e-3)
    # The printed (rounded) coefficients give 1.009 at 0.92; the unrounded ones of the
    # original code reach 1 at 0.9159 (ctem-as-coded 2.8), so the jump is rounding only.
    assert c0 + c1 * 0.92 + c2 * 0.92**2 == pytest.approx(1.0, abs=1e-2)
    # Eq. 16: the line reaches 1 at -0.93 and 0 at -0.073 (not the printed -1.5 and 0.05).
    s0, s1 = PAPER.shape_coefficients
    assert s0 + s1 * -0.93 == pytest.approx(1.0, abs=2e-3)
    assert s0 + s1 * -0.073 == pytest.approx(0.0, abs=1e-3)


def test_limits_and_monotonicity():
    r = np.linspace(-0.5, 1.5, 401)
    pd_ = p_depth(r)
    assert (np.diff(pd_) >= 0).all() and pd_.min() == 0.0 and pd_.max() == 1.0
    s = np.linspace(-3, 1, 401)
    ps = p_shape(s)
    assert (np.diff(ps) <= 0).all() and ps.min() == 0.0 and ps.max() == 1.0
    assert float(p_shape(-np.inf)) == 1.0
    assert np.isnan(p_depth(np.nan)) and np.isnan(p_score(np.nan, -1.0))


def test_p_d_half_at_0_629_and_p_sigma_half_at_sigma_over_d_0_315():
    # ctem-as-coded 2.8: p_d = 0.5 at R_d ~ 0.629; p_sigma = 0.5 at sigma/d ~ 0.315.
    assert float(p_depth(0.629)) == pytest.approx(0.5, abs=2e-3)
    assert float(p_shape(np.log10(0.315))) == pytest.approx(0.5, abs=2e-3)


def test_score_is_the_minimum_and_threshold_applies():
    assert float(p_score(1.0, -0.5)) == pytest.approx(float(p_shape(-0.5)))
    assert float(p_score(0.5, -2.0)) == pytest.approx(float(p_depth(0.5)))
    assert bool(is_countable(1.0, -2.0)) and not bool(is_countable(0.3, -2.0))


def test_file_round_trip(tmp_path):
    params = CountabilityParams(depth_coefficients=(0.0, 0.5, 0.6), depth_zero_below=0.0,
                                depth_one_above=0.9, shape_coefficients=(-0.2, -1.0),
                                shape_one_below=-1.2, shape_zero_above=-0.2, threshold=0.4)
    path = tmp_path / "countability.toml"
    write_countability(path, params)
    back = load_countability(path)
    assert dataclasses.replace(back, source=params.source) == params  # every parameter; source names the file


def test_partial_file_keeps_paper_values(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text("[score]\nthreshold = 0.3\n")
    got = load_countability(path)
    assert got.threshold == 0.3 and got.depth_coefficients == PAPER.depth_coefficients


@pytest.mark.parametrize("text, match", [
    ("[scor]\nthreshold = 0.3\n", r"unknown section \[scor\] \(did you mean 'score'\?\)"),
    ("[score]\nthreshhold = 0.3\n", "unknown key score.threshhold"),
    ("[score]\nthreshold = 1.5\n", r"score.threshold: must be in \(0, 1\]"),
    ("[depth_ratio]\ncoefficients = [1, 2]\n", "depth_ratio.coefficients: must have 3 numbers"),
    ("[depth_ratio]\nzero_below = 0.95\n", "depth_ratio.zero_below: must be < one_above"),
])
def test_bad_files(tmp_path, text, match):
    path = tmp_path / "c.toml"
    path.write_text(text)
    with pytest.raises(UserError, match=match):
        load_countability(path)
