"""R-plot binning (CATWG 1979 as fixed by interfaces.md) and the rplot command."""

import numpy as np
import pandas as pd
import pytest

from ctem import datasets
from ctem.cli import main
from ctem.errors import UserError
from ctem.rplot import bin_edge_m, bin_index, cumulative_sfd, read_crater_list, rplot_table


def test_bins_are_sqrt2_pinned_at_1km_exact_at_edges():
    k = np.arange(-20, 20)
    edges = bin_edge_m(k)
    np.testing.assert_array_equal(bin_index(edges), k)
    np.testing.assert_array_equal(bin_index(edges * (1 - 1e-12)), k - 1)
    assert bin_edge_m(-2) == 500.0 and bin_edge_m(4) == 4000.0


def test_r_value_of_a_single_bin_by_hand():
    d = np.array([1100.0, 1200.0, 1300.0])
    t = rplot_table(d, 2e6)
    mean = np.exp(np.log(d).mean())
    assert t["n"].tolist() == [3]
    assert t["r"][0] == pytest.approx(mean**3 * 3 / (2e6 * (1000 * 2**0.5 - 1000)), rel=1e-12)
    tc = rplot_table(d, 2e6, bin_centre=True)
    assert tc["diameter_mean_m"][0] == pytest.approx(1000 * 2**0.25, rel=1e-12)


def test_power_law_slope_two_gives_flat_r(rng):
    # cumulative N(>D) ~ D^-2 means R is constant: check within Poisson scatter
    d = 1000.0 * (1 - rng.random(200_000)) ** (-1 / 2)
    t = rplot_table(d[d < 16000], 1e8)
    t = t[t["n"] > 400]
    rel = t["r"] / t["r"].mean()
    assert np.all(np.abs(rel - 1) < 5 / np.sqrt(t["n"]) + 0.01)


def test_cumulative_counts_and_sfd():
    d = [1000.0, 1500.0, 3000.0, 3100.0]
    t = rplot_table(d, 1.0)
    assert t["n_cumulative"].tolist() == [4, 3, 2]
    dd, n = cumulative_sfd(d, 2.0)
    assert dd[0] == 3100.0 and n[-1] == 2.0


def test_lola_catalog_matches_the_shipped_binned_file():
    # MintonGroup's binned LOLA R-plot used bin centres and 3.8e7 km^2: where our bin holds
    # the same number of craters, R agrees to the file's float32 precision.
    d = read_crater_list(datasets.path("LolaLargeLunarCraterCatalog.csv"))
    t = rplot_table(d, datasets.MOON_AREA_M2, bin_centre=True)
    ref = datasets.lola_binned()
    merged = t.merge(ref.assign(bin_low_m=np.round(ref["bin_low_m"] / 1000) * 1000),
                     on="bin_low_m", suffixes=("", "_ref"))
    same = merged[merged["n"] == merged["n_ref"]]
    assert len(same) >= 4
    np.testing.assert_allclose(same["r"], same["r_ref"], rtol=2e-4)


def test_cli_writes_csv_with_interface_columns(tmp_path):
    cat = tmp_path / "c.csv"
    pd.DataFrame({"diameter_m": [1000.0, 2000.0, 2100.0]}).to_csv(cat, index=False)
    out = tmp_path / "r.csv"
    assert main(["rplot", str(cat), "--area-m2", "1e6", "--csv", str(out), "--out", str(tmp_path / "r.png")]) == 0
    t = pd.read_csv(out)
    assert list(t.columns) == ["bin_low_m", "bin_high_m", "diameter_mean_m", "n", "n_cumulative", "r"]
    assert (tmp_path / "r.png").stat().st_size > 1000


def test_bad_inputs_are_one_line_errors(tmp_path, capsys):
    cat = tmp_path / "c.csv"
    pd.DataFrame({"size": [1.0]}).to_csv(cat, index=False)
    assert main(["rplot", str(cat), "--area-m2", "1"]) == 2
    assert "diameter_m or Diam_km" in capsys.readouterr().err
    assert main(["rplot", str(cat), "--area-m2", "0"]) == 2
    with pytest.raises(UserError, match="diameter_m"):
        rplot_table([1.0, -2.0], 1.0)


def test_chunked_binning_and_masks_give_the_one_pass_tables_bit_for_bit(rng, monkeypatch):
    import ctem.rplot as rplot_mod

    d = np.exp(rng.uniform(np.log(0.5), np.log(5000.0), 20_001))
    keep = rng.random(d.size) < 0.3
    whole = rplot_table(d, 1e7)
    subset = rplot_table(d[keep], 1e7)
    # the plain rule: counts and geometric means by bin, one crater at a time
    k = bin_index(d)
    for row in whole.itertuples():
        sel = k == bin_index([row.bin_low_m])[0]
        assert row.n == sel.sum()
        assert row.diameter_mean_m == pytest.approx(np.exp(np.log(d[sel]).mean()), rel=1e-12)
    monkeypatch.setattr(rplot_mod, "RPLOT_CHUNK", 777)  # many chunks, ragged at the end
    pd.testing.assert_frame_equal(rplot_table(d, 1e7), whole, check_exact=True)
    pd.testing.assert_frame_equal(rplot_table(d, 1e7, where=keep), subset, check_exact=True)
    assert len(rplot_table(d, 1e7, where=np.zeros(d.size, bool))) == 0
    with pytest.raises(ValueError, match="where: must have one entry per crater"):
        rplot_table(d, 1e7, where=keep[:10])
