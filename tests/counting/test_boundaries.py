"""The pure parts of the plugin import neither napari nor Qt (style guide A.1, F.27)."""

import subprocess
import sys


def test_pure_counting_modules_do_not_import_qt_or_napari():
    code = ("import sys, counting, counting.session, counting.io, counting.geometry, "
            "counting.hillshade, ctem.commands.count; "
            "bad = [m for m in ('napari', 'qtpy', 'PyQt6', 'magicgui', 'vispy') if m in sys.modules]; "
            "print(','.join(bad))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""


def test_the_manifest_is_valid_and_points_at_existing_callables():
    from importlib.resources import files

    from npe2 import PluginManifest

    manifest = PluginManifest.from_file(files("counting") / "napari.yaml")
    assert manifest.name == "ctem-calibration"        # npe2 requires the distribution's name
    ids = {c.id: c.python_name for c in manifest.contributions.commands}
    assert set(ids) == {"ctem-calibration.get_reader", "ctem-calibration.widget",
                        "ctem-calibration.sample"}
    import importlib

    for python_name in ids.values():
        module, attr = python_name.split(":")
        assert callable(getattr(importlib.import_module(module), attr))
    assert manifest.contributions.readers[0].accepts_directories
