"""The ``ctbc`` command line: one parser, one sub-command module per job.

Every user error (a :class:`models.errors.CtbcError`, a bad argument, an unwritable path) ends
with one line on stderr and exit status 2, never a traceback.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from typing import NoReturn

from ctbc_hybrid import __version__
from ctbc_hybrid.commands import (
    bench,
    compare,
    demo,
    deploy,
    evaluate,
    export,
    jig,
    model,
    play,
    profile,
    recipe,
    results,
    ship,
    terrain,
    train,
)
from models.errors import CtbcError

EXIT_USER_ERROR = 2


class OneLineParser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose errors are one line (no usage block)."""

    def error(self, message: str) -> NoReturn:
        """Print ``prog: error: message (see --help)`` and exit 2."""
        self.exit(EXIT_USER_ERROR, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    """The full ``ctbc`` parser with every sub-command."""
    parser = OneLineParser(
        prog="ctbc",
        description=(
            "Contact-triggered blind climbing for wheeled bipeds: robot and terrain models, "
            "lift instructions, training and evaluation."
        ),
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"ctbc-hybrid {__version__}")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=OneLineParser)
    commands.required = True
    first = (model, profile, jig, terrain, recipe, train, evaluate, export, deploy, compare, demo)
    for module in first:
        module.register(commands)
    ship.register(commands)
    bench.register(commands)
    play.register(commands)
    results.register(commands)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``ctbc`` script; returns the exit status."""
    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    args = parser.parse_args(argv)
    args.argv = argv
    try:
        return int(args.handler(args) or 0)
    except CtbcError as exc:
        print(f"ctbc {args.command}: error: {exc}", file=sys.stderr)
    except OSError as exc:
        print(f"ctbc {args.command}: error: {exc.strerror or exc}: {exc.filename}", file=sys.stderr)
    return EXIT_USER_ERROR


if __name__ == "__main__":
    sys.exit(main())
