"""``docs/RESULTS.md``: every results table and figure of the project, made by one command.

``ctbc results`` calls the same library functions as the commands that make each table alone
and writes one Markdown file (never edited by hand), its figures in a folder next to it
(``docs/RESULTS.md`` -> ``docs/results/*.png``) and ``RESULTS.json`` beside it with every number
the tables show. Sections:

1. the shipped policy under the paper protocol (:func:`learning.evaluation.evaluate`, as
   ``ctbc eval``), with the policy's ``provenance.json`` when its folder has one;
2. robustness: success with each of Table III's rows alone and with all rows but it
   (:func:`learning.evaluation.randomization_sensitivity`, as ``ctbc eval --dr-rows``);
3. flat-ground velocity tracking (:func:`learning.evaluation.evaluate_tracking`, as
   ``ctbc eval --protocol tracking``);
4. zero-shot transfer: the same policy on other robot presets (as ``ctbc eval --robot``),
   beside each robot's own policy where one is given or shipped under the robot's name;
5. the instruction methods on the jig per robot (as ``ctbc jig compare``);
6. the tables and figures of finished ``ctbc compare`` folders (``--compare DIR``).

Every part records the exact ``ctbc ...`` command that regenerates its table alone, its date
and its wall-clock; the file's top gives the machine. A missing piece (no shipped policy, no
``--compare``) becomes one ``not available: <reason>`` line under its heading.
"""

from __future__ import annotations

import dataclasses
import json
import os
import re
import shlex
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from functools import partial
from pathlib import Path
from typing import Any

from controllers.defaults import LIFT_MARGIN, PROTOCOL_SPEED, PROTOCOL_TREAD
from ctbc_hybrid.files import (
    copy_file_atomic,
    log_to_stderr,
    read_json_object,
    save_figure_atomic,
    write_text_atomic,
)
from ctbc_hybrid.provenance import PROVENANCE, file_sha256, provenance_markdown, read_provenance
from ctbc_hybrid.stored_results import StoredResults, policy_inputs
from ctbc_hybrid.value_lists import check_heights
from models.errors import InvalidValueError

#: Shipped policy evaluated when no ``--policy`` is given.
DEFAULT_POLICY = "tron1"
#: Default output file.
DEFAULT_OUT = Path("docs/RESULTS.md")
#: Step heights [m] and envs of the robustness section (each height: 2 x 12 + 2 evaluations).
SENSITIVITY_HEIGHTS = (0.10,)
SENSITIVITY_ENVS = 50
#: Robots the policy is tried on zero-shot, and at which step heights [m].
TRANSFER_ROBOTS = ("r0",)
TRANSFER_HEIGHTS = (0.05, 0.075)
#: Robots and step heights [m] of the jig (``0.05:0.25:0.025`` as ``ctbc jig compare --heights``).
JIG_ROBOTS = ("tron1", "r0")
JIG_HEIGHTS = tuple(round(0.05 + 0.025 * i, 10) for i in range(9))
#: Settings of ``ctbc jig compare`` the jig section uses (its defaults).
JIG_LEG, JIG_TREAD, JIG_SPEED, JIG_MARGIN = "L", PROTOCOL_TREAD, PROTOCOL_SPEED, LIFT_MARGIN
#: ``ctbc compare`` outputs a compare folder may hold, in the order shown.
COMPARE_KINDS = ("instructions", "ablations")

#: Section ids and headings, in file order.
SECTIONS = {
    "policy": "1. Shipped policy, paper protocol",
    "sensitivity": "2. Robustness by randomisation row",
    "tracking": "3. Flat-ground velocity tracking",
    "transfer": "4. Other robots: zero-shot, and their own policies",
    "jig": "5. Instruction comparison on the jig",
    "compare": "6. Training comparisons (ctbc compare)",
    "recipes": "7. Recipe runs by cumulative budget (ctbc recipe progress)",
}

Log = Callable[[str], None]


def _now() -> str:
    return datetime.now(UTC).isoformat(timespec="seconds")


def _ctbc(*parts: str) -> str:
    """A ``ctbc`` command line, quoted for a POSIX shell."""
    return "ctbc " + shlex.join(parts)


def _join(values: Sequence[float]) -> str:
    return ",".join(repr(float(v)) for v in values)


# --- settings and plan ------------------------------------------------------------------------


