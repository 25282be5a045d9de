"""``ctem match`` and ``ctem fit`` end to end, bad input (exit 2, one line), and
``calibration.calibrate`` (the call ctem demo makes)."""

import json

import numpy as np
import pandas as pd
import pytest

from calibration import calibrate
from calibration.synthetic import oracle_counts
from ctem.cli import main
from ctem.countability import PAPER, load_countability
from ctem.io import write_counts
from tests.calibration.planted import truth_table, write_run


@pytest.fixture
def two_surfaces(tmp_path):
    rng = np.random.default_rng(7)
    runs, counts = [], []
    for i in range(2):
        truth = truth_table(1500, rng)
        truth.loc[:9, "r_d"] = np.nan  # unmeasured craters: ignored and reported
        meta = write_run(tmp_path / f"run{i}", truth, surface_id=f"surface-{i}")
        table = pd.concat([oracle_counts(truth, meta, PAPER, rng=rng, counter=name) for name in ("ann", "ben")])
        write_counts(tmp_path / f"counts{i}.csv", table)
        runs.append(tmp_path / f"run{i}")
        counts.append(tmp_path / f"counts{i}.csv")
    return tmp_path, runs, counts


def test_match_then_fit_from_the_command_line(two_surfaces, capsys):
    tmp, runs, counts = two_surfaces
    argv = ["match", "--out", str(tmp / "m.csv"), "--summary", str(tmp / "s.json")]
    for r in runs:
        argv += ["--truth", str(r)]
    for c in counts:
        argv += ["--counts", str(c)]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "surface-0" in out and "Cohen kappa" in out
    summary = json.loads((tmp / "s.json").read_text())
    assert {(s["surface_id"], s["counter"]) for s in summary["surfaces"]} == {
        (f"surface-{i}", c) for i in range(2) for c in ("ann", "ben")}
    assert main(["fit", str(tmp / "m.csv"), "--out", str(tmp / "c.toml"), "--plots", str(tmp / "plots"),
                 "--bootstrap", "5", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["ignored"]["unmeasured"] == 2 * 2 * 10  # 10 NaN rows per surface, per counter
    params = load_countability(tmp / "c.toml")
    assert params.threshold == 0.5
    assert sorted(p.name for p in (tmp / "plots").iterdir()) == [
        "calibration_depth_ratio.png", "calibration_p_score.png", "calibration_shape_deviation.png"]
    assert main(["fit", str(tmp / "m.csv"), "--out", str(tmp / "t.toml"), "--bootstrap", "0",
                 "--threshold", "total"]) == 0
    assert load_countability(tmp / "t.toml").threshold == pytest.approx(data["threshold_total"], abs=0.05)


@pytest.mark.parametrize("mutate, message", [
    (lambda t: t.drop(columns=["y_m"]), "lacks column"),
    (lambda t: t.assign(diameter_m=t.diameter_m / 1000.0), "km"),
    (lambda t: t.assign(surface_id="elsewhere"), "matches no run given"),
    (lambda t: t.assign(x_m=np.where(np.arange(len(t)) == 3, np.nan, t.x_m)), "NaN"),
])
def test_match_bad_input_exits_2_with_one_line(two_surfaces, capsys, mutate, message):
    tmp, runs, counts = two_surfaces
    bad = mutate(pd.read_csv(counts[0]))
    bad.to_csv(tmp / "bad.csv", index=False)
    code = main(["match", "--truth", str(runs[0]), "--counts", str(tmp / "bad.csv"), "--out", str(tmp / "m.csv")])
    err = capsys.readouterr().err
    assert code == 2 and message in err and len(err.strip().splitlines()) == 1


def test_fit_bad_input_exits_2(tmp_path, capsys):
    pd.DataFrame({"surface_id": ["s"], "crater_id": [1]}).to_csv(tmp_path / "m.csv", index=False)
    assert main(["fit", str(tmp_path / "m.csv"), "--out", str(tmp_path / "c.toml")]) == 2
    assert "lacks column" in capsys.readouterr().err
    assert main(["fit", str(tmp_path / "m.csv"), "--out", str(tmp_path / "c.toml"), "--bootstrap", "-1"]) == 2


def test_calibrate_writes_everything_the_demo_needs(two_surfaces):
    tmp, runs, counts = two_surfaces
    stages = []
    report = calibrate(runs, counts, tmp / "out", rng=np.random.default_rng(1), num_bootstrap=5,
                       progress=lambda stage, done, total: stages.append(stage))
    for key in ("matches", "countability", "report"):
        assert report[key].is_file()
    assert len(report["figures"]) == 3 and all(f.is_file() for f in report["figures"])
    assert {"read", "match", "bootstrap"} <= set(stages)
    assert "paper Table 1" in report["markdown"] and "| surface-1 | ben |" in report["markdown"]
    assert load_countability(report["countability"]) == report["params"].__class__(
        **{**report["params"].to_dict(), "source": str(report["countability"])})
