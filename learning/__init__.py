"""Learning: the batched MuJoCo environment, PPO, evaluation and export.

Importing it registers the Gymnasium id ``ctbc/Tron1Climb-v0``
(:class:`learning.gym_env.Tron1ClimbEnv`), and sets ``OMP_WAIT_POLICY=PASSIVE`` unless it is
set already: torch's OpenMP threads then sleep while they wait instead of spinning. On a
machine whose cores are shared (another training, tests), a spinning update thread takes the
core its partner or the physics needs: with a training beside it, ``ctbc bench train --envs
1024 --update-threads 2`` ran 2785 and 3582 samples/s spinning and 4268 and 5032 passive, the
update taking 5.4 / 3.9 s against 2.5 / 2.1 s (docs/EXPERIMENTS.md run 31). libgomp reads the
variable when torch loads, so it acts only where this package is imported before torch (the
``ctbc`` command, a Ray trial); it changes no result, only how threads wait.
"""

import os

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import gymnasium  # after the wait policy, before anything loads torch

if "ctbc/Tron1Climb-v0" not in gymnasium.registry:
    gymnasium.register(id="ctbc/Tron1Climb-v0", entry_point="learning.gym_env:Tron1ClimbEnv")
