"""Learning: the batched MuJoCo environment, PPO, evaluation and export."""