@dataclass(frozen=True)
class ResultsSettings:
    """What ``ctbc results`` computes and where it writes.

    Attributes:
        policy: ``--policy`` (run directory or shipped name); ``None``: the shipped
            :data:`DEFAULT_POLICY` when it ships, else the policy sections are not available.
        compare_dirs: ``ctbc compare`` folders to include.
        recipe_runs: Recipe run folders whose ``ctbc recipe progress`` report to include.
        envs: Protocol envs per height (and tracking envs per speed).
        heights: Step heights of section 1 [m].
        sensitivity_heights: Step heights of section 2 [m] (empty: the section is skipped).
        sensitivity_envs: Envs per height and case of section 2.
        speeds: Commanded speeds of section 3 [m/s].
        seed: Seed of every evaluation.
        transfer_robots: Presets of section 4.
        transfer_heights: Step heights of section 4 [m].
        own_policies: ``(robot, policy)`` pairs of section 4: a policy trained on that transfer
            robot, evaluated beside the zero-shot row; empty: each transfer robot's shipped
            policy of the same name, where there is one.
        jig_robots: Presets of section 5.
        jig_heights: Step heights of section 5 [m].
        out: The Markdown file (figures go to ``out.parent / out.stem.lower()``).
        command: The command line, recorded in the header.
        reuse: An earlier ``RESULTS.json`` whose evaluations are taken over where the same
            command ran on the same inputs (:mod:`ctbc_hybrid.stored_results`); ``None``:
            every table is computed.
    """

    policy: str | None = None
    compare_dirs: tuple[Path, ...] = ()
    recipe_runs: tuple[Path, ...] = ()
    envs: int = 100
    heights: tuple[float, ...] = ()
    sensitivity_heights: tuple[float, ...] = SENSITIVITY_HEIGHTS
    sensitivity_envs: int = SENSITIVITY_ENVS
    speeds: tuple[float, ...] = ()
    seed: int = 0
    transfer_robots: tuple[str, ...] = TRANSFER_ROBOTS
    transfer_heights: tuple[float, ...] = TRANSFER_HEIGHTS
    own_policies: tuple[tuple[str, str], ...] = ()
    jig_robots: tuple[str, ...] = JIG_ROBOTS
    jig_heights: tuple[float, ...] = JIG_HEIGHTS
    out: Path = DEFAULT_OUT
    command: str = ""
    reuse: Path | None = None


@dataclass
class Plan:
    """Validated settings: the loaded policy (or why not), the compare folders, the outputs.

    Attributes:
        settings: The settings.
        heights: Section 1 heights [m] (the paper's when none given).
        speeds: Section 3 speeds [m/s].
        jig_heights: Section 5 heights [m].
        policy: The loaded policy, or ``None``.
        policy_arg: The ``--policy`` value the commands name.
        policy_missing: Why there is no policy (when ``policy`` is ``None``).
        compare: Per compare folder: ``(dir, slug)``; figures are ``<slug>-compare_<kind>.png``.
        recipes: Per recipe run: ``(dir, slug)``; its figure is ``<slug>-progress.png``.
        own: Per transfer robot with its own policy: ``(policy argument, loaded policy)``.
        figures_dir: Folder of the figures.
        outputs: Every file this plan writes.
        stored: The ``--reuse`` file's numbers (empty without one).
    """

    settings: ResultsSettings
    heights: tuple[float, ...]
    speeds: tuple[float, ...]
    jig_heights: tuple[float, ...]
    policy: Any = None
    policy_arg: str = ""
    policy_missing: str = ""
    compare: list[tuple[Path, str]] = field(default_factory=list)
    recipes: list[tuple[Path, str]] = field(default_factory=list)
    own: dict[str, tuple[str, Any]] = field(default_factory=dict)
    figures_dir: Path = Path()
    outputs: dict[str, Path] = field(default_factory=dict)
    stored: StoredResults = field(default_factory=StoredResults)

    @property
    def json_path(self) -> Path:
        """``RESULTS.json`` next to the Markdown."""
        return self.settings.out.with_suffix(".json")


def _compare_slug(path: Path, seen: set[str]) -> str:
    slug = re.sub(r"[^A-Za-z0-9_.-]+", "-", path.resolve().name).strip("-.") or "compare"
    base, k = slug, 2
    while slug in seen:
        slug, k = f"{base}-{k}", k + 1
    seen.add(slug)
    return slug


