"""Automatic crater detectors (calibration.detectors) and ``ctem detect``: planted craters, files, CLI."""

import numpy as np
import pytest

from calibration import match
from calibration.detectors import (DETECTORS, detect_craters, detect_package, hough_counts, log_counts,
                                   log_sigma_per_diameter, suppress_duplicates, template_counts)
from calibration.synthetic import template_crater
from ctem.errors import UserError
from ctem.io import read_counts, write_dem, write_surface_json

N = 192
PIXEL_M = 0.002  # 2 mm pixels: every position and diameter check goes through the pixel size
#: Planted fresh v1.1 craters (row, col, diameter) [px], off the pixel grid; the last two
#: straddle a border (found once, at the true position, or the test fails).
PLANTED_PX = [(30.3, 30.6, 20.0), (45.2, 150.7, 30.0), (96.5, 96.2, 12.0), (135.4, 187.1, 16.0),
              (150.6, 45.3, 40.0), (22.1, 112.4, 13.0), (173.8, 100.5, 14.0), (96.2, 2.7, 18.0),
              (190.9, 140.3, 22.0)]
META = {"pixel_size_m": PIXEL_M, "shape": [N, N], "periodic": True, "surface_id": "planted"}
#: Stated per detector: least planted craters found (of 9), most false marks, largest
#: centre offset [px] and largest |ln(D_mark / D)|, as measured when the settings were fixed
#: (docs/calibration.md), with a margin. LoG, template and matched filter mark the centre
#: pixel, so their offset is at most half a pixel's diagonal (sqrt(2)/2 = 0.71 px); Hough's
#: centres come from the enlarged image, off by up to a pixel of edge width (measured 1.6 px).
#: Diameters: the three scale-space methods refine the scale by a parabola in log D
#: (measured within 0.6 % for LoG and template, 2.4 % for the matched filter, whose
#: 0.895 factor is computed on a 40 px crater); Hough's is the edge circle's (3.8 %).
STATED = {
    "hough": (8, 1, 2.0, np.log(1.06)),
    "log": (9, 0, np.sqrt(2) / 2, np.log(1.02)),
    "template": (9, 0, np.sqrt(2) / 2, np.log(1.02)),
    "matched-filter": (9, 0, np.sqrt(2) / 2, np.log(1.04)),
}
#: Largest marked diameter of the planted runs [px]: a step above the largest crater.
MAX_DIAMETER_PX = 44.0


def planted_dem(rng, noise_px=0.05):
    """Elevation [m] of the planted craters on Gaussian roughness (noise in pixel units)."""
    z_px = rng.normal(0.0, noise_px, (N, N))
    for row, col, d in PLANTED_PX:
        z_px += template_crater(N, d, centre=(row, col))
    return z_px * PIXEL_M


@pytest.fixture(scope="module")
def detections():
    z = planted_dem(np.random.default_rng(20150101))
    return {m: detect_craters(z, META, m, max_diameter_px=MAX_DIAMETER_PX) for m in DETECTORS}


def _pairs(counts):
    truth = np.array(PLANTED_PX, float) * PIXEL_M
    xy_true = truth[:, [1, 0]]  # x = col, y = row (interfaces.md)
    mark_of, _ = match.assign_marks(xy_true, truth[:, 2], counts[["x_m", "y_m"]], counts.diameter_m,
                                    (N * PIXEL_M, N * PIXEL_M))
    return truth, xy_true, mark_of


@pytest.mark.parametrize("method", list(DETECTORS))
def test_each_detector_finds_the_planted_craters_with_stated_accuracy(detections, method):
    counts = detections[method]
    min_found, max_false, max_offset_px, max_ln_d = STATED[method]
    truth, xy_true, mark_of = _pairs(counts)
    found = mark_of >= 0
    assert found.sum() >= min_found                                  # recall >= min_found / 9
    assert len(counts) - found.sum() <= max_false                    # precision
    marks = counts.iloc[mark_of[found]]
    off_px = match.periodic_offset_m(marks.x_m.to_numpy(), marks.y_m.to_numpy(), xy_true[found, 0],
                                     xy_true[found, 1], (N * PIXEL_M, N * PIXEL_M)) / PIXEL_M
    assert np.max(off_px) <= max_offset_px
    assert np.max(np.abs(np.log(marks.diameter_m.to_numpy() / truth[found, 2]))) <= max_ln_d
    # the border craters are found at their true position, not twice
    assert found[-2:].all() or method == "hough"
    assert set(counts.counter) == {method} and set(counts.surface_id) == {"planted"}
    assert counts.x_m.between(0, N * PIXEL_M).all() and counts.y_m.between(0, N * PIXEL_M).all()


@pytest.mark.parametrize("method", ["hough", "log", "template"])
def test_detectors_mark_at_most_one_crater_on_roughness_alone(method):
    z = np.random.default_rng(7).normal(0.0, 0.3, (128, 128)) * PIXEL_M
    assert len(DETECTORS[method](z, {**META, "shape": [128, 128]})) <= 1


