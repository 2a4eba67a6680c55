"""The ``ctbc`` command line: one parser, one sub-command module per job.

Every user error (a :class:`models.errors.CtbcError`, a bad argument, an unwritable path) ends
with one line on stderr and exit status 2, never a traceback.

``ctbc COMMAND ...`` imports only that command's module (:data:`COMMANDS`), so a command answers
a bad argument or ``--help`` without loading the others' dependencies (torch, MuJoCo, CasADi);
``ctbc --help`` loads them all to list them.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence
from typing import NoReturn

from ctbc_hybrid import __version__
from ctbc_hybrid.commands.common import DefaultsHelpFormatter
from models.errors import CtbcError

EXIT_USER_ERROR = 2

#: Every command and the module under ``ctbc_hybrid.commands`` that registers it, in the order
#: ``ctbc --help`` lists them.
COMMANDS = {
    "model": "model",
    "profile": "profile",
    "jig": "jig",
    "terrain": "terrain",
    "recipe": "recipe",
    "train": "train",
    "eval": "evaluate",
    "export": "export",
    "deploy": "deploy",
    "compare": "compare",
    "demo": "demo",
    "ship": "ship",
    "bench": "bench",
    "play": "play",
    "results": "results",
}


class OneLineParser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose errors are one line (no usage block)."""

    def error(self, message: str) -> NoReturn:
        """Print ``prog: error: message (see --help)`` and exit 2."""
        self.exit(EXIT_USER_ERROR, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The ``ctbc`` parser with every sub-command, or with command ``only`` alone.

    Each (sub-)command without a description of its own gets its one-line help as one, each
    required option's help ends with "(required)", and every command's help shows the defaults
    that are values (:class:`~ctbc_hybrid.commands.common.DefaultsHelpFormatter`: none for
    None, False or []).
    """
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
    names = list(COMMANDS) if only is None else [only]
    for module in dict.fromkeys(COMMANDS[name] for name in names):
        importlib.import_module(f"ctbc_hybrid.commands.{module}").register(commands)
    _complete_help(parser)
    return parser


def _complete_help(parser: argparse.ArgumentParser) -> None:
    """Descriptions from the one-line helps and "(required)" on required options, recursively."""
    for action in parser._actions:
        if action.required and action.option_strings and action.help:
            if "(required)" not in action.help:
                action.help = f"{action.help} (required)"
        if not isinstance(action, argparse._SubParsersAction):
            continue
        helps = {choice.dest: choice.help for choice in action._choices_actions}
        for name, sub in action.choices.items():
            if sub.formatter_class in (
                argparse.HelpFormatter,
                argparse.ArgumentDefaultsHelpFormatter,
            ):
                sub.formatter_class = DefaultsHelpFormatter
            text = helps.get(name)
            if not sub.description and text:
                sub.description = (
                    text[0].upper() + text[1:] + ("" if text.endswith((".", "?", "!")) else ".")
                )
            _complete_help(sub)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``ctbc`` script; returns the exit status."""
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser(argv[0] if argv and argv[0] in COMMANDS else None)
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
