"""Hostile inputs (issue 13): every fault gives exit 2 and one line naming the file and the fault.

Each case was first reproduced as a traceback, a hang, a silent acceptance or a wrong
message, then fixed. Count at the last run: 50 hostile inputs in 41 test items here
(18 bad configs for ``ctem run``; the 1e7 m crater through run and scale; 2 memory
refusals; a confidence of 1.5; a complex DEM; 2 incomplete runs; 4 match, 3 fit, 2
package and 1 rplot output paths; ENOSPC, EROFS and EACCES; ``--workers`` 0 and -3; 6
parameter/flag names; a subprocess; 2 loose countability types): all 50 pass.
tests/ctem/test_properties.py adds generated inputs (hypothesis, 6 properties x 120
examples) for the config, countability, counts, matches and truth readers, and
tests/calibration/test_hostile_calibration.py 10 hostile matches files and fit options.
"""

import errno
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from ctem import io
from ctem.cli import main
from ctem.config import check_memory, parse_config, run_memory_bytes
from ctem.countability import parse_countability
from ctem.errors import UserError

GRID = '[surface]\ngrid_size = 16\npixel_size_m = 1.0\n'


def one_line_error(argv, capsys) -> str:
    """Run ``ctem ARGV`` in process; assert exit 2 and one stderr line; return that line."""
    code = main([str(a) for a in argv])
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert code == 2, err
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


def complete_run(run_dir: Path, *, shape=(16, 16), n_craters=20, seed=3) -> Path:
    """A run directory as a complete ``ctem run`` leaves it: config.toml, dem.tif,
    surface.json, truth.csv and run.json with ``"complete": true``."""
    from tests.calibration.planted import truth_table, write_run

    rng = np.random.default_rng(seed)
    write_run(run_dir, truth_table(n_craters, rng, side_m=16.0), surface_id="s-hostile", n=shape[0])
    meta = json.loads((run_dir / "surface.json").read_text())
    meta["shape"] = list(shape)
    (run_dir / "surface.json").write_text(json.dumps(meta))
    io.write_dem(run_dir / "dem.tif", rng.normal(size=shape))
    (run_dir / "config.toml").write_text(GRID)
    (run_dir / "run.json").write_text(json.dumps({"complete": True}))
    return run_dir