def plan(settings: ResultsSettings) -> Plan:
    """Validate everything cheap before any simulation: options, policy, compare folders.

    Raises:
        InvalidValueError: ``--envs`` < 1, bad heights or speeds, ``--out`` not a ``.md``
            path, an unknown policy, a compare folder without ``ctbc compare`` outputs.
        UnknownNameError: An unknown robot preset.
    """
    from learning.evaluation import PAPER_HEIGHTS, TRACKING_SPEEDS, load_policy
    from learning.policies import policy_dir, shipped_policies
    from models.presets import get_robot

    if settings.envs < 1:
        raise InvalidValueError("--envs", settings.envs, "an integer >= 1")
    if settings.sensitivity_envs < 1:
        raise InvalidValueError("--sensitivity-envs", settings.sensitivity_envs, "an integer >= 1")
    if settings.sensitivity_heights:
        check_heights("--sensitivity-heights", settings.sensitivity_heights)
    if settings.out.suffix != ".md":
        raise InvalidValueError("--out", str(settings.out), "a Markdown path ending in .md")
    heights = settings.heights or PAPER_HEIGHTS
    check_heights("--heights", heights)
    check_heights("--transfer-heights", settings.transfer_heights)
    speeds = settings.speeds or TRACKING_SPEEDS
    for robot in (*settings.transfer_robots, *settings.jig_robots):
        get_robot(robot)
    check_heights("--jig-heights", settings.jig_heights)
    result = Plan(settings, tuple(heights), tuple(speeds), tuple(settings.jig_heights))
    if settings.reuse is not None:
        result.stored = StoredResults.load(settings.reuse, display_path(settings.reuse))
    if settings.policy is not None:
        result.policy = load_policy(settings.policy)
        result.policy_arg = settings.policy
    elif policy_dir(DEFAULT_POLICY) is not None:
        result.policy = load_policy(DEFAULT_POLICY)
        result.policy_arg = DEFAULT_POLICY
    else:
        names = ", ".join(shipped_policies()) or "none"
        result.policy_missing = (
            f"no shipped policy {DEFAULT_POLICY!r} (shipped: {names}); "
            "pass --policy RUN_DIR to evaluate a run"
        )
    own = dict(settings.own_policies)
    for robot in own:
        if robot not in settings.transfer_robots:
            robots = ", ".join(settings.transfer_robots) or "none"
            raise InvalidValueError("--own-policy", robot, f"one of --transfer-robots ({robots})")
    if not settings.own_policies:
        own = {r: r for r in settings.transfer_robots if policy_dir(r) is not None}
    for robot, arg in own.items():
        loaded = load_policy(arg)
        if loaded.spec.name != robot:
            raise InvalidValueError(
                "--own-policy",
                f"{robot}={arg}",
                f"a policy trained on {robot} (this one was trained on {loaded.spec.name})",
            )
        result.own[robot] = (arg, loaded)
    result.compare = _compare_folders(settings.compare_dirs)
    result.recipes = _recipe_runs(settings.recipe_runs)
    out = settings.out
    result.figures_dir = out.parent / out.stem.lower()
    outputs = {"markdown": out, "json": result.json_path}
    if result.policy is not None:
        outputs["policy_png"] = result.figures_dir / "policy_success.png"
        outputs["tracking_png"] = result.figures_dir / "tracking.png"
        if _transfer_robots(result) or result.own:
            outputs["transfer_png"] = result.figures_dir / "transfer_success.png"
    for directory, slug in result.compare:
        for kind in COMPARE_KINDS:
            if (directory / f"compare_{kind}.md").is_file() and (
                directory / f"compare_{kind}.png"
            ).is_file():
                outputs[f"{slug}-{kind}"] = result.figures_dir / f"{slug}-compare_{kind}.png"
    for directory, slug in result.recipes:
        if (directory / "progress.png").is_file():
            outputs[f"{slug}-progress"] = result.figures_dir / f"{slug}-progress.png"
    result.outputs = outputs
    return result


def _recipe_runs(dirs: Sequence[Path]) -> list[tuple[Path, str]]:
    """Each ``--recipe-run`` folder with the slug its figure is named by.

    Raises:
        InvalidValueError: A folder without the report ``ctbc recipe progress`` writes.
    """
    seen: set[str] = set()
    runs = []
    for directory in map(Path, dirs):
        if not (directory / "progress_report.json").is_file():
            raise InvalidValueError(
                "--recipe-run",
                str(directory),
                "a recipe run folder with progress_report.json",
                f"make it with `ctbc recipe progress {directory}`",
            )
        runs.append((directory, _compare_slug(directory, seen)))
    return runs


def _compare_folders(dirs: Sequence[Path]) -> list[tuple[Path, str]]:
    """Each ``--compare`` folder with the slug its figures are named by.

    Raises:
        InvalidValueError: A folder that does not exist or holds no ``ctbc compare`` Markdown.
    """
    seen: set[str] = set()
    folders = []
    for directory in map(Path, dirs):
        if not directory.is_dir():
            raise InvalidValueError("--compare", str(directory), "an existing ctbc compare folder")
        if not any((directory / f"compare_{k}.md").is_file() for k in COMPARE_KINDS):
            raise InvalidValueError(
                "--compare",
                str(directory),
                "a folder with compare_instructions.md or compare_ablations.md",
                "make one with `ctbc compare instructions|ablations ... --out DIR`",
            )
        folders.append((directory, _compare_slug(directory, seen)))
    return folders


def _transfer_robots(p: Plan) -> list[str]:
    own = p.policy.spec.name if p.policy is not None else None
    return [r for r in p.settings.transfer_robots if r != own]


# --- parts and sections -----------------------------------------------------------------------


@dataclass
class Part:
    """One table (and maybe a figure) with the command that regenerates it alone.

    Attributes:
        label: Sub-heading (empty: none).
        command: ``ctbc ...`` that makes this table alone.
        date: When it was computed (UTC, ISO 8601).
        wall_clock_s: Seconds it took here.
        markdown: The body (table, notes, figure link).
        result: JSON-ready numbers behind the table.
        unavailable: Why it is missing (then the body is that one line).
        extra: More JSON (inputs, provenance file, source files).
        reused_from: The ``--reuse`` file its numbers were taken from ("" when computed now).
    """

    label: str = ""
    command: str = ""
    date: str = ""
    wall_clock_s: float = 0.0
    markdown: str = ""
    result: Any = None
    unavailable: str = ""
    extra: dict[str, Any] = field(default_factory=dict)
    reused_from: str = ""

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready."""
        return dataclasses.asdict(self)


@dataclass
class Section:
    """A section of RESULTS.md: its parts, or why it is missing."""

    id: str
    title: str
    parts: list[Part] = field(default_factory=list)
    unavailable: str = ""
    wall_clock_s: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready."""
        return {
            "id": self.id,
            "title": self.title,
            "available": not self.unavailable,
            "unavailable": self.unavailable,
            "wall_clock_s": self.wall_clock_s,
            "parts": [p.to_dict() for p in self.parts],
        }


