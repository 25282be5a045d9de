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
import sys

from ctem import __version__
from ctem.errors import UserError

#: Subcommands in the order ``ctem --help`` lists them (interfaces.md).
COMMANDS = ("demo", "scale", "targets", "run", "sandbox", "ensemble", "package", "count",
            "detect", "match", "fit", "rplot")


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
        print(f"ctem {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"ctem {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
