"""Closing the loop: the engine reads a fitted countability file and obeys it.

A stricter countability file (higher curves' breakpoints, higher threshold) must leave
fewer countable craters on the same surface than the paper's curves, and a lenient one
more; the craters formed (and the DEM) do not depend on the file in ``mode = "measure"``.
"""

import subprocess
import sys

import pandas as pd
import pytest

from ctem.countability import PAPER, CountabilityParams, write_countability

CONFIG = """
[surface]
grid_size = 96
pixel_size_m = 0.0012

[target]
preset = "sand"
gravity_m_s2 = 9.80665

[impactors]
population = "gault-steps"
class_diameters_m = [0.04148, 0.02049, 0.01012]
class_ratio = 6.0
density_per_m2 = 40000.0
velocity = "fixed"
angle = "vertical"

[countability]
mode = "{mode}"

[run]
seed = 7
progress = false
"""

STRICT = CountabilityParams(depth_coefficients=(-1.0, 0.0, 2.0), depth_zero_below=0.7072,
                            depth_one_above=1.0, shape_coefficients=(-0.5, -1.0),
                            shape_one_below=-1.5, shape_zero_above=-0.5, threshold=0.8)
LENIENT = CountabilityParams(depth_coefficients=(0.0, 2.0, 0.0), depth_zero_below=0.0,
                             depth_one_above=0.5, shape_coefficients=(0.5, -1.0),
                             shape_one_below=-0.5, shape_zero_above=0.5, threshold=0.2)


def run(tmp_path, name, mode, params):
    cfg = tmp_path / f"{mode}.toml"
    cfg.write_text(CONFIG.format(mode=mode))
    cmd = [sys.executable, "-m", "ctem.cli", "run", str(cfg), "--out", str(tmp_path / name), "--no-progress"]
    if params is not None:
        write_countability(tmp_path / f"{name}.toml", params)
        cmd += ["--countability", str(tmp_path / f"{name}.toml")]
    out = subprocess.run(cmd, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    return pd.read_csv(tmp_path / name / "truth.csv"), (tmp_path / name / "dem.tif").read_bytes()


@pytest.mark.parametrize("mode", ["measure", "remove"])
def test_stricter_curves_count_fewer_craters(tmp_path, mode):
    paper, dem_paper = run(tmp_path, f"paper-{mode}", mode, None)
    strict, dem_strict = run(tmp_path, f"strict-{mode}", mode, STRICT)
    lenient, dem_lenient = run(tmp_path, f"lenient-{mode}", mode, LENIENT)
    n_paper, n_strict, n_lenient = (int(t["countable"].sum()) for t in (paper, strict, lenient))
    assert len(paper) > 50
    assert n_strict < n_paper < n_lenient
    # the countability file changes what is counted, never the topography
    assert dem_paper == dem_strict == dem_lenient
    if mode == "measure":
        # same craters, same measures: only the score and the verdict differ; the strict
        # curves lie below the paper's everywhere, so what they count the paper counts too
        pd.testing.assert_series_equal(paper["r_d"], strict["r_d"])
        assert ((strict["countable"] & ~paper["countable"]).sum()) == 0


def test_paper_file_gives_the_default_result(tmp_path):
    default, _ = run(tmp_path, "default", "remove", None)
    explicit, _ = run(tmp_path, "explicit", "remove", PAPER)
    pd.testing.assert_frame_equal(default, explicit)