class _Timer:
    def __enter__(self) -> _Timer:
        self.date = _now()
        self.start = time.perf_counter()
        return self

    def __exit__(self, *exc: object) -> None:
        self.seconds = round(time.perf_counter() - self.start, 2)


@dataclass(frozen=True)
class _Numbers:
    """A part's numbers, when and in how long they were computed, and where they came from."""

    result: Any
    date: str
    seconds: float
    reused_from: str = ""


def _numbers(
    p: Plan, argv: list[str], inputs: dict[str, Any], compute: Callable[[], Any]
) -> _Numbers:
    """The numbers of ``ctbc ARGV`` on ``inputs``: from the ``--reuse`` file, else computed."""
    stored = p.stored.find(_ctbc(*argv), inputs)
    if stored is not None:
        return _Numbers(stored.result, stored.date, stored.wall_clock_s, p.stored.source)
    with _Timer() as timer:
        result = compute()
    return _Numbers(result, timer.date, timer.seconds)


def _part(
    argv: list[str],
    numbers: _Numbers,
    body: list[str],
    label: str = "",
    extra: dict[str, Any] | None = None,
) -> Part:
    """A part made by ``ctbc ARGV`` from ``numbers``, its body lines joined."""
    return Part(
        label=label,
        command=_ctbc(*argv),
        date=numbers.date,
        wall_clock_s=numbers.seconds,
        markdown="\n".join(body),
        result=numbers.result,
        extra=extra or {},
        reused_from=numbers.reused_from,
    )


def _rel(path: Path, base: Path) -> str:
    return os.path.relpath(path, base).replace(os.sep, "/")


def _figure(alt: str, figure: Path, base: Path) -> str:
    return (
        f"Figure (drawn by `ctbc results` from the numbers above): ![{alt}]({_rel(figure, base)})\n"
    )


def _protocol_line(result: dict[str, Any], json_name: str) -> str:
    p = result["protocol"]
    dr = result.get("randomization") or {}
    gate = ""
    if dr.get("bounce_threshold") is not None:
        airborne = {"surface": "the nearest surface", "speed": "the whole speed"}
        gate = (
            f" (restitution only above {dr['bounce_threshold']:g} m/s along the contact normal;"
            f" a wheel in the air: {airborne[dr['airborne_gate']]})"
        )
    return (
        f"Protocol `{p['name']}`: {p['envs']} envs per height, DR "
        f"{'on' if p['randomization'] else 'off'}{gate}, {p['step_count']} steps, tread "
        f"{p['tread']:g} m, {p['speed']:g} m/s, pass the top edge by {p['pass_margin']:g} m within "
        f"{p['time_limit']:g} s; seed {result.get('seed', 0)}. 95 % Wilson "
        f"intervals in {json_name}."
    )


def _evaluate(policy: Any, heights: Sequence[float], s: ResultsSettings) -> dict[str, Any]:
    """The paper protocol at ``heights`` with the settings' envs and seed (as ``ctbc eval``)."""
    from learning.evaluation import Protocol, evaluate

    result = evaluate(policy, tuple(heights), dataclasses.replace(Protocol(), envs=s.envs), s.seed)
    result["seed"] = s.seed
    return result


def _provenance_block(run_dir: Path | None, page_dir: Path) -> tuple[dict[str, Any], str]:
    """The provenance file a policy's part links, and its Markdown; or why there is none.

    Returns:
        ``({"provenance_file": path, "provenance_sha256": hex}, markdown)`` (``{}`` when the
        policy has no readable provenance file; the Markdown then says why).
    """
    provenance, missing = read_provenance(run_dir)
    if provenance is None:
        return {}, f"Provenance: not available: {missing}.\n"
    path = Path(run_dir or "") / PROVENANCE
    source = display_path(path)
    text = provenance_markdown(provenance, source, _rel(path, page_dir))
    return {"provenance_file": source, "provenance_sha256": file_sha256(path)}, text


def display_path(path: Path | str) -> str:
    """``path`` relative to the working directory when it lies inside it, else as given.

    So a page generated in a checkout names ``learning/policies/tron1``, not the machine's
    absolute path; a path elsewhere (an installed package, another disk) stays absolute.
    """
    try:
        return Path(path).resolve().relative_to(Path.cwd().resolve()).as_posix()
    except ValueError:
        return str(path)


def _policy_label(policy: Any) -> str:
    where = "none" if policy.run_dir is None else display_path(policy.run_dir)
    return (
        f"robot `{policy.spec.name}`, variant `{policy.train_config.variant}`, iteration "
        f"{policy.iteration}, k_ff {policy.k_ff:.3f}, run directory `{where}`"
    )


