"""``ctbc export``: a trained run as ONNX networks plus ``deploy.json`` for a robot controller."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from ctbc_hybrid.commands.common import add_force_argument


def register(commands: argparse._SubParsersAction) -> None:
    """Add ``export``."""
    parser = commands.add_parser(
        "export",
        help="write a trained policy as ONNX (estimator + actor) plus deploy.json (the deploy "
        "contract, validated against its JSON Schema)",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument("--policy", required=True, help="run directory (ctbc train)")
    parser.add_argument("--out", type=Path, required=True, help="output folder")
    add_force_argument(parser)
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    """Load the run, export and validate it, and print the files written."""
    from learning.evaluation import load_policy, resolve_policy
    from learning.export import DEPLOY_JSON, check_output_dir, export_policy

    run_dir = resolve_policy(args.policy)
    check_output_dir(args.out, args.force)
    record = export_policy(load_policy(run_dir), args.out, force=args.force)
    files = [args.out / f["file"] for f in record["onnx"].values()]
    files += sorted((args.out / "instructions").glob("*.json"))
    summary = {
        "policy": str(run_dir),
        "iteration": record["policy"]["iteration"],
        "format": record["format"],
        "contract_sha256": record["contract_sha256"],
        "k_ff": record["actions"]["k_ff"],
        "files": [str(p) for p in [args.out / DEPLOY_JSON, *files]],
        "onnx_max_abs_error": record["onnx_max_abs_error"],
    }
    print(json.dumps(summary, indent=2))
    return 0
