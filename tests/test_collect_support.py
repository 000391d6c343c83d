"""Helpers of the collector / push tests (no tests here): a tiny REAL expert checkpoint, dataset readers.

The expert is an rsl-rl ``MLPModel`` actor with observation normalisation (random weights, normaliser
means from a few real privileged observations) exported with the project's ``export_actor``, so the collector
loads it exactly like a trained expert. It rarely catches: tests use ``keep_all`` or check Q(tau) itself.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

TEST_OBJECTS = ["ball", "teapot"]
EPISODE_STEPS = 16  # short episodes (must exceed SuccessConfig.hold_steps = 10)


def make_tiny_expert(folder: Path, hand: str = "shadow", objects=tuple(TEST_OBJECTS), seed: int = 0) -> Path:
    import torch
    from rsl_rl.models import MLPModel
    from tensordict import TensorDict

    from lerobot_env_telecatch.catch_env import TelecatchEnv
    from lerobot_env_telecatch.config import CatchConfig
    from lerobot_telecatch.expert.checkpoint import ExpertMeta, export_actor
    from lerobot_telecatch.expert.observations import observation_dim, privileged_observation

    torch.manual_seed(seed)
    env = TelecatchEnv(hand=hand, object=objects[0], config=CatchConfig(point_cloud=False, visual_meshes=False,
                                                                        episode_steps=EPISODE_STEPS),
                       point_cloud=False, render_mode=None)
    obs_dim = observation_dim(len(env.idx.hand_qpos), env.n_actions, len(objects))
    samples = []
    for s in range(4):
        env.reset(seed=s)
        samples.append(privileged_observation(env, np.zeros(env.n_actions), 0, len(objects)))
    env.close()
    obs = TensorDict({"policy": torch.zeros(1, obs_dim)}, batch_size=[1])
    actor = MLPModel(obs, {"actor": ["policy"]}, "actor", env.n_actions, hidden_dims=[32, 32], activation="elu",
                     obs_normalization=True)
    with torch.no_grad():  # normaliser statistics from a few real observations (no zero std)
        x = torch.as_tensor(np.stack(samples))
        actor.obs_normalizer._mean.copy_(x.mean(0, keepdim=True))
        actor.obs_normalizer._std.copy_(x.std(0, keepdim=True).clamp_min(1.0))
    meta = ExpertMeta(hand=hand, objects=list(objects), obs_dim=obs_dim, num_actions=env.n_actions,
                      hidden_dims=[32, 32], activation="elu",
                      train={"command": "tests: random-weight rsl-rl MLPModel", "seed": seed, "iterations": 0})
    return export_actor(actor, meta, folder)


def read_frames(ds) -> list[dict]:
    """Every frame of a LeRobotDataset as numpy dicts (no delta_timestamps)."""
    out = []
    for i in range(len(ds)):
        item = ds[i]
        out.append({k: (v.numpy() if hasattr(v, "numpy") else v) for k, v in item.items()})
    return out