def policy_section(p: Plan, log: Log = log_to_stderr) -> Section:
    """Section 1: the paper protocol on the policy's own robot, plus its provenance."""
    from learning.evaluation import PAPER_CTBC_ROW, PAPER_HEIGHTS
    from learning.evaluation import markdown_table as success_table

    section = Section("policy", SECTIONS["policy"])
    if p.policy is None:
        section.unavailable = p.policy_missing
        return section
    s = p.settings
    argv = ["eval", "--policy", p.policy_arg, "--envs", str(s.envs)]
    if p.heights != PAPER_HEIGHTS:
        argv += ["--heights", _join(p.heights)]
    argv += ["--seed", str(s.seed)]
    log(f"results: {section.title}: {len(p.heights)} heights x {s.envs} envs")
    inputs = policy_inputs(p.policy, p.policy.spec)
    numbers = _numbers(p, argv, inputs, lambda: _evaluate(p.policy, p.heights, s))
    result = numbers.result
    paper = PAPER_CTBC_ROW if p.heights == PAPER_HEIGHTS else None
    figure = p.outputs["policy_png"]
    plot_success([("this policy", result)], figure, f"{p.policy.spec.name}: success by height")
    body = [
        f"Policy `{p.policy_arg}`: {_policy_label(p.policy)}.",
        "",
        _protocol_line(result, p.json_path.name),
        "",
        success_table(result, paper),
    ]
    if paper is None:
        body.append("The paper's row is shown only at the paper's heights (8-22 cm).\n")
    body.append(_figure("success by height", figure, s.out.parent))
    provenance, text = _provenance_block(p.policy.run_dir, s.out.parent)
    body.append(text)
    extra = {"inputs": inputs, **provenance, "paper_row": list(paper) if paper else None}
    section.parts.append(_part(argv, numbers, body, extra=extra))
    return section


def sensitivity_section(p: Plan, log: Log = log_to_stderr) -> Section:
    """Section 2: which of Table III's rows the policy is fragile to."""
    from learning.evaluation import Protocol, randomization_sensitivity, sensitivity_table

    section = Section("sensitivity", SECTIONS["sensitivity"])
    if p.policy is None:
        section.unavailable = p.policy_missing
        return section
    s = p.settings
    if not s.sensitivity_heights:
        section.unavailable = "--sensitivity-heights none"
        return section
    heights, envs = s.sensitivity_heights, s.sensitivity_envs
    argv = ["eval", "--policy", p.policy_arg, "--heights", _join(heights), "--envs", str(envs)]
    argv += ["--dr-rows", "--seed", str(s.seed)]
    log(f"results: {section.title}: {len(heights)} heights x 26 cases x {envs} envs")
    protocol = dataclasses.replace(Protocol(), envs=envs)
    inputs = policy_inputs(p.policy, p.policy.spec)
    numbers = _numbers(
        p, argv, inputs, lambda: randomization_sensitivity(p.policy, heights, protocol, s.seed)
    )
    body = [
        f"Policy `{p.policy_arg}` under the paper protocol ({envs} envs per case) with one row "
        "of Table III alone (every other row off) and with every row but it; the first two "
        "rows are all of Table III and none of it. A row whose 'alone' count falls far below "
        "'no row' is one the policy cannot absorb; 'without' shows what removing it would gain.",
        "",
        sensitivity_table(numbers.result),
    ]
    section.parts.append(_part(argv, numbers, body, extra={"inputs": inputs}))
    return section


def tracking_section(p: Plan, log: Log = log_to_stderr) -> Section:
    """Section 3: held speed per command on flat ground."""
    from learning.evaluation import TRACKING_SPEEDS, evaluate_tracking, tracking_table

    section = Section("tracking", SECTIONS["tracking"])
    if p.policy is None:
        section.unavailable = p.policy_missing
        return section
    s = p.settings
    argv = ["eval", "--policy", p.policy_arg, "--protocol", "tracking", "--envs", str(s.envs)]
    if p.speeds != TRACKING_SPEEDS:
        argv += ["--speeds", _join(p.speeds)]
    argv += ["--seed", str(s.seed)]
    log(f"results: {section.title}: {len(p.speeds)} speeds x {s.envs} envs")
    inputs = policy_inputs(p.policy, p.policy.spec)
    numbers = _numbers(
        p, argv, inputs, lambda: evaluate_tracking(p.policy, p.speeds, envs=s.envs, seed=s.seed)
    )
    result = numbers.result
    figure = p.outputs["tracking_png"]
    plot_tracking(result, figure, f"{p.policy.spec.name}: velocity tracking on flat ground")
    body = [
        f"Policy `{p.policy_arg}` on flat ground, {s.envs} envs per command, DR "
        f"{'on' if result['randomization'] else 'off'}, 8 s from rest, averaged after 2 s; "
        "falls exclude an env from the speeds; lifts per env-s are false lifts (no obstacle).",
        "",
        tracking_table(result),
        _figure("velocity tracking", figure, s.out.parent),
    ]
    section.parts.append(_part(argv, numbers, body, extra={"inputs": inputs}))
    return section


