"""A short digest of an episode's trajectory, to pin a loop's behaviour to values recorded from earlier code.

``steps = StepDigest(env)`` wraps ``env.step``; ``steps.digest()`` is ``"<steps>:<16 hex digits>"``, the
SHA-256 of every executed action, the agent and environment state each step returned, the reward and the
end flags, rounded to 1e-6 (so a digest does not hang on the last bit of a float sum); ``StepDigest(env,
decimals=4)`` rounds coarser, for episodes a policy drives (its floats moved ~1e-7 between two installs of the
same pinned versions, which 12 physics steps grew past 1e-6).
"""
from __future__ import annotations

import hashlib

import numpy as np


def _rounded(x, decimals: int = 6) -> bytes:
    return (np.round(np.asarray(x, dtype=np.float64), decimals) + 0.0).tobytes()  # + 0.0: -0.0 -> 0.0


class StepDigest:
    def __init__(self, env, decimals: int = 6):
        env.__dict__.pop("step", None)  # an earlier digest's wrapper
        self.env, self._step, self.decimals = env, env.step, decimals
        self.reset()
        env.step = self._record

    def reset(self) -> None:
        self._hash, self.steps = hashlib.sha256(), 0

    def _record(self, action):
        obs, reward, terminated, truncated, info = self._step(action)
        for x in (action, obs["agent_pos"], obs["environment_state"], reward):
            self._hash.update(_rounded(x, self.decimals))
        self._hash.update(bytes([bool(terminated), bool(truncated)]))
        self.steps += 1
        return obs, reward, terminated, truncated, info

    def digest(self) -> str:
        return f"{self.steps}:{self._hash.hexdigest()[:16]}"

    def remove(self) -> None:
        self.env.__dict__.pop("step", None)
