"""A training run's folder: its layout, its checkpoints, and reloading its exact configuration.

One ``ctbc train`` run (or one stage of a recipe run) is a folder::

    RUN_DIR/config.json        exact robot spec, env and training config, the run it started
                               from (``init_from``, ``init_levels``)
    RUN_DIR/instructions/      the lift instructions the env plays (L.json, R.json)
    RUN_DIR/checkpoint.pt      latest weights + optimiser + iteration, written atomically
    RUN_DIR/snapshots/         model_ITER.pt, kept every ``snapshot_interval`` iterations
    RUN_DIR/tb/                TensorBoard event files
    RUN_DIR/console.log        rsl-rl's per-iteration console report

:func:`write_run_folder` writes the configuration part when a run starts and
:func:`load_run_folder` reads it back for ``--resume``, evaluation and comparisons, for the
folders written before this module existed too (``config.json`` files are read by
``env_config_from_dict`` and ``train_config_from_dict``, which accept their older field sets).
Checkpoints hold tensors and plain numbers only and load with ``weights_only=True``.
"""

from __future__ import annotations

import dataclasses
import json
import re
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import torch

from controllers.instruction import Instruction
from learning.env_config import EnvConfig, env_config_from_dict
from models.errors import InvalidValueError
from models.names import SIDES
from models.robot_spec import RobotSpec

if TYPE_CHECKING:
    from learning.train import TrainConfig

CONFIG = "config.json"
CHECKPOINT = "checkpoint.pt"
SNAPSHOTS = "snapshots"
INSTRUCTIONS = "instructions"


def snapshot_path(run_dir: Path, iteration: int) -> Path:
    """Where the snapshot of ``iteration`` is kept."""
    return Path(run_dir) / SNAPSHOTS / f"model_{iteration:06d}.pt"


def kept_snapshots(run_dir: str | Path) -> list[int]:
    """Iterations of the snapshots a run kept (``RUN_DIR/snapshots``), ascending."""
    found = Path(run_dir).glob(f"{SNAPSHOTS}/model_*.pt")
    return sorted(int(f.stem.split("_")[1]) for f in found)


def load_checkpoint(path: Path) -> dict[str, Any]:
    """Load a checkpoint as tensors and numbers only (``weights_only=True``).

    A file that does not load that way is refused with one line: which file, that it is not a
    readable ctbc checkpoint, and why (:func:`_unreadable`), never torch's advice to load it
    with ``weights_only=False``, which would run whatever code a file of unknown origin holds.

    Raises:
        InvalidValueError: Missing or unreadable file, or one that holds no checkpoint.
    """
    if not Path(path).is_file():
        raise InvalidValueError("checkpoint", str(path), "an existing checkpoint file")
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # a truncated, foreign or unsafe file
        raise InvalidValueError(
            "checkpoint", str(path), "a readable ctbc checkpoint", _unreadable(exc, Path(path))
        ) from None
    if not isinstance(state, dict) or "iter" not in state:
        found = f"a dict with keys {sorted(state)[:4]}" if isinstance(state, dict) else type(state)
        raise InvalidValueError(
            "checkpoint",
            str(path),
            "a readable ctbc checkpoint",
            f"it loads, but holds {getattr(found, '__name__', found)}, not a training state "
            "with an iteration ('iter')",
        )
    return dict(state)


def _unreadable(exc: Exception, path: Path) -> str:
    """Why ``torch.load(path, weights_only=True)`` failed, in one line of our words."""
    text = str(exc)
    if isinstance(exc, EOFError) or not text.strip():
        return "the file is empty" if path.stat().st_size == 0 else "the file ends early"
    found = re.search(r"GLOBAL (\S+)", text, flags=re.IGNORECASE)
    if found:
        return (
            f"it holds Python objects ({found.group(1)}) beside tensors and numbers, which a "
            "ctbc checkpoint never does; it was not loaded"
        )
    if "WeightsUnpickler error:" in text:
        detail = text.split("WeightsUnpickler error:", 1)[1].strip().splitlines()[0].strip()
        return f"not a PyTorch checkpoint (unpickling stopped: {detail.rstrip('.')})"
    if "zip archive" in text:
        first = text.strip().splitlines()[0].split(". ")[0].rstrip(".")
        return f"truncated or damaged ({first})"
    first = text.strip().splitlines()[0].split(". ")[0].rstrip(".")
    return f"not a PyTorch checkpoint ({type(exc).__name__}: {first})"


@dataclass(frozen=True)
class RunFolder:
    """A run folder's exact configuration, as ``config.json`` and ``instructions/`` hold it.

    Attributes:
        path: The run folder.
        record: ``config.json`` as saved (``robot``, ``env``, ``train``, ``init_from``, ...).
        spec: The robot the run trained.
        env_config: The env settings it trained with (all its envs).
        train_config: Its training configuration.
        instructions: ``{"L": ..., "R": ...}`` the lift instructions its env played.
    """

    path: Path
    record: dict[str, Any]
    spec: RobotSpec
    env_config: EnvConfig
    train_config: TrainConfig
    instructions: dict[str, Instruction]


def load_run_folder(run_dir: str | Path) -> RunFolder:
    """The exact configuration of the run in ``run_dir`` (no checkpoint is read).

    Raises:
        InvalidValueError: No readable ``config.json`` or no instruction file of a leg.
    """
    from learning.train import train_config_from_dict

    path = Path(run_dir)
    config, folder = path / CONFIG, path / INSTRUCTIONS
    files = {side: folder / f"{side}.json" for side in SIDES}
    try:
        record = dict(json.loads(config.read_text()))
    except (OSError, ValueError) as exc:
        reason = "it has none" if not config.is_file() else str(exc)
        raise InvalidValueError(
            "run folder", str(path), f"a folder made by ctbc train ({CONFIG})", reason
        ) from None
    missing = [str(f) for f in files.values() if not f.is_file()]
    if missing:
        raise InvalidValueError(
            "run folder", str(path), f"a folder with {INSTRUCTIONS}/L.json and R.json", missing[0]
        )
    return RunFolder(
        path=path,
        record=record,
        spec=RobotSpec.from_dict(record["robot"]),
        env_config=env_config_from_dict(record["env"]),
        train_config=train_config_from_dict(record["train"]),
        instructions={side: Instruction.load(f) for side, f in files.items()},
    )


def write_run_folder(
    run_dir: Path,
    spec: RobotSpec,
    env_config: EnvConfig,
    train_config: TrainConfig,
    instructions: dict[str, Instruction],
    init_from: Path | None = None,
    init_levels: bool = False,
) -> None:
    """Write a new run's ``config.json`` and ``instructions/`` (read by :func:`load_run_folder`)."""
    (run_dir / INSTRUCTIONS).mkdir(parents=True, exist_ok=True)
    for side, instruction in instructions.items():
        instruction.save(run_dir / INSTRUCTIONS / f"{side}.json")
    record = {
        "robot": spec.to_dict(),
        "env": dataclasses.asdict(env_config),
        "train": dataclasses.asdict(train_config),
        "init_from": None if init_from is None else str(init_from),
        "init_levels": init_levels,
    }
    (run_dir / CONFIG).write_text(json.dumps(record, indent=1, default=_json_default) + "\n")


def _json_default(value: Any) -> Any:
    if dataclasses.is_dataclass(value):
        return dataclasses.asdict(value)  # type: ignore[arg-type]
    if isinstance(value, tuple):
        return list(value)
    return str(value)
