"""Matching marks to craters: both tolerances at their edges, the periodic border,
competition for one crater, optimality against greedy, erased craters, bad input."""

import math

import numpy as np
import pandas as pd
import pytest

from calibration import match
from calibration.pipeline import read_counts_files
from ctem.catalog import MATCHES_COLUMNS
from ctem.errors import UserError
from ctem.io import write_counts
from ctem.io import SurfaceMeta

SIDE = (100.0, 100.0)


def _surface(craters, erased=None, n=100, px=1.0):
    craters = np.asarray(craters, float).reshape(-1, 3)
    k = len(craters)
    truth = pd.DataFrame({
        "crater_id": np.arange(1, k + 1), "x_m": craters[:, 0], "y_m": craters[:, 1],
        "diameter_m": craters[:, 2], "r_d": np.linspace(0.2, 0.9, k), "r_sigma": -1.0,
        "p_score": 0.5, "erased": np.zeros(k, bool) if erased is None else np.asarray(erased, bool)})
    return match.Surface(truth=truth, meta=SurfaceMeta(surface_id="s", pixel_size_m=px, shape=(n, n)))


def _counts(marks, counter="a", surface_id="s"):
    marks = np.asarray(marks, float).reshape(-1, 3)
    return pd.DataFrame({"mark_id": np.arange(1, len(marks) + 1), "surface_id": surface_id,
                         "x_m": marks[:, 0], "y_m": marks[:, 1], "diameter_m": marks[:, 2],
                         "counter": counter, "created_utc": "2015-01-01T00:00:00Z"})


def _status(m):
    return m.sort_values(["crater_id", "mark_id"], na_position="last")["status"].tolist()


@pytest.mark.parametrize("offset_fraction, matched", [(0.3, True), (0.2999, True), (0.3001, False)])
def test_position_tolerance_edge_is_inclusive(offset_fraction, matched):
    m = match.match_surface(_surface([[50, 50, 10]]), _counts([[50 + 10 * offset_fraction, 50, 10]]))
    crater = m[m.crater_id.notna()].iloc[0]
    assert bool(crater.counted) is matched
    assert (m.status == "false_positive").sum() == (0 if matched else 1)
    if matched:
        assert crater.offset_m == pytest.approx(10 * offset_fraction)


@pytest.mark.parametrize("ratio, matched", [(math.sqrt(2), True), (1 / math.sqrt(2), True),
                                            (1.001 * math.sqrt(2), False), (0.999 / math.sqrt(2), False)])
def test_diameter_factor_edges_both_ways(ratio, matched):
    m = match.match_surface(_surface([[50, 50, 10]]), _counts([[50, 50, 10 * ratio]]))
    assert bool(m[m.crater_id.notna()].iloc[0].counted) is matched


def test_configurable_tolerances():
    s, c = _surface([[50, 50, 10]]), _counts([[54, 50, 17]])
    assert not match.match_surface(s, c).counted.any()
    assert match.match_surface(s, c, position_tolerance=0.5, diameter_factor=2.0).counted.any()


@pytest.mark.parametrize("crater, mark", [
    ((0.5, 50), (99.5, 50)), ((99.7, 50), (0.2, 50)),      # left and right borders
    ((50, 0.3), (50, 99.6)), ((50, 99.9), (50, 0.4)),      # top and bottom borders
    ((0.2, 0.2), (99.6, 99.7)),                            # a corner
])
def test_matches_across_the_periodic_border(crater, mark):
    m = match.match_surface(_surface([[*crater, 6.0]]), _counts([[*mark, 6.0]]))
    row = m[m.crater_id.notna()].iloc[0]
    assert row.counted
    expected = math.hypot((crater[0] - mark[0] + 50) % 100 - 50, (crater[1] - mark[1] + 50) % 100 - 50)
    assert row.offset_m == pytest.approx(expected)


def test_two_marks_competing_for_one_crater_the_closer_wins():
    m = match.match_surface(_surface([[50, 50, 10]]), _counts([[52, 50, 10], [50.5, 50, 10]]))
    crater = m[m.crater_id.notna()].iloc[0]
    assert crater.mark_id == 2 and crater.offset_m == pytest.approx(0.5)
    fp = m[m.status == "false_positive"]
    assert fp.mark_id.tolist() == [1]


def test_one_mark_between_two_craters_goes_to_the_closer():
    m = match.match_surface(_surface([[48, 50, 10], [53.5, 50, 10]]), _counts([[50, 50, 10]]))
    crater_rows = m[m.crater_id.notna()].set_index("crater_id")
    assert crater_rows.loc[1, "counted"] and not crater_rows.loc[2, "counted"]
    assert (m.status == "false_positive").sum() == 0


def test_assignment_is_optimal_not_greedy():
    # Mark 1 is closest to crater A but is also acceptable for crater B; mark 2 fits only A.
    # Greedy (closest first) pairs 1-A and leaves 2 unmatched; the optimum pairs 1-B and 2-A.
    s = _surface([[50, 50, 10], [53, 50, 10]])
    m = match.match_surface(s, _counts([[51, 50, 10], [47.5, 50, 10]]))
    rows = m[m.crater_id.notna()].set_index("crater_id")
    assert rows.counted.all()
    assert rows.loc[1, "mark_id"] == 2 and rows.loc[2, "mark_id"] == 1
    assert (m.status == "false_positive").sum() == 0


