"""The ``ctem`` command line: one entry point, one module per subcommand.

Each subcommand lives in ``ctem/commands/<name>.py`` and defines
``register(subparsers)``, which adds its parser and sets ``func=run``. A subcommand
whose module does not exist is simply absent. Bad input raises
:class:`ctem.errors.UserError`; ``main`` prints its one line on stderr and returns 2
(``--debug`` shows the traceback instead). argparse's own usage errors also exit 2.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import re
import sys

from ctem import __version__
from ctem.errors import UserError

#: Subcommands in the order ``ctem --help`` lists them (interfaces.md).
COMMANDS = ("demo", "scale", "targets", "run", "sandbox", "ensemble", "package", "count",
            "detect", "match", "fit", "rplot", "study", "validate")


#: Library parameters whose flag is not their name with dashes (command -> parameter -> flag).
PARAMETER_FLAGS = {
    "fit": {"num_bootstrap": "--bootstrap"},
    "match": {"run_dir": "--truth", "surfaces": "--truth", "counts_files": "--counts"},
    "scale": {"final_diameter_m": "--crater-diameter", "crater_diameter_m": "--crater-diameter"},
    "package": {"out_dir": "--out", "run_dir": "RUN_DIR"},
    "run": {"out_dir": "--out"},
    "sandbox": {"out_dir": "--out", "crater_density_per_m2": "--crater-density"},
    "ensemble": {"num_workers": "--workers", "out_dir": "--out"},
    "validate": {"out_dir": "--out"},
    "demo": {"out_dir": "--out"},
}
#: Unit suffixes a parameter carries and its flag may not (``velocity_m_s`` -> ``--velocity``).
_UNIT_SUFFIX = re.compile(r"_(m|m_s|m_s2|m2|kg_m3|deg|pa|s)$")


def flag_message(message: str, command: str | None, parser: argparse.ArgumentParser | None) -> str:
    """Name the command's flag where a library message names a Python parameter.

    Library errors start with the parameter (``"num_bootstrap: must be >= 0"``); the
    command line shows its option instead (``"--bootstrap: must be >= 0"``): the
    parameter's name with dashes if the subcommand has that option (also without a
    unit suffix), else :data:`PARAMETER_FLAGS`. Other messages are returned unchanged.

    Examples
    --------
    >>> flag_message("num_bootstrap: must be >= 0 (got -1)", "fit", None)
    '--bootstrap: must be >= 0 (got -1)'
    """
    head, sep, rest = message.partition(":")
    if not sep or not head.isidentifier():
        return message
    options = set()
    if parser is not None:
        options = {o for a in parser._actions for o in a.option_strings if o.startswith("--")}
    for name in (head, _UNIT_SUFFIX.sub("", head)):
        flag = "--" + name.replace("_", "-")
        if flag in options:
            return flag + sep + rest
    flag = PARAMETER_FLAGS.get(command, {}).get(head)
    return flag + sep + rest if flag else message


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line on stderr and exit status 2."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {' '.join(message.split())}\n")


def available_commands() -> list[str]:
    """Names of the subcommands whose modules exist in this installation."""
    found = []
    for name in COMMANDS:
        try:
            importlib.import_module(f"ctem.commands.{name}")
        except ModuleNotFoundError as exc:
            if exc.name != f"ctem.commands.{name}":
                raise
            continue
        found.append(name)
    return found


def build_parser() -> argparse.ArgumentParser:
    """Build the ``ctem`` parser with every available subcommand."""
    parser = _Parser(
        prog="ctem",
        description="CTEM: cratered-terrain simulation, blind crater counting and countability "
        "calibration (Minton, Richardson & Fassett 2015).",
    )
    parser.add_argument("--version", action="version", version=f"ctem {__version__}")
    parser.add_argument("--debug", action="store_true", help="show tracebacks for errors")
    parser.add_argument("-v", "--verbose", action="store_true", help="log progress details")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name in available_commands():
        importlib.import_module(f"ctem.commands.{name}").register(sub)
    return parser


def _subparser(parser: argparse.ArgumentParser, name: str):
    """The parser of subcommand `name` (None if there is none)."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return action.choices.get(name)
    return None


def main(argv: list[str] | None = None) -> int:
    """Run ``ctem`` with `argv` (default ``sys.argv[1:]``) and return the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    if not getattr(args, "func", None):
        parser.print_help()
        return 0 if args.command is None else 2
    try:
        return int(args.func(args) or 0)
    except UserError as exc:
        if args.debug:
            raise
        sub = _subparser(parser, args.command)
        print(f"ctem {args.command}: error: {flag_message(str(exc), args.command, sub)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"ctem {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
