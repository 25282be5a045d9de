"""The Sinus Medii check (ctem validate): Gault's points, the binned R, the report's
level, quarters and verdict, and the command's run directory."""

import json

import numpy as np
import pytest

from ctem.cli import main
from ctem.config import CountabilityConfig, TallyConfig
from ctem.errors import UserError
from ctem.sandbox import sinus_medii_config
from ctem.validate import binned_r, gault_points, quarter_means, sinus_medii_report, validate_sinus_medii

#: Gault's R in the five bins, read off datasets/SinusMedii-data-binned.dat by hand.
GAULT_R = (0.056639270366641098, 0.044794827628773327, 0.063170608314923285, 0.056739961798065119,
           0.065618414323169352)


def test_gault_points_are_one_per_bin_and_their_mean_is_the_issues_0_057():
    pts = gault_points()
    assert [p["gault_r"] for p in pts] == pytest.approx(GAULT_R, rel=1e-12)
    assert pts[0]["bin_low_m"] == pytest.approx(1000 * 2**-6.5) and pts[-1]["bin_high_m"] == pytest.approx(62.5)
    assert np.mean(GAULT_R) == pytest.approx(0.0574, abs=5e-5)


def test_binned_r_by_hand():
    area = 1.0e6
    # 10 craters of 20 m (bin 15.63-22.10 m) and 4 of 50 m (44.19-62.5 m)
    r, n = binned_r([20.0] * 10 + [50.0] * 4 + [5.0, 100.0], area)
    assert n.tolist() == [0, 10, 0, 0, 4]
    w1 = 1000 * (2**-5.5 - 2**-6)
    w4 = 1000 * (2**-4 - 2**-4.5)
    assert r[1] == pytest.approx(20.0**3 * 10 / (area * w1), rel=1e-12)
    assert r[4] == pytest.approx(50.0**3 * 4 / (area * w4), rel=1e-12)
    assert r[0] == r[2] == r[3] == 0.0


def test_report_level_is_the_last_half_and_the_verdict_follows_the_band():
    # R_10_60 rises over the first half, then sits at 0.06 with a small scatter
    rng = np.random.default_rng(3)
    levels = np.concatenate([np.linspace(0.01, 0.06, 20), 0.06 + 0.002 * rng.standard_normal(20)])
    series = [(i * 100, np.full(5, v), np.ones(5, int), i * 100) for i, v in enumerate(levels)]
    rep = sinus_medii_report(series, [20.0] * 10, 1e6, 4000)
    assert rep["R_10_60"] == pytest.approx(levels[20:].mean(), rel=1e-12)
    assert rep["verdict"] == "within" and rep["band"] == pytest.approx([0.0574 * 0.7, 0.0574 * 1.3], rel=2e-3)
    assert rep["settled"] is True
    q = quarter_means(levels)
    assert [x["num_tallies"] for x in q] == [10, 10, 10, 10]
    assert q[3]["mean"] == pytest.approx(levels[30:].mean())
    # a level still climbing is not settled
    climbing = [(i, np.full(5, 0.004 * i), np.ones(5, int), i) for i in range(40)]
    rep = sinus_medii_report(climbing, [20.0], 1e6, 40)
    assert rep["settled"] is False and rep["verdict"] == "above"


def test_validate_writes_a_run_directory_with_the_comparison(tmp_path):
    cfg = sinus_medii_config(grid=48, num_impacts=3000, seed=2)
    cfg = cfg.replace(tally=TallyConfig(cadence=300, min_cadence=300, adaptive=False))
    rep = validate_sinus_medii(cfg, tmp_path / "v", progress=False)
    on_disk = json.loads((tmp_path / "v" / "validation.json").read_text())
    assert on_disk["R_10_60"] == pytest.approx(rep["R_10_60"])
    assert rep["num_tallies"] == 9 and len(rep["quarters"]) == 4
    assert json.loads((tmp_path / "v" / "run.json").read_text())["complete"] is True
    assert (tmp_path / "v" / "validation.png").stat().st_size > 1000
    with pytest.raises(UserError, match="^countability.mode"):
        validate_sinus_medii(cfg.replace(countability=CountabilityConfig(mode="measure")), tmp_path / "m")