def transfer_section(p: Plan, log: Log = log_to_stderr) -> Section:
    """Section 4: the same policy on other robot presets (as ``ctbc eval --robot``)."""
    from learning.evaluation import markdown_table as success_table
    from models.presets import get_robot
    from models.robot_spec import validate

    section = Section("transfer", SECTIONS["transfer"])
    if p.policy is None:
        section.unavailable = p.policy_missing
        return section
    s = p.settings
    own = p.policy.spec.name
    if not s.transfer_robots:
        section.unavailable = "no --transfer-robots given"
        return section
    results = []
    for robot in s.transfer_robots:
        if robot == own:
            section.parts.append(
                Part(label=robot, unavailable=f"the policy was trained on {robot}: not zero-shot")
            )
            continue
        argv = ["eval", "--policy", p.policy_arg, "--robot", robot]
        argv += ["--heights", _join(s.transfer_heights), "--envs", str(s.envs)]
        argv += ["--seed", str(s.seed)]
        log(f"results: {section.title}: {robot}, {len(s.transfer_heights)} heights")
        spec = get_robot(robot)
        validate(spec)
        on_robot = dataclasses.replace(p.policy, spec=spec)
        inputs = policy_inputs(on_robot, spec)
        numbers = _numbers(p, argv, inputs, partial(_evaluate, on_robot, s.transfer_heights, s))
        result = numbers.result
        results.append((f"{own} policy on {robot}", result))
        body = [
            f"The `{own}` policy `{p.policy_arg}` on `{robot}` without retraining "
            f"(wheel radius {spec.wheel_radius} m vs {p.policy.spec.wheel_radius} m); "
            f"{_protocol_line(result, p.json_path.name)}",
            "",
            success_table(result),
        ]
        section.parts.append(_part(argv, numbers, body, label=robot, extra={"inputs": inputs}))
        if robot in p.own:
            results.append(_own_policy_part(p, robot, section, log))
    if results:
        figure = p.outputs["transfer_png"]
        plot_success(
            results,
            figure,
            f"{own} policy zero-shot on other robots, and their own policies",
            paper_label="paper, CTBC on Tron1 (reference)",
        )
        section.parts[-1].markdown += "\n" + _figure("zero-shot success", figure, s.out.parent)
    return section


def _own_policy_part(p: Plan, robot: str, section: Section, log: Log) -> tuple[str, dict[str, Any]]:
    """Evaluate ``robot``'s own policy at the transfer heights; append its part to ``section``."""
    from learning.evaluation import markdown_table as success_table

    s = p.settings
    arg, policy = p.own[robot]
    argv = ["eval", "--policy", arg, "--heights", _join(s.transfer_heights)]
    argv += ["--envs", str(s.envs), "--seed", str(s.seed)]
    log(f"results: {section.title}: {robot}'s own policy, {len(s.transfer_heights)} heights")
    inputs = policy_inputs(policy, policy.spec)
    numbers = _numbers(p, argv, inputs, lambda: _evaluate(policy, s.transfer_heights, s))
    result = numbers.result
    ins = policy.instructions["L"]
    body = [
        f"Policy `{arg}`, trained on `{robot}` itself with its `{ins.method}` instruction "
        f"(planned for a {ins.step.height:g} m step at {ins.speed:g} m/s, wheel radius "
        f"{ins.wheel_radius:g} m): {_policy_label(policy)}.",
        "",
        _protocol_line(result, p.json_path.name),
        "",
        success_table(result),
    ]
    provenance, text = _provenance_block(policy.run_dir, s.out.parent)
    body.append(text)
    label = f"{robot}: its own policy"
    section.parts.append(_part(argv, numbers, body, label, {"inputs": inputs, **provenance}))
    return f"{robot} policy on {robot}", result


def jig_section(p: Plan, log: Log = log_to_stderr) -> Section:
    """Section 5: ``ctbc jig compare`` per robot (optimized, cosine, projected cosine)."""
    from ctbc_hybrid.jig_compare import compare_methods
    from ctbc_hybrid.jig_compare import markdown as jig_markdown
    from models.presets import get_robot

    section = Section("jig", SECTIONS["jig"])
    s = p.settings
    if not s.jig_robots:
        section.unavailable = "no --jig-robots given"
        return section
    for robot in s.jig_robots:
        argv = ["jig", "compare", "--robot", robot, "--heights", _join(p.jig_heights)]
        log(f"results: {section.title}: {robot}, {len(p.jig_heights)} heights")
        with _Timer() as timer:  # deterministic and quick: always computed
            report = compare_methods(
                get_robot(robot),
                p.jig_heights,
                leg=JIG_LEG,
                tread=JIG_TREAD,
                speed=JIG_SPEED,
                margin=JIG_MARGIN,
                command=_ctbc(*argv),
            )
        body = [
            "Each method's instruction alone, planned per height, played on the MuJoCo jig "
            "(base driven, the leg lifts when its wheel's contact trigger fires).",
            "",
            jig_markdown(report),
        ]
        numbers = _Numbers(report, timer.date, timer.seconds)
        section.parts.append(_part(argv, numbers, body, label=robot))
    return section


def _demote(markdown: str, levels: int = 2) -> str:
    """Push every heading ``levels`` levels down (``## x`` -> ``#### x``)."""
    return "\n".join(
        "#" * levels + line if line.startswith("#") else line for line in markdown.splitlines()
    )


