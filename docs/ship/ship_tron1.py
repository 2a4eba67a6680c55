"""Replace the shipped ``tron1`` with a later stage, its provenance extended (how it was done).

Usage::

    python docs/ship/ship_tron1.py SPEC.json EVAL_DIR

``SPEC.json`` (``docs/ship/tron1-*.json``) names the run directory to ship (``run_dir``: a
folder with ``config.json``, ``checkpoint.pt`` and ``instructions/``), the new ``what_it_is``,
the training ``commands`` and ``stages`` that follow the shipped policy's own, and the date.
``EVAL_DIR`` holds the JSONs ``docs/ship/final_evals.sh RUN_DIR EVAL_DIR`` wrote. The shipped
policy's own evaluations move under ``previous`` (with its ``what_it_is`` and date), so nothing
measured is lost; the commands and stages before the new ones are kept as they are.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

from learning.policies import POLICY_ROOT, ship


def provenance(old: dict[str, Any], spec: dict[str, Any], eval_dir: Path) -> dict[str, Any]:
    """The new provenance: the old commands and stages plus the spec's, fresh evaluations.

    The evaluations are every ``EVAL_DIR/*.json``, by file stem; ``paper.json`` must be one.
    """
    evaluations = {p.stem: json.loads(p.read_text()) for p in sorted(eval_dir.glob("*.json"))}
    if "paper" not in evaluations:
        raise FileNotFoundError(f"{eval_dir}/paper.json (run docs/ship/final_evals.sh first)")
    stages = [*old["stages"], *spec["stages"]]
    previous = {
        "what_it_is": old["what_it_is"],
        "date": old["date"],
        "evaluations": old["evaluations"],
        "evaluations_note": old.get("evaluations_note", ""),
    }
    for key in ("evaluations_whole_speed_gate", "previous"):
        if key in old:
            previous[key] = old[key]
    return {
        "what_it_is": spec["what_it_is"],
        "commands": [*old["commands"], *spec["commands"]],
        "stages": stages,
        "wall_clock_s": round(sum(s["wall_clock_s"] for s in stages), 1),
        "env_steps": sum(s["samples"] for s in stages),
        "machine": old["machine"],
        "date": spec["date"],
        "evaluations": evaluations,
        "evaluations_note": spec["evaluations_note"],
        "evaluation_commands": "docs/ship/final_evals.sh tron1 DIR (one JSON per evaluation)",
        "previous": previous,
    }


def main(argv: list[str]) -> int:
    """Write the new ``tron1`` from ``SPEC.json`` and ``EVAL_DIR``."""
    spec_path, eval_dir = Path(argv[0]), Path(argv[1])
    spec = json.loads(spec_path.read_text())
    old = json.loads((POLICY_ROOT / "tron1" / "provenance.json").read_text())
    new = provenance(old, spec, eval_dir)
    target = ship(Path(spec["run_dir"]), "tron1", new, force=True)
    total = f"{new['wall_clock_s']} s, {new['env_steps']} env steps in all"
    print(f"shipped {spec['run_dir']} as {target}: {total}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
