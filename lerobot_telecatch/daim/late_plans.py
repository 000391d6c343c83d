"""Which planned action a real-time tick executes when the policy's plan can arrive late.

The pipelined live loop (``live._PipelinedController``) plans on the observation of tick s in another
process while the sim runs; a plan holds the chunk's first ``n`` actions, for ticks s, s + 1, ...,
s + n - 1. On time, the plan on obs_{t-1} is there at tick t and tick t executes its action for t (index
1: ``policies.runtime.LookaheadPlan``'s schedule). When the plan is late (the worker's chunk took longer than
a tick), the loop does not stall the control tick: it executes the newest plan it has at that plan's
index for this tick (2, 3, ...), like a robot executing queued actions while inference runs, and counts
the tick as late. Only when the newest plan has no action left for this tick does the loop wait for the
plan in flight (a wait that can miss the deadline).

Pure bookkeeping, no clock: ``live.py`` decides when a plan has arrived; tests/test_late_plans.py drives
it with arrival patterns.
"""
from __future__ import annotations

import numpy as np


class LatePlanSchedule:
    def __init__(self, n_ahead: int):
        if n_ahead < 2:
            raise ValueError(f"n_ahead={n_ahead}: a pipelined plan needs its actions for tick s and s + 1 at least")
        self.n_ahead = n_ahead
        self.actions: np.ndarray | None = None  # (n, A) the newest plan
        self.alpha = 0.0
        self.planned_at = 0                     # the tick whose observation it was planned on
        self.late_ticks = 0                     # ticks that executed an index >= 2 (a late plan)
        self.last_index = 0                     # the index the last executed action had in its plan

    def start(self, actions: np.ndarray, alpha: float) -> None:
        """The plan on obs_0, made before the clock starts."""
        self.receive(actions, alpha, planned_at=0)

    def receive(self, actions: np.ndarray, alpha: float, planned_at: int) -> None:
        if len(actions) != self.n_ahead:
            raise ValueError(f"a plan of {len(actions)} actions; this schedule holds {self.n_ahead}")
        self.actions, self.alpha, self.planned_at = actions, float(alpha), int(planned_at)

    def has_action_for(self, tick: int) -> bool:
        return self.actions is not None and 0 <= tick - self.planned_at < self.n_ahead

    def action_for(self, tick: int) -> tuple[np.ndarray, float]:
        """(action, alpha) the newest plan gives ``tick`` (its index tick - planned_at)."""
        if not self.has_action_for(tick):
            raise ValueError(f"tick {tick}: the newest plan (on tick {self.planned_at}'s observation) holds "
                             f"ticks {self.planned_at}..{self.planned_at + self.n_ahead - 1}")
        index = self.last_index = tick - self.planned_at
        if index >= 2:
            self.late_ticks += 1
        return self.actions[index], self.alpha