def test_min_diameter_is_respected_and_the_counter_named(detections):
    z = planted_dem(np.random.default_rng(20150101))
    c = log_counts(z, META, min_diameter_px=17.0, max_diameter_px=MAX_DIAMETER_PX, counter="bot")
    assert len(c) == 5 and (c.diameter_m >= 17.0 * PIXEL_M).all() and set(c.counter) == {"bot"}


def test_log_scale_is_a_property_of_the_form():
    # Lindeberg's scale for a Gaussian blob of radius R would be R / sqrt 2 = 0.354 D; the
    # v1.1 bowl with its raised rim peaks lower, at 0.239 D (computed on the form).
    assert 0.22 < log_sigma_per_diameter() < 0.26


def test_duplicates_are_suppressed_across_the_periodic_border():
    # Two detections of one 20 px crater on either side of column 0, and a 9 px pit on its floor.
    keep = suppress_duplicates([50, 50.5, 52], [0.5, 63.2, 1.0], [20, 21, 9], [2.0, 1.0, 0.5], (64, 64))
    assert keep.tolist() == [0, 2]


@pytest.mark.parametrize("call, name", [
    (lambda z: hough_counts(z, META, min_diameter_px=3.0), "min_diameter_px"),
    (lambda z: hough_counts(z, META, min_perfectness=0.0), "min_perfectness"),
    (lambda z: hough_counts(z, META, upsample=5), "upsample"),
    (lambda z: hough_counts(z, META, canny_high=-1.0), "canny_high"),
    (lambda z: log_counts(z, META, min_response=1.5), "min_response"),
    (lambda z: template_counts(z, META, min_correlation=0.0), "min_correlation"),
    (lambda z: detect_craters(z, META, "sobel"), "method"),
])
def test_bad_settings_are_one_line_user_errors_naming_the_parameter(call, name):
    with pytest.raises(UserError, match=f"^{name}: ") as err:
        call(np.zeros((N, N)))
    assert "\n" not in str(err.value)


@pytest.fixture
def package(tmp_path):
    write_dem(tmp_path / "pkg" / "dem.tif", planted_dem(np.random.default_rng(3)))
    write_surface_json(tmp_path / "pkg" / "surface.json", META)
    return tmp_path / "pkg"


def test_detect_package_round_trips_through_read_counts(package, tmp_path):
    table = detect_package(package, "log", tmp_path / "counts.csv", min_diameter_m=0.03)
    back = read_counts(tmp_path / "counts.csv")
    assert len(back) == len(table) == 6  # the planted craters of at least 15 px (30 mm)
    assert back.mark_id.tolist() == list(range(1, 7))
    for col in ("x_m", "y_m", "diameter_m"):  # written with 6 decimals: 1 um of a 2 mm pixel
        np.testing.assert_allclose(back[col], table[col], atol=1e-6)
    assert (back.surface_id == "planted").all() and (back.counter == "log").all()


def test_ctem_detect_writes_counts_that_ctem_match_reads(package, tmp_path, capsys):
    from ctem.cli import main

    out = tmp_path / "c.csv"
    assert main(["detect", str(package), "--method", "log", "--out", str(out), "--counter", "bot-1"]) == 0
    c = read_counts(out)
    assert len(c) >= 9 and set(c.counter) == {"bot-1"}
    assert "craters marked by log" in capsys.readouterr().out


def _exit_code(argv):
    """``ctem`` status for `argv`, whether the error came from argparse (SystemExit) or a UserError."""
    from ctem.cli import main

    try:
        return main(argv)
    except SystemExit as exc:
        return exc.code


@pytest.mark.parametrize("args, flag", [
    (["--method", "sobel"], "--method"),
    (["--method", "log", "--min-diameter-m", "0"], "--min-diameter-m"),
    (["--method", "log", "--min-diameter-m", "-2e-3"], "--min-diameter-m"),
    (["--method", "log", "--counter", "a b"], "--counter"),
])
def test_ctem_detect_bad_flags_exit_2_with_one_line(package, tmp_path, capsys, args, flag):
    assert _exit_code(["detect", str(package), "--out", str(tmp_path / "c.csv"), *args]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and flag in err
    assert not (tmp_path / "c.csv").exists()


def test_ctem_detect_missing_package_exits_2_with_one_line(tmp_path, capsys):
    out = str(tmp_path / "c.csv")
    assert _exit_code(["detect", str(tmp_path / "nope"), "--method", "hough", "--out", out]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "nope" in err
    (tmp_path / "empty").mkdir()
    assert _exit_code(["detect", str(tmp_path / "empty"), "--method", "hough", "--out", out]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "surface.json" in err


def test_the_command_lists_exactly_the_detectors():
    from ctem.commands.detect import METHODS

    assert METHODS == tuple(DETECTORS)
