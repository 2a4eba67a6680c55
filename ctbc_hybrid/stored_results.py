"""The numbers of an earlier ``RESULTS.json``, taken over where nothing they depend on changed.

``ctbc results --reuse docs/RESULTS.json`` writes the page again (tables, figures, links) without
re-running an evaluation whose part in that file was made by the same ``ctbc ...`` command on the
same inputs: the policy's weights, the evaluated robot, the checkpoint's iteration, variant and
k_ff (:func:`policy_inputs`). A part keeps the date and wall-clock it was computed with, and the
page says which parts were taken over. A file written before parts recorded their inputs is
matched on what its results state themselves (iteration, variant, k_ff, evaluated robot).
What the evaluation code does is not part of the inputs: reuse only where it did not change.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ctbc_hybrid.files import read_json_object
from models.errors import InvalidValueError

#: The inputs an older part's result states itself, compared when it recorded no inputs.
RESULT_KEYS = ("robot", "iteration", "variant", "k_ff")


@dataclass(frozen=True)
class StoredPart:
    """A part's numbers as an earlier file has them.

    Attributes:
        date: When they were computed (UTC, ISO 8601).
        wall_clock_s: What computing them took then [s].
        result: The JSON numbers.
    """

    date: str
    wall_clock_s: float
    result: Any


def weights_sha256(policy: Any) -> str:
    """SHA-256 (hex) of a loaded policy's actor weights, names and bytes in name order."""
    digest = hashlib.sha256()
    for name, tensor in sorted(policy.actor.state_dict().items()):
        digest.update(name.encode())
        digest.update(tensor.detach().cpu().contiguous().numpy().tobytes())
    return digest.hexdigest()


def policy_inputs(policy: Any, spec: Any) -> dict[str, Any]:
    """What an evaluation of ``policy`` on robot ``spec`` depends on, besides its command."""
    text = json.dumps(spec.to_dict(), sort_keys=True)
    return {
        "robot": spec.name,
        "iteration": int(policy.iteration),
        "variant": policy.train_config.variant,
        "k_ff": round(float(policy.k_ff), 6),
        "weights_sha256": weights_sha256(policy),
        "spec_sha256": hashlib.sha256(text.encode()).hexdigest(),
    }


class StoredResults:
    """The parts of an earlier ``RESULTS.json`` by command (none without a file).

    Attributes:
        source: The file as the page names it ("" without one).
        machine: The machine the file's numbers were computed on (its ``machine`` record).
    """

    def __init__(
        self,
        parts: dict[str, dict[str, Any]] | None = None,
        source: str = "",
        machine: dict[str, Any] | None = None,
    ) -> None:
        self._parts = parts or {}
        self.source = source
        self.machine = machine or {}

    @classmethod
    def load(cls, path: Path, source: str) -> StoredResults:
        """Read ``path`` (a ``RESULTS.json`` that ``ctbc results`` wrote).

        Raises:
            InvalidValueError: The file is missing, unreadable or not a ``RESULTS.json``.
        """
        data = read_json_object(path)
        if data is None or not isinstance(data.get("sections"), dict):
            raise InvalidValueError(
                "--reuse",
                str(path),
                "a RESULTS.json written by ctbc results",
                "drop --reuse to compute every table",
            )
        parts = {
            part["command"]: part
            for section in data["sections"].values()
            for part in section.get("parts", [])
            if part.get("command") and part.get("result") is not None
        }
        return cls(parts, source, data.get("machine") or {})

    def find(self, command: str, inputs: dict[str, Any]) -> StoredPart | None:
        """The numbers ``command`` made on ``inputs``, or ``None`` when the file has none."""
        part = self._parts.get(command)
        if part is None or not _same_inputs(part, inputs):
            return None
        return StoredPart(part["date"], float(part["wall_clock_s"]), part["result"])


def _same_inputs(part: dict[str, Any], inputs: dict[str, Any]) -> bool:
    recorded = (part.get("extra") or {}).get("inputs")
    if recorded is not None:
        return bool(recorded == json.loads(json.dumps(inputs)))
    result = part["result"]
    if not isinstance(result, dict):
        return False
    for key in RESULT_KEYS:
        if key not in result:
            continue
        mine, theirs = inputs[key], result[key]
        if isinstance(mine, float) or isinstance(theirs, float):
            if not math.isclose(float(mine), float(theirs), abs_tol=1e-6):
                return False
        elif mine != theirs:
            return False
    return "iteration" in result
