"""The truth table as CSV or Parquet: both round-trip, large runs write Parquet, every
reader of a run directory takes either."""

import numpy as np
import pandas as pd
import pytest

from ctem import io
from ctem.config import parse_config
from ctem.errors import UserError
from ctem.run import open_run, run_config

SMALL = {
    "surface": {"grid_size": 48, "pixel_size_m": 1.0},
    "target": {"preset": "ctem-lunar"},
    "impactors": {"population": "power-law", "size_of": "crater", "slope": 2.0, "min_diameter_m": 1.0,
                  "max_diameter_m": 10.0, "num_impacts": 400, "velocity": "fixed"},
    "run": {"seed": 8, "progress": False},
}


def truth_of(**output):
    return parse_config({**SMALL, "output": output}) if output else parse_config(SMALL)


def test_parquet_keeps_every_value_and_csv_nine_digits(tmp_path):
    run = run_config(truth_of(), tmp_path / "run")
    t = run.truth
    io.write_truth(tmp_path / "t.parquet", t)
    io.write_truth(tmp_path / "t.csv", t)
    back_pq = io.read_truth(tmp_path / "t.parquet")
    back_csv = io.read_truth(tmp_path / "t.csv")
    pd.testing.assert_frame_equal(back_pq, t)
    assert list(back_csv.columns) == list(t.columns)
    num = [c for c in t.columns if t[c].dtype == float]
    # %.9g: half a unit in the 9th significant digit
    np.testing.assert_allclose(back_csv[num].to_numpy(), t[num].to_numpy(), rtol=5e-9, atol=0)
    pd.testing.assert_frame_equal(back_csv[["crater_id", "countable", "erased"]],
                                  t[["crater_id", "countable", "erased"]])


def test_chunked_writing_gives_the_same_file_as_one_piece(tmp_path, monkeypatch):
    t = run_config(truth_of(), tmp_path / "run").truth
    io.write_truth(tmp_path / "whole.csv", t)
    io.write_truth(tmp_path / "whole.parquet", t)
    monkeypatch.setattr(io.tables, "TRUTH_CHUNK_ROWS", 7)
    monkeypatch.setattr(io.tables, "TRUTH_PARQUET_ROWS", 7)
    io.write_truth(tmp_path / "chunks.csv", t)
    io.write_truth(tmp_path / "chunks.parquet", t)
    assert (tmp_path / "chunks.csv").read_bytes() == (tmp_path / "whole.csv").read_bytes()
    pd.testing.assert_frame_equal(io.read_truth(tmp_path / "chunks.parquet"), t)


def test_a_large_run_writes_parquet_and_every_reader_takes_it(tmp_path, monkeypatch):
    monkeypatch.setattr(io, "TRUTH_CSV_MAX_ROWS", 50)
    run = run_config(truth_of(), tmp_path / "run")
    assert (tmp_path / "run" / "truth.parquet").is_file() and not (tmp_path / "run" / "truth.csv").exists()
    assert len(run.truth) > 50
    again = open_run(tmp_path / "run")
    pd.testing.assert_frame_equal(again.truth, run.truth)
    from calibration.match import load_surface
    from ctem.packaging import make_package

    assert len(load_surface(tmp_path / "run").truth) == len(run.truth)
    make_package(tmp_path / "run", tmp_path / "pkg")
    assert sorted(p.name for p in (tmp_path / "pkg").iterdir()) == ["dem.tif", "surface.json"]
    # asked for CSV, a large run writes CSV
    run_config(truth_of(truth_format="csv"), tmp_path / "csv")
    assert (tmp_path / "csv" / "truth.csv").is_file()


def test_a_damaged_parquet_truth_gives_one_line(tmp_path):
    (tmp_path / "truth.parquet").write_bytes(b"PAR1 not really")
    with pytest.raises(UserError, match=r"^truth: .* is not a readable Parquet file") as err:
        io.read_truth(tmp_path / "truth.parquet")
    assert "\n" not in str(err.value)
    with pytest.raises(UserError, match="no truth.csv or truth.parquet"):
        io.truth_file(tmp_path / "nothing")


def test_truth_ids_and_formation_order_are_views_of_one_array():
    # crater_id 1..n and formed_index 0..n-1 of a run's truth share one array (48 MB less on a
    # 6-million-crater run); their values are what interfaces.md says
    import numpy as np

    from ctem.run import simulate
    from ctem.sandbox import sandbox_config

    r = simulate(sandbox_config("mare-nostrum", grid=64, seed=2), progress=False)
    ids, order = r.truth["crater_id"].to_numpy(), r.truth["formed_index"].to_numpy()
    assert ids.dtype == order.dtype == np.int64
    np.testing.assert_array_equal(ids, np.arange(1, len(r.truth) + 1))
    np.testing.assert_array_equal(order, ids - 1)
    assert np.shares_memory(ids, order)
