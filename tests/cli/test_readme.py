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


def command_paths(parser: argparse.ArgumentParser) -> set[tuple[str, ...]]:
    """Every command a user can name: sub-commands, and a command's modes (``profile table``,
    ``jig compare``: an optional positional's choices)."""
    paths: set[tuple[str, ...]] = set()

    def walk(here: argparse.ArgumentParser, path: tuple[str, ...]) -> None:
        subs = subparsers(here)
        if not subs and path:
            paths.add(path)
            for action in here._actions:
                if not action.option_strings and action.choices and action.nargs == "?":
                    paths.update((*path, str(choice)) for choice in action.choices)
        for name, sub in subs.items():
            walk(sub, (*path, name))

    walk(parser, ())
    return paths


def test_the_table_has_a_row_for_every_sub_command_and_mode(parser) -> None:
    paths = command_paths(parser)
    prefixes = {path[:n] for path in paths for n in range(1, len(path) + 1)}
    listed = set()
    for words in table_commands():
        path: tuple[str, ...] = ()
        while words and (*path, words[0]) in prefixes:
            path = (*path, words.pop(0))
        listed.add(path)
    missing = paths - listed
    assert not missing, sorted(missing)
    assert ("jig", "free") in listed and ("profile", "table") in listed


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


#: Placeholders of the README's commands, each with a value the parser accepts.
PLACEHOLDERS = {
    "RUN": "runs/x",
    "DIR": "out",
    "NAME": "tron1",
    "FILE": "robot.urdf",
    "N": "100",
    "DIR/NAME.json": "out/tron1.json",
    "DIR/tron1-stairs.xml": "out/tron1-stairs.xml",
}


def as_command(code: str) -> list[str]:
    """A README command as argv: optional ``[...]`` parts kept, ``a|b`` as ``a``, placeholders
    given values, an option with ``...`` for its value left out."""
    words = shlex.split(code.replace("\\|", "|").replace("[", " ").replace("]", " "))[1:]
    argv: list[str] = []
    for word in words:
        if word == "...":
            argv.pop()
            continue
        word = word.split("|")[0]
        argv.append(PLACEHOLDERS.get(word, word))
    return argv


def readme_commands() -> list[str]:
    """Every ``ctbc`` command the README gives: the table's first cells and the bash blocks."""
    found = []
    for line in section("Commands").splitlines():
        if line.startswith("| `ctbc"):
            found += re.findall(r"`(ctbc [^`]+)`", line.split(" | ")[0])
    for block in bash_blocks(README):
        found += [line.split("#")[0].strip() for line in block if line.startswith("ctbc ")]
    found += re.findall(r"`(ctbc train [^`]+)`", section("Training"))
    return found


def test_every_command_the_readme_gives_parses(parser, capsys) -> None:
    # Options, their values' types and choices, sub-commands: what a user types is accepted.
    commands = readme_commands()
    assert len(commands) >= 35
    for code in commands:
        try:
            parser.parse_args(as_command(code))
        except SystemExit as done:
            if done.code != 0 or "--help" not in code:  # --help prints and exits 0
                pytest.fail(f"{code!r}: {capsys.readouterr().err.strip()}")


def test_the_demo_section_says_what_the_demo_does() -> None:
    from ctbc_hybrid.commands import demo

    text = section("The main command")
    # The stages in the demo's order, as its lines name them.
    said = [name for group in re.findall(r"\*\*(.+?)\*\*", text) for name in group.split(", ")]
    assert said == list(demo.STAGES.values())
    heights = ", ".join(f"{100 * h:g}" for h in demo.DEMO_HEIGHTS[:-1])
    assert f"({heights} and {100 * demo.DEMO_HEIGHTS[-1]:g} cm, {demo.DEMO_EVAL_ENVS} envs" in text
    assert f"{100 * demo.DEMO_STEP:g} cm step" in text and f"`{demo.DEMO_POLICY}`" in text
    source = Path(demo.__file__).read_text()
    for name in re.findall(r"`(?:ctbc-demo/)?(demo\w*\.\w+)`", text):
        assert f'"{name}"' in source, name  # every file the README names is one the demo writes
    assert len(re.findall(r"`(?:ctbc-demo/)?(demo\w*\.\w+)`", text)) == 5


def test_what_ships_and_the_recipes_are_what_the_readme_says() -> None:
    from learning.policies import policy_dir

    training = section("Training")
    recipes = sorted(p.name for p in (ROOT / "learning" / "recipes").glob("*.toml"))
    assert sorted(re.findall(r"`([\w-]+\.toml)`", training)) == recipes
    policies = ROOT / "learning" / "policies"
    shipped = sorted(p.name for p in policies.iterdir() if (p / "checkpoint.pt").is_file())
    said = re.findall(r"`([\w-]+)`", training.split("What ships:")[1].split(";")[0])
    assert sorted(said) == shipped and all(policy_dir(name) for name in said)


def test_the_layout_names_folders_that_exist() -> None:
    (block,) = re.findall(r"## Layout\n\n```\n(.*?)```", README, re.S)
    folders = re.findall(r"^(\S+)/\s", block, re.M)
    assert len(folders) >= 7
    for folder in folders:
        assert (ROOT / folder).is_dir(), folder
