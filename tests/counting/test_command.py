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


def test_a_second_process_for_the_same_counter_is_refused(package, capsys):
    """Another process holds ann's session: `ctem count` for ann stops with one line and
    status 2; one for bob passes the check (its window would open)."""
    import os
    import subprocess
    from pathlib import Path

    from ctem.commands.count import check_args

    root = Path(__file__).resolve().parents[2]
    holder = subprocess.Popen(
        [sys.executable, "-c",
         "import sys, time\n"
         "from counting.io import load_package\n"
         "from counting.session import CountingSession\n"
         "pkg = load_package(sys.argv[1])\n"
         "s = CountingSession.open(pkg.surface, 'ann', pkg.directory)\n"
         "print('ready', flush=True)\n"
         "time.sleep(120)\n", str(package)],
        stdout=subprocess.PIPE, text=True, cwd=root, env={**os.environ, "PYTHONPATH": str(root)})
    try:
        assert holder.stdout.readline().strip() == "ready"
        assert main(["count", str(package), "--counter", "ann"]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1
        assert err.endswith(f"lock file {package / 'counts-ann.lock'})")
        assert f"--counter: ann already has this package open in another window (pid {holder.pid}" in err
        args = type("Args", (), {"pkg_dir": str(package), "counter": "bob", "pixel_size_m": None})()
        check_args(args)                                     # another counter: not refused
    finally:
        holder.kill()
        holder.wait(timeout=30)
    check_args(type("Args", (), {"pkg_dir": str(package), "counter": "ann",
                                 "pixel_size_m": None})())   # its process gone: the lock is stale
