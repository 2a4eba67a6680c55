"""File and progress helpers the reports share (comparisons, RESULTS.md, recipe progress).

A report file is written through a temporary file in the same folder and an atomic rename, so
an interrupted command leaves the previous file or the new one, never half of one. A JSON file
that is missing, unreadable or not an object reads as ``None``: the reports treat it as absent.
"""

from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path
from typing import Any


def log_to_stderr(message: str) -> None:
    """Print one progress line on stderr (flushed), the reports' default log."""
    print(message, file=sys.stderr, flush=True)


def read_json_object(path: Path) -> dict[str, Any] | None:
    """The JSON object in ``path``, or ``None`` when it is missing, unreadable or no object."""
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def _temporary(path: Path) -> Path:
    """A hidden sibling of ``path`` with its suffix (so writers that go by it still can)."""
    return path.with_name(f".{path.stem}.tmp{path.suffix}")


def write_text_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file and an atomic rename."""
    path = Path(path)
    tmp = _temporary(path)
    tmp.write_text(text)
    tmp.replace(path)


def write_json_atomic(path: Path, data: Any) -> None:
    """``data`` as indented JSON (one space, newline-terminated), written atomically."""
    write_text_atomic(path, json.dumps(data, indent=1) + "\n")


def copy_file_atomic(source: Path, path: Path) -> None:
    """Copy ``source`` to ``path`` (parents made) through a temporary file and a rename."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = _temporary(path)
    shutil.copyfile(source, tmp)
    tmp.replace(path)


def save_figure_atomic(fig: Any, path: Path, dpi: int = 110) -> None:
    """Save a matplotlib figure as ``path`` (parents made) through a temporary file."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = _temporary(path)
    fig.savefig(tmp, dpi=dpi)
    tmp.replace(path)
