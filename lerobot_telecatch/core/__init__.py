"""The shared floor of lerobot-telecatch: what several stages use, and nothing stage-specific.

- ``keys``: the LeRobot batch / dataset key names (one spelling for every stage);
- ``dataset_schema``: the one LeRobotDataset v3 schema of Tele-Catch episodes (collector, recorder, tests);
- ``daim_config``: ``DAIMConfig`` (the shared-autonomy knobs a policy config carries) and the registry of
  inference hooks that stage 4 fills (so stage 3 never imports stage 4);
- ``geometry``: quaternion helpers.

Import rule: ``core`` imports nothing from the stages (``expert``, ``policies``, ``daim``, ``pipeline``).
"""
