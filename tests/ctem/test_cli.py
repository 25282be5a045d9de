"""The ctem entry point: help, version, one-line errors with exit 2."""

import subprocess
import sys

from ctem import __version__
from ctem.cli import COMMANDS, available_commands, main


def run_ctem(*args):
    return subprocess.run([sys.executable, "-m", "ctem.cli", *args], capture_output=True, text=True)


def test_help_lists_every_available_subcommand():
    out = run_ctem("--help")
    assert out.returncode == 0
    for name in available_commands():
        assert name in out.stdout
    assert set(available_commands()) <= set(COMMANDS)


def test_version():
    out = run_ctem("--version")
    assert out.returncode == 0 and __version__ in out.stdout


def test_unknown_subcommand_is_exit_2_one_line():
    out = run_ctem("no-such-command")
    assert out.returncode == 2
    assert len(out.stderr.strip().splitlines()) == 1
    assert "Traceback" not in out.stderr


def test_main_without_command_prints_help(capsys):
    assert main([]) == 0
    assert "usage: ctem" in capsys.readouterr().out


import pytest  # noqa: E402

GOOD = '[surface]\ngrid_size = 16\npixel_size_m = 1.0\n[target]\npreset = "lunar-hard-rock"\n'


@pytest.mark.parametrize("text, expected", [
    ('[surface]\ngrid_size = 16\npixel_sise_m = 1.0\n', "unknown key 'pixel_sise_m' (did you mean 'pixel_size_m'?)"),
    ('[surface]\ngrid_size = 16\npixel_size_m = -1.0\n', "surface.pixel_size_m: must be > 0.0"),
    (GOOD + '[countability]\nfile = "no-such-countability.toml"\n',
     "countability.file: file 'no-such-countability.toml' does not exist"),
    (None, "does not exist"),
])
def test_ctem_run_bad_config_is_exit_2_and_one_clear_line(tmp_path, text, expected):
    cfg = tmp_path / "c.toml"
    if text is not None:
        cfg.write_text(text)
    out = run_ctem("run", str(cfg), "--out", str(tmp_path / "out"), "--no-progress")
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in out.stderr
    assert expected in lines[0]
    assert not (tmp_path / "out" / "truth.csv").exists()
