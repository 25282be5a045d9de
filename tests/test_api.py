"""The Python front door: ``import ctem`` is light, a run has named parts, and a run read
back from its directory has the same parts; the quickstart runs on the public API alone."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import ctem
from ctem.errors import UserError

ROOT = Path(__file__).resolve().parents[1]


def test_import_ctem_is_light_and_names_the_front_door():
    code = ("import sys, ctem; heavy = [m for m in ('numba', 'pandas', 'matplotlib', 'xarray', 'napari') "
            "if m in sys.modules]; print(heavy); print(callable(ctem.simulate))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.split("\n")[:2] == ["[]", "True"]
    for name in ("simulate", "open_run", "load_config", "SimulationConfig", "sandbox_config", "match", "fit",
                 "package", "RunResult"):
        assert name in dir(ctem) and getattr(ctem, name) is not None
    with pytest.raises(AttributeError):
        ctem.no_such_thing


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    cfg = ctem.sandbox_config("mare-nostrum", 96, seed=4)
    return ctem.simulate(cfg, tmp_path_factory.mktemp("api") / "run")


def test_a_run_has_a_dem_with_coordinates_and_typed_tables(run):
    dem = run.dem
    n, px = 96, run.config.surface.pixel_size_m
    assert dem.dims == ("y_m", "x_m") and dem.shape == (n, n)
    # interfaces.md: pixel (row, col) is at x_m = col px, y_m = row px
    assert dem["x_m"].values[[0, 1, -1]].tolist() == pytest.approx([0.0, px, (n - 1) * px], rel=1e-12)
    assert dem.attrs["pixel_size_m"] == px and dem.attrs["units"] == "m"
    assert dem.attrs["surface_id"] == run.meta["surface_id"]
    np.testing.assert_array_equal(dem.sel(x_m=3 * px, y_m=5 * px, method="nearest").item(),
                                  run.elevation_m[5, 3])
    t = run.truth
    assert isinstance(t, pd.DataFrame)
    assert t["crater_id"].dtype.kind == "i" and t["countable"].dtype == bool and t["erased"].dtype == bool
    assert t["diameter_m"].dtype == float
    assert run.countable["countable"].all() and len(run.countable) == int(t["countable"].sum())
    assert run.info["num_craters"] == len(t) and run.info["complete"] is True


def test_the_rplot_table_counts_every_countable_crater_once(run):
    table = run.rplot()
    assert int(table["n"].sum()) == len(run.countable)
    produced = run.rplot("produced")
    assert int(produced["n"].sum()) == len(run.truth)
    with pytest.raises(UserError, match="^which:"):
        run.rplot("everything")


def test_open_run_gives_the_same_parts_as_the_run(run):
    again = ctem.open_run(run.path)
    assert again.meta == run.meta
    pd.testing.assert_frame_equal(again.truth[["crater_id", "countable", "erased"]],
                                  run.truth[["crater_id", "countable", "erased"]])
    # truth.csv keeps 9 significant digits, dem.tif 32-bit floats
    np.testing.assert_allclose(again.truth["diameter_m"], run.truth["diameter_m"], rtol=1e-8)
    np.testing.assert_allclose(again.dem.values, run.dem.values.astype(np.float32), rtol=0, atol=0)
    assert again.config.surface == run.config.surface and again.state is None


def test_simulate_without_a_folder_writes_nothing_and_gives_the_same_surface(run, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    mem = ctem.simulate(run.config)
    assert list(tmp_path.iterdir()) == [] and mem.path is None
    np.testing.assert_array_equal(mem.elevation_m, run.elevation_m)
    assert mem.meta == run.meta


def test_library_errors_name_python_parameters(tmp_path):
    cfg = ctem.sandbox_config("mare-nostrum", 64)
    with pytest.raises(UserError, match=r"^seed: must be an integer") as e1:
        ctem.simulate(cfg, seed=-1)
    with pytest.raises(UserError, match=r"^countability: file") as e2:
        ctem.simulate(cfg, countability=tmp_path / "missing.toml")
    with pytest.raises(UserError, match=r"^config: must be") as e3:
        ctem.simulate(42)
    with pytest.raises(UserError, match=r"^path: .* is not a run directory"):
        ctem.open_run(tmp_path / "nothing")
    for e in (e1, e2, e3):
        assert "--" not in str(e.value)


def test_the_quickstart_runs_on_the_public_api(tmp_path):
    text = (ROOT / "examples" / "quickstart.py").read_text()
    imports = [line for line in text.splitlines() if line.startswith(("import ", "from "))]
    assert all(line.split()[1].split(".")[0] in {"sys", "tempfile", "pathlib", "ctem", "calibration"}
               for line in imports), imports
    done = subprocess.run([sys.executable, str(ROOT / "examples" / "quickstart.py"), str(tmp_path / "qs")],
                          capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert done.returncode == 0, done.stderr[-2000:]
    assert "countable with the fitted curves" in done.stdout
    assert ctem.open_run(tmp_path / "qs" / "run-fitted").info["complete"] is True
