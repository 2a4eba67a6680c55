"""The README's claims that a test can check: Python version, set-up and test commands, the
command table, the demo's stage lines (``test_demo.py``) and bad input (``test_cli.py``)."""

from __future__ import annotations

import argparse
import importlib.metadata
import re
import shlex
import tomllib
from pathlib import Path

import pytest

from ctbc_hybrid.cli import COMMANDS, build_parser

ROOT = Path(__file__).resolve().parents[2]
README = (ROOT / "README.md").read_text()


def section(title: str) -> str:
    """The README's text under ``## title``, up to the next ``## ``."""
    start = README.index(f"\n## {title}\n")
    end = README.find("\n## ", start + 1)
    return README[start : end if end > 0 else None]


def bash_blocks(text: str) -> list[list[str]]:
    """The lines of each ```bash block in ``text``."""
    return [block.strip().splitlines() for block in re.findall(r"```bash\n(.*?)```", text, re.S)]


def version(text: str) -> tuple[int, ...]:
    return tuple(int(part) for part in text.split("."))


def test_the_python_version_is_the_same_and_true_everywhere() -> None:
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())
    floor = re.fullmatch(r">=(\d+\.\d+)", project["project"]["requires-python"])
    assert floor, project["project"]["requires-python"]
    (said,) = re.findall(r"Python (\d+\.\d+) or newer", section("Set-up"))
    assert said == floor.group(1)
    assert project["tool"]["ruff"]["target-version"] == "py" + said.replace(".", "")
    assert project["tool"]["mypy"]["python_version"] == said
    # True: every pinned package installed here at its pin accepts that floor (numpy 2.4.6 needs
    # >= 3.11, so "3.10+" would be false), and at least numpy's floor is checked.
    checked = []
    for line in (ROOT / "constraints.txt").read_text().splitlines():
        pin = re.fullmatch(r"([A-Za-z0-9_.-]+)==(\S+)", line.strip())
        if not pin:
            continue
        try:
            meta = importlib.metadata.metadata(pin.group(1))
        except importlib.metadata.PackageNotFoundError:
            continue
        needs = re.search(r">=\s*(\d+\.\d+)", meta.get("Requires-Python") or "")
        if meta["Version"].split("+")[0] == pin.group(2).split("+")[0] and needs:
            assert version(needs.group(1)) <= version(said), (pin.group(1), needs.group(1))
            checked.append(pin.group(1))
    assert "numpy" in checked


def test_ci_runs_the_readmes_set_up_and_test_commands() -> None:
    # .ci/run writes the README's commands out; they must stay the same lines, in order.
    ci = [
        line.replace("pip install -q ", "pip install ")
        for line in (ROOT / ".ci" / "run").read_text().splitlines()
        if line and not line.startswith(("#", "set ", "cd ", "export "))
    ]
    set_up = bash_blocks(section("Set-up"))[0]
    (test,) = bash_blocks(section("Tests"))
    assert ci == [*set_up, *test]
    assert "--index-url https://download.pytorch.org/whl/cpu" in section("Set-up")


def table_commands() -> list[list[str]]:
    """Every `ctbc ...` command of the README's command table, as its words."""
    rows = [line for line in section("Commands").splitlines() if line.startswith("| `ctbc")]
    assert rows
    commands = []
    for row in rows:
        first = row.split(" | ")[0]
        for code in re.findall(r"`(ctbc [^`]+)`", first):
            commands.append(shlex.split(code.replace("\\|", "|"))[1:])
    return commands


def subparsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    found = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    return dict(found[0].choices) if found else {}


@pytest.fixture(scope="module")
def parser() -> argparse.ArgumentParser:
    return build_parser()


def test_every_command_in_the_table_exists_with_its_flags_and_a_description(parser) -> None:
    for words in table_commands():
        here, path = parser, []
        while words and words[0] in subparsers(here):
            path.append(words[0])
            here = subparsers(here)[words.pop(0)]
        assert path, words
        assert not subparsers(here), f"ctbc {' '.join(path)} needs a sub-command"
        assert here.description and len(here.description) > 20, path
        options = {flag for action in here._actions for flag in action.option_strings}
        for word in words:
            flag = word.strip("[]").split("=")[0]
            if flag.startswith("--"):
                assert flag in options, f"ctbc {' '.join(path)} has no {flag}"


def test_the_table_has_every_command_of_ctbc_help(parser) -> None:
    listed = {words[0] for words in table_commands()}
    assert set(subparsers(parser)) == set(COMMANDS) <= listed
    # Each row is one line of the table (no essay in a cell).
    for line in section("Commands").splitlines():
        if line.startswith("| `ctbc"):
            assert len(line) <= 250, line


def test_every_command_and_sub_command_has_a_description_and_help_per_flag(parser) -> None:
    def walk(here: argparse.ArgumentParser, path: list[str]) -> None:
        for name, sub in subparsers(here).items():
            assert sub.description, [*path, name]
            help_text = sub.format_help()
            assert "(default: None)" not in help_text, [*path, name]
            walk(sub, [*path, name])

    walk(parser, [])
    train = subparsers(parser)["train"]
    for action in train._actions:
        assert action.help, action.option_strings  # every flag of ctbc train is explained
    text = train.format_help()
    assert "(required)" in text.split("--out OUT", 2)[2].split("\n  --", 1)[0]
    assert "--seed SEED" in text and "(default 0" in text


def test_each_command_alone_builds_the_same_help_as_in_the_full_parser(parser) -> None:
    # ctbc COMMAND imports only COMMAND's module; its help is the one ctbc --help leads to.
    for name in ("demo", "train", "eval"):
        alone = subparsers(build_parser(only=name))
        assert list(alone) == [name]
        assert alone[name].format_help() == subparsers(parser)[name].format_help()
