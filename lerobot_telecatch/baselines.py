"""Passive baselines that every success table is reported beside (a benchmark means something only
if doing nothing fails): a still hand (open or half-curled "cup") and a fixed-time scripted grasp.

A policy here is ``policy(env, obs, step) -> action`` (normalised, like the env's action space).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from lerobot_env_telecatch.actions import from_ctrl
from lerobot_env_telecatch.catch_env import TelecatchEnv
from lerobot_env_telecatch.scene import N_BASE

from .core import episode
from .stats import Rate

Policy = Callable[[TelecatchEnv, dict, int], np.ndarray]


def open_pose(env: TelecatchEnv) -> np.ndarray:
    """Every hand actuator at the joint target closest to 0 rad (a flat hand); base at rest."""
    action = np.zeros(env.n_actions)
    lo, hi = env.idx.ctrl_low[N_BASE:], env.idx.ctrl_high[N_BASE:]
    action[N_BASE:] = from_ctrl(np.clip(0.0, lo, hi), lo, hi)
    return action


def closed_pose(env: TelecatchEnv) -> np.ndarray:
    """Flexion at its limit: every hand actuator at +1 except those whose 0-rad target is the closed end."""
    action = open_pose(env)
    action[N_BASE:] = np.where(action[N_BASE:] > 0.99, -1.0, 1.0)
    return action


def still_cup(env: TelecatchEnv, obs: dict, step: int) -> np.ndarray:
    """Zero action: base at rest, every actuator mid-range (a half-curled cup)."""
    return np.zeros(env.n_actions)


def still_open(env: TelecatchEnv, obs: dict, step: int) -> np.ndarray:
    return open_pose(env)


def fixed_time_grasp(close_step: int) -> Policy:
    """Open hand, base at rest; closes the fingers at ``close_step`` whatever the object does."""
    def policy(env: TelecatchEnv, obs: dict, step: int) -> np.ndarray:
        return closed_pose(env) if step >= close_step else open_pose(env)
    policy.__name__ = f"fixed_time_grasp_{close_step}"
    return policy


def as_action_source(env: TelecatchEnv, policy: Policy):
    """A ``policy(env, obs, step)`` as the episode loop's ``act(obs, step)`` for ``env``."""
    return lambda obs, step: policy(env, obs, step)


def run_episode(env: TelecatchEnv, policy: Policy, seed: int) -> dict:
    """One seeded episode; the last step's info."""
    return episode.run_episode(env, seed, as_action_source(env, policy)).info


def success_rate(env: TelecatchEnv, policy: Policy, seeds) -> Rate:
    wins = sum(int(run_episode(env, policy, int(s))["is_success"]) for s in seeds)
    return Rate(wins, len(seeds))


CLOSE_STEPS = (8, 12, 16, 20, 24)
CALIBRATION_SEED_OFFSET = 50_000_000


@dataclass
class BaselineRates:
    still_open: Rate
    still_cup: Rate
    fixed_time_grasp: Rate
    close_step: int  # chosen on calibration seeds, never on the evaluation seeds


def calibrate_close_step(env: TelecatchEnv, calibration_episodes: int = 10) -> int:
    """The fixed-time grasp's close step: the best of CLOSE_STEPS on calibration seeds, which are
    disjoint from every evaluation seed (never tuned on the seeds it is reported on)."""
    calib = [CALIBRATION_SEED_OFFSET + i for i in range(calibration_episodes)]
    return max(CLOSE_STEPS, key=lambda k: success_rate(env, fixed_time_grasp(k), calib).rate)


def evaluate_baselines(env: TelecatchEnv, seeds, calibration_episodes: int = 10) -> BaselineRates:
    """Both baselines on ``seeds``; the grasp time is the best of CLOSE_STEPS on separate seeds."""
    best = calibrate_close_step(env, calibration_episodes)
    return BaselineRates(
        still_open=success_rate(env, still_open, seeds),
        still_cup=success_rate(env, still_cup, seeds),
        fixed_time_grasp=success_rate(env, fixed_time_grasp(best), seeds),
        close_step=best,
    )