def compare_section(p: Plan, log: Log = log_to_stderr) -> Section:
    """Section 6: the Markdown and figures ``ctbc compare`` wrote into each ``--compare`` DIR."""
    section = Section("compare", SECTIONS["compare"])
    if not p.compare:
        section.unavailable = (
            "no --compare DIR given (make one with `ctbc compare instructions|ablations "
            "... --out DIR`)"
        )
        return section
    s = p.settings
    for directory, slug in p.compare:
        for kind in COMPARE_KINDS:
            md = directory / f"compare_{kind}.md"
            label = f"{directory}: {kind}"
            if not md.is_file():
                section.parts.append(Part(label=label, unavailable=f"{directory} has no {md.name}"))
                continue
            log(f"results: {section.title}: {md}")
            with _Timer() as timer:
                text = md.read_text()
                report = read_json_object(directory / f"compare_{kind}.json")
                figure = p.outputs.get(f"{slug}-{kind}")
                if figure is not None:
                    copy_file_atomic(directory / f"compare_{kind}.png", figure)
            command = (report or {}).get("command") or ""
            runs = (report or {}).get("runs", [])
            train_s = sum(float(r.get("wall_clock_s") or 0) for r in runs)
            note = (
                f"From `{md}` as `ctbc compare` wrote it on {report.get('date', '?')}; training "
                f"wall-clock {train_s:.0f} s summed over {len(runs)} runs (from "
                f"compare_{kind}.json; reused runs count their original training)."
                if report is not None
                else f"From `{md}`; compare_{kind}.json is missing or unreadable: no command, "
                "date or wall-clock recorded."
            )
            body = [note, "", _demote(text).rstrip() + "\n"]
            if figure is not None:
                body.append(
                    f"Figure (copied from `{directory / f'compare_{kind}.png'}`, drawn by "
                    f"that command): ![compare {kind}]({_rel(figure, s.out.parent)})\n"
                )
            else:
                body.append(f"Figure: not available: {directory} has no compare_{kind}.png.\n")
            section.parts.append(
                Part(
                    label=label,
                    command=command or "not recorded",
                    date=(report or {}).get("date", timer.date),
                    wall_clock_s=timer.seconds,
                    markdown="\n".join(body),
                    result=report,
                    extra={"source": str(md), "training_wall_clock_s": round(train_s, 1)},
                )
            )
    return section


def recipes_section(p: Plan, log: Log = log_to_stderr) -> Section:
    """Section 7: each ``--recipe-run``'s table by cumulative budget and its curve.

    As ``ctbc recipe progress`` last wrote them (``progress_report.json``, ``progress.png``).
    """
    from ctbc_hybrid.recipe_report import markdown

    section = Section("recipes", SECTIONS["recipes"])
    if not p.recipes:
        section.unavailable = (
            "no --recipe-run DIR given (a recipe run after `ctbc recipe progress DIR`)"
        )
        return section
    s = p.settings
    for directory, slug in p.recipes:
        log(f"results: {section.title}: {directory}")
        with _Timer() as timer:
            report = read_json_object(directory / "progress_report.json") or {}
            figure = p.outputs.get(f"{slug}-progress")
            if figure is not None:
                copy_file_atomic(directory / "progress.png", figure)
        command = report.get("command") or f"ctbc recipe progress {directory}"
        body = [
            f"From `{directory}/progress_report.json` as `ctbc recipe progress` wrote it on "
            f"{report.get('date', '?')} (its evaluations are cached in the run's progress.json).",
            "",
            _demote(markdown(report)).rstrip() + "\n",
        ]
        if figure is not None:
            body.append(
                f"Terrain level over the run's stages (copied from `{directory}/progress.png`): "
                f"![progress {directory.name}]({_rel(figure, s.out.parent)})\n"
            )
        section.parts.append(
            Part(
                label=str(directory),
                command=command,
                date=report.get("date", timer.date),
                wall_clock_s=timer.seconds,
                markdown="\n".join(body),
                result=report,
                extra={"source": str(directory / "progress_report.json")},
            )
        )
    return section


# --- machine, figures, document ---------------------------------------------------------------


def machine_info() -> dict[str, Any]:
    """Platform, Python, CPU model, logical cores, torch and mujoco (``learning.recipe_run``)."""
    from learning.recipe_run import machine

    return machine()


def machine_line(info: dict[str, Any]) -> str:
    """One line: ``Machine: <platform>, Python X, CPU <model> (N logical cores), ...``."""
    return (
        f"Machine: {info['platform']}, Python {info['python']}, CPU {info['cpu']} "
        f"({info['logical_cores']} logical cores), torch {info['torch']}, "
        f"mujoco {info['mujoco']}."
    )


def _save(fig: Any, path: Path) -> None:
    import matplotlib.pyplot as plt

    fig.tight_layout()
    save_figure_atomic(fig, path)
    plt.close(fig)


