"""The run, sandbox, package and ensemble commands end to end (small grids)."""

import json

import numpy as np
import pandas as pd
import pytest

from ctem import io
from ctem.catalog import TRUTH_COLUMNS
from ctem.cli import main

CONFIG = """
[surface]
grid_size = 64
pixel_size_m = 2.0
[target]
preset = "ctem-lunar"
[[craters]]
x_m = 60.0
y_m = 64.0
diameter_m = 30.0
[impactors]
population = "power-law"
size_of = "crater"
slope = 2.0
min_diameter_m = 2.0
max_diameter_m = 20.0
num_impacts = 300
velocity = "fixed"
[run]
seed = 5
progress = false
"""


@pytest.fixture
def config(tmp_path):
    p = tmp_path / "c.toml"
    p.write_text(CONFIG)
    return p


def test_run_writes_the_interface_files(tmp_path, config):
    out = tmp_path / "run"
    assert main(["run", str(config), "--out", str(out), "--seed", "9"]) == 0
    truth = io.read_truth(out)
    assert list(truth.columns[: len(TRUTH_COLUMNS)]) == list(TRUTH_COLUMNS)
    assert len(truth) == 301 and truth["crater_id"].tolist() == list(range(1, 302))
    meta = io.read_surface_json(out / "surface.json")
    assert meta["shape"] == [64, 64] and meta["periodic"] is True
    dem = io.read_dem(out / "dem.tif")
    assert dem.dtype == np.float64 and dem.shape == (64, 64) and dem.std() > 0
    text = (out / "config.toml").read_text()
    assert "seed = 9" in text and "ctem_version" in text
    for name in ("produced", "tracked", "countable"):
        t = pd.read_csv(out / f"rplot_{name}.csv")
        assert list(t.columns) == ["bin_low_m", "bin_high_m", "diameter_mean_m", "n", "n_cumulative", "r"]
    assert pd.read_csv(out / "rplot_produced.csv")["n"].sum() == 301
    assert (out / "rplot.png").stat().st_size > 1000


def test_package_has_no_truth_and_a_neutral_id(tmp_path, config):
    out, pkg = tmp_path / "run", tmp_path / "pkg"
    assert main(["run", str(config), "--out", str(out)]) == 0
    assert main(["package", str(out), "--out", str(pkg)]) == 0
    assert sorted(p.name for p in pkg.iterdir()) == ["dem.tif", "surface.json"]
    meta = json.loads((pkg / "surface.json").read_text())
    # the run's id is a hash of the resolved config (reveals no crater); the package keeps it
    # so that marks can be matched to the truth (ctem match)
    assert meta["surface_id"] == json.loads((out / "surface.json").read_text())["surface_id"]
    assert set(meta) == {"pixel_size_m", "shape", "periodic", "surface_id", "smallest_counted_diameter_m"}
    np.testing.assert_array_equal(io.read_dem(pkg / "dem.tif"), io.read_dem(out / "dem.tif"))
    assert main(["package", str(out), "--out", str(out)]) == 2


def test_sandbox_small_grid(tmp_path):
    from tests.reference.tags import footprint_radius_m, min_image_offsets_m

    out = tmp_path / "sb"
    assert main(["sandbox", "mare-nostrum", "--grid", "48", "--out", str(out), "--seed", "2", "--no-progress"]) == 0
    assert 'mode = "measure"' in (out / "config.toml").read_text()
    t = io.read_truth(out).sort_values("formed_index")
    n, px = 48, json.loads((out / "surface.json").read_text())["pixel_size_m"]
    assert px == 1.1e-3  # below the paper's 100^2 grid the pixel size stays the 100^2 one (1.1 mm)
    # MRF15 Sec. 2.4: 1e5 craters per m^2, Poisson (4 standard deviations) ...
    mean = 1e5 * (n * px) ** 2
    assert abs(len(t) - mean) < 4 * np.sqrt(mean)
    # ... in the six classes 0.50-17 cm, each 16 times as numerous as the next larger (binomial)
    classes = np.round(t["diameter_m"].to_numpy(), 6)
    assert set(classes) <= {0.005, 0.010122, 0.020491, 0.041482, 0.083976, 0.17}
    share = 16.0 ** np.arange(5, -1, -1) / np.sum(16.0 ** np.arange(6))
    for size, q in zip((0.005, 0.010122), share):
        assert abs(np.sum(classes == size) - q * len(t)) < 4 * np.sqrt(q * (1 - q) * len(t)), size
    # Erased exactly when every pixel of the crater's footprint (max(1.05 R, R + 1 px), MRF15 Sec.
    # 2.3.1) lies in the footprint of a later, strictly larger crater (cookie cutting at ratio 1,
    # or a full tag layer giving way to the larger crater), on the periodic grid
    diameter_m = t["diameter_m"].to_numpy()
    foot = np.array([np.hypot(*min_image_offsets_m((n, n), px, x, y)) <= footprint_radius_m(d, px)
                     for x, y, d in zip(t["x_m"], t["y_m"], diameter_m)])
    covered = [bool(np.all(~foot[i] | np.any(foot[i + 1:][diameter_m[i + 1:] > diameter_m[i]], axis=0)))
               for i in range(len(t))]
    np.testing.assert_array_equal(t["erased"].to_numpy(), covered)
    assert 0 < sum(covered) < len(t)


def test_bad_input_is_one_line_exit_2(tmp_path, config, capsys):
    assert main(["run", str(config), "--out", str(tmp_path / "x"), "--seed", "-1"]) == 2
    assert "--seed" in capsys.readouterr().err
    bad = tmp_path / "bad.toml"
    bad.write_text(CONFIG.replace("num_impacts = 300", "num_impact = 300"))
    assert main(["run", str(bad), "--out", str(tmp_path / "y")]) == 2
    err = capsys.readouterr().err
    assert "num_impacts" in err and len(err.strip().splitlines()) == 1
    assert main(["sandbox", "terra-alta", "--grid", "2", "--out", str(tmp_path / "z")]) == 2
    assert main(["run", str(config), "--out", str(tmp_path / "w"), "--resume"]) == 2


def test_ensemble_two_tiny_runs_with_dask(tmp_path, config):
    from ctem.commands.ensemble import run_ensemble
    from ctem.config import load_config

    cfg = load_config(config)
    table = run_ensemble(cfg, 2, tmp_path / "ens", processes=False, workers=1)
    assert table["seed"].tolist() == [5, 6]
    assert (tmp_path / "ens" / "run_0000" / "truth.csv").is_file()
    assert (tmp_path / "ens" / "run_0001" / "dem.tif").is_file()
    s = json.loads((tmp_path / "ens" / "summary.json").read_text())
    assert s["runs"] == 2 and s["num_craters_mean"] == 301
    a = (tmp_path / "ens" / "run_0000" / "dem.tif").read_bytes()
    assert a != (tmp_path / "ens" / "run_0001" / "dem.tif").read_bytes()
