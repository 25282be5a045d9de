"""ctem study (the lunar highlands study, MRF15 Sec. 3): resume after a kill, the capped and
stopped impact sequences, the fast path against the terrain runs, the binomial error."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from ctem.io import read_truth
from ctem.study import configs, driver, fastpath, sequence, stats

GRID = 32  # the paper's area on 32^2 px: seconds per run


def _results_without_cost(path):
    res = json.loads(Path(path).read_text())
    res.pop("cost")
    return res


def test_killed_study_resumes_to_the_uninterrupted_result(tmp_path):
    """SIGKILL a `ctem study` while it works, rerun the same command: the same results.json as a
    study that was never interrupted (wall times apart), and no finished run is redone."""
    levels, runs = [4e-7, 8e-7], 2
    whole = tmp_path / "whole"
    driver.run_study("regional", levels, runs, whole, grid_size=GRID, processes=False, workers=1, progress=False)
    killed = tmp_path / "killed"
    cmd = [sys.executable, "-m", "ctem.cli", "study", "regional", "--levels", ",".join(map(str, levels)), "--runs", str(runs),
           "--out", str(killed), "--grid", str(GRID), "--workers", "1", "--threads", "--no-progress"]
    proc = subprocess.Popen(cmd, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 120
    try:
        while not list(killed.glob("level_*/run_*.json")) and time.monotonic() < deadline:
            time.sleep(0.05)
            assert proc.poll() is None, "the study ended before it could be killed"
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    done = {p: p.stat().st_mtime_ns for p in killed.glob("level_*/run_*.json")}
    assert 1 <= len(done) < len(levels) * runs
    assert not (killed / driver.RESULTS_JSON).exists()
    driver.run_study("regional", levels, runs, killed, grid_size=GRID, processes=False, workers=1, progress=False)
    assert {p: p.stat().st_mtime_ns for p in done} == done  # finished runs were read, not redone
    assert _results_without_cost(killed / driver.RESULTS_JSON) == _results_without_cost(whole / driver.RESULTS_JSON)
    res = _results_without_cost(whole / driver.RESULTS_JSON)
    assert res["complete"] and len(res["levels"]) == 2
    assert all(lv["runs"] == runs for lv in res["levels"].values())


def test_regional_runs_form_no_crater_above_the_cap(tmp_path):
    """At a level where the draws hold craters above 628 km, none is formed (MRF15 Sec. 3.1): the
    engine's [impactors] max_crater_diameter_m, whose count in run.json is the replay's."""
    res = driver.run_study("regional", [6e-6], 1, tmp_path, grid_size=GRID, processes=False, workers=1,
                           progress=False, seed=3)
    row = json.loads(next(tmp_path.glob("level_*/run_0000.json")).read_text())
    run_dir = next(tmp_path.glob("level_*/run_0000"))
    truth = read_truth(run_dir)
    cfg = configs.study_config(configs.study_kind("regional"), 6e-6, inputs=configs.write_inputs(tmp_path / "in2"),
                               grid_size=GRID, seed=3)
    assert cfg.impactors.max_crater_diameter_m == configs.REGIONAL_MAX_CRATER_M and cfg.run.stop_count is None
    rp = sequence.replay(cfg, 6e-6, megabasin_m=configs.MEGABASIN_DIAMETER_M)
    assert row["num_capped"] == rp["num_capped"] >= 1
    assert json.loads((run_dir / "run.json").read_text())["num_over_max_crater"] == row["num_capped"]
    assert truth["diameter_m"].max() <= configs.REGIONAL_MAX_CRATER_M
    assert res["levels"]["6.000e-06"]["n_90_128"]["values"] == [row["n_90_128"]]


def test_global_runs_stop_at_the_second_megabasin_and_match_the_fast_path(tmp_path):
    """Terrain runs form exactly the megabasins their replayed draws hold and stop after the
    second; the fraction with at most one agrees with the terrain-free fast path."""
    level = 5e-6
    res = driver.run_study("global", [level], 3, tmp_path, grid_size=GRID, processes=False, workers=1,
                           progress=False)
    stopped = 0
    for p in sorted(tmp_path.glob("level_*/run_*.json")):
        row = json.loads(p.read_text())
        assert row["num_megabasins_terrain"] == row["num_megabasins_formed"] == min(row["num_megabasins_drawn"], 2)
        rule = json.loads((p.with_suffix("") / "run.json").read_text())["stop_rule"]  # the engine's stop rule
        assert [c["position"] for c in rule["craters"]] == [m["position"] for m in row["megabasins"][:2]]
        for c, m in zip(rule["craters"], row["megabasins"]):
            assert c["npf_per_m2"] * 1e6 == pytest.approx(m["npf_per_km2"], rel=1e-12)
        if row["stopped_at"] is not None:
            stopped += 1
            assert rule["stopped"] and rule["stopped_at_position"] == row["stopped_at"] == row["megabasins"][1]["position"]
            assert row["num_impacts"] == rule["num_impacts_planned"] > json.loads(
                (p.with_suffix("") / "run.json").read_text())["num_impacts"] == row["stopped_at"] + 1
            truth = read_truth(p.with_suffix("")).sort_values("formed_index")
            last = row["megabasins"][1]
            assert truth["diameter_m"].iloc[-1] == pytest.approx(last["diameter_m"], rel=1e-8)
            assert truth["impactor_diameter_m"].iloc[-1] == pytest.approx(last["impactor_diameter_m"], rel=1e-8)
    assert res["levels"]["5.000e-06"]["basin_constraint"]["terrain_matches_draws"] == 3
    assert stopped >= 1  # the stop rule was exercised
    # the replay is the terrain run's sequence (checked above), so many seeds of it stand for
    # many terrain runs; the fast path draws the same distribution from its own streams (at a
    # lower level, whose runs have fewer impacts to draw)
    level = 2e-6
    kind = configs.study_kind("global")
    inputs = configs.write_inputs(tmp_path / "inputs2")
    n_seeds = 80
    ok = 0
    for s in range(n_seeds):
        cfg = configs.study_config(kind, level, inputs=inputs, grid_size=GRID, seed=1000 + s)
        rp = sequence.replay(cfg, level, megabasin_m=configs.MEGABASIN_DIAMETER_M)
        ok += len(rp["megabasins"]) <= 1
    fp = fastpath.basin_statistics([level], 10000, kind_name="global", area_m2=kind.area_m2, allowed=1,
                                   megabasin_m=configs.MEGABASIN_DIAMETER_M)["levels"][0]
    p_terrain = ok / n_seeds
    sigma = np.hypot(np.sqrt(fp["fraction"] * (1 - fp["fraction"]) / n_seeds), fp["stderr"])
    assert 0.05 < fp["fraction"] < 0.95  # a level where the test can fail either way
    assert abs(p_terrain - fp["fraction"]) < 4 * sigma


def test_fast_path_gamma_law_of_the_megabasin_npf():
    """Megabasins are a thinned Poisson process in N_pf: the second comes at twice the mean
    N_pf of the first, and P(at most one by L) = exp(-L/m1) (1 + L/m1) (within 4 sigma)."""
    kind = configs.study_kind("global")
    rng = np.random.default_rng(5)
    n = 10000
    t = fastpath.megabasin_npf(n, kind_name="global", area_m2=kind.area_m2, rng=rng,
                               megabasin_m=configs.MEGABASIN_DIAMETER_M)
    m1, m2 = t["first_npf"].mean(), t["second_npf"].mean()
    # sd of the mean of Exp: m1/sqrt(n); of Gamma(2): m2/sqrt(2n)
    assert m2 / m1 == pytest.approx(2.0, abs=4 * 2.0 * np.sqrt(1.0 / n + 0.5 / n))
    fp = fastpath.basin_statistics([m1], n, kind_name="global", area_m2=kind.area_m2, allowed=1,
                                   megabasin_m=configs.MEGABASIN_DIAMETER_M, seed=9)["levels"][0]
    expected = 2.0 * np.exp(-1.0)  # P(N <= 1) for a Poisson mean of 1
    assert abs(fp["fraction"] - expected) < 4 * fp["stderr"] + 4 * expected / np.sqrt(n)


def test_binomial_fraction_error_and_interval():
    """sqrt(p(1-p)/n): the paper's 55.6 +- 2.4 % is 238 of 428 runs; 0.8 +- 0.28 % is 8 of 1000
    (8/1000 = 0.8 %, sqrt(0.008 * 0.992 / 1000) = 0.28 %); at k = 0 the Wilson upper bound is
    z^2 / (n + z^2)."""
    r = stats.binomial_fraction(238, 428)
    assert (round(100 * r["fraction"], 1), round(100 * r["stderr"], 1)) == (55.6, 2.4)
    r = stats.binomial_fraction(8, 1000)
    assert (round(100 * r["fraction"], 1), round(100 * r["stderr"], 2)) == (0.8, 0.28)
    r = stats.binomial_fraction(0, 10)
    assert r["stderr"] == 0.0 and r["wilson_low"] == 0.0
    assert r["wilson_high"] == pytest.approx(stats.Z95**2 / (10 + stats.Z95**2), rel=1e-12)
    with pytest.raises(Exception, match="k, n"):
        stats.binomial_fraction(3, 2)


def test_count_in_the_regional_bin_matches_the_highlands_catalog():
    """The shipped highlands catalog has 198 craters in 90.5-128 km (MRF15 Sec. 3.1)."""
    from ctem import datasets

    assert stats.count_in_bin(datasets.highlands_diameters()["diameter_m"]) == stats.REGIONAL_OBSERVED == 198


def test_a_study_keeps_its_basin_variant_and_its_runs_use_it(tmp_path):
    """`ctem study --basin-variant as-coded` writes [impactors] basin_variant into every run's config;
    the folder refuses a rerun with another variant (one line naming it)."""
    specs = driver.prepare_study("global", [5e-6], 2, tmp_path, grid_size=GRID, seed=1, basin_variant="as-coded")
    assert all('basin_variant = "as-coded"' in s["config_text"] for s in specs)
    with pytest.raises(Exception, match=r"^basin_variant: .* holds a study with basin_variant = 'as-coded', not None"):
        driver.prepare_study("global", [5e-6], 2, tmp_path, grid_size=GRID, seed=1)
    plain = driver.prepare_study("global", [5e-6], 1, tmp_path / "plain", grid_size=GRID, seed=1)
    assert "basin_variant" not in plain[0]["config_text"]  # the engine's default, as before the key
    assert 'stop_crater_count = 2' in plain[0]["config_text"]
