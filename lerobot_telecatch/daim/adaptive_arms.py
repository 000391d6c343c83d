"""``adaptive`` (ours, session 15; ``core.daim_config``): which of its arms, i.e. how much say, this operator's
reference gets, learnt over the episodes of a session from how they ended.

Each episode runs one arm (a mixer spec: by default the policy alone, the paper's DAIM, DAIM with beta_v = 1,
listed from the least to the most say). The arm is drawn by Thompson sampling that prefers say: one draw from
each arm's Beta(1 + catches, 1 + drops) posterior, and the arm with the most say whose draw is within
``say_margin`` of the largest runs (margin 0: the largest draw, plain Thompson sampling). The operator keeps
the say unless it costs catches, which is what the session learns. The outcome is judged by the hook from what the policy sees, never from the simulator's success
flag: the object ``is_secure`` in the hand at the last control tick of the episode. Pure Python on a seeded
``random.Random``, so the same outcomes give the same arms in any run.

With a ``say_budget`` (session 19) the exploration is conservative (Wu et al. 2016, "Conservative bandits"):
the session is to give up at most that share of what its first arm (the least say: the policy alone) would
have caught, as far as the session's own estimates tell (a bound on the expectation, not on every session).
The drawn arm runs only if the catches so far plus the arm's pessimistic estimate for the next
episode (posterior mean less one posterior standard deviation) reach ``(1 - say_budget)`` times the first
arm's posterior mean over every episode so far and the next; else the arm with the next less say is tried,
down to the first, which always runs. Without it (None) an arm that catches half as often is still tried on
a few per cent of the episodes (session 15: 20 of 300 on linker16, 3 points of catches).
"""
from __future__ import annotations

import math
import random
from typing import Sequence

from ..core.daim_config import DAIMConfig, arm_configs, arm_specs
from .schedule import is_secure


def pessimistic_rate(wins: int, losses: int) -> float:
    """The Beta(1 + wins, 1 + losses) posterior's mean less one posterior standard deviation."""
    a, b = 1 + wins, 1 + losses
    return a / (a + b) - math.sqrt(a * b / ((a + b) ** 2 * (a + b + 1)))


def within_budget(caught: int, seen: int, baseline_rate: float, arm_rate: float, count: int,
                  budget: float) -> bool:
    """Conservative exploration's test: ``caught`` of ``seen`` outcomes so far plus ``count`` more at
    ``arm_rate`` keep at least ``(1 - budget)`` of ``baseline_rate`` over all ``seen + count``."""
    return caught + count * arm_rate >= (1.0 - budget) * (seen + count) * baseline_rate


class ThompsonArms:
    """Beta-Bernoulli Thompson sampling over ``n_arms`` arms (uniform priors), seeded."""

    def __init__(self, n_arms: int, seed: int = 0):
        if n_arms < 1:
            raise ValueError(f"need at least one arm, got {n_arms}")
        self.wins = [0] * n_arms
        self.losses = [0] * n_arms
        self._rng = random.Random(seed)

    def choose(self, margin: float = 0.0, budget: float | None = None, count: int = 1) -> int:
        """One posterior draw per arm; the last arm (the most say) whose draw is within ``margin`` of the
        largest (margin 0: the largest draw, the last on a tie). With a ``budget``, the arm with the most say
        up to that one that ``within_budget`` allows for ``count`` outcomes against arm 0 (arm 0 always)."""
        draws = [self._rng.betavariate(1 + w, 1 + l) for w, l in zip(self.wins, self.losses)]
        best = max(draws)
        arm = max(i for i, d in enumerate(draws) if d >= best - margin)
        if budget is None:
            return arm
        caught, seen, baseline = sum(self.wins), sum(self.wins) + sum(self.losses), self.means()[0]
        while arm > 0 and not within_budget(caught, seen, baseline,
                                            pessimistic_rate(self.wins[arm], self.losses[arm]), count, budget):
            arm -= 1
        return arm

    def update(self, arm: int, outcomes: Sequence[bool]) -> None:
        """Count each outcome (True = caught) against ``arm``."""
        caught = sum(bool(o) for o in outcomes)
        self.wins[arm] += caught
        self.losses[arm] += len(outcomes) - caught

    def means(self) -> list[float]:
        """Each arm's posterior mean catch rate."""
        return [(1 + w) / (2 + w + l) for w, l in zip(self.wins, self.losses)]


class AdaptiveArms:
    """The ``adaptive`` mixer's session: the arm of the running episode and what its last tick looked like.

    ``tick`` is called once a control tick with each element's ``object_relative`` row; ``next_episode`` at
    ``policy.reset()`` scores the episode that just ended (if it had ticks) and draws the next arm. ``config``
    is the arm's DAIMConfig, the one the hook runs."""

    def __init__(self, cfg: DAIMConfig):
        self.arms = arm_configs(cfg)
        self.labels = arm_specs(cfg)
        self.bandit = ThompsonArms(len(self.arms), cfg.arm_seed)
        self.margin, self.budget = cfg.say_margin, cfg.say_budget
        self.arm = self.bandit.choose(self.margin, self.budget)
        self.last_secure: list[bool] | None = None   # B: the object secure at the episode's latest tick
        self.history: list[tuple[int, list[bool]]] = []  # (arm, judged outcomes) of each finished episode

    @property
    def config(self) -> DAIMConfig:
        return self.arms[self.arm]

    @property
    def label(self) -> str:
        return self.labels[self.arm]

    def tick(self, relative: Sequence[Sequence[float]]) -> None:
        """One control tick: B rows of (object-palm distance (m), relative velocity (3,) m/s)."""
        self.last_secure = [is_secure(r, self.config) for r in relative]

    def next_episode(self) -> DAIMConfig:
        """Score the finished episode (none: nothing to score) and draw the next arm; returns its config."""
        if self.last_secure is not None:
            self.bandit.update(self.arm, self.last_secure)
            self.history.append((self.arm, self.last_secure))
            count, self.last_secure = len(self.last_secure), None
            self.arm = self.bandit.choose(self.margin, self.budget, count)
        return self.config
