"""``ctem demo`` end to end on small grids: every stage runs, and what the report and the files
say agrees with the runs, the counts and the fitted curves (each checked against its source)."""

import re
import subprocess
import sys
import tomllib

import numpy as np
import pandas as pd
import pytest


def _table_row(report, first_cell):
    """The cells of the report's table row that starts with `first_cell`."""
    for line in report.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if line.startswith("|") and cells[0] == first_cell:
            return cells
    raise AssertionError(f"no table row {first_cell!r} in report.md")


def _fitted_curves(path):
    """p_d and p_sigma of a countability file, written from MRF15 Eqs. 15-16 (not ctem's code):
    p_d = c0 + c1 R_d + c2 R_d^2 between zero_below and one_above (0 below, 1 above), p_sigma =
    c0 + c1 R_sigma between one_below and zero_above (1 below, 0 above)."""
    f = tomllib.loads(path.read_text())
    d, s = f["depth_ratio"], f["shape_deviation"]

    def p_d(r):
        c0, c1, c2 = d["coefficients"]
        return np.where(r <= d["zero_below"], 0.0, np.where(r >= d["one_above"], 1.0,
                                                             np.clip(c0 + c1 * r + c2 * r * r, 0, 1)))

    def p_sigma(r):
        c0, c1 = s["coefficients"]
        return np.where(r <= s["one_below"], 1.0, np.where(r >= s["zero_above"], 0.0,
                                                            np.clip(c0 + c1 * r, 0, 1)))

    return p_d, p_sigma, d, s, f["score"]["threshold"]


@pytest.mark.slow  # the whole demo: about 80 s
def test_demo_runs_the_whole_loop_on_small_grids(tmp_path):
    out = tmp_path / "demo"
    proc = subprocess.run([sys.executable, "-m", "ctem.cli", "demo", "--out", str(out), "--grid", "256",
                           "--bootstrap", "10"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr[-2000:]
    report = (out / "report.md").read_text()
    for part in ("## 1. Calibration surfaces", "## 2. Calibration", "## 3. Recovered curves",
                 "## 4. The loop closed", "ctem count"):
        assert part in report
    # packages hold no truth; counts come from the packages only; the report's surface table
    # gives the runs' own crater numbers and the counters' own mark numbers
    for name in ("terra-alta", "terra-alta-saturated", "mare-nostrum"):
        assert sorted(p.name for p in (out / "packages" / name).iterdir()) == ["dem.tif", "surface.json"]
        truth = pd.read_csv(out / "runs" / name / "truth.csv")
        marks = pd.read_csv(out / "counts" / f"counts-image-counter-{name}.csv")
        row = _table_row(report, name)
        assert (int(row[4]), int(row[5])) == (len(truth), len(marks)), name
        assert len(marks) > 0

    # The fitted curves are probabilities: continuous at their clamps (0 at zero_below and 1
    # at one_above for p_d; 1 at one_below and 0 at zero_above for p_sigma), monotone between.
    p_d, p_sigma, d, s, threshold = _fitted_curves(out / "calibration" / "countability.toml")
    c0, c1, c2 = d["coefficients"]
    for r, want in ((d["zero_below"], 0.0), (d["one_above"], 1.0)):
        assert c0 + c1 * r + c2 * r * r == pytest.approx(want, abs=1e-9)
    for r, want in ((s["one_below"], 1.0), (s["zero_above"], 0.0)):
        assert s["coefficients"][0] + s["coefficients"][1] * r == pytest.approx(want, abs=1e-9)
    r = np.linspace(d["zero_below"], d["one_above"], 201)
    assert np.all(np.diff(p_d(r)) >= 0)
    r = np.linspace(s["one_below"], s["zero_above"], 201)
    assert np.all(np.diff(p_sigma(r)) <= 0)
    assert threshold == 0.5  # the paper's, kept in the file

    # The fit explains the counts: its Brier score beats that of the best constant probability
    # (the counted fraction f of the fitted craters: Brier f (1 - f)).
    calib = pd.read_json(out / "calibration" / "calibration.json", typ="series")
    m = pd.read_csv(out / "calibration" / "matches.csv")
    measured = np.isfinite(m.r_d) & np.isfinite(m.r_sigma)
    fitted = m[m.in_range & ~m.erased & m.status.isin(["matched", "missed"]) & measured]
    num, num_counted = (int(x) for x in re.search(r"(\d+) craters \((\d+) counted\)",
                                                  calib["params"]["source"]).groups())
    assert (len(fitted), int(fitted.counted.sum())) == (num, num_counted)
    frac = num_counted / num
    assert calib["brier_score"] < frac * (1 - frac)

    # The loop closed: the engine's last run used the fitted file (its p_d, p_sigma are the
    # fitted curves at each crater's R_d, R_sigma), and the report gives its countable total.
    t = pd.read_csv(out / "loop" / "terra-alta-fitted" / "truth.csv")
    live = t[np.isfinite(t.r_d) & np.isfinite(t.r_sigma)]
    assert len(live) > 100
    np.testing.assert_allclose(live.p_d, p_d(live.r_d.to_numpy()), atol=1e-6)
    np.testing.assert_allclose(live.p_sigma, p_sigma(live.r_sigma.to_numpy()), atol=1e-6)
    np.testing.assert_array_equal(t.countable, (np.minimum(t.p_d, t.p_sigma) >= threshold) & ~t.erased)
    assert _table_row(report, "fitted")[1:] == [str(len(t)), str(int(t.countable.sum()))]
    for name in ("terra-alta", "terra-alta-saturated", "mare-nostrum"):
        assert f"](runs/{name}/rplot.png)" in report
        assert (out / "runs" / name / "rplot.png").stat().st_size > 1000

