"""Config keys on the impact sequence (issue 16): ``[impactors] max_crater_diameter_m``,
``basin_variant`` and ``velocity_median_m_s``, and the stop rule ``[run]
stop_crater_diameter_m`` / ``stop_crater_count``. Each is checked against the run without it:
the same draws, with only what the key says changed."""

import copy
import json

import numpy as np
import pytest

from ctem import production, scaling
from ctem.config import parse_config
from ctem.errors import UserError
from ctem.io import read_truth
from ctem.run import Sampler, run_config, simulate
from ctem.run.impacts import npf_at_index, resolvable, resolve_target

#: 600 vertical impactors of 20-400 m at 18 km/s on 64^2 px of 100 m: craters of 0.3-4 km,
#: eight of them too large for the grid (skipped), in chunks of 128.
BASE = {"surface": {"grid_size": 64, "pixel_size_m": 100.0},
        "impactors": {"population": "power-law", "slope": 2.0, "min_diameter_m": 20.0, "max_diameter_m": 400.0,
                      "num_impacts": 600, "velocity": "fixed", "velocity_m_s": 18000.0, "angle": "vertical"},
        "output": {"rplots": False}, "run": {"seed": 3, "progress": False, "batch_size": 128}}


def _with(section, **keys):
    data = copy.deepcopy(BASE)
    data[section].update(keys)
    return data