def test_the_command_refuses_a_bad_grid_with_one_line(tmp_path, capsys):
    assert main(["validate", "sinus-medii", "--grid", "3", "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--grid" in err[0]


def test_the_papers_2000_grid_makes_a_valid_config_of_over_a_billion_impacts():
    """The paper's 2000^2 Sinus Medii test (an option of ctem validate) has four times the
    impacts of the 1000^2 default, 1.86e9 (1.24e9 at the first exposure): more than the 1e9
    that num_impacts once allowed (the command then stopped at once with a range error)."""
    default, paper = sinus_medii_config(grid=1000), sinus_medii_config(grid=2000)
    assert paper.impactors.num_impacts > 10**9
    # the same exposure over four times the area (the largest size, side / 200, moves the count by 1e-4)
    assert paper.impactors.num_impacts / default.impactors.num_impacts == pytest.approx(4.0, rel=1e-3)


def test_the_commands_summary_says_whether_the_level_has_settled(tmp_path, capsys):
    """The one line a user reads after the run names the verdict and whether the level settled,
    with the last two quarters when it did not (the run's quarters are in validation.json)."""
    args = ["validate", "sinus-medii", "--grid", "48", "--num-impacts", "3000", "--seed", "2", "--no-progress"]
    assert main(args + ["--out", str(tmp_path / "v")]) == 0
    line = capsys.readouterr().out.strip().splitlines()[-1]
    rep = json.loads((tmp_path / "v" / "validation.json").read_text())
    q3, q4 = (f"{q['mean']:.4f}" for q in rep["quarters"][2:])
    assert f"R_10_60 = {rep['R_10_60']:.3f}" in line and rep["verdict"] in line
    assert ("level settled" in line) if rep["settled"] else (f"level not settled (quarters 3-4: {q3} -> {q4})" in line)


def test_an_interrupted_test_resumed_writes_the_report_of_an_uninterrupted_one(tmp_path, monkeypatch):
    """The test checkpoints every tenth of its run and keeps its tally series on disk: a run
    stopped between two checkpoints (here by an interrupt at the 50th of its tallies,
    after the checkpoint of the 40th) and continued with resume gives validation.json
    byte for byte; the tallies made after the checkpoint are dropped and made again."""
    import ctem.validate as v
    from ctem.sandbox import SINUS_MEDII_NUM_TALLIES, SINUS_MEDII_TALLIES_PER_CHECKPOINT

    cfg = sinus_medii_config(grid=48, num_impacts=4000, seed=2)
    assert cfg.output.checkpoint_every == cfg.tally.cadence * SINUS_MEDII_TALLIES_PER_CHECKPOINT == 400
    whole = validate_sinus_medii(cfg, tmp_path / "whole", progress=False)
    # the series holds the tallies during the run, all but the final one
    assert whole["num_tallies"] == SINUS_MEDII_NUM_TALLIES - 1
    assert len(v.read_series(tmp_path / "whole" / v.SERIES_NAME)) == SINUS_MEDII_NUM_TALLIES - 1

    calls = {"n": 0}
    binned = v.binned_r

    def interrupted(*args):
        calls["n"] += 1
        if calls["n"] == 50:
            raise KeyboardInterrupt
        return binned(*args)

    monkeypatch.setattr(v, "binned_r", interrupted)
    with pytest.raises(KeyboardInterrupt):
        validate_sinus_medii(cfg, tmp_path / "cut", progress=False)
    monkeypatch.setattr(v, "binned_r", binned)
    cut = tmp_path / "cut"
    assert not (cut / "run.json").exists() and (cut / "checkpoint.npz").is_file()
    assert len(v.read_series(cut / v.SERIES_NAME)) == 49  # 9 of them after the checkpoint
    with pytest.raises(UserError, match="^out_dir: .* is not empty"):
        validate_sinus_medii(cfg, cut, progress=False)
    # continued by the command, as a user would (the same arguments and --resume)
    assert main(["validate", "sinus-medii", "--grid", "48", "--num-impacts", "4000", "--seed", "2",
                 "--out", str(cut), "--resume", "--no-progress"]) == 0
    assert (cut / "validation.json").read_bytes() == (tmp_path / "whole" / "validation.json").read_bytes()
    assert (cut / v.SERIES_NAME).read_bytes() == (tmp_path / "whole" / v.SERIES_NAME).read_bytes()
    # the series is a run file: an overwrite replaces it with the rest
    validate_sinus_medii(sinus_medii_config(grid=48, num_impacts=600, seed=3), cut, overwrite=True, progress=False)
    assert json.loads((cut / "run.json").read_text())["complete"] is True


def test_resume_refuses_a_directory_it_cannot_continue_with_one_line(tmp_path, capsys):
    cfg = sinus_medii_config(grid=48, num_impacts=600, seed=2)
    with pytest.raises(UserError, match="^resume: .* holds no checkpoint"):
        validate_sinus_medii(cfg, tmp_path / "new", resume=True, progress=False)
    # a ctem run of the preset's config has a checkpoint but no tally series
    from ctem.run import CHECKPOINT_NAME, simulate

    simulate(cfg, out_dir=tmp_path / "plain", stop_after=300, progress=False)
    assert (tmp_path / "plain" / CHECKPOINT_NAME).is_file()
    with pytest.raises(UserError, match="^resume: .* holds no validation_series.json"):
        validate_sinus_medii(cfg, tmp_path / "plain", resume=True, progress=False)
    args = ["validate", "sinus-medii", "--grid", "48", "--num-impacts", "600", "--out", str(tmp_path / "x")]
    with pytest.raises(SystemExit) as exc:
        main(args + ["--resume", "--overwrite"])
    assert exc.value.code == 2 and "--overwrite: not allowed with argument --resume" in capsys.readouterr().err
