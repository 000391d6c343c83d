"""The expert's privileged observation (PPO acts on state, never on point clouds).

One flat float32 vector per env, built from the simulator through ``sim_state``; scaled so every
entry is O(1), then clipped to +-OBS_CLIP (the paper's observation clipping = 5.0).
Layout: base qpos (6) | hand qpos (J) | hand qvel (J) * 0.1 | object - palm (3) * 5 | object quat (4)
| object lin vel (3) | object ang vel (3) * 0.1 | palm - base origin (3) * 5 | fingertips - object
(15) * 5 | previous action (A) | time fraction (1) | object one-hot (n_objects).
"""
from __future__ import annotations

import numpy as np

from lerobot_env_telecatch import sim_state as S
from lerobot_env_telecatch.catch_env import TelecatchEnv
from lerobot_env_telecatch.scene import BASE_POS

OBS_CLIP = 5.0


def observation_dim(n_hand_joints: int, n_actions: int, n_objects: int) -> int:
    return 6 + 2 * n_hand_joints + 3 + 4 + 3 + 3 + 3 + 15 + n_actions + 1 + n_objects


def privileged_observation(env: TelecatchEnv, prev_action: np.ndarray, object_slot: int, n_objects: int) -> np.ndarray:
    d, idx = env.data, env.idx
    obj = S.object_pos(d, idx)
    palm = S.palm_pos(d, idx)
    one_hot = np.zeros(n_objects)
    if 0 <= object_slot < n_objects:
        one_hot[object_slot] = 1.0
    parts = [
        S.base_qpos(d, idx), S.hand_qpos(d, idx), 0.1 * S.hand_qvel(d, idx),
        5.0 * (obj - palm), S.object_quat(d, idx), S.object_lin_vel(d, idx), 0.1 * S.object_ang_vel(d, idx),
        5.0 * (palm - BASE_POS), 5.0 * (S.fingertip_pos(d, idx) - obj).ravel(),
        prev_action, [env.step_count / env.cfg.episode_steps], one_hot,
    ]
    return np.clip(np.concatenate(parts), -OBS_CLIP, OBS_CLIP).astype(np.float32)
