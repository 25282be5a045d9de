"""File formats of interfaces.md: atomic writes, DEM, surface.json, counts, truth."""

import json

import numpy as np
import pandas as pd
import pytest

from ctem import io
from ctem.catalog import COUNTS_COLUMNS, TRUTH_COLUMNS
from ctem.errors import UserError


def test_dem_round_trip_is_float32_and_byte_stable(tmp_path, rng):
    z = rng.normal(size=(16, 16)) * 100
    io.write_dem(tmp_path / "a.tif", z)
    io.write_dem(tmp_path / "b.tif", z)
    assert (tmp_path / "a.tif").read_bytes() == (tmp_path / "b.tif").read_bytes()
    back = io.read_dem(tmp_path / "a.tif")
    assert back.shape == (16, 16) and back.dtype == np.float64
    np.testing.assert_array_equal(back, z.astype(np.float32))


def test_read_dem_rejects_bad_files(tmp_path):
    (tmp_path / "x.tif").write_text("not a tiff")
    with pytest.raises(UserError, match="not a readable TIFF"):
        io.read_dem(tmp_path / "x.tif")
    with pytest.raises(UserError, match="does not exist"):
        io.read_dem(tmp_path / "missing.tif")


def test_surface_json_validation(tmp_path):
    meta = {"pixel_size_m": 2.0, "shape": [8, 8], "periodic": True, "surface_id": "s1"}
    io.write_surface_json(tmp_path / "surface.json", meta)
    assert io.read_surface_json(tmp_path / "surface.json") == meta
    (tmp_path / "bad.json").write_text(json.dumps({**meta, "pixel_size_m": -1}))
    with pytest.raises(UserError, match="pixel_size_m must be a number > 0"):
        io.read_surface_json(tmp_path / "bad.json")
    (tmp_path / "bad2.json").write_text(json.dumps({k: v for k, v in meta.items() if k != "shape"}))
    with pytest.raises(UserError, match="missing key 'shape'"):
        io.read_surface_json(tmp_path / "bad2.json")


def counts_table(n=3):
    return pd.DataFrame({
        "mark_id": np.arange(1, n + 1), "surface_id": ["s1"] * n, "x_m": np.linspace(1, 3, n),
        "y_m": np.linspace(4, 6, n), "diameter_m": np.full(n, 10.0), "counter": ["ann"] * n,
        "created_utc": ["2026-12-13T00:00:00Z"] * n, "confidence": [0.9] * n,
    })


def test_counts_round_trip_keeps_order_and_extras(tmp_path):
    io.write_counts(tmp_path / "c.csv", counts_table())
    back = io.read_counts(tmp_path / "c.csv")
    assert tuple(back.columns[: len(COUNTS_COLUMNS)]) == COUNTS_COLUMNS
    assert "confidence" in back.columns and len(back) == 3


@pytest.mark.parametrize("mutate, match", [
    (lambda t: t.drop(columns="diameter_m"), "lacks column"),
    (lambda t: t.assign(x_m=[1.0, np.nan, 2.0]), "column x_m is empty or NaN at data row 2"),
    (lambda t: t.assign(diameter_m=[1.0, -2.0, 2.0]), "column diameter_m must be > 0"),
    (lambda t: t.assign(mark_id=[1, 1, 2]), "duplicate mark_id"),
    (lambda t: t.assign(y_m=["a", "b", "c"]), "column y_m must be a finite number"),
])
def test_bad_counts(tmp_path, mutate, match):
    mutate(counts_table()).to_csv(tmp_path / "c.csv", index=False)
    with pytest.raises(UserError, match=match):
        io.read_counts(tmp_path / "c.csv")


def test_truth_round_trip_and_run_directory_detection(tmp_path):
    n = 4
    t = pd.DataFrame({c: np.arange(n, dtype=float) + 1 for c in TRUTH_COLUMNS})
    t["countable"] = [True, False, True, False]
    t["erased"] = False
    io.write_truth(tmp_path / "truth.csv", t)
    back = io.read_truth(tmp_path)
    assert back["countable"].tolist() == [True, False, True, False]
    assert io.looks_like_run_directory(tmp_path)
    assert not io.looks_like_run_directory(tmp_path / "elsewhere")


def test_atomic_write_leaves_no_temporary_files(tmp_path):
    io.atomic_write_text(tmp_path / "a.txt", "one")
    io.atomic_write_text(tmp_path / "a.txt", "two")
    assert (tmp_path / "a.txt").read_text() == "two"
    assert [p.name for p in tmp_path.iterdir()] == ["a.txt"]
