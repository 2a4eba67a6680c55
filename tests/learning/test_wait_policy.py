"""Torch loads with OpenMP's passive wait policy in every ``ctbc`` command (``learning``)."""

from __future__ import annotations

import os
import subprocess
import sys

#: Records the wait policy at the moment torch is first imported, then imports every command.
PROBE = """
import importlib, importlib.abc, os, sys
seen = []
class Probe(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name == "torch" and not seen:
            seen.append(os.environ.get("OMP_WAIT_POLICY"))
        return None
sys.meta_path.insert(0, Probe())
from ctbc_hybrid.cli import COMMANDS
for module in COMMANDS.values():
    importlib.import_module("ctbc_hybrid.commands." + module)
import learning.train
print(seen[0] if seen else "torch never imported")
"""


def _policy_at_torch_import() -> str:
    clean = {k: v for k, v in os.environ.items() if k != "OMP_WAIT_POLICY"}
    out = subprocess.run([sys.executable, "-c", PROBE], env=clean, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    return out.stdout.strip()


def test_torch_loads_passive_in_every_command_unless_the_user_chose() -> None:
    assert _policy_at_torch_import() == "PASSIVE"
    # A user's own choice is kept (setdefault): learning/__init__.py in a process that has one.
    import importlib

    import learning

    saved = os.environ.get("OMP_WAIT_POLICY")
    try:
        os.environ["OMP_WAIT_POLICY"] = "ACTIVE"
        importlib.reload(learning)
        assert os.environ["OMP_WAIT_POLICY"] == "ACTIVE"
    finally:
        if saved is None:
            os.environ.pop("OMP_WAIT_POLICY")
        else:
            os.environ["OMP_WAIT_POLICY"] = saved
