"""lerobot-telecatch: Tele-Catch (adaptive teleoperation for dexterous dynamic object catching) on LeRobot.

The pipeline, one folder per stage:

1. ``lerobot_env_telecatch`` (``env_plugin/``): the MuJoCo catching env, gymnasium + LeRobot env type.
2. ``lerobot_telecatch.expert``: PPO expert (rsl-rl) and the Q(tau)-filtered LeRobotDataset collector.
3. ``lerobot_telecatch.policies``: DP-U3R (``dp_u3r``) and the DP3 baseline (``dp3``) as LeRobot policies.
4. ``lerobot_telecatch.daim``: DAIM shared autonomy and the glove / synthetic teleoperators.
"""
__version__ = "0.1.0"
