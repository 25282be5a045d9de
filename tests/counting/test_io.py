"""Opening packages blind, and exporting counts (counting.io)."""

import re

import numpy as np
import pytest

from counting._sample_data import make_sample_package
from counting.io import diam_text, export_counts, export_diam, load_package, refuse_truth
from counting.session import CountingSession, min_countable_diameter_m
from ctem import io as ctem_io
from ctem.errors import UserError
from ctem.io import SurfaceMeta


@pytest.fixture
def package(tmp_path):
    return make_sample_package(tmp_path / "pkg")


def test_loads_a_package_folder_and_its_dem(package):
    pkg = load_package(package)
    assert pkg.is_package and pkg.directory == package
    assert pkg.elevation_m.shape == (128, 128) and pkg.elevation_m.dtype == np.float64
    s = pkg.surface
    assert (s.surface_id, s.pixel_size_m, s.periodic) == ("sample-0001", 10.0, True)
    assert isinstance(s, SurfaceMeta) and min_countable_diameter_m(s) == 100.0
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


def _read_textstructure(text):
    """Parse a craterstats text structure as gm.read_textstructure does: drop ``#``
    comments; ``key = value`` lines; tables ``name = {col1, col2`` ... ``}``."""
    out, table = {}, None
    for line in text.splitlines():
        line = line.split("#")[0].strip()
        if not line:
            continue
        if table is not None:
            if line == "}":
                table = None
                continue
            for col, value in zip(out[table], line.split("\t")):
                out[table][col].append(value)
            continue
        key, _, value = (part.strip() for part in line.partition("="))
        if value.startswith("{"):
            table = key
            out[key] = {c.strip(): [] for c in value[1:].split(",")}
        else:
            out[key] = value
    return out


def test_scc_export_reads_back_as_craterstats_would(tmp_path, package):
    from counting.io import MOON_RADIUS_M, export_scc

    pkg = load_package(package)
    s = CountingSession.open(pkg.surface, "oscar", pkg.directory)
    s.add(100.0, 200.0, 340.0, crater_class="fresh")
    s.add(900.0, 900.0, 220.0)
    s.set_area_polygon([(0.0, 0.0), (600.0, 0.0), (600.0, 400.0), (0.0, 400.0)])
    text = export_scc(s, tmp_path / "oscar.scc").read_text()
    c = _read_textstructure(text)
    assert float(c["a_axis_radius"].split()[0]) == pytest.approx(MOON_RADIUS_M / 1e3)
    assert float(c["Total_area"].split()[0]) == pytest.approx(0.24, rel=1e-12)   # 600 m x 400 m
    b = c["unit_boundary"]
    assert b["tag"] == ["ext"] * 5 and b["sub_area"] == ["1"] * 5
    lon = np.radians(np.array(b["lon"], dtype=float)) * MOON_RADIUS_M
    lat = np.radians(np.array(b["lat"], dtype=float)) * MOON_RADIUS_M
    np.testing.assert_allclose(lon, [0, 600, 600, 0, 0], atol=1e-6)       # x_m back, ring closed
    np.testing.assert_allclose(-lat, [0, 0, 400, 400, 0], atol=1e-6)      # north up: lat = -y
    craters = c["crater"]
    assert craters["diam"] == ["0.34"] and craters["fraction"] == ["1"]    # only the mark inside
    assert np.radians(float(craters["lon"][0])) * MOON_RADIUS_M == pytest.approx(100.0, abs=1e-6)
    # The .diam uses the same area and marks.
    area_km2, d_km = _parse_diam_like_craterstats(export_diam(s, tmp_path / "o.diam").read_text())
    assert (area_km2, d_km) == (pytest.approx(0.24), [0.34])
    s.close()


def _write_geotiff(path, z, scale, geokeys):
    import tifffile

    keys = [1, 1, 0, len(geokeys)]
    for key, value in geokeys.items():
        keys += [key, 0, 1, value]
    extratags = [(33550, "d", 3, (scale[0], scale[1], 0.0), False)]
    if geokeys:
        extratags.append((34735, "H", len(keys), keys, False))
    tifffile.imwrite(path, z.astype(np.float32), extratags=extratags)


def test_a_geotiff_dem_takes_its_pixel_size_from_its_tags(tmp_path):
    z = np.arange(48.0).reshape(6, 8)
    projected = tmp_path / "utm.tif"
    _write_geotiff(projected, z, (2.5, 2.5), {1024: 1, 3076: 9001})   # projected, metres
    pkg = load_package(projected)
    assert pkg.surface.pixel_size_m == 2.5 and pkg.surface.shape == (6, 8)
    np.testing.assert_array_equal(pkg.elevation_m, z)
    feet = tmp_path / "feet.tif"
    _write_geotiff(feet, z, (10.0, 10.0), {1024: 1, 3076: 9002})      # international feet
    assert load_package(feet).surface.pixel_size_m == pytest.approx(3.048)
    assert load_package(feet, pixel_size_m=1.0).surface.pixel_size_m == 1.0   # given one wins
    geographic = tmp_path / "lonlat.tif"
    _write_geotiff(geographic, z, (0.01, 0.01), {1024: 2})
    with pytest.raises(UserError, match=r"^pixel_size_m: lonlat.tif has no surface.json beside it "
                                        r"and its GeoTIFF model type is geographic \(degrees\)"):
        load_package(geographic)
    no_keys = tmp_path / "bare.tif"
    _write_geotiff(no_keys, z, (1.0, 1.0), {})
    with pytest.raises(UserError, match="model type is not given"):
        load_package(no_keys)
    skewed = tmp_path / "skew.tif"
    _write_geotiff(skewed, z, (1.0, 2.0), {1024: 1})
    with pytest.raises(UserError, match="pixels are not square"):
        load_package(skewed)