def _draws(data):
    """Final diameters of the whole sequence and whether each is resolvable (no terrain)."""
    cfg = parse_config(data)
    sampler, b = Sampler(cfg, resolve_target(cfg)), cfg.run.batch_size
    d = np.concatenate([sampler.chunk(j, min(b, 600 - j * b))["diameter_m"] for j in range((600 + b - 1) // b)])
    return d, resolvable(d, cfg)


@pytest.fixture(scope="module")
def full():
    return simulate(parse_config(BASE))


def test_max_crater_diameter_forms_no_larger_crater_and_counts_them(full, tmp_path):
    d, ok = _draws(BASE)
    cap = 1300.0
    assert 20 < int(np.sum(ok & (d > cap))) < 100  # a cap that removes some of the formed craters
    run_config(parse_config(_with("impactors", max_crater_diameter_m=cap)), tmp_path / "run", progress=False)
    info = json.loads((tmp_path / "run" / "run.json").read_text())
    truth = full.truth.sort_values("formed_index")
    capped = read_truth(tmp_path / "run").sort_values("formed_index")
    assert capped["diameter_m"].max() <= cap
    # the other craters are the same draws, in the same order
    np.testing.assert_allclose(capped["diameter_m"].to_numpy(), truth["diameter_m"][truth["diameter_m"] <= cap],
                               rtol=1e-8)  # truth.csv: 9 significant digits
    assert info["num_over_max_crater"] == int(np.sum(d > cap))
    assert info["num_skipped"] == int(np.sum(~ok & (d <= cap)))
    assert info["num_craters"] + info["num_skipped"] + info["num_over_max_crater"] == 600
    assert full.rules == {}  # no rule, no entry


def test_stop_rule_ends_the_run_after_the_nth_large_crater_and_resumes_to_it(full, tmp_path):
    d, ok = _draws(BASE)
    big = np.flatnonzero(ok & (d > 1300.0))
    n = 13
    assert big.size > n and big[n - 1] > 128  # the stop lies beyond the first chunk
    data = _with("run", stop_crater_diameter_m=1300.0, stop_crater_count=n)
    res = simulate(parse_config(data))
    rule = res.rules["stop_rule"]
    assert res.num_impacts == big[n - 1] + 1
    assert [c["position"] for c in rule["craters"]] == big[:n].tolist()
    assert [c["diameter_m"] for c in rule["craters"]] == d[big[:n]].tolist()
    assert rule["stopped"] and rule["stopped_at_position"] == big[n - 1] and rule["num_impacts_planned"] == 600
    # the craters formed are the first ones of the run without the rule
    t_full = full.truth.sort_values("formed_index")["diameter_m"].to_numpy()
    t_stop = res.truth.sort_values("formed_index")["diameter_m"].to_numpy()
    np.testing.assert_array_equal(t_stop, t_full[: t_stop.size])
    assert t_stop[-1] == d[big[n - 1]] and int(np.sum(t_stop > 1300.0)) == n
    # killed after the third large crater and resumed: the same stop and the same truth
    part = simulate(parse_config(data), out_dir=tmp_path, stop_after=int(big[2]) + 5)
    assert part.rules["stop_rule"]["craters"] == rule["craters"][:3] and not part.rules["stop_rule"]["stopped"]
    again = simulate(parse_config(data), out_dir=tmp_path, resume=True)
    assert again.rules == res.rules
    np.testing.assert_array_equal(again.truth["diameter_m"].to_numpy(), res.truth["diameter_m"].to_numpy())
    # a rule that is never met: the whole run, every large crater listed
    never = simulate(parse_config(_with("run", stop_crater_diameter_m=1300.0, stop_crater_count=big.size + 1)))
    assert never.num_impacts == 600 and not never.rules["stop_rule"]["stopped"]
    assert len(never.rules["stop_rule"]["craters"]) == big.size


def test_stop_rule_records_the_npf_of_each_large_crater():
    """With an npf_per_m2 population, a crater at random index i of N formed at the expected
    N_pf npf (i + 1) / (N + 1)."""
    assert npf_at_index(0, 9, 1e-6) == pytest.approx(1e-7, rel=1e-15)
    assert npf_at_index(8, 9, 1e-6) == pytest.approx(9e-7, rel=1e-15)
    # N(>20 m)/N(>10 km) = 500^2 for this power law: about 600 impacts on (6.4 km)^2
    data = _with("impactors", npf_per_m2=6e-11, max_diameter_m=2e4)
    del data["impactors"]["num_impacts"]
    data["run"].update(stop_crater_diameter_m=1300.0, stop_crater_count=2)
    res = simulate(parse_config(data))
    rule = res.rules["stop_rule"]
    n_total = rule["num_impacts_planned"]
    for c in rule["craters"]:
        assert c["npf_per_m2"] == pytest.approx(6e-11 * (c["position"] + 1) / (n_total + 1), rel=1e-12)
    assert 400 < n_total < 800 and len(rule["craters"]) == 2
    assert rule["stopped_npf_per_m2"] == rule["craters"][-1]["npf_per_m2"]


def test_basin_variant_scales_the_basins_as_scale_impactors_does():
    """Impactors of 20-200 km: below 35 km the crater is the same in both variants; above, each
    basin is scale_impactors' basin of its drawn thermal profile in that variant (as-coded: 1.25^b
    times the printed size, 1.43 for TP1, 1.36 for TP2; scaling.basin_final_diameter_m)."""
    data = {"surface": {"grid_size": 64, "pixel_size_m": 1e5},
            "impactors": {"population": "power-law", "slope": 1.0, "min_diameter_m": 2e4, "max_diameter_m": 2e5,
                          "num_impacts": 400, "velocity": "fixed", "velocity_m_s": 18300.0, "angle": "vertical"}}
    chunks = {}
    for variant in ("paper", "as-coded"):
        cfg = parse_config(_deep_update(data, {"impactors": {"basin_variant": variant}}))
        chunks[variant] = Sampler(cfg, resolve_target(cfg)).chunk(0, 400)
    di = chunks["paper"]["impactor_diameter_m"]
    np.testing.assert_array_equal(di, chunks["as-coded"]["impactor_diameter_m"])
    basin = di > scaling.BASIN_IMPACTOR_DIAMETER_M
    assert 100 < basin.sum() < 400
    target = resolve_target(parse_config(data))
    by = {v: {tp: scaling.scale_impactors(di, 18300.0, 90.0, target, thermal_profile=tp, basin_variant=v)
              ["final_diameter_m"] for tp in ("TP1", "TP2")} for v in chunks}
    d_paper, d_coded = chunks["paper"]["diameter_m"], chunks["as-coded"]["diameter_m"]
    np.testing.assert_array_equal(d_paper[~basin], d_coded[~basin])
    tp1 = np.isclose(d_paper, by["paper"]["TP1"], rtol=1e-12)
    assert np.all(tp1 | np.isclose(d_paper, by["paper"]["TP2"], rtol=1e-12))
    expected = np.where(tp1, by["as-coded"]["TP1"], by["as-coded"]["TP2"])
    np.testing.assert_allclose(d_coded[basin], expected[basin], rtol=1e-12)
    ratio = d_coded[basin] / d_paper[basin]
    assert 1.3 < ratio.min() and ratio.max() < 1.5


def test_velocity_median_shifts_the_speeds_by_a_constant():
    """MRF15 Sec. 3.3's E-belt: the lunar main-belt speeds moved to a median of 21 km/s, shape kept."""
    base = {"surface": {"grid_size": 64, "pixel_size_m": 100.0},
            "impactors": {"population": "power-law", "slope": 2.0, "min_diameter_m": 20.0, "max_diameter_m": 400.0,
                          "num_impacts": 20000, "velocity": "lunar-mba"}}
    v = {}
    for median in (None, 21000.0):
        cfg = parse_config(_deep_update(base, {"impactors": {"velocity_median_m_s": median}} if median else {}))
        v[median] = Sampler(cfg, resolve_target(cfg)).chunk(0, 20000)["impact_velocity_m_s"]
    table = production.VelocityDistribution.from_table()
    shift = 21000.0 - table.median_m_s
    assert 5000 < shift < 6000  # the table's median is 15.4 km/s (its rms 18.3 km/s)
    np.testing.assert_allclose(v[21000.0] - v[None], shift, atol=1e-8)
    # the sample median: within 3 standard errors (1.2533 sigma/sqrt(n) for a median)
    assert abs(np.median(v[21000.0]) - 21000.0) < 3 * 1.2533 * np.std(v[21000.0]) / np.sqrt(20000)


def _deep_update(data, changes):
    out = copy.deepcopy(data)
    for section, keys in changes.items():
        out.setdefault(section, {}).update(keys)
    return out


@pytest.mark.parametrize("section, keys, field", [
    ("impactors", {"max_crater_diameter_m": 0.0}, "impactors.max_crater_diameter_m"),
    ("impactors", {"basin_variant": "printed"}, "impactors.basin_variant"),
    ("impactors", {"velocity_median_m_s": -1.0}, "impactors.velocity_median_m_s"),
    ("impactors", {"velocity_median_m_s": 21000.0}, "impactors.velocity_median_m_s"),  # fixed speed
    ("run", {"stop_crater_diameter_m": -5.0}, "run.stop_crater_diameter_m"),
    ("run", {"stop_crater_count": 0, "stop_crater_diameter_m": 1e3}, "run.stop_crater_count"),
    ("run", {"stop_crater_count": 2}, "run.stop_crater_count"),  # without the diameter
])
def test_the_new_keys_are_range_checked_with_one_line_naming_the_field(section, keys, field):
    with pytest.raises(UserError) as exc:
        parse_config(_with(section, **keys))
    assert str(exc.value).startswith(field) and "\n" not in str(exc.value)


def test_a_median_that_shifts_speeds_below_zero_is_refused():
    data = _with("impactors", velocity="lunar-mba", velocity_median_m_s=100.0)
    with pytest.raises(UserError, match=r"^impactors\.velocity_median_m_s: 100 m/s shifts the speeds below 0"):
        parse_config(data)
