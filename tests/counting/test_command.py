"""``ctem count``: argument validation, and the viewer it builds (without an event loop)."""

import sys

import pytest

from counting._sample_data import make_sample_package
from ctem.cli import main


@pytest.fixture
def package(tmp_path):
    return make_sample_package(tmp_path / "pkg")


def test_help_exits_zero(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["count", "--help"])
    assert exc.value.code == 0
    assert "--counter" in capsys.readouterr().out


def test_a_run_directory_is_refused_with_one_line(package, capsys):
    (package / "truth.csv").write_text("crater_id\n1\n")
    assert main(["count", str(package), "--counter", "ann"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert "engine run directory (it holds truth.csv); counting is blind" in err


def test_missing_package_and_bad_counter(tmp_path, package, capsys):
    assert main(["count", str(tmp_path / "nowhere"), "--counter", "ann"]) == 2
    assert "does not exist" in capsys.readouterr().err
    assert main(["count", str(package), "--counter", "a b"]) == 2
    assert "counter: a name is required" in capsys.readouterr().err


def test_counter_required_without_a_display(package, capsys, monkeypatch):
    monkeypatch.setattr(sys, "platform", "linux")
    for var in ("DISPLAY", "WAYLAND_DISPLAY", "QT_QPA_PLATFORM"):
        monkeypatch.delenv(var, raising=False)
    assert main(["count", str(package)]) == 2
    assert "--counter: required when no display is available" in capsys.readouterr().err


def test_napari_not_installed_is_a_user_error(package, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "napari", None)      # makes `import napari` fail
    assert main(["count", str(package), "--counter", "ann"]) == 2
    assert "napari: not installed" in capsys.readouterr().err


def test_a_bare_dem_needs_pixel_size(tmp_path, capsys):
    import numpy as np

    from ctem import io as ctem_io

    dem = tmp_path / "site.tif"
    ctem_io.write_dem(dem, np.zeros((8, 8)))
    assert main(["count", str(dem), "--counter", "ann"]) == 2
    assert "--pixel-size-m: site.tif has no surface.json" in capsys.readouterr().err


@pytest.mark.gui
def test_run_builds_the_viewer_with_the_session(package, make_napari_viewer, monkeypatch):
    napari = pytest.importorskip("napari")
    viewers = []

    def fake_viewer(**kwargs):
        viewers.append(make_napari_viewer())
        return viewers[-1]

    monkeypatch.setattr(napari, "Viewer", fake_viewer)
    monkeypatch.setattr(napari, "run", lambda *a, **k: None)
    assert main(["count", str(package), "--counter", "ann"]) == 0
    (viewer,) = viewers
    assert "crater marks" in viewer.layers
    assert (package / "counts-ann.csv").exists()
