"""The intent benchmark: a per-episode goal only the operator knows, which a catch does not decide.

``lift`` (the one intent so far): once the operator believes the object is secure in the hand, it raises
(or lowers) the wrist to a goal height drawn per episode, and holds it there. The policy never sees the
goal, so a policy alone can only satisfy it by chance; Tele-Pure pursues it (with the operator's own
catching errors); shared autonomy should do both: catch like the policy and end where the operator wants.

- The goal is a base (wrist) height in the base joint's frame (m; the base z range is +-0.12 m), drawn
  from the env seed alone (``IntentSpec.goal``), so every method, operator profile and operator seed of a
  table gets the same goal on the same throw.
- "Secure" is the operator's belief, from what it perceives (``IntentFollower.update``): the object within
  ``secure_distance_m`` of the palm and slower than ``secure_speed_mps`` relative to it, for
  ``secure_ticks`` ticks in a row; from then on (latched) the wrist's height target moves towards the goal
  at ``speed_mps`` (a person lifting a caught object, not a jump). Episodes last ``episode_steps`` (75, not
  the catch's 50) so that there is time to get there.
- ``intent_error``: the mean |base height - goal| over the episode's last ``last_steps`` steps (m), reported
  over successful episodes (a dropped object has no height to judge).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

_GOAL_STREAM = 0x1F7E  # a fixed second seed word: the goal's random stream is the env seed's, not the operator's


@dataclass(frozen=True)
class IntentSpec:
    name: str = "lift"
    goal_low_m: float = 0.0        # goal base height range (base joint frame; the joint's range is +-0.12 m)
    goal_high_m: float = 0.10
    secure_distance_m: float = 0.08  # the operator believes the object is secure within this of the palm ...
    secure_speed_mps: float = 0.3    # ... moving slower than this relative to the palm ...
    secure_ticks: int = 3            # ... for this many ticks in a row (then it starts, and stays on)
    speed_mps: float = 0.4           # how fast the operator's wrist-height target moves towards the goal
    last_steps: int = 10             # intent_error: mean over the episode's last steps
    episode_steps: int = 75          # episodes of the benchmark (1.25 s at 60 Hz): the catch is over by
                                     # ~step 15 and the operator believes it secure by step ~25-40 (measured
                                     # with the expert profile), which leaves time to reach any goal

    def goal(self, env_seed: int | None) -> float:
        """The episode's goal height (m), from the env seed only."""
        rng = np.random.default_rng([0 if env_seed is None else int(env_seed), _GOAL_STREAM])
        return float(rng.uniform(self.goal_low_m, self.goal_high_m))


INTENTS: dict[str, IntentSpec] = {"lift": IntentSpec()}


def get_intent(name: str | None) -> IntentSpec | None:
    """The registered intent ``name`` (None / "" / "none": no intent); a clear error for an unknown one."""
    if name in (None, "", "none"):
        return None
    if name not in INTENTS:
        raise ValueError(f"intent={name!r}; expected one of {['none', *INTENTS]}")
    return INTENTS[name]


class IntentFollower:
    """One episode of the operator's pursuit of the goal: belief that the object is secure, then a wrist
    height target ramping to the goal. Owned by the synthetic operator (``SyntheticOperator.intent``)."""

    def __init__(self, spec: IntentSpec, goal_m: float, dt: float):
        self.spec, self.goal_m, self.dt = spec, float(goal_m), float(dt)
        self.secure_run = 0           # consecutive ticks the operator has seen the object secure
        self.active = False           # latched once secure_run reached secure_ticks
        self.target_z: float | None = None  # the wrist height target while active (m)

    def update(self, object_pos, object_vel, palm_pos, palm_vel) -> bool:
        """One tick of the operator's belief from what it perceives (each (3,)); returns ``active``."""
        if not self.active:
            rel_pos = np.asarray(object_pos, float) - np.asarray(palm_pos, float)
            rel_vel = np.asarray(object_vel, float) - np.asarray(palm_vel, float)
            secure = (np.linalg.norm(rel_pos) < self.spec.secure_distance_m
                      and np.linalg.norm(rel_vel) < self.spec.secure_speed_mps)
            self.secure_run = self.secure_run + 1 if secure else 0
            self.active = self.secure_run >= self.spec.secure_ticks
        return self.active

    def wrist_height(self, commanded_z: float) -> float:
        """The wrist height target this tick: the skill's own (``commanded_z``) until active, then a ramp from
        the height commanded when it started towards the goal at ``speed_mps``."""
        if not self.active:
            return commanded_z
        if self.target_z is None:
            self.target_z = float(commanded_z)
        step = self.spec.speed_mps * self.dt
        self.target_z += float(np.clip(self.goal_m - self.target_z, -step, step))
        return self.target_z


def intent_error(base_z, goal_m: float, last_steps: int) -> float:
    """Mean |base height - goal| (m) over the last ``last_steps`` entries of ``base_z`` (T,) (all if shorter);
    NaN for an empty trace."""
    z = np.asarray(base_z, dtype=np.float64).reshape(-1)
    if z.size == 0:
        return float("nan")
    return float(np.mean(np.abs(z[-last_steps:] - goal_m)))


__all__ = ["INTENTS", "IntentFollower", "IntentSpec", "get_intent", "intent_error"]
