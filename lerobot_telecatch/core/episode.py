"""The one episode loop of every stage: reset with a seed, then act and step until the episode ends.

Callers differ only through hooks (they never write a loop of their own):

  ``act(obs, step) -> action``   the action source: a baseline, the expert, a policy (with a lookahead
                                 schedule), the operator's reference, the live loop's paced controller;
  ``on_reset(obs)``              after ``env.reset``: seed a policy, start a controller or a clock;
  ``on_step(obs, action, reward, terminated, truncated, info)``
                                 after each ``env.step``, with the observation the action was taken in:
                                 record a dataset frame, keep an alpha trace, log, sync a viewer;
  ``record=True``                the rendered frames (the first before any step), for videos.

Used by ``baselines``, ``commands/demo``, ``expert/evaluate`` (and through it the collector),
``daim/eval_teleop`` and ``daim/live``. It adds no work per step beyond the hook calls.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

Act = Callable[[dict, int], np.ndarray]
OnStep = Callable[[dict, np.ndarray, float, bool, bool, dict], None]


@dataclass
class Episode:
    info: dict                      # the last step's info (``is_success``, ``dropped``, ...)
    steps: int
    first_obs: dict
    last_obs: dict
    frames: list = field(default_factory=list)  # rendered frames when ``record``, else empty

    @property
    def success(self) -> bool:
        return bool(self.info.get("is_success", False))

    @property
    def dropped(self) -> bool:
        return bool(self.info.get("dropped", False))


def run_episode(env: Any, seed: int, act: Act, on_reset: Callable[[dict], None] | None = None,
                on_step: OnStep | None = None, record: bool = False) -> Episode:
    """One seeded episode of ``env`` (a gymnasium env, wrapped or not) driven by ``act``."""
    obs, info = env.reset(seed=seed)
    first_obs = obs
    if on_reset is not None:
        on_reset(obs)
    frames = [env.render()] if record else []
    step, done = 0, False
    while not done:
        action = act(obs, step)
        next_obs, reward, terminated, truncated, info = env.step(action)
        if on_step is not None:
            on_step(obs, action, reward, terminated, truncated, info)
        if record:
            frames.append(env.render())
        obs, step, done = next_obs, step + 1, terminated or truncated
    return Episode(info, step, first_obs, obs, frames)
