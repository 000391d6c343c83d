"""Stage 2: the PPO expert (rsl-rl) and the Q(tau)-filtered LeRobotDataset collector."""
