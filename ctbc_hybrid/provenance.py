"""A policy's ``provenance.json``: read, summarised in three lines, linked.

Shipped policies carry a ``provenance.json`` (the commands that trained them, the wall-clock,
the env steps, the stages). A results page links the file and states the few figures a reader
looks for first, found by their keys; the file itself stays the one copy of its content.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

#: The file a run directory keeps its provenance in.
PROVENANCE = "provenance.json"


def read_provenance(run_dir: Path | None) -> tuple[dict[str, Any] | None, str]:
    """``(provenance, "")`` from ``run_dir/provenance.json``, or ``(None, why not)``."""
    if run_dir is None:
        return None, "the policy has no run directory"
    path = Path(run_dir) / PROVENANCE
    if not path.is_file():
        return None, f"{path} does not exist (only shipped policies have one)"
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        return None, f"{path} is not readable JSON ({exc})"
    if not isinstance(data, dict):
        return None, f"{path} is not a JSON object"
    return data, ""


def provenance_fields(
    data: dict[str, Any], prefix: str = "", depth: int = 0
) -> dict[str, list[tuple[str, Any]]]:
    """Fields whose key names a command, a wall-clock or env steps, found up to 2 levels deep.

    Returns:
        ``{"commands": [...], "wall-clock": [...], "env steps": [...]}``, each a list of
        ``(dotted key, value)``.
    """
    found: dict[str, list[tuple[str, Any]]] = {"commands": [], "wall-clock": [], "env steps": []}
    for key, value in data.items():
        name = f"{prefix}{key}"
        low = str(key).lower()
        if "command" in low:
            found["commands"].append((name, value))
        elif "wall" in low:
            found["wall-clock"].append((name, value))
        elif low in ("samples", "env_steps", "steps", "total_steps") or low.endswith("env_steps"):
            found["env steps"].append((name, value))
        elif isinstance(value, dict) and depth < 1:
            for kind, items in provenance_fields(value, f"{name}.", depth + 1).items():
                found[kind] += items
    return found


def provenance_markdown(data: dict[str, Any], source: str, link: str) -> str:
    """A link to the provenance file and its commands, wall-clock and env steps in short.

    Args:
        data: The file's content.
        source: The file's path as the page names it.
        link: The file's path relative to the page.

    A list of commands is counted (the file has them); any other value is printed as the file
    has it (JSON).
    """
    lines = [
        f"Provenance: [`{source}`]({link}) (the training commands, stages and evaluations).",
        "",
    ]
    for kind, items in provenance_fields(data).items():
        if not items:
            lines.append(f"- {kind}: not recorded in the file")
        for name, value in items:
            if isinstance(value, list) and all(isinstance(v, str) for v in value):
                lines.append(f"- {kind} (`{name}`): {len(value)} in the file")
            elif isinstance(value, str):
                lines.append(f"- {kind} (`{name}`): `{value}`")
            else:
                lines.append(f"- {kind} (`{name}`): `{json.dumps(value)}`")
    return "\n".join(lines) + "\n"


def file_sha256(path: Path) -> str:
    """SHA-256 of a file's bytes (hex), so a page states which version it linked."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()
