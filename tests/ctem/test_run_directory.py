"""Run directories are never overwritten or mixed; they are complete or visibly incomplete.

Each finding of the reliability review is reproduced here: a second run into a used
folder, stale files after an overwrite, two writers at once, a kill during the final
writes, orphan temporaries, and readers of an incomplete directory.
"""

import contextlib
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from ctem import io
from ctem.cli import main
from ctem.config import parse_config
from ctem.errors import UserError
from ctem.run import LOCK_NAME, RunDirectory, open_run, run_config

SMALL = {
    "surface": {"grid_size": 48, "pixel_size_m": 1.0},
    "target": {"preset": "ctem-lunar"},
    "impactors": {"population": "power-law", "size_of": "crater", "slope": 2.0, "min_diameter_m": 1.0,
                  "max_diameter_m": 10.0, "num_impacts": 300, "velocity": "fixed"},
    "tally": {"cadence": 100},
    "run": {"seed": 5, "progress": False},
}


def small(seed=5, **extra):
    return parse_config({**SMALL, "run": {"seed": seed, "progress": False}, **extra})


def files_of(folder):
    return sorted(p.relative_to(folder).as_posix() for p in folder.rglob("*") if p.is_file())


def test_a_second_run_into_a_used_folder_is_refused_and_changes_nothing(tmp_path):
    out = tmp_path / "run"
    run_config(small(), out)
    before = {f: (out / f).read_bytes() for f in files_of(out)}
    with pytest.raises(UserError, match=r"^out_dir: .* is not empty") as err:
        run_config(small(seed=6), out)
    assert "\n" not in str(err.value)
    assert {f: (out / f).read_bytes() for f in files_of(out)} == before


