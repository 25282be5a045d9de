"""Opening packages blind, and exporting counts (counting.io)."""

import re

import numpy as np
import pytest

from counting._sample_data import make_sample_package
from counting.io import diam_text, export_counts, export_diam, load_package, refuse_truth
from counting.session import CountingSession
from ctem import io as ctem_io
from ctem.errors import UserError


@pytest.fixture
def package(tmp_path):
    return make_sample_package(tmp_path / "pkg")


def test_loads_a_package_folder_and_its_dem(package):
    pkg = load_package(package)
    assert pkg.is_package and pkg.directory == package
    assert pkg.elevation_m.shape == (128, 128) and pkg.elevation_m.dtype == np.float64
    s = pkg.surface
    assert (s.surface_id, s.pixel_size_m, s.periodic) == ("sample-0001", 10.0, True)
    assert s.min_countable_diameter_m == 100.0
    same = load_package(package / "dem.tif")
    np.testing.assert_array_equal(same.elevation_m, pkg.elevation_m)


@pytest.mark.parametrize("run_file", ["truth.csv", "config.toml"])
def test_a_run_directory_is_refused_and_the_reason_given(package, run_file):
    (package / run_file).write_text("crater_id,x_m\n1,2\n")
    with pytest.raises(UserError, match=rf"engine run directory \(it holds {run_file}\); counting is blind"):
        load_package(package)
    with pytest.raises(UserError, match="engine run directory"):
        load_package(package / "dem.tif")


def test_a_truth_table_is_refused_whatever_its_name(tmp_path):
    truth = tmp_path / "elsewhere" / "truth.csv"
    truth.parent.mkdir()
    truth.write_text("crater_id,x_m,y_m,diameter_m\n1,2,3,4\n")
    with pytest.raises(UserError, match="truth.csv is a truth table; counting is blind"):
        load_package(truth)
    renamed = tmp_path / "craters.csv"
    renamed.write_text("crater_id,x_m,y_m,diameter_m\n1,2,3,4\n")
    with pytest.raises(UserError, match="craters.csv is a truth table"):
        refuse_truth(renamed)
    with pytest.raises(UserError, match="`ctem package RUN_DIR --out PKG_DIR`"):
        refuse_truth(renamed)


def test_missing_files_and_mismatched_shapes(tmp_path, package):
    with pytest.raises(UserError, match="does not exist"):
        load_package(tmp_path / "nope")
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(UserError, match="not a counting package .no dem.tif or surface.json"):
        load_package(empty)
    ctem_io.write_dem(package / "dem.tif", np.zeros((64, 64)))
    with pytest.raises(UserError, match=r"gives shape \[128, 128\] but dem.tif is \[64, 64\]"):
        load_package(package)
    (package / "notes.txt").write_text("x")
    with pytest.raises(UserError, match="neither a package folder nor a .tif DEM"):
        load_package(package / "notes.txt")


def test_a_bare_dem_needs_its_pixel_size(tmp_path):
    dem = tmp_path / "site.tif"
    ctem_io.write_dem(dem, np.arange(30.0).reshape(5, 6))
    with pytest.raises(UserError, match="pixel_size_m: site.tif has no surface.json"):
        load_package(dem)
    with pytest.raises(UserError, match="pixel_size_m: must be > 0"):
        load_package(dem, pixel_size_m=-2.0)
    pkg = load_package(dem, pixel_size_m=2.5)
    assert not pkg.is_package
    assert (pkg.surface.surface_id, pkg.surface.pixel_size_m, pkg.surface.shape) == ("site", 2.5, (5, 6))
    assert pkg.surface.periodic is False


def test_a_non_tiff_dem_gives_a_clear_error(tmp_path):
    bad = tmp_path / "bad.tif"
    bad.write_bytes(b"not a tiff at all")
    with pytest.raises(UserError, match="not a readable TIFF"):
        load_package(bad, pixel_size_m=1.0)


def _parse_diam_like_craterstats(text):
    """Read a .diam as craterstats' read_textstructure does: drop # comments, take
    ``area = value`` and the ``crater = {diameter`` table up to ``}``."""
    body = "\n".join(line.split("#")[0] for line in text.splitlines())
    area = float(re.search(r"^\s*area\s*=\s*(\S+)\s*$", body, re.M).group(1))
    table = re.search(r"^\s*crater\s*=\s*\{diameter\s*$(.*?)^\s*\}", body, re.M | re.S).group(1)
    return area, [float(v.split()[0]) for v in table.split("\n") if v.strip()]


def test_diam_text_round_trips_in_km(rng):
    d_m = rng.uniform(50.0, 5000.0, size=25)
    area_km2, d_km = _parse_diam_like_craterstats(diam_text(d_m, 6.4e7))
    assert area_km2 == pytest.approx(64.0, rel=1e-12)
    np.testing.assert_allclose(d_km, np.sort(d_m)[::-1] / 1e3, rtol=1e-9)
    with pytest.raises(UserError, match="area_m2: must be > 0"):
        diam_text(d_m, 0.0)
    with pytest.raises(UserError, match="every diameter must be"):
        diam_text([1.0, -1.0], 1.0)


def test_exports_of_a_session(tmp_path, package):
    pkg = load_package(package)
    s = CountingSession.open(pkg.surface, "nora", pkg.directory)
    s.add(100.0, 200.0, 340.0)
    s.add(500.0, 600.0, 220.0, confidence=0.5)
    diam = export_diam(s, tmp_path / "nora.diam")
    area_km2, d_km = _parse_diam_like_craterstats(diam.read_text())
    assert area_km2 == pytest.approx(1.28**2, rel=1e-12)      # 128 px x 10 m = 1.28 km
    assert d_km == pytest.approx([0.34, 0.22])
    assert "# counter: nora" in diam.read_text()
    csv = export_counts(s, tmp_path / "copy.csv")
    copy = ctem_io.read_counts(csv)
    orig = ctem_io.read_counts(s.counts_path)
    assert copy.equals(orig)