def plot_success(
    results: list[tuple[str, dict[str, Any]]],
    path: Path,
    title: str,
    paper_label: str = "paper, CTBC",
) -> None:
    """Success rate vs step height with 95 % Wilson intervals; the paper's CTBC row beside."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from learning.evaluation import PAPER_CTBC_ROW, PAPER_HEIGHTS

    fig, ax = plt.subplots(figsize=(6.4, 3.8))
    ax.plot([100 * h for h in PAPER_HEIGHTS], PAPER_CTBC_ROW, "k--", marker="x", label=paper_label)
    for label, result in results:
        heights = [100 * r["height_m"] for r in result["rows"]]
        rate = [100 * r["rate"] for r in result["rows"]]
        lo = [100 * (r["rate"] - r["ci95"][0]) for r in result["rows"]]
        hi = [100 * (r["ci95"][1] - r["rate"]) for r in result["rows"]]
        n = result["rows"][0]["envs"] if result["rows"] else 0
        ax.errorbar(heights, rate, yerr=[lo, hi], marker="o", capsize=3, label=f"{label} (n={n})")
    ax.set_xlabel("step height [cm]")
    ax.set_ylabel("success rate [%]")
    ax.set_ylim(-3, 105)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(title)
    _save(fig, path)


def plot_tracking(result: dict[str, Any], path: Path, title: str) -> None:
    """Held speed vs commanded speed (spread over envs as bars), the ideal line beside."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.2, 3.8))
    rows = [r for r in result["rows"] if r["mean_vx"] is not None]
    commands = [r["command_mps"] for r in result["rows"]]
    span = [min([0.0, *commands]), max([0.0, *commands]) or 1.0]
    ax.plot(span, span, "k--", lw=1, label="ideal")
    ax.errorbar(
        [r["command_mps"] for r in rows],
        [r["mean_vx"] for r in rows],
        yerr=[r["vx_std_over_envs"] for r in rows],
        marker="o",
        capsize=3,
        label=f"mean vx (n={result['rows'][0]['envs'] if result['rows'] else 0}, bars: spread)",
    )
    ax.set_xlabel("commanded vx [m/s]")
    ax.set_ylabel("held vx [m/s]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(title)
    _save(fig, path)


def _part_markdown(part: Part, heading: str) -> str:
    lines = [f"### {part.label}", ""] if part.label and heading else []
    if part.unavailable:
        return "\n".join([*lines, f"not available: {part.unavailable}", ""])
    lines += [
        f"Command (this table alone): `{part.command}`  ",
        f"Date: {part.date}; wall-clock: {part.wall_clock_s:g} s.",
    ]
    if part.reused_from:
        lines[-1] += "  "
        lines.append(f"Numbers taken over from `{part.reused_from}` (computed on that date).")
    lines += [
        "",
        part.markdown.rstrip(),
        "",
    ]
    return "\n".join(lines)


def document(
    sections: list[Section],
    info: dict[str, Any],
    command: str,
    date: str,
    wall_clock_s: float,
    stored: StoredResults | None = None,
) -> str:
    """The whole RESULTS.md (``stored``: the ``--reuse`` file, named where parts came from it)."""
    parts = [part for section in sections for part in section.parts if part.command]
    reused = [part for part in parts if part.reused_from]
    lines = [
        "# Results",
        "",
        f"<!-- Generated by `{command}`. Do not edit by hand: rerun the command. -->",
        "",
        f"> Generated by `{command}` on {date} in {wall_clock_s:g} s. Do not edit this file by "
        "hand: change the code and run the command again (`--force` to overwrite). Every "
        "number below is also in the JSON file next to it.",
        "",
        machine_line(info),
        "",
    ]
    if reused and stored is not None:
        before = machine_line(stored.machine) if stored.machine else "Machine: not recorded."
        lines += [
            f"{len(reused)} of the {len(parts)} tables below show numbers taken over from "
            f"`{stored.source}` (`--reuse`: the same command on the same policy weights and "
            "robot), each with the date and wall-clock it was computed with, there on this "
            f"machine: {before[len('Machine: ') :]}",
            "",
        ]
    lines += [
        "Contents: " + ", ".join(s.title for s in sections) + ".",
        "",
    ]
    for section in sections:
        lines += [f"## {section.title}", ""]
        if section.unavailable:
            lines += [f"not available: {section.unavailable}", ""]
            continue
        for part in section.parts:
            lines.append(_part_markdown(part, section.title))
    return "\n".join(lines).rstrip() + "\n"


def generate(p: Plan, log: Log = log_to_stderr) -> dict[str, Any]:
    """Compute every section, write the figures, RESULTS.md and RESULTS.json; return the JSON.

    Call :func:`plan` first (and check its ``outputs`` are writable).
    """
    start, date = time.perf_counter(), _now()
    info = machine_info()
    sections = []
    makers = (
        policy_section,
        sensitivity_section,
        tracking_section,
        transfer_section,
        jig_section,
        compare_section,
        recipes_section,
    )
    for make in makers:
        t0 = time.perf_counter()
        section = make(p, log)
        section.wall_clock_s = round(time.perf_counter() - t0, 2)
        sections.append(section)
    wall = round(time.perf_counter() - start, 1)
    command = p.settings.command or "ctbc results"
    text = document(sections, info, command, date, wall, p.stored)
    report = {
        "generated_by": command,
        "date": date,
        "wall_clock_s": wall,
        "machine": info,
        "reused_from": p.stored.source or None,
        "reused_machine": p.stored.machine or None,
        "markdown": str(p.settings.out),
        "figures": {k: str(v) for k, v in p.outputs.items() if v.suffix == ".png"},
        "sections": {s.id: s.to_dict() for s in sections},
    }
    p.settings.out.parent.mkdir(parents=True, exist_ok=True)
    write_text_atomic(p.json_path, json.dumps(report, indent=1, default=str) + "\n")
    write_text_atomic(p.settings.out, text)
    return report