def test_the_command_refuses_a_used_folder_with_one_line(tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text(textwrap.dedent("""
        [surface]
        grid_size = 48
        pixel_size_m = 1.0
        [target]
        preset = "ctem-lunar"
        [impactors]
        population = "power-law"
        size_of = "crater"
        slope = 2.0
        min_diameter_m = 1.0
        max_diameter_m = 10.0
        num_impacts = 200
        velocity = "fixed"
    """))
    out = tmp_path / "run"
    assert main(["run", str(cfg), "--out", str(out), "--no-progress"]) == 0
    capsys.readouterr()
    assert main(["run", str(cfg), "--out", str(out), "--no-progress", "--seed", "9"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "not empty" in err[0]
    # an explicit overwrite is the way in; the earlier run's extra files are gone
    (out / "snapshots").mkdir()
    (out / "snapshots" / "dem_0001.tif").write_bytes(b"stale")
    assert main(["run", str(cfg), "--out", str(out), "--no-progress", "--seed", "9", "--overwrite"]) == 0
    assert not (out / "snapshots").exists()
    assert json.loads((out / "run.json").read_text())["complete"] is True
    assert "seed = 9" in (out / "config.toml").read_text()
    # --out naming an existing file
    assert main(["run", str(cfg), "--out", str(cfg), "--no-progress"]) == 2
    assert "is a file" in capsys.readouterr().err


def test_overwrite_refuses_a_folder_holding_files_that_are_not_a_run(tmp_path):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "thesis.tex").write_text("years of work")
    with pytest.raises(UserError, match="thesis.tex"):
        run_config(small(), out, overwrite=True)
    assert (out / "thesis.tex").read_text() == "years of work"


def test_resume_needs_a_checkpoint_and_refuses_a_complete_run(tmp_path):
    out = tmp_path / "run"
    run_config(small(), out)
    with pytest.raises(UserError, match="complete run; nothing to resume"):
        run_config(small(), out, resume=True)
    with pytest.raises(UserError, match="no checkpoint"):
        run_config(small(), tmp_path / "empty", resume=True)


HOLD = """
import sys, time
from ctem.run import RunDirectory
with RunDirectory(sys.argv[1]):
    print("held", flush=True)
    time.sleep(60)
"""


def test_two_writers_of_one_folder_the_second_is_refused_and_a_dead_writers_lock_is_cleared(tmp_path):
    out = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-c", HOLD, str(out)], stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "held"
        with pytest.raises(UserError, match=rf"being written by process {proc.pid}"):
            run_config(small(), out)
        with pytest.raises(UserError, match="being written"):
            run_config(small(), out, overwrite=True)
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    assert (out / LOCK_NAME).exists()  # the killed writer left its lock file ...
    run_config(small(), out, overwrite=True)  # ... which the next writer clears
    assert not (out / LOCK_NAME).exists()
    assert json.loads((out / "run.json").read_text())["complete"] is True


class Killed(BaseException):
    """Stands for the process dying at a write (not an Exception: nothing may catch it)."""


@pytest.mark.parametrize("die_at", [0, 1, 2, 3, 5, 7, 8])
def test_a_kill_during_the_final_writes_leaves_a_visibly_incomplete_run_never_a_mix(tmp_path, monkeypatch,
                                                                                    die_at):
    out = tmp_path / "run"
    run_config(small(seed=1), out)
    old_truth = (out / "truth.csv").read_bytes()
    real = io.files.atomic_writer
    calls = []

    @contextlib.contextmanager
    def dying(path):
        path = Path(path)
        if len(calls) == die_at:
            # the temporary is half written, the rename never happens
            (path.parent / f".{path.name}.dead.tmp").write_bytes(b"half")
            raise Killed
        calls.append(path.name)
        with real(path) as fh:
            yield fh

    monkeypatch.setattr(io.files, "atomic_writer", dying)
    with pytest.raises(Killed):
        run_config(small(seed=2), out, overwrite=True)
    monkeypatch.setattr(io.files, "atomic_writer", real)
    assert not (out / "run.json").exists()
    assert (out / "truth.csv").read_bytes() != old_truth if (out / "truth.csv").exists() else True
    # every reader refuses it with one line (killed before its truth: there is none to read)
    from ctem.packaging import make_package

    refusal = "incomplete" if (out / "config.toml").exists() else "incomplete|no truth|not a run"
    for read in (open_run, io.read_truth, lambda d: make_package(d, tmp_path / "pkg")):
        with pytest.raises(UserError, match=refusal) as err:
            read(out)
        assert "\n" not in str(err.value)
    # the next writer leaves no orphan temporary and a complete run
    run_config(small(seed=2), out, overwrite=True)
    assert not [f for f in files_of(out) if f.endswith(".tmp")]
    assert open_run(out).info["complete"] is True


KILL = """
import sys
from ctem.config import parse_config
from ctem.run import run_config
cfg = parse_config({
    "surface": {"grid_size": 160, "pixel_size_m": 1.0}, "target": {"preset": "ctem-lunar"},
    "impactors": {"population": "power-law", "size_of": "crater", "slope": 2.0, "min_diameter_m": 1.0,
                  "max_diameter_m": 30.0, "num_impacts": 40000, "velocity": "fixed"},
    "output": {"checkpoint_every": 2000}, "run": {"seed": 3, "progress": False, "batch_size": 2000}})
run_config(cfg, sys.argv[1], resume=len(sys.argv) > 2)
"""


def test_sigkill_mid_run_then_resume_finishes_the_run(tmp_path):
    out = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-c", KILL, str(out)])
    deadline = time.time() + 240
    while not (out / "checkpoint.npz").exists() and time.time() < deadline and proc.poll() is None:
        time.sleep(0.2)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert (out / "checkpoint.npz").exists()
    assert not (out / "run.json").exists()
    with pytest.raises(UserError, match="incomplete"):
        open_run(out)
    # the resumed run is not the subject here (test_run checks its bytes); it must finish
    # and leave nothing of the killed writer behind
    done = subprocess.run([sys.executable, "-c", KILL.replace("40000", "6000"), str(out), "resume"],
                          capture_output=True, text=True)
    assert done.returncode != 0 and "different config" in done.stderr  # another config: refused
    subprocess.run([sys.executable, "-c", KILL, str(out), "resume"], check=True, timeout=600)
    res = open_run(out)
    assert res.info["num_impacts"] == res.info["num_craters"] + res.info["num_skipped"]
    assert not [f for f in files_of(out) if f.endswith(".tmp") or f.endswith(".lock")]


def test_a_truncated_or_text_checkpoint_gives_one_line(tmp_path):
    out = tmp_path / "run"
    run_config(small(), out)
    for content in (b"not a checkpoint\n", b"PK\x03\x04truncated"):
        (out / "checkpoint.npz").write_bytes(content)
        with pytest.raises(UserError, match=r"checkpoint: .* truncated or not a ctem checkpoint") as err:
            run_config(small(), out, resume=True)
        assert "\n" not in str(err.value)


def test_resume_and_overwrite_exclude_each_other(tmp_path):
    with pytest.raises(UserError, match="exclude"):
        RunDirectory(tmp_path, resume=True, overwrite=True)


def test_a_config_that_cannot_fit_in_memory_is_refused_before_the_folder_is_touched(tmp_path):
    huge = parse_config({**SMALL, "surface": {"grid_size": 20000, "pixel_size_m": 1.0},
                         "tally": {"num_layers": 10}})
    with pytest.raises(UserError, match=r"^surface.grid_size, tally.num_layers: .* needs at least"):
        run_config(huge, tmp_path / "run")
    assert not (tmp_path / "run").exists()


def test_run_json_timings_add_up_to_the_wall_time(tmp_path):
    t = run_config(small(), tmp_path / "run").info["timings_s"]
    parts = ("draw_scale", "form_tag", "tally", "diffusion", "io", "outputs", "plots", "other")
    assert sum(t[k] for k in parts) == pytest.approx(t["wall"], abs=1e-3 * len(parts))
    assert 0.0 <= t["compile"] <= t["wall"] and t["outputs"] > 0 and t["plots"] > 0
