"""``ctem demo`` end to end on small grids: every stage runs and the report holds its parts."""

import subprocess
import sys

from ctem.countability import load_countability


def test_demo_runs_the_whole_loop_on_small_grids(tmp_path):
    out = tmp_path / "demo"
    proc = subprocess.run([sys.executable, "-m", "ctem.cli", "demo", "--out", str(out), "--grid", "256",
                           "--bootstrap", "10"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr[-2000:]
    report = (out / "report.md").read_text()
    for part in ("## 1. Calibration surfaces", "## 2. Calibration", "## 3. Recovered curves",
                 "## 4. The loop closed", "ctem count"):
        assert part in report
    # packages hold no truth; counts come from the packages only
    for name in ("terra-alta", "terra-alta-saturated", "mare-nostrum"):
        assert sorted(p.name for p in (out / "packages" / name).iterdir()) == ["dem.tif", "surface.json"]
        assert (out / "runs" / name / "truth.csv").is_file()
        assert (out / "counts" / f"counts-image-counter-{name}.csv").is_file()
    params = load_countability(out / "calibration" / "countability.toml")
    assert 0 < params.threshold <= 1
    assert (out / "loop" / "terra-alta-fitted" / "truth.csv").is_file()
