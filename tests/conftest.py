"""Shared fixtures: a seeded Generator (the only entropy in tests); on CI, no silent GUI skips."""

import os

import numpy as np
import pytest


@pytest.fixture
def rng():
    """A numpy Generator seeded with a constant, so every test is reproducible."""
    return np.random.default_rng(20151115)


def on_ci() -> bool:
    """True where the environment says CI (``.ci/run`` -> ``make test`` with ``CI=true``)."""
    return os.environ.get("CI", "").strip().lower() in ("1", "true", "yes")


def _skip_reason(longrepr) -> str:
    return str(longrepr[2] if isinstance(longrepr, tuple) and len(longrepr) == 3 else longrepr)


# On CI `make test` installs napari and Xvfb, so a GUI test that skips (napari missing, no
# display, an importorskip) means the GUI was not tested: fail instead. Elsewhere the skip stays.
@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    report = outcome.get_result()
    if on_ci() and report.skipped and item.get_closest_marker("gui") is not None:
        report.outcome = "failed"
        report.longrepr = (f"GUI test skipped on CI ({_skip_reason(report.longrepr)}); "
                           "CI installs napari and must run it")


@pytest.hookimpl(hookwrapper=True)
def pytest_make_collect_report(collector):
    outcome = yield
    report = outcome.get_result()
    # a module-level pytest.importorskip (tests/counting/test_widget.py) skips the whole file
    if on_ci() and report.skipped and "could not import" in _skip_reason(report.longrepr):
        report.outcome = "failed"
        report.longrepr = (f"{collector.nodeid}: skipped on CI ({_skip_reason(report.longrepr)}); "
                           "CI installs the test extras and must run it")
