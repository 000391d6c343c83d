"""``telecatch teleop --record_repo_id=...``: the live loop's episodes as a LeRobotDataset of shared-autonomy
demonstrations, in the project's one schema (``core.dataset_schema``: state, environment state, point
cloud, executed action, reward, success, done, split) plus three keys of its own:

  ``teleop.action``  (A,) float32  the operator's reference (never an ``observation.*`` key: not a policy input)
  ``teleop.valid``   (1,) float32  1 = a fresh reference, 0 = none
  ``daim.alpha``     (1,) float32  the DAIM weight of the tick's last denoising step (1 = the operator alone)

Every episode is stored in the train split (``episode_split`` 0). The point cloud is recorded when the env
observes it (a point-cloud policy, or ``telecatch teleop --record_point_cloud=true``); otherwise the schema's
other keys are (rendering the cloud costs the 60 Hz tick several ms: BENCHMARKS.md).
"""
from __future__ import annotations

import numpy as np

from ..core.dataset_schema import dataset_features, make_frame
from ..core.keys import POINT_CLOUD

TELEOP_ACTION_FEATURE = "teleop.action"
TELEOP_VALID_FEATURE = "teleop.valid"
ALPHA_FEATURE = "daim.alpha"
TRAIN_SPLIT = 0


def shared_autonomy_features(action_names: list[str]) -> dict:
    """The keys this recorder adds to the schema's ``dataset_features``."""
    return {TELEOP_ACTION_FEATURE: {"dtype": "float32", "shape": (len(action_names),), "names": list(action_names)},
            TELEOP_VALID_FEATURE: {"dtype": "float32", "shape": (1,), "names": None},
            ALPHA_FEATURE: {"dtype": "float32", "shape": (1,), "names": None}}


def observes_cloud(env) -> bool:
    return POINT_CLOUD in env.observation_space.spaces


def recording_features(env) -> dict:
    """The schema's features for ``env`` (without the cloud when the env does not observe one) plus the
    shared-autonomy keys."""
    base = env.unwrapped
    n_points = env.observation_space[POINT_CLOUD].shape[0] if observes_cloud(env) else 0
    return dataset_features(base.state_names, base.action_names, n_points=n_points) \
        | shared_autonomy_features(base.action_names)


class SharedAutonomyRecorder:
    """One LeRobotDataset written frame by frame from the live loop's ``on_step`` hook."""

    def __init__(self, env, repo_id: str, root: str | None, fps: float, robot_type: str):
        from lerobot.datasets.lerobot_dataset import LeRobotDataset

        self.task = env.unwrapped.task_description
        self.dataset = LeRobotDataset.create(repo_id, fps=int(fps), features=recording_features(env), root=root,
                                             robot_type=robot_type, use_videos=False)

    def add(self, obs: dict, executed: np.ndarray, reward: float, success: bool, done: bool,
            reference: np.ndarray, valid: float, alpha: float) -> None:
        frame = make_frame(obs, executed, float(reward), bool(success), bool(done), TRAIN_SPLIT, self.task)
        frame[TELEOP_ACTION_FEATURE] = np.asarray(reference, dtype=np.float32)
        frame[TELEOP_VALID_FEATURE] = np.array([valid], np.float32)
        frame[ALPHA_FEATURE] = np.array([alpha], np.float32)
        self.dataset.add_frame(frame)

    def save_episode(self) -> None:
        self.dataset.save_episode()

    def finalize(self) -> None:
        self.dataset.finalize()
