"""tests/conftest.py's CI rule: on CI a skipped GUI test, or a test module skipped because an
import is missing, fails; elsewhere both still skip. Checked by running small test files with
the repository's own conftest (pytest's ``pytester``), with and without ``CI=true``."""

import pathlib

import pytest

pytest_plugins = ["pytester"]

CONFTEST = (pathlib.Path(__file__).parent / "conftest.py").read_text(encoding="utf-8")
FILES = {
    # napari missing, the way a GUI test meets it
    "test_gui_skip": """
import pytest

@pytest.mark.gui
def test_widget():
    pytest.importorskip("no_such_module_napari_stand_in")
""",
    # the module-level importorskip of tests/counting/test_widget.py
    "test_module_skip": """
import pytest

pytest.importorskip("no_such_module_napari_stand_in")

def test_widget():
    pass
""",
    # a skip that is not about the GUI stays a skip on CI
    "test_plain_skip": """
import pytest

def test_other():
    pytest.skip("not a GUI test")
""",
}


@pytest.mark.parametrize("ci, failed, skipped", [("true", 2, 1), ("", 0, 3)])
def test_gui_and_import_skips_fail_on_ci_only(pytester, monkeypatch, ci, failed, skipped):
    monkeypatch.setenv("CI", ci)
    pytester.makeconftest(CONFTEST)
    pytester.makeini("[pytest]\nmarkers =\n    gui: napari widget tests\n")
    pytester.makepyfile(**FILES)
    result = pytester.runpytest("-p", "no:cacheprovider", "--continue-on-collection-errors")
    outcomes = result.parseoutcomes()
    # a module that fails to collect is counted under "errors"
    assert outcomes.get("failed", 0) + outcomes.get("errors", 0) + outcomes.get("error", 0) == failed
    assert outcomes.get("skipped", 0) == skipped
    assert outcomes.get("passed", 0) == 0
