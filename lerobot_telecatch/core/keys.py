"""Key names, spelled once. Env observation keys (what ``lerobot_env_telecatch`` returns) and the LeRobot
batch / dataset keys they become (LeRobot's ``preprocess_observation``: ``agent_pos`` ->
``observation.state``, ``environment_state`` -> ``observation.environment_state``, any other key ``k`` ->
``observation.k``)."""
from __future__ import annotations

# env observation keys
AGENT_POS = "agent_pos"
ENV_STATE = "environment_state"
POINT_CLOUD = "point_cloud"
TELEOP_ACTION = "teleop_action"
TELEOP_VALID = "teleop_valid"
OBJECT_DYNAMICS = "object_dynamics"
OBJECT_RELATIVE = "object_relative"

# LeRobot batch / dataset keys
OBS_STATE = "observation.state"
OBS_ENV_STATE = "observation.environment_state"
OBS_POINT_CLOUD = "observation.point_cloud"
ACTION = "action"
ACTION_IS_PAD = "action_is_pad"  # (B, horizon) bool: LeRobot's mask of the action frames past an episode's end
TELEOP_ACTION_KEY = "observation.teleop_action"     # (B, A) the operator's reference, env action space
TELEOP_VALID_KEY = "observation.teleop_valid"       # (B, 1) 1 = fresh reference, 0 = none
OBJECT_DYNAMICS_KEY = "observation.object_dynamics"  # (B, 6) object linear (m/s) + angular (rad/s) velocity
OBJECT_RELATIVE_KEY = "observation.object_relative"  # (B, 4) object-palm distance (m) + relative velocity (m/s)
