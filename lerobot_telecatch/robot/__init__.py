"""The catching sim as a LeRobot ``Robot`` (``--robot.type=telecatch_sim``): lerobot-record, -rollout,
-teleoperate and -replay drive it exactly as they drive a real arm and hand (docs/robot.md).

- ``config_telecatch_sim``: ``TelecatchSimConfig`` (registered with LeRobot on import; LeRobot finds the
  robot class ``TelecatchSim`` in ``telecatch_sim`` by its naming convention);
- ``telecatch_sim``: the Robot contract over ``TelecatchEnv`` (one LeRobot episode = one catch);
- ``features``: the robot's array observation features and the dataset columns they become;
- ``lerobot_hooks``: the scoped LeRobot 0.6.1 hooks that store those features and mark catches;
- ``deadlines`` / ``catch_log``: missed control deadlines, per-catch outcomes.
"""
