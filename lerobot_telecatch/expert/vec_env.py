"""``CatchVecEnv``: N catching envs stepped in one process, as an ``rsl_rl.env.VecEnv``.

Objects are spread over the envs round-robin (one expert over all training objects). Each env
keeps its own seeded random stream, so a run is reproducible from ``seed``. The reward is the
paper's Eq. 3 (computed by the env), times ``reward_scale``.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch
from rsl_rl.env import VecEnv
from tensordict import TensorDict

from lerobot_env_telecatch.catch_env import TelecatchEnv
from lerobot_env_telecatch.config import CatchConfig, headless_config
from lerobot_env_telecatch.objects import TRAIN_OBJECTS, get_object

from .observations import observation_dim, privileged_observation


@dataclass
class VecEnvConfig:
    num_envs: int = 64
    hand: str = "shadow"
    objects: tuple[str, ...] = TRAIN_OBJECTS
    seed: int = 22                      # the paper's random seed
    reward_scale: float = 0.1
    catch: CatchConfig = field(default_factory=headless_config)


class CatchVecEnv(VecEnv):
    def __init__(self, cfg: VecEnvConfig):
        self.cfg = cfg
        self.device = "cpu"
        self.num_envs = cfg.num_envs
        self.objects = tuple(cfg.objects)
        models = {name: get_object(name) for name in self.objects}
        self.object_slot = np.arange(cfg.num_envs) % len(self.objects)
        self.envs = [TelecatchEnv(hand=cfg.hand, object=models[self.objects[s]], config=cfg.catch, point_cloud=False,
                                  render_mode=None) for s in self.object_slot]
        env0 = self.envs[0]
        self.num_actions = env0.n_actions
        self.max_episode_length = cfg.catch.episode_steps
        self.episode_length_buf = torch.zeros(cfg.num_envs, dtype=torch.long)
        self.obs_dim = observation_dim(len(env0.idx.hand_qpos), self.num_actions, len(self.objects))
        self._prev_actions = np.zeros((cfg.num_envs, self.num_actions))
        self._obs = np.zeros((cfg.num_envs, self.obs_dim), dtype=np.float32)
        for i, env in enumerate(self.envs):
            env.reset(seed=cfg.seed * 100_003 + i)
            self._obs[i] = self._observe(i)

    def _observe(self, i: int) -> np.ndarray:
        return privileged_observation(self.envs[i], self._prev_actions[i], int(self.object_slot[i]), len(self.objects))

    def get_observations(self) -> TensorDict:
        return TensorDict({"policy": torch.from_numpy(self._obs.copy())}, batch_size=[self.num_envs])

    def step(self, actions: torch.Tensor):
        acts = np.clip(actions.detach().cpu().numpy().astype(np.float64), -1.0, 1.0)
        rewards = np.zeros(self.num_envs, dtype=np.float32)
        dones = np.zeros(self.num_envs, dtype=bool)
        time_outs = np.zeros(self.num_envs, dtype=bool)
        term_sums: dict[str, float] = {}
        finished = {"success": [], "dropped": []}
        for i, env in enumerate(self.envs):
            _, reward, terminated, truncated, info = env.step(acts[i])
            self._prev_actions[i] = acts[i]
            rewards[i] = reward * self.cfg.reward_scale
            for k, v in info["reward_terms"].items():
                term_sums[k] = term_sums.get(k, 0.0) + v
            if terminated or truncated:
                dones[i], time_outs[i] = True, truncated
                finished["success"].append(float(info["is_success"]))
                finished["dropped"].append(float(info["dropped"]))
                env.reset()
                self._prev_actions[i] = 0.0
            self._obs[i] = self._observe(i)
        self.episode_length_buf += 1
        self.episode_length_buf[torch.from_numpy(dones)] = 0
        log = {f"reward/{k}": v / self.num_envs for k, v in term_sums.items()}
        if finished["success"]:
            log["episode/success_rate"] = float(np.mean(finished["success"]))
            log["episode/drop_rate"] = float(np.mean(finished["dropped"]))
        extras = {"time_outs": torch.from_numpy(time_outs), "log": log}
        return self.get_observations(), torch.from_numpy(rewards), torch.from_numpy(dones), extras
