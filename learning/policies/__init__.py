"""Trained policies shipped in the package, found by name (``ctbc eval --policy tron1``).

Each ``learning/policies/<name>/`` is a run directory as ``ctbc train`` writes it
(``config.json``, ``instructions/``, ``checkpoint.pt`` with weights and optimiser state, so a
shipped policy can also seed ``ctbc train --init-from``) plus ``provenance.json``: the commands
that trained it, wall-clock, env steps, machine and its evaluation tables. :func:`ship` copies a
run here; it never overwrites a shipped policy unless told to.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path
from typing import Any

from models.errors import InvalidValueError

#: Folder of the shipped policies.
POLICY_ROOT = Path(__file__).resolve().parent
#: Files a shipped policy consists of (the run's logs stay behind).
FILES = ("config.json", "checkpoint.pt", "instructions/L.json", "instructions/R.json")


def shipped_policies(root: Path | None = None) -> list[str]:
    """Names of the shipped policies."""
    root = root or POLICY_ROOT
    return sorted(p.name for p in root.iterdir() if (p / "checkpoint.pt").is_file())


def policy_dir(name: str, root: Path | None = None) -> Path | None:
    """The folder of shipped policy ``name``, or None."""
    root = root or POLICY_ROOT
    path = root / name
    return path if name and "/" not in name and (path / "checkpoint.pt").is_file() else None


def ship(
    run_dir: Path,
    name: str,
    provenance: dict[str, Any],
    *,
    force: bool = False,
    root: Path | None = None,
) -> Path:
    """Copy a run's policy files into the package under ``name`` with its provenance.

    Raises:
        InvalidValueError: A missing run file, or ``name`` shipped already without ``force``.
    """
    root = root or POLICY_ROOT
    for rel in FILES:
        if not (Path(run_dir) / rel).is_file():
            raise InvalidValueError("run_dir", str(run_dir), f"a run directory with {rel}")
    target = root / name
    if target.exists() and not force:
        raise InvalidValueError("name", name, "a policy name not shipped yet", "pass force=True")
    staging = root / f".{name}.tmp"
    shutil.rmtree(staging, ignore_errors=True)
    for rel in FILES:
        (staging / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(Path(run_dir) / rel, staging / rel)
    (staging / "provenance.json").write_text(json.dumps(provenance, indent=1) + "\n")
    if target.exists():
        shutil.rmtree(target)
    os.replace(staging, target)
    return target