def test_marks_on_erased_craters_are_reported_apart_and_live_craters_preferred():
    s = _surface([[50, 50, 10], [20, 20, 10], [20.5, 20, 10]], erased=[True, False, True])
    m = match.match_surface(s, _counts([[50, 50, 10], [20.6, 20, 10]]))
    rows = m[m.crater_id.notna()].set_index("crater_id")
    assert rows.loc[1, "status"] == "erased_match" and not rows.loc[1, "counted"]
    # Mark 2 is nearer the erased crater 3 but goes to the live crater 2.
    assert rows.loc[2, "status"] == "matched" and rows.loc[2, "mark_id"] == 2
    assert rows.loc[3, "status"] == "erased"
    assert (m.status == "false_positive").sum() == 0
    table = match.summary_table(m, [s]).iloc[0]
    assert table.num_erased_matches == 1 and table.num_false_positives == 0 and table.num_counted == 1


def test_matches_table_has_the_contract_columns_in_order():
    m = match.match_surface(_surface([[50, 50, 10]]), _counts([[50, 50, 10], [10, 10, 5]]))
    assert tuple(m.columns[: len(MATCHES_COLUMNS)]) == MATCHES_COLUMNS
    assert len(m) == 2  # one crater row, one false positive row
    assert m[m.status == "false_positive"].crater_id.isna().all()


def test_random_marks_of_true_craters_all_match(rng):
    # 300 craters with 5 % errors: every mark is matched to its own crater (the errors are
    # 4 sigma inside both tolerances), so completeness is 1 and there are no false positives.
    n = 300
    xy = rng.uniform(0, 100, (n, 2))
    d = rng.uniform(0.5, 1.5, n)
    s = _surface(np.column_stack([xy, d]))
    marks = np.column_stack([(xy + 0.05 * d[:, None] * rng.normal(size=(n, 2))) % 100,
                             d * np.exp(0.05 * rng.normal(size=n))])
    m = match.match_surface(s, _counts(marks))
    rows = m[m.crater_id.notna()]
    assert rows.counted.all()
    assert (rows.crater_id.to_numpy() == rows.mark_id.to_numpy()).mean() > 0.97


def test_several_counters_and_surfaces_and_agreement(rng):
    s1 = _surface([[20, 20, 8], [60, 60, 8], [80, 20, 8]])
    s2 = match.Surface(truth=s1.truth.copy(), meta=SurfaceMeta(surface_id="t", pixel_size_m=1.0, shape=(100, 100)))
    counts = pd.concat([
        _counts([[20, 20, 8], [60, 60, 8]], counter="a"),
        _counts([[20, 20, 8], [60, 60, 8]], counter="b"),
        _counts([[80, 20, 8], [5, 5, 8]], counter="a", surface_id="t")], ignore_index=True)
    m = match.match_all([s1, s2], counts)
    table = match.summary_table(m, [s1, s2]).set_index(["surface_id", "counter"])
    assert table.loc[("s", "a"), "num_counted"] == 2 and table.loc[("t", "a"), "num_false_positives"] == 1
    agree = match.counter_agreement(m, [s1, s2]).iloc[0]
    assert agree.num_both == 2 and agree.jaccard == 1.0 and agree.cohen_kappa == pytest.approx(1.0)
    assert agree.median_position_offset == 0.0


def test_counts_of_an_unknown_surface_are_an_error():
    with pytest.raises(UserError, match="surface_id other.*matches no run given"):
        match.match_all([_surface([[50, 50, 10]])], _counts([[50, 50, 10]], surface_id="other"))


def test_kilometres_by_mistake_are_an_error():
    # 10 m craters given as 0.01 (km) on a 1 m-pixel grid: every diameter below one pixel.
    with pytest.raises(UserError, match="diameter_m.*below one pixel.*km"):
        match.match_surface(_surface([[50, 50, 10]]), _counts([[0.05, 0.05, 0.01], [0.02, 0.03, 0.012]]))
    with pytest.raises(UserError, match="x_m must lie within"):
        match.match_surface(_surface([[50, 50, 10]]), _counts([[5000, 50, 10]]))
    with pytest.raises(UserError, match="domain side"):
        match.match_surface(_surface([[50, 50, 10]]), _counts([[50, 50, 500]]))


def test_bad_counts_files_are_errors(tmp_path):
    good = _counts([[50, 50, 10]])
    path = tmp_path / "c.csv"
    good.drop(columns=["diameter_m"]).to_csv(path, index=False)
    with pytest.raises(UserError, match="lacks column.*diameter_m"):
        read_counts_files([path])
    bad = good.copy()
    bad.loc[0, "x_m"] = np.nan
    bad.to_csv(path, index=False)
    with pytest.raises(UserError, match="x_m.*NaN"):
        read_counts_files([path])
    write_counts(path, good)
    with pytest.raises(UserError, match="repeat"):
        read_counts_files([path, path])
    with pytest.raises(UserError, match="position_tolerance"):
        match.check_tolerances(0.0, 1.4)
    with pytest.raises(UserError, match="diameter_factor"):
        match.check_tolerances(0.3, 1.0)
