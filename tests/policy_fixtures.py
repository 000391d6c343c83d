"""Small real datasets for the policy tests: roll the REAL catching env with a scripted hand and write
a LeRobotDataset v3 with the project's schema (``lerobot_telecatch.core.dataset_schema``).

Until the PPO collector exists this stands in for ``telecatch collect``: the frames are real env
observations (state, environment state, 1300 x 3 point cloud), the actions a simple open-then-close
script with a little per-episode variation, so a policy has something learnable.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from lerobot_telecatch.core.dataset_schema import FPS, dataset_features, make_frame

N_BASE = 6  # base joints (x, y, z, roll, pitch, yaw) come first in the action vector


def scripted_action(step: int, n_steps: int, n_actions: int, phase: float) -> np.ndarray:
    """Open hand for the first part of the episode, then close the fingers smoothly.

    (n_actions,) float32 in [-1, 1]; ``phase`` in [0, 1) shifts the closing time per episode.
    """
    action = np.zeros(n_actions, dtype=np.float32)
    t_close = (0.35 + 0.3 * phase) * n_steps
    closing = 1.0 / (1.0 + np.exp(-(step - t_close) / 2.0))  # 0 -> 1
    action[N_BASE:] = 0.8 * closing - 0.2
    action[:N_BASE] = 0.1 * np.sin(2 * np.pi * (step / n_steps + phase))
    return np.clip(action, -1.0, 1.0)


def write_rollout_dataset(root: str | Path, repo_id: str = "telecatch/policy-test",
                          objects: tuple[str, ...] = ("ball", "teapot"), train_per_object: int = 3,
                          val_per_object: int = 1, episode_steps: int = 30, seed: int = 0,
                          hand: str = "shadow"):
    """Write ``len(objects) * (train + val)`` episodes to ``root``; returns the finalized dataset.

    Episode split column: 0 for the first ``train_per_object`` episodes of each object, then 1.
    """
    from lerobot.datasets.lerobot_dataset import LeRobotDataset
    from lerobot_env_telecatch.catch_env import TelecatchEnv
    from lerobot_env_telecatch.objects import catalog

    env0 = TelecatchEnv(hand=hand, object=getattr(catalog, objects[0])(), episode_steps=episode_steps,
                        point_cloud=True, render_mode=None)
    n_points = env0.observation_space["point_cloud"].shape[0]
    features = dataset_features(env0.state_names, env0.action_names, n_points=n_points)
    env0.close()
    dataset = LeRobotDataset.create(repo_id, fps=FPS, features=features, root=Path(root), robot_type=hand,
                                    use_videos=False)
    rng = np.random.default_rng(seed)
    for obj_name in objects:
        env = TelecatchEnv(hand=hand, object=getattr(catalog, obj_name)(), episode_steps=episode_steps,
                           point_cloud=True, render_mode=None)
        for ep in range(train_per_object + val_per_object):
            split = 0 if ep < train_per_object else 1
            obs, _ = env.reset(seed=int(rng.integers(1 << 30)))
            phase = float(rng.random())
            for step in range(episode_steps):
                action = scripted_action(step, episode_steps, env.n_actions, phase)
                next_obs, reward, terminated, truncated, info = env.step(action)
                done = bool(terminated or truncated) or step == episode_steps - 1
                dataset.add_frame(make_frame(obs, action, float(reward), bool(info.get("is_success", False)),
                                             done, split, env.task_description))
                obs = next_obs
                if terminated or truncated:
                    break
            dataset.save_episode()
        env.close()
    dataset.finalize()
    return dataset


def minmax_stats(rows) -> dict:
    """LeRobot-style stats of the last axis of ``rows`` (any leading shape), with a small margin on max/std."""
    import torch

    x = np.asarray(rows, dtype=np.float32)
    x = x.reshape(-1, x.shape[-1])
    return {"min": torch.from_numpy(x.min(0)), "max": torch.from_numpy(x.max(0) + 1e-3),
            "mean": torch.from_numpy(x.mean(0)), "std": torch.from_numpy(x.std(0) + 1e-3),
            "count": torch.tensor([len(x)])}


def save_checkpoint(policy, stats: dict, path: str | Path) -> Path:
    """A loadable LeRobot checkpoint folder: the policy (``save_pretrained``) and its pre/post processors
    built from ``stats`` with LeRobot's factory, as ``lerobot-eval --policy.path`` expects."""
    from lerobot.policies.factory import make_pre_post_processors

    policy.save_pretrained(path)
    pre, post = make_pre_post_processors(policy.config, dataset_stats=stats)
    pre.save_pretrained(path)
    post.save_pretrained(path)
    return Path(path)


def assert_items_equal(fast: dict, ref: dict) -> None:
    """Two dataset items (our fast reader's, LeRobot's) have the same keys, dtypes, shapes and values."""
    import torch

    assert list(fast) == list(ref)
    for k, v in ref.items():
        if isinstance(v, str):
            assert fast[k] == v
        else:
            assert fast[k].dtype == v.dtype and fast[k].shape == v.shape and torch.equal(fast[k], v), k
