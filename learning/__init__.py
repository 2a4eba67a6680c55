"""Learning: the batched MuJoCo environment, PPO, evaluation and export.

Importing it registers the Gymnasium id ``ctbc/Tron1Climb-v0``
(:class:`learning.gym_env.Tron1ClimbEnv`).
"""

import gymnasium

if "ctbc/Tron1Climb-v0" not in gymnasium.registry:
    gymnasium.register(id="ctbc/Tron1Climb-v0", entry_point="learning.gym_env:Tron1ClimbEnv")
