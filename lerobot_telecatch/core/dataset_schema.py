"""The LeRobotDataset v3 schema of Tele-Catch demonstrations (one definition, used by every writer).

Per frame: ``observation.state`` (base + hand joint positions), ``observation.environment_state``
(object pose and velocities, palm and fingertip positions: ENV_STATE_NAMES; in the ``tracked`` / ``none``
settings the env's ``env_state_names``, lerobot_env_telecatch/object_state.py), ``observation.point_cloud``
(1300 x 3, world frame, m), ``action`` (normalised actuator targets in [-1, 1]), ``next.reward``,
``next.success``, ``next.done``, and ``episode_split`` (0 = train, 1 = val, constant per episode).
Episode metadata (hand, object, seed, launch mode, split) is kept in ``meta/telecatch_episodes.jsonl``.

Stored form of the cloud: float32 metres on a grid of ``CLOUD_GRID_M`` = 2^-10 m (0.98 mm): every
coordinate rounded to the nearest multiple (``store_cloud``), an error of at most 0.49 mm. The values
keep LeRobot's float32 everywhere (readers, stats, policies: as before), but their low mantissa bits
are zero, so the parquet files compress: with the collector's data-file encoding (zstd, byte stream
split; ``expert/merge.py``) a frame costs ~4.7 KB instead of 16 KB, with LeRobot's own writer (snappy)
~8.2 KB. The grid is exact in float32 for any |x| < 2^13 m. Measured against float16 (5.4 KB per frame,
and a float16 -> float32 conversion in every read and a slower parquet writer path): see BENCHMARKS.md.
Datasets written before (float32 off the grid) have the same features and load the same way.

Another writer (e.g. a LeRobot ``Robot`` for ``lerobot-record``) gets the same dataset with
``dataset_features(...)`` for its features and ``make_frame(...)`` (or ``store_cloud``) for its frames.
"""
from __future__ import annotations

import numpy as np

from lerobot_env_telecatch.catch_env import ENV_STATE_NAMES

from .keys import ACTION, AGENT_POS, ENV_STATE, OBS_ENV_STATE, OBS_POINT_CLOUD, OBS_STATE, POINT_CLOUD

FPS = 60
SPLITS = ("train", "val")
CLOUD_GRID_M = 2.0 ** -10        # the stored cloud's grid (m): at most CLOUD_GRID_M / 2 = 0.49 mm of rounding
LEROBOT_DEFAULT_KEYS = ("timestamp", "frame_index", "episode_index", "index", "task_index")


def dataset_features(state_names: list[str], action_names: list[str], n_points: int = 1300,
                     env_state_names: tuple[str, ...] | list[str] = ENV_STATE_NAMES) -> dict:
    """LeRobot ``features`` for ``LeRobotDataset.create``; ``n_points=0``: no point-cloud column;
    ``env_state_names``: the environment state's (the privileged 31 unless the env's setting says otherwise)."""
    cloud = {OBS_POINT_CLOUD: {"dtype": "float32", "shape": (n_points, 3), "names": ["points", "xyz"]}} if n_points else {}
    return {
        OBS_STATE: {"dtype": "float32", "shape": (len(state_names),), "names": list(state_names)},
        OBS_ENV_STATE: {"dtype": "float32", "shape": (len(env_state_names),), "names": list(env_state_names)},
        **cloud,
        ACTION: {"dtype": "float32", "shape": (len(action_names),), "names": list(action_names)},
        "next.reward": {"dtype": "float32", "shape": (1,), "names": None},
        "next.success": {"dtype": "bool", "shape": (1,), "names": None},
        "next.done": {"dtype": "bool", "shape": (1,), "names": None},
        "episode_split": {"dtype": "int64", "shape": (1,), "names": None},
    }


def store_cloud(cloud: np.ndarray, grid_m: float | None = CLOUD_GRID_M) -> np.ndarray:
    """(N, 3) metres -> the stored form: float32 rounded to the nearest multiple of ``grid_m`` (a power of
    two, so the rounding is exact arithmetic; None: no rounding). The cloud must be finite."""
    cloud = np.asarray(cloud, dtype=np.float32)
    # one reduction first (NaN / inf make the sum non-finite); the exact test only when it is not finite
    if not np.isfinite(cloud.sum(dtype=np.float64)) and not np.isfinite(cloud).all():
        raise ValueError(f"{OBS_POINT_CLOUD}: non-finite coordinates; expected an (N, 3) cloud in metres")
    if grid_m is None:
        return cloud
    scale = np.float32(1.0 / grid_m)
    out = cloud * scale          # (N, 3) in grid steps: exact (a power of two)
    np.rint(out, out=out)        # to the nearest step (ties to even)
    out /= scale
    return out


def make_frame(obs: dict, action: np.ndarray, reward: float, success: bool, done: bool, split: int,
               task: str) -> dict:
    """One ``add_frame`` dict from an env observation and the action taken in it (the cloud column only when
    the observation has a cloud)."""
    cloud = {OBS_POINT_CLOUD: store_cloud(obs[POINT_CLOUD])} if POINT_CLOUD in obs else {}
    return {
        OBS_STATE: np.asarray(obs[AGENT_POS], dtype=np.float32),
        OBS_ENV_STATE: np.asarray(obs[ENV_STATE], dtype=np.float32),
        **cloud,
        ACTION: np.asarray(action, dtype=np.float32),
        "next.reward": np.array([reward], dtype=np.float32),
        "next.success": np.array([success], dtype=bool),
        "next.done": np.array([done], dtype=bool),
        "episode_split": np.array([split], dtype=np.int64),
        "task": task,
    }


def matches_schema(features: dict) -> bool:
    """True when ``features`` (a dataset's, LeRobot's defaults included) are exactly this schema's keys,
    dtypes and shapes, for any state / action size, number of points and object-state setting."""
    try:
        expected = dataset_features(_names(features, OBS_STATE), _names(features, ACTION),
                                    n_points=int(features[OBS_POINT_CLOUD]["shape"][0]),
                                    env_state_names=_names(features, OBS_ENV_STATE))
    except (KeyError, TypeError, IndexError):
        return False
    if set(features) - set(LEROBOT_DEFAULT_KEYS) != set(expected):
        return False
    return all(features[k]["dtype"] == ft["dtype"] and tuple(features[k]["shape"]) == tuple(ft["shape"])
               for k, ft in expected.items())


def _names(features: dict, key: str) -> list[str]:
    """A feature's names, or one blank name per element where it has none."""
    return features[key]["names"] or [""] * features[key]["shape"][0]