# ------------------------------------------------------------- ctem run: config faults
@pytest.mark.parametrize("name, config, files, expected", [
    ("empty [[craters]] entry", GRID + "[[craters]]\n", {}, "craters[0].x_m: is required"),
    ("garbage production table", GRID + '[impactors]\npopulation = "tabulated"\nfile = "p.txt"\nnum_impacts = 5\n',
     {"p.txt": b"garbage here\n\x01 1 2\n"}, "impactors.file: "),
    ("production table out of order", GRID + '[impactors]\npopulation = "tabulated"\nfile = "p.txt"\nnum_impacts = 5\n',
     {"p.txt": b"1 1e-6\n0.5 1e-5\n"}, "strictly increasing"),
    ("one-column velocity file", GRID + '[impactors]\nmin_diameter_m = 0.1\nmax_diameter_m = 1.0\nnum_impacts = 5\n'
     'velocity = "file"\nvelocity_file = "v.txt"\n', {"v.txt": b"1000\n2000\n"}, "needs at least 2 rows of 2 columns"),
    ("non-UTF-8 velocity file", GRID + '[impactors]\nmin_diameter_m = 0.1\nmax_diameter_m = 1.0\nnum_impacts = 5\n'
     'velocity = "file"\nvelocity_file = "v.txt"\n', {"v.txt": b"1000 1\n\xff\xfe 2\n"}, "not UTF-8"),
    ("non-UTF-8 countability file", GRID + '[countability]\nfile = "cnt.toml"\n',
     {"cnt.toml": b"[score]\nthreshold = 0.5 # \xff\xfe\n"}, "not UTF-8"),
    ("countability coefficients a string", GRID + '[countability]\nfile = "cnt.toml"\n',
     {"cnt.toml": b'[depth_ratio]\ncoefficients = "123"\n'}, "depth_ratio.coefficients: must be an array of 3 numbers"),
    ("countability threshold a boolean", GRID + '[countability]\nfile = "cnt.toml"\n',
     {"cnt.toml": b"[score]\nthreshold = true\n"}, "score.threshold: must be a number (got True)"),
    ("countability file a folder", GRID + '[countability]\nfile = "sub"\n', {"sub/x": b""}, "is a folder"),
    ("grid_size a boolean", '[surface]\ngrid_size = true\n', {}, "surface.grid_size: must be an integer"),
    ("pixel_size_m a string", '[surface]\npixel_size_m = "6"\n', {}, "surface.pixel_size_m: must be a number"),
    ("class diameters with a string", GRID + '[impactors]\npopulation = "gault-steps"\nclass_diameters_m = [2.0, "1"]\n'
     'num_impacts = 3\n', {}, "impactors.class_diameters_m[1]: must be a number"),
    ("crater far off the grid", GRID + "[[craters]]\nx_m = 1e9\ny_m = 2.0\ndiameter_m = 4.0\n", {},
     "craters[0].x_m: must be in [0, 16) m"),
    ("negative crater position", GRID + "[[craters]]\nx_m = 2.0\ny_m = -1.0\ndiameter_m = 4.0\n", {},
     "craters[0].y_m: must be in [0, 16) m"),
    ("1e-30 m pixels", '[surface]\ngrid_size = 16\npixel_size_m = 1e-30\n', {}, "surface.pixel_size_m: must be >= 0.0001"),
    ("1e7 m crater by diameter", '[surface]\ngrid_size = 64\npixel_size_m = 1.0\n[[craters]]\nx_m = 10.0\ny_m = 10.0\n'
     'diameter_m = 1e7\n', {}, "craters[0].diameter_m: 1e+07 m is basin-sized"),
    ("config not UTF-8", "[surface]\ngrid_size = 16 # \udcff\n", {}, "not UTF-8"),
    ("config a folder", None, {"c.toml/x": b""}, "config: "),
])
def test_ctem_run_refuses_a_bad_config_in_one_line(tmp_path, capsys, name, config, files, expected):
    for rel, data in files.items():
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_bytes(data)
    cfg = tmp_path / "c.toml"
    if config is not None:
        cfg.write_bytes(config.encode("utf-8", "surrogateescape"))
    line = one_line_error(["run", cfg, "--out", tmp_path / "out", "--no-progress"], capsys)
    assert expected in line, line
    assert not (tmp_path / "out" / "truth.csv").exists()


