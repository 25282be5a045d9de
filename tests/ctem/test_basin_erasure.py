"""MRF15 Fig. 3 (issue 5): a 930 km basin's ejecta erase nearby craters only with the
blanketing diffusion on, and leave craters beyond the ejecta's reach untouched.

Small version of ``scripts/fig3_basin_erasure.py``: 512^2 px at 16 km/px (8192 km, so
that the corners lie beyond the basin's longest ray, l_max = 3 * 2.3 R^1.006 = 3470 km),
1500 tagged pre-craters of 80-240 km (5-15 px), the D = 930 km basin at the centre with
``soften_factor`` 0 (off), 2.5 (the paper's) and 25 (x10), the same rays each time.
"""

import numpy as np
import pytest

from scripts._load import load_script

GRID, PIXEL_M, NUM_PRE, D_MIN_M, D_MAX_M, SEED = 512, 16e3, 1500, 80e3, 240e3, 5


def _load_script():
    return load_script("fig3_basin_erasure")


@pytest.fixture(scope="module")
def fig3():
    mod = _load_script()
    out = mod.experiment(grid=GRID, pixel_m=PIXEL_M, num_craters=NUM_PRE, d_min_m=D_MIN_M,
                         d_max_m=D_MAX_M, seed=SEED, num_layers=6)
    return mod, out


def _near(out):
    """Pre-craters countable before the basin, centred 1-2 R from it."""
    d = out["dist_r"]
    return (d >= 1.0) & (d < 2.0) & out["before"]["countable"]


def test_near_rim_countable_fraction_ordered_by_diffusion(fig3):
    _, out = fig3
    near = _near(out)
    assert near.sum() >= 20  # enough craters for the comparison to mean something
    kept = {c: int((near & out["after"][c]["countable"]).sum()) for c in ("off", "on", "x10")}
    assert kept["on"] <= kept["off"]
    assert kept["x10"] < kept["off"]
    assert kept["x10"] <= kept["on"]
    # the depth ratio of the same craters falls with the constant (paired, measured ones)
    r_d = {c: out["after"][c]["r_d"] for c in kept}
    both = near & np.isfinite(r_d["off"]) & np.isfinite(r_d["on"]) & np.isfinite(r_d["x10"])
    assert np.mean(r_d["on"][both]) < np.mean(r_d["off"][both])
    assert np.mean(r_d["x10"][both]) < np.mean(r_d["on"][both]) - 0.1


def test_bin_table_counts_consistent(fig3):
    _, out = fig3
    rows = out["rows"]
    assert [r["bin"] for r in rows] == ["1-1.5 R", "1.5-2 R", "2-3 R", "> 3 R"]
    outside = out["dist_r"] >= 1.0
    assert sum(r["num_pre"] for r in rows) == int(outside.sum())
    for r in rows:
        for c in ("off", "on", "x10"):
            assert 0 <= r[f"num_countable_{c}"] <= r["num_countable_before"] <= r["num_pre"]
    # without diffusion, craters beyond the rim-blending zone (1.5 R) stay countable, but
    # for a few marginal ones (p just above 0.5) tilted by a ray's deposit
    for r in rows[1:]:
        assert r["num_countable_off"] >= 0.99 * r["num_countable_before"]
    d, before, off = out["dist_r"], out["before"], out["after"]["off"]
    lost = (d >= 1.5) & before["countable"] & ~off["countable"]
    assert np.all(before["p_score"][lost] < 0.55)


def test_craters_beyond_ejecta_reach_unaffected(fig3):
    """Craters whose footprint (+2 px) got no basin ejecta: identical measures in all cases."""
    from ctem.tags import footprint_radius_m

    _, out = fig3
    pre = out["pre"]
    new_ejecta = np.zeros(pre.shape, dtype=bool)
    for s, _, _ in out["basin"]["cases"].values():
        new_ejecta |= (s.ejecta_thickness_m - pre.ejecta_thickness_m) != 0.0
    far = np.zeros(NUM_PRE, dtype=bool)
    for i, ((x, y), d) in enumerate(zip(out["xy_m"], out["diameter_m"])):
        reach_m = footprint_radius_m(d, PIXEL_M) + 2 * PIXEL_M
        far[i] = not new_ejecta[pre.distance_grid_m(x, y) <= reach_m].any()
    far &= out["before"]["countable"]
    assert far.sum() >= 20
    # all of them lie beyond the continuous blanket (rays only beyond l_c)
    assert np.all(out["dist_r"][far] * out["basin"]["form"].radius_m > out["basin"]["blanket"].continuous_radius_m)
    for key in ("r_d", "r_sigma", "p_score", "countable"):
        ref = out["after"]["off"][key][far]
        for c in ("on", "x10"):
            np.testing.assert_array_equal(out["after"][c][key][far], ref)
    # versus before the basin: only its far rim uplift, added to elevation and to the
    # float32 baselines alike, changes them, by rounding
    np.testing.assert_allclose(out["after"]["x10"]["r_d"][far], out["before"]["r_d"][far], rtol=0, atol=1e-6)
    np.testing.assert_array_equal(out["after"]["x10"]["countable"][far], True)


def test_same_seed_same_result(fig3):
    mod, out = fig3
    again = mod.experiment(grid=128, pixel_m=PIXEL_M, num_craters=100, d_min_m=D_MIN_M,
                           d_max_m=D_MAX_M, seed=SEED, num_layers=6, cases={"on": 2.5})
    twice = mod.experiment(grid=128, pixel_m=PIXEL_M, num_craters=100, d_min_m=D_MIN_M,
                           d_max_m=D_MAX_M, seed=SEED, num_layers=6, cases={"on": 2.5})
    np.testing.assert_array_equal(again["basin"]["cases"]["on"][0].elevation_m,
                                  twice["basin"]["cases"]["on"][0].elevation_m)
    np.testing.assert_array_equal(again["after"]["on"]["r_d"], twice["after"]["on"]["r_d"])
