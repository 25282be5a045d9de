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
