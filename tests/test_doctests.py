"""The ``>>>`` examples of every module's docstrings run as tests (scikit-image's runnable
docstrings), one test per module: ctem, calibration, and counting's modules that load no Qt.

A module whose top level imports napari, qtpy, magicgui or PyQt (the counting widget and
panel) is left out: their examples would need a display, and the GUI tests cover them.
"""

import ast
import doctest
import importlib
import pathlib

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
PACKAGES = ("ctem", "calibration", "counting")
QT_MODULES = ("napari", "qtpy", "magicgui", "PyQt5", "PyQt6", "PySide2", "PySide6")


def _imports_qt(tree):
    """Whether a module's top level (outside functions) imports a Qt or napari module."""
    for node in tree.body:
        names = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = [node.module]
        if any(n.split(".")[0] in QT_MODULES for n in names):
            return True
    return False


def _modules_with_examples():
    out = []
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            text = path.read_text(encoding="utf-8")
            if ">>> " not in text or _imports_qt(ast.parse(text)):
                continue
            parts = path.relative_to(ROOT).with_suffix("").parts
            out.append(".".join(parts[:-1] if parts[-1] == "__init__" else parts))
    return out


MODULES = _modules_with_examples()


def test_the_examples_are_found():
    # about a hundred examples in some twenty-five modules; the Qt modules are not among them
    assert len(MODULES) >= 20
    assert "ctem.surface" in MODULES and "calibration.curves" in MODULES
    assert not any(m in MODULES for m in ("counting._widget", "counting._panel"))


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    module = importlib.import_module(name)
    tests = [t for t in doctest.DocTestFinder().find(module, name) if t.examples]
    assert tests, f"{name}: no examples found although its source has '>>> '"
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS)
    report = []
    for test in tests:
        runner.run(test, out=report.append)
    assert runner.failures == 0, "".join(report)
