"""Every complete ``ctbc`` command that ``docs/`` records still parses (issue 20 item 10).

A command in backticks with a placeholder (``...``, ``|``, ``[``, upper-case names such as RUN)
is a pattern, not a command, and is left out; the rest must be accepted by today's parser
(options, choices, sub-commands). Running them is not tested: most name run folders of their day.
"""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import pytest

from ctbc_hybrid.cli import build_parser

DOCS = Path(__file__).resolve().parents[2] / "docs"


def _commands() -> list[tuple[str, str]]:
    found = []
    for md in sorted(DOCS.rglob("*.md")):
        for text in re.findall(r"`(ctbc [^`]+)`", md.read_text()):
            try:
                words = shlex.split(text)[1:]
            except ValueError:  # an unbalanced quote: prose, not a command
                continue
            pattern = any(
                w in ("...", "…")
                or "|" in w
                or "[" in w
                or w.startswith("$")
                or re.fullmatch(r"[A-Z][A-Z_.]*", w)
                for w in words
            )
            if not pattern:
                found.append((md.relative_to(DOCS).as_posix(), text))
    return sorted(set(found))


COMMANDS = _commands()
#: History whose syntax is gone, each with where the doc says so. The minutes-budget
#: ``ctbc compare`` was replaced by comparisons through recipes (EXPERIMENTS run 24).
REMOVED = {
    "ctbc compare ablations --instruction cosine --seeds 1 --minutes 15 --out runs/cmp-abl\n"
    "--init-from checkpoints/tron1-f2-s0": "EXPERIMENTS.md run 13",
}


def test_the_docs_record_commands() -> None:
    assert len(COMMANDS) >= 20
    assert set(REMOVED) <= {c for _, c in COMMANDS}, "a REMOVED command left the docs"


@pytest.mark.parametrize(("doc", "command"), COMMANDS, ids=[c for _, c in COMMANDS])
def test_a_recorded_command_parses_today(doc: str, command: str, capsys) -> None:
    parser = build_parser()
    try:
        parser.parse_args(shlex.split(command)[1:])
        assert command not in REMOVED, f"{command!r} parses again: take it out of REMOVED"
    except SystemExit:
        err = capsys.readouterr().err
        # A command named without its required arguments (``ctbc eval``, prose) is a mention.
        if command in REMOVED:
            return
        if "the following arguments are required" not in err:
            pytest.fail(f"{doc}: `{command}` no longer parses: {err.strip().splitlines()[-1]}")
