"""The LeRobotDataset v3 schema of Tele-Catch demonstrations (one definition, used by every writer).

Per frame: ``observation.state`` (base + hand joint positions), ``observation.environment_state``
(object pose and velocities, palm and fingertip positions: ENV_STATE_NAMES), ``observation.point_cloud``
(1300 x 3, world frame, m), ``action`` (normalised actuator targets in [-1, 1]), ``next.reward``,
``next.success``, ``next.done``, and ``episode_split`` (0 = train, 1 = val, constant per episode).
Episode metadata (hand, object, seed, launch mode, split) is kept in ``meta/telecatch_episodes.jsonl``.
"""
from __future__ import annotations

import numpy as np

from lerobot_env_telecatch.catch_env import ENV_STATE_NAMES

from .keys import ACTION, AGENT_POS, ENV_STATE, OBS_ENV_STATE, OBS_POINT_CLOUD, OBS_STATE, POINT_CLOUD

FPS = 60
SPLITS = ("train", "val")


def dataset_features(state_names: list[str], action_names: list[str], n_points: int = 1300) -> dict:
    """LeRobot ``features`` for ``LeRobotDataset.create``."""
    return {
        OBS_STATE: {"dtype": "float32", "shape": (len(state_names),), "names": list(state_names)},
        OBS_ENV_STATE: {"dtype": "float32", "shape": (len(ENV_STATE_NAMES),), "names": list(ENV_STATE_NAMES)},
        OBS_POINT_CLOUD: {"dtype": "float32", "shape": (n_points, 3), "names": ["points", "xyz"]},
        ACTION: {"dtype": "float32", "shape": (len(action_names),), "names": list(action_names)},
        "next.reward": {"dtype": "float32", "shape": (1,), "names": None},
        "next.success": {"dtype": "bool", "shape": (1,), "names": None},
        "next.done": {"dtype": "bool", "shape": (1,), "names": None},
        "episode_split": {"dtype": "int64", "shape": (1,), "names": None},
    }


def make_frame(obs: dict, action: np.ndarray, reward: float, success: bool, done: bool, split: int,
               task: str) -> dict:
    """One ``add_frame`` dict from an env observation and the action taken in it."""
    return {
        OBS_STATE: np.asarray(obs[AGENT_POS], dtype=np.float32),
        OBS_ENV_STATE: np.asarray(obs[ENV_STATE], dtype=np.float32),
        OBS_POINT_CLOUD: np.asarray(obs[POINT_CLOUD], dtype=np.float32),
        ACTION: np.asarray(action, dtype=np.float32),
        "next.reward": np.array([reward], dtype=np.float32),
        "next.success": np.array([success], dtype=bool),
        "next.done": np.array([done], dtype=bool),
        "episode_split": np.array([split], dtype=np.int64),
        "task": task,
    }