def test_the_1e7_m_crater_names_the_config_key_not_a_flag(tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text('[surface]\ngrid_size = 64\npixel_size_m = 1.0\n[[craters]]\nx_m = 10.0\ny_m = 10.0\n'
                   'diameter_m = 1e7\n')
    line = one_line_error(["run", cfg, "--out", tmp_path / "out", "--no-progress"], capsys)
    assert "--thermal-profile" not in line and "craters[0].diameter_m" in line
    # the same basin through `ctem scale`, which has the option, names it
    line = one_line_error(["scale", "--crater-diameter", "1e7", "--velocity", "18000"], capsys)
    assert line.startswith("ctem scale: error: --thermal-profile: required")


def test_a_crater_inside_the_grid_and_below_basin_size_is_accepted():
    cfg = parse_config({"surface": {"grid_size": 16, "pixel_size_m": 1.0},
                        "craters": [{"x_m": 0.0, "y_m": 15.99, "diameter_m": 4.0}]})
    assert cfg.craters[0].y_m == 15.99


# -------------------------------------------------------------- memory, up front
def test_a_config_that_cannot_fit_in_memory_is_refused_naming_the_fields():
    cfg = parse_config({"surface": {"grid_size": 20000}, "tally": {"num_layers": 10}})
    # 20000^2 px x (16 B of grids + 10 layers x 13 B of tags) = 58.4 GB
    assert run_memory_bytes(cfg) == 20000**2 * (16 + 10 * 13) == 58_400_000_000
    with pytest.raises(UserError, match=r"surface.grid_size, tally.num_layers: .* 58.4 GB, more than the 32.0 GB"):
        check_memory(cfg, available_bytes=32_000_000_000)
    assert check_memory(cfg, available_bytes=64_000_000_000) == 58_400_000_000
    # with this machine's memory: 20000^2 and 64 layers needs 339 GB, more than any CI machine has
    with pytest.raises(UserError, match="339.2 GB"):
        check_memory(parse_config({"surface": {"grid_size": 20000}, "tally": {"num_layers": 64}}))
    assert check_memory(parse_config({"surface": {"grid_size": 64}})) == 64 * 64 * 146


# ------------------------------------------------------------------ readers
def test_read_counts_refuses_a_confidence_outside_0_1(tmp_path):
    rows = {"mark_id": [1, 2], "surface_id": ["s", "s"], "x_m": [1.0, 2.0], "y_m": [1.0, 2.0],
            "diameter_m": [3.0, 3.0], "counter": ["ann", "ann"], "created_utc": ["t", "t"]}
    pd.DataFrame({**rows, "confidence": [0.5, 1.5]}).to_csv(tmp_path / "c.csv", index=False)
    with pytest.raises(UserError, match=r"column confidence must be a number in \[0, 1\] \(row 2: 1.5\)"):
        io.read_counts(tmp_path / "c.csv")
    pd.DataFrame({**rows, "confidence": [0.5, None]}).to_csv(tmp_path / "c.csv", index=False)
    assert io.read_counts(tmp_path / "c.csv")["confidence"].iloc[0] == 0.5  # empty: no confidence given


def test_read_dem_refuses_a_complex_dem(tmp_path):
    import tifffile

    tifffile.imwrite(tmp_path / "dem.tif", np.full((8, 8), 1 + 2j, dtype=np.complex64))
    with pytest.raises(UserError, match="must hold real numbers"):
        io.read_dem(tmp_path / "dem.tif")


def test_read_truth_of_an_incomplete_run_says_so(tmp_path):
    run = complete_run(tmp_path / "run")
    assert len(io.read_truth(run)) == 20
    (run / "run.json").write_text(json.dumps({"num_craters": 20}))  # written by a writer that died
    with pytest.raises(UserError, match='incomplete .*"complete": true.*--resume or --overwrite'):
        io.read_truth(run)
    (run / "run.json").unlink()
    with pytest.raises(UserError, match=r"incomplete \(no run.json\): rerun with --resume or --overwrite"):
        io.read_truth(run / "truth.csv")


# --------------------------------------------------------------- output paths
@pytest.fixture
def match_inputs(tmp_path):
    """A complete run and a counts file for ``ctem match``."""
    from calibration.synthetic import oracle_counts
    from ctem.countability import PAPER

    run = complete_run(tmp_path / "run", n_craters=40)
    truth = io.read_truth(run)
    meta = io.read_surface_json(run / "surface.json")
    io.write_counts(tmp_path / "counts.csv", oracle_counts(truth, meta, PAPER, rng=np.random.default_rng(1),
                                                             counter="ann"))
    return tmp_path, run, tmp_path / "counts.csv"


@pytest.mark.parametrize("out, expected", [
    ("run/truth.csv", "--out: {tmp}/run/truth.csv lies inside the run directory"),
    ("counts.csv", "--out: {tmp}/counts.csv is also an input"),
    ("adir", "--out: {tmp}/adir is a folder"),
    ("afile/m.csv", "({tmp}/afile is not a folder)"),
])
def test_match_refuses_an_output_that_would_destroy_something(match_inputs, capsys, out, expected):
    tmp, run, counts = match_inputs
    (tmp / "adir").mkdir()
    (tmp / "afile").write_text("x")
    before = {p: p.read_bytes() for p in (run / "truth.csv", counts)}
    line = one_line_error(["match", "--truth", run, "--counts", counts, "--out", tmp / out], capsys)
    assert expected.format(tmp=tmp) in line, line
    assert {p: p.read_bytes() for p in before} == before


def test_fit_refuses_to_write_over_its_input_or_a_runs_config(match_inputs, capsys):
    tmp, run, counts = match_inputs
    assert main(["match", "--truth", str(run), "--counts", str(counts), "--out", str(tmp / "m.csv")]) == 0
    capsys.readouterr()
    before = (tmp / "m.csv").read_bytes(), (run / "config.toml").read_bytes()
    assert "is also an input" in one_line_error(["fit", tmp / "m.csv", "--out", tmp / "m.csv"], capsys)
    assert "inside the run directory" in one_line_error(["fit", tmp / "m.csv", "--out", run / "config.toml"], capsys)
    (tmp / "plots.png").write_text("x")
    line = one_line_error(["fit", tmp / "m.csv", "--out", tmp / "c.toml", "--plots", tmp / "plots.png"], capsys)
    assert f"--plots: {tmp}/plots.png is a file, not a folder" in line
    assert ((tmp / "m.csv").read_bytes(), (run / "config.toml").read_bytes()) == before
    assert not (tmp / "c.toml").exists()


def test_package_out_a_file_and_a_non_square_package_is_named_by_both_sides(match_inputs, capsys):
    tmp, _, _ = match_inputs
    run = complete_run(tmp / "wide", shape=(150, 200))
    (tmp / "pkgfile").write_text("x")
    assert "is a file, not a folder" in one_line_error(["package", run, "--out", tmp / "pkgfile"], capsys)
    assert main(["package", str(run), "--out", str(tmp / "pkg")]) == 0
    out = capsys.readouterr().out
    assert "200x150 px" in out and "^2" not in out  # 200 columns x 150 rows
    (run / "run.json").unlink()
    assert "incomplete (no run.json)" in one_line_error(["package", run, "--out", tmp / "pkg2"], capsys)


def test_rplot_out_a_folder_is_refused_and_a_name_is_kept_as_given(tmp_path, capsys):
    pd.DataFrame({"diameter_m": [1000.0, 1500.0, 3000.0]}).to_csv(tmp_path / "cat.csv", index=False)
    (tmp_path / "figs").mkdir()
    line = one_line_error(["rplot", tmp_path / "cat.csv", "--area-m2", "1e7", "--out", tmp_path / "figs"], capsys)
    assert "--out: " in line and "is a folder" in line
    assert not (tmp_path / "figs.png").exists()
    assert main(["rplot", str(tmp_path / "cat.csv"), "--area-m2", "1e7", "--out", str(tmp_path / "fig")]) == 0
    assert (tmp_path / "fig").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and not (tmp_path / "fig.png").exists()


# ------------------------------------------------------- disks that refuse writes
def _failing_fdopen(err):
    real = os.fdopen

    class Failing:
        def __init__(self, fd, mode):
            self._fh = real(fd, mode)

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self._fh.close()

        def write(self, data):
            self._fh.write(data[: len(data) // 2])  # part written, then the disk is full
            raise OSError(err, os.strerror(err))

    return Failing


@pytest.mark.parametrize("err, words", [(errno.ENOSPC, "disk full writing"),
                                        (errno.EROFS, "read-only file system writing"),
                                        (errno.EACCES, "permission denied writing")])
def test_a_full_or_read_only_disk_gives_one_line_and_keeps_the_earlier_output(match_inputs, capsys, monkeypatch,
                                                                              err, words):
    tmp, run, counts = match_inputs
    argv = ["match", "--truth", run, "--counts", counts, "--out", tmp / "m.csv"]
    assert main([str(a) for a in argv]) == 0
    capsys.readouterr()
    earlier = (tmp / "m.csv").read_bytes()
    monkeypatch.setattr(os, "fdopen", _failing_fdopen(err))
    line = one_line_error(argv, capsys)
    assert f"{words} {tmp}/m.csv" in line
    assert (tmp / "m.csv").read_bytes() == earlier
    assert sorted(p.name for p in tmp.iterdir() if p.name.endswith(".tmp")) == []


def test_atomic_writes_honour_the_umask(tmp_path):
    old = os.umask(0o027)
    try:
        io.atomic_write_text(tmp_path / "a.txt", "x")
        assert io.current_umask() == 0o027
    finally:
        os.umask(old)
    assert (tmp_path / "a.txt").stat().st_mode & 0o777 == 0o640  # 0o666 & ~0o027, not mkstemp's 0o600


# ------------------------------------------------------------------- ensemble
@pytest.mark.parametrize("workers", ["0", "-3"])
def test_ensemble_refuses_zero_or_negative_workers_instead_of_hanging(tmp_path, capsys, workers):
    (tmp_path / "c.toml").write_text(GRID)
    line = one_line_error(["ensemble", tmp_path / "c.toml", "--runs", "1", "--out", tmp_path / "e",
                           "--workers", workers], capsys)
    assert f"--workers: must be in [1, 4096] (got {workers})" in line
    assert not (tmp_path / "e").exists()


# ------------------------------------------------------ library names, CLI flags
def test_library_errors_name_parameters_and_the_command_line_names_flags(tmp_path, capsys):
    from calibration import curves, match

    rng = np.random.default_rng(0)
    with pytest.raises(UserError, match=r"^method: must be one of"):
        curves.fit_countability(np.linspace(0, 1, 20), np.full(20, -1.0), np.arange(20) % 2 == 0, rng=rng,
                                method="x")
    with pytest.raises(UserError, match=r"^num_bootstrap: must be >= 0"):
        curves.fit_countability(np.linspace(0, 1, 20), np.full(20, -1.0), np.arange(20) % 2 == 0, rng=rng,
                                num_bootstrap=-1)
    with pytest.raises(UserError, match=r"^position_tolerance: "):
        match.check_tolerances(0.0, 1.4)
    with pytest.raises(UserError, match=r"^run_dir: "):
        match.load_surface(tmp_path / "nowhere")
    line = one_line_error(["match", "--truth", tmp_path / "nowhere", "--counts", tmp_path / "c.csv",
                           "--out", tmp_path / "m.csv"], capsys)
    assert line.startswith("ctem match: error: --truth: ")
    line = one_line_error(["match", "--truth", tmp_path, "--counts", tmp_path / "c.csv", "--out",
                           tmp_path / "m.csv", "--diameter-factor", "9"], capsys)
    assert line.startswith("ctem match: error: --diameter-factor: must be in (1, 4]")


def test_no_library_message_names_a_flag():
    """Outside the command layer (and the lead's ctem/run, ctem/sandbox.py), no UserError
    message starts with a flag."""
    import re

    root = Path(__file__).resolve().parents[2]
    offenders = []
    for folder in ("ctem", "calibration"):
        for path in sorted((root / folder).rglob("*.py")):
            rel = path.relative_to(root).as_posix()
            if rel.startswith(("ctem/commands/", "ctem/cli.py", "ctem/run/", "ctem/sandbox.py")):
                continue
            for i, line in enumerate(path.read_text().splitlines(), 1):
                if re.search(r"""UserError\(f?["']--""", line):
                    offenders.append(f"{rel}:{i}")
    assert offenders == []


def test_a_subprocess_shows_no_traceback(tmp_path):
    (tmp_path / "c.toml").write_text(GRID + "[[craters]]\n")
    out = subprocess.run([sys.executable, "-m", "ctem.cli", "run", str(tmp_path / "c.toml"), "--out",
                          str(tmp_path / "o"), "--no-progress"], capture_output=True, text=True)
    assert out.returncode == 2 and out.stderr.count("\n") == 1 and "Traceback" not in out.stderr


def test_countability_toml_types_are_strict():
    with pytest.raises(UserError, match=r"shape_deviation.coefficients\[1\]: must be a number \(got True\)"):
        parse_countability({"shape_deviation": {"coefficients": [0.1, True]}})
    with pytest.raises(UserError, match="score.threshold: must be a number"):
        parse_countability({"score": {"threshold": "0.5"}})
    assert parse_countability({"score": {"threshold": 1}}).threshold == 1.0
